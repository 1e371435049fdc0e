"""The compiled kinematics against Pinocchio: placements, Jacobians, log3 and Jlog3."""

import numpy as np
import pinocchio as pin
import pytest

from dpct.model import kinematics
from dpct.model.ik import solve_ik, solve_ik_batch

# A tree of every supported joint kind, with tilted placements and axes, a side branch that
# does not move the tip, and a tip frame offset and rotated in its link.
MIXED_URDF = """<robot name="mixed">
  <link name="base"/>
  {joints}
  <link name="side"/>
  <joint name="branch" type="revolute"><parent link="l1"/><child link="side"/>
    <origin xyz="0 0.3 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <link name="hand"/>
  <joint name="hand_fixed" type="fixed"><parent link="l6"/><child link="hand"/>
    <origin xyz="0.05 0.02 0.11" rpy="0.3 -0.2 0.7"/></joint>
</robot>"""
JOINTS = [  # (type, axis, origin xyz, origin rpy)
    ("revolute", "0 0 1", "0 0 0.1", "0 0 0"),
    ("revolute", "0 0.6 0.8", "0.1 0 0.2", "0.1 0.2 0.3"),
    ("prismatic", "1 0 0", "0 0.1 0.3", "0 0.4 0"),
    ("revolute", "1 0 0", "0.2 0 0", "-0.3 0 0.2"),
    ("prismatic", "0.48 0.6 0.64", "0 0 0.1", "0 0 0"),
    ("revolute", "0 1 0", "0 0.05 0.1", "0.5 0.1 -0.4"),
]


def _mixed_model(tmp_path) -> pin.Model:
    links, parent = [], "base"
    for i, (kind, axis, xyz, rpy) in enumerate(JOINTS, start=1):
        links.append(
            f'<link name="l{i}"/><joint name="j{i}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="l{i}"/><origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
            '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
        )
        parent = f"l{i}"
    path = tmp_path / "mixed.urdf"
    path.write_text(MIXED_URDF.format(joints="\n  ".join(links)))
    return pin.buildModelFromUrdf(str(path))


def _pinocchio_task_error(model, tip_id, rows, q, position, rotation):
    """The task error of dpct.model.ik.task_error, from Pinocchio's frame Jacobian and log3."""
    data = model.createData()
    jacobian = pin.computeFrameJacobian(model, data, q, tip_id, pin.LOCAL_WORLD_ALIGNED)
    placement = data.oMf[tip_id]
    relative = placement.rotation @ rotation.T
    error = np.concatenate([placement.translation - position, pin.log3(relative)])
    jacobian[3:] = pin.Jlog3(relative).T @ jacobian[3:]
    return error[list(rows)], jacobian[list(rows)]


def _check_against_pinocchio(model, tip_id, rows, rng, count=20):
    chain = kinematics.Chain.from_model(model, tip_id, rows)
    q = rng.uniform(-2.5, 2.5, (count, model.nv))
    positions = rng.normal(size=(count, 3))
    rotation = pin.exp3(rng.normal(size=3))
    target = chain.target_rotation(rotation)  # None for a position task
    errors, jacobians, tips = kinematics.task_errors(chain, q, positions, target)
    data = model.createData()
    for k in range(count):
        expected = _pinocchio_task_error(model, tip_id, rows, q[k], positions[k], rotation)
        # Pinocchio's log3 is good to about 5e-11 within 1e-2 of π, ours to 3e-14 (below)
        np.testing.assert_allclose(errors[k], expected[0], rtol=0, atol=1e-10)
        np.testing.assert_allclose(jacobians[k], expected[1], rtol=0, atol=1e-10)
        pin.framesForwardKinematics(model, data, q[k])
        np.testing.assert_allclose(tips[k], data.oMf[tip_id].translation, rtol=0, atol=1e-14)
    return chain


def test_mixed_tree_matches_pinocchio(tmp_path):
    model = _mixed_model(tmp_path)
    tip_id = model.getFrameId("hand")
    chain = _check_against_pinocchio(model, tip_id, tuple(range(6)), np.random.default_rng(1))
    names = list(model.names)[1:]
    kinds = {f"j{i}": kind for i, (kind, *_) in enumerate(JOINTS, start=1)} | {"branch": "revolute"}
    assert chain.prismatic.tolist() == [kinds[name] == "prismatic" for name in names]
    assert chain.support.tolist() == [name != "branch" for name in names]  # it moves no hand


@pytest.mark.parametrize("rows", [(0, 1), (0, 1, 2), (0, 2, 4)])
def test_position_and_partial_tasks_match_pinocchio(tmp_path, rows):
    model = _mixed_model(tmp_path)
    _check_against_pinocchio(model, model.getFrameId("hand"), rows, np.random.default_rng(2))


def test_ur5_and_planar2_match_pinocchio(ur5, planar2):
    rng = np.random.default_rng(3)
    for robot in (ur5, planar2):
        _check_against_pinocchio(robot.model, robot.tip_id, robot.task_rows, rng)


@pytest.mark.parametrize(
    "angle", [0.0, 1e-9, 1e-5, 0.05, 0.099, 0.1, 0.5, 2.0, 3.1, np.pi - 1e-3, np.pi - 1e-7, np.pi]
)
def test_log3_and_jlog3_match_pinocchio(angle):
    rng = np.random.default_rng(4)
    for _ in range(5):
        axis = rng.normal(size=3)
        omega = angle * axis / np.linalg.norm(axis)
        rotation = pin.exp3(omega)
        log, jlog = np.empty(3), np.empty((3, 3))
        kinematics.log3(rotation, log)
        kinematics.jlog3(log, jlog)
        if angle < np.pi:
            np.testing.assert_allclose(log, omega, rtol=0, atol=3e-14)
        else:  # ω and -ω are the same rotation
            np.testing.assert_allclose(np.abs(log), np.abs(omega), rtol=0, atol=3e-14)
        # Jlog3 inverts the right Jacobian of exp (Pinocchio's Jexp3); Pinocchio's own Jlog3
        # switches to its series at a larger angle and is off by up to 1e-10 near 1e-3.
        if angle < 3.0:
            np.testing.assert_allclose(jlog @ pin.Jexp3(log), np.eye(3), rtol=0, atol=1e-13)
            np.testing.assert_allclose(jlog, pin.Jlog3(rotation), rtol=0, atol=1e-9)


def test_compiled_ik_reaches_pinocchios_pose(ur5):
    rng = np.random.default_rng(5)
    q_true = np.array([0.3, -1.2, 1.4, -1.7, -1.5, 0.4])
    target = ur5.tip_placement(q_true)
    seeds = q_true + rng.normal(0, 0.02, (4, 6))
    positions = np.tile(target.translation, (4, 1))
    q, _, converged = solve_ik_batch(ur5, positions, target.rotation, seeds)
    assert converged.all()
    np.testing.assert_allclose(q, np.tile(q_true, (4, 1)), rtol=0, atol=1e-12)
    far = solve_ik(ur5, target.translation, target.rotation, q_true + rng.normal(0, 0.3, 6))
    assert far.converged
    reached = ur5.tip_placement(far.q)
    np.testing.assert_allclose(reached.translation, target.translation, rtol=0, atol=1e-12)
    np.testing.assert_allclose(reached.rotation, target.rotation, rtol=0, atol=1e-12)
