"""The straight tracking line of the hand, x_h(r) = x_h(t0) + r (x_h(tf) - x_h(t0)) (eq. 10)."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from dpct.arrays import frozen


@dataclass(frozen=True, eq=False)
class Line:
    """A straight hand line in the world frame, with a fixed hand orientation.

    Attributes:
        start: hand position at r = 0, x_h(t0), shape (3,) [m].
        end: hand position at r = 1, x_h(tf), shape (3,) [m].
        rotation: fixed hand orientation in the world, shape (3, 3). Only the task's
            rotation coordinates are held to it.
    """

    start: np.ndarray
    end: np.ndarray
    rotation: np.ndarray

    def __post_init__(self) -> None:
        for name, shape in (("start", (3,)), ("end", (3,)), ("rotation", (3, 3))):
            value = frozen(getattr(self, name))
            if value.shape != shape:
                raise ValueError(f"Line.{name} has shape {value.shape}, expected {shape}")
            object.__setattr__(self, name, value)
        if self.length <= 0.0:
            raise ValueError("Line: start and end coincide")

    @functools.cached_property
    def delta(self) -> np.ndarray:
        """x_h(tf) - x_h(t0), shape (3,) [m]."""
        delta = self.end - self.start
        delta.setflags(write=False)
        return delta

    @functools.cached_property
    def length(self) -> float:
        """L = |x_h(tf) - x_h(t0)| [m]."""
        return float(np.linalg.norm(self.end - self.start))

    @property
    def direction(self) -> np.ndarray:
        """Unit vector from start to end, shape (3,)."""
        return self.delta / self.length

    #: The hand's orientation does not change along a line (the hand path protocol of
    #: :class:`dpct.model.hand_path.HandPath`).
    turns = False

    def point(self, r: ArrayLike) -> np.ndarray:
        """Hand position at path parameter(s) r: shape (3,) for a scalar, (K, 3) for (K,) [m]."""
        r = np.asarray(r, dtype=float)
        return self.start + r[..., None] * self.delta

    def rotation_at(self, r: ArrayLike) -> np.ndarray:
        """The hand's orientation at r: the fixed one, (3, 3) or (..., 3, 3)."""
        r = np.asarray(r, dtype=float)
        return np.broadcast_to(self.rotation, (*r.shape, 3, 3))

    def tangent(self, r: ArrayLike) -> np.ndarray:
        """dp/dr at r: the line's delta, (3,) or (..., 3) [m]."""
        r = np.asarray(r, dtype=float)
        return np.broadcast_to(self.delta, (*r.shape, 3))

    def angular(self, r: ArrayLike) -> np.ndarray:
        """The orientation's rate dR/dr as a world vector: zero on a line (..., 3) [rad]."""
        return np.zeros((*np.shape(r), 3))
