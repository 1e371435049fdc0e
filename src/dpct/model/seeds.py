"""IK branches along a line, for ``q0 = "auto"``: which seed postures follow the whole line.

A nonredundant arm reaches a point in a few postures (elbow up or down, wrist flipped, ...).
dpct follows one of them along the line from a seed q0. With ``q0 = "auto"`` it tries
deterministic restarts, spread over the position limits (and an example robot's own seed
posture first), keeps those whose IK follows the whole line without a singularity, a branch
jump or a position limit, merges those that start in the same posture (angles modulo 2π on
joints without position limits), and picks the best conditioned.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dpct.errors import DpctError, IKFailed, Unreachable
from dpct.model.joint_path import build_joint_path
from dpct.model.scenario import Scenario

#: Restarts of the branch search, and samples of the line each branch is followed on.
RESTARTS, SAMPLES = 32, 41


@dataclass(frozen=True, eq=False)
class Branch:
    """One IK branch that follows the whole line.

    Attributes:
        q0: the posture at the line's start, shape (n,) [rad]; a seed that pins the branch.
        max_condition: the largest condition number of the task Jacobian along the line.
    """

    q0: np.ndarray
    max_condition: float


def find_branches(scenario: Scenario) -> tuple[Branch, ...]:
    """The distinct IK branches that follow the scenario's line, best conditioned first."""
    return _attempts(scenario)[0]


def _attempts(scenario: Scenario):
    """:func:`find_branches`, and ``(failure, seed)`` of each seed that did not follow."""
    robot, line = scenario.robot, scenario.line
    lo, hi = robot.limits.bounds("position")
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    rng = np.random.default_rng(0)  # deterministic: the same seeds every run
    seeds = [0.5 * (lo + hi), *rng.uniform(lo, hi, (RESTARTS, robot.n))]
    if robot.posture is not None:
        seeds.insert(0, robot.posture)
    r = np.linspace(0.0, 1.0, SAMPLES)
    found: list[Branch] = []
    failures: list[tuple[IKFailed, np.ndarray]] = []
    for seed in seeds:
        try:
            path = build_joint_path(robot, line, r, seed)
        except IKFailed as e:
            failures.append((e, seed))
            continue
        except DpctError:
            continue
        q0 = path.q[0].copy()
        # a joint without position limits reads the same posture 2π further on
        q0[robot.periodic] = np.remainder(q0[robot.periodic] + np.pi, 2.0 * np.pi) - np.pi
        if any(np.max(np.abs(q0 - b.q0)) < 1e-3 for b in found):
            continue
        found.append(Branch(q0, float(path.condition.max())))
    return tuple(sorted(found, key=lambda b: b.max_condition)), failures


def _partial(scenario: Scenario, failures, count: int = 3) -> str:
    """The start postures of the seeds that got furthest along the line, and how far.

    So that a user whose line no branch follows whole can seed q0 with one of them and
    shorten or move the line to where it goes. "" where no seed's IK solves the start.
    """
    robot, line = scenario.robot, scenario.line
    shown: list[tuple[np.ndarray, float]] = []
    for failure, seed in sorted(failures, key=lambda f: -f[0].r):
        if failure.r <= 0.0:
            break
        try:  # the start posture this seed's IK converged to
            start = build_joint_path(robot, line, np.array([0.0, 0.5 / (SAMPLES - 1)]), seed)
        except DpctError:
            continue
        q0 = start.q[0]
        if any(np.max(np.abs(q0 - q)) < 1e-3 for q, _ in shown):
            continue
        shown.append((q0, failure.r))
        if len(shown) == count:
            break
    return "; ".join(
        f"q0 = [{', '.join(f'{v:.3f}' for v in q)}] follows it to r = {reached:.2f}"
        for q, reached in shown
    )


def resolve_seed(scenario: Scenario, branches=None) -> tuple[Scenario, str | None]:
    """The scenario with ``q0 = "auto"`` replaced by the best branch's posture, and a note.

    Args:
        scenario: the scenario.
        branches: its :func:`find_branches`, when the caller has them already.

    Raises:
        Unreachable: no seed's IK follows the whole line.
    """
    if not scenario.seed_is_auto:
        return scenario, None
    branches = find_branches(scenario) if branches is None else branches
    if not branches:
        _, failures = _attempts(scenario)
        furthest = max(failures, key=lambda f: f[0].r)[0] if failures else None
        if furthest is None:
            raise Unreachable(
                0.0,
                scenario.line.point(0.0),
                f'q0 = "auto": none of {RESTARTS + 1} seed postures follows the whole line on '
                "one IK branch",
                "move the line, or give a seed q0",
            )
        partial = _partial(scenario, failures)
        raise Unreachable(
            furthest.r,
            furthest.point,
            f'q0 = "auto": none of {RESTARTS + 1} seed postures follows the whole line on '
            f"one IK branch; the furthest stops here: {furthest.what}"
            + (f" (the branches that go furthest: {partial})" if partial else ""),
            furthest.fix,
        )
    best = branches[0]
    posture = ", ".join(f"{v:.4f}" for v in best.q0)
    note = (
        f'q0 = "auto" chose the best conditioned of {len(branches)} IK branches (condition '
        f"at most {best.max_condition:.3g}); q0 = [{posture}] pins it"
    )
    return scenario.replace(q0=best.q0), note


@dataclass(frozen=True)
class LockChoice:
    """A joint to lock, measured along the line: whether IK follows it, and how well.

    Attributes:
        lock: the joints locked, by name, at their values [rad or m]: a gripper's, and one
            joint of the arm.
        joint: that arm joint.
        max_condition: the best branch's largest task-Jacobian condition number along the
            line; None where no IK branch follows the whole line.
    """

    lock: dict
    joint: str
    max_condition: float | None


def rank_locks(load, names, extra: int, line_scenario) -> tuple[LockChoice, ...]:
    """Which joint a redundant arm should lock for this line, best first.

    Each candidate is locked at 0 (with a gripper's joints, first) and measured by the
    ``q0 = "auto"`` branch search: the candidates whose IK follows the whole line come
    first, best conditioned first. Only one arm joint too many is ranked (the common
    7-joint arm with a 6-coordinate task); otherwise, nothing.

    Args:
        load: builds the robot with a lock ``{name: value}`` (the user's own locks added).
        names: the arm's joints, the user's locks left out.
        extra: how many joints too many the task leaves.
        line_scenario: builds the scenario's line for a robot (``q0 = "auto"``).
    """
    from dpct.model.robot import is_gripper_joint

    gripper = [name for name in names if is_gripper_joint(name)][:extra]
    if extra - len(gripper) != 1:
        return ()
    held = dict.fromkeys(gripper, 0.0)
    choices = []
    for joint in (name for name in names if name not in gripper):
        lock = {**held, joint: 0.0}
        try:
            scenario = line_scenario(load(lock))
            branches = find_branches(scenario)
        except DpctError:
            continue
        condition = branches[0].max_condition if branches else None
        choices.append(LockChoice(lock, joint, condition))
    return tuple(sorted(choices, key=lambda c: (c.max_condition is None, c.max_condition or 0.0)))
