"""Fixed-step ODE integrators for batched right-hand sides: RK4 and block predictor-corrector.

The right-hand side is batched: ``f(t, y) -> ydot`` with ``t`` of shape (B,), ``y`` of shape
(B, d) and ``ydot`` of shape (B, d). One call of ``f`` is one *round*; the states it evaluates
(the sum of B over calls) are the *evaluations*. RK4 evaluates one state per round. The block
predictor-corrector (BPC) of McMillan, Orin and Sadayappan ("Toward Super-Real-Time
Simulation of Robotic Mechanisms Using a Parallel Integration Method") evaluates the k points
of a block in one round, so k processors advance k steps in m + 1 rounds (docs/design.md §8).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction
from functools import cache
from typing import Protocol

import numpy as np

from dpct.numbers import is_count

#: A batched right-hand side: ``f(t (B,), y (B, d)) -> ydot (B, d)``.
RightHandSide = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True, eq=False)
class Solution:
    """The states an integrator computed on the grid ``t0 + i h``.

    Attributes:
        t: times, shape (K,) [s].
        y: states, shape (K, d), ``y[i]`` at ``t[i]``.
        evaluations: states at which the right-hand side was evaluated (sum of B over calls).
        rounds: calls of the right-hand side (batched rounds).
    """

    t: np.ndarray
    y: np.ndarray
    evaluations: int
    rounds: int


class Integrator(Protocol):
    """A fixed-step integrator.

    Attributes:
        name: a short name, e.g. ``"rk4"`` or ``"bpc(k=4, m=2)"``.
    """

    name: str

    def integrate(
        self, f: RightHandSide, t0: float, y0: np.ndarray, h: float, n_steps: int
    ) -> Solution:
        """Integrate ``y' = f(t, y)``, ``y(t0) = y0`` with steps of size ``h``.

        Args:
            f: batched right-hand side, ``f(t (B,), y (B, d)) -> (B, d)``.
            t0: initial time [s].
            y0: initial state, shape (d,).
            h: step [s], > 0.
            n_steps: number of steps, >= 0.

        Returns:
            The solution on ``t0 + i h``, covering at least ``n_steps`` steps.
        """
        ...


class _Counted:
    """Wraps a batched right-hand side, checks its output shape and counts its calls."""

    def __init__(self, f: RightHandSide) -> None:
        self.f = f
        self.evaluations = 0
        self.rounds = 0

    def __call__(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
        ydot = np.asarray(self.f(t, y), dtype=float)
        if ydot.shape != y.shape:
            raise ValueError(
                f"the right-hand side returned shape {ydot.shape} for y of shape {y.shape}; "
                "it must return (B, d) for t of shape (B,) and y of shape (B, d)"
            )
        self.evaluations += y.shape[0]
        self.rounds += 1
        return ydot


def _check_int(name: str, value: object, minimum: int) -> int:
    """Return ``value`` if it is an integer >= ``minimum``, else raise ValueError."""
    if not is_count(value) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _check_problem(t0: float, y0: np.ndarray, h: float, n_steps: int) -> np.ndarray:
    """Validate the common integrate() arguments; return y0 as a float (d,) array."""
    if not math.isfinite(t0):
        raise ValueError(f"t0 must be finite, got {t0!r}")
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"h must be a finite step > 0 [s], got {h!r}")
    _check_int("n_steps", n_steps, 0)
    y = np.array(y0, dtype=float)
    if y.ndim != 1 or y.size == 0:
        raise ValueError(f"y0 must have shape (d,) with d >= 1, got shape {y.shape}")
    if not np.all(np.isfinite(y)):
        raise ValueError("y0 must be finite")
    return y


def _solution(t: np.ndarray, y: np.ndarray, f: _Counted) -> Solution:
    """Freeze the arrays and pack them with the counts of ``f``."""
    t.flags.writeable = False
    y.flags.writeable = False
    return Solution(t=t, y=y, evaluations=f.evaluations, rounds=f.rounds)


@dataclass(frozen=True)
class RK4:
    """The classic fixed-step Runge-Kutta method of order 4.

    Four rounds of one evaluation per step. Stable for ``h |lambda| <= 2.78`` on the negative
    real axis and ``h omega <= 2.83`` on the imaginary axis.

    Attributes:
        name: ``"rk4"``.
    """

    name: str = "rk4"

    def integrate(
        self, f: RightHandSide, t0: float, y0: np.ndarray, h: float, n_steps: int
    ) -> Solution:
        """Integrate ``y' = f(t, y)`` over exactly ``n_steps`` steps (see :class:`Integrator`).

        Args:
            f: batched right-hand side, called with B = 1.
            t0: initial time [s].
            y0: initial state, shape (d,).
            h: step [s], > 0.
            n_steps: number of steps, >= 0.

        Returns:
            The solution at ``t0 + i h``, i = 0..n_steps; 4 n_steps evaluations and rounds.

        Raises:
            ValueError: an argument is out of range.
        """
        y0 = _check_problem(t0, y0, h, n_steps)
        fc = _Counted(f)
        t = t0 + h * np.arange(n_steps + 1)
        y = np.empty((n_steps + 1, y0.size))
        y[0] = y0
        for n in range(n_steps):
            tn, yn = t[n : n + 1], y[n : n + 1]
            k1 = fc(tn, yn)
            k2 = fc(tn + h / 2, yn + h / 2 * k1)
            k3 = fc(tn + h / 2, yn + h / 2 * k2)
            k4 = fc(tn + h, yn + h * k3)
            y[n + 1] = yn[0] + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)[0]
        return _solution(t, y, fc)


def _integrated_lagrange(nodes: list[int], uppers: list[int]) -> list[list[Fraction]]:
    """Exact ``M[i][j] = integral from 0 to uppers[i] of l_j(s) ds``.

    ``l_j`` is the Lagrange basis polynomial on the integer ``nodes``.
    """
    rows = [[Fraction(0)] * len(nodes) for _ in uppers]
    for j, xj in enumerate(nodes):
        poly = [Fraction(1)]  # coefficients, lowest degree first
        for xm in nodes:
            if xm != xj:
                # poly *= (s - xm) / (xj - xm)
                shifted = [Fraction(0), *poly]
                scaled = [-xm * c for c in poly] + [Fraction(0)]
                poly = [(a + b) / (xj - xm) for a, b in zip(shifted, scaled, strict=True)]
        for i, upper in enumerate(uppers):
            rows[i][j] = sum(
                (c * Fraction(upper) ** (p + 1) / (p + 1) for p, c in enumerate(poly)), Fraction(0)
            )
    return rows


@cache
def _coefficients(k: int) -> tuple[np.ndarray, np.ndarray]:
    """Cached, read-only :func:`bpc_coefficients`."""
    uppers = list(range(1, k + 1))
    p = np.array(_integrated_lagrange(list(range(1 - k, 1)), uppers), dtype=float)
    c = np.array(_integrated_lagrange(list(range(k + 1)), uppers), dtype=float)
    p.flags.writeable = False
    c.flags.writeable = False
    return p, c


def bpc_coefficients(k: int) -> tuple[np.ndarray, np.ndarray]:
    """The predictor and corrector coefficients of the block predictor-corrector method.

    Both are ``M_ij = integral from 0 to i of l_j(s) ds`` (in units of h), with ``l_j`` the
    Lagrange basis on integer nodes, computed exactly in rational arithmetic and rounded once.

    Args:
        k: block size, >= 1.

    Returns:
        ``(P, C)``. ``P`` has shape (k, k): row i - 1 integrates over [0, i] the polynomial
        through the previous block's derivatives at the relative nodes ``j - k``, j = 1..k
        (oldest first; the last column is node 0, the current block's start). ``C`` has shape
        (k, k + 1): row i - 1 integrates over [0, i] the polynomial through the current block's
        nodes j = 0..k. For k = 4 the last row of C is Boole's rule and the first row of P is
        Adams-Bashforth 4.

    Raises:
        ValueError: k is not an integer >= 1.
    """
    p, c = _coefficients(_check_int("k", k, 1))
    return p.copy(), c.copy()


@dataclass(frozen=True)
class BPC:
    """The block predictor-corrector method of block size k with m corrector sweeps.

    A block advances k steps from ``y_{n,0}`` at ``t_{n,0}`` to the points
    ``t_{n,i} = t_{n,0} + i h``, i = 1..k:

    1. Predict ``y_{n,i} = y_{n,0} + h sum_j P_ij f_{n-1,j}`` (no evaluations).
    2. Correct m times: ``y_{n,i} = y_{n,0} + h (C_i0 f_{n,0} + sum_j C_ij f(y_{n,j}))``, the k
       derivatives of a sweep in one round.
    3. Evaluate f at the k corrected points, one round; these are ``f_{n,j}`` for the next
       block's predictor, and ``f_{n+1,0} = f_{n,k}``.

    Start-up: one round of B = 1 gives ``f(t0, y0)``; the first block starts from the Euler
    guess ``y0 + i h f(t0, y0)`` and runs ``start_sweeps = k + 3`` corrector sweeps (a fixed
    number, so the cost does not depend on the data). Each sweep gains one power of h, so the
    first block ends within O(h^(k+5)) of the corrector's fixed point, below its local error.

    Order: the predictor's local error is O(h^(k+1)) and each sweep multiplies the distance to
    the corrector's fixed point by O(h). The fixed point's local error is O(h^(k+2)), and
    O(h^(k+3)) at the block's last point for even k (closed Newton-Cotes symmetry). Only the
    last point's error propagates, so the global order at every grid point is
    ``min(k + m, k + 1)`` for odd k and ``min(k + m, k + 2)`` for even k: 3 for (k, m) = (2, 1),
    4 for (2, >= 2), 5 for (4, 1), 6 for (4, >= 2).

    Cost: exactly ``1 + (start_sweeps + 1) + (m + 1) (blocks - 1)`` rounds, each of k
    evaluations except the first (B = 1). Every block, the last included, ends with its final
    evaluation, so every block after the first costs m + 1 rounds.

    Stability is much weaker than RK4's. For (k, m) = (4, 2) the negative real interval is
    ``h |lambda| <= 0.35`` (RK4: 2.78); on the imaginary axis the amplitude grows by about
    5e-5 per step at ``h omega = 0.2``, 7e-4 at 0.3 and 0.3 at 0.5. For k = 4 keep
    ``h omega_max <~ 0.2``, omega_max the fastest eigenfrequency of the Jacobian [rad/s].

    Attributes:
        k: block size (points per block, evaluated in parallel), >= 1.
        m: corrector sweeps per block, >= 1.
        name: ``"bpc(k=.., m=..)"``.
    """

    k: int = 4
    m: int = 2
    name: str = field(init=False, default="")

    def __post_init__(self) -> None:
        _check_int("k", self.k, 1)
        _check_int("m", self.m, 1)
        object.__setattr__(self, "name", f"bpc(k={self.k}, m={self.m})")

    @property
    def start_sweeps(self) -> int:
        """Corrector sweeps on the first block: ``k + 3``."""
        return self.k + 3

    @property
    def order(self) -> int:
        """The global order of accuracy: ``min(k + m, k + 1 + (k even))``."""
        return min(self.k + self.m, self.k + 1 + (self.k % 2 == 0))

    def integrate(
        self, f: RightHandSide, t0: float, y0: np.ndarray, h: float, n_steps: int
    ) -> Solution:
        """Integrate ``y' = f(t, y)`` in whole blocks (see :class:`Integrator`).

        ``n_steps`` is rounded up to a multiple of k: the last block's points are computed
        anyway, so they are returned rather than dropped.

        Args:
            f: batched right-hand side, called with B = k (and once with B = 1).
            t0: initial time [s].
            y0: initial state, shape (d,).
            h: step [s], > 0.
            n_steps: number of steps, >= 0.

        Returns:
            The solution at ``t0 + i h``, i = 0..k ceil(n_steps / k).

        Raises:
            ValueError: an argument is out of range, or f returns the wrong shape.
        """
        y0 = _check_problem(t0, y0, h, n_steps)
        k = self.k
        fc = _Counted(f)
        blocks = -(-n_steps // k)
        t = t0 + h * np.arange(blocks * k + 1)
        y = np.empty((blocks * k + 1, y0.size))
        y[0] = y0
        if blocks == 0:
            return _solution(t, y, fc)
        p, c = _coefficients(k)
        c0, c1 = c[:, :1], c[:, 1:]
        f0 = fc(t[:1], y[:1])[0]
        f_prev = np.empty((k, y0.size))  # f_{n-1,j}, j = 1..k
        for n in range(blocks):
            ts, yn0 = t[n * k + 1 : n * k + k + 1], y[n * k]
            if n == 0:
                yb = yn0 + h * np.arange(1, k + 1)[:, None] * f0
                sweeps = self.start_sweeps
            else:
                yb = yn0 + h * (p @ f_prev)
                sweeps = self.m
            for _ in range(sweeps):
                yb = yn0 + h * (c0 * f0 + c1 @ fc(ts, yb))
            f_prev = fc(ts, yb)
            f0 = f_prev[-1]
            y[n * k + 1 : n * k + k + 1] = yb
        return _solution(t, y, fc)


def rk4() -> RK4:
    """The classic fixed-step RK4 integrator."""
    return RK4()


def bpc(k: int = 4, m: int = 2) -> BPC:
    """The block predictor-corrector integrator.

    Args:
        k: block size, >= 1.
        m: corrector sweeps per block, >= 1.

    Returns:
        A :class:`BPC` integrator.

    Raises:
        ValueError: k or m is not an integer >= 1.
    """
    return BPC(k=k, m=m)
