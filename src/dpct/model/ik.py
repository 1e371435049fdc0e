"""Numeric inverse kinematics: damped Newton (Levenberg–Marquardt) on the task Jacobian."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dpct.model import kinematics
from dpct.model.kinematics import writable
from dpct.model.robot import Robot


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


def task_error(
    robot: Robot, q: np.ndarray, position: np.ndarray, rotation: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Task error and its Jacobian at q, for the controlled rows of the task.

    The error is ``[p(q) - position, log3(R(q) rotation^T)]`` in world axes, restricted to
    ``robot.task_rows``. Its Jacobian is exact: the rotation rows use the left Jacobian of
    log3, ``Jlog3(R R_d^T)^T J_angular``. Compiled (:mod:`dpct.model.kinematics`).

    Args:
        robot: the arm.
        q: joint positions (n,) [rad].
        position: target tip position (3,) [m].
        rotation: target tip orientation (3, 3).

    Returns:
        ``(error (n,), jacobian (n, n))``.
    """
    chain = robot.chain
    errors, jacobians, _ = kinematics.task_errors(
        chain, writable(q)[None], writable(position)[None], chain.target_rotation(rotation)
    )
    return errors[0], jacobians[0]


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
    quadratic; far from one, the Levenberg–Marquardt damping keeps the steps short. A
    converged iterate is polished by one more Newton step where that lowers the error.
    Compiled (:func:`dpct.model.kinematics.solve_ik`).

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
    q, error, jacobian, converged, iterations = kinematics.solve_ik(
        robot.chain,
        writable(position),
        robot.chain.target_rotation(rotation),
        writable(q_seed),
        tol,
        max_iterations,
    )
    return IKResult(q, error, jacobian, bool(converged), int(iterations))


def solve_ik_batch(
    robot: Robot,
    positions: np.ndarray,
    rotation: np.ndarray,
    seeds: np.ndarray,
    *,
    tol: float = 1e-12,
    max_iterations: int = 8,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Newton's method on many targets from good seeds (no damping), in one compiled call.

    Meant for seeds near their solutions (e.g. continued along a path); callers fall back to
    :func:`solve_ik` for the points that do not converge.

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
    return kinematics.solve_ik_batch(
        robot.chain,
        writable(positions),
        robot.chain.target_rotation(rotation),
        writable(seeds),
        tol,
        max_iterations,
    )
