"""Scalar path dynamics along the joint path (paper 1, eqs. 14–16).

On the path q = f(r), the joint torques are affine in r̈ and ṙ² (eq. 14):

    u(r, ṙ, r̈) = a(r) r̈ + b(r) ṙ² + c(r),
    a = M f',   b = M f'' + C(q, f') f',   c = g(q),

from one batched RNEA call per coefficient: since RNEA(q, v, a) = M(q) a + C(q, v) v + g(q),

    c = RNEA(q, 0, 0),   a = RNEA(q, 0, f') - c,   b = RNEA(q, f', f'') - c.

That is M f' without forming M; CRBA's M (:attr:`PathDynamics.mass_matrix`) is computed only
for the paper's scalar state equation (16b), the projection of (14) on (M f')ᵀ, kept in
:meth:`PathDynamics.scalar`. ``tests/test_path_dynamics.py`` checks a against CRBA's M f'.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from dpct.arrays import frozen
from dpct.model.joint_path import JointPath


@dataclass(frozen=True, eq=False)
class PathDynamics:
    """Torque coefficients of the path dynamics at the joint path's samples.

    Attributes:
        path: the joint path the coefficients belong to.
        a: M f', shape (N, n) [N m s^2] (per unit r̈).
        b: M f'' + C(q, f') f', shape (N, n) [N m s^2] (per unit ṙ²).
        c: g(q), shape (N, n) [N m].
    """

    path: JointPath
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray

    def __post_init__(self) -> None:
        size, n = self.path.q.shape
        for name, shape in (("a", (size, n)), ("b", (size, n)), ("c", (size, n))):
            value = frozen(getattr(self, name))
            if value.shape != shape:
                raise ValueError(f"PathDynamics.{name} has shape {value.shape}, expected {shape}")
            object.__setattr__(self, name, value)

    @functools.cached_property
    def mass_matrix(self) -> np.ndarray:
        """M(q) at every sample, from CRBA, shape (N, n, n) [kg m^2]."""
        return np.array([self.path.robot.mass_matrix(q) for q in self.path.q])

    @property
    def r(self) -> np.ndarray:
        """Path parameters of the samples, shape (N,)."""
        return self.path.r

    def torque(self, rd: ArrayLike, rdd: ArrayLike) -> np.ndarray:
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

    def scalar(self, rd: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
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
    """Compute a, b and c along a joint path with three batched RNEA calls.

    Args:
        path: the joint path, with f' and f'' at its samples.

    Returns:
        The path dynamics at the same samples.
    """
    dynamics = path.robot.batched
    q, zero = np.ascontiguousarray(path.q), np.zeros_like(path.q)
    a, b, c = np.empty_like(zero), np.empty_like(zero), np.empty_like(zero)
    dynamics.inverse(q, zero, zero, c)  # g(q)
    dynamics.inverse(q, zero, np.ascontiguousarray(path.dq), a)  # M f' + g
    dynamics.inverse(q, np.ascontiguousarray(path.dq), np.ascontiguousarray(path.ddq), b)
    return PathDynamics(path, a - c, b - c, c)
