"""The conveyor: where the part is at each time, on a straight belt or on a turning arc.

A straight belt carries the part at a constant velocity: x_p(t) = x_p(t0) + v_b t. An arc
(a curved belt, or a rotary table) turns it about an axis through a centre at a constant
rate ω: the part's position turns about the axis, and so does its orientation (a part on a
rotary table turns with the table). Its tangential speed is ω ρ, with ρ the part's distance
from the axis.

Along the conveyor a point has a coordinate σ [m]: the distance along the belt from the
part's start, or ρ times the angle from it on an arc. The planner ties σ to the hand's path
parameter where the hand's path rides on the conveyor (:meth:`dpct.Scenario.part_offset`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from dpct.arrays import frozen


def _rotation(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations about a unit axis by angles (...,) [rad]: (..., 3, 3), by Rodrigues."""
    angle = np.asarray(angle, dtype=float)
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


@dataclass(frozen=True, eq=False)
class Conveyor:
    """A conveyor that carries the part from ``part_start`` at t0.

    Attributes:
        kind: ``"line"`` (a straight belt) or ``"arc"`` (a curved belt or a rotary table).
        part_start: x_p(t0), the part's position at t0 (3,) [m].
        velocity: a line's belt velocity v_b (3,) [m/s] (zero on an arc).
        center: an arc's centre, a point on its axis (3,) [m].
        axis: an arc's unit axis (3,); the part turns right-handed about it.
        rate: an arc's turning rate ω [rad/s] (> 0; 0 on a line).
    """

    kind: str
    part_start: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    axis: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rate: float = 0.0

    def __post_init__(self) -> None:
        for name in ("part_start", "velocity", "center", "axis"):
            value = frozen(getattr(self, name))
            if value.shape != (3,):
                raise ValueError(f"Conveyor.{name} has shape {value.shape}, expected (3,)")
            object.__setattr__(self, name, value)
        if self.kind not in ("line", "arc"):
            raise ValueError(f"Conveyor.kind is {self.kind!r}, expected 'line' or 'arc'")

    @functools.cached_property
    def radius(self) -> float:
        """ρ, the part's distance from an arc's axis [m]; inf on a line."""
        if self.kind == "line":
            return np.inf
        offset = self.part_start - self.center
        return float(np.linalg.norm(offset - (offset @ self.axis) * self.axis))

    @property
    def speed(self) -> float:
        """The part's speed along the conveyor, |v_b| or ω ρ [m/s]."""
        if self.kind == "line":
            return float(np.linalg.norm(self.velocity))
        return self.rate * self.radius

    def position(self, t: ArrayLike) -> np.ndarray:
        """x_p(t) for times t [s] from t0, (3,) or (..., 3) [m]."""
        t = np.asarray(t, dtype=float)
        if self.kind == "line":
            return self.part_start + np.multiply.outer(t, self.velocity)
        turn = _rotation(self.axis, self.rate * t)
        return self.center + turn @ (self.part_start - self.center)

    def part_velocity(self, t: ArrayLike) -> np.ndarray:
        """ẋ_p(t), (3,) or (..., 3) [m/s]: v_b on a line, ω a × (x_p - c) on an arc."""
        t = np.asarray(t, dtype=float)
        if self.kind == "line":
            return np.broadcast_to(self.velocity, (*t.shape, 3))
        return self.rate * np.cross(self.axis, self.position(t) - self.center)

    def turn(self, t: ArrayLike) -> np.ndarray:
        """The part's rotation since t0, (3, 3) or (..., 3, 3): the identity on a line."""
        t = np.asarray(t, dtype=float)
        if self.kind == "line":
            return np.broadcast_to(np.eye(3), (*t.shape, 3, 3))
        return _rotation(self.axis, self.rate * t)

    @property
    def angular_velocity(self) -> np.ndarray:
        """The part's angular velocity ω a (3,) [rad/s]: zero on a line."""
        return self.rate * self.axis

    def coordinate(self, point: ArrayLike) -> np.ndarray:
        """σ of points on (or near) the conveyor, from the part's start along its travel.

        Args:
            point: (3,) or (..., 3) [m].

        Returns:
            σ, () or (...,) [m].
        """
        point = np.asarray(point, dtype=float)
        if self.kind == "line":
            direction = self.velocity / np.linalg.norm(self.velocity)
            return (point - self.part_start) @ direction
        a, b = self._plane(self.part_start), self._plane(point)
        angle = np.arctan2(np.cross(a, b) @ self.axis, b @ a)
        return self.radius * angle

    def miss(self, point: ArrayLike) -> np.ndarray:
        """The distance of points from the conveyor's path (its line or circle).

        Args:
            point: (3,) or (..., 3) [m].

        Returns:
            The distances, () or (...,) [m].
        """
        point = np.asarray(point, dtype=float)
        if self.kind == "line":
            direction = self.velocity / np.linalg.norm(self.velocity)
            offset = point - self.part_start
            return np.linalg.norm(offset - (offset @ direction)[..., None] * direction, axis=-1)
        offset = point - self.center
        along = offset @ self.axis
        height = float((self.part_start - self.center) @ self.axis)
        radial = np.linalg.norm(offset - along[..., None] * self.axis, axis=-1)
        return np.hypot(radial - self.radius, along - height)

    def nearest(self, point: ArrayLike) -> np.ndarray:
        """The point of the conveyor's path (its line or circle) nearest to ``point`` [m]."""
        point = np.asarray(point, dtype=float)
        if self.kind == "line":
            direction = self.velocity / np.linalg.norm(self.velocity)
            return self.part_start + ((point - self.part_start) @ direction) * direction
        height = float((self.part_start - self.center) @ self.axis)
        radial = self._plane(point)
        return self.center + height * self.axis + self.radius * radial / np.linalg.norm(radial)

    def travel(self, point: ArrayLike) -> np.ndarray:
        """The unit direction the conveyor carries a part at ``point`` of its path."""
        if self.kind == "line":
            return self.velocity / np.linalg.norm(self.velocity)
        tangent = np.cross(self.axis, np.asarray(point, dtype=float) - self.center)
        return tangent / np.linalg.norm(tangent)

    def _plane(self, point: np.ndarray) -> np.ndarray:
        """Points' offsets from the axis, in the plane normal to it (..., 3)."""
        offset = point - self.center
        return offset - (offset @ self.axis)[..., None] * self.axis
