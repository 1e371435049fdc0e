import numpy as np
import pinocchio as pin
import pytest

import dpct
from dpct.errors import Blocking, Infeasible, InvalidInput, InvalidScenario, WindowTooShort
from dpct.planning.attempts import Outcome, Stage, find

from conftest import EXAMPLES, slider_urdf


def slider_scenario(tmp_path, length=1.0, mass=2.0, force=3.0, speed=10.0, **grid):
    robot = dpct.Robot.from_urdf(
        slider_urdf(tmp_path / "slider.urdf", mass, force, speed), "cart", "x"
    )
    return dpct.Scenario(robot, [0, 0, 0], [length, 0, 0], q0=[0.0], objective="time", **grid)


@pytest.mark.parametrize(("n1", "n2", "bound"), [(50, 100, 0.05), (50, 400, 0.012)])
def test_time_optimal_slider_is_bang_bang(tmp_path, n1, n2, bound):
    """A mass m pushed by |u| <= F over L, rest to rest: T = 2 sqrt(m L / F).

    The grid's motion is feasible, so it is never faster than the bang-bang one. Its excess
    comes from rounding the speed down to a row at every column, so it scales with N1 / N2.
    """
    mass, force, length = 2.0, 3.0, 1.0
    exact = 2 * np.sqrt(mass * length / force)
    peak = np.sqrt(force / (mass * length))  # x2 at the switch, r = 1/2
    scenario = slider_scenario(
        tmp_path, length, mass, force, n1=n1, n2=n2, x2_max=1.05 * peak, check="nodes"
    )
    result = dpct.plan(scenario)
    assert dpct.verify(result).ok
    error = result.tf / exact - 1
    assert 0 <= error < bound
    # Bang-bang: the force sits at its limit, +F then -F.
    tau = result.trajectory.tau[:, 0]
    assert tau.max() <= force * (1 + 1e-9) and tau.max() > 0.97 * force
    assert tau.min() >= -force * (1 + 1e-9) and tau.min() < -0.97 * force


def test_smoothed_slider_is_bang_bang_with_ramps(tmp_path):
    """The same slider on the samples: the moving averages over w and w/2 turn the force's
    steps into ramps of 1.5 w, so the traverse takes T + 1.5 w, the force rate at the switch
    from +F to -F peaks at 2F / w, and the force starts and ends at 0 (rest, q̈ = 0)."""
    mass, force, length = 2.0, 3.0, 1.0
    exact = 2 * np.sqrt(mass * length / force)
    peak = np.sqrt(force / (mass * length))
    scenario = slider_scenario(tmp_path, length, mass, force, n1=50, n2=400, x2_max=1.05 * peak)
    result = dpct.plan(scenario)
    assert dpct.verify(result).ok
    w = result.smoothing
    assert w > 0
    assert 0 <= (result.tf - 1.5 * w) / exact - 1 < 0.012
    traj = result.trajectory
    rate = np.abs(np.diff(traj.tau[:, 0]) / np.diff(traj.t))
    assert 0.95 * 2 * force / w <= rate.max() <= 2 * force / w * (1 + 1e-9)
    assert traj.tau[0, 0] == traj.tau[-1, 0] == 0.0
    assert np.abs(traj.tau[:, 0]).max() <= force * (1 + 1e-9)


def test_time_optimal_slider_with_speed_limit_is_trapezoidal(tmp_path):
    """With |q̇| <= v as well: T = L / v + v m / F when L > v² m / F."""
    mass, force, length, speed = 1.0, 1.0, 1.0, 0.5
    exact = length / speed + speed * mass / force
    coarse = dpct.plan(slider_scenario(tmp_path, length, mass, force, speed, check="nodes"))
    fine = dpct.plan(
        slider_scenario(tmp_path, length, mass, force, speed, n1=50, n2=400, check="nodes")
    )
    for result in (coarse, fine):
        assert dpct.verify(result).ok
    assert 0 <= fine.tf / exact - 1 < coarse.tf / exact - 1 < 0.02
    assert np.abs(fine.trajectory.qd).max() <= speed * (1 + 1e-9)


def test_paper_cases_verify_and_settle(paper_plans):
    for result in paper_plans.values():
        report = dpct.verify(result)
        assert report.ok, str(report)
        assert result.settling_time is not None and result.settling_time < result.tf
        assert result.dwell >= 0
        assert result.tf == pytest.approx(2.0)
    case1, case2 = paper_plans["case1"], paper_plans["case2"]
    assert case2.settling_time >= case1.settling_time
    assert case1.jerk_method == "none" and case2.jerk_method in ("pointer", "exact")


def test_paper_case2_torque_is_smoother(paper_plans):
    """Case 2's smoothness limits make the torque change less between segments (Fig. 5).

    The jump at each interior node is measured on the dense RNEA torques, one sample either
    side of the node.
    """
    jumps = {}
    case1 = paper_plans["case1"].scenario.replace(check="nodes")  # case 2 reproduces the paper
    for case, result in {"case1": dpct.plan(case1), "case2": paper_plans["case2"]}.items():
        traj = result.trajectory
        index = np.searchsorted(traj.t, result.node_times[1:-1])
        jumps[case] = np.abs(traj.tau[index + 1] - traj.tau[index - 1]).max(axis=0)
    assert np.all(jumps["case2"] < jumps["case1"])


def test_paper_case1_uses_the_torque_limit(paper_plans):
    result = paper_plans["case1"]
    ratio = result.max_abs_torque / np.array([0.5, 0.2])
    assert ratio.max() > 0.9 and ratio.max() <= 1 + 1e-9


def test_hand_matches_the_part_after_settling(paper_plans):
    for result in paper_plans.values():
        traj = result.trajectory
        after = traj.t >= result.settling_time
        gap = np.linalg.norm(traj.hand[after] - traj.part[after], axis=1)
        assert gap.max() <= 1e-3
        # The final node is on the part: at tf the hand is at the line's end.
        np.testing.assert_allclose(traj.hand[-1], result.scenario.hand_end, atol=1e-9)


def test_plan_sample_at_another_rate(paper_plans):
    result = paper_plans["case1"]
    coarse = result.sample(100.0)
    assert len(coarse.t) == 201
    np.testing.assert_allclose(coarse.q, result.trajectory.q[::10], atol=1e-12)


def test_ur5_example_plans_and_verifies():
    scenario = dpct.Scenario.from_toml(EXAMPLES / "ur5_tool_down.toml")
    result = dpct.plan(scenario)
    report = dpct.verify(result)
    assert report.ok, str(report)
    assert result.settling_time is not None


@pytest.mark.parametrize("kind", ["tracking", "catch"])
def test_the_slowest_belt_plans_and_verifies(kind):
    """At 1 mm/s, the slowest belt the default tolerances take (docs/design.md §2.8).

    The part starts at the hand on a 0.2 m line, a 200 s window: the smoothed motion once
    lost r to round-off there, and these plans failed q̇ = dq/dt by 2.1e-7 rad/s against
    an allowed 1.2e-7 (tracking) and 1.9e-7 (catch).
    """
    case1 = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    slow = case1.replace(
        belt_velocity=[1e-3, 0.0, 0.0],
        part_start=case1.hand_start,
        hand_end=[-0.6, 1.732, 0.0],
        n1=20,
        n2=40,
        objective=kind,
    )
    assert slow.belt_speed == slow.slowest_belt and slow.window == pytest.approx(200.0)
    result = dpct.plan(slow)  # the conftest verifies every plan
    assert result.settling_time is not None


def test_tiny_torque_limits_are_infeasible_and_named():
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    robot = scenario.robot.with_limits(torque=[0.5, 0.004])
    with pytest.raises(Infeasible) as info:
        dpct.plan(scenario.replace(robot=robot, n2=40))
    assert Blocking("torque", "joint2") in info.value.blocking


def test_a_torque_rate_limit_binds_on_the_samples_and_a_tiny_one_is_named(paper_plans):
    """Case 1 on the samples: half its torque rate widens the smoothing and holds (Δτ/Δt of
    RNEA on the samples); 1e-9 N m/s leaves no path, and the error names it, not the
    limits that the DP holds (issue 29)."""
    plan = paper_plans["case1"]
    scenario = plan.scenario
    model = scenario.robot.model
    data = model.createData()

    def torque_rate(trajectory):
        states = zip(trajectory.q, trajectory.qd, trajectory.qdd, strict=True)
        tau = [pin.rnea(model, data, *state) for state in states]
        return np.diff(tau, axis=0) / np.diff(trajectory.t)[:, None]

    limit = 0.5 * np.abs(torque_rate(plan.checked)).max(axis=0)
    slower = dpct.plan(scenario.replace(robot=scenario.robot.with_limits(torque_rate=limit)))
    assert slower.smoothing > plan.smoothing
    assert np.all(np.abs(torque_rate(slower.checked)) <= limit * (1 + 1e-9))
    tiny = scenario.replace(robot=scenario.robot.with_limits(torque_rate=1e-9))
    with pytest.raises(Infeasible, match=r"^the torque rate limits widen the smoothing") as info:
        dpct.plan(tiny)
    assert set(info.value.blocking) == {Blocking("torque_rate", j) for j in ("joint1", "joint2")}


def test_short_window_says_how_long_it_must_be():
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    # The part starts 0.25 m down the 0.3 m line: it leaves after 0.25 s.
    late = scenario.replace(part_start=np.array([-0.55, 1.732, 0.0]))
    assert late.window == pytest.approx(0.25)
    with pytest.raises(WindowTooShort) as info:
        dpct.plan(late)
    assert info.value.needed > 0.25
    assert "the window is 0.250 s; the fastest catch found on the grids tried" in str(info.value)


def test_belt_too_fast_to_match_is_infeasible():
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    with pytest.raises(Infeasible) as info:
        dpct.plan(scenario.replace(belt_velocity=np.array([1.5, 0.0, 0.0])))
    assert any(b.kind == "torque" for b in info.value.blocking)


def test_x2_max_must_exceed_the_part_speed():
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    with pytest.raises(InvalidScenario) as info:
        dpct.plan(scenario.replace(x2_max=0.5))
    assert info.value.key == "grid.x2_max"


def test_grid_refinement_study():
    """Refining the x2 rows (N1 = 50): J and the settling time change less and less.

    The x2 rows are what limits the grid: a one-row speed change over a column needs
    r̈ ≈ (2β + 1) δ² / (2 Δx1), so the error scales with N1 / N2, and refining both axes
    together (50×100 → 100×200 → 200×400) does not converge (docs/design.md §2.1).
    """
    base = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    plans = [dpct.plan(base.replace(n2=n2)) for n2 in (100, 200, 400)]
    costs = [p.cost for p in plans]
    settles = [p.settling_time for p in plans]
    assert abs(costs[2] - costs[1]) < abs(costs[1] - costs[0])
    assert abs(settles[2] - settles[1]) < abs(settles[1] - settles[0])


def test_exact_timing_is_cheaper_and_never_worse_on_finer_rows():
    """Time in the DP state: the true optimum of eq. 23 over grid paths (up to 2 ms bins).

    It is never above the paper's one-time-per-node recursion, and rows refined by two
    contain the coarse grid's rows, so its J cannot grow.
    """
    base = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    paper = dpct.plan(base)
    exact = [dpct.plan(base.replace(timing="state", n2=n2)) for n2 in (100, 200)]
    assert exact[0].jerk_method == "timed"
    assert exact[0].cost < paper.cost
    assert exact[1].cost <= exact[0].cost + 1e-6


def test_replanning_with_a_reused_path_equals_planning_afresh(paper_plans):
    """Re-planning for a part seen later and faster reuses the IK and gives the same plan."""
    earlier = paper_plans["case1"]
    moved = earlier.scenario.replace(part_start=[-0.88, 1.732, 0.0], belt_velocity=[0.21, 0, 0])
    fresh, reused = dpct.plan(moved), dpct.plan(moved, reuse=earlier)
    assert reused.path is earlier.path and reused.dynamics is earlier.dynamics
    np.testing.assert_array_equal(reused.rows, fresh.rows)
    np.testing.assert_array_equal(reused.node_times, fresh.node_times)
    assert reused.cost == fresh.cost and reused.settling_time == fresh.settling_time
    np.testing.assert_array_equal(reused.trajectory.tau, fresh.trajectory.tau)
    assert not find(reused.attempts, Stage.REUSE)  # a faster belt: another grid


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_replanning_at_the_same_belt_speed_reuses_the_edge_table(paper_plans, case):
    """A part seen earlier on the same belt: same grid and limits, so the table is reused.

    Case 2 refines its rows; the refined grid's table is the one reused.
    """
    earlier = paper_plans[case]
    s = earlier.scenario
    later = s.replace(part_start=s.part_start - 0.01 * s.line.direction)  # seen 1 cm earlier
    fresh, reused = dpct.plan(later), dpct.plan(later, reuse=earlier)
    # the static table is reused (the restriction to ride with the part is a copy of it)
    assert reused.edge_table.base.masks is earlier.edge_table.base.masks
    assert find(reused.attempts, Stage.REUSE) and not find(fresh.attempts, Stage.REUSE)
    assert fresh.edge_table.base.masks is not earlier.edge_table.base.masks
    np.testing.assert_array_equal(fresh.edge_table.masks, earlier.edge_table.masks)
    np.testing.assert_array_equal(reused.rows, fresh.rows)
    np.testing.assert_array_equal(reused.node_times, fresh.node_times)
    assert reused.cost == fresh.cost and reused.settling_time == fresh.settling_time


def test_a_reused_catch_plan_gives_the_fresh_plans_catch():
    """The UR5's catch re-planned for a part seen 1 cm later, on the earlier plan's joint
    path and path dynamics: the same nodes and catch as a fresh plan."""
    scenario = dpct.Scenario.from_toml(EXAMPLES / "ur5_tool_down.toml").replace(
        objective="catch", cost=None
    )
    earlier = dpct.plan(scenario)
    moved = scenario.replace(part_start=scenario.part_start + 0.01 * scenario.line.delta)
    fresh, reused = dpct.plan(moved), dpct.plan(moved, reuse=earlier)
    assert reused.path is earlier.path and reused.scenario.n1 == scenario.n1
    np.testing.assert_array_equal(reused.node_times, fresh.node_times)
    assert reused.settling_time == fresh.settling_time
    assert dpct.verify(reused).ok


def test_reusing_a_plan_of_another_line_is_an_error(paper_plans):
    earlier = paper_plans["case1"]
    other = earlier.scenario.replace(hand_end=[-0.45, 1.732, 0.0])
    with pytest.raises(InvalidInput, match="another arm, line, seed q0 or n1"):
        dpct.plan(other, reuse=earlier)
    with pytest.raises(InvalidInput, match="another arm, line, seed q0 or n1"):
        dpct.plan(earlier.scenario.replace(n1=40), reuse=earlier)


def test_verify_catches_a_hand_off_the_line_in_a_free_coordinate(paper_plans):
    """The same joint motion checked against the line lifted to z = 0.1: the xy task never
    holds z, but the hand must still meet the part, so verification fails."""
    import dataclasses

    plan = paper_plans["case1"]
    lift = np.array([0.0, 0.0, 0.1])
    s = plan.scenario
    lifted = s.replace(
        hand_start=s.hand_start + lift, hand_end=s.hand_end + lift, part_start=s.part_start + lift
    )
    report = dpct.verify(dataclasses.replace(plan, scenario=lifted))
    assert {"hand on the line", "starts at x_h(t0)"} <= {c.name for c in report.failures}


def test_dense_excess_sees_either_side_of_a_one_sided_bound():
    """A bound unlimited on one side still catches an excess on the other."""
    from types import SimpleNamespace

    from dpct.limits import Limits
    from dpct.planning.dense import excess as dense_excess

    limits = Limits.unlimited(2).replace(
        torque=([-1.0, -np.inf], [np.inf, 2.0]), velocity=([-np.inf, -1.0], [1.0, np.inf])
    )
    tau = np.array([[-1.5, 1.0], [0.0, 3.0]])  # joint 0 50 % below -1, joint 1 50 % above 2
    qd = np.array([[0.5, -0.5], [0.9, -0.9]])  # within
    excess = dense_excess(SimpleNamespace(tau=tau, qd=qd), limits)
    assert excess == {("torque", 0): 0.5, ("torque", 1): 0.5}


def test_case2_refines_to_rows_uniform_in_x2_squared(paper_plans):
    """Case 2's jerk limit needs finer rows. Rows uniform in x2² give every speed the same
    steps of r̈; as many rows uniform in x2 leave no path within the window."""
    from dpct.planning.dp import EdgeTable, Tracking
    from dpct.planning.grid import Grid
    from dpct.planning.planner import _fit_window

    result = paper_plans["case2"]
    grid, scenario = result.grid, result.scenario
    assert grid.spacing == "square" and dpct.verify(result).ok
    # the default grid had a path too slow for the window; the finer rows' found the plan's
    default = [a for a in find(result.attempts, Stage.GRID) if a.grid == (scenario.n1, scenario.n2)]
    assert default[-1].outcome is Outcome.TOO_SLOW and default[-1].needed > scenario.window
    finer = [a for a in find(result.attempts, Stage.ROWS) if a.outcome is Outcome.FOUND]
    assert finer[-1].grid == (grid.n1, grid.n2)
    tracking = Tracking(scenario.part_offset, scenario.part_speed, scenario.window)
    uniform = Grid.tracking(grid.n1, grid.n2, grid.x2_max, scenario.part_speed)
    table = EdgeTable(result.dynamics, uniform, scenario.robot.limits)
    fit = _fit_window(table, tracking, "pointer")
    assert fit.solution is None and fit.needed > scenario.window


def test_time_weight_is_the_smallest_that_fits_the_window(paper_plans):
    """Case 2 with the part seen 1 % of the line later needs λ > 0: the plan is the
    recursion's path at that λ, and a 2 % smaller λ leaves no path that starts at t0 or later."""
    from dpct.planning.dp import Tracking

    earlier = paper_plans["case2"]
    s = earlier.scenario
    moved = dpct.plan(s.replace(part_start=s.part_start + 0.01 * s.line.delta), reuse=earlier)
    assert moved.weight > 0.0
    m = moved.scenario
    tracking = Tracking(m.part_offset, m.part_speed, m.window, m.edge_cost)
    solution = moved.edge_table.solve(tracking, moved.weight)
    assert solution is not None and solution.times[0] >= 0.0
    np.testing.assert_array_equal(solution.rows, moved.rows)
    assert moved.edge_table.solve(tracking, 0.98 * moved.weight) is None


def test_too_many_columns_for_the_jerk_limit_name_it():
    """Case 2 at n1 = 200: the jerk limit would need about 16 times the rows of n1 = 50
    (they grow like n1²), more than the edge cap allows. Without the jerk limit it plans."""
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case2.toml").replace(n1=200)
    with pytest.raises(Infeasible) as info:
        dpct.plan(scenario)
    assert info.value.blocking == (Blocking("jerk"),) and "grow like n1 squared" in str(info.value)
    free = scenario.replace(robot=scenario.robot.with_limits(jerk=[float("inf")] * 2))
    assert dpct.verify(dpct.plan(free)).ok


@pytest.mark.parametrize("example", ["ur10_tool_down", "paper_case2_samples"])
def test_the_jerk_limit_does_not_delay_the_catch(example):
    """Acceleration and jerk limits on the samples (the UR10, and paper case 2 where a C²
    plan fits its window): the catch comes no later than without the jerk limit plus
    2 max(a / j) (two ramps) plus one segment."""
    scenario = dpct.Scenario.from_toml(EXAMPLES / f"{example}.toml")
    limited = dpct.plan(scenario)
    free = dpct.plan(scenario.replace(robot=scenario.robot.with_limits(jerk=np.inf)))
    limits = scenario.robot.limits
    ramps = 2 * np.max(limits.acceleration_max / limits.jerk_max)
    segment = np.diff(limited.node_times).max()
    assert limited.settling_time <= free.settling_time + ramps + segment
    assert limited.settling_time < 0.8 * limited.tf  # not at the end of the window
    traj = limited.sample(1000.0)
    jerk = np.diff(traj.qdd, axis=0) / np.diff(traj.t)[:, None]
    assert np.all(np.abs(jerk) <= limits.jerk_max * (1 + 1e-9))


def test_at_time_gives_the_samples_a_controller_receives(paper_plans):
    plan = paper_plans["case1"]
    traj = plan.trajectory
    q, qd, qdd = plan.at_time(traj.t)
    assert q.shape == qd.shape == qdd.shape == (len(traj.t), 2)
    np.testing.assert_allclose(q, traj.q, atol=1e-12)
    np.testing.assert_allclose(qd, traj.qd, atol=1e-12)
    np.testing.assert_allclose(qdd, traj.qdd, atol=1e-12)
    one = plan.at_time(0.5)
    assert all(v.shape == (2,) for v in one)
    assert plan.duration == plan.tf - plan.start_time == plan.tf
    for bad in (-1e-3, plan.tf + 1e-3, np.nan):
        with pytest.raises(InvalidInput, match="outside"):
            plan.at_time(bad)


def test_motion_is_c2_from_rest_to_the_part(paper_plans):
    """q̈ starts at 0 and moves by at most J dt between 1 kHz samples; r̈ = 0 at tf."""
    plan = paper_plans["case1"]
    traj = plan.sample(1000.0)
    assert np.abs(traj.qdd[0]).max() == 0.0
    assert traj.rdd[-1] == pytest.approx(0.0, abs=1e-12)
    steps = np.abs(np.diff(traj.qdd, axis=0)).max()
    assert steps <= np.abs(traj.qddd).max() * 1e-3 * (1 + 1e-6)


def test_the_peak_torque_is_the_checked_samples_whatever_the_output_rate(paper_plans):
    """At 10 Hz the output samples miss case 1's torque peaks; the reported peak is the
    one of the 1 kHz samples that verify checks, recomputed here by Pinocchio's RNEA."""
    import pinocchio as pin

    plan = paper_plans["case1"]
    sparse = dpct.plan(plan.scenario.replace(rate=10.0))
    assert len(sparse.trajectory.t) < 30
    robot = plan.scenario.robot
    model, data = robot.model, robot.model.createData()
    dense = sparse.sample(1000.0)
    tau = np.array(
        [pin.rnea(model, data, *state) for state in zip(dense.q, dense.qd, dense.qdd, strict=True)]
    )
    np.testing.assert_allclose(sparse.max_abs_torque, np.abs(tau).max(axis=0), rtol=1e-9)
    assert np.abs(sparse.trajectory.tau).max() < 0.99 * sparse.max_abs_torque.max()


def test_an_orientation_the_task_does_not_hold_is_noted(paper_plans):
    """Case 1's task is xy: a hand.orientation given there is not held, and the plan says
    so; the motion is the plan without it."""
    plan = paper_plans["case1"]
    turned = dpct.plan(plan.scenario.replace(orientation=np.array([0.0, 0.0, 0.0, 1.0])))
    assert any("hand.orientation is not held" in note for note in turned.notes)
    assert not any("hand.orientation" in note for note in plan.notes)
    np.testing.assert_array_equal(turned.trajectory.q, plan.trajectory.q)


def test_a_seed_that_ik_leaves_for_another_posture_gets_a_note():
    """A seed 1.2 rad off case 1's elbow-down posture (q1 + q2, −q2, the mirror of the
    example's elbow-up one for equal links): IK lands on the elbow-down branch, 1.2 rad from
    the seed, and the plan says where it started; the example's own seed, a few thousandths
    off, gets no note."""
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    assert not any("seed q0" in n for n in dpct.plan(scenario).notes)
    q1, q2 = scenario.q0
    flipped = dpct.plan(scenario.replace(q0=[q1 + q2 + 1.2, -q2]))
    assert flipped.path.q[0][1] < 0.0  # the other branch: elbow down
    assert flipped.path.q[0][0] == pytest.approx(q1 + q2, abs=2e-3)
    (note,) = [n for n in flipped.notes if "seed q0" in n]
    assert "the plan follows that posture's branch" in note


def test_a_prismatic_joint_s_limits_are_in_newtons_and_metres(tmp_path):
    """The slider's joint is prismatic: its force limit shows in N, its speed in m/s."""
    scenario = slider_scenario(tmp_path, speed=0.5, check="nodes")
    assert scenario.robot.prismatic == (True,)
    plan = dpct.plan(scenario)
    (row,) = [line for line in plan.summary().splitlines() if line.startswith("slide ")]
    assert row.endswith(" N")  # a force, not a torque
    from dpct.limit_kinds import named

    units = [named(kind).unit_on(True) for kind in ("torque", "velocity", "position")]
    assert units == ["N", "m/s", "m"]
    assert (named("torque").unit_on(), named("velocity").unit_on()) == ("N m", "rad/s")


def test_limits_that_block_only_together_are_named_together():
    """Case 1 on a 5 cm line with an acceleration limit of 0.2 rad/s² too: the hand cannot
    reach the part's speed by the end with the torque limits, nor with the acceleration
    limits, whichever of the two is relaxed tenfold; the error names the pair, and relaxing
    both plans."""
    base = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    short = base.replace(
        hand_end=base.hand_start + np.array([0.05, 0.0, 0.0]),
        part_start=base.part_start - np.array([2.0, 0.0, 0.0]),
    )
    torque = np.array([0.5, 0.2])

    def with_limits(torque_scale, acceleration_scale):
        robot = short.robot.with_limits(
            torque=list(torque_scale * torque), acceleration=[0.2 * acceleration_scale] * 2
        )
        return short.replace(robot=robot)

    with pytest.raises(Infeasible) as caught:
        dpct.plan(with_limits(1.0, 1.0))
    assert "without the torque and acceleration limits together" in str(caught.value)
    assert "relax the torque and acceleration limits together" in caught.value.fix
    for alone in ((10.0, 1.0), (1.0, 10.0)):  # either relaxed alone still blocks
        with pytest.raises(Infeasible):
            dpct.plan(with_limits(*alone))
    assert dpct.plan(with_limits(10.0, 10.0)).settling_time is not None


def test_an_ik_failure_under_the_catch_objective_surfaces_at_once(monkeypatch):
    """A line the arm cannot reach fails the same for every objective: the catch does not
    fall back on the tracking plan, which would solve the same IK again."""
    from dpct.errors import IKFailed
    from dpct.planning import planner

    base = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    far = base.hand_start + 8.0 * (base.hand_end - base.hand_start)  # past the arm's reach
    scenario = base.replace(objective="catch", check="nodes", hand_end=far)
    calls = []
    original = planner.build_joint_path
    monkeypatch.setattr(
        planner, "build_joint_path", lambda *a, **k: calls.append(1) or original(*a, **k)
    )
    with pytest.raises(IKFailed):  # the line ends where the arm is stretched straight
        dpct.plan(scenario)
    assert len(calls) == 1


def test_a_traverse_along_a_helix_holds_the_path_and_its_turning_orientation():
    """[[hand.path]]: the UR5's tool along a helical spline, turning about z: the traverse
    passes verify (the hand at p(r(t)) and R(r(t)) to 1e-6 by forward kinematics, τ by RNEA,
    every limit on the samples)."""
    from conftest import helix_segments

    base = dpct.Scenario.from_toml(EXAMPLES / "ur5_tool_down.toml").replace(objective="time")
    helix = base.replace(hand_end=None, hand_path=helix_segments(base.rotation))
    plan = dpct.plan(helix)
    report = dpct.verify(plan)
    checks = {check.name: check for check in report.checks}
    assert report.ok and checks["hand on the path at r(t)"].worst <= 1e-9
    assert checks["hand orientation at r(t)"].worst <= 1e-9
    np.testing.assert_allclose(plan.trajectory.hand[-1], helix.hand_end, atol=1e-9)


def test_one_straight_segment_is_the_line_and_plans_the_same():
    base = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    segment = base.replace(hand_end=None, hand_path=({"kind": "line", "to": base.hand_end},))
    assert isinstance(segment.line, dpct.Line)
    np.testing.assert_array_equal(segment.hand_end, base.hand_end)
    a, b = dpct.plan(base), dpct.plan(segment)
    np.testing.assert_array_equal(a.trajectory.q, b.trajectory.q)
