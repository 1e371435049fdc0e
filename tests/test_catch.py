"""The earliest catch (objective kind "catch") against a physical bound, and the edge costs.

The bound is computed here on its own: the two-link arm's closed-form IK and its derivatives,
Pinocchio's RNEA for the torque coefficients, and the forward maximum-acceleration curve from
rest integrated on a fine grid of r. The hand cannot ride with the part before that curve
reaches the part's speed, at r*, and the part passes r* at (r* − x̃1(t0)) / x̃2. Settled
means within the settling tolerances, so the lower bound takes the speed less its tolerance
and the part the position tolerance earlier.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import dpct
from dpct.errors import InvalidScenario, WindowTooShort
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
    """Torque limits only: within 1 % of the bound or one column's part travel (whichever is
    larger), plus one sample, the resolution of the settling time. On the samples, the
    smoothing's ramps (at most 1.5 w) come on top."""
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    bound, lowest = catch_bound(scenario), catch_bound(scenario, tolerant=True)
    assert bound == pytest.approx(0.825, abs=0.003)  # the estimate: 65 mm to speed
    allowed = max(0.01 * bound, column_travel(scenario)) + 1.0 / scenario.rate
    nodes = dpct.plan(scenario.replace(objective="catch", check="nodes"))
    assert lowest <= nodes.settling_time <= bound + allowed
    samples = dpct.plan(scenario.replace(objective="catch"))
    assert lowest <= samples.settling_time <= bound + allowed + 1.5 * samples.smoothing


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
