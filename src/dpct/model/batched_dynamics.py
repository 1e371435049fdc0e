"""Batched inverse (RNEA) and forward (ABA) dynamics over a Pinocchio ``ModelPool``."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

#: Threads of the batched Pinocchio calls. One: the real-time targets are per core, and a
#: second thread only pays off from about 4 UR5 states per batch up, on idle cores.
THREADS = 1


class BatchedDynamics:
    """Batched inverse (RNEA) and forward (ABA) dynamics of one Pinocchio model.

    Batches are (B, n) arrays; Pinocchio sees their transposes, the (n, B) column-major
    matrices it expects, without a copy. On one thread a batched call already beats a Python
    loop of ``pin.rnea`` (planar2, 2000 states: 0.66 ms against 2.3 ms).

    Attributes:
        model: the Pinocchio model.
        threads: threads of each batched call.
    """

    def __init__(self, model: pin.Model, threads: int = THREADS) -> None:
        self.model = model
        self.threads = threads
        self._pool = pin.ModelPool(model, threads)

    def inverse(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, out: np.ndarray) -> None:
        """Write RNEA(q, v, a) into ``out``; all (B, n) [rad, rad/s, rad/s^2 → N m]."""
        pin.rneaInParallel(self.threads, self._pool, q.T, v.T, a.T, out.T)

    def forward(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, out: np.ndarray) -> None:
        """Write ABA(q, v, τ) into ``out``; all (B, n) [rad, rad/s, N m → rad/s^2]."""
        pin.abaInParallel(self.threads, self._pool, q.T, v.T, tau.T, out.T)
