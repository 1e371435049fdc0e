"""Re-planning from a moving state (:func:`replan`), and stopping (:func:`stop`).

**The splice.** A plan's r(t) is its unsmoothed nodes averaged over [t − 0.75 w, t + 0.75 w]
(:mod:`dpct.planning.motion`). A re-plan at t keeps those nodes up to the anchor t + 0.75 w and
goes on from the unsmoothed state there, r and ṙ exactly. The same average of the joined nodes then
equals the old motion at every instant up to t, with its r̈ and r⃛, and is C² after it: the old
nodes between t and the anchor are the jerk history that the smoothed motion needs. With
``check = "nodes"`` (w = 0) the anchor is the first node at or after t, so that the discrete
forms (24)–(25) see whole segments.

**The route.** The first segment runs from the anchor state, at constant r̈, to each row of
the first column a quarter column or more past it (:class:`_Start`). From there a forward
recursion (:meth:`EdgeTable.forward`) labels every node with the least cost to come and its
true time on the t0 clock; the backward recursion (:meth:`EdgeTable.tails`) gives every node
its optimal tail, timed back from tf. A label (α, β) meets a tail (α + 2h, γ) through
(α + h, v): the two runs last 2hΔx1/(x2_β + v) + 2hΔx1/(v + x2_γ), which falls monotonically
to 0 as v grows, so one v makes them end exactly when the tail leaves (:meth:`EdgeTable.meet`):
no dwell, no rounding of the start state. The least-cost meeting that meets the limits is
taken, runs of h = 1, 2 or 4 columns first, then (at the first λ) of 8. Where none does, λ
moves away from 0 (it changes which label and which tail each node keeps): the
predecessor's λ first, then the sign that hurries the hand when the part now arrives
sooner; a loop may try only a share of that ladder per re-plan (``tries``, ``retry``). The
catch objective bisects the longest ride with the part.

**Its table.** While the belt keeps its speed, the plan's edge table serves. A new speed
moves the table's nearest row to it and re-checks only that row's edges, from the first
column on (:meth:`EdgeTable.with_row`); where no row can move there, it builds a table of
fewer rows (the same step, up to the speeds a re-plan uses).

**Stopping.** :func:`stop` keeps the nodes up to the anchor likewise, then decelerates at the
largest rate the torque and acceleration limits allow (scaled back where a dense sample
objects), with r̈ ramped from the old motion's at the jerk limit's pace, to rest on the line.

**A belt that (nearly) stops.** When the observed belt speed is below
:data:`STOPPED_SPEED` or the settling velocity tolerance (the slowest belt a scenario takes,
docs/design.md §2.8), or the part would take more than :data:`HORIZON` seconds to reach
``hand.end``, :func:`replan` returns :func:`stop`'s plan with a note: the hand comes to rest
on the line. A stop plan has no part, so nothing re-plans it: a belt that starts again needs
a new plan from the rest state, and :func:`dpct.track` ends its run at the stop.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import time

import numpy as np
from numpy.typing import ArrayLike

from dpct.errors import Blocking, Infeasible, InvalidInput, InvalidScenario, WindowTooShort
from dpct.limits import Limits
from dpct.model.conveyor import Conveyor
from dpct.model.line import Line
from dpct.model.scenario import Scenario
from dpct.numbers import figures, is_count, is_number, real_array
from dpct.planning import catch, dense, jerk_catch, planner, rounds
from dpct.planning.attempts import Budget, Log, Outcome, Stage
from dpct.planning.dp import LONG_HALVES, MEET_REACH, EdgeTable, Tracking, edge_cost
from dpct.planning.grid import Grid
from dpct.planning.max_velocity import max_velocity_curve
from dpct.planning.motion import Motion
from dpct.planning.plan_result import (
    Plan,
    assemble,
    nearest_rows,
    output_trajectory,
    peak_ratios,
    sample_path,
    sample_times,
    settling_time,
    tracking_cost,
)
from dpct.planning.verification import node_forms

#: How far an observed part may lie off the line before it is refused [m].
OFF_LINE = 5e-3
#: How far the observed belt velocity may point off the line [rad] (1°).
BELT_ANGLE = math.radians(1.0)
#: Below this belt speed [m/s] the belt counts as stopped: the hand stops too.
STOPPED_SPEED = 1e-4
#: A part that would take longer than this to reach hand.end counts as stopped too [s].
HORIZON = 10.0
#: Rounds of tightening before a re-plan gives up.
MAX_ROUNDS = 8
#: Rounds of the averaged hand's re-catch, each with the bounds the samples narrowed.
AVERAGED_ROUNDS = 4
#: Passes that narrow its bounds to the stretch of line and the speeds its motion takes.
BOUND_PASSES = 4


def replan(
    plan: Plan,
    t: float,
    *,
    part_position: ArrayLike | None = None,
    belt_velocity: ArrayLike | None = None,
    tries: int | None = None,
    retry: int = 0,
    budget: Budget | None = None,
) -> Plan:
    """Plan again from the state of ``plan`` at ``t``, for the part as observed then.

    The new plan's trajectory equals ``plan.at_time`` at ``t`` (q, q̇ and q̈), is C² across
    the splice (with ``check = "samples"``), keeps the line, the limits, the objective, the
    grid settings, the joint path and the path dynamics, and ends when the predicted part
    reaches ``hand.end``. Its clock is the old one: seconds from t0.

    Args:
        plan: the plan being executed (a plan from rest, or a re-plan).
        t: the splice time on the plan's clock, in [plan.start_time, plan.tf] [s].
        part_position: the part as observed at ``t``, (3,) [m]; projected onto the line.
            Defaults to the plan's prediction.
        belt_velocity: the belt's velocity now, (3,) [m/s], along the line within 1°.
            Defaults to the plan's.
        tries: how many weights λ of the ladder to try: the predecessor's, then
            ``tries - 1`` others; None for the whole ladder (0, ±10⁻³ ... ±1). A loop that
            must re-plan within one encoder period passes a few, and ``retry``. A catch
            (which needs no ladder) given ``tries`` does not fall back on the DP's route
            when its own search finds no catch that holds on the samples: it fails at once.
        retry: how many re-plans in a row have failed before this one: the others are
            taken from the ladder's ``retry * (tries - 1)``-th on, so that successive retries
            go through all of it.
        budget: a bound on the searches or the wall time (:class:`dpct.Budget`), or None.

    Returns:
        The re-plan, with ``start_time = t`` and ``origin`` the old plan's state at ``t``.
        For a belt that (nearly) stops, or runs below the settling velocity tolerance:
        :func:`stop`'s plan. Its first attempt is the REPLAN step: its ``method`` the
        :class:`Decision`, its first note what was done and why.

    Raises:
        InvalidInput: ``t`` outside the plan, a part more than 5 mm off the line, a belt
            velocity across the line or not finite, a plan without a part, or ``tries``
            or ``retry`` not a count (``tries`` >= 1).
        WindowTooShort: the part leaves the line before the hand can catch it from here.
        Infeasible: no motion from this state reaches the part within the limits, or the
            part has already left the line.
        OutOfBudget: the budget ran out first.
    """
    started = time.perf_counter()
    seen = _observe(plan, t, part_position, belt_velocity, tries, retry)
    log = Log(budget, f"replan at t = {seen.t:.6g} s")
    step = _decide(plan, seen)
    try:
        with log.step(Stage.REPLAN, method=step.decision.value):
            result = _enacted(plan, seen, step, log, started)
    except Infeasible as e:
        e.attempts = log.attempts
        raise
    return dataclasses.replace(result, attempts=log.attempts)


def _enacted(plan: Plan, seen: Observation, step: _Step, log: Log, started: float) -> Plan:
    """The decision carried out, its steps and notes in the REPLAN step under way."""
    t = seen.t
    if step.decision is Decision.STOP:
        halted = _stop(plan, t, log)
        log.note(
            f"the belt runs at {seen.speed:.3g} m/s, {step.why}: the hand stops at "
            f"r = {halted.trajectory.r[-1]:.4f}; no re-plan resumes from there"
        )
        return halted
    if step.decision is Decision.CONTINUE:
        log.note(
            f"re-planned at t = {t:.6g} s: the part is where the plan predicted, so the "
            "plan goes on unchanged"
        )
        log.add(*plan.attempts)
        return _continued(plan, t, started)
    moved, anchor = step.moved, step.anchor
    assert moved is not None and anchor is not None  # what _decide gives the other two
    if step.decision is Decision.FROM_REST:
        log.note(
            f"re-planned at t = {t:.6g} s, before the arm left rest: a plan from rest that "
            "starts no earlier"
        )
        return planner.planned(moved, plan, t, log)
    return _splice(plan, seen, moved, anchor, started, log)


class Decision(enum.Enum):
    """What a re-plan does with an observation (:func:`_decide`)."""

    #: The belt (nearly) stopped, or runs below the settling velocity tolerance: stop.
    STOP = "stop"
    #: The part is where the plan predicted: the plan itself goes on.
    CONTINUE = "continue"
    #: The arm has not left rest: a plan from rest that starts no earlier.
    FROM_REST = "from rest"
    #: From the moving state: the new motion is spliced onto the old one.
    SPLICE = "splice"


@dataclasses.dataclass(frozen=True)
class Observation:
    """A re-plan's input, checked: when, where the part is, how fast the belt runs.

    Attributes:
        t: the splice time on the plan's clock [s].
        position: the part at ``t``, projected onto the line, (3,) [m].
        velocity: the belt's velocity, along the line, (3,) [m/s].
        share: ``(tries, retry)`` of :func:`replan`; tries None for the whole ladder.
    """

    t: float
    position: np.ndarray
    velocity: np.ndarray
    share: tuple[int | None, int]

    @property
    def speed(self) -> float:
        """The belt's speed [m/s]."""
        return float(np.linalg.norm(self.velocity))


@dataclasses.dataclass(frozen=True)
class _Step:
    """:func:`_decide`'s answer: the decision, and what acting on it needs.

    Attributes:
        decision: what the re-plan does.
        moved: the scenario of the part as observed (to plan from rest, or to splice).
        anchor: where the new motion leaves the old one (likewise).
        why: why the belt stops the hand (to stop).
    """

    decision: Decision
    moved: Scenario | None = None
    anchor: _Anchor | None = None
    why: str = ""


def _observe(plan: Plan, t, part_position, belt_velocity, tries, retry) -> Observation:
    """:func:`replan`'s arguments checked and projected; a plan without a part refused."""
    t = _splice_time(plan, t, "replan")
    if not (tries is None or (is_count(tries) and tries >= 1)):
        raise InvalidInput(f"tries is {tries!r}", "replan(tries=...)", "give a count >= 1, or None")
    if not (is_count(retry) and retry >= 0):
        raise InvalidInput(f"retry is {retry!r}", "replan(retry=...)", "give a count >= 0")
    scenario = plan.scenario
    if not scenario.tracks_part:
        if plan.origin is not None:  # only dpct.stop makes a plan without a part from a state
            raise InvalidInput(
                "a stop plan has no part to re-plan for: no re-plan resumes from rest mid-line",
                "replan",
                "re-plan the plan it stopped before the stop's start time, or plan anew from "
                "the rest state (Scenario.replace(hand_start=..., q0=...))",
            )
        raise InvalidInput(
            "a time-optimal traverse has no part to re-plan for",
            "replan",
            "use dpct.stop, or plan a tracking scenario",
        )
    position, velocity = _observation(plan, t, part_position, belt_velocity)
    share = (None if tries is None else int(tries), int(retry))
    return Observation(t, position, velocity, share)


def _decide(plan: Plan, seen: Observation) -> _Step:
    """What to do with the observation, and what doing it needs.

    Raises:
        Infeasible: the part cannot be caught any more (it has left, or is past hand.end).
    """
    scenario, t = plan.scenario, seen.t
    why = _halting(scenario, seen)
    if why is not None:
        return _Step(Decision.STOP, why=why)
    if np.array_equal(seen.position, scenario.part_position(t)) and np.array_equal(
        seen.velocity, scenario.part_velocity(t)
    ):
        return _Step(Decision.CONTINUE)
    columns = plan.grid.n1  # the plan's own (a catch may have doubled the scenario's)
    try:
        moved = _moved(scenario, seen, n1=columns)
    except InvalidScenario as e:  # e.g. the part already past hand.end
        raise Infeasible(
            f"the part cannot be caught any more: {e.what}",
            f"replan at t = {t:.6g} s",
            "stop the arm (dpct.stop)",
            [Blocking("window")],
        ) from None
    if moved.window <= t:
        raise Infeasible(
            "the part cannot be caught any more: it has left the line",
            f"replan at t = {t:.6g} s",
            "stop the arm (dpct.stop)",
            [Blocking("window")],
        )
    anchor = _anchor(plan, t)
    if anchor.kept == 0:  # the arm has not left rest: a plan from rest, not before t
        return _Step(Decision.FROM_REST, moved, anchor)
    return _Step(Decision.SPLICE, moved, anchor)


def _moved(scenario: Scenario, seen: Observation, **changes) -> Scenario:
    """The scenario with the part where it was seen and the conveyor as fast as it was.

    On an arc, the rate is the speed seen over the part's radius, and the part's start is
    the position seen turned back by that rate's angle over t. ``changes``: other fields
    to change in the same copy.
    """
    t = seen.t
    if scenario.belt_arc is None:
        return scenario.replace(
            part_start=seen.position - t * seen.velocity, belt_velocity=seen.velocity, **changes
        )
    conveyor = scenario.conveyor
    rate = seen.speed / conveyor.radius
    back = Conveyor("arc", seen.position, center=conveyor.center, axis=conveyor.axis, rate=rate)
    arc = {"center": conveyor.center, "axis": conveyor.axis, "rate": rate}
    return scenario.replace(part_start=back.position(-t), belt_arc=arc, **changes)


def _halting(scenario: Scenario, seen: Observation) -> str | None:
    """Why the belt as observed stops the hand, or None where it does not."""
    speed = seen.speed
    conveyor = scenario.conveyor
    if scenario.belt_arc is None and isinstance(scenario.line, Line):
        remaining = float((scenario.hand_end - seen.position) @ scenario.line.direction)
    else:  # along the conveyor, from the part to the end of the hand's path
        remaining = float(
            conveyor.coordinate(scenario.hand_end) - conveyor.coordinate(seen.position)
        )
    if speed < STOPPED_SPEED or remaining > HORIZON * speed:
        return f"too slow to bring the part to hand.end within {HORIZON:g} s"
    if speed < scenario.settle_velocity_tol:
        return (
            f"below the settling velocity tolerance {scenario.settle_velocity_tol:.3g} m/s, "
            "so a hand at rest counts as moving with the part"
        )
    return None


def _splice(
    plan: Plan, seen: Observation, moved: Scenario, anchor: _Anchor, started: float, log: Log
) -> Plan:
    """The re-plan from the moving state: the catch's searches, or the DP's route.

    Each search is a CANDIDATE step: the averaged hand's, the reachable sets', and the
    DP route's rounds (ROUTE steps) where neither caught.
    """
    t, tries = seen.t, seen.share[0]
    robot = moved.robot
    smooth = plan.smoothing > 0.0
    if moved.objective == "catch" and smooth:
        # the averaged hand's jerk-limited catch, and the reachable sets' where they may
        # catch earlier: their first search, before any jerk round, says whether they can.
        # A loop's share takes the averaged one where it holds: in the loop the reachable
        # sets' are seldom earlier (ur10_belt_sine: never), and cost as much again
        with log.step(Stage.CANDIDATE, method="averaged hand") as first:
            averaged = _averaged_catch(moved, plan, anchor, t, started, log)
            if averaged is not None and averaged[0].settling_time is None:
                first.end(Outcome.DROPPED, detail="it reaches the part but does not stay on it")
                averaged = None
            first.end(Outcome.DROPPED if averaged is None else Outcome.KEPT)
        if averaged is not None and tries is not None:
            return _caught_by(averaged, t, anchor, log, started)
        bar = averaged[0].settling_time if averaged is not None else None  # not None: it settles
        with log.step(Stage.CANDIDATE, method="reachable sets") as second:
            caught = _caught(moved, plan, anchor, t, started, MAX_ROUNDS, log, bar)
            if caught is None and tries is None and bar is None:  # hold r̈ where it must
                caught = _caught(moved, plan, anchor, t, started, 0, log)
            second.end(Outcome.DROPPED if caught is None else Outcome.KEPT)
        if averaged is not None and (
            caught is None
            or caught[0].settling_time is None
            or (bar is not None and bar <= caught[0].settling_time)
        ):
            if caught is not None:
                second.end(Outcome.DROPPED, detail="it settles no earlier than the averaged hand")
            caught = averaged
        elif averaged is not None:
            first.end(Outcome.DROPPED, detail="it settles later than the reachable sets' catch")
        if caught is not None:
            return _caught_by(caught, t, anchor, log, started)
        if tries is not None:  # a loop's share: no time for the DP's route, try again next
            raise Infeasible(
                f"the earliest catch from the splice still passed a limit on the samples "
                f"after {MAX_ROUNDS} rounds",
                f"replan at t = {t:.6g} s",
                "re-plan at the next update, or call replan without tries for the DP's route",
                [Blocking("jerk")],
            )
    # jerk and torque rate held by the smoothing on the samples, by (25) on the nodes
    limits = robot.limits.without("jerk") if smooth else robot.limits
    routing = _Routing(plan, moved, anchor, seen, limits)
    route, motion, checked = rounds.held(log, Stage.ROUTE, routing, MAX_ROUNDS).value
    log.note(_joined(t, anchor))
    return assemble(
        moved, plan.path, plan.dynamics, route.grid, route.rows, motion, checked,
        tf=moved.window, dp_cost=route.cost, started=started, start_time=t,
        weight=route.weight, jerk_method=plan.jerk_method, edge_table=route.table,
        origin=plan.at_time(t),
    )  # fmt: skip


class _Routing:
    """A re-plan's rounds on the DP's route from the splice (a ROUTE step each).

    A sample over a torque, velocity or acceleration limit tightens it; the jerk or torque
    rate over its limit calms the DP (:func:`_calmer`), since the window is the old plan's.
    """

    def __init__(
        self, plan: Plan, moved: Scenario, anchor: _Anchor, seen: Observation, limits: Limits
    ) -> None:
        self.plan, self.moved, self.anchor, self.seen, self.limits = (
            plan, moved, anchor, seen, limits
        )  # fmt: skip

    def propose(self) -> rounds.Proposal:
        """The route under the limits so far, joined to the old motion, on its samples."""
        plan, moved, seen = self.plan, self.moved, self.seen
        route = _route(moved, plan, self.limits, self.anchor, seen.share)
        motion = _joined_motion(plan, self.anchor, route)
        smooth = plan.smoothing > 0.0
        checked, excess, ratio = dense.sample_check(moved, plan.path, motion, seen.t, smooth)
        fields = {"grid": (route.grid.n1, route.grid.n2), "weight": route.weight}
        return rounds.Proposal((route, motion, checked), excess, ratio, fields)

    def adjust(self, proposal: rounds.Proposal) -> tuple[str, ...]:
        """Tighten what a sample passed, calm the DP for the jerk and torque rate."""
        excess, ratio = proposal.excess, proposal.ratio
        self.limits = dense.tighten(self.limits, excess) if excess else self.limits
        if ratio > 1.0 + dense.TOLERANCE:
            self.limits = _calmer(self.limits, proposal.value[2], ratio)
        return (
            "tightened the limits after a dense sample exceeded them"
            + (f" (jerk or torque rate {ratio:.3g} times the limit)" if ratio > 1.0 else ""),
        )

    def exhausted(self, last: rounds.Proposal) -> Infeasible:
        """The limit the last route still passed."""
        return Infeasible(
            f"the re-planned motion still exceeds a limit after {MAX_ROUNDS} rounds of tightening",
            f"replan at t = {self.seen.t:.6g} s",
            "re-plan a little later, or relax the limits",
            [Blocking("jerk" if last.ratio > 1.0 else "torque")],
        )


def _caught(
    scenario,
    plan: Plan,
    anchor: _Anchor,
    t: float,
    started: float,
    calm: int,
    log: Log,
    bar: float | None = None,
) -> tuple[Plan, str] | None:
    """The earliest catch from the anchor state by reachable sets (:mod:`dpct.planning.catch`).

    The window is the old plan's, so the jerk is held by bounds on r̈ (:class:`_Pace`): a
    band about the old r̈ near the anchor, narrowed while the nodes or the samples pass the
    jerk limit, for ``calm`` rounds; after those, r̈ is held about its middle over each run
    of nodes that passes it. A torque, velocity or acceleration sample over its limit
    narrows that limit where it passed it.

    ``bar`` [s]: a settling time already in hand (:func:`_averaged_catch`'s); where a
    search's nodes would not settle before it (their smoothed hand settles some half a lead
    after them at the least, on the examples), the rounds stop: they only go later.

    Returns:
        The re-plan and how it was found, or None when no catch held within the rounds (the
        DP route then plans, and diagnoses) or none would beat ``bar``. Each round is a
        REACHABLE_SETS step of ``log``.

    Raises:
        WindowTooShort, Infeasible: no catch from the anchor state on the full limits.
    """
    limits = scenario.robot.limits
    dynamics = plan.dynamics
    begin = catch.Start(anchor.r, anchor.rd**2, anchor.time, moving=True)
    stages = catch.stages(dynamics, limits)
    pace = _Pace(plan, anchor, limits)
    factors: dict[str, np.ndarray] = {}
    # the nodes' reckoning of the jerk errs high: the old motion's own, which the samples
    # passed, is the mark
    passed = max(catch.rate_ratio(plan.motion, dynamics, limits, t), 1.0)
    for attempt in range(MAX_ROUNDS):
        with log.step(Stage.REACHABLE_SETS) as step:
            try:
                found = catch.earliest(
                    pace.bound(stages),
                    scenario.part_offset,
                    scenario.part_speed,
                    begin,
                    1.0 - scenario.part_speed * plan.motion.lead,
                )
            except catch.NoCatch as e:
                step.end(Outcome.NO_PATH, detail=e.reason)
                if attempt or bar is not None:  # narrowed limits to blame, or a catch in hand
                    return None
                raise _no_catch(scenario, anchor, e) from None
            if bar is not None and found.time + 0.5 * plan.motion.lead >= bar:
                step.end(Outcome.DROPPED, detail="its nodes, smoothed, would catch no earlier")
                return None
            motion = _spliced(plan, anchor, found.r, found.rd, found.times)
            nodes = catch.rate_ratio(motion, dynamics, limits, anchor.time) / passed
            if nodes > 1.0 and attempt < MAX_ROUNDS - 1:  # the jerk shows on the nodes already
                step.end(Outcome.OVER, detail=f"the nodes' jerk is {nodes:.3g} times the mark")
                if attempt < calm:
                    pace.calm(nodes)
                else:  # the band did not do: hold r̈ where the nodes pass the jerk
                    over = catch.over_rate(motion, dynamics, limits, anchor.time, passed)
                    pace.clamp(motion, over)
                continue
            checked, excess, ratio = dense.sample_check(scenario, plan.path, motion, t)
            if dense.holds(excess, ratio):
                step.end(Outcome.FOUND)
                break
            step.end(Outcome.OVER)
            if excess:
                factors = catch.tightened(factors, stages, motion, checked, limits, excess)
                stages = catch.stages(dynamics, limits, factors)
            if ratio > 1.0 + dense.TOLERANCE:
                pace.calm(ratio)
    else:
        return None
    how = f"the earliest catch by reachable sets, at r = {found.position:.5f}"
    return _catch_plan(scenario, plan, anchor, t, started, motion, checked, found.time), how


def _catch_plan(scenario, plan: Plan, anchor: _Anchor, t, started, motion, checked, caught):
    """The re-planned catch as a Plan: its motion checked on the samples."""
    grid = plan.grid
    return assemble(
        scenario, plan.path, plan.dynamics, grid,
        nearest_rows(grid, motion, grid.x1[grid.x1 >= anchor.r]), motion, checked,
        tf=scenario.window, dp_cost=caught, started=started, start_time=t,
        origin=plan.at_time(t),
    )  # fmt: skip


def _caught_by(caught: tuple[Plan, str], t: float, anchor: _Anchor, log: Log, started):
    """The catch found, noted in the REPLAN step; its solve time the whole re-plan's."""
    found, how = caught
    log.note(_joined(t, anchor, how))
    return dataclasses.replace(found, solve_time=time.perf_counter() - started)


def _joined(t: float, anchor: _Anchor, how: str = "") -> str:
    """The re-plan's note: when, where it joins the old plan, and how it was found."""
    return (
        f"re-planned at t = {t:.6g} s from the state of the plan, joined at "
        f"r = {anchor.r:.4f} (t = {anchor.time:.6g} s)" + (f": {how}" if how else "")
    )


def _averaged_catch(
    scenario, plan: Plan, anchor: _Anchor, t: float, started: float, log: Log
) -> tuple[Plan, str] | None:
    """The re-catch as a jerk-limited motion of the averaged hand (:mod:`jerk_catch`).

    Only where a jerk limit binds the smoothing (and no torque rate limit, which the
    profile's bounds do not hold). The bounds are scaled down by the samples' ratio over a
    limit, for :data:`AVERAGED_ROUNDS` rounds.

    Returns:
        The re-plan and how it was found, or None where Ruckig finds no motion, the catch
        comes too late on the line or cannot ride from there, or no round holds on the
        samples. Each round is an AVERAGED step of ``log``.
    """
    limits = scenario.robot.limits
    motion = plan.motion
    if not limits.has("jerk") or limits.has("torque_rate") or motion.width <= 0.0:
        return None
    start = anchor.time - 0.5 * motion.width
    level, speed_now, accel = motion.first_average(start)
    speed, offset = scenario.part_speed, scenario.part_offset
    state = (level - (offset + speed * start), speed_now - speed, accel)
    stages = catch.stages(plan.dynamics, limits)

    def arrival(phases) -> tuple[float, float]:
        """When the averaged hand reaches the part's state [s], and where the part is then."""
        caught = start + sum(d for d, _ in phases)
        return caught, offset + speed * caught

    found = _profile_bounds(stages, plan, limits, state, (level, speed_now, accel), speed, arrival)
    if found is None:
        return None
    phases, held = found
    held, phases = jerk_catch.loosened(
        stages, plan.path, limits, state, speed, (start, offset), held
    )
    top, low, high, jerk = held
    # F's catch leaves s w / 2 of line for the hand, F averaged over s w, to reach the part
    last = 1.0 - speed * 0.5 * motion.second * motion.width
    speed_only = False  # onto the part's speed only, where the line ends before a catch
    for round_ in range(AVERAGED_ROUNDS):
        with log.step(Stage.AVERAGED) as step:
            bounds = (top, low, high, jerk)
            if round_:  # the bounds the samples narrowed; the first round's is the passes' own
                phases = jerk_catch.profile(state, speed, bounds, speed_only)
            if phases is not None and not speed_only and arrival(phases)[1] > last:
                # the line ends first: match the part's speed at once, its offset kept (a
                # catch where that is within the settling tolerance, as the samples tell)
                speed_only = True
                phases = jerk_catch.profile(state, speed, bounds, speed_only)
            if phases is None:
                step.end(Outcome.NO_PATH, detail="Ruckig found no motion")
                return None
            caught, position = arrival(phases)
            new, why = _averaged_nodes(scenario, stages, motion, anchor, phases, position, last)
            if new is None:
                step.end(Outcome.NO_PATH, detail=why)
                return None
            spliced = _spliced(plan, anchor, *new)
            checked, excess, ratio = dense.sample_check(scenario, plan.path, spliced, t)
            if dense.holds(excess, ratio):
                step.end(Outcome.FOUND)
                onto = "the part's speed before the line ends" if speed_only else "the part"
                how = (
                    f"a jerk-limited motion of the averaged hand onto {onto}, caught at r = "
                    f"{position:.5f}"
                )
                found = _catch_plan(scenario, plan, anchor, t, started, spliced, checked, caught)
                return found, how
            step.end(Outcome.OVER)
            if excess:
                over = 1.0 + max(excess.values())
                low, high = low / (1.01 * over), high / (1.01 * over)
            if ratio > 1.0 + dense.TOLERANCE:
                jerk /= 1.01 * ratio
    return None


def _averaged_nodes(scenario, stages, motion: Motion, anchor: _Anchor, phases, position, last):
    """The averaged hand's profile as nodes: ``(nodes, None)``, or ``(None, why)``.

    ``position``: where it catches the part; ``last``: the latest catch the line leaves
    room for.
    """
    spacing = float(stages.r[1] - stages.r[0])
    speed = scenario.part_speed
    if position > last:
        return None, "the catch comes too late on the line"
    if not stages.riding(speed * speed)[stages.r >= position - spacing].all():
        return None, "the hand cannot ride with the part from there"
    new = jerk_catch.nodes(motion, anchor, phases, scenario.window + motion.width)
    return (new, None) if new is not None else (None, "the motion leaves the window")


def _profile_bounds(stages, plan: Plan, limits: Limits, state, now, speed: float, arrival):
    """The averaged hand's bounds and profile, over the stretch of line the profile covers.

    The bounds hold over the whole rest of the line first, then over what the motion
    covers, for :data:`BOUND_PASSES` passes, while the profile stays within them.

    Args:
        stages: the reachable-set stages on the scenario's limits.
        plan: the plan re-planned from.
        limits: the scenario's limits.
        state: the averaged hand's state relative to the part (offset, speed, acceleration).
        now: the averaged hand's own (r, ṙ, r̈) at the profile's start [1, 1/s, 1/s²].
        speed: the part's path speed [1/s].
        arrival: ``phases -> (when, where the part is then)``.

    Returns:
        ``(phases, bounds)`` of the last pass that held, or None.
    """
    level, speed_now, accel = now
    spacing = float(stages.r[1] - stages.r[0])
    end, fastest, hardest = 1.0, jerk_catch.SPEED_ROOM * max(speed_now, speed), abs(accel)
    phases, held = None, None
    for _ in range(BOUND_PASSES):
        found = jerk_catch.bounds(stages, plan.path, limits, level, end, fastest, hardest)
        if found is None:
            break
        trial = jerk_catch.profile(state, speed, found)
        if trial is None:
            break
        _, reached = arrival(trial)
        top, far = jerk_catch.reach(state, speed, trial)
        if held is not None and (reached > end + spacing or top > fastest or far > hardest):
            break  # it left what its bounds hold on: keep the last that did not
        phases, held = trial, found
        end, fastest, hardest = reached, 1.02 * top, 1.02 * far
    return None if held is None else (phases, held)


def _no_catch(scenario, anchor: _Anchor, e: catch.NoCatch) -> Infeasible | WindowTooShort:
    """The error for no catch from the anchor state on the full limits, with its figures."""
    length = scenario.line.length
    where = (
        f"replan at r = {anchor.r:.4f} (hand {anchor.rd * length:.4g} m/s, belt "
        f"{scenario.part_speed * length:.4g} m/s)"
    )
    window = max(scenario.window - anchor.time, 0.0)
    if e.reason == "window":
        return WindowTooShort(window, window + e.needed, where)
    if e.reason == "ahead":
        return Infeasible(
            "from its state at the splice the hand cannot slow down enough for the part to "
            "reach it before the end of the line",
            where,
            "re-plan at the next update, or stop the arm (dpct.stop)",
            [Blocking("acceleration"), Blocking("torque")],
        )
    return Infeasible(
        "from its state at the splice the hand cannot reach the part's speed and ride with it "
        "to the end of the line within the limits",
        where,
        "slow the belt, or stop the arm (dpct.stop)",
        [Blocking("torque"), Blocking("velocity")],
    )


class _Pace:
    """Bounds on a re-plan's r̈ near the anchor that keep its jerk under the old window w.

    Averaged over w, r̈ changing by Δ within w becomes a jerk of up to |f'_j| Δ / w on each
    joint. So a node τ after the anchor (on the old motion's clock) keeps r̈ within
    J_r max(w, τ) of every r̈ of the old segments in the window before the anchor,
    J_r = min_j J_j / |f'_j| at the node, up to τ = 4 w. That band still lets r̈ change by
    up to twice J_r w within one window (a step late in it, then the band's own slope), and
    a new course may reverse r̈ beyond it, so a re-plan whose nodes or samples pass the
    jerk narrows the band by the ratio. The old motion's own r̈ at each node, whose samples
    passed, stays allowed.
    """

    def __init__(self, plan: Plan, anchor: _Anchor, limits: Limits):
        lo, hi = limits.bounds("jerk")
        bound = np.minimum(-lo, hi)
        f1 = np.abs(plan.path.dq)
        with np.errstate(divide="ignore", invalid="ignore"):
            rate = np.min(np.where(f1 > 0.0, bound / f1, np.inf), axis=1)  # J_r (K,)
        width, old = plan.smoothing, plan.motion
        self.rate, self.width, self.r = rate, width, plan.path.r
        self.low, self.high = np.full(len(self.r), -np.inf), np.full(len(self.r), np.inf)
        after = np.interp(plan.path.r, old.x1, old.times) - anchor.time
        self.band = np.where(after <= 4.0 * width, rate * np.maximum(width, after), np.inf)
        # the old segments within one window before the anchor share a window with the new
        times, k = old.times, anchor.kept
        recent = times[:k] >= anchor.time - width
        first = max(int(np.argmax(recent)) - 1, 0) if recent.any() else k - 1
        kept = np.diff(old.rd[first:k] ** 2) / (2.0 * np.diff(old.x1[first:k]))
        steps = np.concatenate([kept, [anchor.rdd]])
        self.high_old, self.low_old = float(steps.max()), float(steps.min())
        # the old motion's own r̈ at each node, which its samples passed: always allowed
        segment = np.clip(np.searchsorted(old.x1, plan.path.r, side="right") - 1, 0, None)
        u = np.append(np.diff(old.rd**2) / (2.0 * np.diff(old.x1)), 0.0)  # 0: the ride
        self.old = np.where(plan.path.r >= anchor.r, u[np.minimum(segment, len(u) - 1)], np.nan)

    def bound(self, stages: catch.Stages) -> catch.Stages:
        """The stages (at the path's samples) with these bounds on r̈."""
        if not (np.isfinite(self.band).any() or np.isfinite(self.low).any()):
            return stages
        low, high = self.high_old - self.band, self.low_old + self.band
        known = np.isfinite(self.old)
        low = np.where(known, np.fmin(low, self.old), low)
        high = np.where(known, np.fmax(high, self.old), high)
        low, high = np.maximum(low, self.low), np.minimum(high, self.high)
        return stages.bounded(low, np.maximum(low, high))

    def calm(self, ratio: float) -> None:
        """Narrow the band after the new nodes passed the jerk limit by ``ratio``."""
        self.band = self.band / (1.01 * ratio)

    def clamp(self, motion: Motion, over: np.ndarray) -> None:
        """Hold r̈ within 0.45 J_r w of its middle over each run of segments in ``over``.

        Within such a run r̈ then changes by at most 0.9 J_r w: no span of w in it passes
        the jerk limit. The bounds add up over the rounds.
        """
        u = np.diff(motion.rd**2) / (2.0 * np.diff(motion.x1))
        runs = np.flatnonzero(np.diff(np.concatenate([[0], over.astype(int), [0]])))
        spacing = float(np.max(np.diff(self.r)))
        for a, b in zip(runs[::2], runs[1::2], strict=True):
            middle = 0.5 * (u[a:b].max() + u[a:b].min())
            nodes = (self.r >= motion.x1[a] - spacing) & (self.r <= motion.x1[b] + spacing)
            room = 0.45 * self.width * self.rate[nodes]
            self.low[nodes] = np.maximum(self.low[nodes], middle - room)
            self.high[nodes] = np.minimum(self.high[nodes], middle + room)


def _continued(plan: Plan, t: float, started: float) -> Plan:
    """The plan itself from t on: the part is where it predicted (its attempts the caller's)."""
    scenario = plan.scenario
    ts = sample_times(plan.tf, scenario.check_rate, t)
    checked = sample_path(scenario, plan.path, ts, *plan.motion.state(ts))
    trajectory = output_trajectory(scenario, plan.path, plan.motion, checked)
    return dataclasses.replace(
        plan,
        trajectory=trajectory,
        settling_time=settling_time(scenario, checked),
        cost=tracking_cost(scenario, checked),
        start_time=t,
        origin=plan.at_time(t),
        solve_time=time.perf_counter() - started,
    )


# -------------------------------------------------------------------- inputs


def _splice_time(plan: Plan, t, function: str) -> float:
    """``t`` as a float within the plan; ``function`` (replan, stop) is named in errors."""
    if not is_number(t):
        raise InvalidInput(
            f"t must be a time in seconds, got {t!r}", function, "give t on the plan's clock"
        )
    t = float(t)
    if not plan.start_time <= t <= plan.tf:
        figure, start, end = figures(t, plan.start_time, plan.tf)
        raise InvalidInput(
            f"t = {figure} s is outside the plan's [{start}, {end}] s",
            function,
            "give a time within the plan",
        )
    return t


def _observation(plan: Plan, t: float, part_position, belt_velocity):
    """The part's position at t on the line, and the belt's velocity, both checked."""
    scenario = plan.scenario
    if scenario.belt_arc is not None or not isinstance(scenario.line, Line):
        return _on_conveyor(scenario, t, part_position, belt_velocity)
    line = scenario.line
    if belt_velocity is None:
        velocity = np.array(scenario.belt_velocity, dtype=float)
    else:
        velocity = _vector(belt_velocity, "belt_velocity")
        speed = float(np.linalg.norm(velocity))
        if speed >= STOPPED_SPEED:
            angle = math.acos(float(np.clip(velocity @ line.direction / speed, -1.0, 1.0)))
            if angle > BELT_ANGLE:
                raise InvalidInput(
                    f"the belt velocity points {math.degrees(angle):.3g} deg off the line",
                    "replan belt_velocity",
                    "give a velocity along the line, from hand.start to hand.end",
                )
            velocity = speed * line.direction
    if part_position is None:
        position = scenario.part_position(t)
    else:
        observed = _vector(part_position, "part_position")
        along = float((observed - line.start) @ line.direction)
        position = _near(observed, line.start + along * line.direction, "line")
    return position, velocity


def _on_conveyor(scenario: Scenario, t: float, part_position, belt_velocity):
    """:func:`_observation` on an arc conveyor, or under a curved hand path.

    The part seen is projected onto the conveyor's path (its line or circle), and the
    belt's velocity must be along its travel there within 1°.
    """
    conveyor = scenario.conveyor
    if part_position is None:
        position = scenario.part_position(t)
    else:
        observed = _vector(part_position, "part_position")
        position = _near(observed, conveyor.nearest(observed), "conveyor")
    travel = conveyor.travel(position)
    if belt_velocity is None:
        return position, scenario.part_velocity(t) if part_position is None else (
            conveyor.speed * travel
        )
    velocity = _vector(belt_velocity, "belt_velocity")
    speed = float(np.linalg.norm(velocity))
    if speed >= STOPPED_SPEED:
        angle = math.acos(float(np.clip(velocity @ travel / speed, -1.0, 1.0)))
        if angle > BELT_ANGLE:
            raise InvalidInput(
                f"the belt velocity points {math.degrees(angle):.3g} deg off the conveyor's "
                "travel at the part",
                "replan belt_velocity",
                "give the part's velocity along the conveyor",
            )
    return position, speed * travel


def _near(observed: np.ndarray, position: np.ndarray, on: str) -> np.ndarray:
    """The projection ``position`` of the part ``observed``, checked within 5 mm of it.

    Raises:
        InvalidInput: the observation is further off the ``on`` (line, conveyor).
    """
    off = float(np.linalg.norm(observed - position))
    if off > OFF_LINE:
        raise InvalidInput(
            f"the part observed at {observed.tolist()} m is {off * 1e3:.3g} mm off the "
            f"{on} (at most {OFF_LINE * 1e3:g} mm)",
            "replan part_position",
            f"check the measurement or the {on}",
        )
    return position


def _vector(value, name: str) -> np.ndarray:
    vector = real_array(value)
    if vector is None or vector.shape != (3,) or not np.all(np.isfinite(vector)):
        raise InvalidInput(
            f"{name} must be 3 finite numbers, got {value!r}",
            f"replan {name}",
            "give x, y, z [m or m/s]",
        )
    return vector


# -------------------------------------------------------------------- the splice


@dataclasses.dataclass(frozen=True)
class _Anchor:
    """Where the new motion leaves the old one: the old nodes kept, and the state there.

    Attributes:
        kept: how many of the old nodes come before it.
        time: its time from t0 [s].
        r: its path parameter.
        rd: its path speed [1/s].
        rdd: the old segment's r̈ up to it [1/s²]; 0 from rest.
        dt: that segment's duration up to it [s]; 0 from rest.
        acceleration: its (24) joint accelerations, (n,) [rad/s²]; 0 from rest.
    """

    kept: int
    time: float
    r: float
    rd: float
    rdd: float
    dt: float
    acceleration: np.ndarray


def _anchor(plan: Plan, t: float) -> _Anchor:
    motion = plan.motion
    times = motion.times
    n = plan.scenario.robot.n
    if motion.width > 0.0:
        at = t + motion.lead
    else:  # the first node at or after t, so that (24)-(25) see whole segments
        k = int(np.searchsorted(times, t - 1e-12))
        at = float(times[k]) if k < len(times) else t
    kept = int(np.searchsorted(times, at - 1e-12))
    if kept == 0:  # still at rest
        return _Anchor(0, at, 0.0, 0.0, 0.0, 0.0, np.zeros(n))
    state = Motion(motion.x1, motion.rd, times).state(at)
    r, rd, dt = float(state[0]), float(state[1]), at - float(times[kept - 1])
    f1 = plan.path.at(np.array([motion.x1[kept - 1], r]))[1]
    acceleration = (f1[1] * rd - f1[0] * motion.rd[kept - 1]) / dt
    rdd = (rd - float(motion.rd[kept - 1])) / dt
    return _Anchor(kept, at, r, rd, rdd, dt, acceleration)


@dataclasses.dataclass(frozen=True)
class _Route:
    """A re-planned route: the grid it ran on, its nodes past the anchor, and its cost.

    Attributes:
        grid: the grid.
        table: its edge table.
        rows: the DP rows from the first column past the anchor to N1, with the meeting's
            middle node's row replaced by the nearest (its speed is ``nodes[1]``).
        nodes: ``(x1, rd, times)`` of the route's nodes after the anchor.
        cost: its DP cost, with the λ term.
        weight: λ [1/s].
    """

    grid: Grid
    table: EdgeTable
    rows: np.ndarray
    nodes: tuple[np.ndarray, np.ndarray, np.ndarray]
    cost: float
    weight: float


def _route(
    scenario, plan: Plan, limits: Limits, anchor: _Anchor, share: tuple[int | None, int]
) -> _Route:
    """The least-cost route from the anchor state to the part, meeting a DP tail exactly.

    A forward recursion labels the nodes past the anchor with their true times from the
    anchor state; the backward recursion gives every node its optimal tail, timed back
    from tf; they meet through one node of free speed (:meth:`EdgeTable.meet`). Where no
    meeting meets the limits at λ = 0, λ moves away from 0 either way: it changes which
    label and which tail each node keeps. ``share``: :func:`replan`'s ``(tries, retry)``.
    """
    n1 = scenario.n1
    x1 = np.linspace(0.0, 1.0, n1 + 1)
    first = int(np.searchsorted(x1, anchor.r + 0.25 / n1 - 1e-12))
    ride = plan.motion.lead  # the smoothed hand must ride with the part that long at tf
    rides = int(np.ceil(ride * scenario.part_speed * n1 - 1e-9)) if ride > 0 else 0
    last = n1 - max(rides, 1)  # the tails met start before the ride
    length = scenario.line.length
    if first + 2 > last:
        raise Infeasible(
            f"the hand is {(1.0 - anchor.r) * length * 1e3:.1f} mm from hand.end, too close to "
            "change course before the part leaves the line (it must ride with the part over "
            f"the last {(n1 - last) / n1 * length * 1e3:.1f} mm)",
            f"replan at r = {anchor.r:.4f}",
            "re-plan earlier",
            [Blocking("window")],
        )
    known = plan.edge_table
    tracking = Tracking(
        scenario.part_offset, scenario.part_speed, scenario.window, scenario.edge_cost
    )
    if known is not None and not (
        known.grid.x2_max >= 1.2 * anchor.rd
        and known.fits(known.grid, limits, scenario.check, first)
    ):
        known = None  # the plan's table does not serve from here
    start = None
    if known is not None and known.grid.x2[known.grid.final_row] == scenario.part_speed:
        table = known.base  # the belt's speed unchanged: the plan's own edges serve
    elif known is not None and (moved := _moved_row(known, scenario.part_speed, first)) is not None:
        table = moved  # the belt's speed moved: so does the plan's nearest row
    else:
        rows, top, spacing = _rows(plan, scenario, limits, anchor)
        grid = Grid.tracking(n1, rows, top, scenario.part_speed, spacing)
        start = _Start(scenario, plan, limits, anchor, grid, first)
        table = EdgeTable(
            plan.dynamics, grid, limits, scenario.check, start=first, start_rows=start.ok
        )
    grid = table.grid
    start = start or _Start(scenario, plan, limits, anchor, grid, first)
    if not start.ok.any():
        raise Infeasible(
            "from its state at the splice the hand cannot reach the next column within the limits",
            f"replan at r = {anchor.r:.4f}",
            "relax the limits, or stop the arm",
            [Blocking("torque"), Blocking("acceleration")],
        )
    weights = _weights(plan, scenario, *share)
    route, latest = _search(grid, table, rides, start, tracking, first, last, weights)
    if route is not None and scenario.objective == "catch":
        # the earliest catch: the longest ride with the part that a route still reaches
        weight = [route.weight]

        def fits(columns):
            return _search(grid, table, columns, start, tracking, first, n1 - columns, weight)[0]

        route = _longest_ride(route, rides, n1 - first - 3, _ride(plan.rows, plan.grid), fits)
    if route is None:
        raise _no_route(scenario, plan, limits, anchor, latest)
    return route


def _no_route(scenario, plan: Plan, limits: Limits, anchor: _Anchor, latest: float) -> Infeasible:
    """Why no route from the anchor reaches the part: the error to raise.

    ``latest`` [s]: the latest time a DP tail that the route could meet leaves its column
    (−∞ where none is reached; :func:`_search`).
    """
    length = scenario.line.length
    where = (
        f"replan at r = {anchor.r:.4f} (hand {anchor.rd * length:.4g} m/s, belt "
        f"{scenario.part_speed * length:.4g} m/s)"
    )
    gap = scenario.part_offset + scenario.part_speed * anchor.time - anchor.r  # part ahead
    window = max(scenario.window - anchor.time, 0.0)
    # The hand is at most as fast as the torque and velocity limits let it go anywhere on the
    # rest of the line (1 % over the samples' largest, for between them).
    curve = max_velocity_curve(plan.dynamics, limits)[plan.dynamics.r >= anchor.r]
    fastest = 1.01 * float(curve.max()) if len(curve) else 0.0
    allowed = f"; the limits allow the hand at most {fastest * length:.4g} m/s from here"
    if gap > 0.0:  # it must close the gap before the part leaves the line
        if fastest <= scenario.part_speed:
            return Infeasible(
                f"the part is {gap * length * 1e3:.3g} mm ahead of the hand, and the limits let "
                f"the hand go at most {fastest * length:.4g} m/s along the rest of the line: it "
                "cannot catch up",
                where,
                "slow the belt, or stop the arm (dpct.stop)",
                [Blocking("torque"), Blocking("velocity")],
            )
        chase = gap / (fastest - scenario.part_speed)
        if chase > window:
            return WindowTooShort(window, chase, where)
    if not np.isfinite(latest):
        return Infeasible(
            "from its state at the splice the hand cannot reach the part on the line within "
            f"the limits{allowed}",
            where,
            "slow the belt, or stop the arm (dpct.stop)",
            [Blocking("torque"), Blocking("velocity")],
        )
    if latest < anchor.time:  # every tail has left before the hand gets there
        return WindowTooShort(window, scenario.window - latest, where)
    return Infeasible(
        f"from its state at the splice no route meets both the limits and the part's timing"
        f"{allowed}",
        where,
        "re-plan at the next update, slow the belt, or stop the arm (dpct.stop)",
    )


def _rows(plan: Plan, scenario, limits: Limits, anchor: _Anchor) -> tuple[int, float, str]:
    """The rows of a re-plan's new grid: ``(count, top [1/s], spacing)``.

    Rows like the plan's (it may have refined them, e.g. for a jerk limit on the nodes),
    with the new part speed on one of them, up to the speeds a re-plan can use: the plan's
    own ahead, the hand's and 1.3 times the part's (fewer rows, the same step). All of them
    where (25) holds on the nodes, which needs the fine rows.
    """
    spacing = plan.grid.spacing if plan.grid.spacing != "custom" else "speed"
    if scenario.check == "nodes" and limits.has("jerk"):
        return plan.grid.n2, max(plan.grid.x2_max, 1.2 * anchor.rd), spacing
    power = 1 if spacing == "speed" else 2
    ahead = plan.motion.rd[plan.motion.times >= anchor.time]
    top = min(
        plan.grid.x2_max,
        max(1.3 * scenario.part_speed, 1.2 * anchor.rd, 1.05 * float(ahead.max(initial=0.0))),
    )
    target = plan.grid.final_row  # the part's row: the same steps as the plan's rows
    rows = max(int(np.ceil(target * (top / scenario.part_speed) ** power)), target + 2)
    return rows, scenario.part_speed * (rows / target) ** (1.0 / power), spacing


def _moved_row(known: EdgeTable, speed: float, first: int) -> EdgeTable | None:
    """The plan's table with its nearest row moved to the new part speed [1/s].

    From column ``first`` on; None where that row has no neighbour on one side, or the
    speed passes one.
    """
    x2 = known.grid.x2
    row = int(np.argmin(np.abs(x2 - speed)))
    if not (0 < row < len(x2) - 1 and x2[row - 1] < speed < x2[row + 1]):
        return None
    return known.with_row(row, speed, first)


def _ride(rows, grid: Grid) -> int:
    """How many columns a DP path, by its rows, rides on the grid's final row at the end."""
    rows = np.asarray(rows)
    off = np.flatnonzero(rows != grid.final_row)
    return int(len(rows) - 1 - off[-1]) if len(off) else len(rows) - 1


def _longest_ride(route: _Route, least: int, most: int, hint: int, fits) -> _Route:
    """The route of the longest ride in [least, most] columns that ``fits`` still finds.

    ``route`` rides at least ``least`` columns, and as many as it rides are known to fit.
    The plan's own ride (``hint``) is tried first: while its catch is still ahead, a
    re-plan's catch moves little. Once the plan rides with the part its ride is past
    ``most``, and the bisection runs between the route's ride and ``most``.
    """
    low = max(least, min(_ride(route.rows, route.grid), most))
    return planner.longest_fit(fits, low, most, route, hint)[1]


def _weights(plan: Plan, scenario, tries: int | None = None, retry: int = 0) -> list[float]:
    """The weights λ a re-plan tries, in order.

    The ladder: the predecessor's λ (most often the right one in a loop), then 0, then the
    sign that hurries the hand when the part now reaches ``hand.end`` sooner than the plan's
    tf (and slows it when later), 10⁻³ to 1, then the other sign, 10⁻³ to 0.1. With
    ``tries``, the predecessor's and ``tries - 1`` of the others, from the
    ``retry * (tries - 1)``-th on, around the ladder.
    """
    sign = 1.0 if scenario.window <= plan.tf else -1.0
    weights = (
        [0.0] + [sign * 10.0**k for k in range(-3, 1)] + [-sign * 10.0**k for k in range(-3, 0)]
    )
    if plan.weight in weights:
        weights.remove(plan.weight)
    weights.insert(0, plan.weight)
    if tries is None or tries >= len(weights):
        return weights
    others = weights[1:]
    first = retry * (tries - 1)
    return weights[:1] + [others[(first + k) % len(others)] for k in range(tries - 1)]


def _search(grid, table, ride, start, tracking, first, last, weights):
    """The least-cost route riding the last ``ride`` columns, trying the weights λ in turn.

    The short meetings come first, which keep closest to the DP's own route; at the first
    λ, the longer ones (:data:`dpct.planning.dp.LONG_HALVES`) before λ moves.

    Returns:
        ``(route or None, the latest time a tail leaves its column [s])``.
    """
    latest = -np.inf
    for weight in weights:
        tails = table.tails(tracking, weight, ride, first + 2)
        forward = table.forward(
            tracking, weight, first, start.labels(tracking, weight), ride, first + MEET_REACH
        )
        cost, alpha, beta, gamma, speed, half = table.meet(forward[0], tails, tracking, first, last)
        if not np.isfinite(cost) and weight == weights[0]:  # longer runs, at the first λ
            cost, alpha, beta, gamma, speed, half = table.meet(
                forward[0], tails, tracking, first, last, halves=LONG_HALVES
            )
        reach = np.isfinite(tails.cost[first + 2 : last + 1])
        if reach.any():
            latest = max(latest, float(tails.times[first + 2 : last + 1][reach].max()))
        if np.isfinite(cost):
            route = _assemble(
                grid,
                table,
                forward,
                tails,
                first,
                alpha,
                beta,
                gamma,
                speed,
                half,
                float(cost),
                weight,
            )
            return route, latest
        if weight >= 0.0 and not reach.any():
            break
    return None, latest


def _assemble(grid, table, forward, tails, first, alpha, beta, gamma, speed, half, cost, weight):
    """The route's rows and nodes.

    The forward labels to (α, β), the two runs of ``half`` columns through the middle node,
    and the tail. ``forward``: the labels and parents of :meth:`EdgeTable.forward`.
    """
    labels, parent = forward
    times = labels.times
    back = [beta]
    for column in range(alpha, first, -1):
        back.append(parent[column, back[-1]])
    rows_forward = np.array(back[::-1], dtype=np.int64)  # columns first..alpha
    end = alpha + 2 * half
    tail = tails.rows(end, gamma)  # columns end..N1
    middle = int(np.argmin(np.abs(grid.x2 - speed)))
    rows = np.concatenate([rows_forward, [middle], tail])
    x1 = np.concatenate([grid.x1[first : alpha + 1], [grid.x1[alpha + half]], grid.x1[end:]])
    rd = np.concatenate([grid.x2[rows_forward], [speed], grid.x2[tail]])
    dt_tail = 2.0 * np.diff(grid.x1[end:]) / (grid.x2[tail][:-1] + grid.x2[tail][1:])
    forward_times = times[np.arange(first, alpha + 1), rows_forward]
    middle_time = forward_times[-1] + 2.0 * half * grid.dx1 / (grid.x2[beta] + speed)
    tail_times = tails.times[end, gamma] + np.concatenate([[0.0], np.cumsum(dt_tail)])
    nodes = (x1, rd, np.concatenate([forward_times, [middle_time], tail_times]))
    return _Route(grid, table, rows, nodes, cost, weight)


class _Start:
    """The first segment, from the anchor state to each row of the first column past it."""

    def __init__(self, scenario, plan, limits, anchor, grid, first):
        self.anchor, self.grid, self.check = anchor, grid, scenario.check
        end = float(grid.x1[first])
        points = np.array([anchor.r, 0.5 * (anchor.r + end), end])
        ca, cb, cc, f1, f2 = _coefficients(plan.path, points)
        x2, a = grid.x2, anchor
        span = end - a.r
        self.rdd = (x2 * x2 - a.rd**2) / (2.0 * span)
        with np.errstate(divide="ignore"):
            self.dt = np.where(a.rd + x2 > 0.0, 2.0 * span / (a.rd + x2), np.inf)
        speed2 = np.stack([np.full_like(x2, a.rd**2), 0.5 * (a.rd**2 + x2 * x2), x2 * x2])[
            ..., None
        ]
        accel = self.rdd[None, :, None]
        ok = np.isfinite(self.dt)
        ok &= _inside(
            ca[:, None] * accel + cb[:, None] * speed2 + cc[:, None], limits.bounds("torque")
        )
        ok &= _inside(f1[:, None] * np.sqrt(speed2), limits.bounds("velocity"))
        dt = np.where(ok, self.dt, 1.0)
        self.acceleration = (f1[2][:, None] * x2[None] - f1[0][:, None] * a.rd) / dt[None]  # (n, R)
        if scenario.check == "samples":
            ok &= _inside(f1[:, None] * accel + f2[:, None] * speed2, limits.bounds("acceleration"))
        else:
            ok &= _inside(self.acceleration.T[None], limits.bounds("acceleration"))
            if limits.has("jerk"):
                spacing = 0.5 * (a.dt + dt) if a.dt > 0.0 else dt
                jerk = (self.acceleration - a.acceleration[:, None]) / spacing[None]
                ok &= _inside(jerk.T[None], limits.bounds("jerk"))
        self.ok = ok

    def labels(self, tracking: Tracking, weight: float):
        """(cost, time, acceleration, duration) of the first column's labels."""
        a, x2 = self.anchor, self.grid.x2
        cost = np.full(len(x2), np.inf)
        for j in np.flatnonzero(self.ok):
            cost[j] = _start_cost(a.r, a.rd, self.rdd[j], self.dt[j], a.time, tracking.part, weight)
        time_ = np.where(self.ok, a.time + self.dt, 0.0)
        return (
            cost,
            time_,
            np.where(self.ok[None], self.acceleration, 0.0),
            np.where(self.ok, self.dt, 0.0),
        )


def _inside(values: np.ndarray, bounds) -> np.ndarray:
    """Rows (axis 1) whose values (P, R, n) all lie within bounds (n,), with round-off."""
    lo, hi = bounds
    slack = 1e-12 * (1.0 + np.abs(values))
    return np.all((values >= lo - slack) & (values <= hi + slack), axis=(0, 2))


def _start_cost(x1, x2_from, rdd, duration, start, part, weight) -> float:
    """:func:`dpct.planning.dp.edge_cost` of the first segment, on the new part (tracking)."""
    return float(edge_cost(x1, x2_from, 0.5 * rdd, duration, start, True, part, weight))


def _coefficients(path, r: np.ndarray):
    """a, b, c of the path dynamics and f', f'' at path parameters r, each (P, n)."""
    q, f1, f2 = path.at(r)
    batched = path.robot.batched
    zero = np.zeros_like(q)
    a, b, c = np.empty_like(q), np.empty_like(q), np.empty_like(q)
    q, f1, f2 = (np.ascontiguousarray(x) for x in (q, f1, f2))
    batched.inverse(q, zero, zero, c)
    batched.inverse(q, zero, f1, a)
    batched.inverse(q, f1, f2, b)
    return a - c, b - c, c, f1, f2


def _spliced(plan: Plan, anchor: _Anchor, x1, rd, times) -> Motion:
    """The old nodes before the anchor, then the nodes given; over the old window."""
    old, k = plan.motion, anchor.kept
    return Motion(
        np.concatenate([old.x1[:k], x1]),
        np.concatenate([old.rd[:k], rd]),
        np.concatenate([old.times[:k], times]),
        old.width,
        old.second,
    )


def _joined_motion(plan: Plan, anchor: _Anchor, route: _Route) -> Motion:
    """The old nodes up to the anchor, the anchor, and the route's nodes."""
    x1, rd, times = route.nodes
    return _spliced(
        plan,
        anchor,
        np.concatenate([[anchor.r], x1]),
        np.concatenate([[anchor.rd], rd]),
        np.concatenate([[anchor.time], times]),
    )


def _calmer(limits: Limits, checked, ratio: float) -> Limits:
    """The acceleration limits scaled down by the jerk ratio.

    From the samples' peak where there is none: a smaller r̈ step over the same window is a
    smaller jerk.
    """
    lo, hi = (np.array(b, dtype=float) for b in limits.bounds("acceleration"))
    peak = np.abs(checked.qdd).max(axis=0)
    lo = np.where(np.isfinite(lo), lo, -peak) / ratio
    hi = np.where(np.isfinite(hi), hi, peak) / ratio
    return limits.replace(acceleration=(lo, hi))


# -------------------------------------------------------------------- stopping


def stop(plan: Plan, t: float) -> Plan:
    """Bring the hand to rest on the line within the limits, from the plan's state at t.

    The motion keeps the plan's nodes up to the anchor (see the module docstring), then
    decelerates along the line at the largest rate the torque and acceleration limits allow,
    scaled back until every dense sample holds, to rest. With a jerk or torque-rate limit,
    r̈ ramps from the old motion's to that rate at about the jerk limit's pace, slowed until
    the samples (or (25) on the nodes) hold. Without any torque or acceleration limit, the
    hand stops over half the rest of the line.

    Args:
        plan: the plan being executed.
        t: when to start stopping, on the plan's clock [s].

    Returns:
        A plan on [t, the instant of rest], its objective ``"time"`` (no part), with
        ``origin`` the plan's state at t.

    Raises:
        InvalidInput: ``t`` outside the plan.
        Infeasible: the hand cannot stop before r = 1; the message gives the distance.
    """
    log = Log(where=f"stop at t = {t!r} s")
    result = _stop(plan, _splice_time(plan, t, "stop"), log)
    return dataclasses.replace(result, attempts=log.attempts)


def _stop(plan: Plan, t: float, log: Log) -> Plan:
    """:func:`stop` from a checked ``t``, as a STOP step of ``log`` (its rounds in notes)."""
    started = time.perf_counter()
    scenario = plan.scenario.replace(objective="time", cost=None)
    anchor = _anchor(plan, t)
    with log.step(Stage.STOP) as step:
        braking = _Brakes(plan, scenario, anchor, t)
        x1, times, motion, checked = rounds.held(log, Stage.ROUND, braking, 2 * MAX_ROUNDS).value
        travel = (x1[-1] - anchor.r) * scenario.line.length * 1e3
        step.end(
            Outcome.FOUND,
            notes=(
                f"stopping from t = {t:.6g} s: at rest at r = {x1[-1]:.4f} "
                f"({travel:.1f} mm on) at t = {times[-1]:.6g} s",
            ),
        )
    tf = motion.end
    return assemble(
        scenario, plan.path, plan.dynamics, plan.grid, np.zeros(1, dtype=np.int64), motion,
        checked, tf=tf, dp_cost=tf - t, started=started, start_time=t, origin=plan.at_time(t),
    )  # fmt: skip


class _Brakes:
    """:func:`stop`'s rounds: braking at a share of the limits' rate, eased until it holds.

    A sample over a limit scales the rate back by twice its excess; the jerk or torque
    rate over its limit (or the nodes' (25) with ``check = "nodes"``) slows the ramp of r̈
    and gentles the rate.
    """

    def __init__(self, plan: Plan, scenario: Scenario, anchor: _Anchor, t: float) -> None:
        self.plan, self.scenario, self.anchor, self.t = plan, scenario, anchor, t
        self.scale, self.pace = 1.0, 1.0

    def propose(self) -> rounds.Proposal:
        """The braking motion at the scale and pace so far, on its samples."""
        plan, scenario, anchor = self.plan, self.scenario, self.anchor
        x1, rd, times = _braking(plan, anchor, self.scale, self.pace)
        motion = _spliced(plan, anchor, x1, rd, times)
        samples = sample_times(motion.end, scenario.check_rate, self.t)
        checked = sample_path(scenario, plan.path, samples, *motion.state(samples))
        smooth, limits = plan.smoothing > 0.0, scenario.robot.limits
        excess = dense.excess(checked, limits, smooth)
        ratio = (
            dense.rate_ratio(checked, limits) if smooth else _node_jerk(plan, motion, anchor.kept)
        )
        return rounds.Proposal((x1, times, motion, checked), excess, ratio)

    def adjust(self, proposal: rounds.Proposal) -> tuple[str, ...]:
        """Scale the rate back by the excess; slow the ramp for the jerk and torque rate."""
        worst = max([*proposal.excess.values(), 0.0])
        self.scale *= 1.0 - 2.0 * worst - 1e-9 if worst > 0.0 else 1.0
        if proposal.ratio > 1.0 + dense.TOLERANCE:  # a slower ramp of r̈, and a gentler rate
            factor = 1.05 * proposal.ratio  # (q⃛ has f'' ṙ r̈ in it)
            self.scale, self.pace = self.scale / math.sqrt(factor), self.pace / factor
        return (
            f"braked at {self.scale:.3g} of the limits' rate (ramp {self.pace:.3g}) after a "
            "sample exceeded a limit",
        )

    def exhausted(self, last: rounds.Proposal) -> Infeasible:
        """The stop that still passed a limit."""
        return Infeasible(
            f"the stopping motion still exceeds a limit after {2 * MAX_ROUNDS} rounds",
            f"stop at t = {self.t:.6g} s",
            "relax the limits",
        )


def _braking(plan: Plan, anchor: _Anchor, scale: float, pace: float = 1.0):
    """Nodes (r, ṙ, t) from the anchor to rest, at ``scale`` times the largest deceleration.

    Its ramp (with a jerk or torque-rate limit) runs at ``pace`` times the jerk's.

    Raises:
        Infeasible: rest comes only past r = 1.
    """
    scenario = plan.scenario
    limits = scenario.robot.limits
    step = 0.25 / plan.grid.n1  # a quarter of the plan's columns
    r, v, now = anchor.r, anchor.rd, anchor.time
    x1, rd, times = [r], [v], [now]
    if v <= 0.0:
        return np.array(x1), np.array(rd), np.array(times)
    jerk = limits.has("jerk") or limits.has("torque_rate")  # ramp r̈ from the old one
    rdd, dt_before = anchor.rdd, anchor.dt
    while True:
        ca, cb, cc, f1, f2 = (x[0] for x in _coefficients(plan.path, np.array([r])))
        target = scale * _floor(ca, cb * v * v + cc, limits.bounds("torque"))
        target = max(target, scale * _floor(f1, f2 * v * v, limits.bounds("acceleration")))
        if not np.isfinite(target):
            target = -v * v / max(1.0 - r, 1e-9)  # no limit: stop over half the rest
        if jerk and dt_before > 0.0:  # (25) over the mean of this step's and the last's time
            bound = np.minimum(-limits.jerk_min, limits.jerk_max)
            bound = np.where(np.isfinite(bound), bound, np.abs(anchor.acceleration) / 0.05 + 1e-9)
            ramp = pace * np.min(bound / np.abs(f1))
            target = max(target, rdd - ramp * 0.5 * (dt_before + step / v))
            if plan.smoothing > 0.0:  # the step to rest at the end, smoothed over w
                target = max(target, -ramp * plan.smoothing)
        rdd = target if jerk else min(target, -1e-12)  # under (25): ramping from the old r̈
        if rdd < 0.0 and v * v + 2.0 * rdd * step <= 0.0:  # rest within this step
            distance = -v * v / (2.0 * rdd)
            if r + distance > 1.0 + 1e-12:
                break
            duration = 2.0 * distance / v
            x1.append(r + distance)
            rd.append(0.0)
            times.append(now + duration)
            return np.array(x1), np.array(rd), np.array(times)
        if r + step > 1.0:
            break
        speed = math.sqrt(v * v + 2.0 * rdd * step)
        duration = 2.0 * step / (v + speed)
        r, v, now, dt_before = r + step, speed, now + duration, duration
        x1.append(r)
        rd.append(v)
        times.append(now)
    length = scenario.line.length
    raise Infeasible(
        f"the hand cannot stop on the line: at {anchor.rd * length:.4g} m/s it needs more than "
        f"the {(1.0 - anchor.r) * length * 1e3:.1f} mm left within the limits",
        f"stop at r = {anchor.r:.4f}",
        "stop earlier, or relax the torque and acceleration limits",
        [Blocking("torque"), Blocking("acceleration")],
    )


def _floor(slope: np.ndarray, value: np.ndarray, bounds) -> float:
    """The most negative r̈ with lower <= slope r̈ + value <= upper for every joint."""
    lo, hi = bounds
    with np.errstate(divide="ignore", invalid="ignore"):
        floor = np.where(slope > 0, (lo - value) / slope, (hi - value) / slope)
    floor = np.where(slope != 0, floor, -np.inf)
    return float(np.nanmax(np.where(np.isfinite(floor), floor, -np.inf)))


def _node_jerk(plan: Plan, motion: Motion, kept: int) -> float:
    """Ratio to its limits of the discrete (24) acceleration and (25) jerk.

    Past the old nodes (``check = "nodes"``); 0 without those limits.
    """
    limits = plan.scenario.robot.limits
    first = max(kept - 1, 0)
    r, rd, times = motion.x1[first:], motion.rd[first:], motion.times[first:]
    if len(r) < 2:
        return 0.0
    acceleration, jerk = node_forms(r, rd, times, plan.path)
    if first > 0:  # (25) of the first segment kept is against the one before it, not rest
        jerk = jerk[1:]
    ratio = float(peak_ratios(acceleration, *limits.bounds("acceleration")).max())
    if limits.has("jerk") and len(jerk):
        ratio = max(ratio, float(peak_ratios(jerk, *limits.bounds("jerk")).max()))
    return ratio
