"""The time-state DP (dpct.planning.dp_timed) against brute force and the one-label recursion."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from dpct.model.joint_path import build_joint_path
from dpct.model.path_dynamics import build_path_dynamics
from dpct.model.scenario import Scenario
from dpct.planning.dp import EdgeTable, Tracking, segment_cost
from dpct.planning.dp_timed import solve_timed
from dpct.planning.grid import Grid

from conftest import EXAMPLES

#: Bin width small enough that only labels of (nearly) equal duration share a bin [s].
TINY_BIN = 1e-5


@pytest.fixture(scope="module")
def case1() -> Scenario:
    return Scenario.from_toml(EXAMPLES / "paper_case1.toml")


@pytest.fixture(scope="module")
def case2() -> Scenario:
    return Scenario.from_toml(EXAMPLES / "paper_case2.toml")


def make_table(scenario, n1, n2, x2_max=None, limits=None) -> EdgeTable:
    path = build_joint_path(
        scenario.robot, scenario.line, np.linspace(0, 1, 2 * n1 + 1), scenario.q0
    )
    speed = scenario.part_speed
    grid = Grid.tracking(n1, n2, x2_max or 2 * speed, speed)
    return EdgeTable(build_path_dynamics(path), grid, limits or scenario.robot.limits)


def tracking_of(scenario, offset=None, window=None) -> Tracking:
    return Tracking(
        scenario.part_offset if offset is None else offset,
        scenario.part_speed,
        scenario.window if window is None else window,
    )


def jerk_ok(table, rows) -> np.ndarray:
    """Whether each path (P, N1 + 1) meets the jerk limit on every pair of edges and at rest."""
    lo, hi = (b[:, None] for b in table.limits.bounds("jerk"))
    n1 = table.grid.n1
    dt = table.dt[rows[:, :-1], rows[:, 1:]]
    acc = [table.acceleration(a)[:, rows[:, a], rows[:, a + 1]] for a in range(n1)]  # (n, P)
    checks = [acc[0] / dt[:, 0]]
    checks += [(acc[a + 1] - acc[a]) / (0.5 * (dt[:, a] + dt[:, a + 1])) for a in range(n1 - 1)]
    return np.all([np.all((j >= lo) & (j <= hi), axis=0) for j in checks], axis=0)


def path_costs(table, tracking, rows, weight=0.0):
    """True cost of each path (P, N1 + 1), timed backward from tf; inf if it starts before t0."""
    grid = table.grid
    dt = table.dt[rows[:, :-1], rows[:, 1:]]
    tail = np.concatenate([np.cumsum(dt[:, ::-1], axis=1)[:, ::-1], np.zeros((len(rows), 1))], 1)
    times = tracking.window - tail
    cost = tracking.dwell_cost(times[:, 0])
    for a in range(grid.n1):
        cost = cost + (
            segment_cost(
                grid.x1[a] - (tracking.offset + tracking.speed * times[:, a]),
                grid.x2[rows[:, a]] - tracking.speed,
                0.5 * table.rdd[rows[:, a], rows[:, a + 1]],
                dt[:, a],
            )
            + weight * dt[:, a]
        )
    return np.where(times[:, 0] >= 0.0, cost, np.inf)


def brute_force(table, tracking, weight=0.0, jerk=False):
    """The cheapest of all grid paths from (0, 0) to the final node: (cost, rows, count)."""
    grid = table.grid
    size, n1 = len(grid.x2), grid.n1
    middle = np.array(list(itertools.product(range(size), repeat=n1 - 1)), dtype=np.int64)
    rows = np.column_stack(
        [np.zeros(len(middle), np.int64), middle, np.full(len(middle), grid.final_row)]
    )
    feasible = np.all([table.masks[a, rows[:, a], rows[:, a + 1]] for a in range(n1)], axis=0)
    rows = rows[feasible]
    if jerk:
        rows = rows[jerk_ok(table, rows)]
    cost = path_costs(table, tracking, rows, weight)
    count = int(np.sum(np.isfinite(cost)))
    if count == 0:
        return np.inf, None, 0
    best = int(np.argmin(cost))
    return float(cost[best]), rows[best], count


def check_times(table, tracking, solution):
    rows, times = solution.rows, solution.times
    assert rows[0] == 0 and rows[-1] == table.grid.final_row
    np.testing.assert_allclose(np.diff(times), table.dt[rows[:-1], rows[1:]], rtol=1e-12)
    assert times[-1] == tracking.window
    assert times[0] >= 0.0


# (N1, N2, torque scale, part offset, window [s], λ); None: the paper's offset and window.
PROBLEMS = [
    (4, 6, 1.0, None, None, 0.0),
    (5, 6, 1.0, None, None, 0.0),  # the one-label recursion finds no path that fits
    (5, 8, 3.0, None, None, 0.0),  # ... and here one 36 % dearer than the optimum
    (5, 8, 3.0, -0.2, 1.6, 0.05),
    (4, 9, 2.0, -0.5, 2.5, 0.0),
    (6, 6, 2.5, -0.4, 2.2, 0.02),
]


@pytest.mark.parametrize(("n1", "n2", "scale", "offset", "window", "weight"), PROBLEMS)
def test_brute_force_without_jerk(case1, n1, n2, scale, offset, window, weight):
    limits = case1.robot.limits.replace(torque=np.array([0.5, 0.2]) * scale)
    table = make_table(case1, n1, n2, limits=limits)
    tracking = tracking_of(case1, offset, window)
    cost, rows, count = brute_force(table, tracking, weight)
    assert count > 0
    timed = solve_timed(table, tracking, weight, bin_width=TINY_BIN)
    assert timed is not None and timed.jerk_method == "timed"
    assert timed.cost == pytest.approx(cost, rel=0, abs=1e-9)
    np.testing.assert_array_equal(timed.rows, rows)
    check_times(table, tracking, timed)
    heuristic = table.solve(tracking, weight)
    assert heuristic is None or heuristic.cost >= cost - 1e-12


def test_the_one_label_recursion_is_not_exact(case1):
    limits = case1.robot.limits.replace(torque=np.array([1.5, 0.6]))
    table = make_table(case1, 5, 8, limits=limits)
    tracking = tracking_of(case1)
    timed = solve_timed(table, tracking, bin_width=TINY_BIN)
    heuristic = table.solve(tracking)
    assert timed.cost < 0.8 * heuristic.cost
    # Both costs are the true costs of their own paths.
    true = path_costs(table, tracking, np.stack([timed.rows, heuristic.rows]))
    np.testing.assert_allclose(true, [timed.cost, heuristic.cost], rtol=1e-12)


# (N1, N2, torque scale, jerk bound [rad/s^3], part offset, window [s], λ).
JERK_PROBLEMS = [
    (5, 8, 3.0, 2.0, None, None, 0.0),
    (5, 8, 3.0, 1.0, None, None, 0.0),  # the per-node pointer finds no path
    (5, 8, 3.0, 1.5, -0.2, 1.8, 0.05),  # ... nor here
    (5, 8, 3.0, 3.0, -0.2, 1.8, 0.05),
    (4, 9, 2.0, 1.2, -0.5, 2.5, 0.0),
    (6, 6, 2.5, 3.0, -0.4, 2.2, 0.0),
    (5, 9, 3.0, 2.5, -0.3, 2.0, 0.02),
    (6, 7, 3.0, 2.5, -0.3, 2.0, 0.0),
]


@pytest.mark.parametrize(("n1", "n2", "scale", "jerk", "offset", "window", "weight"), JERK_PROBLEMS)
def test_brute_force_with_jerk(case1, n1, n2, scale, jerk, offset, window, weight):
    limits = case1.robot.limits.replace(torque=np.array([0.5, 0.2]) * scale, jerk=jerk)
    table = make_table(case1, n1, n2, limits=limits)
    tracking = tracking_of(case1, offset, window)
    cost, rows, count = brute_force(table, tracking, weight, jerk=True)
    assert count > 0
    timed = solve_timed(table, tracking, weight, bin_width=TINY_BIN)
    assert timed is not None and timed.jerk_method == "timed-pointer"
    assert timed.cost == pytest.approx(cost, rel=0, abs=1e-9)
    np.testing.assert_array_equal(timed.rows, rows)
    check_times(table, tracking, timed)
    heuristic = table.solve(tracking, weight, "pointer")
    assert heuristic is None or heuristic.cost >= cost - 1e-12


def test_jerk_is_a_heuristic_when_labels_of_equal_duration_merge(case1):
    """From node (1, 3) several tails take exactly the same time: they permute the same edges.

    Only the cheapest is kept, and its first edge fails the jerk check after the root edge
    0 → 3, which the optimum's tail 3-3-2-2-2-3 passes: the per-label pointer misses the
    optimum, however small the bins. Its path still meets every jerk check, its cost is that
    path's true cost, and it beats the per-node pointer.
    """
    limits = case1.robot.limits.replace(torque=np.array([1.25, 0.5]), jerk=2.0)
    table = make_table(case1, 6, 6, limits=limits)
    tracking = tracking_of(case1, -0.4, 2.2)
    cost, rows, _ = brute_force(table, tracking, jerk=True)
    np.testing.assert_array_equal(rows, [0, 3, 3, 2, 2, 2, 3])
    timed = solve_timed(table, tracking, bin_width=TINY_BIN)
    assert timed.cost >= cost
    assert jerk_ok(table, timed.rows[None])[0]
    assert path_costs(table, tracking, timed.rows[None])[0] == pytest.approx(timed.cost)
    assert timed.cost <= table.solve(tracking, 0.0, "pointer").cost
    # Without the jerk limit, the timed DP is exact again.
    free = brute_force(table, tracking)
    assert solve_timed(table, tracking, bin_width=TINY_BIN, jerk=False).cost == (
        pytest.approx(free[0], rel=0, abs=1e-9)
    )


def test_paper_case1(case1):
    table = make_table(case1, 50, 100)
    tracking = tracking_of(case1)
    heuristic = table.solve(tracking)
    timed = solve_timed(table, tracking)  # its time is benchmarks/planning.py's
    assert timed.cost <= heuristic.cost
    check_times(table, tracking, timed)
    true = path_costs(table, tracking, timed.rows[None])[0]
    assert true == pytest.approx(timed.cost, rel=1e-12)


def test_paper_case2_with_jerk(case2):
    table = make_table(case2, 50, 400, x2_max=0.8008)
    tracking = tracking_of(case2)
    heuristic = table.solve(tracking, 0.0, "pointer")
    timed = solve_timed(table, tracking)
    print(f"case 2, 50 x 400: timed J = {timed.cost:.6f}, one-label J = {heuristic.cost:.6f}")
    assert timed.jerk_method == "timed-pointer"
    assert timed.cost <= heuristic.cost
    assert jerk_ok(table, timed.rows[None])[0]
    check_times(table, tracking, timed)


def test_no_path_fits_a_short_window(case1):
    table = make_table(case1, 5, 8)
    assert solve_timed(table, tracking_of(case1, window=0.3)) is None


def test_rejects_bad_arguments(case1):
    table = make_table(case1, 4, 6)
    with pytest.raises(ValueError, match="tracking"):
        solve_timed(table, None)
    with pytest.raises(ValueError, match="bin_width"):
        solve_timed(table, tracking_of(case1), bin_width=0.0)
    with pytest.raises(ValueError, match="int32"):
        solve_timed(table, tracking_of(case1), bin_width=1e-12)
