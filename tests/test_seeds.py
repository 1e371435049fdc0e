"""q0 = "auto": the IK branches along a line, and the one chosen."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest

import dpct
from dpct.errors import InvalidScenario, Unreachable
from dpct.model.seeds import find_branches, resolve_seed

from conftest import EXAMPLES, two_link_ik


def test_the_two_link_arm_has_exactly_its_two_branches():
    """Closed form: the planar two-link arm reaches a point elbow up or elbow down."""
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml").replace(q0="auto")
    branches = find_branches(scenario)
    assert len(branches) == 2
    start = scenario.hand_start
    expected = sorted(tuple(two_link_ik(start, elbow)) for elbow in (1.0, -1.0))
    got = sorted(tuple(b.q0) for b in branches)
    np.testing.assert_allclose(got, expected, atol=1e-9)
    assert branches[0].max_condition <= branches[1].max_condition


def test_auto_plans_on_the_best_branch_and_says_which():
    scenario = dpct.Scenario.from_toml(EXAMPLES / "ur3_auto.toml")
    assert scenario.seed_is_auto and scenario.to_dict()["robot"]["q0"] == "auto"
    plan = dpct.plan(scenario)
    assert dpct.verify(plan).ok and not plan.scenario.seed_is_auto
    q0 = plan.scenario.q0
    robot = plan.scenario.robot
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q0)
    np.testing.assert_allclose(data.oMf[robot.tip_id].translation, scenario.hand_start, atol=1e-9)
    assert any('q0 = "auto" chose' in note for note in plan.notes)
    assert plan.to_dict()["scenario"]["robot"]["q0"] == pytest.approx(list(q0))
    branches = find_branches(scenario)
    assert np.allclose(q0, branches[0].q0) and len(branches) >= 2


def test_check_lists_the_branches(capsys):
    from dpct.cli import main

    assert main(["check", str(EXAMPLES / "ur3_auto.toml")]) == 0
    out = capsys.readouterr().out
    assert "IK branch 1" in out and "(chosen)" in out and "IK branch 2" in out


def test_no_branch_is_unreachable_and_bad_words_are_named():
    base = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    far = base.replace(hand_start=np.array([2.5, 0.0, 0.0]), hand_end=np.array([2.8, 0, 0]),
                       part_start=np.array([2.4, 0.0, 0.0]), q0="auto")  # fmt: skip
    with pytest.raises(Unreachable, match='q0 = "auto": none of'):
        resolve_seed(far)
    with pytest.raises(InvalidScenario) as info:
        base.replace(q0="best")
    assert info.value.key == "robot.q0"


def test_kinova_branches_are_distinct_modulo_2pi_and_plan():
    """The Kinova's continuous joints read the same posture 2π further on: the branches are
    distinct modulo 2π, start within [-π, π) on those joints, reach hand.start (FK), and the
    example plans, passes verify and writes one angle per joint."""
    scenario = dpct.Scenario.from_toml(EXAMPLES / "kinova_continuous.toml")
    robot = scenario.robot
    branches = find_branches(scenario)
    assert len(branches) >= 2
    data = robot.model.createData()
    for k, branch in enumerate(branches):
        periodic = branch.q0[robot.periodic]
        assert np.all((-np.pi <= periodic) & (periodic < np.pi))
        pin.framesForwardKinematics(robot.model, data, branch.q0)
        tip = data.oMf[robot.tip_id].translation
        np.testing.assert_allclose(tip, scenario.hand_start, atol=1e-8)
        for other in branches[:k]:
            gap = np.abs(branch.q0 - other.q0)
            gap[robot.periodic] = np.abs(np.angle(np.exp(1j * gap[robot.periodic])))
            assert gap.max() > 1e-3
    plan = dpct.plan(scenario)
    assert dpct.verify(plan).ok
    assert plan.trajectory.q.shape[1] == 6 and len(plan.to_dict()["scenario"]["robot"]["q0"]) == 6


def test_no_branch_names_where_the_furthest_seed_stopped():
    """A line that leaves the two-link arm's reach (l1 + l2 = 2 m from its base) halfway:
    no seed follows it, and the error names the point where the reach ends, not the start."""
    base = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    start, end = np.array([-0.5, 1.9, 0.0]), np.array([0.9, 1.9, 0.0])
    long = base.replace(hand_start=start, hand_end=end, part_start=start - [0.1, 0, 0], q0="auto")
    # |p(r)| = 2 on p(r) = start + r (end - start) where x² = 4 - 1.9²; the arm is singular
    # there, stretched out, so a seed may stop a little before
    edge = (np.sqrt(4.0 - 1.9**2) - start[0]) / (end[0] - start[0])
    with pytest.raises(Unreachable, match="the furthest stops here") as info:
        resolve_seed(long)
    assert edge - 0.1 <= info.value.r <= edge + 1e-4  # a failed step halved to its depth


def test_a_line_no_branch_follows_names_the_branches_that_go_furthest():
    """Case 1's line run out past the arm's 2 m reach: no branch follows it whole, and the
    error lists the start postures of those that go furthest (both elbows here), each no
    further than where the line leaves the reach, |p(r)| = 2 m in closed form."""
    base = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    start = base.hand_start
    end = start + np.array([2.0, 0.0, 0.0])  # from x = -0.8 to 1.2 at y = 1.732
    scenario = base.replace(hand_end=end, q0="auto")
    with pytest.raises(Unreachable) as caught:
        resolve_seed(scenario)
    what = caught.value.what
    assert "the branches that go furthest: q0 = [" in what
    # the hand at x = x0 + 2 r, y: out of reach, |p| > 2 m, from x = sqrt(4 - y²) on
    y = start[1]
    leaves = (np.sqrt(4.0 - y * y) - start[0]) / 2.0
    reached = [float(r) for r in re.findall(r"follows it to r = ([0-9.]+)", what)]
    assert reached and all(0.5 < r <= leaves + 1e-9 for r in reached)
