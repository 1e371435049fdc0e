"""The earliest catch (objective kind "catch") against a physical bound, and the edge costs.

The bound is computed here on its own: the two-link arm's closed-form IK and its derivatives,
Pinocchio's RNEA for the torque coefficients, and the forward maximum-acceleration curve from
rest integrated on a fine grid of r. The hand cannot ride with the part before that curve
reaches the part's speed, at r*, and the part passes r* at (r* − x̃1(t0)) / x̃2. Settled
means within the settling tolerances, so the lower bound takes the speed less its tolerance
and the part the position tolerance earlier.
"""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin
import pytest

import dpct
from dpct.errors import InvalidScenario, WindowTooShort
from dpct.planning import catch
from dpct.planning.attempts import Outcome, Stage
from test_joint_path import closed_form_derivatives

from conftest import EXAMPLES, PAPER_END, PAPER_START, PLANAR2, two_link_ik


def catch_bound(scenario: dpct.Scenario, tolerant: bool = False, step: float = 2e-4) -> float:
    """The earliest catch a motion from rest can make under torque, velocity and acceleration
    limits (no jerk limit), along the paper's line [s]: at the part's speed and position, or,
    ``tolerant``, within the settling tolerances of them (a true lower bound)."""
    model = pin.buildModelFromUrdf(str(PLANAR2))
    data = model.createData()
    start, end = np.array(PAPER_START, float), np.array(PAPER_END, float)
    limits = scenario.robot.limits
    zero = np.zeros(2)

    def ceiling(r, v2):
        """Largest r̈ the limits allow at (r, ṙ²), and the largest ṙ² there."""
        q = two_link_ik(start + r * (end - start))
        f1, f2 = closed_form_derivatives(q, (end - start)[:2])
        g = pin.rnea(model, data, q, zero, zero)
        rows = [  # (a, b, c) of a r̈ + b ṙ² + c within [lo, hi]
            (pin.rnea(model, data, q, zero, f1) - g, pin.rnea(model, data, q, f1, f2) - g, g,
             *limits.bounds("torque")),
            (f1, f2, zero, *limits.bounds("acceleration")),
        ]  # fmt: skip
        top = np.inf
        for a, b, c, lo, hi in rows:
            with np.errstate(divide="ignore", invalid="ignore"):
                bound = np.where(a > 0, (hi - b * v2 - c) / a, (lo - b * v2 - c) / a)
            top = min(top, np.nanmin(np.where(a != 0, bound, np.inf)))
        vlo, vhi = limits.bounds("velocity")
        cap = np.min(np.where(f1 > 0, vhi / f1, vlo / f1) ** 2)
        return top, cap

    length = np.linalg.norm(end - start)
    speed = scenario.part_speed
    slack = (scenario.settle_velocity_tol / length, scenario.settle_position_tol / length)
    speed_slack, position_slack = slack if tolerant else (0.0, 0.0)
    settled = (speed - speed_slack) ** 2
    r, v2 = 0.0, 0.0
    while r < 1.0:
        top, cap = ceiling(r, v2)
        v2 = min(v2 + 2.0 * top * step, cap)
        r += step
        if v2 >= settled:
            return (r - position_slack - scenario.part_offset) / speed
    raise AssertionError("the hand never reaches the part's speed")


def column_travel(scenario) -> float:
    """The part's time across one column [s]."""
    return 1.0 / scenario.n1 / scenario.part_speed


def test_case1_catches_at_the_physical_bound():
    """Torque limits only. On the samples (the reachable-set catch): at or above the bound
    with the tolerances, and within 2 % of the exact one. On the nodes (the DP's): within
    1 % of the bound or one column's part travel (whichever is larger), plus one sample,
    the resolution of the settling time."""
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    bound, lowest = catch_bound(scenario), catch_bound(scenario, tolerant=True)
    assert bound == pytest.approx(0.825, abs=0.003)  # the estimate: 65 mm to speed
    allowed = max(0.01 * bound, column_travel(scenario)) + 1.0 / scenario.rate
    nodes = dpct.plan(scenario.replace(objective="catch", check="nodes"))
    assert lowest <= nodes.settling_time <= bound + allowed
    samples = dpct.plan(scenario.replace(objective="catch"))
    assert lowest <= samples.settling_time <= 1.02 * bound


def test_case2_catches_within_the_jerk_allowance():
    """All limits, the paper's discrete forms: the bound without the jerk limit, plus the jerk
    allowance 2 max(a / j) plus one segment."""
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case2.toml")
    free = scenario.replace(robot=scenario.robot.with_limits(jerk=np.inf))
    bound = catch_bound(free, tolerant=True)
    plan = dpct.plan(scenario.replace(objective="catch"))
    limits = scenario.robot.limits
    allowance = (
        2 * np.max(limits.acceleration_max / limits.jerk_max) + np.diff(plan.node_times).max()
    )
    assert bound <= plan.settling_time <= bound + allowance


@pytest.mark.parametrize("example", ["paper_case1", "paper_case2", "ur10_tool_down"])
def test_catch_is_never_later_than_tracking(example):
    scenario = dpct.Scenario.from_toml(EXAMPLES / f"{example}.toml")
    catch = dpct.plan(scenario.replace(objective="catch"))
    tracking = dpct.plan(scenario)
    assert catch.settling_time <= tracking.settling_time + 1.0 / scenario.rate
    assert catch.to_dict()["scenario"]["objective"] == {"kind": "catch"}


def test_paper_cost_reproduces_the_paper_closer():
    """Eq. (30) as written, the default, against (19) integrated, on case 1 with the paper's
    discrete forms: it catches earlier (the paper reports 0.80 s)."""
    base = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml").replace(check="nodes")
    paper, integral = dpct.plan(base), dpct.plan(base.replace(cost="integral"))
    assert base.edge_cost == "paper" and paper.to_dict()["scenario"]["objective"]["cost"] == "paper"
    assert paper.settling_time < integral.settling_time


@pytest.mark.parametrize(
    ("changes", "what"),
    [
        ({"cost": "median"}, "unknown cost"),
        ({"cost": "paper", "objective": "catch"}, "tracking"),
        ({"cost": "integral", "objective": "time"}, "tracking"),
        ({"cost": "paper", "timing": "state"}, "integrates"),
        ({"objective": "fastest"}, "unknown objective"),
    ],
)
def test_bad_objective_keys_are_named(changes, what):
    base = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    with pytest.raises(InvalidScenario, match=what) as info:
        base.replace(**changes)
    assert info.value.key.startswith("objective.")


def test_a_catch_that_cannot_fit_the_window_says_how_long_it_needs():
    """The part 25 cm ahead of the hand on the 30 cm line leaves 0.25 s: too short."""
    base = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    scenario = base.replace(
        part_start=base.hand_start + np.array([0.25, 0.0, 0.0]), objective="catch"
    )
    with pytest.raises(WindowTooShort) as info:
        dpct.plan(scenario)
    assert info.value.window == pytest.approx(0.25) and info.value.needed > 0.25


# ------------------------------------------------ the reachable-set search on its own


def double_integrator(size: int, length: float, accel: float):
    """Stages of a path whose only limit is |r̈| <= accel, on ``size`` nodes over [0, length]."""
    r = np.linspace(0.0, length, size)
    ones = np.ones((size, 1))
    return catch.Stages(
        r, np.hstack([ones, -ones]), np.zeros((size, 2)), accel * np.hstack([ones, ones]),
        np.full(size, np.inf),
    )  # fmt: skip


def test_the_earliest_catch_from_rest_is_the_closed_form():
    """|r̈| <= a, the part d behind at speed v: the hand waits, then reaches v at r = v²/2a
    just as the part does, at (v²/2a + d)/v."""
    a, v, d = 2.0, 0.5, 0.1
    found = catch.earliest(double_integrator(401, 1.0, a), -d, v, catch.Start(), 1.0)
    assert found.time == pytest.approx((v**2 / (2 * a) + d) / v, abs=1e-6)
    assert found.position == pytest.approx(v**2 / (2 * a), abs=1e-6)
    assert found.rd[0] == 0.0 and found.times[1] - found.times[0] > 0.0


def test_the_earliest_catch_from_a_moving_state_is_the_closed_form():
    """|r̈| <= a, the hand riding at the part's speed v with the part d ahead: full
    acceleration for τ, then full deceleration for τ, gains a τ² = d, so the catch is at
    2 sqrt(d / a), and the hand cannot wait or be slower."""
    a, v, d = 2.0, 0.5, 0.01
    start = catch.Start(0.0, v * v, 0.0, moving=True)
    found = catch.earliest(double_integrator(2001, 1.0, a), d, v, start, 1.0)
    assert found.time == pytest.approx(2.0 * np.sqrt(d / a), rel=2e-3)
    assert found.rd.max() == pytest.approx(v + a * np.sqrt(d / a), rel=2e-3)


def brute_force_time(stages, k: int, target: float, levels: int) -> float:
    """The fastest time from rest at node 0 to x = target at node k, every intermediate x on
    ``levels`` levels up to four times the target (or the velocity bound), by enumeration;
    each segment's constant r̈ checked against the rows of both its nodes, as the stages
    define them."""
    top = min(float(stages.xv[: k + 1].min()), 4.0 * target)
    grid = np.linspace(0.0, top, levels)
    middle = np.array(list(itertools.product(grid, repeat=k - 1)))
    x = np.hstack([np.zeros((len(middle), 1)), middle, np.full((len(middle), 1), target)])
    h = np.diff(stages.r[: k + 1])
    u = np.diff(x, axis=1) / (2.0 * h)
    ok = np.ones(len(x), bool)
    for i in range(k):
        for node, xi in ((i, x[:, i]), (i + 1, x[:, i + 1])):
            rows = stages.A[node] * u[:, i, None] + stages.B[node] * xi[:, None]
            ok &= np.all(rows <= stages.C[node] + 1e-12, axis=1)
    speed = np.sqrt(x[ok])
    with np.errstate(divide="ignore"):
        times = np.sum(2.0 * h / (speed[:, :-1] + speed[:, 1:]), axis=1)
    return float(times.min()) if len(times) else np.inf


def test_the_fastest_motion_beats_every_motion_on_a_grid_of_speeds():
    """Paper case 1's stages on 5 nodes: the reachable-set motion to the part's speed at
    the last node is no slower than the best of every motion through 25 speed levels per
    node (and than the best through 121, which comes within 3 % of it)."""
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    plan = dpct.plan(scenario.replace(objective="catch"))
    full = catch.stages(plan.dynamics, scenario.robot.limits)
    k = 4
    nodes = full.part(0, 5 * 4)  # every 4th sample over the first 20: a wider spacing
    nodes = catch.Stages(*(getattr(nodes, n)[::4] for n in ("r", "A", "B", "C", "xv")))
    target = (0.6 * scenario.part_speed) ** 2
    found = catch.reach(nodes.part(0, k + 1), 0.0, (target, target))
    coarse, brute = (brute_force_time(nodes, k, target, levels) for levels in (25, 121))
    assert np.isfinite(coarse) and found is not None
    assert found.duration <= brute * (1 + 1e-9) and brute <= coarse
    assert found.duration >= brute / 1.03


def test_a_jerk_limited_re_catch_is_the_profile_averaged_and_on_the_part():
    """The UR10 re-caught three quarters of the way for a belt 2 % faster, by the averaged
    hand's jerk-limited motion: the nodes' first average, B_a r in closed form from the
    nodes, follows the jerk profile integrated from its start state, and after the profile
    ends the smoothed hand rides on the part to within round-off."""
    from dpct.planning import jerk_catch

    scenario = dpct.Scenario.from_toml(EXAMPLES / "ur10_tool_down.toml").replace(objective="catch")
    plan = dpct.plan(scenario)
    t = plan.dwell + 0.75 * (plan.settling_time - plan.dwell)
    seen = {}
    original = jerk_catch.nodes

    def spy(motion, anchor, phases, until):
        seen.update(anchor=anchor, phases=phases)
        return original(motion, anchor, phases, until)

    jerk_catch.nodes = spy
    try:
        replanned = dpct.replan(plan, t, belt_velocity=1.02 * scenario.belt_velocity)
    finally:
        jerk_catch.nodes = original
    (kept,) = [a for a in replanned.attempts[0].steps if a.outcome is Outcome.KEPT]
    assert kept.stage is Stage.CANDIDATE and kept.method == "averaged hand"
    motion, old = replanned.motion, plan.motion
    start = seen["anchor"].time - 0.5 * old.width
    position, speed, accel = old.first_average(start)
    tau = start
    for duration, jerk in seen["phases"]:  # the profile, integrated phase by phase
        for s in np.linspace(0.0, duration, 4)[1:]:
            expected = (
                position + speed * s + accel * s * s / 2 + jerk * s**3 / 6,
                speed + accel * s + jerk * s * s / 2,
                accel + jerk * s,
            )
            got = motion.first_average(tau + s)
            assert np.allclose(got, expected, atol=1e-9, rtol=1e-7)
        position, speed, accel = (
            position + speed * duration + accel * duration**2 / 2 + jerk * duration**3 / 6,
            speed + accel * duration + jerk * duration**2 / 2,
            accel + jerk * duration,
        )
        tau += duration
    moved = replanned.scenario
    later = tau + np.linspace(0.02, 0.3, 8)
    r = motion.state(later)[0]
    assert np.allclose(r, moved.part_offset + moved.part_speed * later, atol=1e-9)


def test_the_averaged_hands_samples_are_ruckigs_trajectory():
    """jerk_catch.trace integrates the profile's phases as Ruckig's own trajectory does."""
    from ruckig import InputParameter, Ruckig, Trajectory

    from dpct.planning import jerk_catch

    state, part_speed, bounds = (0.02, -0.4, 3.5), 0.75, (1.0, -3.3, 3.0, 28.0)
    phases = jerk_catch.profile(state, part_speed, bounds)
    start = (0.5, 0.1)  # τ0 [s], the part's r at τ = 0
    r, rd, rdd, rddd = jerk_catch.trace(state, part_speed, start, phases)
    given = InputParameter(1)
    given.current_position, given.current_velocity = [state[0]], [state[1]]
    given.current_acceleration = [state[2]]
    given.target_position, given.target_velocity, given.target_acceleration = [0.0], [0.0], [0.0]
    given.max_velocity, given.min_velocity = [bounds[0] - part_speed], [-part_speed]
    given.min_acceleration, given.max_acceleration = [bounds[1]], [bounds[2]]
    given.max_jerk = [bounds[3]]
    trajectory = Trajectory(1)
    Ruckig(1).calculate(given, trajectory)
    edges = np.concatenate([[0.0], np.cumsum([d for d, _ in phases])])
    samples = jerk_catch.PHASE_SAMPLES
    tau = np.concatenate(
        [a + np.linspace(0.0, b - a, samples) for a, b in itertools.pairwise(edges)]
    )
    assert trajectory.duration == pytest.approx(edges[-1], abs=1e-12)
    for k, at in enumerate(tau):
        e, v, a = (x[0] for x in trajectory.at_time(at)[:3])
        assert r[k] == pytest.approx(start[1] + part_speed * (start[0] + at) + e, abs=1e-9)
        assert rd[k] == pytest.approx(part_speed + v, abs=1e-9)
        assert rdd[k] == pytest.approx(a, abs=1e-9)
    assert set(rddd) <= {j for _, j in phases}


@pytest.mark.parametrize(("fraction", "scale"), [(0.5, 1.02), (0.5, 1.05), (0.75, 1.02)])
def test_a_re_catch_is_within_20_ms_of_the_continuous_time_bound(fraction, scale):
    """The UR10 re-caught for a faster belt settles within 20 ms of the earliest exact catch
    from the same state, and not before the earliest tolerance-settled one: the
    continuous-time optima of ../shared/tools/ocp_bound (CasADi and IPOPT, every limit in
    continuous time, validated at 1 kHz), cached by benchmarks/catch_bound.py for this very
    start state."""
    import json

    from conftest import ROOT

    name = f"ur10_tool_down_replan_{fraction:g}_belt_x{scale:g}"
    cached = json.loads((ROOT / "benchmarks/results/ocp_bound" / f"{name}.json").read_text())
    scenario = dpct.Scenario.from_toml(EXAMPLES / "ur10_tool_down.toml").replace(objective="catch")
    plan = dpct.plan(scenario)
    t = plan.dwell + fraction * (plan.settling_time - plan.dwell)
    state = [t, *(float(x) for x in plan.motion.state(t)[:3])]
    assert np.allclose(state, cached["request"]["start_state"], atol=1e-6), (
        "the plan from rest changed: recompute the bound with "
        "python benchmarks/catch_bound.py --replan --recompute"
    )
    replanned = dpct.replan(plan, t, belt_velocity=scale * scenario.belt_velocity)
    assert dpct.verify(replanned).ok
    bound = cached["bound"]  # no motion settles before its tolerance-settled optimum
    assert bound["tol_time"] - 1e-3 <= replanned.settling_time <= bound["catch_time"] + 0.02
