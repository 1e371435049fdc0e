"""Scalar path dynamics along the joint path (paper 1, eqs. 14–16).

On the path q = f(r), the joint torques are affine in r̈ and ṙ² (eq. 14):

    u(r, ṙ, r̈) = a(r) r̈ + b(r) ṙ² + c(r),
    a = M f',   b = M f'' + C(q, f') f',   c = g(q),

with M from CRBA and C(q, f') f' + g = RNEA(q, f', 0). Projecting (14) on (M f')ᵀ gives the
paper's scalar state equation (16b), kept in :meth:`PathDynamics.scalar`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dpct.joint_path import JointPath


@dataclass(frozen=True, eq=False)
class PathDynamics:
    """Torque coefficients of the path dynamics at the joint path's samples.

    Attributes:
        path: the joint path the coefficients belong to.
        a: M f', shape (N, n) [N m s^2] (per unit r̈).
        b: M f'' + C(q, f') f', shape (N, n) [N m s^2] (per unit ṙ²).
        c: g(q), shape (N, n) [N m].
        mass_matrix: M(q), shape (N, n, n) [kg m^2].
    """

    path: JointPath
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    mass_matrix: np.ndarray

    def __post_init__(self) -> None:
        size, n = self.path.q.shape
        for name, shape in (("a", (size, n)), ("b", (size, n)), ("c", (size, n))):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != shape:
                raise ValueError(f"PathDynamics.{name} has shape {value.shape}, expected {shape}")
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        if np.shape(self.mass_matrix) != (size, n, n):
            raise ValueError("PathDynamics.mass_matrix must have shape (N, n, n)")

    @property
    def r(self) -> np.ndarray:
        """Path parameters of the samples, shape (N,)."""
        return self.path.r

    def torque(self, rd, rdd) -> np.ndarray:
        """Joint torques u = a r̈ + b ṙ² + c at every sample (eq. 14).

        Args:
            rd: path speed ṙ at each sample, shape (N,) or scalar [1/s].
            rdd: path acceleration r̈ at each sample, shape (N,) or scalar [1/s^2].

        Returns:
            Torques, shape (N, n) [N m].
        """
        rd = np.broadcast_to(np.asarray(rd, float), self.r.shape)[:, None]
        rdd = np.broadcast_to(np.asarray(rdd, float), self.r.shape)[:, None]
        return self.a * rdd + self.b * rd**2 + self.c

    def scalar(self, rd) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The paper's scalar coefficients of (16b) at every sample.

        The state equation is ẋ2 = (b x2² + c) / a + Σ d_i u_i, with x2 = ṙ.

        Args:
            rd: path speed x2 at each sample, shape (N,) or scalar [1/s]; c depends on it
                through h(q, q̇) = C(q, f' x2) f' x2 + g(q).

        Returns:
            ``(a (N,), b (N,), c (N,), d (N, n))`` of (16b).
        """
        rd = np.broadcast_to(np.asarray(rd, float), self.r.shape)
        m_f1 = self.a  # M f'
        m_f2 = np.einsum("kij,kj->ki", self.mass_matrix, self.path.ddq)  # M f''
        h = (self.b - m_f2) * rd[:, None] ** 2 + self.c  # C(q, f' ṙ) f' ṙ + g
        a = np.einsum("ki,ki->k", m_f1, m_f1)
        b = -np.einsum("ki,ki->k", m_f1, m_f2)
        c = -np.einsum("ki,ki->k", m_f1, h)
        return a, b, c, m_f1 / a[:, None]


def build_path_dynamics(path: JointPath) -> PathDynamics:
    """Compute a, b and c along a joint path with CRBA and RNEA.

    Args:
        path: the joint path, with f' and f'' at its samples.

    Returns:
        The path dynamics at the same samples.
    """
    robot = path.robot
    size, n = path.q.shape
    a, b, c = np.empty((size, n)), np.empty((size, n)), np.empty((size, n))
    mass = np.empty((size, n, n))
    zero = np.zeros(n)
    for k in range(size):
        q, f1, f2 = path.q[k], path.dq[k], path.ddq[k]
        mass[k] = robot.mass_matrix(q)
        c[k] = robot.gravity(q)
        a[k] = mass[k] @ f1
        # RNEA(q, f', 0) = C(q, f') f' + g(q).
        b[k] = mass[k] @ f2 + robot.rnea(q, f1, zero) - c[k]
    return PathDynamics(path, a, b, c, mass)
