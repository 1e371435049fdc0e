import numpy as np
import pytest

import dpct
from dpct.cli import main
from dpct.errors import Blocking
from dpct.planning.analysis import analyze

from conftest import EXAMPLES, two_link_jacobian


@pytest.fixture(scope="module")
def case2():
    return analyze(dpct.Scenario.from_toml(EXAMPLES / "paper_case2.toml"))


def test_conditioning_matches_the_closed_form(case2):
    for q, manipulability, condition in zip(
        case2.path.q, case2.manipulability, case2.condition, strict=True
    ):
        jacobian = two_link_jacobian(q)
        assert manipulability == pytest.approx(abs(np.linalg.det(jacobian)), rel=1e-9)
        assert condition == pytest.approx(np.linalg.cond(jacobian), rel=1e-9)


def test_steady_speed_of_the_velocity_limits(case2):
    """At constant speed v along the line, q̇ = J⁻¹ v: each joint's limit caps v."""
    direction = case2.scenario.line.direction[:2]
    for k in (0, len(case2.r) // 2, len(case2.r) - 1):
        rate = np.abs(np.linalg.solve(two_link_jacobian(case2.path.q[k]), direction))
        for i, limit in enumerate((0.2, 0.21)):
            assert case2.steady[("velocity", i)][k] == pytest.approx(limit / rate[i], rel=1e-6)


def test_the_belt_is_too_fast_near_the_start_for_case2(case2):
    """The paper's belt (0.2 m/s) outruns both velocity limits near the start of the line."""
    blocking = {limit.joint: limit for limit in case2.blocking}
    assert set(blocking) == {"joint1", "joint2"}
    joint2 = blocking["joint2"]
    assert joint2.kind == "velocity" and joint2.interval[0] == 0.0
    assert 0.3 < joint2.interval[1] < 0.4 and joint2.speeds[0] == pytest.approx(0.150, abs=1e-3)
    assert "joint2 velocity limit 0.21 rad/s allows at most 0.15" in joint2.describe(0.2)


def test_shortest_catch_fits_the_plan(case2):
    plan = dpct.plan(case2.scenario)
    assert case2.shortest_window <= plan.tf
    assert 0 < case2.time_to_speed < case2.shortest_window


def test_a_belt_the_arm_cannot_ride_with_names_the_joint():
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case2.toml")
    with pytest.raises(dpct.Infeasible) as info:
        dpct.plan(scenario.replace(belt_velocity=np.array([0.25, 0.0, 0.0])))
    assert info.value.blocking == (Blocking("velocity", "joint1"),)
    assert "joint1 velocity limit 0.2 rad/s allows at most" in str(info.value)
    assert "slow the belt below 0.234 m/s" in str(info.value)
    # The remedy works: just below it the arm can ride with the belt at the end of the line.
    assert info.value.details[0].end_speed == pytest.approx(0.2345, abs=1e-3)


def test_check_cli(tmp_path, capsys):
    assert main(["check", str(EXAMPLES / "paper_case2.toml"), "--plots", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "too fast: joint2 velocity limit 0.21 rad/s allows at most 0.15" in printed
    assert "shortest window" in printed
    assert (tmp_path / "analysis.png").read_bytes()[:4] == b"\x89PNG"


def test_check_reports_then_fails_on_an_infeasible_scenario(tmp_path, capsys):
    """A belt too fast at the end of the line: the full report, then exit 3 and one line."""
    text = (
        (EXAMPLES / "paper_case2.toml")
        .read_text()
        .replace("velocity = [0.2, 0.0, 0.0]", "velocity = [0.25, 0.0, 0.0]")
    )
    text = text.replace('urdf = "../robots', f'urdf = "{EXAMPLES.parent}/robots')
    (tmp_path / "fast.toml").write_text(text)
    assert main(["check", str(tmp_path / "fast.toml"), "--plots", str(tmp_path)]) == 3
    out, err = capsys.readouterr()
    assert "shortest window" in out and "too fast: joint1 velocity" in out
    assert err.startswith("dpct: error: joint1 velocity limit 0.2 rad/s allows at most")
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "analysis.png").exists()  # a failed run writes nothing


def test_check_names_gravity_not_speed():
    """A UR5 shoulder whose torque limit is below its holding torque: gravity is the cause."""
    scenario = dpct.Scenario.from_toml(EXAMPLES / "ur5_tool_down.toml")
    _, hi = scenario.robot.limits.bounds("torque")
    weak = scenario.replace(robot=scenario.robot.with_limits(torque=np.where(hi > 100, 5.0, hi)))
    result = analyze(weak)
    problem = result.problem()
    assert isinstance(problem, dpct.Infeasible) and "gravity alone needs" in str(problem)
    assert "too fast: shoulder" not in result.summary()
    with pytest.raises(dpct.Infeasible, match="holding the arm at rest"):
        dpct.plan(weak)


def test_values_near_zero_print_as_zero():
    from dpct.planning.analysis import _angles

    assert _angles(np.array([1e-16, -2e-17, 1.5])) == "[0.  0.  1.5]"


def test_gravity_beyond_a_torque_limit_at_the_end_of_the_line_is_named():
    """Bravo 7 (example-robot-data): gravity alone needs 1.02 times joint2's torque limit
    near hand.end, so the hand cannot ride with the part there. plan says so, and does not
    advise a belt slower than 0 m/s; check gives the worst ratio."""
    from dpct.planning.analysis import analyze

    scenario = dpct.Scenario.from_dict({
        "robot": {"example": "bravo7_no_ee", "tip": "contact_point", "task": "pose",
                  "q0": [1.2271, 0.8288, 0.8968, 1.7455, 2.2849, -0.6111]},
        "conveyor": {"velocity": [0.0, 0.1, 0.0], "part_start": [0.379, -0.09, -0.202]},
        "hand": {"start": [0.379, -0.04, -0.202], "end": [0.379, 0.16, -0.202],
                 "orientation": [-0.0983446, 0.7782671, -0.2875207, 0.5495093]},
        "grid": {"n1": 40, "n2": 80},
    })  # fmt: skip
    with pytest.raises(dpct.Infeasible) as info:
        dpct.plan(scenario)
    message = str(info.value)
    assert "cannot hold the arm against gravity" in message and "0 m/s" not in message
    problem = analyze(scenario).problem()
    assert "gravity alone needs 1.02" in str(problem)


def _two_link_ik(x: float, y: float) -> np.ndarray:
    """Closed-form IK of planar2 (links 1.0 m and 1.0 m), elbow q2 > 0 (the examples')."""
    c2 = (x * x + y * y - 2.0) / 2.0
    q2 = np.arccos(c2)
    q1 = np.arctan2(y, x) - np.arctan2(np.sin(q2), 1.0 + np.cos(q2))
    return np.array([q1, q2])


def test_riding_at_constant_speed_accelerates_the_joints_and_its_limit_is_named():
    """Riding the straight line at constant speed v still accelerates the joints: q̈ = f''ṙ²,
    here from planar2's closed-form IK, differenced in time. Acceleration limits below that
    cap the steady speed, check counts them, and the plan's error names them, not "the
    limits together"."""
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    start, end = scenario.hand_start, scenario.hand_end
    v, h = 0.2, 1e-4  # the belt [m/s]; a time step [s]
    direction = (end - start) / np.linalg.norm(end - start)
    # at the line's end, riding at v: central differences of the closed-form IK
    q = [_two_link_ik(*(end[:2] + direction[:2] * v * k * h)) for k in (-1, 0, 1)]
    qdd = (q[0] - 2.0 * q[1] + q[2]) / h**2
    assert np.max(np.abs(qdd)) > 0.05  # the joints accelerate though the hand does not
    cap = 0.5 * np.abs(qdd)  # half of what riding needs there: v / sqrt(2) at most
    slow = scenario.replace(robot=scenario.robot.with_limits(acceleration=list(cap)))
    analysis = analyze(slow)
    j = int(np.argmax(np.abs(qdd)))
    name = slow.robot.joint_names[j]
    steady = analysis.steady[("acceleration", j)]
    assert steady[-1] == pytest.approx(v / np.sqrt(2.0), rel=2e-3)
    with pytest.raises(dpct.Infeasible) as info:
        dpct.plan(slow)
    assert f"{name} acceleration limit" in str(info.value)
