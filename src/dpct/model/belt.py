"""The belt's speed over time, for online tracking (:func:`dpct.track`).

A profile is a list of (t [s], speed [m/s]) points, the speed linear between them and
constant before the first and after the last. The distance the belt has run is its integral,
exact for the pieces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dpct.errors import InvalidInput
from dpct.numbers import real_array


@dataclass(frozen=True, eq=False)
class BeltProfile:
    """The belt's speed at given times, piecewise linear.

    Attributes:
        times: increasing times from t0, (K,) [s], the first >= 0.
        speeds: the speeds there, (K,) [m/s], >= 0.
    """

    times: np.ndarray
    speeds: np.ndarray

    @classmethod
    def parse(cls, value, where: str = "profile") -> BeltProfile:
        """A profile from (t, speed) pairs.

        Raises:
            InvalidInput: not a list of finite (t, speed) pairs, a negative time or speed,
                or times that do not increase. ``where`` names the input.
        """
        pairs = real_array(value)
        if (
            pairs is None
            or pairs.ndim != 2
            or pairs.shape[1] != 2
            or len(pairs) < 1
            or not np.all(np.isfinite(pairs))
        ):
            raise InvalidInput(
                f"must be a list of finite [t, speed] pairs, got {value!r}",
                where,
                "give e.g. [[0, 0.2], [1, 0.22]] [s, m/s]",
            )
        times, speeds = pairs[:, 0].copy(), pairs[:, 1].copy()
        if times[0] < 0.0 or np.any(np.diff(times) <= 0.0):
            raise InvalidInput(
                "its times must be >= 0 and increasing",
                where,
                "list the points in time order from t0",
            )
        if np.any(speeds < 0.0):
            raise InvalidInput(
                "its speeds must be >= 0 (the belt runs one way)",
                where,
                "give speeds along the line, in m/s",
            )
        return cls(times, speeds)

    @classmethod
    def constant(cls, speed: float) -> BeltProfile:
        """A belt at one speed [m/s]."""
        return cls(np.zeros(1), np.array([float(speed)]))

    def speed(self, t) -> np.ndarray:
        """The belt speed at times t from t0 [m/s]."""
        return np.interp(np.asarray(t, dtype=float), self.times, self.speeds)

    def distance(self, t) -> np.ndarray:
        """How far the belt has run from t0 to times t [m]."""
        t = np.asarray(t, dtype=float)
        knots = np.concatenate([[0.0], self.times[self.times > 0.0]])
        values = self.speed(knots)
        pieces = 0.5 * (values[1:] + values[:-1]) * np.diff(knots)
        cumulative = np.concatenate([[0.0], np.cumsum(pieces)])
        k = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 1)
        start = knots[k]
        return cumulative[k] + 0.5 * (self.speed(start) + self.speed(t)) * (t - start)

    def to_list(self) -> list[list[float]]:
        """The (t, speed) pairs, as JSON and TOML lists."""
        return [[float(a), float(b)] for a, b in zip(self.times, self.speeds, strict=True)]

    def describe(self) -> str:
        """A few words: the speeds' range."""
        low, high = float(self.speeds.min()), float(self.speeds.max())
        if math.isclose(low, high):
            return f"constant {low:.4g} m/s"
        return f"{len(self.times)} points, {low:.4g} to {high:.4g} m/s"
