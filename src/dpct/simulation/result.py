"""A simulation's result: the motion, its errors and torques, as JSON and a summary."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dpct.arrays import frozen
from dpct.model.scenario import SimulationSettings
from dpct.planning.plan_result import Plan

# ------------------------------------------------------------------------------------ result


@dataclass(frozen=True, eq=False)
class Simulation:
    """The simulated motion of the arm under the tracking controller.

    Attributes:
        plan: the simulated plan.
        settings: the integrator and gains that ran.
        saturate: whether the torque was clipped to the planned limits.
        payload: the point mass added at the tip of the simulated arm [kg].
        t: sample times from t0, the integrator's grid 0, h, 2h, ... <= duration, shape (K,) [s].
        q: joint positions, shape (K, n) [rad].
        qd: joint velocities, shape (K, n) [rad/s].
        tau: the applied (saturated) controller torques, shape (K, n) [N m].
        saturated: where the controller's torque was clipped, shape (K, n) bool.
        hand: tip position of the simulated arm in the world, shape (K, 3) [m].
        hand_velocity: its linear velocity J q̇, shape (K, 3) [m/s].
        target: what the hand should be at: the part, or for ``objective = "time"`` the
            planned hand point on the line, shape (K, 3) [m].
        tracking_error: |x_h − target| over the task's position axes, shape (K,) [m].
        velocity_error: |ẋ_h − target velocity| over the same axes, shape (K,) [m/s].
        settling_time: first sample time after which, up to tf, both errors are within the
            scenario's tolerances (docs/design.md §2.6), on the simulated hand; None if never, and
            always None for ``objective = "time"`` [s].
        max_error_after_settling: max tracking error over [t_s, tf], t_s the *plan's*
            settling time (what the plan promised), else the simulation's own; None if
            neither exists [m].
        max_abs_torque: peak |τ| per joint, shape (n,) [N m].
        evaluations: states at which the right-hand side was evaluated.
        rounds: batched calls of the right-hand side.
        wall_time: wall time of the simulation's loop: reference table and integration [s].
        total_time: wall time of :func:`simulate`, checks and outputs included [s].
        real_time_factor: simulated seconds per wall second of the loop, t[-1] / wall_time.
    """

    plan: Plan
    settings: SimulationSettings
    saturate: bool
    payload: float
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    saturated: np.ndarray
    hand: np.ndarray
    hand_velocity: np.ndarray
    target: np.ndarray
    tracking_error: np.ndarray
    velocity_error: np.ndarray
    settling_time: float | None
    max_error_after_settling: float | None
    max_abs_torque: np.ndarray
    evaluations: int
    rounds: int
    wall_time: float
    total_time: float
    real_time_factor: float

    def __post_init__(self) -> None:
        size, n = len(self.t), self.plan.scenario.robot.n
        shapes: dict[str, tuple[int, ...]] = {
            "t": (size,),
            "tracking_error": (size,),
            "velocity_error": (size,),
        }
        shapes |= {k: (size, n) for k in ("q", "qd", "tau", "saturated")}
        shapes |= {k: (size, 3) for k in ("hand", "hand_velocity", "target")}
        shapes["max_abs_torque"] = (n,)
        for name, shape in shapes.items():
            value = frozen(getattr(self, name), bool if name == "saturated" else float)
            if value.shape != shape:
                raise ValueError(f"Simulation.{name} has shape {value.shape}, expected {shape}")
            object.__setattr__(self, name, value)

    @property
    def integrator(self) -> str:
        """The integrator's name, e.g. ``"bpc(k=4, m=2)"``."""
        s = self.settings
        return "rk4" if s.integrator == "rk4" else f"bpc(k={s.block}, m={s.corrections})"

    @property
    def saturated_fraction(self) -> float:
        """Fraction of samples at which at least one joint's torque was clipped."""
        return float(self.saturated.any(axis=1).mean()) if len(self.t) else 0.0

    def to_dict(self) -> dict:
        """The ``simulation`` key of the result JSON (docs/design.md §8), plain JSON types.

        Beyond §8 it carries the gains, ``saturate``, ``payload`` [kg],
        ``saturated_fraction`` and ``total_time`` [s]. ``block`` and ``corrections`` are null
        for RK4.
        """
        s = self.settings
        is_bpc = s.integrator == "bpc"
        return {
            "integrator": s.integrator,
            "step": float(s.step),
            "block": int(s.block) if is_bpc else None,
            "corrections": int(s.corrections) if is_bpc else None,
            "kp": float(s.kp),
            "kd": float(s.kd),
            "saturate": self.saturate,
            "payload": float(self.payload),
            "t": self.t.tolist(),
            "q": self.q.tolist(),
            "qd": self.qd.tolist(),
            "tau": self.tau.tolist(),
            "hand": self.hand.tolist(),
            "tracking_error": self.tracking_error.tolist(),
            "settling_time": _float_or_none(self.settling_time),
            "max_error_after_settling": _float_or_none(self.max_error_after_settling),
            "max_abs_torque": self.max_abs_torque.tolist(),
            "saturated_fraction": self.saturated_fraction,
            "evaluations": int(self.evaluations),
            "rounds": int(self.rounds),
            "wall_time": float(self.wall_time),
            "total_time": float(self.total_time),
            "real_time_factor": float(self.real_time_factor),
        }

    def summary(self) -> str:
        """A short human-readable report: tracking, torques, saturation, integrator work."""
        robot = self.plan.scenario.robot
        settle = "never" if self.settling_time is None else f"{self.settling_time:.3f} s"
        at = self.plan.settling_time
        planned = "never" if at is None else f"{at:.3f} s"
        worst = self.max_error_after_settling
        error = "n/a" if worst is None else f"{worst * 1e3:.4g} mm"
        target = "part"
        if not self.plan.scenario.tracks_part:
            settle, planned, target = "n/a", "n/a", "planned hand"
        lines = [
            f"simulated       {self.t[-1]:.3f} s with {self.integrator},"
            f" h = {self.settings.step} s, kp = {self.settings.kp:g},"
            f" kd = {self.settings.kd:g}, payload {self.payload:g} kg",
            f"settling time   {settle} (plan: {planned})",
            f"error after t_s {error}",
            f"max error       {self.tracking_error.max() * 1e3:.4g} mm to the {target}",
            f"saturated       {self.saturated_fraction:.1%} of samples"
            + ("" if self.saturate else " (saturation off)"),
            f"work            {self.evaluations} evaluations in {self.rounds} rounds",
            f"wall time       {self.wall_time * 1e3:.2f} ms,"
            f" {self.real_time_factor:.0f}x real time",
            "",
        ]
        width = max(16, 2 + max(len(name) for name in robot.joint_names))
        lines.append(f"{'joint':<{width}}{'peak |tau| [N m]':>18}{'limit':>10}{'ratio':>8}")
        lo, hi = robot.limits.bounds("torque")
        for i, name in enumerate(robot.joint_names):
            limit = max(-lo[i], hi[i])
            ratio = self.max_abs_torque[i] / limit if np.isfinite(limit) else 0.0
            lines.append(
                f"{name:<{width}}{self.max_abs_torque[i]:>18.4f}{limit:>10.4g}{ratio:>8.3f}"
            )
        return "\n".join(lines)


def _float_or_none(value: float | None) -> float | None:
    return None if value is None else float(value)
