"""Third-party arms as they come: the URDFs that ship in pybullet's ``pybullet_data``.

None of these files was written for dpct, and none needs ``package_dirs``:
- KUKA LBR iiwa: 7 joints, meshes by relative paths (``meshes/link_0.obj``);
- Franka Panda: ``package://meshes/...`` with the package folder beside the URDF;
- xArm 6: ``package://xarm_description/...``, the package a sibling of the URDF;
- the xArm 6 again as xacro: a ``.urdf.xacro`` that includes the URDF.

Each plans a catch on a line of its workspace, passes ``verify`` (the independent re-check),
simulates within the settling tolerances, and replays with its own meshes: every visual
of the URDF is on the page as a mesh, and no stand-in sphere is.
"""

from __future__ import annotations

import base64
import re
import shutil
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pybullet_data
import pytest
import umsgpack

import dpct
from dpct.output.meshes import robot_geometry

DATA = Path(pybullet_data.getDataPath())

#: name: (URDF in pybullet_data, tip, locks, q0 of the joints planned) [rad]
ARMS = {
    "kuka_iiwa": (
        "kuka_iiwa/model.urdf",
        "lbr_iiwa_link_7",
        {"lbr_iiwa_joint_3": 0.0},
        [0.0, 0.6, -1.2, 0.0, 1.3, 0.0],
    ),
    "franka_panda": (
        "franka_panda/panda.urdf",
        "panda_hand",
        {"panda_joint3": 0.0, "panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02},
        [0.0, -0.4, -2.2, 0.0, 1.8, 0.785],
    ),
    "xarm6": ("xarm/xarm6_robot.urdf", "link6", {}, [0.0, 0.3, -0.9, 0.0, 0.6, 0.0]),
    "xarm6_xacro": ("xarm/xarm6_robot.urdf", "link6", {}, [0.0, 0.3, -0.9, 0.0, 0.6, 0.0]),
}

XACRO = """<?xml version="1.0"?>
<robot name="xarm6_from_xacro" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:property name="arm" value="xarm6_robot"/>
  <xacro:include filename="${arm}.urdf"/>
</robot>
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Each arm's file: pybullet_data's own, and a xacro beside a copy of the xArm's folder."""
    folder = tmp_path_factory.mktemp("xacro") / "xarm"
    shutil.copytree(DATA / "xarm", folder)
    (folder / "xarm6.urdf.xacro").write_text(XACRO)
    paths = {name: DATA / arm[0] for name, arm in ARMS.items()}
    paths["xarm6_xacro"] = folder / "xarm6.urdf.xacro"
    return paths


def scenario(name: str, path: Path) -> dpct.Scenario:
    """A catch along 0.3 m of +y from the tip at q0, the part 0.1 m behind at 0.1 m/s."""
    _, tip, lock, q0 = ARMS[name]
    robot = dpct.Robot.from_urdf(path, tip, "pose", lock=lock)
    robot = robot.with_limits(acceleration=[5.0] * robot.n, jerk=[50.0] * robot.n)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, np.array(q0))
    start = data.oMf[robot.tip_id].translation.copy()
    along = np.array([0.0, 1.0, 0.0])
    return dpct.Scenario(
        robot,
        hand_start=start,
        hand_end=start + 0.3 * along,
        belt_velocity=0.1 * along,
        part_start=start - 0.1 * along,
        q0=q0,
        objective="catch",
    )


@pytest.fixture(scope="module")
def plans(files):
    return {name: dpct.plan(scenario(name, path)) for name, path in files.items()}


def visuals_in(path: Path) -> int:
    """The <visual> elements of a URDF (or of its xacro's expansion) that draw a mesh."""
    from dpct.model.robot import urdf_text

    root = ET.fromstring(urdf_text(path))
    return sum(1 for v in root.iter("visual") if v.find("geometry/mesh") is not None)


def page_objects(html: str) -> list[dict]:
    """The robot's set_object commands of a replay page, decoded."""
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', html)
    commands = [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]
    return [
        c for c in commands if c["type"] == "set_object" and c["path"].startswith("/meshcat/robot/")
    ]


@pytest.mark.parametrize("name", list(ARMS))
def test_meshes_are_found_beside_the_urdf_with_no_package_dirs(files, name):
    _, tip, lock, _ = ARMS[name]
    robot = dpct.Robot.from_urdf(files[name], tip, "pose", lock=lock)
    assert robot.package_dirs == ()
    model, warning = robot_geometry(robot)
    assert warning is None
    assert model.ngeoms == visuals_in(files[name])
    for geometry in model.geometryObjects:
        assert Path(geometry.meshPath).is_file(), geometry.meshPath


@pytest.mark.parametrize("name", list(ARMS))
def test_each_arm_plans_verifies_simulates_and_replays_with_its_meshes(
    plans, files, name, tmp_path
):
    plan = plans[name]
    assert plan.settling_time is not None and plan.settling_time < plan.tf
    report = dpct.verify(plan)
    assert report.ok, report
    simulation = dpct.simulate(plan)
    assert simulation.max_error_after_settling is not None
    assert simulation.max_error_after_settling <= plan.scenario.settle_position_tol
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a stand-in or a visual left out warns
        info = dpct.replay(simulation, tmp_path / f"{name}.html")
    objects = page_objects(info.path.read_text(encoding="utf-8"))
    drawn = {o["path"].rsplit("/", 1)[0] for o in objects}
    assert len(drawn) == visuals_in(files[name])
    kinds = {g["type"] for o in objects for g in o["object"]["geometries"]}
    assert kinds == {"BufferGeometry"}, kinds  # meshes, no SphereGeometry stand-ins


def test_a_missing_mesh_leaves_out_only_its_own_visual(tmp_path):
    """One mesh gone: the replay warns, names it and the key that fixes it, and draws the
    rest of the arm with its meshes, not the whole arm as spheres."""
    folder = tmp_path / "kuka_iiwa"
    shutil.copytree(DATA / "kuka_iiwa", folder)
    (folder / "meshes" / "link_3.obj").unlink()
    robot = dpct.Robot.from_urdf(folder / "model.urdf", "lbr_iiwa_link_7", "pose",
                                 lock={"lbr_iiwa_joint_3": 0.0})  # fmt: skip
    model, warning = robot_geometry(robot)
    assert model.ngeoms == visuals_in(folder / "model.urdf") - 1
    assert "leaves out 1 of 8 visuals" in warning
    assert "meshes/link_3.obj" in warning and "[robot] package_dirs" in warning
    assert "sphere" not in warning


def test_the_ros_trajectory_holds_the_arm_s_locked_joints_not_the_gripper_s(plans):
    """A controller of the 7-joint arms gets all 7 joints, the locked one at its value."""
    for name, locked, gripper in (
        ("kuka_iiwa", "lbr_iiwa_joint_3", None),
        ("franka_panda", "panda_joint3", "panda_finger_joint1"),
    ):
        text = plans[name].to_ros()
        header = text.splitlines()[0]
        names = header.removeprefix("joint_names: [").removesuffix("]").split(", ")
        assert len(names) == 7 and names[-1] == locked, names
        assert gripper is None or gripper not in names
        first = text.splitlines()[2]  # the first point's positions
        values = [float(v) for v in first.split("[", 1)[1].rstrip("]").split(", ")]
        assert values[-1] == ARMS[name][2][locked]


@pytest.fixture
def no_xacro(monkeypatch):
    """``import xacro`` fails, as where the xacro extra is not installed."""
    import builtins

    real = builtins.__import__

    def refuse(name, *args, **kwargs):
        if name == "xacro":
            raise ImportError("no xacro")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", refuse)


def test_a_xacro_without_the_xacro_package_names_the_conversion(files, no_xacro):
    with pytest.raises(dpct.RobotLoadError) as caught:
        dpct.Robot.from_urdf(files["xarm6_xacro"], "link6", "pose")
    assert "xacro" in caught.value.fix and "dpct[xacro]" in caught.value.fix


LOCK_TOML = """
[robot]
urdf = "{urdf}"
tip = "{tip}"
task = "pose"
q0 = "auto"
{lock}

[conveyor]
velocity = [0.0, 0.1, 0.0]
part_start = {part}

[hand]
start = {start}
end = {end}
orientation = {orientation}

[objective]
kind = "catch"
"""


@pytest.mark.parametrize("name", ["kuka_iiwa", "franka_panda"])
def test_the_proposed_lock_is_measured_along_the_line_and_plans(name, tmp_path):
    """Given no lock for its seventh joint, the error proposes the joint whose locking lets
    IK follow the line best (the fingers first on the Panda); with that lock the file plans
    and verifies. On both lines it is joint 3, the upper-arm roll, not the wrist's joint 7
    that the names alone would suggest."""
    sc = scenario(name, DATA / ARMS[name][0])  # the line, and the tip's orientation at q0
    start, end = sc.hand_start, sc.hand_end
    data = sc.robot.model.createData()
    pin.framesForwardKinematics(sc.robot.model, data, np.asarray(sc.q0, float))
    orientation = pin.Quaternion(data.oMf[sc.robot.tip_id].rotation).coeffs().tolist()
    fields = {
        "urdf": DATA / ARMS[name][0],
        "tip": ARMS[name][1],
        "part": [float(x) for x in start - [0.0, 0.1, 0.0]],
        "start": [float(x) for x in start],
        "end": [float(x) for x in end],
        "orientation": [float(x) for x in orientation],
    }
    path = tmp_path / "s.toml"
    path.write_text(LOCK_TOML.format(lock="", **fields))
    with pytest.raises(dpct.TaskMismatch) as caught:
        dpct.Scenario.from_toml(path)
    proposed = caught.value.candidates
    assert proposed[-1] == ("lbr_iiwa_joint_3" if name == "kuka_iiwa" else "panda_joint3")
    assert "measured along" in caught.value.fix
    lock = "lock = { " + ", ".join(f"{joint} = 0.0" for joint in proposed) + " }"
    path.write_text(LOCK_TOML.format(lock=lock, **fields))
    plan = dpct.plan(dpct.Scenario.from_toml(path))
    assert plan.settling_time is not None
    assert dpct.verify(plan).ok


def test_a_urdf_that_only_declares_the_xacro_namespace_needs_no_xacro(tmp_path, no_xacro):
    """URDFs that xacro wrote often keep its namespace on <robot>: they are plain URDF."""
    from conftest import PLANAR2

    text = PLANAR2.read_text()
    start = text.index("<robot") + len("<robot")
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(text[:start] + ' xmlns:xacro="http://www.ros.org/wiki/xacro"' + text[start:])
    robot = dpct.Robot.from_urdf(urdf, "hand", "xy")
    assert robot.n == 2
