"""The plan: the DP path on the grid, its true timeline, and its dense trajectory."""

from __future__ import annotations

import functools
import json
import math
import os
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from dpct._version import __version__
from dpct.arrays import frozen
from dpct.atomic import write_text
from dpct.errors import InvalidInput
from dpct.model.joint_path import JointPath
from dpct.model.path_dynamics import PathDynamics
from dpct.model.scenario import Scenario
from dpct.numbers import figures, real_array
from dpct.planning.attempts import Attempt, render
from dpct.planning.dp import EdgeTable
from dpct.planning.grid import Grid
from dpct.planning.motion import Motion
from dpct.planning.trajectory import Trajectory


@dataclass(frozen=True, eq=False)
class Plan:
    """A planned motion along the line, from rest at x_h(t0) or, re-planned, from a state.

    The hand rests at r = 0 until ``dwell``, then follows its nodes: one segment of
    constant r̈ between consecutive nodes, smoothed in time by moving averages over
    ``smoothing`` seconds and half that (:mod:`dpct.planning.motion`) so that r̈ and r⃛ are
    continuous; with ``smoothing = 0`` (``check = "nodes"``) r̈ steps at every node. A
    re-plan (:func:`dpct.replan`) keeps the nodes of the plan it came from up to its splice
    and covers [``start_time``, tf].

    Attributes:
        scenario: the problem.
        path: the joint path, sampled at the columns and the segment middles.
        dynamics: the path dynamics at the same samples.
        grid: the phase-plane grid the DP ran on (a catch by reachable sets: the default
            grid, on which ``rows`` are the rows nearest its speeds at the columns).
        rows: the DP path's row at each column from the one it started at (0 from rest) to
            N1, shape (N1 + 1 − start column,).
        motion: the nodes (r, ṙ and their times from t0) and the smoothing window; its first
            node is when the unsmoothed motion leaves rest, 0.75 ``smoothing`` after the
            smoothed one does.
        tf: end of the plan [s]: the window for tracking, the traverse time for ``time``.
        trajectory: the dense trajectory at the scenario's rate.
        settling_time: first instant after which the hand stays on the part, or None [s].
        cost: J of eq. 23 on the dense, true timeline (the traverse time for ``time``).
        dp_cost: the recursion's own optimum, with the λ term; for a catch by reachable
            sets (:mod:`dpct.planning.catch`), when its nodes reach the part [s].
        weight: the Lagrange weight λ on time that made the plan fit the window [1/s].
        jerk_method: the jerk recursion that ran: ``"pointer"``, ``"exact"`` or ``"none"``.
        attempts: what the planner tried, step by step (:class:`dpct.Attempt`); the
            plan's :attr:`notes` are rendered from them.
        solve_time: wall time of IK, path dynamics and DP [s].
        edge_table: the final grid's edge table (its masks take N1 R² bytes), kept so that
            ``plan(..., reuse=this)`` can skip it; None for a plan built by hand.
        start_time: where the plan's trajectory starts, from t0 [s]: 0 from rest, the
            splice for a re-plan.
        origin: a re-plan's start state, the (q, q̇, q̈) of the plan it came from at
            ``start_time`` [rad, rad/s, rad/s²]; None from rest.
    """

    scenario: Scenario
    path: JointPath
    dynamics: PathDynamics
    grid: Grid
    rows: np.ndarray
    motion: Motion
    tf: float
    trajectory: Trajectory
    settling_time: float | None
    cost: float
    dp_cost: float
    weight: float
    jerk_method: str
    attempts: tuple[Attempt, ...]
    solve_time: float
    edge_table: EdgeTable | None = None
    start_time: float = 0.0
    origin: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def __post_init__(self) -> None:
        rows = frozen(self.rows, np.asarray(self.rows).dtype)
        if rows.ndim != 1 or not 1 <= len(rows) <= self.grid.n1 + 1:
            raise ValueError(
                f"Plan.rows has shape {rows.shape}, expected at most ({self.grid.n1 + 1},)"
            )
        object.__setattr__(self, "rows", rows)

    @property
    def notes(self) -> tuple[str, ...]:
        """What the planner did beyond the plain recursion (e.g. grid refinement), in words.

        Rendered from :attr:`attempts`: each step's notes, and its own steps' where it found
        what the plan is made of.
        """
        return render(self.attempts)

    # ---------------------------------------------------------------- nodes and segments

    @property
    def smoothing(self) -> float:
        """The window w of the first moving average of r(t), the second's w/2 [s]; 0: none."""
        return self.motion.width

    @property
    def dwell(self) -> float:
        """Time at rest from ``start_time`` before moving [s]; 0 for a moving start."""
        return max(self.motion.start - self.start_time, 0.0)

    @property
    def duration(self) -> float:
        """The time from start_time to tf [s]."""
        return float(self.tf) - self.start_time

    @property
    def node_times(self) -> np.ndarray:
        """Node times from t0, shape (K,) [s]."""
        return self.motion.times

    @property
    def node_r(self) -> np.ndarray:
        """x1 at the nodes, shape (K,)."""
        return self.motion.x1

    @property
    def node_rd(self) -> np.ndarray:
        """x2 at the nodes, shape (K,) [1/s]."""
        return self.motion.rd

    @property
    def node_q(self) -> np.ndarray:
        """Joint positions at the nodes, shape (K, n) [rad]."""
        return self.path.at(self.node_r)[0]

    @property
    def node_qd(self) -> np.ndarray:
        """Joint velocities f'(x1) x2 at the nodes, shape (K, n) [rad/s]."""
        return self.path.at(self.node_r)[1] * self.node_rd[:, None]

    @property
    def segment_dt(self) -> np.ndarray:
        """Segment durations, shape (N1,) [s]."""
        return np.diff(self.node_times)

    @property
    def segment_rdd(self) -> np.ndarray:
        """Constant r̈ of each segment, shape (N1,) [1/s^2]."""
        return np.diff(self.node_rd) / self.segment_dt

    @property
    def max_abs_torque(self) -> np.ndarray:
        """Peak |τ| per joint over the checked samples, shape (n,) [N m].

        Those of :attr:`checked`: at the check rate, which an output rate below it would
        miss peaks at.
        """
        return np.abs(self.checked.tau).max(axis=0)

    @functools.cached_property
    def checked(self) -> Trajectory:
        """The plan sampled at the scenario's check rate, as :func:`dpct.verify` checks it.

        The dense trajectory itself where the output rate is the check rate.
        """
        rate = self.scenario.check_rate
        return self.trajectory if rate == self.scenario.rate else self.sample(rate)

    # ---------------------------------------------------------------- sampling

    def path_state(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact r, ṙ, r̈ of the plan at times t from t0 [s], each shaped like t."""
        return self.motion.state(t)[:3]

    def at_time(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint positions, velocities and accelerations at times t, for a controller.

        Args:
            t: a time or an array of K times in [start_time, tf], from t0 [s].

        Returns:
            ``(q [rad], q̇ [rad/s], q̈ [rad/s²])``, each (n,) for a scalar t and (K, n) for K
            times.

        Raises:
            InvalidInput: a time outside [start_time, tf], not finite, or not a number.
        """
        times = real_array(t)
        if times is None:
            raise InvalidInput(
                f"t must be times in seconds, got {t!r}", "Plan.at_time", "give t from t0"
            )
        if times.ndim > 1:
            raise InvalidInput(
                f"t must be a time or a 1-D array of times, got shape {times.shape}",
                "Plan.at_time",
                "give a scalar or K times, shape (K,)",
            )
        flat = times.reshape(-1)
        outside = ~((flat >= self.start_time) & (flat <= self.tf))  # NaN is outside too
        if outside.any():
            bad, start, end = figures(flat[np.flatnonzero(outside)[0]], self.start_time, self.tf)
            raise InvalidInput(
                f"t = {bad} s is outside the plan's [{start}, {end}] s",
                "Plan.at_time",
                "give times within the plan",
            )
        q, qd, qdd = joint_state(self.path, *self.path_state(flat))[:3]
        if times.ndim == 0:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd

    def sample(self, rate: float | None = None) -> Trajectory:
        """Sample the plan densely on [start_time, tf].

        q = f(r(t)) from :meth:`JointPath.at` (the interpolant checked against exact IK);
        q̇ = f' ṙ, q̈ = f' r̈ + f'' ṙ², q⃛ = f' r⃛ + 3 f'' ṙ r̈ + f‴ ṙ³ and
        τ = RNEA(q, q̇, q̈).

        Args:
            rate: samples per second [Hz]; defaults to the scenario's output rate.
        """
        t = sample_times(self.tf, self.scenario.rate if rate is None else rate, self.start_time)
        return sample_path(self.scenario, self.path, t, *self.motion.state(t))

    # ---------------------------------------------------------------- output

    def to_dict(self) -> dict:
        """The result in the schema of docs/design.md §5, plus a ``solver`` key."""
        robot = self.scenario.robot
        traj = self.trajectory
        return {
            "status": "ok",
            "dpct_version": __version__,
            "robot": {
                "urdf": str(robot.urdf) if robot.urdf is not None else None,
                "tip": robot.tip,
                "task": robot.task,
                "joints": list(robot.joint_names),
                "source": robot.source,
                "notes": list(robot.notes),
                "locks": dict(robot.locks),
                "tcp": robot.tcp,
            },
            "scenario": self.scenario.to_dict(),
            "t0": 0.0,
            "start_time": float(self.start_time),
            "tf": float(self.tf),
            "settling_time": self.settling_time,
            "dwell": self.dwell,
            "smoothing": float(self.smoothing),
            "second_window": float(self.motion.second),
            "cost": float(self.cost),
            "solve_time": float(self.solve_time),
            "max_abs_torque": self.max_abs_torque.tolist(),
            "nodes": {
                "t": self.node_times.tolist(),
                "r": self.node_r.tolist(),
                "rd": self.node_rd.tolist(),
                "q": self.node_q.tolist(),
                "qd": self.node_qd.tolist(),
            },
            "trajectory": {
                "rate": float(self.scenario.rate),
                "t": traj.t.tolist(),
                "q": traj.q.tolist(),
                "qd": traj.qd.tolist(),
                "qdd": traj.qdd.tolist(),
                "qddd": traj.qddd.tolist(),
                "tau": traj.tau.tolist(),
                "hand": traj.hand.tolist(),
                "part": traj.part.tolist() if traj.part is not None else None,
            },
            "solver": {
                "grid": {
                    "n1": self.grid.n1,
                    "n2": self.grid.n2,
                    "x2_max": self.grid.x2_max,
                    "final_row": self.grid.final_row,
                    "spacing": self.grid.spacing,
                },
                "check": self.scenario.check,
                "jerk_method": self.jerk_method,
                "time_weight": self.weight,
                "dp_cost": self.dp_cost,
                "notes": list(self.notes),
                "attempts": [attempt.to_dict() for attempt in self.attempts],
            },
        }

    def to_json(self, path: str | os.PathLike | None = None) -> str:
        """Serialise :meth:`to_dict` as JSON; write it to ``path`` when given."""
        text = json.dumps(self.to_dict(), allow_nan=False)
        if path is not None:
            write_text(path, text)
        return text

    def to_ros(self, path: str | os.PathLike | None = None) -> str:
        """The output samples as a ``trajectory_msgs/JointTrajectory`` YAML.

        See :mod:`dpct.planning.ros`.

        Times are from the plan's start; write the text to ``path`` when given. The arm's
        locked joints (``[robot] lock``) follow the planned ones, held at their values with
        no velocity or acceleration, so that an arm controller gets every joint it drives;
        a gripper's (:meth:`Robot.arm_locks`) are left to the gripper's controller.
        """
        from dpct.planning.ros import joint_trajectory_yaml

        traj = self.trajectory
        robot = self.scenario.robot
        held = robot.arm_locks
        q, qd, qdd = traj.q, traj.qd, traj.qdd
        if held:
            values = np.array([value for _, value in held], dtype=float)
            zeros = np.zeros((len(traj.t), len(held)))
            q = np.hstack([q, np.broadcast_to(values, zeros.shape)])
            qd, qdd = np.hstack([qd, zeros]), np.hstack([qdd, zeros])
        names = (*robot.joint_names, *(name for name, _ in held))
        text = joint_trajectory_yaml(names, traj.t - self.start_time, q, qd, qdd)
        if path is not None:
            write_text(path, text)
        return text

    def to_csv(self, path: str | os.PathLike) -> None:
        """Write the dense trajectory as one CSV table with a header row."""
        self.trajectory.write_csv(path)

    def summary(self) -> str:
        """A short human-readable table: settling time, cost, peak torque ratios, timing.

        The ratio of a joint is :func:`peak_ratios` of its torque: 1 means the torque reaches
        one of its bounds. The limit column shows ``min/max`` when the bounds differ in size.
        """
        robot = self.scenario.robot
        width = max(16, 2 + max(len(name) for name in robot.joint_names))
        lines = [robot.describe()]
        if self.scenario.tracks_part:
            settle = "never" if self.settling_time is None else f"{self.settling_time:.3f} s"
            lines += [
                f"window          {self.tf:.3f} s",
                f"settling time   {settle}",
                f"dwell           {self.dwell:.3f} s",
                f"cost J (eq. 23) {self.cost:.6g}",
            ]
        else:
            lines += [f"traverse time   {self.tf:.4f} s"]
        lines += [
            f"solve time      {self.solve_time * 1e3:.1f} ms",
            f"grid            {self.grid.n1} x {self.grid.n2}, x2_max = {self.grid.x2_max:.4g}/s,"
            + (" rows uniform in x2²," if self.grid.spacing == "square" else "")
            + f" jerk: {self.jerk_method}",
            f"{'limits':<16}held on the {self.scenario.check}"
            + (f", smoothed over {self.smoothing:.3g} s" if self.smoothing else ""),
            "",
            f"{'joint':<{width}}{'peak |tau| [N m]':>18}{'limit':>10}{'ratio':>8}",
        ]
        lo, hi = robot.limits.bounds("torque")
        ratios = peak_ratios(self.checked.tau, lo, hi)
        for i, name in enumerate(robot.joint_names):
            limit = f"{hi[i]:.4g}" if lo[i] == -hi[i] else f"{lo[i]:.3g}/{hi[i]:.3g}"
            force = " N" if robot.prismatic[i] else ""  # a prismatic joint's is a force
            lines.append(
                f"{name:<{width}}{self.max_abs_torque[i]:>18.4f}{limit:>10}{ratios[i]:>8.3f}"
                + force
            )
        lines += [f"note: {note}" for note in (*robot.notes, *self.notes)]
        return "\n".join(lines)


def peak_ratios(values, lo, hi) -> np.ndarray:
    """How close values come to their bounds, per joint: 1 means a bound is reached.

    For each joint the ratio is the largest, over the samples, of v / hi (where hi > 0) and
    v / lo (where lo < 0), so each side is measured against its own bound: τ = −0.2 N m
    against bounds [−0.2, 0.5] N m gives 1, not 0.4. An infinite bound contributes 0; a joint
    with no finite bound gets 0.

    Args:
        values: samples per joint, shape (K, n), in the bounds' unit (e.g. τ [N m]).
        lo: lower bounds, shape (n,); −inf disables one.
        hi: upper bounds, shape (n,); inf disables one.

    Returns:
        The ratios, shape (n,) (dimensionless).
    """
    values = np.asarray(values, dtype=float)
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if values.ndim != 2 or lo.shape != (values.shape[1],) or hi.shape != lo.shape:
        raise ValueError(
            f"peak_ratios needs values (K, n) and bounds (n,), got {values.shape}, "
            f"{lo.shape}, {hi.shape}"
        )
    ratios = np.zeros(values.shape[1])
    if values.shape[0] == 0:
        return ratios
    for bound, use in ((hi, hi > 0), (lo, lo < 0)):
        with np.errstate(divide="ignore", invalid="ignore"):
            side = np.where(use, values / np.where(use, bound, 1.0), 0.0).max(axis=0)
        ratios = np.maximum(ratios, side)
    return ratios + 0.0  # no -0.0 from v / -inf


def output_trajectory(scenario: Scenario, path: JointPath, motion: Motion, checked: Trajectory):
    """The samples written out: at the scenario's rate, over the span of ``checked``.

    ``checked`` are the samples at :attr:`Scenario.check_rate`; they serve themselves where
    the two rates agree.
    """
    if scenario.check_rate == scenario.rate:
        return checked
    t = sample_times(float(checked.t[-1]), scenario.rate, float(checked.t[0]))
    return sample_path(scenario, path, t, *motion.state(t))


def sample_times(tf: float, rate: float, start: float = 0.0) -> np.ndarray:
    """Times start + k / rate on [start, tf], with tf itself as the last sample [s]."""
    t = start + np.arange(math.floor((tf - start) * rate + 1e-9) + 1) / float(rate)
    return np.append(t, tf) if tf - t[-1] > 1e-9 else t


def joint_state(path: JointPath, r, rd, rdd):
    """Joint positions f(r), velocities f' ṙ and accelerations f' r̈ + f'' ṙ², at K states.

    Args:
        path: the joint path.
        r: path parameters, shape (K,).
        rd: ṙ, shape (K,) [1/s].
        rdd: r̈, shape (K,) [1/s^2].

    Returns:
        ``(q [rad], q̇ [rad/s], q̈ [rad/s^2], f', f'')``, each (K, n).
    """
    q, f1, f2 = path.at(r)
    return q, f1 * rd[:, None], f1 * rdd[:, None] + f2 * (rd**2)[:, None], f1, f2


def sample_path(scenario: Scenario, path: JointPath, t: np.ndarray, r, rd, rdd, rddd) -> Trajectory:
    """Dense trajectory of a motion r(t) along a joint path.

    Args:
        scenario: the problem (for the part's motion).
        path: the joint path.
        t: times from t0, shape (K,) [s].
        r: the path parameter at t, shape (K,).
        rd: ṙ at t, shape (K,) [1/s].
        rdd: r̈ at t, shape (K,) [1/s^2].
        rddd: r⃛ at t, shape (K,) [1/s^3].
    """
    q, qd, qdd, f1, f2 = joint_state(path, r, rd, rdd)
    qddd = f1 * rddd[:, None] + (3.0 * f2 * (rd * rdd)[:, None]) + path.third(r) * (rd**3)[:, None]
    tau = np.empty_like(q)
    path.robot.batched.inverse(q, qd, qdd, tau)
    # q is f(r) to INTERPOLATION_TOLERANCE, so the tip is on the path to ~1e-9 m (verify
    # checks it by forward kinematics)
    hand = path.line.point(r)
    hand_velocity = path.line.tangent(r) * rd[:, None]
    part = scenario.part_position(t) if scenario.tracks_part else None
    return Trajectory(
        t=t,
        r=r,
        rd=rd,
        rdd=rdd,
        rddd=rddd,
        q=q,
        qd=qd,
        qdd=qdd,
        qddd=qddd,
        tau=tau,
        hand=hand,
        hand_velocity=hand_velocity,
        part=part,
        joint_names=path.robot.joint_names,
    )


def tracking_errors(scenario: Scenario, trajectory: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity errors between hand and part, over the controlled axes.

    Returns:
        ``(|x_h - x_p| (K,) [m], |ẋ_h - ẋ_p| (K,) [m/s])``.
    """
    if trajectory.part is None or not scenario.tracks_part:
        raise ValueError("tracking_errors needs a scenario with a part on a belt")
    axes = [i for i in scenario.robot.task_rows if i < 3]
    position = trajectory.hand[:, axes] - trajectory.part[:, axes]
    velocity = trajectory.hand_velocity[:, axes] - scenario.part_velocity(trajectory.t)[:, axes]
    # column by column: norm(axis=1) of a (K, 3) array is several times slower
    return tuple(np.sqrt(sum(column**2 for column in x.T)) for x in (position, velocity))


def first_settled(t, position, velocity, position_tol: float, velocity_tol: float):
    """First sample time after which both errors stay within tolerance to the end (§2.6).

    Args:
        t: sample times, shape (K,) [s].
        position: |x_h - x_p| at the samples, shape (K,) [m].
        velocity: |ẋ_h - ẋ_p| at the samples, shape (K,) [m/s].
        position_tol: tolerance on position [m].
        velocity_tol: tolerance on velocity [m/s].

    Returns:
        The settling time [s], or None when the last sample is not settled.
    """
    settled = (position <= position_tol) & (velocity <= velocity_tol)
    if not settled[-1]:
        return None
    unsettled = np.flatnonzero(~settled)
    return float(t[unsettled[-1] + 1]) if unsettled.size else float(t[0])


def settling_time(scenario: Scenario, trajectory: Trajectory) -> float | None:
    """First sample time after which, up to tf, the hand stays on the part (docs/design.md §2.6)."""
    position, velocity = tracking_errors(scenario, trajectory)
    return first_settled(
        trajectory.t, position, velocity, scenario.settle_position_tol, scenario.settle_velocity_tol
    )


def tracking_cost(scenario: Scenario, trajectory: Trajectory) -> float:
    """J of eq. 23, Δt Σ (x1 - x̃1)² + (x2 - x̃2)², on the dense samples (Δt = 1 / rate)."""
    t, r, rd = trajectory.t, trajectory.r, trajectory.rd
    part = scenario.part_offset + scenario.part_speed * t
    error = (r - part) ** 2 + (rd - scenario.part_speed) ** 2
    return float(np.sum(error[:-1] * np.diff(t)))


def assemble(
    scenario: Scenario,
    path: JointPath,
    dynamics: PathDynamics,
    grid: Grid,
    rows,
    motion: Motion,
    checked: Trajectory,
    *,
    tf: float,
    dp_cost: float,
    started: float,
    start_time: float = 0.0,
    weight: float = 0.0,
    jerk_method: str = "none",
    attempts: tuple[Attempt, ...] = (),
    edge_table: EdgeTable | None = None,
    origin: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> Plan:
    """The one place a Plan is made of a motion checked on its samples.

    Its trajectory, settling time and cost come from the samples: the tracking cost where
    the scenario tracks a part, the duration from ``start_time`` where it does not (a
    traverse, or a stop); its solve time runs from ``started`` (``time.perf_counter()``).
    """
    tracks = scenario.tracks_part
    trajectory = output_trajectory(scenario, path, motion, checked)
    return Plan(
        scenario=scenario,
        path=path,
        dynamics=dynamics,
        grid=grid,
        rows=rows,
        motion=motion,
        tf=float(tf),
        trajectory=trajectory,
        settling_time=settling_time(scenario, checked) if tracks else None,
        cost=tracking_cost(scenario, checked) if tracks else float(tf - start_time),
        dp_cost=float(dp_cost),
        weight=weight,
        jerk_method=jerk_method,
        attempts=attempts,
        solve_time=time.perf_counter() - started,
        edge_table=edge_table,
        start_time=start_time,
        origin=origin,
    )


def nearest_rows(grid: Grid, motion: Motion, x1: np.ndarray) -> np.ndarray:
    """The grid's row nearest the motion's speed at each column ``x1`` (a plan's rows)."""
    speeds = np.interp(x1, motion.x1, motion.rd)
    return np.abs(grid.x2[None, :] - speeds[:, None]).argmin(axis=1)
