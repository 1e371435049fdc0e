"""Re-planning from a moving state (dpct.replan) and stopping (dpct.stop).

Each re-plan is re-checked by ``verify`` (the conftest wraps ``dpct.plan`` only, so these
tests call it), which checks it from its splice state: the old plan's (q, q̇, q̈) at t,
computed from the old plan's own motion.
"""

from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest

import dpct
from dpct.errors import Infeasible, InvalidInput, WindowTooShort
from dpct.planning.replanning import Decision

from conftest import EXAMPLES

CASES = [("paper_case1", 0.5), ("paper_case1", 1.2), ("paper_case2", 0.7),
         ("ur10_tool_down", 0.5), ("paper_case2_samples", 0.9)]  # fmt: skip


@pytest.fixture(scope="module")
def plans():
    return {name: dpct.plan(dpct.Scenario.from_toml(EXAMPLES / f"{name}.toml"))
            for name in {name for name, _ in CASES}}  # fmt: skip


def _check(plan, t, replanned):
    report = dpct.verify(replanned)
    assert report.ok, report.failures
    assert replanned.start_time == t and replanned.trajectory.t[0] == t
    for old, new in zip(plan.at_time(t), replanned.at_time(t), strict=True):
        np.testing.assert_allclose(new, old, rtol=0, atol=1e-12)


@pytest.mark.parametrize(("name", "t"), CASES)
def test_a_faster_belt_is_caught_from_the_splice(plans, name, t):
    """2 % faster belt: the re-plan starts from the old state, C² across the splice on the
    samples (q̈ 1 ms after the splice within 2 ms of the jerk limit, or of the peak q⃛, from
    q̈ 1 ms before it), meets every limit and catches the part before tf."""
    plan = plans[name]
    scenario = plan.scenario
    replanned = dpct.replan(plan, t, belt_velocity=1.02 * scenario.belt_velocity)
    _check(plan, t, replanned)
    assert replanned.settling_time is not None and replanned.settling_time < replanned.tf
    assert replanned.tf == pytest.approx(replanned.scenario.window)
    if scenario.check == "samples":
        before, after = plan.at_time(t - 1e-3)[2], replanned.at_time(t + 1e-3)[2]
        peak = np.maximum(np.abs(plan.trajectory.qddd).max(axis=0),
                          np.abs(replanned.trajectory.qddd).max(axis=0))  # fmt: skip
        jerk = np.minimum(scenario.robot.limits.jerk_max, peak)
        assert np.all(np.abs(after - before) <= jerk * 2e-3 * (1 + 1e-6) + 1e-9)


@pytest.mark.parametrize(("name", "t"), CASES)
def test_a_re_plan_with_nothing_changed_settles_as_planned(plans, name, t):
    """A belt 1e-9 faster runs the whole re-plan (not the shortcut for an unchanged part):
    it settles within 2 % of the old plan, on the same part."""
    plan = plans[name]
    replanned = dpct.replan(plan, t, belt_velocity=(1 + 1e-9) * plan.scenario.belt_velocity)
    _check(plan, t, replanned)
    expected = max(plan.settling_time, t)
    assert replanned.settling_time == pytest.approx(expected, rel=0.02)
    same = dpct.replan(plan, t)
    assert same.settling_time == pytest.approx(expected, abs=1e-3)
    assert same.attempts[0].method == Decision.CONTINUE.value


CATCHES = [("paper_case1", 0.25), ("paper_case1", 0.5), ("ur10_tool_down", 0.5),
           ("ur10_tool_down", 0.75), ("paper_case2_samples", 0.5)]  # fmt: skip


@pytest.fixture(scope="module")
def catches():
    return {name: dpct.plan(dpct.Scenario.from_toml(EXAMPLES / f"{name}.toml").replace(
                objective="catch", cost=None))
            for name in {name for name, _ in CATCHES}}  # fmt: skip


@pytest.mark.parametrize(("name", "share"), CATCHES)
def test_a_catch_re_planned_with_nothing_changed_settles_where_the_plan_does(catches, name, share):
    """A belt 1e-9 faster, at a share of the way to the catch: the whole re-plan from the
    moving state (or from rest, before the arm leaves it) catches when the plan does."""
    plan = catches[name]
    t = share * plan.settling_time
    replanned = dpct.replan(plan, t, belt_velocity=(1 + 1e-9) * plan.scenario.belt_velocity)
    _check(plan, t, replanned)
    step = 1.0 / plan.scenario.rate
    assert abs(replanned.settling_time - plan.settling_time) <= 2 * step


@pytest.mark.parametrize(("name", "share"), CATCHES)
def test_a_catch_re_planned_at_rest_is_never_later_than_from_rest(catches, name, share):
    """Re-planned for a 2 % faster belt while the arm is still at rest, or from the moving
    state: never later than a plan from rest at the splice that knew the belt, where the arm
    has not moved (the same problem), and caught before tf either way."""
    plan = catches[name]
    scenario = plan.scenario
    t = share * plan.settling_time
    faster = 1.02 * scenario.belt_velocity
    replanned = dpct.replan(plan, t, belt_velocity=faster)
    _check(plan, t, replanned)
    assert replanned.settling_time is not None
    if replanned.origin is None:  # the arm was at rest: the same as a plan from there
        moved = scenario.replace(
            part_start=scenario.part_position(t) - t * faster, belt_velocity=faster
        )
        fresh = dpct.plan(moved, start=t)
        assert replanned.settling_time <= fresh.settling_time + 1.0 / scenario.rate


def test_the_part_seen_ahead_and_a_re_plan_of_a_re_plan(plans):
    plan = plans["paper_case1"]
    scenario = plan.scenario
    seen = scenario.part_position(1.0) + 0.002 * scenario.line.direction
    first = dpct.replan(plan, 1.0, part_position=seen)
    _check(plan, 1.0, first)
    np.testing.assert_allclose(first.scenario.part_position(1.0), seen, atol=1e-12)
    second = dpct.replan(first, 1.3, belt_velocity=0.98 * scenario.belt_velocity)
    _check(first, 1.3, second)


def test_edge_tables_are_freed_with_their_plans(plans):
    """No reference cycle holds a plan's table (3 MB of masks on case 2): a tracking loop's
    re-plans, or a sweep's plans, are freed as they go, not at the next garbage collection.
    Case 1's plan rides its last columns (a table restricted from its base), and case 2's
    re-plan has a row moved to the new belt speed (a table of its own)."""
    plan = plans["paper_case2"]
    replanned = dpct.replan(plan, 0.7, belt_velocity=1.02 * plan.scenario.belt_velocity)
    fresh = dpct.plan(plans["paper_case1"].scenario)
    tables = [weakref.ref(p.edge_table) for p in (replanned, fresh)]
    moved, ridden = (table() for table in tables)
    assert moved.base is moved is not plan.edge_table  # a row moved: its own base
    assert ridden.ride > 0 and ridden.base is not ridden  # restricted from its base
    del moved, ridden
    gc.disable()
    try:
        del replanned, fresh
        assert [table() for table in tables] == [None, None]
    finally:
        gc.enable()


def test_a_share_of_the_ladder_finds_what_the_whole_ladder_finds(plans):
    """Case 2 at 0.5 s with the belt 2 % faster: the whole ladder finds its route only at
    its fourth weight, λ = 0.1 (after 0, 10⁻³ and 10⁻² fail). With two tries a re-plan, each
    retry takes the predecessor's λ (0) and the next other one: the first two retries fail,
    the third finds the same plan."""
    plan = plans["paper_case2"]
    belt = 1.02 * plan.scenario.belt_velocity
    whole = dpct.replan(plan, 0.5, belt_velocity=belt)
    assert plan.weight == 0.0 and whole.weight == pytest.approx(0.1)
    for retry in (0, 1):
        with pytest.raises(Infeasible):
            dpct.replan(plan, 0.5, belt_velocity=belt, tries=2, retry=retry)
    third = dpct.replan(plan, 0.5, belt_velocity=belt, tries=2, retry=2)
    assert third.weight == whole.weight
    np.testing.assert_array_equal(third.motion.rd, whole.motion.rd)
    np.testing.assert_array_equal(third.trajectory.q, whole.trajectory.q)


def test_a_re_plan_before_the_arm_moves_is_a_plan_from_rest(plans):
    plan = plans["ur10_tool_down"]
    scenario = plan.scenario
    replanned = dpct.replan(plan, 0.05, belt_velocity=1.05 * scenario.belt_velocity)
    assert dpct.verify(replanned).ok and replanned.origin is None
    assert replanned.start_time == 0.05 and replanned.dwell >= 0.0
    assert replanned.attempts[0].method == Decision.FROM_REST.value


def test_the_step_and_the_infeasible_speed_up_end_clearly(plans):
    """A 20 % step of the belt is caught; a belt three times as fast cannot be, and says
    so with the usual errors."""
    plan = plans["paper_case1"]
    belt = plan.scenario.belt_velocity
    stepped = dpct.replan(plan, 0.5, belt_velocity=1.2 * belt)
    assert dpct.verify(stepped).ok
    with pytest.raises(Infeasible) as info:
        dpct.replan(plan, 1.2, belt_velocity=3.0 * belt)
    assert "replan" in info.value.where


def test_a_part_already_past_the_line_is_named(plans):
    """A part seen past hand.end cannot be caught: a plain Infeasible that says so."""
    plan = plans["paper_case1"]
    line = plan.scenario.line
    past = line.start + 1.1 * line.length * line.direction
    with pytest.raises(Infeasible, match="cannot be caught any more") as info:
        dpct.replan(plan, 1.0, part_position=past)
    assert "replan at t = 1 s" in info.value.where and "inf" not in str(info.value)


def test_a_stopped_belt_stops_the_hand(plans):
    plan = plans["paper_case1"]
    halted = dpct.replan(plan, 1.0, belt_velocity=np.zeros(3))
    assert halted.attempts[0].method == Decision.STOP.value
    assert halted.scenario.objective == "time"
    np.testing.assert_allclose(halted.trajectory.qd[-1], 0.0, atol=1e-9)
    with pytest.raises(InvalidInput, match="a stop plan has no part to re-plan for"):
        dpct.replan(halted, 1.1, belt_velocity=[0.2, 0.0, 0.0])  # the belt runs again


def test_a_belt_below_the_velocity_tolerance_stops_the_hand(plans):
    """A belt the scenario would refuse (docs/design.md §2.8) counts as stopped: the hand stops.

    The part 5 mm from hand.end gets there within the horizon, even at 0.9 mm/s.
    """
    plan = plans["paper_case1"]
    s = plan.scenario
    seen, slow = s.hand_end - 0.005 * s.line.direction, 0.9e-3 * s.line.direction
    halted = dpct.replan(plan, 1.5, part_position=seen, belt_velocity=slow)
    assert halted.attempts[0].method == Decision.STOP.value
    assert (
        halted.attempts[0]
        .notes[0]
        .startswith(
            "the belt runs at 0.0009 m/s, below the settling velocity tolerance 0.001 m/s, so a "
            "hand at rest counts as moving with the part: the hand stops at r = "
        )
    )
    assert halted.scenario.objective == "time"
    _check(plan, 1.5, halted)


def test_a_part_run_ahead_needs_the_time_to_catch_up(plans):
    """A part seen 30 % faster late in the plan is ahead of the hand: the window left is
    shorter than the time the hand needs to close the gap at the fastest speed the limits
    allow, and the error says both."""
    plan = plans["paper_case1"]
    s = plan.scenario
    for t in (1.455, 1.5):
        seen = s.part_start + 1.3 * s.belt_velocity * t
        with pytest.raises(WindowTooShort) as info:
            dpct.replan(plan, t, part_position=seen, belt_velocity=1.3 * s.belt_velocity)
        error = info.value
        assert error.needed > error.window + 0.005  # visibly apart at the message's 1 ms
        assert f"{error.window:.3f}" in str(error) and f"{error.needed:.3f}" in str(error)


STOPS = [("paper_case1", 1.5), ("paper_case2", 0.8), ("ur10_tool_down", 1.2),
         ("paper_case2_samples", 1.0)]  # fmt: skip


@pytest.mark.parametrize(("name", "t"), STOPS)
def test_stop_brings_the_hand_to_rest_on_the_line_within_the_limits(plans, name, t):
    plan = plans[name]
    halted = dpct.stop(plan, t)
    _check(plan, t, halted)
    traj = halted.trajectory
    np.testing.assert_allclose(traj.qd[-1], 0.0, atol=1e-9)
    np.testing.assert_allclose(traj.qdd[-1], 0.0, atol=1e-9)
    assert traj.r[-1] <= 1.0 and np.all(np.diff(traj.r) >= -1e-12)


def test_stop_too_close_to_the_end_gives_the_distance(plans):
    """Case 2 near the end of its line: the jerk-limited ramp of r̈ needs more than is left."""
    with pytest.raises(Infeasible, match="mm left"):
        dpct.stop(plans["paper_case2"], 1.8)


@pytest.mark.parametrize(
    ("kwargs", "what"),
    [
        ({"t": -0.1}, "outside the plan"),
        ({"t": 5.0}, "outside the plan"),
        ({"t": "soon"}, "must be a time"),
        ({"t": "0.5"}, "must be a time"),
        ({"t": True}, "must be a time"),
        ({"t": 1.0, "part_position": ["-0.8", "1.732", "0"]}, "3 finite numbers"),
        ({"t": 1.0, "belt_velocity": [True, False, False]}, "3 finite numbers"),
        ({"t": 1.0, "part_position": [-0.5, 1.74, 0.0]}, "mm off the line"),
        ({"t": 1.0, "belt_velocity": [0.2, 0.02, 0.0]}, "deg off the line"),
        ({"t": 1.0, "belt_velocity": [0.2, np.nan, 0.0]}, "3 finite numbers"),
        ({"t": 1.0, "tries": 0}, "tries is 0"),
        ({"t": 1.0, "tries": True}, "tries is True"),
        ({"t": 1.0, "retry": -1}, "retry is -1"),
    ],
)
def test_bad_input_is_named(plans, kwargs, what):
    with pytest.raises(InvalidInput, match=what) as info:
        dpct.replan(plans["paper_case1"], **kwargs)
    assert "replan" in info.value.where and "\n" not in str(info.value)


def test_the_longest_ride_is_found_from_any_hint():
    """The catch's bisection over ride lengths (``longest_fit``, as plans and re-plans run it),
    against a monotone oracle: for every longest ride in [least, most], every ride known to
    fit below it and every hint (in range or past it), it finds that longest ride and the
    value found there, and costs at most the hint, its neighbour and a bisection of the rest.
    """
    from dpct.planning.planner import longest_fit

    least, most = 2, 8
    for longest in range(least, most + 1):
        for known in range(least, longest + 1):
            for hint in [None, *range(0, most + 3)]:
                asked = []

                def fits(columns, longest=longest, asked=asked):
                    asked.append(columns)
                    return f"ride {columns}" if columns <= longest else None

                found = longest_fit(fits, known, most, f"ride {known}", hint)
                assert found == (longest, f"ride {longest}"), (longest, known, hint, asked)
                assert all(known < c <= most for c in asked) and len(set(asked)) == len(asked)
                assert len(asked) <= 2 + int(np.ceil(np.log2(most - known + 1)))


def test_the_longest_ride_is_found_when_not_even_the_shortest_is_known_to_fit():
    """As the catch plan asks it: low is tried only where neither the hint nor its neighbour
    fits (a fit says that low fits too), each ride at most once; None when low does not fit."""
    from dpct.planning.planner import longest_fit

    least, most = 2, 8
    for longest in range(least - 1, most + 1):  # least - 1: nothing fits
        for hint in [None, *range(0, most + 3)]:
            asked = []

            def fits(columns, longest=longest, asked=asked):
                asked.append(columns)
                return f"ride {columns}" if columns <= longest else None

            found = longest_fit(fits, least, most, hint=hint)
            expected = None if longest < least else (longest, f"ride {longest}")
            assert found == expected, (longest, hint, asked)
            assert all(least <= c <= most for c in asked) and len(set(asked)) == len(asked)
            assert len(asked) <= 3 + int(np.ceil(np.log2(most - least + 1)))
            if hint is not None and least < hint <= longest:
                assert least not in asked  # the hint fitted: low needs no try


@pytest.mark.parametrize("t", [-0.1, 10.0, float("nan"), "soon", [0.5, True]])
def test_a_time_outside_the_plan_or_not_a_time_is_named_by_at_time(plans, t):
    with pytest.raises(InvalidInput, match=r"Plan\.at_time"):
        plans["paper_case1"].at_time(t)


def test_figures_in_an_outside_time_tell_the_time_from_the_end(plans):
    plan = plans["paper_case1"]
    late = plan.tf * (1 + 1e-9)  # printed with 6 digits, it equals tf
    for call in (plan.at_time, lambda t: dpct.replan(plan, t), lambda t: dpct.stop(plan, t)):
        with pytest.raises(InvalidInput) as info:
            call(late)
        shown = info.value.what.removeprefix("t = ").split(" s is outside the plan's [")
        assert float(shown[0]) == late and float(shown[1].split(", ")[1][:-3]) == plan.tf


def test_stop_names_itself_in_its_errors(plans):
    with pytest.raises(InvalidInput) as info:
        dpct.stop(plans["paper_case1"], -1.0)
    assert info.value.where == "stop"


def test_at_time_refuses_a_two_dimensional_array(plans):
    """A (1, 2) array was flattened to two times and answered with shape (2, n)."""
    with pytest.raises(InvalidInput, match=r"1-D array of times, got shape \(1, 2\)"):
        plans["paper_case1"].at_time(np.array([[0.1, 0.2]]))
