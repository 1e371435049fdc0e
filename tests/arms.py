"""Every fixed-base arm of example-robot-data, each with a tracking catch for dpct (issue 19).

Data only: ``ARMS`` holds one ``(name, scenario, expected)`` per arm, read by
``tests/test_arms.py`` and ``benchmarks/arms.py``.

- ``name``: example-robot-data's name of the arm, the table's row label.
- ``scenario``: the scenario TOML schema as a dict, for
  ``dpct.Scenario.from_dict(scenario, base=BASE)``. The lines are 0.1-0.3 m long, the belt runs
  along them at 0.05-0.2 m/s, the part starts 0.03-0.1 m upstream of ``hand.start``, the
  grids are small (40 x 80) and ``q0 = "auto"`` finds the seed posture. The limits are the
  URDF's torque and velocity limits (the Kinova adds its example's acceleration and jerk).
- ``expected``: ``{"joints": n, "note": ...}`` for an arm that plans, with its n planned joints;
  ``{"error": cls, "match": ...}`` for one that cannot, with the ``DpctError`` subclass it
  raises and a fragment of its one-line message.

Left out, with their reasons: the floating-base robots (legged, humanoid, flying, mobile with
a free-flyer root; ``so100`` and ``so101`` are kept as error rows, since they are arms), the
fixed-base humanoid upper bodies (``alex_*``), the hands (``allegro_*``), and the mobile
manipulators with hands or two arms (``tiago``, ``tiago_dual``, ``tiago_pro``), whose arm is
the one of ``tiago_no_hand``. example-robot-data has no ``iiwa``.

Seven-joint arms lock one joint so that six remain for the pose: the upper-arm roll of the
xArm 7 (the xArm 6's chain) and Baxter's ``left_e0``, and the last wrist joint of the Panda
(as ``examples/panda_locked.toml``). Grippers are locked at a fixed opening.
"""

from __future__ import annotations

from pathlib import Path

import example_robot_data

from dpct.errors import UnsupportedRobot

#: example-robot-data's ``robots`` directory: the base of the scenarios' relative paths.
BASE = Path(example_robot_data.getModelPath("so_arm_description/urdf/so101.urdf"))

#: A UR's tool0 pointing straight down, as in ``examples/ur3_auto.toml`` [x, y, z, w].
UR_TOOL_DOWN = [0.7071067811865476, -0.7071067811865475, 0.0, 0.0]
#: A flange frame whose z axis points straight down: a half turn about x [x, y, z, w].
FLANGE_DOWN = [1.0, 0.0, 0.0, 0.0]
GRID = {"n1": 40, "n2": 80}


def _ur(name: str, start, end, velocity, part_start) -> dict:
    """A UR whose tool points down along a line at constant height."""
    return {
        "robot": {"example": name, "tip": "tool0", "task": "pose", "q0": "auto"},
        "conveyor": {"velocity": velocity, "part_start": part_start},
        "hand": {"start": start, "end": end, "orientation": UR_TOOL_DOWN},
        "grid": GRID,
    }


_BAXTER_LOCK = {
    "head_pan": 0.0,
    "left_e0": 0.0,
    "l_gripper_l_finger_joint": 0.0,
    "l_gripper_r_finger_joint": 0.0,
    "r_gripper_l_finger_joint": 0.0,
    "r_gripper_r_finger_joint": 0.0,
    "right_s0": 0.0,
    "right_s1": 0.0,
    "right_e0": 0.0,
    "right_e1": 0.0,
    "right_w0": 0.0,
    "right_w1": 0.0,
    "right_w2": 0.0,
}

ARMS = [
    (
        "ur3",
        _ur("ur3", [0.4, -0.15, 0.3], [0.4, 0.05, 0.3], [0.0, 0.1, 0.0], [0.4, -0.2, 0.3]),
        {"joints": 6, "note": "example-robot-data's ur3 loads ur5_robot.urdf"},
    ),
    (
        "ur3_gripper",
        _ur("ur3_gripper", [0.3, -0.1, 0.2], [0.3, 0.1, 0.2], [0.0, 0.15, 0.0], [0.3, -0.15, 0.2]),
        {"joints": 6},
    ),
    (
        "ur3_limited",
        _ur("ur3_limited", [0.3, -0.1, 0.2], [0.3, 0.15, 0.2], [0.0, 0.1, 0.0], [0.3, -0.2, 0.2]),
        {"joints": 6, "note": "the line of examples/ur3_auto.toml"},
    ),
    (
        "ur5",
        _ur("ur5", [0.5, -0.2, 0.3], [0.5, 0.1, 0.3], [0.0, 0.2, 0.0], [0.5, -0.3, 0.3]),
        {"joints": 6},
    ),
    (
        "ur5_gripper",
        _ur("ur5_gripper", [0.35, -0.3, 0.3], [0.6, -0.3, 0.3], [0.1, 0.0, 0.0], [0.3, -0.3, 0.3]),
        {"joints": 6},
    ),
    (
        "ur5_limited",
        _ur("ur5_limited", [0.5, -0.1, 0.3], [0.5, 0.1, 0.3], [0.0, 0.1, 0.0], [0.5, -0.15, 0.3]),
        {"joints": 6},
    ),
    (
        "ur10",
        _ur("ur10", [0.6, -0.2, 0.3], [0.6, 0.1, 0.3], [0.0, 0.2, 0.0], [0.6, -0.3, 0.3]),
        {"joints": 6},
    ),
    (
        "ur10_limited",
        _ur("ur10_limited", [0.6, -0.1, 0.3], [0.6, 0.1, 0.3], [0.0, 0.1, 0.0], [0.6, -0.15, 0.3]),
        {"joints": 6},
    ),
    (
        "panda",
        {
            "robot": {
                "example": "panda",
                "tip": "panda_hand",
                "task": "pose",
                "lock": {
                    "panda_finger_joint1": 0.02,
                    "panda_finger_joint2": 0.02,
                    "panda_joint7": 0.785,
                },
                "q0": "auto",
            },
            "conveyor": {"velocity": [0.0, 0.1, 0.0], "part_start": [0.434, -0.2, 0.45]},
            "hand": {
                "start": [0.434, -0.1, 0.45],
                "end": [0.434, 0.2, 0.45],
                "orientation": FLANGE_DOWN,
            },
            "grid": GRID,
        },
        {"joints": 6, "note": "the line of examples/panda_locked.toml, the hand pointing down"},
    ),
    (
        "panda_collision",
        {
            "robot": {
                "example": "panda_collision",
                "tip": "panda_hand",
                "task": "pose",
                "lock": {
                    "panda_finger_joint1": 0.02,
                    "panda_finger_joint2": 0.02,
                    "panda_joint7": 0.785,
                },
                "q0": "auto",
            },
            "conveyor": {"velocity": [0.0, 0.15, 0.0], "part_start": [0.45, -0.15, 0.4]},
            "hand": {
                "start": [0.45, -0.1, 0.4],
                "end": [0.45, 0.1, 0.4],
                "orientation": FLANGE_DOWN,
            },
            "grid": GRID,
        },
        {"joints": 6},
    ),
    (
        "kinova",
        {
            "robot": {
                "example": "kinova",
                "tip": "j2s6s200_end_effector",
                "task": "pose",
                "q0": "auto",
            },
            "conveyor": {"velocity": [0.1, 0.0, 0.0], "part_start": [0.0, -0.45, 0.25]},
            "hand": {
                "start": [0.05, -0.45, 0.25],
                "end": [0.25, -0.45, 0.25],
                "orientation": [1.0, 0.0, 0.0, 0.0],
            },
            "limits": {
                "acceleration": [2.0, 2.0, 2.0, 4.0, 4.0, 4.0],
                "jerk": [20.0, 20.0, 20.0, 40.0, 40.0, 40.0],
            },
            "grid": GRID,
        },
        {"joints": 6, "note": "examples/kinova_continuous.toml: joints 1, 4 and 6 continuous"},
    ),
    (
        "xarm7",
        {
            "robot": {
                "example": "xarm7",
                "tip": "link_eef",
                "task": "pose",
                "lock": {"joint3": 0.0},
                "q0": "auto",
            },
            "conveyor": {"velocity": [0.0, 0.1, 0.0], "part_start": [0.4, -0.15, 0.25]},
            "hand": {
                "start": [0.4, -0.1, 0.25],
                "end": [0.4, 0.1, 0.25],
                "orientation": FLANGE_DOWN,
            },
            "grid": GRID,
        },
        {"joints": 6, "note": "joint3, the upper-arm roll, locked: the xArm 6's chain"},
    ),
    (
        "z1",
        {
            "robot": {
                "example": "z1",
                # a fixed joint and a link share this name: dpct takes the link's frame
                "tip": "gripperStator",
                "task": "pose",
                "lock": {"jointGripper": 0.0},
                "q0": "auto",
            },
            "conveyor": {"velocity": [0.0, 0.1, 0.0], "part_start": [0.3, -0.15, 0.4]},
            "hand": {
                "start": [0.3, -0.1, 0.4],
                "end": [0.3, 0.1, 0.4],
                "orientation": [0.0, 0.0, 0.0, 1.0],
            },
            "grid": GRID,
        },
        {"joints": 6, "note": "tip gripperStator, a link and a fixed joint: the link"},
    ),
    (
        "talos_arm",
        {
            "robot": {
                "example": "talos_arm",
                "tip": "gripper_left_base_link",
                "task": "pose",
                "lock": {"gripper_left_joint": 0.0},
                "q0": "auto",
            },
            "conveyor": {"velocity": [0.0, 0.1, 0.0], "part_start": [0.226, 0.113, -0.405]},
            "hand": {
                "start": [0.226, 0.163, -0.405],
                "end": [0.226, 0.313, -0.405],
                "orientation": [0.0487005, -0.3060032, -0.7575079, 0.574606],
            },
            "grid": GRID,
        },
        {"joints": 6},
    ),
    (
        "bravo7_no_ee",
        {
            "robot": {
                "example": "bravo7_no_ee",
                "tip": "contact_point",
                "task": "pose",
                "q0": "auto",
            },
            "conveyor": {"velocity": [0.0, 0.1, 0.0], "part_start": [0.379, -0.09, -0.202]},
            "hand": {
                "start": [0.379, -0.04, -0.202],
                "end": [0.379, 0.11, -0.202],
                "orientation": [-0.0983446, 0.7782671, -0.2875207, 0.5495093],
            },
            "grid": GRID,
        },
        {"joints": 6, "note": "joints 1, 4 and 6 continuous"},
    ),
    (
        "bravo7_gripper",
        {
            "robot": {
                "example": "bravo7_gripper",
                "tip": "grasping_poing",
                "task": "pose",
                "lock": {"bravo_finger1_joint": 0.2, "bravo_finger2_joint": 0.2},
                "q0": "auto",
            },
            "conveyor": {"velocity": [0.0, 0.1, 0.0], "part_start": [0.347, -0.078, -0.194]},
            "hand": {
                "start": [0.347, -0.028, -0.194],
                "end": [0.347, 0.122, -0.194],
                "orientation": [0.184996, -0.5914126, -0.4814957, 0.6198141],
            },
            "grid": GRID,
        },
        {"joints": 6, "note": "joints 1, 4 and 6 continuous"},
    ),
    (
        "tiago_no_hand",
        {
            "robot": {
                "example": "tiago_no_hand",
                "tip": "arm_tool_link",
                "task": "pose",
                "lock": {
                    "torso_lift_joint": 0.15,
                    "arm_3_joint": 0.0,
                    "head_1_joint": 0.0,
                    "head_2_joint": 0.0,
                    "wheel_left_joint": 0.0,
                    "wheel_right_joint": 0.0,
                },
                "q0": "auto",
            },
            "conveyor": {"velocity": [0.1, 0.0, 0.0], "part_start": [0.37, -0.508, 0.703]},
            "hand": {
                "start": [0.42, -0.508, 0.703],
                "end": [0.62, -0.508, 0.703],
                "orientation": [0.3389944, 0.3389944, -0.2470959, 0.8420862],
            },
            "grid": GRID,
        },
        {"joints": 6, "note": "the arm alone: torso, head, wheels and arm_3 locked"},
    ),
    (
        "baxter",
        {
            "robot": {
                "example": "baxter",
                "tip": "left_gripper",
                "task": "pose",
                "lock": _BAXTER_LOCK,
                "q0": "auto",
            },
            "conveyor": {"velocity": [0.1, 0.0, 0.0], "part_start": [0.613, 0.7, 0.4]},
            "hand": {
                "start": [0.663, 0.7, 0.4],
                "end": [0.813, 0.7, 0.4],
                "orientation": [0.1862039, 0.8189171, 0.5424113, -0.0222005],
            },
            "grid": GRID,
        },
        {"joints": 6, "note": "the left arm: head, right arm, grippers and left_e0 locked"},
    ),
    (
        "double_pendulum",
        {
            "robot": {
                "example": "double_pendulum",
                "tip": "link2",
                "tcp": {"position": [0.0, 0.0, 0.2]},  # the end of link 2
                "task": "yz",
                "q0": "auto",
            },
            "conveyor": {"velocity": [0.0, 0.05, 0.0], "part_start": [0.0290872, -0.271, 0.176]},
            "hand": {"start": [0.0290872, -0.241, 0.176], "end": [0.0290872, -0.141, 0.176]},
            "grid": GRID,
        },
        {"joints": 2, "note": "no torque or velocity limits in its URDF"},
    ),
    (
        "double_pendulum_continuous",
        {
            "robot": {
                "example": "double_pendulum_continuous",
                "tip": "link2",
                "tcp": {"position": [0.0, 0.0, 0.2]},
                "task": "yz",
                "q0": "auto",
            },
            "conveyor": {"velocity": [0.0, 0.05, 0.0], "part_start": [0.0290872, -0.271, 0.176]},
            "hand": {"start": [0.0290872, -0.241, 0.176], "end": [0.0290872, -0.141, 0.176]},
            "grid": GRID,
        },
        {"joints": 2, "note": "both joints continuous"},
    ),
    (
        "double_pendulum_simple",
        {
            "robot": {
                "example": "double_pendulum_simple",
                "tip": "link3",
                "task": "yz",
                "q0": "auto",
            },
            "conveyor": {"velocity": [0.0, 0.05, 0.0], "part_start": [0.0375, -0.271, 0.141]},
            "hand": {"start": [0.0375, -0.241, 0.141], "end": [0.0375, -0.141, 0.141]},
            "grid": GRID,
        },
        {"joints": 2},
    ),
    (
        "asr_twodof",
        {
            "robot": {"example": "asr_twodof", "tip": "Tip", "task": "xy", "q0": "auto"},
            "conveyor": {"velocity": [0.0, 0.05, 0.0], "part_start": [0.18, -0.08, 0.18]},
            "hand": {"start": [0.18, -0.05, 0.18], "end": [0.18, 0.05, 0.18]},
            "grid": GRID,
        },
        {"joints": 2},
    ),
    (
        "finger_edu",
        {
            "robot": {
                "example": "finger_edu",
                "tip": "finger_tip_link",
                "task": "xyz",
                "q0": "auto",
            },
            "conveyor": {"velocity": [0.05, 0.0, 0.0], "part_start": [-0.03, -0.059, 0.002]},
            "hand": {"start": [0.0, -0.059, 0.002], "end": [0.1, -0.059, 0.002]},
            "grid": GRID,
        },
        {"joints": 3},
    ),
    (
        "so100",
        {
            "robot": {"example": "so100", "tip": "jaw", "task": "pose", "q0": "auto"},
            "conveyor": {"velocity": [-0.05, 0.0, 0.0], "part_start": [0.33, 0.0, 0.07]},
            "hand": {"start": [0.3, 0.0, 0.07], "end": [0.2, 0.0, 0.07]},
            "grid": GRID,
        },
        {"error": UnsupportedRobot, "match": "floating base"},
    ),
    (
        "so101",
        {
            "robot": {
                "example": "so101",
                "tip": "gripper_frame_link",
                "task": "pose",
                "q0": "auto",
            },
            "conveyor": {"velocity": [-0.05, 0.0, 0.0], "part_start": [0.33, 0.0, 0.07]},
            "hand": {"start": [0.3, 0.0, 0.07], "end": [0.2, 0.0, 0.07]},
            "grid": GRID,
        },
        {"error": UnsupportedRobot, "match": "floating base"},
    ),
    (
        "so101 (URDF)",
        {
            "robot": {
                # example-robot-data loads the SO-101 with a free-flyer root joint; its URDF
                # on its own has a fixed base
                "urdf": "so_arm_description/urdf/so101.urdf",
                "package_dirs": ["../.."],
                "tip": "gripper_frame_link",
                "task": "xyzryrz",
                "lock": {"gripper": 0.0},
                "q0": "auto",
            },
            "conveyor": {"velocity": [-0.05, 0.0, 0.0], "part_start": [0.33, 0.0, 0.066]},
            "hand": {
                "start": [0.3, 0.0, 0.066],
                "end": [0.2, 0.0, 0.066],
                "orientation": [0.0241114, 0.9905536, 0.0032888, 0.1349493],
            },
            "grid": GRID,
        },
        {"joints": 5, "note": "five joints: the hand's position, pitch and roll (xyzryrz)"},
    ),
]
