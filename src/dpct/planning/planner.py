"""``plan(scenario)``: IK, path dynamics, the DPCT recursion and the checks around it.

The earliest catch on the samples (``kind = "catch"``, ``check = "samples"``) is not the
DP's: :func:`_catch` finds it by reachable sets (:mod:`dpct.planning.catch`, docs/design.md
§11.3) and holds it on the samples; the DP plans it where that finds none.

What the planner adds to the paper's recursion (docs/design.md §2):

- Time consistency (§2.5). Nodes are timed backward from tf. A path that would have to start
  before t0 is not a plan. When the best path at λ = 0 is too long for the window, the edge
  cost gets a Lagrange weight λ on time, ΔJ + λ Δt, and λ is bisected to the smallest value
  whose optimal path starts at or after t0. A shorter path dwells at rest first, and the
  dwell's cost is part of the root's choice. When even the fastest path is too long, the
  window is too short, and the error says how long it must be.
- Grid refinement (§2.1). When the default grid has no plan, the grid, not the physics, may
  be to blame: the planner tries the exact jerk recursion, then finer x2 rows under a tighter
  x2_max, and says what it did. Only when these fail too does it report the problem
  infeasible, naming the limits whose removal alone would let a path through.
- The time-optimal traverse. The grid top is the highest speed reachable from rest that can
  still stop at the end (a forward–backward pass at the extreme r̈), and the rows are
  doubled until the traverse time changes by less than 0.5 %.
- Dense limits (§2.3). Every sample of the dense trajectory must meet the torque and
  velocity limits. The edge checks cover each segment's ends and middle; if a sample between
  them still exceeds a limit, that limit is tightened by the excess and the plan redone.
- Continuous time (``check = "samples"``, the default). The DP plans under the torque,
  velocity and continuous acceleration limits, without the jerk limit, and its motion is
  smoothed by moving averages over a window w and then w/2 (:mod:`dpct.planning.motion`): r̈ and r⃛
  are then continuous. The DP starts 0.75 w late, so that the smoothed motion leaves rest at
  or after t0, and rides with the part for 0.75 w at the end, so that the smoothed hand is on
  it by tf. w starts at ``SMOOTHING`` and widens until the jerk and the torque rate hold on
  the samples, checked at ``CHECK_RATE`` or the output rate if higher; the torque, velocity
  and acceleration limits are tightened as above where the average passes them. A jerk limit
  therefore costs about 1.5 w in settling time at most, where the grid-bound jerk check of
  ``check = "nodes"`` could delay the catch to the end of the window.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from functools import partial

import numpy as np

from dpct.errors import (
    Blocking,
    DpctError,
    Infeasible,
    InvalidInput,
    InvalidScenario,
    OutOfBudget,
    WindowTooShort,
)
from dpct.limit_kinds import KINDS, named
from dpct.limits import Limits
from dpct.model.joint_path import JointPath, build_joint_path
from dpct.model.path_dynamics import PathDynamics, build_path_dynamics
from dpct.model.scenario import MAX_EDGES, MAX_SAMPLES, Scenario
from dpct.model.seeds import resolve_seed
from dpct.planning import catch, dense, rounds
from dpct.planning.attempts import Attempt, Budget, Log, Outcome, Stage, Step
from dpct.planning.dp import DPSolution, EdgeTable, Tracking
from dpct.planning.dp_timed import solve_timed
from dpct.planning.grid import Grid
from dpct.planning.max_velocity import reachable_speed
from dpct.planning.motion import Motion, lead
from dpct.planning.plan_result import (
    Plan,
    assemble,
    nearest_rows,
    sample_path,
    sample_times,
)

#: Largest number of x2 rows for the O(N1 N2³) exact jerk recursion in ``"auto"`` mode.
EXACT_MAX_ROWS = 121
#: Most edges N1 R² a refined grid may have (its edge table takes one byte per edge).
REFINE_MAX_EDGES = 1.5e8
#: Most edges N1 R² of a grid refined for an earlier catch (a fraction of a second each).
CATCH_MAX_EDGES = 1e7
#: Relative change of the traverse time under which row refinement stops (time mode).
TIME_TOLERANCE = 5e-3
#: The smoothing window w without a jerk or torque-rate limit [s]: r̈ then ramps between
#: the DP's segments in 50 ms, a jerk of at most the spread of q̈ over 50 ms divided by 50 ms.
SMOOTHING = 0.05
#: The narrowest window of a catch [s]: r̈ ramps in 30 ms. A catch pays 0.75 w of settling
#: time for its window (the smoothed hand is on the part 0.75 w after the nodes are), so it
#: smooths no more than this unless its jerk or torque rate limits ask for more.
CATCH_SMOOTHING = 0.02
#: A catch's second window, as a share of its first. A step Δ of r̈ becomes a ramp over
#: (1 + share) w whose jerk peaks at Δ / w: 1.1 w here, against 1.5 w with the default
#: half, is 0.4 w nearer the jerk-limited optimum at every step, and the ramp of r⃛ (over
#: 0.1 w, at least 2 ms) keeps the jerk continuous.
CATCH_SECOND = 0.1
#: Rounds of smoothing and tightening before the planner gives up.
MAX_ROUNDS = 10
#: How far IK's start posture may lie from the seed q0 without a note [rad or m]: a rough
#: seed lands within a few tenths (the examples' within 0.67 rad); one on another branch
#: often moves a joint by more.
SEED_MOVED = 1.0
#: How much wider than the jerk or torque rate ratio asks a catch's window grows: the jerk
#: of the smoothed motion falls about like 1 / w, and each 1 % of w costs the catch 0.75 %.
WIDEN = 1.01
#: A catch's window that holds the jerk and torque rate below this share of their limits
#: on the samples is narrowed once by that share.
NARROW = 0.97


def plan(
    scenario: Scenario,
    *,
    reuse: Plan | None = None,
    start: float = 0.0,
    budget: Budget | None = None,
) -> Plan:
    """Plan the catch-and-track motion (or the time-optimal traverse) of a scenario.

    Args:
        scenario: the problem.
        reuse: an earlier plan on the same arm (same Pinocchio model, tip and task), line,
            seed q0 and n1, whose joint path and path dynamics are reused instead of solving
            the IK again: re-planning when only the part, the belt, the limits or the rows
            change (e.g. at each conveyor encoder update). Its final edge table is reused
            too wherever the grid and the static limits are the same (e.g. a part seen
            later on a belt of the same speed). A DP catch re-plan (``check = "nodes"``)
            stays on the earlier plan's columns (twice n1 where those caught earlier) and
            does not try other columns, so it may catch later than a fresh plan would.
        start: the earliest time the hand may leave rest, from t0 [s]: the plan's
            ``start_time``, where its trajectory begins (a re-plan of an arm still at rest,
            :func:`dpct.replan`). 0 by default.
        budget: a bound on the searches or the wall time (:class:`dpct.Budget`), or None.

    Returns:
        The plan, with its dense trajectory at ``scenario.rate``, and its ``attempts``.

    Raises:
        IKFailed: the line is unreachable, singular or crosses a position limit.
        WindowTooShort: the part leaves the line before the hand can catch it.
        Infeasible: no motion meets the limits; ``blocking`` names the limits that cut the grid.
        InvalidInput: ``reuse`` is a plan of another arm, line, seed or n1.
        OutOfBudget: the budget ran out first.
    """
    log = Log(budget, scenario.source)
    try:
        return planned(scenario, reuse, start, log)
    except Infeasible as e:
        e.attempts = log.attempts
        raise


def planned(scenario: Scenario, reuse: Plan | None, start: float, log: Log) -> Plan:
    """:func:`plan`, its steps recorded in ``log`` (a re-plan's, when it plans from rest).

    A catch runs its candidates in order (:func:`_best_catch`); the plan's attempts are
    the log's when it returns.
    """
    started = time.perf_counter()
    scenario, seed_note = resolve_seed(scenario)
    if seed_note:
        seconds = time.perf_counter() - started
        log.add(Attempt(Stage.SEED, Outcome.DONE, seconds, notes=(seed_note,)))
    start = float(start)
    if not (
        np.isfinite(start) and 0.0 <= start < (scenario.window if scenario.tracks_part else np.inf)
    ):
        raise InvalidInput(
            f"start = {start!r} s is outside the plan's window",
            "plan start",
            "give a start time from t0 within the window",
        )
    columns = _on_reused_columns(scenario, reuse)
    path, dynamics = _path(columns, reuse, log)
    if scenario.objective == "catch":
        result = _best_catch(scenario, columns, path, dynamics, reuse, start, log)
    else:
        result = _plan(columns, path, dynamics, reuse, start, log)
    return dataclasses.replace(
        result,
        scenario=scenario,
        attempts=log.attempts,
        solve_time=time.perf_counter() - started,
    )


def _on_reused_columns(scenario: Scenario, reuse: Plan | None) -> Scenario:
    """The scenario on the columns of the catch plan it reuses.

    A catch plan may have won on twice its scenario's columns (:func:`_earlier_catch`); its
    re-plans plan on those, as :func:`dpct.replan` does, since its joint path is sampled there.
    """
    if (
        reuse is not None
        and scenario.objective == "catch"
        and reuse.scenario.n1 == scenario.n1
        and len(reuse.path.r) == 4 * scenario.n1 + 1
    ):
        return scenario.replace(n1=2 * scenario.n1)
    return scenario


def _best_catch(
    scenario: Scenario,
    columns: Scenario,
    path: JointPath,
    dynamics: PathDynamics,
    reuse: Plan | None,
    start: float,
    log: Log,
) -> Plan:
    """The earliest catch of its candidates, each a step of the log, run in this order.

    1. On the samples, the reachable sets' (:func:`_catch`): where it holds, it is the plan.
    2. The DP's, on ``columns`` (the scenario's, or a reused plan's).
    3. Where that found a plan, the earlier of it and :func:`_earlier_catch`'s candidates.
    4. Where it found none, the tracking plan: its catch, the ride its window allows.

    An IK or input error ends the search at once, as does a spent budget.
    """
    if scenario.check == "samples":
        found = _catch(scenario, path, dynamics, start, log)
        if found is not None:
            return found
    with log.step(Stage.CANDIDATE, grid=(columns.n1, columns.n2), method="dp") as main:
        result = _candidate(main, lambda: _plan(columns, path, dynamics, reuse, start, log))
    if result is not None:
        return _earlier_catch(columns, path, dynamics, result, main, reuse, start, log)
    # Riding with the part longer can leave the smoothing's jerk rounds no path where
    # the tracking plan's own catch still fits: plan that, and say so.
    with log.step(Stage.FALLBACK, method="tracking plan") as step:
        result = _plan(columns.replace(objective="tracking"), path, dynamics, reuse, start, log)
        note = "the catch search found no plan; this is the tracking plan's catch"
        step.end(Outcome.KEPT, notes=(note,))
    return result


def _candidate(step: Step, run: Callable[[], Plan], drops: type[DpctError] = Infeasible):
    """``run()``, a candidate's plan, its step ended KEPT; or None, DROPPED, on a ``drops``.

    Any other error, and a spent budget, ends the search.
    """
    try:
        result = run()
    except OutOfBudget:
        raise
    except drops as e:
        step.end(Outcome.DROPPED, detail=str(e))
        return None
    step.end(Outcome.KEPT)
    return result


def _earlier_catch(
    scenario: Scenario,
    path: JointPath,
    dynamics: PathDynamics,
    result: Plan,
    kept: Step,
    reuse: Plan | None,
    start: float,
    log: Log,
) -> Plan:
    """The earliest of the catch plan and two other candidates, each planned in full.

    - Twice the columns: the catch lands on a column, so it may come up to half a column
      earlier (not with the jerk (25) on the grid, whose rows would have to grow like n1²).
    - On the samples, the scenario's tracking plan: the longest ride changes speed hardest,
      so the jerk limit may widen its smoothing window more than the gentler tracking
      path's, and the window's ramps can give back more than the longer ride gained.

    A candidate that comes earlier is KEPT, and the one it beat (``kept`` first) DROPPED.
    ``path`` and ``dynamics`` are the scenario's, which the tracking plan shares.
    """
    candidates: list[tuple[Scenario, Plan | None, str, str]] = []
    grid_jerk = scenario.check == "nodes" and scenario.robot.limits.has("jerk")
    finer = scenario.replace(n1=2 * scenario.n1)
    if reuse is None and not grid_jerk and finer.n1 * (finer.n2 + 1) ** 2 <= MAX_EDGES:
        note = f"planned the catch on {finer.n1} columns too, where it came earlier"
        candidates.append((finer, None, "dp", note))  # its plan's grid says what it ran on
    if scenario.check == "samples" and result.smoothing > SMOOTHING:
        note = (
            f"the tracking plan, smoothed over {{w:.3g}} s rather than {result.smoothing:.3g} s, "
            "caught earlier than the longest ride"
        )
        candidates.append((scenario.replace(objective="tracking"), reuse, "tracking plan", note))
    for candidate, earlier, method, note in candidates:
        with log.step(Stage.CANDIDATE, grid=(candidate.n1, candidate.n2), method=method) as step:
            run = partial(_plan_on, candidate, path, dynamics, earlier, start, log)
            other = _candidate(step, run, DpctError)
            if other is None:
                continue
            if other.settling_time is not None and (
                result.settling_time is None or other.settling_time < result.settling_time
            ):
                step.end(Outcome.KEPT, notes=(note.format(w=other.smoothing),))
                kept.end(Outcome.DROPPED, detail=f"settles at {result.settling_time} s, later")
                result, kept = dataclasses.replace(other, scenario=scenario), step
            else:
                step.end(Outcome.DROPPED, detail=f"settles at {other.settling_time} s, no earlier")
    return result


def _plan_on(
    scenario: Scenario,
    path: JointPath,
    dynamics: PathDynamics,
    reuse: Plan | None,
    start: float,
    log: Log,
) -> Plan:
    """:func:`_plan`, on the joint path given where it has the scenario's columns."""
    if len(path.r) != 2 * scenario.n1 + 1:
        path, dynamics = _path(scenario, reuse, log)
    return _plan(scenario, path, dynamics, reuse, start, log)


def _path(scenario: Scenario, reuse: Plan | None, log: Log) -> tuple[JointPath, PathDynamics]:
    """The joint path and path dynamics (an earlier plan's where reused): the PATH step."""
    robot = scenario.robot
    with log.step(Stage.PATH) as step:
        notes = []
        if scenario.orientation is not None and robot.task_rows[-1] < 3:
            notes.append(
                f"hand.orientation is not held: task {robot.task!r} controls no rotation, so "
                "the hand turns as the arm's posture makes it"
            )
        if reuse is None:
            r = np.linspace(0.0, 1.0, 2 * scenario.n1 + 1)
            path = build_joint_path(robot, scenario.line, r, scenario.seed)
            dynamics = build_path_dynamics(path)
            seed = scenario.seed
            if seed is not None and np.max(np.abs(path.q[0] - seed)) > SEED_MOVED:
                start = ", ".join(f"{v:.3f}" for v in path.q[0])
                notes.append(
                    f"IK from the seed q0 settled {np.max(np.abs(path.q[0] - seed)):.3g} rad "
                    f"from it at the line's start, at [{start}]: the plan follows that "
                    "posture's branch; if it is not the one wanted, give q0 closer to it, or "
                    'q0 = "auto" for the best conditioned branch'
                )
        else:
            _check_reuse(scenario, reuse)
            path, dynamics = reuse.path, reuse.dynamics
            notes.append("reused the joint path and path dynamics of an earlier plan")
        _check_holding_torque(scenario, dynamics)
        step.end(Outcome.DONE, notes=tuple(notes))
    return path, dynamics


def _catch(
    scenario: Scenario, path: JointPath, dynamics: PathDynamics, start: float, log: Log
) -> Plan | None:
    """The earliest catch by reachable sets (:mod:`dpct.planning.catch`), held on the samples.

    Each round (a REACHABLE_SETS step) finds the earliest catch on the limits as tightened
    so far, smooths it over the window w and checks it on the samples. A torque, velocity
    or acceleration sample over its limit narrows that limit at the nodes the sample
    averages over, and only there; a jerk or torque rate over its limit widens w by the
    ratio.

    Returns:
        The plan, or None when no catch held within the rounds (the DP then plans, and
        diagnoses); the CANDIDATE step says which.
    """
    started = time.perf_counter()
    limits = scenario.robot.limits
    base = catch.stages(dynamics, limits)
    factors: dict[str, np.ndarray] = {}
    width, widened, tightened = CATCH_SMOOTHING, 0, 0
    # the window estimated from the nodes (catch.window) is trusted until the samples have
    # had their say; a window the samples find too wide is narrowed once by their ratio
    best, estimated = None, True
    with log.step(Stage.CANDIDATE, method="reachable sets") as candidate:
        for _ in range(MAX_ROUNDS):
            with log.step(Stage.REACHABLE_SETS) as step:
                delay = lead(width, CATCH_SECOND)
                try:
                    found = catch.earliest(
                        base,
                        scenario.part_offset,
                        scenario.part_speed,
                        catch.Start(time=start + delay),
                        1.0 - scenario.part_speed * delay,
                    )
                except catch.NoCatch as e:
                    step.end(Outcome.NO_PATH, detail=e.reason)
                    if best is not None:
                        break
                    why = f"the reachable-set catch found none ({e.reason}); the DP planned"
                    candidate.end(Outcome.DROPPED, notes=(why,))
                    return None
                if estimated:
                    need = catch.window(found, dynamics, limits, width)
                    if need > width * (1.0 + 1e-6):  # too narrow for the jerk: widen first
                        step.end(Outcome.OVER, detail=f"the jerk needs a {need:.3g} s window")
                        width = need
                        widened += 1
                        continue
                motion = Motion(found.r, found.rd, found.times, width, CATCH_SECOND)
                checked, excess, ratio = dense.sample_check(scenario, path, motion, start)
                if dense.holds(excess, ratio):
                    step.end(Outcome.FOUND)
                    best = (found, motion, checked)
                    if not (estimated and width > CATCH_SMOOTHING and ratio < NARROW):
                        break
                    estimated, width = False, max(CATCH_SMOOTHING, width * ratio * WIDEN)
                    continue
                step.end(Outcome.OVER)
                if best is not None:  # the narrower window did not hold: keep the wider one
                    break
                if excess:
                    factors = catch.tightened(factors, base, motion, checked, limits, excess)
                    base = catch.stages(dynamics, limits, factors)
                    tightened += 1
                if ratio > 1.0 + dense.TOLERANCE:
                    width *= ratio * WIDEN
                    widened += 1
        if best is None:
            why = (
                f"the reachable-set catch still passed a limit on the samples after "
                f"{MAX_ROUNDS} rounds; the DP planned"
            )
            candidate.end(Outcome.DROPPED, notes=(why,))
            return None
        found, motion, checked = best
        width = motion.width
        candidate.end(
            Outcome.KEPT,
            notes=(
                f"the earliest catch by reachable sets, at r = {found.position:.5f}"
                + (f", the limits narrowed locally {tightened} times" if tightened else "")
                + (
                    f", the smoothing window widened {widened} times to {width:.3g} s"
                    if widened
                    else ""
                ),
            ),
        )
    grid = _default_grid(scenario, dynamics, limits)
    rows = nearest_rows(grid, motion, grid.x1)
    return assemble(
        scenario, path, dynamics, grid, rows, motion, checked,
        tf=scenario.window, dp_cost=found.time, started=started, start_time=start,
    )  # fmt: skip


@dataclasses.dataclass(frozen=True)
class _Context:
    """What a DP solve needs, carried through its steps instead of loose arguments.

    Attributes:
        scenario: the problem (its check, timing and jerk method).
        path: the joint path.
        dynamics: the path dynamics.
        limits: the limits the DP plans under (the scenario's, tightened, or jerk-free).
        tracking: the part on a clock from ``start`` (and delayed by the smoothing's lead
            inside a round), or None for a traverse.
        known: an edge table to reuse where its grid and limits fit (an earlier plan's, or
            the last round's), or None.
        ride: how long before tf the path must already ride with the part [s].
        start: the earliest time the hand may leave rest, from t0 [s].
        log: where the steps are recorded, under the budget.
    """

    scenario: Scenario
    path: JointPath
    dynamics: PathDynamics
    limits: Limits
    tracking: Tracking | None
    known: EdgeTable | None
    log: Log
    ride: float = 0.0
    start: float = 0.0

    def replace(self, **changes) -> _Context:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)


def _plan(
    scenario: Scenario,
    path: JointPath,
    dynamics: PathDynamics,
    reuse: Plan | None,
    start: float,
    log: Log,
) -> Plan:
    """The DP's plan on the scenario's own grid, from its joint path and path dynamics."""
    started = time.perf_counter()
    limits = scenario.robot.limits
    known = reuse.edge_table if reuse is not None else None
    tracking = (
        Tracking(scenario.part_offset, scenario.part_speed, scenario.window, scenario.edge_cost)
        if scenario.tracks_part
        else None
    )
    if start and tracking is not None:  # plan on a clock from ``start``, then shift it back
        tracking = tracking.delayed(start)
    context = _Context(scenario, path, dynamics, limits, tracking, known, log, start=start)
    if scenario.check == "nodes":
        found = _rounds(context, 0.0)
    else:
        found = None
        # the jerk and torque rate met by the smoothing window alone, not on the grid
        with log.step(Stage.SMOOTHING) as step:
            try:
                found = _rounds(context.replace(limits=limits.without("jerk")), SMOOTHING)
            except Infeasible as e:
                if not limits.has("jerk"):
                    raise
                # A wide window costs 0.75 w at the start, which a tight window may not
                # have: bound the jerk between the DP's segments too, then smooth over a
                # short window.
                note = (
                    f"smoothing alone did not fit ({e.what}); the DP also bounded the jerk "
                    "between its segments (25)"
                )
                step.end(Outcome.FAILED, detail=str(e), notes=(note,))
            else:
                step.end(Outcome.FOUND)
        if found is None:
            with log.step(Stage.SEGMENT_JERK) as step:
                found = _rounds(context, SMOOTHING)
                step.end(Outcome.FOUND)
    grid, table, solution, motion, checked = found
    if known is not None and table.base.masks is known.base.masks:
        note = "reused the earlier plan's edge table (same grid and static limits)"
        log.add(Attempt(Stage.REUSE, Outcome.DONE, notes=(note,)))
    return assemble(
        scenario, path, dynamics, grid, solution.rows, motion, checked,
        tf=float(checked.t[-1]), dp_cost=solution.cost, started=started, start_time=start,
        weight=solution.weight, jerk_method=solution.jerk_method, edge_table=table,
    )  # fmt: skip


def _rounds(context: _Context, width: float):
    """Solve, smooth over ``width`` and check on the samples until every limit holds.

    The rounds are :func:`rounds.held`'s, each a ROUND step, under :class:`_Smoothing`.

    Returns:
        ``(grid, edge table, solution, motion, checked samples)``.
    """
    return rounds.held(context.log, Stage.ROUND, _Smoothing(context, width), MAX_ROUNDS).value[:5]


class _Smoothing:
    """The plan's rounds: the DP's solve, smoothed over the window w, on its samples.

    ``context.tracking`` is on a clock from ``context.start`` [s] (the part delayed that
    long), the motion and its samples on the t0 clock. A round that finds a torque,
    velocity or (smoothed) acceleration sample over its limit tightens that limit in the
    DP by the excess; one that finds the jerk or torque rate over its limit widens the
    window by the ratio. With ``width = 0`` (``check = "nodes"``) the motion is not smoothed
    and only torque and velocity are checked so. Each round reuses the last one's table
    where its grid and limits fit.
    """

    def __init__(self, context: _Context, width: float) -> None:
        self.context, self.width, self.smooth = context, width, width > 0.0
        self.limits, self.table = context.limits, context.known
        self.widened: dict = {}  # the (kind, joint) rate limits that widened w, by ratio

    def propose(self) -> rounds.Proposal:
        """The DP's motion under the limits so far, smoothed over w, and its samples."""
        context, width = self.context, self.width
        scenario, tracking, start = context.scenario, context.tracking, context.start
        delay = lead(width)  # the smoothed motion leaves rest that long before the DP's
        late = tracking.delayed(delay) if tracking is not None else None
        try:  # riding with the part as long at the end, the smoothed hand is on it at tf
            grid, table, solution = _solve(
                context.replace(limits=self.limits, tracking=late, known=self.table, ride=delay)
            )
        except WindowTooShort as e:
            raise WindowTooShort(
                scenario.window, e.needed + delay, scenario.source, e.blocking, e.grids
            ) from None
        except Infeasible as e:
            if not self.widened:
                raise
            raise _too_smooth(scenario, self.widened, width) from e
        self.table = table
        motion = Motion(grid.x1, grid.x2[solution.rows], solution.times + delay + start, width)
        tf = float(start + tracking.window if tracking else motion.end)
        if (tf - start) * scenario.check_rate > MAX_SAMPLES:
            raise InvalidScenario(
                "output.rate",
                f"the {tf - start:.4g} s plan at {scenario.check_rate:.4g} Hz makes more "
                f"than {MAX_SAMPLES:.0e} dense samples",
                "lower the rate",
                scenario.source,
            )
        t = sample_times(tf, scenario.check_rate, start)
        checked = sample_path(scenario, context.path, t, *motion.state(t))
        limits = scenario.robot.limits
        ratios = dense.rate_ratios(checked, limits) if self.smooth else {}
        return rounds.Proposal(
            (grid, table, solution, motion, checked, ratios),
            dense.excess(checked, limits, self.smooth),
            max(ratios.values(), default=0.0),
            {"grid": (grid.n1, grid.n2), "weight": solution.weight},
        )

    def adjust(self, proposal: rounds.Proposal) -> tuple[str, ...]:
        """Tighten the limits a sample passed, widen w for the jerk and torque rate."""
        names = self.context.scenario.robot.joint_names
        excess, ratio, ratios = proposal.excess, proposal.ratio, proposal.value[5]
        notes = []
        for key, value in ratios.items():
            if value > 1.0 + dense.TOLERANCE:
                self.widened[key] = max(self.widened.get(key, 0.0), value)
        if excess:
            self.limits = dense.tighten(self.limits, excess)
            notes.append(
                "tightened "
                + ", ".join(f"{names[j]} {kind} by {e:.2e}" for (kind, j), e in excess.items())
                + " after a dense sample exceeded it"
                + (" in the smoothed motion" if self.smooth else " between segment checks")
            )
        if ratio > 1.0 + dense.TOLERANCE:
            width = self.width
            notes.append(
                f"widened the smoothing window from {width:.3g} s to "
                f"{width * ratio * 1.05:.3g} s for the jerk and torque rate limits "
                f"({ratio:.3g} times them at {width:.3g} s)"
            )
            self.width *= ratio * 1.05
        return tuple(notes)

    def exhausted(self, last: rounds.Proposal) -> Infeasible:
        """The limits the last round still passed."""
        if last.ratio > 1.0 + dense.TOLERANCE:  # the rates, which the smoothing window meets
            kinds = [k for k in KINDS if k.rate_of]
        else:  # the table's kinds that the samples hold with or without smoothing
            kinds = [k for k in KINDS if k.dp == "table" and not k.smoothed]
        over = " or ".join(kind.label for kind in kinds)
        return Infeasible(
            f"the dense trajectory still exceeds a {over} limit after {MAX_ROUNDS} rounds of "
            "smoothing and tightening",
            self.context.scenario.source,
            'relax the jerk and torque rate limits, slow the belt, or use check = "nodes"',
            [Blocking(kind.name) for kind in kinds],
        )


def _too_smooth(scenario: Scenario, widened: dict, width: float) -> Infeasible:
    """The jerk and torque rate limits that widened the smoothing window past every path.

    Args:
        scenario: the problem.
        widened: each (kind, joint) that was over its limit on the samples, with its
            largest ratio to the limit.
        width: the smoothing window they called for [s].
    """
    names = scenario.robot.joint_names
    order = sorted(widened, key=lambda key: -widened[key])
    found = {kind for kind, _ in widened}
    kinds = " and ".join(k.label for k in KINDS if k.rate_of and k.name in found)
    kind, j = order[0]
    return Infeasible(
        f"the {kinds} limits widen the smoothing window to {width:.3g} s, and no path fits "
        f"the window so smoothed ({names[j]} {kind.replace('_', ' ')} up to "
        f"{widened[order[0]]:.3g} times its limit)",
        scenario.source,
        f"relax the {kinds} limits, slow the belt, or start the part further upstream",
        [Blocking(kind, names[j]) for kind, j in order],
    )


# -------------------------------------------------------------------- checks


def reusable(scenario: Scenario, earlier: Plan) -> bool:
    """Whether ``plan(scenario, reuse=earlier)`` may reuse the earlier plan's joint path.

    It may when both have the same Pinocchio model (object), tip, task, line (or path, the
    same segments from the same start and orientation), seed q0 and n1.
    """
    robot, other = scenario.robot, earlier.scenario.robot
    line, old = scenario.line, earlier.path.line
    seed, old_seed = scenario.seed, earlier.scenario.seed
    same_path = (
        np.array_equal(line.start, old.start)
        and np.array_equal(line.end, old.end)
        and np.array_equal(line.rotation_at(0.0), old.rotation_at(0.0))
        and scenario.hand_path == earlier.scenario.hand_path
    )
    return bool(
        robot.model is other.model
        and (robot.tip, robot.task) == (other.tip, other.task)
        and same_path
        and len(earlier.path.r) == 2 * scenario.n1 + 1
        and (seed is None) == (old_seed is None)
        and (seed is None or old_seed is None or np.array_equal(seed, old_seed))
    )


def _check_reuse(scenario: Scenario, earlier: Plan) -> None:
    if not reusable(scenario, earlier):
        raise InvalidInput(
            "the plan to reuse is for another arm, line, seed q0 or n1",
            scenario.source,
            "reuse only a plan whose scenario differs in the part, belt, limits or rows; "
            "or plan without reuse",
        )


def _check_holding_torque(scenario: Scenario, dynamics: PathDynamics) -> None:
    """The hand rests at x_h(t0) before t0, so g(q(0)) must be within the torque limits."""
    lo, hi = scenario.robot.limits.bounds("torque")
    holding = dynamics.c[0]
    over = np.flatnonzero((holding < lo) | (holding > hi))
    if over.size:
        j = int(over[0])
        name = scenario.robot.joint_names[j]
        limit = hi[j] if holding[j] > hi[j] else lo[j]
        raise Infeasible(
            f"holding the arm at rest at the line's start needs {holding[j]:.4g} N m on "
            f"{name}, beyond its torque limit {limit:.4g} N m",
            f"r = 0, hand at {tuple(round(float(v), 4) for v in scenario.hand_start)} m",
            "raise the torque limit or move the line where gravity loads the arm less",
            [Blocking("torque", name)],
        )


# -------------------------------------------------------------------- solving


def _default_grid(scenario: Scenario, dynamics: PathDynamics, limits: Limits) -> Grid:
    if scenario.tracks_part:
        top = scenario.x2_max if scenario.x2_max is not None else 2.0 * scenario.part_speed
        if top <= scenario.part_speed * (1 + 1.0 / scenario.n2):
            raise InvalidScenario(
                "grid.x2_max",
                f"x2_max = {top:.4g}/s does not exceed the part speed "
                f"x̃2 = {scenario.part_speed:.4g}/s by a row",
                "raise x2_max (the default is twice the part speed)",
                scenario.source,
            )
        return Grid.tracking(scenario.n1, scenario.n2, top, scenario.part_speed)
    x2_max = scenario.x2_max
    if x2_max is None:
        # The highest speed a traverse can reach: rows above it would be wasted.
        top = float(np.max(reachable_speed(dynamics, limits)))
        if not np.isfinite(top):
            raise InvalidScenario(
                "grid.x2_max",
                "no torque, velocity or acceleration limit bounds the path speed, so the "
                "time-optimal traverse has no grid top",
                "give grid.x2_max or a finite limit",
                scenario.source,
            )
        x2_max = 1.05 * top
    return Grid.traverse(scenario.n1, scenario.n2, x2_max)


def _table(context: _Context, grid: Grid) -> EdgeTable:
    """The edge table of a grid under the context's limits: its known one where it fits.

    It rides with the part for ``context.ride`` [s] before tf.
    """
    known, limits, check = context.known, context.limits, context.scenario.check
    columns = _ride_columns(grid, context.ride)
    if known is not None and known.fits(grid, limits, check):
        table = known if known.limits is limits else known.with_limits(limits)
        return table.riding(columns)
    return EdgeTable(context.dynamics, grid, limits, check).riding(columns)


def _ride_columns(grid: Grid, ride: float) -> int:
    """The columns a path at the part's speed covers in ``ride`` [s], rounded up."""
    speed = grid.x2[grid.final_row]
    return int(np.ceil(ride * speed / grid.dx1 - 1e-9)) if ride > 0 else 0


def _earliest_catch(
    table: EdgeTable, tracking: Tracking, method: str, hint: int | None = None
) -> EdgeTable:
    """The table restricted to ride with the part over the most columns a path can.

    A path that rides on the final row over the last m columns is on the part from
    tf − m Δx1 / x̃2: the catch. Riding more columns only removes paths, so the largest m
    whose fastest path still starts at or after t0 is found by bisection (:func:`longest_fit`,
    from ``hint``: an earlier plan's ride). ``table`` already rides as long as the smoothing
    needs; with no path even so (the tracking path's search, without a hint, says so), it is
    returned as it is. The tries ride in the recursion, without a copy of the masks (the
    exact jerk recursion makes one per try, not kept); only the table returned keeps its own.
    """

    def fits(columns: int) -> int | None:
        fastest = table.solve(None, 0.0, method, ride=columns)
        return columns if fastest is not None and fastest.times[-1] <= tracking.window else None

    if hint is None:  # the tracking path's ride: most often the catch's, or next to it
        path = table.solve(tracking, 0.0, method)
        if path is None:  # no path rides even the least: none rides longer
            return table
        off = np.flatnonzero(path.rows != table.grid.final_row)
        hint = int(len(path.rows) - 1 - off[-1]) if len(off) else None
    found = longest_fit(fits, table.ride, table.grid.n1 - 1, hint=hint)  # column 0 leaves rest
    return table if found is None else table.riding(found[0])


def longest_fit(fits, low: int, high: int, value=None, hint: int | None = None):
    """The largest m in [low, high] that ``fits``, and what ``fits(m)`` returned.

    ``fits(m)`` returns a value, or None where m does not fit; fitting must be monotone (all
    below a fit fit too). ``value`` is what ``fits(low)`` returned when the caller knows that
    low fits; None has low tried, after the hint and its neighbour, either of which fitting
    says that low does too. A ``hint``, a likely answer (an earlier plan's), is tried first,
    then one on from it if it fits or one back if not; the rest is bisected. An earlier plan's
    answer is most often the answer again, or next to it. A hint outside [low, high] is
    ignored; with high < low the answer is low.

    Returns:
        ``(m, value)``, or None when low does not fit.
    """
    known = value is not None
    top = high + 1  # does not fit
    if hint is not None and low <= hint < top:
        found = value if hint == low and known else fits(hint)
        if found is not None:
            low, value, known, probe = hint, found, True, hint + 1
        elif hint == low:
            return None
        else:
            top, probe = hint, hint - 1
        if low < probe < top:
            found = fits(probe)
            if found is not None:
                low, value, known = probe, found, True
            else:
                top = probe
    if not known:
        value = fits(low)
        if value is None:
            return None
    while top - low > 1:
        middle = (low + top) // 2
        found = fits(middle)
        if found is not None:
            low, value = middle, found
        else:
            top = middle
    return low, value


def _refine_rows(grid: Grid, table, solution, measure, finer, max_edges: float, keep_ties: bool):
    """Double the grid's rows while its motion's time comes 0.5 % earlier or more.

    Rounding the speed down to a row at every column makes the grid's motion slower than
    the true optimum, by an amount that scales with N1 / N2: a traverse takes longer, and
    the fastest path from rest reaches the part's speed a column or more later than the
    physical bound. More rows shrink it.

    Args:
        grid: the grid to start from.
        table: its edge table.
        solution: its solution.
        measure: ``(table, solution) -> time`` [s]: a traverse's duration, a catch's instant.
        finer: ``(rows, table) -> (grid, table, solution)`` on that many rows, given the
            current table, or None where no path fits (a ROWS step each).
        max_edges: the most edges N1 R² a refined grid may have.
        keep_ties: take a finer grid that is no faster (a traverse does; a catch keeps the
            coarser one).
    """
    rows, best = len(grid.x2), measure(table, solution)
    while grid.n1 * (2 * (rows - 1) + 1) ** 2 <= max_edges:
        rows = 2 * (rows - 1) + 1
        found = finer(rows, table)
        if found is None:
            break
        time_ = measure(found[1], found[2])
        if time_ >= best and not keep_ties:
            break
        gain, best = best - time_, time_
        grid, table, solution = found
        if gain <= TIME_TOLERANCE * best:
            break
    return grid, table, solution


def _finer_traverse(context: _Context, method: str, rows: int, table: EdgeTable):
    """:func:`_refine_rows`'s step for a traverse: the fastest path on ``rows`` rows."""
    grid = table.grid
    fine = Grid.traverse(grid.n1, rows - 1, grid.x2_max)
    with context.log.step(Stage.ROWS, grid=(fine.n1, fine.n2), method=method) as step:
        fine_table = _table(context, fine)
        found = fine_table.solve(None, 0.0, method)
        step.end(Outcome.NO_PATH if found is None else Outcome.FOUND)
    return None if found is None else (fine, fine_table, found)


def _finer_catch(context: _Context, rows: int, table: EdgeTable):
    """:func:`_refine_rows`'s step for a catch: the earliest catch on ``rows`` rows."""
    grid, tracking = table.grid, context.tracking
    assert tracking is not None  # a catch tracks its part
    fine = Grid.tracking(grid.n1, rows - 1, grid.x2_max, tracking.speed)
    with context.log.step(Stage.ROWS, grid=(fine.n1, fine.n2), method="pointer") as step:
        fine_table = _earliest_catch(_table(context, fine), tracking, "pointer", hint=table.ride)
        fit = _fit_window(fine_table, tracking, "pointer", context.scenario.timing)
        step.end(fit.outcome, needed=fit.needed)
    return None if fit.solution is None else (fine, fine_table, fit.solution)


def _solve(context: _Context) -> tuple[Grid, EdgeTable, DPSolution]:
    """Solve on the default grid; when it has no plan, refine the x2 rows before giving up.

    A coarse grid can block a feasible problem (docs/design.md §2.1): near speed x2 a one-row change
    of speed over one column needs r̈ ≈ (2β + 1) δ² / (2 Δx1), which torque or jerk limits may
    forbid. So when the default grid has no plan, the planner tries the exact jerk recursion
    (small grids), then finer rows, uniform in x2² so that r̈ takes the same steps at every
    speed: as many as :func:`_jerk_rows` says the jerk limit needs when a jerk-free plan
    shows how fast the hand goes (and under a tighter x2_max), else twice the rows, and 1.5
    times more after each grid without a plan.

    Each grid and method tried is a step (GRID, ROWS, JERK_FREE) of the round it runs in,
    and where none plans, the diagnosis reads them.

    Returns:
        ``(grid, edge table, solution)`` of the plan found.
    """
    scenario, dynamics, limits, tracking, log = (
        context.scenario, context.dynamics, context.limits, context.tracking, context.log
    )  # fmt: skip
    grid = _default_grid(scenario, dynamics, limits)
    table = _table(context, grid)
    jerk = limits.has("jerk")
    method = scenario.jerk_method if jerk else "pointer"
    catch = scenario.objective == "catch"
    methods = (
        [method]
        if method != "auto"
        else ["pointer"] + (["exact"] if len(grid.x2) <= EXACT_MAX_ROWS else [])
    )
    for name in methods:
        with log.step(Stage.GRID, grid=(grid.n1, grid.n2), method=name) as step:
            if catch and name == methods[0]:
                assert tracking is not None  # a catch tracks its part
                known = context.known
                hint = known.ride if known is not None and known.grid.n1 == grid.n1 else None
                table = _earliest_catch(
                    table, tracking, "pointer" if method == "auto" else method, hint
                )
            # after the pointer recursion has failed here, the exact one most likely fails too
            fit = _fit_window(
                table, tracking, name, scenario.timing, fastest_first=name != methods[0]
            )
            step.end(fit.outcome, needed=fit.needed)
            if fit.solution is None:
                continue
            grid, table, solution, notes = _refined(context, grid, table, fit.solution, name)
            if name != methods[0]:
                notes = (
                    f"the pointer-based jerk recursion found no path on the {grid.n1} x "
                    f"{grid.n2} grid; the exact one did",
                    *notes,
                )
            step.end(Outcome.FOUND, weight=solution.weight, notes=notes)
            return grid, table, solution
    return _on_finer_rows(context, grid, table, method)


def _refined(context: _Context, grid: Grid, table: EdgeTable, solution: DPSolution, name: str):
    """A path found on the default grid, on finer rows where they make it faster.

    A traverse refines while its time changes by 0.5 % or more, a catch while it comes
    0.5 % earlier (not by the exact recursion, which costs N1 R³).

    Returns:
        ``(grid, table, solution, notes)``.
    """
    tracking, notes = context.tracking, []
    if name == "exact":
        return grid, table, solution, ()
    if tracking is None:
        fine, table, solution = _refine_rows(
            grid, table, solution, lambda _, found: float(found.times[-1]),
            partial(_finer_traverse, context, name), REFINE_MAX_EDGES, keep_ties=True,
        )  # fmt: skip
        if fine is not grid:
            notes.append(
                f"refined the x2 rows from {grid.n2} to {fine.n2} until the traverse "
                f"time changed by less than {TIME_TOLERANCE:.1%}"
            )
        grid = fine
    elif context.scenario.objective == "catch":
        fine, table, solution = _refine_rows(
            grid, table, solution,
            lambda at, _: tracking.window - at.ride * at.grid.dx1 / tracking.speed,
            partial(_finer_catch, context), CATCH_MAX_EDGES, keep_ties=False,
        )  # fmt: skip
        if fine is not grid:
            notes.append(
                f"refined the x2 rows from {grid.n2} to {fine.n2} until the catch came "
                f"less than {TIME_TOLERANCE:.1%} earlier"
            )
        grid = fine
    return grid, table, solution, tuple(notes)


def _on_finer_rows(context: _Context, grid: Grid, table: EdgeTable, method: str):
    """Finer rows, uniform in x2², after the default grid found no plan (ROWS steps).

    As many rows as :func:`_jerk_rows` says the jerk limit needs where a jerk-free plan
    shows how fast the hand goes (and under a tighter x2_max), else twice the rows, and
    1.5 times more after each grid without a plan.

    Returns:
        ``(grid, edge table, solution)``.

    Raises:
        Infeasible, WindowTooShort: no grid had a plan (:func:`_diagnosis`).
    """
    scenario, dynamics, limits, tracking, log = (
        context.scenario, context.dynamics, context.limits, context.tracking, context.log
    )  # fmt: skip
    jerk, catch = limits.has("jerk"), scenario.objective == "catch"
    free = _jerk_free(context, table) if jerk else None  # it sets a tighter grid top
    speed = tracking.speed if tracking else 0.0
    x2_max = grid.x2_max if free is None else max(1.2 * speed, 1.1 * grid.x2[free.rows].max())
    rows = 2 * grid.n2 + 1
    if free is not None:
        peak = max(speed, float(grid.x2[free.rows].max()))
        rows = max(rows, _jerk_rows(dynamics, limits, grid.dx1, peak, x2_max))
    # Finer rows, uniform in x2², run the pointer recursion: the exact one costs N1 R³. A
    # scenario that asks for the exact recursion gets it, on its own grid only.
    fine = grid
    while method != "exact" and grid.n1 * rows**2 <= REFINE_MAX_EDGES:
        fine = (
            Grid.tracking(grid.n1, rows - 1, x2_max, speed, "square")
            if tracking
            else Grid.traverse(grid.n1, rows - 1, x2_max, "square")
        )
        under = f"under x2_max = {fine.x2_max:.4g}/s"
        with log.step(Stage.ROWS, grid=(fine.n1, fine.n2), method="pointer", detail=under) as step:
            table = _table(context, fine)
            if catch:  # the coarser grid had no path, so no ride to start from
                assert tracking is not None
                table = _earliest_catch(table, tracking, "pointer")
            fit = _fit_window(table, tracking, "pointer", scenario.timing)
            if fit.solution is not None:
                note = (
                    f"the {grid.n1} x {grid.n2} grid had no plan; refined the x2 rows to "
                    f"{fine.n2}, uniform in x2², {under}"
                )
                step.end(Outcome.FOUND, weight=fit.solution.weight, notes=(note,))
                return fine, table, fit.solution
            step.end(fit.outcome, needed=fit.needed)
        rows = (3 * rows) // 2
    if jerk and free is None and fine is not grid:  # does the finest grid plan without jerk?
        free = _jerk_free(context, table)
    raise _diagnosis(context, log.current(), grid, fine, method)


def _jerk_free(context: _Context, table: EdgeTable) -> DPSolution | None:
    """The JERK_FREE step: a path on the table without the jerk limit, or None."""
    with context.log.step(Stage.JERK_FREE, grid=(table.grid.n1, table.grid.n2)) as step:
        free = _fit_window(
            table.with_limits(context.limits.without("jerk")), context.tracking, "pointer"
        )
        step.end(free.outcome, method="pointer", needed=free.needed)
    return free.solution


def _diagnosis(context: _Context, steps, grid: Grid, fine: Grid, method: str) -> Infeasible:
    """Why :func:`_solve` found no plan, read from its steps: the grids and what each found.

    Args:
        context: the solve's context.
        steps: the solve's steps (its round's, so far).
        grid: the default grid.
        fine: the finest grid tried (``grid`` where none finer was).
        method: the scenario's jerk method.
    """
    scenario, tracking = context.scenario, context.tracking
    grids = [s for s in steps if s.stage in (Stage.GRID, Stage.ROWS)]
    durations = [s.needed for s in grids if s.outcome is Outcome.TOO_SLOW]
    window = tracking.window if tracking is not None else np.inf  # too slow: a part's
    methods = [s.method for s in steps if s.stage is Stage.GRID]
    tried = [f"{grid.n1} x {grid.n2} ({', '.join(methods)})"] + [
        f"{s.grid[0]} x {s.grid[1]} {s.detail}" for s in steps if s.stage is Stage.ROWS
    ]
    if any(s.stage is Stage.JERK_FREE and s.outcome is Outcome.FOUND for s in steps):
        # Without the jerk limit there is a plan: the jerk limit or the grid blocks. A
        # one-row speed change over a column changes r̈ by about (2β + 1) δ² / (2 Δx1) in a
        # segment of Δx1 / x2, so the rows needed for a jerk limit grow like N1².
        return Infeasible(
            "the jerk limit cuts every path on every grid tried, though plans exist without it"
            if not durations
            else f"with the jerk limit the fastest catch found takes {min(durations):.3f} s, "
            f"longer than the {window:.3f} s window, though plans exist without it",
            f"{scenario.source}; grids tried: " + "; ".join(tried),
            "relax the jerk limit, lengthen the line, or use fewer columns (grid.n1): the rows "
            "a jerk limit needs grow like n1 squared"
            + ("; jerk_method = 'auto' would refine the rows" if method == "exact" else ""),
            [Blocking("jerk")],
        )
    if durations:
        sizes = f"{grid.n1} x {grid.n2}" + (f" to {fine.n1} x {fine.n2}" if len(tried) > 1 else "")
        return WindowTooShort(window, min(durations), scenario.source, grids=sizes)
    # the finest grid tried: a limit that blocks the default grid's rows alone may not
    return _infeasible(scenario, context.dynamics, fine, context.limits, tracking)


def _jerk_rows(
    dynamics: PathDynamics, limits: Limits, dx1: float, speed: float, x2_max: float
) -> int:
    """Rows, uniform in x2² up to x2_max, fine enough for the jerk limit at a path speed.

    On such rows an edge's r̈ = Δ(x2²) / (2 Δx1) moves in steps of ε = Δ(x2²) / (2 Δx1) at
    every speed. Near the path speed v a segment lasts about Δx1 / v, so a one-step change
    of r̈ from one segment to the next changes joint i's acceleration (24) by about
    |f'_i| ε, a jerk of |f'_i| ε v / Δx1, which must not exceed the limit J_i: that needs
    Δ(x2²) <= 2 J_i Δx1² / (|f'_i| v), i.e. x2_max² / Δ(x2²) rows.

    Args:
        dynamics: the path dynamics (for f').
        limits: the limits, with a jerk limit.
        dx1: the column spacing Δx1.
        speed: the path speed v where the hand must change speed smoothly [1/s].
        x2_max: the top row [1/s].
    """
    lo, hi = limits.bounds("jerk")
    bound = np.minimum(-lo, hi)
    f1 = np.max(np.abs(dynamics.path.dq), axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.nan_to_num(f1 / bound, nan=0.0, posinf=np.inf)
    rows = float(np.max(ratio)) * speed * x2_max**2 / (2.0 * dx1**2)
    return int(np.ceil(min(rows, 1e9))) + 1


@dataclasses.dataclass(frozen=True)
class _Fit:
    """What :func:`_fit_window` found.

    Attributes:
        solution: the path, or None.
        needed: where paths exist but the fastest is longer than the window, its duration
            [s]; else None.
    """

    solution: DPSolution | None
    needed: float | None = None

    @property
    def outcome(self) -> Outcome:
        """FOUND, TOO_SLOW (the fastest path needs ``needed``) or NO_PATH."""
        if self.solution is not None:
            return Outcome.FOUND
        return Outcome.NO_PATH if self.needed is None else Outcome.TOO_SLOW


def _fit_window(
    table: EdgeTable,
    tracking: Tracking | None,
    method: str,
    timing: str = "node",
    fastest_first: bool = False,
) -> _Fit:
    """The optimal path that starts at or after t0, with λ bisected when needed (§2.5).

    With ``timing = "state"`` the recursion carries time in its state and drops every path
    that would start before t0 itself, so no λ is needed. ``fastest_first`` solves for the
    fastest path first, which saves the λ = 0 solve when even that path is too long (the
    likely outcome where another recursion has already failed on this grid) and costs one
    more solve when a plan fits at λ = 0.
    """
    if tracking is None:
        return _Fit(table.solve(None, 0.0, method))

    def fastest_path() -> _Fit:  # the time-optimal path to the final node, if it fits
        fastest = table.solve(None, 0.0, method)
        if fastest is None:
            return _Fit(None)
        duration = float(fastest.times[-1] - fastest.times[0])
        return _Fit(fastest) if duration <= tracking.window else _Fit(None, duration)

    early = fastest_first and timing != "state"
    if early:
        fastest = fastest_path()
        if fastest.solution is None:
            return fastest
    if timing == "state":
        try:
            solution = solve_timed(table, tracking)
        except ValueError as e:  # too many time bins for the window
            raise InvalidScenario(
                "grid.timing",
                f"timing = 'state' cannot run here: {e}",
                'use timing = "node" or a coarser grid',
            ) from e
    else:
        solution = table.solve(tracking, 0.0, method)
    if solution is not None:
        return _Fit(solution)
    if not early:
        fastest = fastest_path()
        if fastest.solution is None:
            return fastest
    assert fastest.solution is not None  # it fits the window
    return _Fit(_weighted(table, tracking, method, fastest.solution))


def _weighted(table: EdgeTable, tracking: Tracking, method: str, fastest: DPSolution):
    """The optimal path at the smallest λ whose path starts at or after t0 (§2.5).

    λ grows by 4 from 10⁻³ until a path fits, then is bisected to 0.1 %. Where none fits
    at any λ, only time counts: the ``fastest`` path itself, started late.
    """
    low, high = 0.0, 1e-3
    best = table.solve(tracking, high, method)
    while best is None and high < 1e9:
        low, high = high, high * 4.0
        best = table.solve(tracking, high, method)
    if best is None:
        shift = tracking.window - fastest.times[-1]
        return DPSolution(fastest.rows, fastest.times + shift, np.inf, np.inf, fastest.jerk_method)
    for _ in range(40):
        if high - low <= 1e-3 * high:
            break
        middle = 0.5 * (low + high)
        trial = table.solve(tracking, middle, method)
        if trial is None:
            low = middle
        else:
            high, best = middle, trial
    return best


def _infeasible(scenario, dynamics, grid, limits, tracking) -> Infeasible:
    """Name the limits whose removal alone lets a path reach the final node.

    For tracking, a limit that keeps the hand below the belt speed in steady state up to the
    end of the line blocks for certain: the hand must ride with the part at r = 1.
    """
    names = scenario.robot.joint_names
    if tracking is not None:
        from dpct.planning.analysis import path_belt_speed, speed_limits

        at_end = [s for s in speed_limits(scenario, dynamics) if s.interval[1] >= 1.0 - 1e-9]
        if at_end:
            belt = path_belt_speed(scenario)
            slowest = min(s.end_speed for s in at_end)
            fix = (
                "raise that torque limit, or move the line where gravity loads the arm less"
                if slowest <= 0.0
                else f"slow the belt below {slowest:.3g} m/s, or move the line to where the arm "
                "can ride with it"
            )
            return Infeasible(
                "; ".join(s.describe(belt) for s in at_end),
                f"{scenario.source}, the end of the line",
                fix + " (dpct check shows where)",
                [Blocking(s.kind, s.joint) for s in at_end],
                at_end,
            )

    def reachable(relaxed: Limits) -> bool:
        table = EdgeTable(dynamics, grid, relaxed, scenario.check)
        return table.solve(None, 0.0, "pointer") is not None

    blocking = []
    held = [k.name for k in KINDS if k.dp]  # the kinds the DP holds, whose removal may help
    for kind in held:
        if not limits.has(kind) or not reachable(limits.without(kind)):
            continue
        joints = [j for j in range(limits.n) if reachable(limits.without(kind, j))]
        blocking += [Blocking(kind, names[j]) for j in joints] or [Blocking(kind)]
    final = "the part's speed" if tracking else "rest"
    fix = "relax the named limits, slow the belt, or lengthen the line"
    if blocking:
        what = f"no motion along the line reaches {final} at the end within " + " and ".join(
            _describe(b, limits, scenario.robot) for b in blocking
        )
    else:  # no one kind blocks alone: which two do together?
        kinds = [k for k in held if limits.has(k)]
        pairs = [
            (a, b)
            for i, a in enumerate(kinds)
            for b in kinds[i + 1 :]
            if reachable(limits.without(a).without(b))
        ]
        if pairs:
            together = "; ".join(f"the {a} and {b} limits" for a, b in pairs)
            what = (
                f"no motion along the line reaches {final} at the end: no one kind of limit "
                f"blocks alone, but without {together} together a path exists"
            )
            a, b = pairs[0]
            fix = f"relax the {a} and {b} limits together, slow the belt, or lengthen the line"
            blocking = [
                Blocking(k) for k in sorted({k for pair in pairs for k in pair}, key=kinds.index)
            ]
        else:
            what = (
                f"no motion along the line reaches {final} at the end: the limits together "
                "cut every path, and no two kinds of them alone"
            )
            fix = "relax the limits, slow the belt, or lengthen the line"
            blocking = [Blocking(k) for k in kinds]
    return Infeasible(what, f"{scenario.source}, grid {grid.n1} x {grid.n2}", fix, blocking)


def _describe(blocking: Blocking, limits: Limits, robot) -> str:
    kind = blocking.kind
    if blocking.joint is not None:
        j = robot.joint_names.index(blocking.joint)
        hi = limits.bounds(kind)[1][j]
        return (
            f"the {blocking.joint} {kind} limit {hi:.4g} {named(kind).unit_on(robot.prismatic[j])}"
        )
    return f"the {kind} limits"
