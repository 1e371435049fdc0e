"""Joint limits: torque, velocity, acceleration, jerk and position bounds of an arm."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from dpct.arrays import frozen
from dpct.limit_kinds import NAMES, named

#: Lowest rate at which a plan with ``check = "samples"`` meets its limits on the samples,
#: whatever rate its output is written at [Hz].
CHECK_RATE = 1000.0


def _pair(value, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Turn a symmetric bound (scalar or (n,)) or a (lo, hi) pair into two (n,) arrays."""
    if isinstance(value, tuple) and len(value) == 2:
        lo, hi = value
        return (
            np.broadcast_to(np.asarray(lo, float), (n,)).copy(),
            np.broadcast_to(np.asarray(hi, float), (n,)).copy(),
        )
    hi = np.broadcast_to(np.asarray(value, float), (n,)).copy()
    return -hi, hi


@dataclass(frozen=True, eq=False)
class Limits:
    """Lower and upper bounds per joint, each of shape (n,).

    A disabled bound is ``-inf`` / ``+inf``. Prismatic joints use m instead of rad. Each
    kind's name, unit and checks are in :mod:`dpct.limit_kinds`.

    Attributes:
        torque_min, torque_max: joint torque bounds (5) [N m].
        velocity_min, velocity_max: joint velocity bounds (6) [rad/s].
        acceleration_min, acceleration_max: joint acceleration bounds (7) [rad/s^2].
        jerk_min, jerk_max: joint jerk bounds (8) [rad/s^3].
        torque_rate_min, torque_rate_max: joint torque rate bounds on dτ/dt [N m/s]; not in
            the paper, unlimited unless given.
        position_min, position_max: joint position bounds from the URDF [rad].
    """

    torque_min: np.ndarray
    torque_max: np.ndarray
    velocity_min: np.ndarray
    velocity_max: np.ndarray
    acceleration_min: np.ndarray
    acceleration_max: np.ndarray
    jerk_min: np.ndarray
    jerk_max: np.ndarray
    torque_rate_min: np.ndarray
    torque_rate_max: np.ndarray
    position_min: np.ndarray
    position_max: np.ndarray

    def __post_init__(self) -> None:
        n = self.n
        for field in dataclasses.fields(self):
            value = frozen(getattr(self, field.name))
            if value.shape != (n,):
                raise ValueError(f"Limits.{field.name} has shape {value.shape}, expected ({n},)")
            object.__setattr__(self, field.name, value)
        for kind in NAMES:
            lo, hi = self.bounds(kind)
            if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
                raise ValueError(f"Limits: {kind} bounds must satisfy min <= max, got {lo}, {hi}")

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(np.asarray(self.torque_min).shape[0])

    def bounds(self, kind: str) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(min, max)`` of one kind of limit, each (n,)."""
        return getattr(self, f"{kind}_min"), getattr(self, f"{kind}_max")

    def has(self, kind: str) -> bool:
        """Whether any bound of this kind is finite."""
        lo, hi = self.bounds(kind)
        return bool(np.any(np.isfinite(lo)) or np.any(np.isfinite(hi)))

    @classmethod
    def unlimited(cls, n: int) -> Limits:
        """Limits with every bound disabled."""
        inf = np.full(n, np.inf)
        return cls(*([-inf, inf] * len(NAMES)))

    def replace(self, **kinds) -> Limits:
        """Return a copy with some kinds replaced.

        Args:
            **kinds: ``kind=value`` where value is a symmetric bound (scalar or (n,), giving
                ``[-value, value]``) or a ``(min, max)`` tuple. ``None`` leaves a kind as it is.
        """
        changes = {}
        for kind, value in kinds.items():
            named(kind)  # raises for an unknown kind
            if value is None:
                continue
            lo, hi = _pair(value, self.n)
            changes[f"{kind}_min"], changes[f"{kind}_max"] = lo, hi
        return dataclasses.replace(self, **changes)

    def without(self, kind: str, joint: int | None = None) -> Limits:
        """Return a copy with one kind disabled, for all joints or for one joint."""
        lo, hi = (np.array(b) for b in self.bounds(kind))
        index = slice(None) if joint is None else joint
        lo[index], hi[index] = -np.inf, np.inf
        return self.replace(**{kind: (lo, hi)})
