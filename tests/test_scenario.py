import math

import numpy as np
import pytest

from dpct.errors import FrameNotFound, InvalidScenario, RobotLoadError, TaskMismatch
from dpct.model.scenario import Scenario

from conftest import EXAMPLES, PLANAR2

BASE = f"""
[robot]
urdf = "{PLANAR2}"
tip = "hand"
task = "xy"
q0 = [1.699, 0.609]

[conveyor]
velocity = [0.2, 0.0, 0.0]
part_start = [-0.9, 1.732, 0.0]

[hand]
start = [-0.8, 1.732, 0.0]
end = [-0.5, 1.732, 0.0]
"""


def load(tmp_path, text: str) -> Scenario:
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    return Scenario.from_toml(path)


def test_paper_cases_have_the_papers_setup():
    case1 = Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    case2 = Scenario.from_toml(EXAMPLES / "paper_case2.toml")
    for case in (case1, case2):
        # eqs. 17-18 by hand: L = 0.3 m, x̃2 = 0.2 / 0.3, x̃1(t0) = -0.1 / 0.3.
        assert case.line.length == pytest.approx(0.3)
        assert case.part_speed == pytest.approx(2 / 3)
        assert case.part_offset == pytest.approx(-1 / 3)
        assert case.window == pytest.approx(2.0)
        assert (case.n1, case.n2) == (50, 100)
        np.testing.assert_array_equal(case.robot.limits.torque_max, [0.5, 0.2])
    assert np.all(np.isinf(case1.robot.limits.velocity_max))
    assert np.all(np.isinf(case1.robot.limits.jerk_max))
    np.testing.assert_array_equal(case2.robot.limits.velocity_max, [0.2, 0.21])
    np.testing.assert_array_equal(case2.robot.limits.acceleration_max, [0.29, 0.32])
    np.testing.assert_array_equal(case2.robot.limits.jerk_min, [-0.96, -0.96])


def test_ur5_example_loads():
    scenario = Scenario.from_toml(EXAMPLES / "ur5_tool_down.toml")
    assert scenario.robot.n == 6 and scenario.robot.task == "pose"
    np.testing.assert_allclose(scenario.rotation[:, 2], [0, 0, -1], atol=1e-12)  # tool down
    assert scenario.window == pytest.approx((1 + 0.15 / 0.4) / (0.2 / 0.4))


def test_defaults_are_filled_in(tmp_path):
    scenario = load(tmp_path, BASE)
    resolved = scenario.to_dict()
    assert resolved["grid"] == {
        "n1": 50, "n2": 100, "x2_max": None, "jerk_method": "auto", "timing": "node"
    }  # fmt: skip
    assert resolved["output"]["rate"] == 1000.0
    assert resolved["simulation"]["integrator"] == "bpc"
    assert resolved["limits"]["velocity"]["max"] == [0.2, 0.21]  # from the URDF
    assert resolved["limits"]["jerk"]["max"] == [None, None]  # none: no limit


def test_asymmetric_limits(tmp_path):
    scenario = load(tmp_path, BASE + "[limits]\ntorque = {min = [-0.4, -0.1], max = [0.5, 0.2]}\n")
    np.testing.assert_array_equal(scenario.robot.limits.torque_min, [-0.4, -0.1])


@pytest.mark.parametrize(
    ("extra", "key"),
    [
        ("[grid]\nn3 = 4\n", "grid.n3"),
        ("[gird]\nn1 = 4\n", "gird"),
        ("[limits]\ntorque = [0.5]\n", "limits.torque"),
        ("[limits]\ntorque = [0.5, nan]\n", "limits.torque"),
        ("[limits]\nvelocity = [0.2, -0.21]\n", "limits.velocity"),
        ("[limits]\njerk = [0.2, 0.0]\n", "limits.jerk"),
        ("[limits]\ntorque = {min = [0.5, 0.2], max = [0.1, 0.2]}\n", "limits.torque"),
        ('[limits]\ntorque = "big"\n', "limits.torque"),
        ("[limits]\ntorque_rate = [1000.0, -1.0]\n", "limits.torque_rate"),
        ("[limits]\ntorque_rate = [1000.0]\n", "limits.torque_rate"),
        ('[limits]\ncheck = "edges"\n', "limits.check"),
        ("[limits]\ncheck = 1\n", "limits.check"),
        ("[grid]\nn1 = 1\n", "grid.n1"),
        ("[grid]\nn2 = 10.5\n", "grid.n2"),
        ("[grid]\nx2_max = -1.0\n", "grid.x2_max"),
        ("[grid]\nn1 = 100000\n", "grid.n1"),
        ("[grid]\nn1 = 5000\nn2 = 5000\n", "grid.n2"),
        ("[output]\nrate = 1e7\n", "output.rate"),
        ('[grid]\njerk_method = "fast"\n', "grid.jerk_method"),
        ('[grid]\ntiming = "slow"\n', "grid.timing"),
        ('[grid]\ntiming = "exact"\n', "grid.timing"),
        ('[objective]\nkind = "energy"\n', "objective.kind"),
        ("[output]\nrate = 0\n", "output.rate"),
        ("[output]\nsettle_position_tol = inf\n", "output.settle_position_tol"),
        ('[simulation]\nintegrator = "euler"\n', "simulation.integrator"),
        ("[simulation]\nblock = 0\n", "simulation.block"),
    ],
)
def test_bad_values_name_their_key(tmp_path, extra, key):
    with pytest.raises(InvalidScenario) as info:
        load(tmp_path, BASE + extra)
    assert info.value.key == key
    assert key in str(info.value)
    if '"exact"' in extra and "timing" in extra:  # the old name of "state" says so
        assert 'use timing = "state"' in str(info.value)


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("start = [-0.8, 1.732, 0.0]", "start = [-0.8, 1.732]", "hand.start"),
        ("start = [-0.8, 1.732, 0.0]", "start = [-0.8, inf, 0.0]", "hand.start"),
        ("start = [-0.8, 1.732, 0.0]", "start = [-0.8, nan, 0.0]", "hand.start"),
        ("q0 = [1.699, 0.609]", "q0 = [1.699]", "robot.q0"),
        ("velocity = [0.2, 0.0, 0.0]", "velocity = [0.2, 0.01, 0.0]", "conveyor.velocity"),
        ("velocity = [0.2, 0.0, 0.0]", "velocity = [-0.2, 0.0, 0.0]", "conveyor.velocity"),
        ("velocity = [0.2, 0.0, 0.0]", "velocity = [0.0, 0.0, 0.0]", "conveyor.velocity"),
        ("part_start = [-0.9, 1.732, 0.0]", "part_start = [-0.9, 1.7, 0.0]", "conveyor.part_start"),
        (
            "part_start = [-0.9, 1.732, 0.0]",
            "part_start = [-0.4, 1.732, 0.0]",
            "conveyor.part_start",
        ),
        ("end = [-0.5, 1.732, 0.0]", "end = [-0.8, 1.732, 0.0]", "hand.end"),
        ("end = [-0.5, 1.732, 0.0]", "end = [-0.5, 1.732, 0.1]", "hand.end"),
        ('tip = "hand"\n', "", "robot.tip"),
    ],
)
def test_bad_scenarios_name_their_key(tmp_path, old, new, key):
    assert old in BASE
    with pytest.raises(InvalidScenario) as info:
        load(tmp_path, BASE.replace(old, new))
    assert info.value.key == key


@pytest.mark.filterwarnings("error")  # numpy's overflow warning came before the error
@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("start = [-0.8,", "start = [1e300,", "hand.start"),
        ("velocity = [0.2,", "velocity = [-1e7,", "conveyor.velocity"),
        ("q0 = [1.699,", "q0 = [1e200,", "robot.q0"),
    ],
)
def test_huge_vectors_are_refused_without_a_warning(tmp_path, old, new, key):
    with pytest.raises(InvalidScenario, match=r"beyond ±1e\+06, far outside any workspace"):
        load(tmp_path, BASE.replace(old, new))


def test_belt_angle_is_reported(tmp_path):
    with pytest.raises(InvalidScenario, match=r"2\.862 deg"):
        load(tmp_path, BASE.replace("[0.2, 0.0, 0.0]", "[0.2, 0.01, 0.0]"))
    with pytest.raises(InvalidScenario, match=r"misses hand.start by 0\.032 m"):
        load(tmp_path, BASE.replace("part_start = [-0.9, 1.732", "part_start = [-0.9, 1.7"))


def test_malformed_toml(tmp_path):
    with pytest.raises(InvalidScenario, match="not valid TOML") as info:
        load(tmp_path, BASE + "\n[grid\n")
    assert info.value.key == "<file>"


def test_missing_file(tmp_path):
    with pytest.raises(InvalidScenario, match="does not exist"):
        Scenario.from_toml(tmp_path / "none.toml")


def test_urdf_and_example_exclusive(tmp_path):
    with pytest.raises(InvalidScenario, match="exactly one of"):
        load(tmp_path, BASE.replace('tip = "hand"', 'tip = "hand"\nexample = "ur5"'))


def test_robot_errors_pass_through(tmp_path):
    with pytest.raises(FrameNotFound):
        load(tmp_path, BASE.replace('tip = "hand"', 'tip = "gripper"'))
    with pytest.raises(TaskMismatch):
        load(tmp_path, BASE.replace('task = "xy"', 'task = "xyz"'))
    with pytest.raises(RobotLoadError):
        load(tmp_path, BASE.replace(str(PLANAR2), "missing.urdf"))


@pytest.mark.parametrize(
    ("extra", "key"),
    [
        ("lock = { nojoint = 0.1 }", "robot.lock"),
        ("tcp = { position = [0, 0] }", "robot.tcp.position"),
        ("tcp = { bogus = 1 }", "robot.tcp"),
    ],
)
def test_lock_and_tcp_errors_name_the_scenario_not_the_urdf(tmp_path, extra, key):
    with pytest.raises(InvalidScenario) as info:
        load(tmp_path, BASE.replace('tip = "hand"', f'tip = "hand"\n{extra}'))
    assert info.value.key == key
    assert info.value.where == f"{key} in {tmp_path / 'scenario.toml'}"


def test_relative_urdf_path_is_relative_to_the_file(tmp_path):
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "arm.urdf").write_text(PLANAR2.read_text())
    scenario = load(tmp_path, BASE.replace(str(PLANAR2), "robots/arm.urdf"))
    assert scenario.robot.urdf == (tmp_path / "robots" / "arm.urdf").resolve()


def test_time_objective_needs_no_conveyor(tmp_path):
    text = BASE.split("[conveyor]")[0] + BASE.split("part_start = [-0.9, 1.732, 0.0]")[1]
    scenario = load(tmp_path, text + '[objective]\nkind = "time"\n')
    assert scenario.objective == "time" and scenario.belt_velocity is None
    with pytest.raises(InvalidScenario, match="needs the conveyor"):
        load(tmp_path, text)


def test_pose_task_needs_an_orientation_or_a_seed(tmp_path):
    text = (EXAMPLES / "ur5_tool_down.toml").read_text()
    text = text.replace("orientation = [", "# orientation = [").replace("q0 = [", "# q0 = [")
    with pytest.raises(InvalidScenario) as info:
        load(tmp_path, text)
    assert info.value.key == "robot.q0"


def test_python_construction_validates(planar2):
    good = Scenario(planar2, [-0.8, 1.732, 0], [-0.5, 1.732, 0], [0.2, 0, 0], [-0.9, 1.732, 0])
    assert math.isclose(good.window, 2.0)
    with pytest.raises(InvalidScenario, match=r"conveyor\.velocity"):
        good.replace(belt_velocity=[0, 0.2, 0])


def test_torque_rate_and_check_are_read(tmp_path):
    scenario = load(tmp_path, BASE + '[limits]\ntorque_rate = [1000.0, inf]\ncheck = "samples"\n')
    lo, hi = scenario.robot.limits.bounds("torque_rate")
    assert list(hi) == [1000.0, np.inf] and list(lo) == [-1000.0, -np.inf]
    assert load(tmp_path, BASE).check == "samples"
    nodes = load(tmp_path, BASE + '[limits]\ncheck = "nodes"\n')
    assert nodes.check == "nodes" and nodes.to_dict()["limits"]["check"] == "nodes"


def test_a_torque_rate_limit_with_check_nodes_is_refused(tmp_path):
    """The DP holds only (24)-(25) on the nodes: a torque rate there would go unheld."""
    text = BASE + '[limits]\ntorque_rate = [1e-9, 1e-9]\ncheck = "nodes"\n'
    with pytest.raises(InvalidScenario, match=r'check = "nodes" cannot hold') as info:
        load(tmp_path, text)
    assert info.value.key == "limits.torque_rate"
    assert 'limits.check = "samples"' in str(info.value)
    # a disabled torque rate is no limit; and the Python API refuses it as well
    disabled = load(tmp_path, BASE + '[limits]\ntorque_rate = [inf, inf]\ncheck = "nodes"\n')
    robot = disabled.robot.with_limits(torque_rate=[1.0, np.inf])
    with pytest.raises(InvalidScenario, match=r"limits\.torque_rate"):
        disabled.replace(robot=robot)


def test_a_grid_over_the_edge_cap_gives_exact_counts(tmp_path):
    """1000 x 1000 has 1000 * 1001² = 1,002,001,000 edges: 1e+09 at 3 digits, like the cap."""
    with pytest.raises(InvalidScenario) as info:
        load(tmp_path, BASE + "\n[grid]\nn1 = 1000\nn2 = 1000\n")
    assert info.value.what == (
        "the 1000 x 1000 grid has 1,002,001,000 edges, more than 1,000,000,000"
    )


@pytest.mark.parametrize("kind", ["tracking", "catch"])
def test_a_belt_slower_than_the_velocity_tolerance_is_refused(tmp_path, kind):
    """Below the settling velocity tolerance a hand at rest would count as riding the part."""
    slow = BASE.replace("[0.2, 0.0, 0.0]", "[0.00099, 0.0, 0.0]")
    with pytest.raises(InvalidScenario) as info:
        load(tmp_path, slow + f'[objective]\nkind = "{kind}"\n')
    assert info.value.key == "conveyor.velocity"
    assert str(info.value).replace(f"{tmp_path}/", "") == (
        "the belt speed 0.00099 m/s is below 0.001 m/s, the settling velocity tolerance, so a "
        "hand standing still would count as moving with the part (conveyor.velocity in "
        "scenario.toml); give a belt of at least 0.001 m/s, or a smaller "
        "output.settle_velocity_tol"
    )
    at = load(tmp_path, BASE.replace("[0.2, 0.0, 0.0]", "[0.001, 0.0, 0.0]"))
    assert at.slowest_belt == 0.001 and at.window == pytest.approx(400.0)


def test_a_belt_whose_window_needs_too_many_samples_is_refused(tmp_path):
    """With a tighter tolerance the bound is 10⁶ samples at 1 kHz over the part's 0.4 m."""
    tight = BASE + "[output]\nsettle_velocity_tol = 1e-5\n"
    assert load(tmp_path, tight).slowest_belt == pytest.approx(0.4e-3)
    with pytest.raises(InvalidScenario) as info:
        load(tmp_path, tight.replace("[0.2, 0.0, 0.0]", "[0.00039, 0.0, 0.0]"))
    assert info.value.key == "conveyor.velocity"
    assert str(info.value).replace(f"{tmp_path}/", "") == (
        "the belt speed 0.00039 m/s is below 0.0004 m/s, at which the part takes 1000 s to "
        "cover the 0.4 m to hand.end: 1e+06 samples at 1000 Hz, the most a plan is checked "
        "on (conveyor.velocity in scenario.toml); give a belt of at least 0.0004 m/s, or "
        "start the part closer to hand.end"
    )
    load(tmp_path, tight.replace("[0.2, 0.0, 0.0]", "[0.0004, 0.0, 0.0]"))
    # a rate above the samples' 1 kHz is to blame where the belt would do at 1 kHz
    fast = tight.replace("[0.2, 0.0, 0.0]", "[0.002, 0.0, 0.0]") + "rate = 10000\n"
    with pytest.raises(InvalidScenario, match=r"below 0\.004 m/s.*or lower output\.rate$") as info:
        load(tmp_path, fast)
    assert info.value.key == "output.rate"


def test_a_time_objective_ignores_a_slow_belt(tmp_path):
    scenario = load(
        tmp_path,
        BASE.replace("[0.2, 0.0, 0.0]", "[1e-6, 0.0, 0.0]") + '[objective]\nkind = "time"\n',
    )
    assert not scenario.tracks_part and scenario.slowest_belt == 0.0
