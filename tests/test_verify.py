"""verify: every check passes on real plans and fails on a deliberately broken one.

Each broken plan is a real plan held against a limit tightened below what it uses, or with
its samples or its claims altered; verify must name the check that fails.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest

import dpct

from conftest import EXAMPLES, two_link_mass_matrix


@pytest.fixture(scope="module")
def ur10():
    return dpct.plan(dpct.Scenario.from_toml(EXAMPLES / "ur10_tool_down.toml"))


def with_limit(plan, kind, factor):
    """The plan held against its own peak of one kind times a factor (< 1 breaks it)."""
    traj = plan.sample(1000.0)
    dt = np.diff(traj.t)[:, None]
    peaks = {
        "torque": traj.tau,
        "velocity": traj.qd,
        "acceleration": traj.qdd,
        "jerk": traj.qddd,
        "torque_rate": np.diff(traj.tau, axis=0) / dt,
    }
    peak = np.abs(peaks[kind]).max(axis=0)
    robot = plan.scenario.robot.with_limits(**{kind: np.maximum(factor * peak, 1e-9)})
    return dataclasses.replace(plan, scenario=plan.scenario.replace(robot=robot))


def failing(plan) -> set[str]:
    return {check.name for check in dpct.verify(plan).failures}


def test_real_plans_pass_every_check(paper_plans, ur10):
    for plan in (*paper_plans.values(), ur10):
        report = dpct.verify(plan)
        assert report.ok, str(report)
    names = {check.name for check in dpct.verify(ur10).checks}
    assert {"jerk limits dense", "jerk limits dense, d(qdd)/dt", "qdd = dqd/dt"} <= names


@pytest.mark.parametrize(
    ("kind", "check"),
    [
        ("torque", "torque limits dense"),
        ("velocity", "velocity limits dense"),
        ("acceleration", "acceleration limits dense"),
        ("jerk", "jerk limits dense"),
        ("torque_rate", "torque_rate limits dense, d(tau)/dt"),
    ],
)
def test_a_limit_below_the_plan_fails(ur10, kind, check):
    assert check in failing(with_limit(ur10, kind, 0.9))
    assert check not in failing(with_limit(ur10, kind, 1.01))


def test_a_position_limit_inside_the_motion_fails(ur10):
    q = ur10.trajectory.q
    lo, hi = q.min(axis=0), q.max(axis=0)
    middle = 0.5 * (lo + hi)
    robot = ur10.scenario.robot.with_limits(position=(lo, np.where(hi > lo, middle, hi + 1)))
    broken = dataclasses.replace(ur10, scenario=ur10.scenario.replace(robot=robot))
    assert "position limits dense" in failing(broken)


def broken_samples(plan, **changes):
    return dataclasses.replace(plan, trajectory=dataclasses.replace(plan.trajectory, **changes))


def test_a_hand_off_the_line_fails(ur10):
    q = ur10.trajectory.q.copy()
    q[len(q) // 2 :, 0] += 1e-3  # the base turns: the tool leaves the line
    assert "hand on the line" in failing(broken_samples(ur10, q=q))


def test_a_turned_tool_fails(ur10):
    q = ur10.trajectory.q.copy()
    q[len(q) // 2 :, 5] += 1e-3  # the last wrist turns the tool about its own axis
    assert "hand orientation fixed" in failing(broken_samples(ur10, q=q))


def test_an_acceleration_that_is_not_dqd_dt_fails(ur10):
    qdd = ur10.trajectory.qdd * 1.05
    assert "qdd = dqd/dt" in failing(broken_samples(ur10, qdd=qdd))


def test_a_claimed_settling_that_does_not_hold_fails(paper_plans):
    plan = paper_plans["case1"]
    early = dataclasses.replace(plan, settling_time=0.5 * plan.settling_time)
    assert "position error after settling" in failing(early)


def two_link_torque(q, qd, qdd):
    """Closed-form τ of the paper's arm (no gravity in its plane): M q̈ + C(q, q̇) q̇ [N m]."""
    h = -0.5 * np.sin(q[1])
    coriolis = np.array([h * (2.0 * qd[0] * qd[1] + qd[1] ** 2), -h * qd[0] ** 2])
    return two_link_mass_matrix(q) @ qdd + coriolis


def node_torque_rate(plan):
    """The discrete torque rate on the nodes, from the closed-form dynamics, (K - 1, 2).

    Node k's torque has the acceleration (24) of the segment leaving it; the rate is the
    change from node to node over the segment's time, from rest (τ = 0) before node 0.
    """
    q, dq, _ = plan.path.at(plan.node_r)
    qd = dq * plan.node_rd[:, None]
    dt = np.diff(plan.node_times)
    acceleration = np.diff(qd, axis=0) / dt[:, None]
    tau = [np.zeros(2)] + [two_link_torque(q[k], qd[k], a) for k, a in enumerate(acceleration)]
    return np.diff(tau, axis=0) / dt[:, None]


def test_a_torque_rate_below_a_nodes_plan_fails(paper_plans):
    """check = "nodes" plans (the planner refuses a torque rate there) are still checked:
    the discrete torque rate on the nodes, against the closed-form dynamics."""
    plan = paper_plans["case2"]
    name = "torque_rate limits nodes, d(tau)/dt"
    assert dpct.verify(plan)[name].passed  # no torque rate limit: nothing to break
    peak = np.abs(node_torque_rate(plan)).max(axis=0)
    assert peak[0] == pytest.approx(1.1328, abs=1e-4)  # N m/s; the dense samples show 297
    for factor, fails in ((0.9, True), (1.01, False)):
        robot = plan.scenario.robot.with_limits(torque_rate=factor * peak)
        scenario = copy.copy(plan.scenario)  # past the Scenario's own refusal
        object.__setattr__(scenario, "robot", robot)
        check = dpct.verify(dataclasses.replace(plan, scenario=scenario))[name]
        assert check.passed is not fails
        assert check.worst == pytest.approx(1.0 / factor, rel=1e-9)
