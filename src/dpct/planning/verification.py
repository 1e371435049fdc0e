"""``verify(plan)``: an independent re-check of a plan (docs/design.md §7).

It uses its own Pinocchio data and calls, not the planner's: forward kinematics, Jacobians
and RNEA on the plan's dense samples, and the discrete forms (24)–(25) on its nodes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from dpct.limit_kinds import ACCELERATION, JERK, KINDS, TORQUE_RATE, LimitKind
from dpct.model.line import Line

if TYPE_CHECKING:
    from dpct.planning.plan_result import Plan

#: Distance from the line, and orientation error, that a plan may show [m], [rad].
ON_LINE = 1e-6
#: Relative round-off allowed on limits and on RNEA.
RELATIVE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Check:
    """One verification check.

    Attributes:
        name: what is checked.
        passed: whether it holds.
        worst: the worst value seen (an error, or a fraction of a limit).
        bound: what the worst value is held to.
        margin: ``bound - worst``; negative when the check fails.
        unit: the unit of worst, bound and margin.
        detail: where the worst value is.
    """

    name: str
    passed: bool
    worst: float
    bound: float
    margin: float
    unit: str
    detail: str = ""


@dataclass(frozen=True)
class VerificationReport:
    """The checks of :func:`verify`, each with its worst margin."""

    checks: tuple[Check, ...]

    @property
    def ok(self) -> bool:
        """Whether every check passed."""
        return all(check.passed for check in self.checks)

    @property
    def failures(self) -> tuple[Check, ...]:
        """The checks that failed."""
        return tuple(check for check in self.checks if not check.passed)

    def __getitem__(self, name: str) -> Check:
        for check in self.checks:
            if check.name == name:
                return check
        raise KeyError(name)

    def __str__(self) -> str:
        lines = [f"{'check':<34}{'worst':>12}{'bound':>12}{'margin':>12}  unit      ok"]
        for c in self.checks:
            lines.append(
                f"{c.name:<34}{c.worst:>12.4g}{c.bound:>12.4g}{c.margin:>12.4g}  {c.unit:<9} "
                f"{'yes' if c.passed else 'NO  ' + c.detail}"
            )
        return "\n".join(lines)


def _check(name, worst, bound, unit, detail="") -> Check:
    worst, bound = float(worst), float(bound)
    return Check(name, bool(worst <= bound), worst, bound, bound - worst, unit, detail)


def verify(plan: Plan) -> VerificationReport:
    """Re-check a plan independently of the solver.

    Checks: the hand stays on the line with the fixed orientation; it starts at rest at
    x_h(t0); τ equals RNEA(q, q̇, q̈); q̇ is the derivative of q; the torque, velocity and
    position limits hold on every dense sample; and, for tracking, the hand settles on the
    part and stays within the tolerances from the settling time to tf. With ``check =
    "samples"`` the samples are taken at ``CHECK_RATE`` at least; the motion also starts
    with q̈ = 0, q̈ is the derivative of q̇, and the acceleration, the jerk (both q⃛ and the
    finite differences of q̈) and the torque rate (finite differences of τ) hold on every
    sample. With ``check = "nodes"`` the acceleration and jerk hold in the paper's discrete
    forms (24)–(25) on the nodes instead, and the torque rate in :func:`node_torque_rate`'s.

    Args:
        plan: a :class:`~dpct.planning.plan_result.Plan`.

    Returns:
        The report; ``report.ok`` tells whether every check passed.
    """
    scenario = plan.scenario
    robot = scenario.robot
    model = robot.model
    data = model.createData()
    samples = scenario.check == "samples"
    traj = plan.checked
    line = scenario.line
    rows = list(robot.task_rows)
    rotation_axes = [i - 3 for i in rows if i >= 3]
    joints = tuple(zip(robot.joint_names, robot.prismatic, strict=True))
    size = len(traj.t)

    hand = np.empty((size, 3))
    hand_velocity = np.empty((size, 3))
    rotation_error = np.zeros(size)
    tau = np.empty_like(traj.tau)
    frame = robot.tip_id
    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    orientations = line.rotation_at(traj.r)
    for k in range(size):
        q, qd = traj.q[k], traj.qd[k]
        pin.forwardKinematics(model, data, q, qd)
        placement = pin.updateFramePlacement(model, data, frame)
        hand[k] = placement.translation
        hand_velocity[k] = pin.getFrameVelocity(model, data, frame, world).linear
        if rotation_axes:
            error = pin.log3(placement.rotation @ orientations[k].T)
            rotation_error[k] = np.abs(error[rotation_axes]).max()
        tau[k] = pin.rnea(model, data, q, qd, traj.qdd[k])
    checks = []

    # The hand on the line (or the path) in all three coordinates, controlled or not (it
    # must meet the part), with the line's fixed orientation (the path's at r(t)).
    checks += _on_path_checks(line, hand, traj)
    if rotation_axes:
        k = int(np.argmax(rotation_error))
        checks.append(
            _check(
                "hand orientation fixed" if isinstance(line, Line) else "hand orientation at r(t)",
                rotation_error[k],
                ON_LINE,
                "rad",
                f"t = {traj.t[k]:.3f} s",
            )
        )

    if plan.origin is None:  # from rest at x_h(t0)
        start_error = np.linalg.norm(hand[0] - line.start)
        checks.append(_check("starts at x_h(t0)", start_error, ON_LINE, "m"))
        checks.append(_check("starts at rest", np.abs(traj.qd[0]).max(), 1e-12, "rad/s"))
        if samples:
            checks.append(_check("starts with qdd = 0", np.abs(traj.qdd[0]).max(), 1e-9, "rad/s^2"))
        checks.append(_check("starts at t0 or later", -plan.dwell, 0.0, "s"))
    else:  # a re-plan: from the state of the plan it came from, at its start time
        q, qd, qdd = plan.origin
        at = f"t = {traj.t[0]:.6g} s"
        checks.append(
            _check("starts at the splice time", abs(traj.t[0] - plan.start_time), 1e-12, "s", at)
        )
        for name, value, units in (("q", q, "rad"), ("qd", qd, "rad/s"), ("qdd", qdd, "rad/s^2")):
            error = np.abs(getattr(traj, name)[0] - value).max()
            checks.append(_check(f"starts from the splice state ({name})", error, 1e-9, units, at))

    # Dynamics: τ = RNEA(q, q̇, q̈), and q̇ = dq/dt.
    scale = np.maximum(np.abs(tau).max(axis=0), 1e-12)
    error = (np.abs(traj.tau - tau) / scale).max()
    checks.append(_check("tau = RNEA(q, qd, qdd)", error, RELATIVE_TOLERANCE, "relative"))
    if size >= 3:
        dt = np.diff(traj.t)
        central = (traj.q[2:] - traj.q[:-2]) / (dt[1:] + dt[:-1])[:, None]
        # Central differences are exact to O(dt^2) where q̈ is smooth, and within
        # dt/2 max|q̈| across a jump of r̈ at a node.
        allowed = 0.5 * dt.max() * np.abs(traj.qdd).max() + 1e-9
        worst = np.abs(central - traj.qd[1:-1]).max()
        checks.append(_check("qd = dq/dt", worst, allowed, "rad/s"))
        if samples:  # q̈ is continuous, its derivative q⃛ bounded (steps only)
            central = (traj.qd[2:] - traj.qd[:-2]) / (dt[1:] + dt[:-1])[:, None]
            allowed = 0.5 * dt.max() * np.abs(traj.qddd).max() + 1e-9
            worst = np.abs(central - traj.qdd[1:-1]).max()
            checks.append(_check("qdd = dqd/dt", worst, allowed, "rad/s^2"))

    checks += _limit_checks(plan, traj, tau, joints, model, data)
    return VerificationReport(tuple(checks + _tracking_checks(plan, traj, hand, hand_velocity)))


def _on_path_checks(line, hand: np.ndarray, traj) -> list[Check]:
    """The hand on the line, and at r(t) along it; on a curved path, at p(r(t)).

    Args:
        line: the scenario's :class:`~dpct.model.line.Line` or hand path.
        hand: the hand's positions by forward kinematics (K, 3) [m].
        traj: the samples, with their r.
    """
    if not isinstance(line, Line):
        miss = np.linalg.norm(hand - line.point(traj.r), axis=1)
        k = int(np.argmax(miss))
        return [_check("hand on the path at r(t)", miss[k], ON_LINE, "m", f"t = {traj.t[k]:.3f} s")]
    offset = hand - line.start
    direction = line.direction
    across = offset - np.outer(offset @ direction, direction)
    distance = np.linalg.norm(across, axis=1)
    k = int(np.argmax(distance))
    checks = [_check("hand on the line", distance[k], ON_LINE, "m", f"t = {traj.t[k]:.3f} s")]
    along = np.abs(offset @ direction / line.length - traj.r)
    k = int(np.argmax(along))
    at = f"t = {traj.t[k]:.3f} s"
    checks.append(_check("hand at r(t) along the line", along[k] * line.length, ON_LINE, "m", at))
    return checks


def _limit_checks(plan: Plan, traj, tau: np.ndarray, joints, model, data) -> list[Check]:
    """Every kind of limit on every dense sample, against RNEA's torques ``tau``.

    With check = "nodes", the kinds that have a discrete form on the nodes are checked in
    that form instead, after the others.
    """
    samples = plan.scenario.check == "samples"
    limits = plan.scenario.robot.limits
    if not samples:
        times = plan.node_times
        acceleration, jerk = node_forms(plan.node_r, plan.node_rd, times, plan.path)
        # (the planner refuses a torque rate limit with check = "nodes", so only a plan
        # built around it can fail the torque rate's form)
        rate = node_torque_rate(model, data, plan.node_r, plan.node_rd, times, plan.path)
        on_nodes = {ACCELERATION: acceleration, JERK: jerk, TORQUE_RATE: rate}
    recomputed = dataclasses.replace(traj, tau=tau)  # the smoothed rates: of RNEA's torques
    checks = []
    for kind in sorted(KINDS, key=lambda kind: kind.smoothed):
        bounds = limits.bounds(kind.name)
        if kind.smoothed and not samples:
            checks.append(
                _limit_check(kind, on_nodes[kind], bounds, joints, times[:-1], kind.node_form)
            )
            continue
        for form in kind.forms:
            values = form.of(recomputed if kind.smoothed else traj)
            checks.append(_limit_check(kind, values, bounds, joints, form.at(traj.t), form.label))
    return checks


def node_forms(r, rd, times, path) -> tuple[np.ndarray, np.ndarray]:
    """The paper's discrete acceleration (24) and jerk (25) of nodes, each (K - 1, n).

    (24) is the change of the node velocities f'(r) ṙ over each segment's time; (25) the
    change of (24) from one segment to the next over the mean of their times, from rest
    (zero acceleration) before the first.

    Args:
        r: the nodes' path parameters, (K,).
        rd: their path speeds, (K,) [1/s].
        times: their times, (K,) [s].
        path: the joint path.
    """
    qd = path.at(np.asarray(r, dtype=float))[1] * np.asarray(rd, dtype=float)[:, None]
    dt = np.diff(times)
    acceleration = np.diff(qd, axis=0) / dt[:, None]
    previous = np.vstack([np.zeros((1, qd.shape[1])), acceleration[:-1]])
    spacing = 0.5 * (np.concatenate([[dt[0]], dt[:-1]]) + dt)
    return acceleration, (acceleration - previous) / spacing[:, None]


def node_torque_rate(model, data, r, rd, times, path) -> np.ndarray:
    """The discrete torque rate of nodes, (K - 1, n) [N m/s], in the manner of (24)–(25).

    Node k's torque is RNEA(q_k, q̇_k, a_k), with a_k the acceleration (24) of the segment
    that leaves it; the rate is its change from one node to the next over the time of the
    segment between them, from rest (the holding torque g(q_0)) over the first segment. The
    final node, which no segment leaves, has no torque of its own.

    Args:
        model: the Pinocchio model.
        data: Pinocchio data of the model, used as scratch.
        r: the nodes' path parameters, (K,).
        rd: their path speeds, (K,) [1/s].
        times: their times, (K,) [s].
        path: the joint path.
    """
    q, dq = path.at(np.asarray(r, dtype=float))[:2]
    qd = dq * np.asarray(rd, dtype=float)[:, None]
    acceleration = node_forms(r, rd, times, path)[0]
    tau = np.empty((len(acceleration) + 1, q.shape[1]))
    tau[0] = pin.rnea(model, data, q[0], np.zeros_like(qd[0]), np.zeros_like(qd[0]))
    for k, a in enumerate(acceleration):
        tau[k + 1] = pin.rnea(model, data, q[k], qd[k], a)
    return np.diff(tau, axis=0) / np.diff(times)[:, None]


def _tracking_checks(plan, traj, hand, hand_velocity) -> list[Check]:
    """For tracking: the hand settles on the part and stays on it from then to tf."""
    scenario = plan.scenario
    position_axes = [i for i in scenario.robot.task_rows if i < 3]
    checks = []
    if scenario.tracks_part:
        part = scenario.part_position(traj.t)
        position = np.linalg.norm((hand - part)[:, position_axes], axis=1)
        velocity = np.linalg.norm(
            (hand_velocity - scenario.part_velocity(traj.t))[:, position_axes], axis=1
        )
        settled = plan.settling_time is not None
        checks.append(
            _check(
                "hand settles on the part",
                0.0 if settled else 1.0,
                0.0,
                "",
                "" if settled else "the hand never settles",
            )
        )
        after = traj.t >= (plan.settling_time if settled else traj.t[-1])
        # the planner settles on the line's kinematics, this re-check on forward kinematics:
        # an error at the tolerance itself may differ between them by round-off
        slack = 1.0 + RELATIVE_TOLERANCE
        checks.append(
            _check(
                "position error after settling",
                position[after].max(),
                scenario.settle_position_tol * slack,
                "m",
            )
        )
        checks.append(
            _check(
                "velocity error after settling",
                velocity[after].max(),
                scenario.settle_velocity_tol * slack,
                "m/s",
            )
        )
    return checks


def _limit_check(kind: LimitKind, values, bounds, joints, times, form) -> Check:
    """Worst fraction of a limit used, over samples and joints; 1 is the limit.

    ``joints``: (name, prismatic) of each joint, for the message's unit.
    """
    lo, hi = bounds
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.maximum(
            np.where(values > 0, values / hi, 0), np.where(values < 0, values / lo, 0)
        )
    ratio = np.nan_to_num(ratio, nan=0.0)
    if ratio.size == 0 or not np.any(np.isfinite(lo) | np.isfinite(hi)):
        return Check(f"{kind.name} limits {form}", True, 0.0, 1.0, 1.0, "of limit", "no limit")
    k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    detail = (
        f"{joints[j][0]} at t = {times[k]:.3f} s: {values[k, j]:.6g} {kind.unit_on(joints[j][1])} "
        f"against [{lo[j]:.6g}, {hi[j]:.6g}]"
    )
    return _check(
        f"{kind.name} limits {form}", ratio[k, j], 1.0 + RELATIVE_TOLERANCE, "of limit", detail
    )
