import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import dpct
from dpct.errors import (
    FrameNotFound,
    InvalidInput,
    InvalidScenario,
    RobotLoadError,
    TaskMismatch,
    UnsupportedRobot,
)
from dpct.model.robot import Robot, parse_task
from test_replay import objects

from conftest import EXAMPLES, PLANAR2, two_link_mass_matrix


def test_planar2_mass_matrix_matches_closed_form(planar2):
    rng = np.random.default_rng(0)
    for q in rng.uniform(-np.pi, np.pi, size=(50, 2)):
        np.testing.assert_allclose(planar2.mass_matrix(q), two_link_mass_matrix(q), atol=1e-12)


def test_planar2_is_the_papers_arm(planar2):
    limits = planar2.limits
    np.testing.assert_array_equal(limits.torque_max, [0.5, 0.2])  # eq. 32
    np.testing.assert_array_equal(limits.torque_min, [-0.5, -0.2])
    np.testing.assert_array_equal(limits.velocity_max, [0.2, 0.21])  # eq. 33
    assert planar2.joint_names == ("joint1", "joint2")
    # Hand at the tip of link 2: at q = 0 the arm is stretched along x, 2 m long.
    np.testing.assert_allclose(planar2.tip_placement(np.zeros(2)).translation, [2, 0, 0])
    # Gravity along -z plays no part in the plane.
    np.testing.assert_allclose(planar2.gravity(np.array([0.3, 1.1])), 0.0, atol=1e-15)
    # Point masses: zero rotational inertia about their centres.
    for inertia in planar2.model.inertias[1:]:
        assert inertia.mass == 1.0
        np.testing.assert_allclose(inertia.lever, [0.5, 0, 0])
        np.testing.assert_allclose(inertia.inertia, 0.0)


def test_ur5_loads_with_urdf_limits(ur5):
    assert ur5.n == 6
    np.testing.assert_array_equal(ur5.limits.torque_max, [150, 150, 150, 28, 28, 28])
    assert ur5.urdf.is_file()
    assert np.all(np.isinf(ur5.limits.jerk_max))


def test_rnea_and_gravity_are_pinocchios(ur5):
    rng = np.random.default_rng(1)
    q, v, a = rng.normal(size=(3, 6))
    data = ur5.model.createData()
    np.testing.assert_allclose(ur5.rnea(q, v, a), pin.rnea(ur5.model, data, q, v, a))
    np.testing.assert_allclose(ur5.mass_matrix(q), ur5.mass_matrix(q).T)


def test_limit_overrides(planar2):
    robot = planar2.with_limits(velocity=np.inf, jerk=[1.0, 2.0], torque=([-0.1, -0.2], [0.3, 0.2]))
    assert np.all(np.isinf(robot.limits.velocity_max))
    np.testing.assert_array_equal(robot.limits.jerk_min, [-1.0, -2.0])
    np.testing.assert_array_equal(robot.limits.torque_min, [-0.1, -0.2])
    np.testing.assert_array_equal(planar2.limits.velocity_max, [0.2, 0.21])  # unchanged


@pytest.mark.parametrize(
    ("task", "rows"),
    [("pose", (0, 1, 2, 3, 4, 5)), ("xy", (0, 1)), ("xyz", (0, 1, 2)), ("xyzrz", (0, 1, 2, 5))],
)
def test_parse_task(task, rows):
    assert parse_task(task) == rows


@pytest.mark.parametrize("task", ["", "xx", "q", "rw", "pos"])
def test_parse_task_rejects(task):
    with pytest.raises(ValueError):
        parse_task(task)


def test_missing_file(tmp_path):
    with pytest.raises(RobotLoadError, match="does not exist"):
        Robot.from_urdf(tmp_path / "nope.urdf", "hand", "xy")


def test_malformed_file(tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(RobotLoadError, match="not valid XML"):
        Robot.from_urdf(path, "hand", "xy")


def test_invalid_urdf_reports_urdfdom_reason(tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text("<robot name='x'><joint name='j' type='revolute'/></robot>")
    with pytest.raises(RobotLoadError, match="Pinocchio cannot read the URDF"):
        Robot.from_urdf(path, "hand", "xy")


def test_unknown_frame_lists_frames():
    with pytest.raises(FrameNotFound) as info:
        Robot.from_urdf(PLANAR2, "gripper", "xy")
    assert "hand" in info.value.available and "link2" in info.value.available
    assert "use one of:" in str(info.value) and "hand" in str(info.value)


def test_task_size_mismatch_names_both_numbers():
    with pytest.raises(TaskMismatch) as info:
        Robot.from_urdf(PLANAR2, "hand", "xyz")
    assert (info.value.task_size, info.value.n_joints) == (3, 2)
    assert "3 coordinates" in str(info.value) and "2 joints" in str(info.value)


def test_redundant_panda_is_rejected():
    with pytest.raises(TaskMismatch) as info:
        Robot.from_example("panda", "panda_hand", "pose")
    assert info.value.task_size == 6 and info.value.n_joints > 6
    assert f"{info.value.n_joints} joints" in str(info.value)


def test_bad_task_string():
    with pytest.raises(InvalidInput, match="not 'pose'"):
        Robot.from_urdf(PLANAR2, "hand", "xw")


def _one_joint_urdf(tmp_path, joint_type: str) -> str:
    limit = '<limit lower="-1" upper="1" effort="1" velocity="1"/>'
    path = tmp_path / f"{joint_type}.urdf"
    path.write_text(
        f"""<robot name="one">
  <link name="base"/>
  <joint name="j" type="{joint_type}"><parent link="base"/><child link="tip"/>
    <axis xyz="0 0 1"/>{limit}</joint>
  <link name="tip"><inertial><mass value="1"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
</robot>"""
    )
    return str(path)


def test_floating_base_is_rejected(tmp_path):
    with pytest.raises(UnsupportedRobot, match="floating base"):
        Robot.from_urdf(_one_joint_urdf(tmp_path, "floating"), "tip", "pose")


def test_continuous_joint_is_an_angle_without_position_limits(tmp_path):
    robot = Robot.from_urdf(_one_joint_urdf(tmp_path, "continuous"), "tip", "rz")
    assert robot.model.nq == robot.model.nv == 1 and robot.periodic.tolist() == [True]
    lo, hi = robot.limits.bounds("position")
    assert lo[0] == -np.inf and hi[0] == np.inf and robot.limits.velocity_max[0] == 1.0
    assert any("continuous joint j planned as revolute" in note for note in robot.notes)


def test_kinova_continuous_joints_match_pinocchios_own_model():
    """Pinocchio's Kinova model keeps (cos θ, sin θ) for its three continuous joints; dpct's
    one angle each gives the same placements, mass matrix and inverse dynamics."""
    import example_robot_data

    original = example_robot_data.load("kinova").model
    robot = Robot.from_example("kinova", "j2s6s200_end_effector", "pose")
    assert (original.nq, original.nv, robot.model.nq) == (9, 6, 6)
    assert robot.periodic.tolist() == [True, False, False, True, False, True]
    data, ours = original.createData(), robot.model.createData()
    rng = np.random.default_rng(3)
    for _ in range(5):
        theta, v, a = rng.uniform(-4, 4, 6), rng.normal(size=6), rng.normal(size=6)
        q = pin.neutral(original)
        for k, joint in enumerate(list(original.joints)[1:]):
            pair = (np.cos(theta[k]), np.sin(theta[k])) if joint.nq == 2 else (theta[k],)
            q[joint.idx_q : joint.idx_q + joint.nq] = pair
        np.testing.assert_allclose(
            pin.rnea(robot.model, ours, theta, v, a), pin.rnea(original, data, q, v, a), atol=1e-12
        )
        np.testing.assert_allclose(
            pin.crba(robot.model, ours, theta), pin.crba(original, data, q), atol=1e-12
        )
        pin.framesForwardKinematics(original, data, q)
        np.testing.assert_allclose(
            robot.tip_placement(theta).homogeneous,
            data.oMf[original.getFrameId("j2s6s200_end_effector")].homogeneous,
            atol=1e-12,
        )


def test_prismatic_joint_is_supported(tmp_path):
    robot = Robot.from_urdf(_one_joint_urdf(tmp_path, "prismatic"), "tip", "z")
    assert robot.n == 1
    np.testing.assert_allclose(robot.tip_placement(np.array([0.4])).translation, [0, 0, 0.4])


def test_unknown_example():
    with pytest.raises(RobotLoadError, match=r"use one of:.*ur5"):
        Robot.from_example("ur55", "tool0", "pose")


def test_batched_dynamics_are_per_thread_and_survive_pickling(planar2):
    import pickle
    import threading

    main = planar2.batched
    assert planar2.batched is main
    other = []
    thread = threading.Thread(target=lambda: other.append(planar2.batched))
    thread.start()
    thread.join()
    assert other[0] is not main  # a ModelPool is not shared between threads
    clone = pickle.loads(pickle.dumps(planar2))  # the pools are dropped, not pickled
    q = np.array([[0.3, 0.5]])
    tau = np.empty_like(q)
    clone.batched.inverse(q, 2 * q, 3 * q, tau)
    data = planar2.model.createData()
    np.testing.assert_allclose(tau[0], pin.rnea(planar2.model, data, q[0], 2 * q[0], 3 * q[0]))


def _with_limit(urdf, joint: str, attributes: str):
    """planar2 written to ``urdf`` with ``joint``'s <limit> given these attributes."""
    text = PLANAR2.read_text()
    first = text.index("<limit", text.index(f'name="{joint}"'))
    end = text.index("/>", first)
    urdf.write_text(text[:first] + f"<limit {attributes}" + text[end:])
    return urdf


def test_pinned_position_limits_are_read_as_not_given(tmp_path):
    """lower = upper in a URDF would pin the joint: dpct reads it as no limit, and says so."""
    pinned = 'effort="0.5" velocity="0.2" lower="0" upper="0"'
    urdf = _with_limit(tmp_path / "pinned.urdf", "joint1", pinned)
    robot = Robot.from_urdf(urdf, "hand", "xy")
    lo, hi = robot.limits.bounds("position")
    assert (lo[0], hi[0]) == (-np.inf, np.inf) and np.isfinite(hi[1])
    assert len(robot.notes) == 1 and "'joint1'" in robot.notes[0] and "lock" in robot.notes[0]


def test_an_example_name_that_loads_another_arm_says_so():
    """example-robot-data maps "ur3" to its UR5 loader: dpct keeps it and names it."""
    robot = Robot.from_example("ur3", "tool0", "pose")
    assert robot.urdf.name == "ur5_robot.urdf"
    assert any("'ur3' loads ur5_robot.urdf" in note for note in robot.notes)
    assert "ur5_robot.urdf" in robot.describe() and "shoulder_pan_joint" in robot.describe()
    assert not Robot.from_example("ur5", "tool0", "pose").notes


PANDA_LOCK = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02, "panda_joint7": 0.785}


def test_a_redundant_arm_with_a_gripper_proposes_a_lock():
    """The Panda has 7 joints and 2 fingers: the error proposes locking 3, fingers first."""
    with pytest.raises(TaskMismatch) as info:
        Robot.from_example("panda", "panda_hand", "pose")
    assert info.value.candidates == ["panda_finger_joint1", "panda_finger_joint2", "panda_joint7"]
    assert "lock 3 joints with [robot] lock = {" in str(info.value)
    assert "coordinates" not in info.value.fix  # no task of 9 coordinates exists


def test_locked_joints_keep_the_full_arm_s_dynamics():
    """The reduced model's RNEA equals the full model's with the locked joints at their
    values, at rest there (zero velocity and acceleration)."""
    from example_robot_data import load

    locked = Robot.from_example("panda", "panda_hand", "pose", lock=PANDA_LOCK)
    full = load("panda").model
    assert locked.n == 6 and locked.locks == tuple(PANDA_LOCK.items())
    rng = np.random.default_rng(4)
    for _ in range(5):
        q, v, a = rng.uniform(-1, 1, (3, 6))
        q_full = np.concatenate([q, [PANDA_LOCK["panda_joint7"], 0.02, 0.02]])
        v_full, a_full = np.concatenate([v, np.zeros(3)]), np.concatenate([a, np.zeros(3)])
        tau = pin.rnea(locked.model, locked.model.createData(), q, v, a)
        expected = pin.rnea(full, full.createData(), q_full, v_full, a_full)[:6]
        np.testing.assert_allclose(tau, expected, atol=1e-9)


def test_a_locked_panda_plans_verifies_and_draws_its_fingers(tmp_path):
    scenario = dpct.Scenario.from_toml(EXAMPLES / "panda_locked.toml")
    plan = dpct.plan(scenario)
    assert dpct.verify(plan).ok and plan.settling_time is not None
    document = plan.to_dict()
    assert document["robot"]["locks"] == PANDA_LOCK and len(document["robot"]["joints"]) == 6
    page = dpct.replay(plan, tmp_path / "panda.html").path.read_text()
    drawn = objects(page)  # the meshcat paths of the page's objects
    assert any("leftfinger" in p for p in drawn) and any("rightfinger" in p for p in drawn)


@pytest.mark.parametrize(
    ("lock", "what"),
    [
        ("{ nope = 0.0 }", "no joint 'nope' to lock"),
        ("{ panda_joint1 = 9.0 }", "outside its limits"),
        ('{ panda_joint1 = "x" }', "finite number"),
        ("[1, 2]", "must be a table"),
    ],
)
def test_bad_locks_name_the_key(tmp_path, lock, what):
    text = (EXAMPLES / "panda_locked.toml").read_text()
    start = text.index("lock = {")
    text = text[:start] + f"lock = {lock}" + text[text.index("\n", start) :]
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(InvalidScenario, match=what) as info:
        dpct.Scenario.from_toml(tmp_path / "s.toml")
    assert info.value.key == "robot.lock"


def test_tcp_is_the_tip_frame_times_the_offset():
    """The tool frame is the tip's placement composed with the offset, at any q."""
    offset = {"position": [0.05, -0.02, 0.15], "orientation": [0.0, 0.0, 0.3826834, 0.9238795]}
    robot = Robot.from_example("ur5", "tool0", "pose", tcp=offset)
    plain = Robot.from_example("ur5", "tool0", "pose")
    assert robot.tip == "tool0_tcp" and robot.tcp["frame"] == "tool0"
    expected_offset = pin.SE3(
        pin.Quaternion(0.9238795, 0.0, 0.0, 0.3826834).normalized().matrix(),
        np.array(offset["position"]),
    )
    rng = np.random.default_rng(5)
    for q in rng.uniform(-np.pi, np.pi, (5, 6)):
        robot.tip_jacobian(q)
        plain.tip_jacobian(q)
        tool = robot.data.oMf[robot.tip_id]
        expected = plain.data.oMf[plain.tip_id] * expected_offset
        np.testing.assert_allclose(tool.homogeneous, expected.homogeneous, atol=1e-12)


def test_a_tip_on_a_joint_axis_is_named_and_a_tcp_fixes_it():
    """The double pendulum's link2 frame lies on joint2's axis: joint2 cannot move it."""
    from dpct.model.joint_path import build_joint_path
    from dpct.model.line import Line

    q0 = np.array([0.3, 0.5])
    bare = Robot.from_example("double_pendulum", "link2", "yz")
    bare.tip_jacobian(q0)
    start = bare.data.oMf[bare.tip_id].translation.copy()
    with pytest.raises(InvalidInput, match="joint 'joint2' cannot move the tip 'link2'"):
        build_joint_path(
            bare, Line(start, start + np.array([0, 0.05, 0]), np.eye(3)), np.linspace(0, 1, 5), q0
        )
    robot = Robot.from_example("double_pendulum", "link2", "yz", tcp={"position": [0, 0, 0.2]})
    robot.tip_jacobian(q0)
    p = robot.data.oMf[robot.tip_id].translation.copy()
    scenario = dpct.Scenario(
        robot,
        p,
        p + np.array([0, 0.05, 0]),
        q0=q0,
        belt_velocity=[0, 0.05, 0],
        part_start=p - [0, 0.02, 0],
    )
    plan = dpct.plan(scenario)
    assert dpct.verify(plan).ok and plan.to_dict()["robot"]["tcp"]["position"] == [0, 0, 0.2]


def test_a_coordinate_no_joint_moves_is_named():
    from dpct.model.joint_path import build_joint_path
    from dpct.model.line import Line

    robot = Robot.from_urdf(PLANAR2, "hand", "xz")  # the arm moves in the x-y plane
    line = Line(np.array([-0.8, 1.732, 0.0]), np.array([-0.5, 1.732, 0.0]), np.eye(3))
    with pytest.raises(InvalidInput, match="no joint moves the tip 'hand' along z"):
        build_joint_path(robot, line, np.linspace(0, 1, 5), np.array([1.699, 0.609]))


@pytest.mark.parametrize(
    ("tcp", "key"),
    [
        ("{ position = [0, 0] }", "robot.tcp.position"),
        ("{ orientation = [0, 0, 0, 0] }", "robot.tcp.orientation"),
        ("{ orientation = [0, 0, 0, 2] }", "robot.tcp.orientation"),  # not normalised silently
        ("{ offset = [0, 0, 1] }", "robot.tcp"),
    ],
)
def test_bad_tcps_name_the_key(tmp_path, tcp, key):
    text = (
        (EXAMPLES / "ur5_tool_down.toml")
        .read_text()
        .replace('tip = "tool0"', f'tip = "tool0"\ntcp = {tcp}')
    )
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(InvalidScenario) as info:
        dpct.Scenario.from_toml(tmp_path / "s.toml")
    assert info.value.key == key


def test_a_tip_named_by_a_link_and_a_joint_is_the_link():
    """z1's gripperStator is a fixed joint and the link it carries: Pinocchio refuses the bare
    name; dpct takes the body frame, as Pinocchio does when asked for that type."""
    import example_robot_data

    robot = Robot.from_example("z1", "gripperStator", "pose", lock={"jointGripper": 0.0})
    assert robot.model.frames[robot.tip_id].type == pin.FrameType.BODY
    full = example_robot_data.load("z1").model
    data = full.createData()
    q = pin.neutral(full)
    pin.framesForwardKinematics(full, data, q)
    body = full.getFrameId("gripperStator", pin.FrameType.BODY)
    np.testing.assert_allclose(
        robot.tip_placement(q[:6]).homogeneous, data.oMf[body].homogeneous, atol=1e-12
    )


@pytest.mark.parametrize(
    ("old", "new", "error", "what"),
    [
        ('<limit lower="-3.14159265" upper="3.14159265" effort="0.2"',
         '<mimic joint="joint1"/><limit lower="-3.14159265" upper="3.14159265" effort="0.2"',
         UnsupportedRobot, "joint 'joint2' mimics joint 'joint1'"),
        ('<limit lower="-3.14159265" upper="3.14159265" effort="0.5"',
         '<limit lower="1" upper="-1" effort="0.5"',
         RobotLoadError, "lower = 1 > upper = -1"),
        ('<mass value="1.0"/>', '<mass value="-1.0"/>', RobotLoadError, "mass -1 kg"),
    ],
)  # fmt: skip
def test_a_urdf_dpct_would_plan_wrongly_is_refused(tmp_path, old, new, error, what):
    """A mimic joint (planned as a joint of its own), inverted position limits and a
    negative mass are refused when the arm loads, naming the joint."""
    text = Path(PLANAR2).read_text()
    assert old in text
    path = tmp_path / "planar2.urdf"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(error, match=re.escape(what)):
        Robot.from_urdf(path, "hand", "xy")


def test_locking_only_the_mimic_joint_is_refused(tmp_path):
    text = (
        Path(PLANAR2)
        .read_text()
        .replace(
            '<limit lower="-3.14159265" upper="3.14159265" effort="0.2"',
            '<mimic joint="joint1"/><limit lower="-3.14159265" upper="3.14159265" effort="0.2"',
        )
    )
    path = tmp_path / "planar2.urdf"
    path.write_text(text)
    with pytest.raises(UnsupportedRobot, match="lock both"):
        Robot.from_urdf(path, "hand", "x", lock={"joint2": 0.0})  # the leader still moves


def test_a_rank_error_at_the_default_seed_says_that_q0_was_not_given():
    """Without robot.q0 the two-link arm starts from the middle of its limits, q = 0, where
    it is stretched out and no joint moves the hand along the links' line."""
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml").replace(q0=None)
    with pytest.raises(InvalidInput, match=re.escape("the default seed (robot.q0 not given")):
        dpct.plan(scenario)


def test_an_effort_of_0_is_read_as_no_torque_limit_and_says_so(tmp_path):
    """A URDF <limit effort="0"> means "not given": no torque limit, and a note names it."""
    free = 'effort="0" velocity="0.2" lower="-3" upper="3"'
    urdf = _with_limit(tmp_path / "free.urdf", "joint2", free)
    robot = Robot.from_urdf(urdf, "hand", "xy")
    assert robot.limits.bounds("torque")[1][1] == np.inf
    assert np.isfinite(robot.limits.bounds("torque")[1][0])
    (note,) = robot.notes
    assert "'joint2' has effort 0" in note and "[limits] torque" in note
