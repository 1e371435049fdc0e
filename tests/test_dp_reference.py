"""The compiled DP kernels against the plain NumPy reference: same edges, path and J."""

import numpy as np
import pytest

import dpct
from dpct.planning.dp import EdgeTable, Tracking
from dpct.planning.grid import Grid
from dpct.planning.reference import ReferenceTable

from conftest import EXAMPLES


def _problem(example: str, n1: int, n2: int, limits=None):
    scenario = dpct.Scenario.from_toml(EXAMPLES / example).replace(n1=n1, n2=n2)
    if limits:
        scenario = scenario.replace(robot=scenario.robot.with_limits(**limits))
    r = np.linspace(0.0, 1.0, 2 * n1 + 1)
    path = dpct.build_joint_path(scenario.robot, scenario.line, r, scenario.q0)
    return scenario, dpct.build_path_dynamics(path)


CASES = {
    "case 1, 50 x 100": ("paper_case1.toml", 50, 100, {}),
    "case 2, 50 x 400": ("paper_case2.toml", 50, 400, {}),
    "case 2, 20 x 60 (infeasible jerk)": ("paper_case2.toml", 20, 60, {}),
    "ur5, 100 x 200": ("ur5_tool_down.toml", 100, 200, {}),
    # torque alone, tight and asymmetric: the tables built from the band's ends (one interval)
    "ur5 torque only, 60 x 150": (
        "ur5_tool_down.toml",
        60,
        150,
        {
            "torque": (
                [-30.0, -110.0, -40.0, -8.0, -8.0, -8.0],
                [40.0, 60.0, 50.0, 10.0, 10.0, 10.0],
            ),
            "velocity": ([-np.inf] * 6, [np.inf] * 6),
        },
    ),
    # acceleration binds (24), asymmetric torque and velocity bounds: every band of the table
    "ur5 all limits, 60 x 150": (
        "ur5_tool_down.toml",
        60,
        150,
        {
            "torque": (
                [-40.0, -150.0, -60.0, -20.0, -20.0, -20.0],
                [60.0, 100.0, 80.0, 28.0, 28.0, 28.0],
            ),
            "velocity": ([-1.0, -2.0, -3.0, -3.0, -3.0, -3.0], [2.0, 1.5, 3.0, 3.0, 3.0, 3.0]),
            "acceleration": ([-1.0, -2.0, -2.0, -4.0, -4.0, -4.0], [2.0, 2.0, 3.0, 4.0, 4.0, 4.0]),
            "jerk": [20.0] * 6,
        },
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_same_edges_path_and_cost(case):
    example, n1, n2, changes = CASES[case]
    scenario, dynamics = _problem(example, n1, n2, changes)
    limits = scenario.robot.limits
    speed = scenario.part_speed
    grid = Grid.tracking(n1, n2, 1.2 * speed if n2 >= 400 else 2.0 * speed, speed)
    fast, plain = EdgeTable(dynamics, grid, limits), ReferenceTable(dynamics, grid, limits)
    np.testing.assert_array_equal(fast.masks, plain.masks)
    tracking = Tracking(scenario.part_offset, speed, scenario.window)
    for objective, weight in ((tracking, 0.0), (tracking, 0.7), (None, 0.0)):
        a, b = fast.solve(objective, weight), plain.solve(objective, weight)
        assert (a is None) == (b is None)
        if a is not None:
            np.testing.assert_array_equal(a.rows, b.rows)
            assert a.cost == pytest.approx(b.cost, rel=1e-12, abs=1e-15)
            np.testing.assert_allclose(a.times, b.times, rtol=1e-12, atol=1e-12)


def test_exact_jerk_recursion_matches():
    scenario, dynamics = _problem("paper_case2.toml", 12, 30)
    limits = scenario.robot.limits.replace(jerk=5.0)
    grid = Grid.tracking(12, 30, 2.0 * scenario.part_speed, scenario.part_speed)
    tracking = Tracking(scenario.part_offset, scenario.part_speed, scenario.window)
    fast, plain = EdgeTable(dynamics, grid, limits), ReferenceTable(dynamics, grid, limits)
    for objective in (tracking, None):
        a, b = fast.solve(objective, 0.0, "exact"), plain.solve(objective, 0.0, "exact")
        assert a is not None and b is not None
        np.testing.assert_array_equal(a.rows, b.rows)
        assert a.cost == pytest.approx(b.cost, rel=1e-12)
