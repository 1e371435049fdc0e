import numpy as np
import pinocchio as pin

from dpct.model.ik import solve_ik, task_error

from conftest import PAPER_Q0, PAPER_START, two_link_ik


def test_planar2_ik_matches_closed_form(planar2):
    for point in ([-0.8, 1.732, 0.0], [0.5, 1.2, 0.0], [1.2, -0.7, 0.0]):
        point = np.array(point)
        seed = two_link_ik(point) + 0.05
        result = solve_ik(planar2, point, np.eye(3), seed)
        assert result.converged and result.residual <= 1e-10
        np.testing.assert_allclose(result.q, two_link_ik(point), atol=1e-12)


def test_paper_seed_lies_on_the_papers_start(planar2):
    result = solve_ik(planar2, PAPER_START, np.eye(3), PAPER_Q0)
    np.testing.assert_allclose(result.q, PAPER_Q0, atol=1e-3)
    assert result.q[1] > 0  # the elbow branch of the examples


def test_ur5_pose_ik_converges_to_the_target(ur5):
    rng = np.random.default_rng(2)
    q_true = np.array([0.3, -1.2, 1.4, -1.7, -1.5, 0.4])
    target = ur5.tip_placement(q_true)
    result = solve_ik(ur5, target.translation, target.rotation, q_true + rng.normal(0, 0.05, 6))
    assert result.converged and result.residual <= 1e-10
    reached = ur5.tip_placement(result.q)
    np.testing.assert_allclose(reached.translation, target.translation, atol=1e-12)
    np.testing.assert_allclose(pin.log3(reached.rotation.T @ target.rotation), 0, atol=1e-12)


def test_unreachable_point_does_not_converge(planar2):
    result = solve_ik(planar2, np.array([2.5, 0.0, 0.0]), np.eye(3), np.array([0.1, 0.2]))
    assert not result.converged


def test_task_jacobian_matches_finite_differences(ur5):
    rng = np.random.default_rng(3)
    q = rng.normal(size=6)
    position, rotation = rng.normal(size=3), pin.exp3(rng.normal(size=3) * 0.3)
    _, jacobian = task_error(ur5, q, position, rotation)
    step = 1e-6
    numeric = np.empty((6, 6))
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = step
        plus, _ = task_error(ur5, q + dq, position, rotation)
        minus, _ = task_error(ur5, q - dq, position, rotation)
        numeric[:, j] = (plus - minus) / (2 * step)
    np.testing.assert_allclose(jacobian, numeric, atol=1e-7)
