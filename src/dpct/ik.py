"""Numeric inverse kinematics: damped Newton (Levenberg–Marquardt) on the task Jacobian."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from dpct.robot import Robot


@dataclass(frozen=True, eq=False)
class IKResult:
    """The outcome of one IK solve.

    Attributes:
        q: joint positions (n,) [rad].
        error: task error at q, controlled rows only (n,) [m or rad].
        jacobian: task Jacobian at q, controlled rows (n, n).
        converged: whether max |error| <= tol.
        iterations: Newton iterations used.
    """

    q: np.ndarray
    error: np.ndarray
    jacobian: np.ndarray
    converged: bool
    iterations: int

    @property
    def residual(self) -> float:
        """Largest |error| [m or rad]."""
        return float(np.abs(self.error).max())


def _solve(matrix: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve a small dense system; LAPACK's dgesv has far less overhead than numpy's solve."""
    _, _, x, info = lapack.dgesv(matrix, rhs)
    if info != 0:
        raise np.linalg.LinAlgError("singular matrix")
    return x


def task_error(
    robot: Robot, q: np.ndarray, position: np.ndarray, rotation: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Task error and its Jacobian at q, for the controlled rows of the task.

    The error is ``[p(q) - position, log3(R(q) rotation^T)]`` in world axes, restricted to
    ``robot.task_rows``. Its Jacobian is exact: the rotation rows use the left Jacobian of
    log3, ``Jlog3(R R_d^T)^T J_angular``.

    Args:
        robot: the arm.
        q: joint positions (n,) [rad].
        position: target tip position (3,) [m].
        rotation: target tip orientation (3, 3).

    Returns:
        ``(error (n,), jacobian (n, n))``.
    """
    jac6 = robot.tip_jacobian(q)
    placement = robot.data.oMf[robot.tip_id]
    rows = robot.task_index
    if robot.task_rows[-1] < 3:  # position only
        return (placement.translation - position)[rows], jac6[rows]
    relative = placement.rotation @ rotation.T
    error = np.concatenate((placement.translation - position, pin.log3(relative)))
    jac6[3:] = pin.Jlog3(relative).T @ jac6[3:]
    return error[rows], jac6[rows]


def solve_ik(
    robot: Robot,
    position: np.ndarray,
    rotation: np.ndarray,
    q_seed: np.ndarray,
    *,
    tol: float = 1e-12,
    max_iterations: int = 60,
) -> IKResult:
    """Solve the task IK from a seed by damped Newton steps.

    Near a solution the damping vanishes and the steps are Newton's, so the convergence is
    quadratic; far from one, the Levenberg–Marquardt damping keeps the steps short.

    Args:
        robot: the arm.
        position: target tip position (3,) [m].
        rotation: target tip orientation (3, 3); only the task's rotation rows use it.
        q_seed: initial joint positions (n,) [rad].
        tol: convergence tolerance on max |error| [m or rad].
        max_iterations: Newton iterations before giving up.

    Returns:
        The last iterate; check ``converged``.
    """
    q = np.array(q_seed, dtype=float)
    error, jac = task_error(robot, q, position, rotation)
    cost = float(error @ error)
    damping = 0.0  # Levenberg–Marquardt damping; 0 gives Newton's step
    eye = np.eye(robot.n)
    for iteration in range(max_iterations):
        if np.abs(error).max() <= tol:
            # One more Newton step from a converged iterate lands at round-off.
            polished = q - _solve(jac, error)
            polished_error, polished_jac = task_error(robot, polished, position, rotation)
            if np.abs(polished_error).max() <= np.abs(error).max():
                q, error, jac = polished, polished_error, polished_jac
            return IKResult(q, error, jac, True, iteration + 1)
        try:
            if damping == 0.0:
                step = _solve(jac, -error)
            else:
                step = _solve(jac.T @ jac + damping * eye, -(jac.T @ error))
        except np.linalg.LinAlgError:
            damping = max(damping, 1e-6)
            continue
        trial = q + step
        trial_error, trial_jac = task_error(robot, trial, position, rotation)
        trial_cost = float(trial_error @ trial_error)
        if trial_cost < cost:
            q, error, jac, cost = trial, trial_error, trial_jac, trial_cost
            damping = 0.0 if damping < 1e-9 else damping * 0.1
        else:
            damping = max(damping * 10.0, 1e-6)
            if damping > 1e8:
                break
    return IKResult(q, error, jac, bool(np.abs(error).max() <= tol), max_iterations)


def solve_ik_batch(
    robot: Robot,
    positions: np.ndarray,
    rotation: np.ndarray,
    seeds: np.ndarray,
    *,
    tol: float = 1e-12,
    max_iterations: int = 8,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Newton's method on many targets at once, from good seeds (no damping).

    The kinematics are evaluated point by point, the linear algebra for all points at once,
    which makes it several times faster than :func:`solve_ik` in a loop. Meant for seeds near
    their solutions (e.g. continued along a path); callers fall back to :func:`solve_ik` for
    the points that do not converge.

    Args:
        robot: the arm.
        positions: target tip positions, shape (K, 3) [m].
        rotation: the fixed target orientation (3, 3).
        seeds: initial joint positions, shape (K, n) [rad].
        tol: convergence tolerance on max |error| [m or rad].
        max_iterations: Newton steps before giving up.

    Returns:
        ``(q (K, n), jacobian (K, n, n), converged (K,))``; each converged point is polished by
        one Newton step past ``tol``.
    """
    q = np.array(seeds, dtype=float)
    size, n = q.shape
    errors, jacobians = np.empty((size, n)), np.empty((size, n, n))

    def evaluate(points):
        for k in np.flatnonzero(points):
            errors[k], jacobians[k] = task_error(robot, q[k], positions[k], rotation)

    evaluate(np.ones(size, dtype=bool))
    polished = np.zeros(size, dtype=bool)
    for _ in range(max_iterations + 1):
        residual = np.abs(errors).max(axis=1)
        stepping = ~polished & np.isfinite(residual)
        if not stepping.any():
            break
        try:
            steps = np.linalg.solve(jacobians[stepping], -errors[stepping][..., None])
        except np.linalg.LinAlgError:
            break
        q[stepping] += steps[..., 0]
        polished |= stepping & (residual <= tol)  # a converged point's last step polishes it
        evaluate(stepping)
    return q, jacobians, np.abs(errors).max(axis=1) <= tol
