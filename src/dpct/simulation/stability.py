"""Whether a fixed step is stable on the linearised closed loop, and the largest that is."""

from __future__ import annotations

import math

import numpy as np

from dpct.simulation.closed_loop import ClosedLoop
from dpct.simulation.integrators import BPC, RK4, bpc_coefficients

#: The stability check asks the method to be stable at MARGIN times h·λ for every eigenvalue
#: λ of the linearised closed loop, to cover what the linearisation leaves out (Coriolis
#: terms, the configuration changing along the path).
MARGIN = 1.25


# ------------------------------------------------------------------------------------ stability


def amplification(integrator: RK4 | BPC, z: complex) -> float:
    """Spectral radius of the integrator's linear map on y' = λy, with z = hλ.

    For RK4 it is the step's |R(z)|; for BPC(k, m) the spectral radius of the map from one
    block's k points to the next's. The method is stable at z when it is <= 1.

    Args:
        integrator: an :class:`~dpct.simulation.integrators.RK4` or
            :class:`~dpct.simulation.integrators.BPC`.
        z: h times an eigenvalue of the Jacobian.
    """
    if isinstance(integrator, RK4):
        return abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)
    k, m = integrator.k, integrator.m
    p, c = bpc_coefficients(k)
    c0, c1 = c[:, 0], c[:, 1:]
    # state: the previous block's points y_{n-1,1..k}; y_{n,0} is its last entry
    start = np.zeros((k, k), dtype=complex)
    start[:, -1] = 1.0
    block = start + z * p
    for _ in range(m):
        block = start + z * (np.outer(c0, start[-1]) + c1 @ block)
    return float(np.abs(np.linalg.eigvals(block)).max())


def jacobian_eigenvalues(loop: ClosedLoop, times: np.ndarray) -> np.ndarray:
    """Eigenvalues of the closed loop's Jacobian ∂ẋ/∂x on the reference, saturation off.

    Central differences of the absolute right-hand side at x = [q_d, q̇_d], all
    perturbations at all times in one batched call. Saturation is left out: it only cuts
    the feedback, and the stiff modes are the feedback's.

    Args:
        loop: the closed loop (its plan, gains and simulated model are used).
        times: times to linearise at, shape (T,) [s].

    Returns:
        All eigenvalues, shape (T 2n,) [1/s].
    """
    unsaturated = ClosedLoop(
        loop.plan,
        loop.kp,
        loop.kd,
        saturate=False,
        model=loop.simulated.model,
        threads=loop.planned.threads,
        state="absolute",
    )
    d = 2 * loop.n
    times = np.asarray(times, dtype=float)
    q, qd, _ = loop.reference(times)
    x = np.hstack([q, qd])
    eps = 1e-6 * np.maximum(1.0, np.abs(x))  # (T, d)
    offsets = np.concatenate([np.eye(d), -np.eye(d)])  # (2d, d)
    states = (x[:, None, :] + offsets[None] * eps[:, None, :]).reshape(-1, d)
    f = unsaturated(np.repeat(times, 2 * d), states).reshape(len(times), 2 * d, d)
    columns = (f[:, :d] - f[:, d:]) / (2 * eps[:, :, None])  # [T, column j, row i]
    return np.concatenate([np.linalg.eigvals(c.T) for c in columns])


def stable_step(integrator: RK4 | BPC, eigenvalues: np.ndarray, margin: float = MARGIN) -> float:
    """The largest step h for which the integrator is stable at margin · h · λ for every λ.

    Bisection on h, from the step where h·max|λ| = 4 down (no method here is stable beyond).

    Args:
        integrator: the integrator.
        eigenvalues: the Jacobian's eigenvalues [1/s].
        margin: safety factor on h·λ.

    Returns:
        The step [s]; inf when every eigenvalue is 0.
    """
    scale = float(np.abs(eigenvalues).max()) if len(eigenvalues) else 0.0
    if scale == 0.0:
        return math.inf

    def stable(h: float) -> bool:
        return all(amplification(integrator, margin * h * lam) <= 1 + 1e-9 for lam in eigenvalues)

    lo, hi = 0.0, 4.0 / scale
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo
