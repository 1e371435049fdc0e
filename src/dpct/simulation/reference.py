"""The reference a controller tracks: the plan's q_d, q̇_d and q̈_d at any time."""

from __future__ import annotations

import numpy as np

from dpct.planning.plan_result import Plan

# ------------------------------------------------------------------------------------ reference


class Reference:
    """The plan's joint reference q_d, q̇_d, q̈_d at any time (see the module docstring).

    Args:
        plan: the plan.
        hold: the reference after tf at all times: rest at the end of the line.

    Attributes:
        plan, hold: as given.
    """

    def __init__(self, plan: Plan, hold: bool = False) -> None:
        self.plan = plan
        self.hold = bool(hold)

    def path(self, r) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """f(r), f′(r), f″(r) at path parameters r (K,), each (K, n) [rad]."""
        return self.plan.path.at(r)

    def __call__(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reference at times t from t0, shape (K,) [s].

        Returns:
            ``(q_d [rad], q̇_d [rad/s], q̈_d [rad/s^2])``, each (K, n).
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        tf = self.plan.tf
        r, rd, rdd = self.plan.path_state(np.minimum(t, tf))
        after = (t > tf) | self.hold
        r = np.where(after, 1.0, r)
        rd, rdd = np.where(after, 0.0, rd), np.where(after, 0.0, rdd)
        f, f1, f2 = self.path(r)
        return f, f1 * rd[:, None], f1 * rdd[:, None] + f2 * (rd**2)[:, None]

    def hand(self, t) -> np.ndarray:
        """The planned hand position x_h(r(t)) on the line at times t, shape (K, 3) [m]."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        r, _, _ = self.plan.path_state(np.minimum(t, self.plan.tf))
        return self.plan.scenario.line.point(np.where(self.hold, 1.0, r))
