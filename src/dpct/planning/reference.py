"""A plain NumPy reference implementation of the DPCT recursion, to check the compiled one.

The same recursion as :mod:`dpct.planning.dp`, written the straightforward way: per column,
NumPy arrays over every (β, γ) edge, with no compiled code and no early exits. It is slow (tens
to hundreds of times the compiled kernels) and exists to be compared with:
``tests/test_dp_reference.py`` checks that the fast solver returns the same edges, the same path
and the same J on every case; ``benchmarks/planning.py`` measures the speed-up against it.
"""

from __future__ import annotations

import numpy as np

from dpct.limits import Limits
from dpct.model.path_dynamics import PathDynamics
from dpct.planning.dp import DPSolution, EdgeTable, Tracking
from dpct.planning.grid import Grid


def _dwell_cost(tracking: Tracking, t):
    x1 = tracking.offset + tracking.speed * t
    return (x1**3 - tracking.offset**3) / (3.0 * tracking.speed) + tracking.speed**2 * t


def _segment_cost(position, speed, half_rdd, dt):
    """∫₀^Δt (x1 − x̃1)² + (x2 − x̃2)² dτ over a segment of constant r̈, in closed form.

    With e1(τ) = A + B τ + C τ² and e2(τ) = B + 2 C τ, where A and B are the position and
    speed errors at the segment's start and C = r̈ / 2 (the part has no acceleration).
    """
    a, b, c, t = position, speed, half_rdd, dt
    # by powers of τ: (a² + b²) τ + (a b + 2 b c) τ² + (b² + 2 a c + 4 c²) τ³ / 3
    # + b c τ⁴ / 2 + c² τ⁵ / 5, in Horner form without a division
    inner = (b * b + 2.0 * a * c + 4.0 * c * c) * (1.0 / 3.0) + t * (0.5 * b * c + 0.2 * c * c * t)
    return t * (a * a + b * b + t * (a * b + 2.0 * b * c + t * inner))


def _within(start, middle, end, lower, upper):
    """Whether the quadratic through (0, start), (½, middle), (1, end) stays in [lower, upper].

    The ends, and a vertex strictly inside (0, 1): a minimum (positive curvature) at or
    above lower, a maximum (negative curvature) at or below upper. The vertex value
    start - slope² / (4 curvature) is compared as 4 curvature (start - bound) >= slope².
    """
    curvature = 2.0 * start - 4.0 * middle + 2.0 * end
    slope = -3.0 * start + 4.0 * middle - end
    inside = np.where(
        curvature > 0.0,
        (-slope > 0.0) & (-slope < 2.0 * curvature),
        (slope > 0.0) & (slope < -2.0 * curvature),
    )
    bound = np.where(curvature > 0.0, lower, upper)
    with np.errstate(invalid="ignore"):  # 0 * inf where the curvature is 0 (not inside)
        vertex = 4.0 * curvature * (start - bound) >= slope**2
    ends = (np.minimum(start, end) >= lower) & (np.maximum(start, end) <= upper)
    return ends & (~inside | vertex)


class ReferenceTable(EdgeTable):
    """:class:`dpct.planning.dp.EdgeTable` with NumPy masks and recursions."""

    def __init__(self, dynamics: PathDynamics, grid: Grid, limits: Limits) -> None:
        self.grid, self.limits = grid, limits
        self.f1 = np.asarray(dynamics.path.dq)[::2]
        x2 = grid.x2
        speed_sum = x2[:, None] + x2[None, :]
        with np.errstate(divide="ignore"):
            self.dt = np.where(speed_sum > 0, 2.0 * grid.dx1 / speed_sum, np.inf)
        self.rdd = (x2[None, :] ** 2 - x2[:, None] ** 2) / (2.0 * grid.dx1)
        self.masks = np.array([self._static_mask(dynamics, a) for a in range(grid.n1)])
        reached = np.arange(len(x2)) == 0  # only nodes that a path from rest reaches have edges
        for mask in self.masks:
            mask[~reached] = False
            reached = mask.any(axis=0)

    def _static_mask(self, dynamics: PathDynamics, alpha: int) -> np.ndarray:
        limits, grid = self.limits, self.grid
        start, middle, end = 2 * alpha, 2 * alpha + 1, 2 * alpha + 2
        x2sq = grid.x2**2
        sq_start = x2sq[:, None]
        sq_end = x2sq[None, :]
        sq_middle = 0.5 * (sq_start + sq_end)
        mask = np.isfinite(self.dt).copy()
        rdd = self.rdd
        a, b, c, f1 = dynamics.a, dynamics.b, dynamics.c, dynamics.path.dq
        lo_u, hi_u = limits.bounds("torque")
        lo_v, hi_v = limits.bounds("velocity")
        lo_a, hi_a = limits.bounds("acceleration")
        with np.errstate(invalid="ignore"):
            for i in range(limits.n):
                if np.isfinite(lo_u[i]) or np.isfinite(hi_u[i]):
                    mask &= _within(
                        a[start, i] * rdd + b[start, i] * sq_start + c[start, i],
                        a[middle, i] * rdd + b[middle, i] * sq_middle + c[middle, i],
                        a[end, i] * rdd + b[end, i] * sq_end + c[end, i],
                        lo_u[i],
                        hi_u[i],
                    )
                if np.isfinite(lo_v[i]) or np.isfinite(hi_v[i]):
                    mask &= _within(
                        np.broadcast_to(f1[start, i] * np.sqrt(sq_start), mask.shape),
                        f1[middle, i] * np.sqrt(sq_middle),
                        np.broadcast_to(f1[end, i] * np.sqrt(sq_end), mask.shape),
                        lo_v[i],
                        hi_v[i],
                    )
            if limits.has("acceleration"):
                acc = self.acceleration(alpha)
                mask &= np.all((acc >= lo_a[:, None, None]) & (acc <= hi_a[:, None, None]), axis=0)
        return mask

    # ------------------------------------------------------------------ recursion

    def solve(
        self,
        tracking: Tracking | None,
        weight: float = 0.0,
        jerk_method: str = "pointer",
        ride: int = 0,
    ) -> DPSolution | None:
        """:meth:`dpct.planning.dp.EdgeTable.solve`, in NumPy; ``ride`` 0 only.

        The reference does not ride: the compiled table's rides are checked against its
        masks in ``tests/test_dp.py``.
        """
        if ride:
            raise ValueError("the reference recursion does not ride")
        if not self.limits.has("jerk"):
            return self._solve(tracking, weight, jerk=None)
        if jerk_method == "exact":
            return self._solve_exact(tracking, weight)
        return self._solve(tracking, weight, jerk="pointer")

    def _edge_cost(self, alpha, rows, tail_times, tracking, weight):
        """Edge costs and start times of the edges out of column α from ``rows``.

        Args:
            alpha: the column.
            rows: the start rows β, shape (B,).
            tail_times: the time of each end node's optimal tail, (R,) or (B, R) [s].
            tracking: the part, or None for the traverse (cost Δt).
            weight: λ [1/s].

        Returns:
            ``(cost (B, R), start time (B, R) [s])``.
        """
        dt = self.dt[rows]
        start = tail_times - dt
        if tracking is None:
            return dt, start
        with np.errstate(invalid="ignore", over="ignore"):
            position = self.grid.x1[alpha] - (tracking.offset + tracking.speed * start)
            speed = self.grid.x2[rows][:, None] - tracking.speed
            if tracking.cost == "paper":  # eq. (30): the integrand at the start, times Δt
                error = dt * (position**2 + speed**2)
            else:
                error = _segment_cost(position, speed, 0.5 * self.rdd[rows], dt)
            cost = error + weight * dt
            if alpha == 0:
                cost = np.where(start >= 0.0, cost + _dwell_cost(tracking, start), np.inf)
        return cost, start

    def _final(self, tracking):
        size = len(self.grid.x2)
        cost, times = np.full(size, np.inf), np.full(size, np.nan)
        cost[self.grid.final_row] = 0.0
        times[self.grid.final_row] = tracking.window if tracking is not None else 0.0
        return cost, times

    def _jerk_ok(self, jerk):
        lo, hi = self.limits.bounds("jerk")
        with np.errstate(invalid="ignore"):
            return np.all((jerk >= lo[:, None, None]) & (jerk <= hi[:, None, None]), axis=0)

    def _solve(self, tracking, weight, jerk):
        n1, size = self.grid.n1, len(self.grid.x2)
        cost, times = self._final(tracking)
        pointers = np.zeros((n1, size), dtype=np.int64)
        next_acc: np.ndarray | None = None
        next_dt = np.full(size, np.inf)
        for alpha in range(n1 - 1, -1, -1):
            rows = np.arange(size) if alpha > 0 else np.array([0])
            edge_cost, start = self._edge_cost(alpha, rows, times[None, :], tracking, weight)
            feasible = self.masks[alpha][rows] & np.isfinite(cost)[None, :]
            if jerk is not None:
                acc = self.acceleration(alpha)[:, rows]
                if next_acc is not None:
                    spacing = 0.5 * (self.dt[rows] + next_dt[None, :])
                    feasible &= self._jerk_ok((next_acc[:, None, :] - acc) / spacing[None])
                if alpha == 0:  # from rest with zero acceleration
                    feasible &= self._jerk_ok(acc / self.dt[rows][None])
            total = np.where(feasible, edge_cost + cost[None, :], np.inf)
            best = np.argmin(total, axis=1)
            pick = (np.arange(len(rows)), best)
            pointers[alpha, rows] = best
            cost = np.full(size, np.inf)
            cost[rows] = total[pick]
            new_times = np.full(size, np.nan)
            new_times[rows] = start[pick]
            times = new_times
            if jerk is not None:
                next_acc = np.zeros((self.limits.n, size))
                next_acc[:, rows] = acc[(slice(None), *pick)]
                next_dt = np.full(size, np.inf)
                next_dt[rows] = self.dt[rows][pick]
        if not np.isfinite(cost[0]):
            return None
        path = np.zeros(n1 + 1, dtype=np.int64)
        for alpha in range(n1):
            path[alpha + 1] = pointers[alpha, path[alpha]]
        return self._solution(path, cost[0], weight, "none" if jerk is None else jerk, tracking)

    def _solve_exact(self, tracking, weight):
        n1, size = self.grid.n1, len(self.grid.x2)
        final_cost, final_times = self._final(tracking)
        # State (β_prev, β) at column α: cost[β_prev, β], times[β_prev, β].
        cost = np.broadcast_to(final_cost, (size, size)).copy()
        times = np.broadcast_to(final_times, (size, size)).copy()
        pointers = np.zeros((n1, size, size), dtype=np.int32)
        rows = np.arange(size)
        for alpha in range(n1 - 1, 0, -1):
            acc = self.acceleration(alpha)  # (n, β, γ)
            prev_acc = self.acceleration(alpha - 1)  # (n, β_prev, β)
            # Edge β → γ with the tail state (β, γ) at α + 1.
            dt = self.dt
            edge_cost, start = self._edge_cost(alpha, rows, times, tracking, weight)
            tail = np.where(self.masks[alpha] & np.isfinite(cost), edge_cost + cost, np.inf)
            new_cost = np.full((size, size), np.inf)
            new_times = np.full((size, size), np.nan)
            for beta_prev in range(size):
                spacing = 0.5 * (dt[beta_prev][:, None] + dt)  # (β, γ)
                jerk = (acc - prev_acc[:, beta_prev, :, None]) / spacing[None]
                candidate = np.where(self._jerk_ok(jerk), tail, np.inf)
                best = np.argmin(candidate, axis=1)
                pointers[alpha, beta_prev] = best
                new_cost[beta_prev] = candidate[rows, best]
                new_times[beta_prev] = start[rows, best]
            cost, times = new_cost, new_times
        # Root: from rest (β = 0), with the previous row a virtual rest.
        edge_cost, start = self._edge_cost(0, np.array([0]), times[:1], tracking, weight)
        acc0 = self.acceleration(0)[:, :1]
        feasible = self.masks[0][:1] & np.isfinite(cost[0])[None, :]
        feasible &= self._jerk_ok(acc0 / self.dt[:1][None])
        total = np.where(feasible, edge_cost + cost[0][None, :], np.inf)[0]
        first = int(np.argmin(total))
        if not np.isfinite(total[first]):
            return None
        path = np.zeros(n1 + 1, dtype=np.int64)
        path[1] = first
        for alpha in range(1, n1):
            path[alpha + 1] = pointers[alpha, path[alpha - 1], path[alpha]]
        return self._solution(path, total[first], weight, "exact", tracking)
