"""The conveyor (dpct.model.conveyor) and the scenarios and plans on curved conveyors."""

import re

import numpy as np
import pinocchio as pin
import pytest

import dpct
from dpct.errors import InvalidScenario
from dpct.model.conveyor import Conveyor

from conftest import EXAMPLES

TABLE = Conveyor(
    "arc", np.array([0.8, 0.1, 0.5]), center=np.array([0.5, 0.1, 0.3]), axis=np.array([0, 0, 1.0]),
    rate=0.5,
)  # fmt: skip


def test_an_arc_turns_the_part_about_its_axis_at_its_rate():
    """ρ = 0.3 m about z through (0.5, 0.1), 0.2 m above the centre: the closed form."""
    t = np.linspace(0.0, 3.0, 7)
    expected = np.column_stack(
        [0.5 + 0.3 * np.cos(0.5 * t), 0.1 + 0.3 * np.sin(0.5 * t), np.full_like(t, 0.5)]
    )
    np.testing.assert_allclose(TABLE.position(t), expected, atol=1e-15)
    assert TABLE.radius == pytest.approx(0.3) and TABLE.speed == pytest.approx(0.15)
    h = 1e-6  # the velocity is the position's derivative
    numeric = (TABLE.position(t + h) - TABLE.position(t - h)) / (2 * h)
    np.testing.assert_allclose(TABLE.part_velocity(t), numeric, atol=1e-9)
    turn = TABLE.turn(2.0)
    np.testing.assert_allclose(turn, pin.rpy.rpyToMatrix(0, 0, 1.0), atol=1e-15)
    np.testing.assert_allclose(TABLE.coordinate(TABLE.position(t[:4])), 0.15 * t[:4], atol=1e-12)
    np.testing.assert_allclose(TABLE.miss(TABLE.position(t)), 0.0, atol=1e-15)
    assert TABLE.miss([0.5, 0.1 + 0.4, 0.5]) == pytest.approx(0.1)
    assert TABLE.miss([0.8, 0.1, 0.6]) == pytest.approx(0.1)
    np.testing.assert_allclose(TABLE.nearest([0.5, 0.5, 0.7]), [0.5, 0.4, 0.5], atol=1e-15)
    np.testing.assert_allclose(TABLE.travel(TABLE.part_start), [0.0, 1.0, 0.0], atol=1e-15)


def test_a_line_is_the_belt_of_the_paper():
    belt = Conveyor("line", np.array([0.0, 1.0, 0.0]), velocity=np.array([0.2, 0.0, 0.0]))
    np.testing.assert_allclose(belt.position(2.0), [0.4, 1.0, 0.0])
    assert belt.coordinate([0.3, 1.2, 0.0]) == pytest.approx(0.3)
    assert belt.miss([0.3, 1.2, 0.0]) == pytest.approx(0.2)
    np.testing.assert_array_equal(belt.turn(1.0), np.eye(3))


def _hand_state(robot, q, qd):
    placement = robot.tip_placement(q)
    twist = robot.tip_jacobian(q) @ qd
    return placement.rotation, twist[3:]


def test_a_rotary_table_catch_matches_the_parts_pose_and_twist():
    """ur5_rotary_table.toml: after the catch the tool is where the part is, turned as the
    table has turned it (the part's yaw at t0 is the hand's at hand.start turned back by the
    part's 25° lead), and turns at the table's rate: within the settling tolerances, over
    the part's radius for the angles."""
    scenario = dpct.Scenario.from_toml(EXAMPLES / "ur5_rotary_table.toml")
    plan = dpct.plan(scenario)
    assert plan.settling_time is not None and plan.settling_time < scenario.window
    conveyor, robot = scenario.conveyor, scenario.robot
    behind = np.radians(25.0)
    start = pin.rpy.rpyToMatrix(0, 0, -behind) @ scenario.rotation  # the part's at t0
    traj = plan.trajectory
    after = np.flatnonzero(traj.t >= plan.settling_time)[::25]
    for k in after:
        rotation, spin = _hand_state(robot, traj.q[k], traj.qd[k])
        part = conveyor.turn(traj.t[k]) @ start
        assert np.abs(pin.log3(rotation @ part.T)).max() <= scenario.settle_position_tol / 0.2
        np.testing.assert_allclose(
            spin, conveyor.angular_velocity, atol=scenario.settle_velocity_tol / 0.2
        )
    assert np.linalg.norm(traj.hand[after] - traj.part[after], axis=1).max() <= 1e-3


@pytest.mark.parametrize("name", ["ur10_curved_belt", "ur10_approach"])
def test_curved_conveyors_plan_simulate_and_re_plan(name):
    """A 90° bend and an approach from 0.1 m above the belt: the catch, its simulation, and a
    re-plan for a belt 2 % faster halfway to the catch, each through verify; the approach
    catches on the belt's part of the path."""
    scenario = dpct.Scenario.from_toml(EXAMPLES / f"{name}.toml")
    plan = dpct.plan(scenario)
    assert plan.settling_time is not None
    if name == "ur10_approach":
        assert scenario.ride_start > 0.3
        settled = plan.trajectory.t >= plan.settling_time  # on the belt from then on
        assert scenario.conveyor.miss(plan.trajectory.hand[settled]).max() <= 1e-3
        part = scenario.ride_start - scenario.part_offset  # the part reaches the ride then:
        assert plan.settling_time <= part / scenario.part_speed  # no later catch on the belt
        assert scenario.conveyor.miss(plan.trajectory.hand[0]) == pytest.approx(0.1)
    simulated = dpct.simulate(plan)
    assert simulated.settling_time is not None
    t = plan.dwell + 0.5 * (plan.settling_time - plan.dwell)
    replanned = dpct.replan(plan, t, belt_velocity=1.02 * scenario.part_velocity(t))
    assert dpct.verify(replanned).ok and replanned.settling_time is not None
    np.testing.assert_allclose(replanned.trajectory.q[0], plan.at_time(t)[0], atol=1e-9)


def _arc(**changes):
    base = dpct.Scenario.from_toml(EXAMPLES / "ur5_rotary_table.toml")
    arc = {"center": [0.5, 0.0, 0.3], "axis": [0.0, 0.0, 1.0], "speed": 0.1} | changes
    return base.replace(belt_arc=arc)


@pytest.mark.parametrize(
    ("changes", "key", "words"),
    [
        ({"axis": [0.0, 0.0, 2.0]}, "conveyor.axis", "not a unit vector"),
        (
            {"center": [0.41547634765186, -0.18126155740733, 0.0]},
            "conveyor.center",
            "on the arc's axis",
        ),
        ({"speed": None}, "conveyor.speed", "one of speed"),
        ({"speed": -0.1}, "conveyor.speed", "> 0"),
        ({"rate": 3.0}, "conveyor.speed", "disagree"),
        ({"spin": 1.0}, "conveyor.spin", "unknown key"),
        ({"center": [0.5, 0.05, 0.3]}, "hand.path", "does not end on the conveyor"),
    ],
)
def test_a_bad_arc_conveyor_is_named(changes, key, words):
    with pytest.raises(InvalidScenario, match=words) as info:
        _arc(**changes)
    assert info.value.key == key


def test_an_approach_that_never_meets_the_belt_is_refused():
    base = dpct.Scenario.from_toml(EXAMPLES / "ur10_approach.toml")
    above = [  # down to 5 cm above the belt, and on along it there
        {"kind": "line", "to": [0.6, 0.0, 0.35]},
        {"kind": "line", "to": [0.6, 0.6, 0.35], "blend": 0.1},
    ]
    with pytest.raises(InvalidScenario, match="does not end on the conveyor") as info:
        base.replace(hand_path=above, hand_end=None)
    assert info.value.key == "hand.path"


def test_the_arc_keys_read_from_toml(tmp_path):
    text = (EXAMPLES / "ur5_rotary_table.toml").read_text()
    path = tmp_path / "table.toml"
    path.write_text(text.replace("speed = 0.1 ", "rate = 0.5 "))
    scenario = dpct.Scenario.from_toml(path)
    assert scenario.belt_speed == pytest.approx(0.1) and scenario.conveyor.rate == 0.5
    assert scenario.to_dict()["conveyor"]["kind"] == "arc"
    path.write_text(text.replace('kind = "arc"', 'kind = "spiral"'))
    with pytest.raises(InvalidScenario, match="unknown conveyor"):
        dpct.Scenario.from_toml(path)


@pytest.mark.parametrize(
    ("change", "code", "words"),
    [
        ("angle = 1.5707963267948966", "angle = 4.5", "is near-singular|out of the arm's reach"),
        (
            'kind = "arc"                     # around',
            'kind = "spiral"                  # around',
            "hand.path",
        ),
    ],
)
def test_a_bad_curved_path_ends_in_one_line_and_its_exit_code(
    tmp_path, capsys, change, code, words
):
    """An arc swept on past the arm's workspace is infeasible (exit 3, where on the path);
    an unknown segment kind is invalid input (exit 2, the key): one line, no file written."""
    from dpct.cli import main

    text = (EXAMPLES / "ur10_curved_belt.toml").read_text()
    path = tmp_path / "bend.toml"
    path.write_text(text.replace(change, code))
    out = tmp_path / "plan.json"
    status = main(["plan", str(path), "--json", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == (3 if "angle" in change else 2) and not out.exists()
    assert len(err) == 1 and err[0].startswith("dpct: error: ")
    assert re.search(words, err[0])


def test_the_check_compares_speeds_along_the_path():
    """dpct check on a rotary table: the belt's speed along the path is the part's path
    speed times the path's length, ω sqrt(ρ² + ℓ²) for an arc that turns with the table."""
    from dpct.planning.analysis import analyze

    scenario = dpct.Scenario.from_toml(EXAMPLES / "ur5_rotary_table.toml")
    report = analyze(scenario)
    assert report.belt_speed == pytest.approx(0.5 * np.hypot(0.2, 0.1), rel=1e-6)
    assert "along the path" in report.summary()
