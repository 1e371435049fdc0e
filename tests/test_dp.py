import numpy as np
from scipy.integrate import quad

from dpct.limits import Limits
from dpct.planning.dp import Tracking, _static_bounds, _within, segment_cost


def test_segment_cost_is_the_integral_of_19():
    rng = np.random.default_rng(6)
    for _ in range(20):
        position, speed, rdd = rng.normal(size=3)
        dt = rng.uniform(0.01, 0.5)

        def integrand(tau, position=position, speed=speed, rdd=rdd):
            e1 = position + speed * tau + 0.5 * rdd * tau**2
            e2 = speed + rdd * tau
            return e1**2 + e2**2

        expected, _ = quad(integrand, 0.0, dt, epsabs=1e-14, epsrel=1e-13)
        assert np.isclose(segment_cost(position, speed, 0.5 * rdd, dt), expected, rtol=1e-12)


def test_the_static_table_bounds_are_torque_velocity_and_acceleration_rows():
    """The kernels read rows 0-1 as the torque-like bounds, 2-3 the velocity, 4-5 (24)."""
    limits = Limits.unlimited(2).replace(
        torque=([-1.0, -2.0], [3.0, 4.0]), velocity=5.0, acceleration=(-6.0, 7.0), jerk=8.0
    )
    expected = [[-1, -2], [3, 4], [-5, -5], [5, 5], [-6, -6], [7, 7]]
    np.testing.assert_array_equal(_static_bounds(limits), expected)


def test_dwell_cost_is_the_integral_at_rest():
    tracking = Tracking(offset=-1 / 3, speed=2 / 3, window=2.0)
    t = 0.37
    expected, _ = quad(lambda s: (0 - (-1 / 3 + 2 / 3 * s)) ** 2 + (2 / 3) ** 2, 0, t)
    assert np.isclose(tracking.dwell_cost(np.array(t)), expected, rtol=1e-13)


def test_within_is_the_bound_check_of_the_quadratic_over_the_segment():
    rng = np.random.default_rng(7)
    start, middle, end = rng.normal(size=(3, 2000))
    lower, upper = -rng.uniform(0.0, 2.0, 2000), rng.uniform(0.0, 2.0, 2000)
    s = np.linspace(0, 1, 20001)[:, None]
    # The quadratic through (0, start), (1/2, middle), (1, end), in Lagrange form.
    values = start * (2 * s - 1) * (s - 1) - middle * 4 * s * (s - 1) + end * s * (2 * s - 1)
    low, high = values.min(axis=0), values.max(axis=0)
    expected = (low >= lower) & (high <= upper)
    clear = np.minimum(np.abs(low - lower), np.abs(high - upper)) > 1e-6  # no sampling tie
    got = np.array([_within(*v) for v in zip(start, middle, end, lower, upper, strict=True)])
    assert clear.sum() > 1900 and 0.2 < expected.mean() < 0.8
    np.testing.assert_array_equal(got[clear], expected[clear])


def test_moving_one_row_matches_a_table_built_on_the_moved_grid():
    """EdgeTable.with_row re-checks only the edges into and out of the moved row: its masks
    equal those of a table built from scratch on the same rows, wherever both have edges
    (paper case 1's torque limits, and the UR10's accelerations on the samples), also when
    it re-checks only the columns from a re-plan's first on."""
    import dpct
    from dpct.planning.dp import EdgeTable
    from dpct.planning.grid import Grid

    from conftest import EXAMPLES

    for example, check in (("paper_case1", "nodes"), ("ur10_tool_down", "samples")):
        plan = dpct.plan(dpct.Scenario.from_toml(EXAMPLES / f"{example}.toml").replace(n1=20))
        grid, limits = plan.grid, plan.scenario.robot.limits.without("jerk")
        base = EdgeTable(plan.dynamics, grid, limits, check)
        row = grid.final_row + 1
        speed = 0.6 * grid.x2[row] + 0.4 * grid.x2[row + 1]
        x2 = np.array(grid.x2)
        x2[row] = speed
        fresh = EdgeTable(plan.dynamics, Grid(grid.x1, x2, row), limits, check)
        for start in (0, 7):  # a re-plan's: only the columns from its first on
            moved = base.with_row(row, speed, start)
            assert moved.start == start
            both = (moved.spans[start:, :, 1] > moved.spans[start:, :, 0]) & (
                fresh.spans[start:, :, 1] > fresh.spans[start:, :, 0]
            )
            assert both.sum() > 100
            np.testing.assert_array_equal(moved.masks[start:][both], fresh.masks[start:][both])
            np.testing.assert_allclose(moved.dt, fresh.dt)


def test_a_ride_in_the_recursion_is_the_ride_of_the_masks():
    """``EdgeTable.solve(ride=m)`` drops the nodes off the final row in the recursion;
    ``riding(m)`` removes their edges from a copy of the masks: the same paths and costs,
    with and without jerk limits, for the tracking cost and the traverse. A catch plan on the
    nodes (the DP's) then keeps the masks of its base table and of its final ride only."""
    import dpct
    from dpct.planning.dp import EdgeTable

    from conftest import EXAMPLES

    solved, costs = 0, set()
    for name in ("paper_case1", "paper_case2"):
        scenario = dpct.Scenario.from_toml(EXAMPLES / f"{name}.toml")
        plan = dpct.plan(scenario)
        table = EdgeTable(plan.dynamics, plan.grid, scenario.robot.limits)
        tracking = Tracking(scenario.part_offset, scenario.part_speed, scenario.window)
        for ride in (1, 20, 40, 45, 48, 50):  # 50: every column but the first
            for part in (tracking, None):
                masked = table.riding(ride).solve(part, 0.0)
                ridden = table.solve(part, 0.0, ride=ride)
                assert (masked is None) == (ridden is None), (name, ride, part)
                if masked is not None:
                    np.testing.assert_array_equal(ridden.rows, masked.rows)
                    assert ridden.cost == masked.cost
                    solved, costs = solved + 1, costs | {ridden.cost}
    assert solved >= 6 and len(costs) >= 4  # the rides bite: they change the paths
    catch = dpct.plan(dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml").replace(
        objective="catch", cost=None, check="nodes"))  # fmt: skip
    kept = catch.edge_table.base._ridden  # the smoothing's ride, and the catch's
    assert catch.edge_table.ride in kept and len(kept) <= 2
