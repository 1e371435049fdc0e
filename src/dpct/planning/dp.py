"""The DPCT recursion on the phase-plane grid (paper 1, Section IV-B, Steps 1–13).

Segments. The edge (α, β) → (α+1, γ) has constant r̈ (docs/design.md §2.2):
Δt = 2 Δx1 / (x2_β + x2_γ) and r̈ = (x2_γ − x2_β) / Δt = (x2_γ² − x2_β²) / (2 Δx1).

Static limits, fixed per edge and computed once (:class:`EdgeTable`):

- torque (5) from the full vector equation (14), at both ends and at the middle of the
  segment, with the extremum of the quadratic through the three values, so that the limit
  holds over the whole segment and not only at its start (docs/design.md §2.3);
- joint velocity (6) at the same three points, q̇ = f'(r) ṙ(r);
- joint acceleration in the discrete form (24), q̈(k) = (q̇(k+1) − q̇(k)) / Δt_k, on node
  velocities q̇(k) = f'(x1(k)) x2(k), for ``check = "nodes"``; for ``check = "samples"``,
  continuously, q̈ = f' r̈ + f'' ṙ², which has the torque's form a r̈ + b ṙ² + c with a = f',
  b = f'', c = 0 and is checked the same way, over the whole segment.

Jerk (25) couples two consecutive segments. With segments of unequal length the second
difference of q̇ is divided by the time between the two accelerations' midpoints:
q⁽³⁾(k) = (q̈(k+1) − q̈(k)) / ((Δt_k + Δt_{k+1}) / 2), which is (25) when Δt is uniform. The
motion starts from rest with zero acceleration, so the first segment also obeys
|q̈(0) / Δt_0| ≤ J. Two recursions (docs/design.md §2.4):

- ``"pointer"``: the paper's Step 9b. q̇(k+2) comes from the successor's optimal pointer, which
  is fixed before any predecessor is known. O(N1 N2²).
- ``"exact"``: the state carries the previous row, (α, β_prev, β), so every pair of
  consecutive segments is checked. O(N1 N2³).

Cost and time. Each node keeps the time of its optimal tail, counted backward from the final
node (Step 9a), and the part state at that time (eqs. 17–18). The edge cost is the integral of
(19), (x1 − x̃1)² + (x2 − x̃2)², over the segment's own constant-r̈ motion, in closed form,
plus λ Δt, the Lagrange weight on time of docs/design.md §2.5. The paper's (30) takes the
integrand at the segment's start only; the exact integral makes the recursion's optimum the true
cost of the motion it plans. At the root the cost of dwelling at rest until the motion starts is
added in closed form, and only roots that start at or after t0 are kept. For the time-optimal
traverse the edge cost is Δt alone.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from dpct.kernel_cache import kernel
from dpct.limit_kinds import KINDS
from dpct.limits import Limits
from dpct.model.path_dynamics import PathDynamics
from dpct.planning.grid import Grid


@dataclass(frozen=True)
class Tracking:
    """The part to track, in path coordinates.

    Attributes:
        offset: x̃1(t0), the part's path coordinate at t0.
        speed: x̃2, its path speed [1/s].
        window: tf - t0 [s].
        cost: the edge cost: ``"integral"``, (19) integrated over the segment in closed
            form, or ``"paper"``, eq. (30) as written, the integrand at the segment's start
            times Δt. The dwell before the motion costs its integral either way.
    """

    offset: float
    speed: float
    window: float
    cost: str = "integral"

    def __post_init__(self) -> None:
        if self.cost not in ("integral", "paper"):
            raise ValueError(f"Tracking.cost must be 'integral' or 'paper', got {self.cost!r}")

    @property
    def part(self) -> np.ndarray:
        """The kernels' view: (x̃1(t0), x̃2 [1/s], tf − t0 [s], 1 for the paper's cost)."""
        return np.array([self.offset, self.speed, self.window, float(self.cost == "paper")])

    def delayed(self, delay: float) -> Tracking:
        """The same part, with the clock started ``delay`` [s] later: a shorter window."""
        return Tracking(
            self.offset + self.speed * delay, self.speed, self.window - delay, self.cost
        )

    def dwell_cost(self, t):
        """Cost ∫₀ᵗ x̃1(s)² + x̃2² ds of resting at x = (0, 0) until t [s]."""
        return dwell_cost(self.offset, self.speed, t)


@dataclass(frozen=True, eq=False)
class DPSolution:
    """One solve of the recursion.

    Attributes:
        rows: the row β of the path at each column, shape (N1 + 1,).
        times: node times, from t0 for tracking (so times[0] is the dwell) and from the start
            for the traverse, shape (N1 + 1,) [s].
        cost: the recursion's own cost J*(0, 0), including the λ term and the dwell.
        weight: the Lagrange weight λ on time that was used.
        jerk_method: ``"pointer"``, ``"exact"`` or ``"none"`` (no jerk limit).
    """

    rows: np.ndarray
    times: np.ndarray
    cost: float
    weight: float
    jerk_method: str


@dataclass(frozen=True, eq=False)
class Tails:
    """The optimal tails of a tracking recursion from the nodes of the later columns.

    Only the columns from the table's ``start`` on have tails.

    Attributes:
        table: the edge table.
        cost: the cost to go from each node, with the λ term, shape (N1 + 1, R); inf where
            no path reaches the final node.
        times: each node's time from t0 on its tail, shape (N1 + 1, R) [s].
        acceleration: (24) of each node's first edge, by joint, shape (N1 + 1, n, R)
            [rad/s²].
        duration: each node's first edge's duration, shape (N1 + 1, R) [s].
        pointers: the recursion's pointers, shape (N1, R).
        weight: the λ that was used [1/s].
    """

    table: EdgeTable
    cost: np.ndarray
    times: np.ndarray
    acceleration: np.ndarray
    duration: np.ndarray
    pointers: np.ndarray
    weight: float

    def rows(self, column: int, row: int) -> np.ndarray:
        """The rows of the tail from node (column, row) to the end, (N1 + 1 − column,)."""
        n1 = self.table.grid.n1
        path = np.zeros(n1 + 1 - column, dtype=np.int64)
        path[0] = row
        for k, alpha in enumerate(range(column, n1)):
            path[k + 1] = self.pointers[alpha, path[k]]
        return path


# The kernels' arguments, grouped as they travel together (numba types a named tuple by
# field). N1 columns, R rows, n joints; n' torque-like rows, n or 2 n (:class:`EdgeTable`).


class _Edges(NamedTuple):
    """A table's edges and grid as the recursions take them (:meth:`EdgeTable._edges`)."""

    masks: np.ndarray  # (N1, R, R) bool, the static feasibility of (α, β) → (α+1, γ)
    spans: np.ndarray  # (N1, R, 2) int64, each node's end rows [first, stop) with edges
    dt: np.ndarray  # (R, R), the duration of an edge from row β to row γ [s]
    rdd: np.ndarray  # (R, R), its r̈ [1/s²]
    x1: np.ndarray  # (N1 + 1,), the columns' path positions [-]
    x2: np.ndarray  # (R,), the rows' path speeds [1/s]
    final_row: int  # the row of the final node (N1, final_row)
    f1: np.ndarray  # (N1 + 1, n), f' at the columns [rad]
    jerk_bounds: np.ndarray  # (2, n), the jerk minima and maxima [rad/s³]


class _Checks(NamedTuple):
    """The static checks' coefficients, for edges off the grid's rows (:attr:`EdgeTable.checks`).

    Sampled at r = j / (2 N1), j = 0..2 N1: the columns and the segment middles.
    """

    a: np.ndarray  # (2 N1 + 1, n'), the torque-like rows' r̈ term [N·m s², or rad]
    b: np.ndarray  # (2 N1 + 1, n'), their ṙ² term [N·m s², or rad]
    c: np.ndarray  # (2 N1 + 1, n'), their constant term [N·m, or rad/s²]
    f1: np.ndarray  # (2 N1 + 1, n'), f' [rad], 0 on the acceleration's rows
    bounds: np.ndarray  # (6, n'), torque-like, velocity [rad/s] and (24) [rad/s²] min and max


class _Labels(NamedTuple):
    """A recursion's labels: one per node, of every column or of one column.

    Each node's cost (to go, or to come), time, and its edge's (24) and duration: the
    optimal edge out of it for a backward recursion, the last edge into it for a forward one.
    """

    cost: np.ndarray  # (N1 + 1, R) or (R,), with the λ term; inf where no path is
    times: np.ndarray  # (N1 + 1, R) or (R,), from t0 [s]
    acc: np.ndarray  # (N1 + 1, n, R) or (n, R), (24) by joint [rad/s²]
    dt: np.ndarray  # (N1 + 1, R) or (R,), the edge's duration [s]


class _MaskWork(NamedTuple):
    """Scratch of :func:`_static_masks_into`."""

    ok: np.ndarray  # (R,) bool, the check of one node's edges, by end row
    speed_middle: np.ndarray  # (R,), the path speed at each of those edges' middle [1/s]
    reached: np.ndarray  # (N1 + 1, R) bool, the nodes a path from the start reaches, False


class _PointerWork(NamedTuple):
    """Scratch of :func:`_pointer_into`: the successors' edges, then a column's new labels."""

    next_acc: np.ndarray  # (n, R) of zeros, the successors' optimal edges' (24) [rad/s²]
    next_dt: np.ndarray  # (R,) of inf, their durations [s]
    new_acc: np.ndarray  # (n, R) of zeros, the column's labels' (24) [rad/s²]
    new_cost: np.ndarray  # (R,), the column's labels' cost to go
    new_times: np.ndarray  # (R,), their times [s]
    new_dt: np.ndarray  # (R,), their optimal edges' durations [s]
    totals: np.ndarray  # (R,), one node's edges' totals


@kernel
def segment_cost(position, speed, half_rdd, dt):
    """∫₀^Δt (x1 − x̃1)² + (x2 − x̃2)² dτ over a segment of constant r̈, in closed form.

    With e1(τ) = A + B τ + C τ² and e2(τ) = B + 2 C τ, where A and B are the position and
    speed errors at the segment's start and C = r̈ / 2 (the part has no acceleration).
    Compiled; it takes scalars or arrays of one shape.
    """
    a, b, c, t = position, speed, half_rdd, dt
    # by powers of τ: (a² + b²) τ + (a b + 2 b c) τ² + (b² + 2 a c + 4 c²) τ³ / 3
    # + b c τ⁴ / 2 + c² τ⁵ / 5, in Horner form without a division
    inner = (b * b + 2.0 * a * c + 4.0 * c * c) * (1.0 / 3.0) + t * (0.5 * b * c + 0.2 * c * c * t)
    return t * (a * a + b * b + t * (a * b + 2.0 * b * c + t * inner))


@kernel
def dwell_cost(offset, speed, t):
    """Cost of resting at x = (0, 0) from t0 until t [s]; see :meth:`Tracking.dwell_cost`."""
    x1 = offset + speed * t
    return (x1**3 - offset**3) / (3.0 * speed) + speed**2 * t


@kernel
def edge_cost(x1, x2_from, half_rdd, duration, start, tracking, part, weight):
    """Cost of one edge that starts at time ``start``: (19) + λ Δt, or Δt for the traverse.

    (19) is integrated over the segment, or with ``part[3] = 1`` taken at its start times Δt
    (the paper's (30)); ``part`` is :attr:`Tracking.part`.
    """
    if not tracking:
        return duration
    position, speed = x1 - (part[0] + part[1] * start), x2_from - part[1]
    if part[3] != 0.0:
        return duration * (position * position + speed * speed + weight)
    return segment_cost(position, speed, half_rdd, duration) + weight * duration


@kernel(inline="always")
def joint_acceleration(f1, x2, dt, alpha, beta, gamma, i):
    """Joint i's acceleration (24) on edge (α, β) → (α+1, γ) [rad/s²].

    From the node velocities f'(x1) x2, with ``f1`` f' at the columns, (N1 + 1, n).
    """
    return (f1[alpha + 1, i] * x2[gamma] - f1[alpha, i] * x2[beta]) / dt[beta, gamma]


@kernel(inline="always")
def _within(start, middle, end, lower, upper):
    """Whether the quadratic through (0, start), (½, middle), (1, end) keeps within bounds.

    It must stay in [lower, upper] over [0, 1]. Besides the ends, only a vertex strictly
    inside (0, 1) counts: a minimum, at or above lower, where the curvature is positive, and
    a maximum, at or below upper, where it is negative. Both tests are written without a
    division, as 4 curvature (start - bound) >= slope², and without a branch, so that the
    edge table's loop over end rows, which inlines this, compiles to vector instructions.
    """
    curvature = 2.0 * start - 4.0 * middle + 2.0 * end
    slope = -3.0 * start + 4.0 * middle - end  # the vertex is at s = -slope / (2 curvature)
    inside = ((curvature > 0.0) & (-slope > 0.0) & (-slope < 2.0 * curvature)) | (
        (curvature < 0.0) & (slope > 0.0) & (slope < -2.0 * curvature)
    )
    bound = lower if curvature > 0.0 else upper
    vertex = 4.0 * curvature * (start - bound) >= slope * slope
    ends = (start >= lower) & (start <= upper) & (end >= lower) & (end <= upper)
    return ends & ((not inside) | vertex)


@kernel
def _keep(low, high, slope, value, lower, upper):
    """Narrow [low, high] of r̈ to where lower <= slope r̈ + value <= upper."""
    if slope > 0.0:
        return max(low, (lower - value) / slope), min(high, (upper - value) / slope)
    if slope < 0.0:
        return max(low, (upper - value) / slope), min(high, (lower - value) / slope)
    return low, high  # the full check decides


@kernel
def _quadratic_hull(p, q, r, lower, upper):
    """Hull [v_low, v_high] of {v >= 0 : lower <= p v² + q v + r <= upper}; empty if low > high.

    With p > 0 the upper bound keeps the interval between two roots and the lower bound
    removes the one between two others, which leaves at most two pieces; the hull spans them.
    p < 0 is the mirror image, and p = 0 is left to the full check.
    """
    if p < 0.0:
        p, q, r, lower, upper = -p, -q, -r, -upper, -lower
    if p == 0.0:
        return 0.0, np.inf
    low, high = 0.0, np.inf
    if np.isfinite(upper):
        disc = q * q - 4.0 * p * (r - upper)
        if disc < 0.0:
            return 1.0, 0.0
        root = np.sqrt(disc)
        low, high = max(low, (-q - root) / (2.0 * p)), (-q + root) / (2.0 * p)
        if low > high:
            return 1.0, 0.0
    if np.isfinite(lower):
        disc = q * q - 4.0 * p * (r - lower)
        if disc > 0.0:  # below lower strictly between the roots w1 < w2
            root = np.sqrt(disc)
            w1, w2 = (-q - root) / (2.0 * p), (-q + root) / (2.0 * p)
            left = low <= min(high, w1)  # the piece [low, min(high, w1)]
            right = max(low, w2) <= high  # the piece [max(low, w2), high]
            if not (left or right):
                return 1.0, 0.0
            low = low if left else max(low, w2)
            high = high if right else min(high, w1)
    return low, high


@kernel(inline="always")
def _search_from(table, row, value, hint, right):
    """``np.searchsorted(table[row], value, side)`` of an increasing row, walking from a hint.

    The band's ends move by about a row from one node to the next, so walking from the
    previous node's answer takes a step or two where a bisection takes log2 R mispredicted
    ones. The row is indexed in place: a row view would cost reference counting per node.
    """
    size = table.shape[1]
    i = min(max(hint, 0), size)
    if right:
        while i > 0 and table[row, i - 1] > value:
            i -= 1
        while i < size and table[row, i] <= value:
            i += 1
    else:
        while i > 0 and table[row, i - 1] >= value:
            i -= 1
        while i < size and table[row, i] < value:
            i += 1
    return i


def _static_masks(x2, dt, rdd, checks, limited, start, start_rows):
    """Static feasibility of every edge: ``(masks, spans)``, see :func:`_static_masks_into`.

    The arrays are made here, in Python, so that the compiled kernel needs none of numba's
    allocators (seconds of a cold compile).
    """
    n1, size = (checks.a.shape[0] - 1) // 2, x2.shape[0]
    masks = np.zeros((n1, size, size), dtype=np.bool_)
    spans = np.zeros((n1, size, 2), dtype=np.int64)
    work = _MaskWork(
        np.empty(size, dtype=np.bool_), np.empty(size), np.zeros((n1 + 1, size), dtype=np.bool_)
    )
    _static_masks_into(x2, dt, rdd, checks, limited, start, start_rows, masks, spans, work)
    return masks, spans


@kernel(error_model="numpy")
def _static_masks_into(  # noqa: C901 - a numba kernel: its loops run per edge or node, where a call out costs
    x2, dt, rdd, checks, limited, start, start_rows, masks, spans, work
):  # pragma: no cover
    """Static feasibility of every edge (α, β) → (α+1, γ): masks (N1, R, R), and spans.

    ``x2`` (R,) [1/s], ``dt`` and ``rdd`` (R, R) as in :class:`_Edges`; ``checks`` a
    :class:`_Checks`. ``spans`` (N1, R, 2) holds, for each node, the rows
    [first, stop) from its first to its last feasible edge, so that the recursions visit only
    those. Only the nodes that a path from rest at (0, 0) reaches have edges, or, with
    ``start`` > 0, those that a path from the rows ``start_rows`` (R,) of column ``start``
    reaches (a re-plan from a moving state); and only the rows that ``band`` keeps are
    checked.

    Into ``masks`` and ``spans``, zeroed by the caller, which also passes ``limited`` (3, n'),
    which of each joint's torque, velocity and acceleration bounds are finite, and the
    scratch ``work``, a :class:`_MaskWork`.

    Under torque limits alone the feasible end rows of a node are one interval: the torque
    at the segment's start, middle and end is affine in r̈, so the extrema of the quadratic
    through them are convex and concave in r̈, and r̈ grows with the end row. Then only the
    band's ends are checked, inwards to the first and last feasible rows, and the rows between
    them are feasible. The velocity check (through a square root) and (24) (a quadratic in
    the end speed) have no such property, so with them every row of the band is checked.
    """
    a, b, c, f1, bounds = checks
    ok, speed_middle, reached = work
    n1 = (a.shape[0] - 1) // 2
    size, n = x2.shape[0], a.shape[1]
    interval = not (limited[1].any() or limited[2].any())
    dx1 = 1.0 / n1
    # ok: the check of one node's edges, by end row; speed_middle: the path speed at the
    # middle of each of those edges
    speed_limited = limited[1].any()

    def check(alpha, beta, first, stop):
        """The full static check of the edges (α, β) → (α+1, γ), γ in [first, stop), into ok.

        Torque, velocity and (24). Each limit is one pass over the end rows without a branch,
        which compiles to vector instructions. The end rows are unsigned: numba wraps a
        negative signed index around, and that test in the loop blocks the vectorisation.
        """
        s, m, e = 2 * alpha, 2 * alpha + 1, 2 * alpha + 2
        sq_start = x2[beta] * x2[beta]
        rows = range(np.uint64(first), np.uint64(stop))
        for g in rows:
            ok[g] = np.isfinite(dt[beta, g])
        if speed_limited:
            for g in rows:
                speed_middle[g] = np.sqrt(0.5 * (sq_start + x2[g] * x2[g]))
        for i in range(n):
            if limited[0, i]:
                for g in rows:
                    acc = rdd[beta, g]
                    sq_end = x2[g] * x2[g]
                    sq_middle = 0.5 * (sq_start + sq_end)
                    ok[g] &= _within(
                        a[s, i] * acc + b[s, i] * sq_start + c[s, i],
                        a[m, i] * acc + b[m, i] * sq_middle + c[m, i],
                        a[e, i] * acc + b[e, i] * sq_end + c[e, i],
                        bounds[0, i],
                        bounds[1, i],
                    )
            if limited[1, i]:
                for g in rows:
                    ok[g] &= _within(
                        f1[s, i] * x2[beta],
                        f1[m, i] * speed_middle[g],
                        f1[e, i] * x2[g],
                        bounds[2, i],
                        bounds[3, i],
                    )
            if limited[2, i]:
                for g in rows:
                    accel = (f1[e, i] * x2[g] - f1[s, i] * x2[beta]) / dt[beta, g]
                    ok[g] &= (accel >= bounds[4, i]) & (accel <= bounds[5, i])

    def band(alpha, beta, hint_first, hint_stop):
        """End rows [first, stop) outside which an edge out of (α, β) breaks a limit at a point.

        With r̈ the segment's acceleration, x2² at its middle and end is x2_β² + Δx1 r̈ and
        x2_β² + 2 Δx1 r̈, so the torque (14) at the start, middle and end is affine in r̈,
        and so is the square of the speed that the velocity limits bound there. The
        acceleration (24) is a quadratic in the end speed. Each limit at each point keeps one
        interval of r̈ (for (24), one that holds the feasible set), and r̈ grows with the end
        row. The rows are widened by one each way against round-off; the full check still
        runs on every row inside them. The hints are the previous node's (first, stop), where
        the row search starts. A closure, like ``check``: a function taking these arrays
        would pay reference counting on every call.
        """
        s, m, e = 2 * alpha, 2 * alpha + 1, 2 * alpha + 2
        sq = x2[beta] * x2[beta]
        low, high = -np.inf, np.inf
        for i in range(n):
            if limited[0, i]:
                for point, k in ((s, 0.0), (m, 1.0), (e, 2.0)):
                    slope = a[point, i] + k * dx1 * b[point, i]
                    value = b[point, i] * sq + c[point, i]
                    low, high = _keep(low, high, slope, value, bounds[0, i], bounds[1, i])
            if limited[1, i]:
                for point, k in ((m, 1.0), (e, 2.0)):
                    # f1 v within the bounds, for the speed v >= 0 there: an interval of v²
                    slope = f1[point, i]
                    if slope == 0.0:
                        continue
                    v_low, v_high = bounds[2, i] / slope, bounds[3, i] / slope
                    if slope < 0.0:
                        v_low, v_high = v_high, v_low
                    if v_high < 0.0:
                        return 0, 0
                    low = max(low, (max(v_low, 0.0) ** 2 - sq) / (k * dx1))
                    high = min(high, (v_high**2 - sq) / (k * dx1))
            if limited[2, i]:
                # (24) with Δt = 2 Δx1 / (x2_β + v) is a quadratic in the end speed v
                scale = 0.5 / dx1
                v_low, v_high = _quadratic_hull(
                    f1[e, i] * scale,
                    (f1[e, i] - f1[s, i]) * x2[beta] * scale,
                    -f1[s, i] * sq * scale,
                    bounds[4, i],
                    bounds[5, i],
                )
                if v_low > v_high:
                    return 0, 0
                low = max(low, (v_low**2 - sq) / (2.0 * dx1))
                high = min(high, (v_high**2 - sq) / (2.0 * dx1))
        if low > high:
            return 0, 0
        first = (
            max(_search_from(rdd, beta, low, hint_first + 1, False) - 1, 0)
            if np.isfinite(low)
            else 0
        )
        stop = (
            min(_search_from(rdd, beta, high, hint_stop - 1, True) + 1, size)
            if np.isfinite(high)
            else size
        )
        return first, stop

    if start == 0:
        reached[0, 0] = True  # the motion starts at rest
    else:
        for beta in range(size):  # a moving start joins this column at these rows
            reached[start, beta] = start_rows[beta]
    for alpha in range(start, n1):
        first, stop = 0, size
        for beta in range(size):
            if not reached[alpha, beta]:
                continue  # no path from rest passes here
            first, stop = band(alpha, beta, first, stop)
            if not interval:
                # whole vectors of four rows: the check is exact on any row, and a short
                # remainder would run scalar
                first = max(0, min(first, stop - 4))
                stop = min(size, first + (stop - first + 3) // 4 * 4)
            # One call site of ``check``: numba inlines a closure at each call, and each
            # copy costs seconds of a cold compile. With ``interval``, phase 0 walks up from
            # ``first`` to the lowest feasible row, phase 1 down from ``stop - 1`` to the
            # highest; otherwise phase 2 checks the whole band at once.
            lowest, highest = first, stop - 1
            phase = 0 if interval else 2
            while phase == 2 or (phase == 0 and lowest < stop) or (phase == 1 and highest > lowest):
                row = lowest if phase == 0 else highest
                low, high = (first, stop) if phase == 2 else (row, row + 1)
                check(alpha, beta, low, high)
                if phase == 2:
                    break
                if ok[row]:
                    phase += 1
                    if phase == 2:
                        break
                elif phase == 0:
                    lowest += 1
                else:
                    highest -= 1
            if interval:
                if lowest >= stop:
                    lowest, highest = size, -1
                for gamma in range(lowest, highest + 1):
                    masks[alpha, beta, gamma] = np.isfinite(dt[beta, gamma])
            else:
                for gamma in range(np.uint64(first), np.uint64(stop)):
                    masks[alpha, beta, gamma] = ok[gamma]
                lowest = first
                while lowest < stop and not ok[lowest]:
                    lowest += 1
                highest = stop - 1
                while highest >= lowest and not ok[highest]:
                    highest -= 1
                if lowest >= stop:
                    lowest, highest = size, -1
            if highest >= 0:
                spans[alpha, beta, 0], spans[alpha, beta, 1] = lowest, highest + 1
                for gamma in range(np.uint64(lowest), np.uint64(highest + 1)):
                    reached[alpha + 1, gamma] |= masks[alpha, beta, gamma]


def _pointer_recursion(edges, use_jerk, tracking, part, weight, last, ride):
    """Backward recursion with one label per node (Steps 1–12): see :func:`_pointer_into`.

    The arrays are made here, in Python, so that the compiled kernel needs none of numba's
    allocators (seconds of a cold compile).

    Returns:
        ``(labels, pointers)``: the :class:`_Labels` and pointers of :func:`_pointer_into`.
    """
    n1, size, n = edges.masks.shape[0], edges.x2.shape[0], edges.f1.shape[1]
    labels = _Labels(
        np.full((n1 + 1, size), np.inf),
        np.zeros((n1 + 1, size)),
        np.zeros((n1 + 1, n, size)),
        np.full((n1 + 1, size), np.inf),
    )
    pointers = np.zeros((n1, size), dtype=np.int64)
    next_acc, next_dt, new_acc = np.zeros((n, size)), np.full(size, np.inf), np.zeros((n, size))
    new_cost, new_times, new_dt, totals = (np.empty(size) for _ in range(4))
    work = _PointerWork(next_acc, next_dt, new_acc, new_cost, new_times, new_dt, totals)
    _pointer_into(edges, use_jerk, tracking, part, weight, last, ride, labels, pointers, work)
    return labels, pointers


@kernel(error_model="numpy")
def _pointer_into(  # noqa: C901 - a numba kernel: its loops run per edge or node, where a call out costs
    edges, use_jerk, tracking, part, weight, last, ride, labels, pointers, work
):  # pragma: no cover - compiled
    """Backward recursion with one label per node (Steps 1–12); the pointer jerk variant.

    On the :class:`_Edges` ``edges``. The nodes of the last ``ride`` columns off the final
    row are dropped (as :meth:`EdgeTable.riding` does with masks).

    ``part`` is (x̃1(t0), x̃2, tf − t0). The recursion runs back to column ``last``: 0 for a
    plan from rest, where only the root (0, 0) counts. Into ``labels``, a :class:`_Labels`
    of every column that comes filled with inf, 0, 0 and inf: for every node of the columns
    from ``last`` on, the cost to go, the node's time, and the (24) accelerations and
    duration of its optimal edge; and the pointers (N1, R), filled with 0. The scratch
    ``work``, a :class:`_PointerWork`, holds the successors' edges, the column's labels and
    a node's edges.

    For each node, one pass prices every edge and one pass per joint drops the edges whose
    jerk with the successor's optimal edge breaks the limit (the paper's Step 9b); numba
    vectorises both, over unsigned rows (the wrap-around of a negative index would block
    it). The node's label is then the first smallest total.
    """
    masks, spans, dt, rdd, x1, x2, final_row, f1, jerk_bounds = edges
    all_cost, all_times, all_acc, all_dt = labels
    next_acc, next_dt, new_acc, new_cost, new_times, new_dt, totals = work
    n1, size = masks.shape[0], x2.shape[0]
    n = f1.shape[1]
    offset, speed, window = part[0], part[1], part[2]
    inf = np.inf
    # the labels of the column after the current one: its cost to go and times
    cost, times = all_cost[n1], all_times[n1]
    cost[final_row] = 0.0
    times[final_row] = window if tracking else 0.0
    # Rows are copied by loops throughout: an array assigned into a slice compiles numba's
    # shape-mismatch message, string formatting that costs seconds of a cold compile.

    for alpha in range(n1 - 1, last - 1, -1):
        rows = size if alpha > 0 else 1
        has_next = alpha < n1 - 1
        root = tracking and alpha == 0  # the dwell before the motion counts, and t0 bounds it
        new_cost[:] = inf
        for beta in range(rows):
            first, stop = spans[alpha, beta, 0], spans[alpha, beta, 1]
            ends = range(np.uint64(first), np.uint64(stop))
            for g in ends:
                duration = dt[beta, g]
                start = times[g] - duration
                edge = edge_cost(
                    x1[alpha], x2[beta], 0.5 * rdd[beta, g], duration, start, tracking, part, weight
                )
                if root:
                    edge += dwell_cost(offset, speed, start)
                usable = masks[alpha, beta, g] & (cost[g] != inf) & ((not root) | (start >= 0.0))
                totals[g] = edge + cost[g] if usable else inf
            for i in range(n if use_jerk else 0):  # drop the edges that break the jerk limit
                low, high = jerk_bounds[0, i], jerk_bounds[1, i]
                for g in ends:
                    acc = joint_acceleration(f1, x2, dt, alpha, beta, g, i)
                    if has_next:  # with the successor's optimal edge
                        jerk = (next_acc[i, g] - acc) / (0.5 * (dt[beta, g] + next_dt[g]))
                        if jerk < low or jerk > high:
                            totals[g] = inf
                    if alpha == 0:  # from rest with zero acceleration
                        jerk = acc / dt[beta, g]
                        if jerk < low or jerk > high:
                            totals[g] = inf
            best, best_gamma = inf, -1
            for gamma in range(first, stop):
                if totals[gamma] < best:
                    best, best_gamma = totals[gamma], gamma
            new_cost[beta] = best
            pointers[alpha, beta] = max(best_gamma, 0)
            if best_gamma >= 0:
                duration = dt[beta, best_gamma]
                new_times[beta] = times[best_gamma] - duration
                new_dt[beta] = duration
                for i in range(n if use_jerk else 0):
                    new_acc[i, beta] = joint_acceleration(f1, x2, dt, alpha, beta, best_gamma, i)
        if ride > 0 and alpha >= max(n1 - ride, 1):  # as riding(): column 0 leaves rest
            for beta in range(size):
                if beta != final_row:
                    new_cost[beta] = inf
        cost, times = all_cost[alpha], all_times[alpha]
        for g in range(size):
            cost[g], times[g], next_dt[g] = new_cost[g], new_times[g], new_dt[g]
            all_dt[alpha, g] = next_dt[g]
            for i in range(n):
                next_acc[i, g] = new_acc[i, g]
                all_acc[alpha, i, g] = next_acc[i, g]


@kernel(error_model="numpy")
def _exact_recursion(  # noqa: C901 - a numba kernel: its loops run per edge or node, where a call out costs
    edges, tracking, part, weight
):  # pragma: no cover - compiled
    """Backward recursion on states (α, β_prev, β): every pair of segments meets the jerk limit.

    On the :class:`_Edges` ``edges``; ``part`` and ``weight`` as in :func:`_pointer_into`.

    The state arrays are indexed [β, β_prev], so that the scans over the predecessors β_prev
    of a node (α, β), the innermost loops, run along memory. They visit only the rows
    [first, stop) that hold every predecessor, read the predecessors' edges, computed once
    per node rather than once per edge out of it, and do not branch, so numba vectorises them.

    Returns the root's cost, its first row, and the pointers (N1, R, R) from state
    (α, β_prev, β), stored at [α, β, β_prev], to the next row γ.
    """
    masks, spans, dt, rdd, x1, x2, final_row, f1, jerk_bounds = edges
    n1, size = masks.shape[0], x2.shape[0]
    n = f1.shape[1]
    offset, speed, window = part[0], part[1], part[2]
    inf = np.inf
    cost = np.full((size, size), inf)
    times = np.zeros((size, size))
    cost[final_row, :] = 0.0
    times[final_row, :] = window if tracking else 0.0
    pointers = np.zeros((n1, size, size), dtype=np.int32)
    new_cost = np.empty((size, size))
    new_times = np.zeros((size, size))
    before = np.empty((size, 2), dtype=np.int64)  # rows [first, stop) of a node's predecessors
    # for one node (α, β), by predecessor row β_prev: whether the edge (α-1, β_prev) → (α, β)
    # exists, its duration, its accelerations (24), and whether a new label beats the old
    before_ok = np.empty(size, dtype=np.bool_)
    before_dt = np.empty(size)
    before_acc = np.empty((n, size))
    better = np.empty(size, dtype=np.bool_)
    for alpha in range(n1 - 1, 0, -1):
        new_cost[:, :] = inf
        before[:, 0], before[:, 1] = size, 0
        for beta_prev in range(size):
            for beta in range(spans[alpha - 1, beta_prev, 0], spans[alpha - 1, beta_prev, 1]):
                if masks[alpha - 1, beta_prev, beta]:
                    before[beta, 0] = min(before[beta, 0], beta_prev)
                    before[beta, 1] = max(before[beta, 1], beta_prev + 1)
        for beta in range(size):
            first, stop = before[beta, 0], before[beta, 1]
            if first >= stop:
                continue  # no predecessor: no state (α, ·, β)
            # unsigned rows, so that numba vectorises the loops over them (the wrap-around of
            # a negative index would block it)
            preds = range(np.uint64(first), np.uint64(stop))
            for p in preds:
                before_ok[p] = masks[alpha - 1, p, beta]
                before_dt[p] = dt[p, beta]
            for i in range(n):
                for p in preds:
                    before_acc[i, p] = joint_acceleration(f1, x2, dt, alpha - 1, p, beta, i)
            for gamma in range(spans[alpha, beta, 0], spans[alpha, beta, 1]):
                if not masks[alpha, beta, gamma]:
                    continue
                duration = dt[beta, gamma]
                tail = cost[gamma, beta]
                if tail == inf:
                    continue
                start = times[gamma, beta] - duration
                edge = edge_cost(
                    x1[alpha],
                    x2[beta],
                    0.5 * rdd[beta, gamma],
                    duration,
                    start,
                    tracking,
                    part,
                    weight,
                )
                total = edge + tail
                for p in preds:
                    better[p] = before_ok[p] & (total < new_cost[beta, p])
                for i in range(n):
                    acc = joint_acceleration(f1, x2, dt, alpha, beta, gamma, i)
                    low, high = jerk_bounds[0, i], jerk_bounds[1, i]
                    for p in preds:
                        jerk = (acc - before_acc[i, p]) / (0.5 * (before_dt[p] + duration))
                        better[p] &= not ((jerk < low) | (jerk > high))
                for p in preds:
                    if better[p]:
                        new_cost[beta, p] = total
                        new_times[beta, p] = start
                        pointers[alpha, beta, p] = gamma
        cost, new_cost = new_cost, cost
        times, new_times = new_times, times
    # Root: from rest, with a virtual previous segment at rest.
    best, first = inf, -1
    for gamma in range(spans[0, 0, 0], spans[0, 0, 1]):
        if not masks[0, 0, gamma] or cost[gamma, 0] == inf:
            continue
        duration = dt[0, gamma]
        start = times[gamma, 0] - duration
        if tracking and start < 0.0:
            continue
        edge = edge_cost(x1[0], x2[0], 0.5 * rdd[0, gamma], duration, start, tracking, part, weight)
        if tracking:
            edge += dwell_cost(offset, speed, start)
        ok = True
        for i in range(n):
            jerk = joint_acceleration(f1, x2, dt, 0, 0, gamma, i) / duration  # from rest
            if jerk < jerk_bounds[0, i] or jerk > jerk_bounds[1, i]:
                ok = False
                break
        if ok and edge + cost[gamma, 0] < best:
            best, first = edge + cost[gamma, 0], gamma
    return best, first, pointers


@kernel
def _segment_ok(alpha, v0, v1, checks):  # pragma: no cover - compiled
    """The static check of one segment from (α, v0) to (α+1, v1) at any speeds [1/s].

    As :func:`_static_masks` checks the grid's edges, with ``checks`` (:class:`_Checks`):
    the torque-like rows (a, b, c) over the whole segment, the velocity at its ends and
    middle, and (24) where it is bounded.
    """
    a, b, c, f1, bounds = checks
    n1 = (a.shape[0] - 1) // 2
    dx1 = 1.0 / n1
    if v0 + v1 <= 0.0:
        return False
    acc = (v1 * v1 - v0 * v0) / (2.0 * dx1)
    duration = 2.0 * dx1 / (v0 + v1)
    s, m, e = 2 * alpha, 2 * alpha + 1, 2 * alpha + 2
    sq0, sq1 = v0 * v0, v1 * v1
    sqm = 0.5 * (sq0 + sq1)
    vm = np.sqrt(sqm)
    for i in range(a.shape[1]):
        if not _within(
            a[s, i] * acc + b[s, i] * sq0 + c[s, i],
            a[m, i] * acc + b[m, i] * sqm + c[m, i],
            a[e, i] * acc + b[e, i] * sq1 + c[e, i],
            bounds[0, i],
            bounds[1, i],
        ):
            return False
        if not _within(f1[s, i] * v0, f1[m, i] * vm, f1[e, i] * v1, bounds[2, i], bounds[3, i]):
            return False
        accel = (f1[e, i] * v1 - f1[s, i] * v0) / duration
        if accel < bounds[4, i] or accel > bounds[5, i]:
            return False
    return True


@kernel(error_model="numpy")
def _segments_ok(alpha, v0, v1, checks, limited, ok):  # pragma: no cover
    """:func:`_segment_ok` of the segments (α, v0[k]) → (α+1, v1[k]), k < K, into ok (K,).

    One pass per limit and joint without a branch, which compiles to vector instructions, as
    ``check`` in :func:`_static_masks_into` does; ``limited`` (3, n') says which of each
    joint's torque-like, velocity and (24) bounds are finite.
    """
    a, b, c, f1, bounds = checks
    n1 = (a.shape[0] - 1) // 2
    dx1 = 1.0 / n1
    s, m, e = 2 * alpha, 2 * alpha + 1, 2 * alpha + 2
    rows = range(np.uint64(0), np.uint64(len(ok)))  # unsigned: see check
    for k in rows:
        ok[k] = v0[k] + v1[k] > 0.0
    for i in range(a.shape[1]):
        if limited[0, i]:
            for k in rows:
                sq0, sq1 = v0[k] * v0[k], v1[k] * v1[k]
                sqm = 0.5 * (sq0 + sq1)
                acc = (sq1 - sq0) / (2.0 * dx1)
                ok[k] &= _within(
                    a[s, i] * acc + b[s, i] * sq0 + c[s, i],
                    a[m, i] * acc + b[m, i] * sqm + c[m, i],
                    a[e, i] * acc + b[e, i] * sq1 + c[e, i],
                    bounds[0, i],
                    bounds[1, i],
                )
        if limited[1, i]:
            for k in rows:
                vm = np.sqrt(0.5 * (v0[k] * v0[k] + v1[k] * v1[k]))
                ok[k] &= _within(
                    f1[s, i] * v0[k], f1[m, i] * vm, f1[e, i] * v1[k], bounds[2, i], bounds[3, i]
                )
        if limited[2, i]:
            for k in rows:
                duration = 2.0 * dx1 / (v0[k] + v1[k])  # as dt: the same rounding
                accel = (f1[e, i] * v1[k] - f1[s, i] * v0[k]) / duration
                ok[k] &= (accel >= bounds[4, i]) & (accel <= bounds[5, i])


@kernel(error_model="numpy")
def _move_row(  # noqa: C901 - a numba kernel: its loops run per edge or node, where a call out costs
    masks, spans, x2, row, checks, limited, start, speed, ok
):  # pragma: no cover - compiled
    """Re-check every edge into and out of ``row`` after its speed moved to ``x2[row]``.

    ``masks`` and ``spans`` are updated in place, from column ``start`` on: the other edges
    are the same as before, since their ends are. A node whose span gains ``row`` grows to
    hold it; the moved row's own spans are found anew. Only nodes with edges before
    (reached) keep edges, and the moved row at a re-plan's start column (``start`` > 0),
    which the re-plan labels itself. ``checks`` and ``limited`` as in :func:`_segments_ok`;
    ``speed`` (R,) holds ``x2[row]`` in every entry [1/s], and ``ok`` (R,) is scratch.
    """
    n1, size = masks.shape[0], masks.shape[1]
    for alpha in range(start, n1):
        _segments_ok(alpha, x2, speed, checks, limited, ok)  # into the row
        for beta in range(size):
            if beta == row:
                continue
            first, stop = spans[alpha, beta, 0], spans[alpha, beta, 1]
            if stop <= first:
                continue  # not reached: no edges
            masks[alpha, beta, row] = ok[beta]
            if ok[beta]:
                spans[alpha, beta, 0], spans[alpha, beta, 1] = min(first, row), max(stop, row + 1)
        reached = spans[alpha, row, 1] > spans[alpha, row, 0] or (alpha == start > 0)
        if not reached and alpha > 0:  # reached now through an edge into it?
            for beta in range(size):
                if masks[alpha - 1, beta, row]:
                    reached = True
                    break
        if reached:
            _segments_ok(alpha, speed, x2, checks, limited, ok)  # out of it
        lowest, highest = size, -1
        for gamma in range(size):
            edge = reached and ok[gamma]
            masks[alpha, row, gamma] = edge
            if edge:
                lowest, highest = min(lowest, gamma), max(highest, gamma)
        if highest < 0:
            lowest, highest = 0, -1
        spans[alpha, row, 0], spans[alpha, row, 1] = lowest, highest + 1


@kernel(error_model="numpy")
def _forward_recursion(  # noqa: C901 - a numba kernel: its loops run per edge or node, where a call out costs
    edges, use_jerk, part, weight, first, start, ride, stop
):  # pragma: no cover - compiled
    """The forward recursion from labelled nodes of column ``first``: one label a node.

    On the :class:`_Edges` ``edges``. It labels the columns up to ``stop`` (at most N1)
    only.

    The last ``ride`` columns keep only the final row (:meth:`EdgeTable.riding`).

    Each node keeps the least cost to come from the start, the time it is reached (from
    t0, on the true clock of its path) and its last edge's (24) and duration, for the jerk
    (25) with the next edge under ``use_jerk``. Column ``first`` is labelled by ``start``,
    a :class:`_Labels` of one column; inf cost where the start cannot reach.

    Returns:
        ``(cost, time, acceleration, duration, parent)``: (N1 + 1, R), (N1 + 1, R),
        (N1 + 1, n, R), (N1 + 1, R) and (N1 + 1, R), the parent's row.
    """
    masks, spans, dt, rdd, x1, x2, final_row, f1, jerk_bounds = edges
    start_cost, start_time, start_acc, start_dt = start
    n1, size, n = masks.shape[0], x2.shape[0], f1.shape[1]
    inf = np.inf
    cost, times = np.full((n1 + 1, size), inf), np.zeros((n1 + 1, size))
    acc, durations = np.zeros((n1 + 1, n, size)), np.zeros((n1 + 1, size))
    parent = np.zeros((n1 + 1, size), dtype=np.int64)
    cost[first], times[first] = start_cost, start_time
    acc[first], durations[first] = start_acc, start_dt
    for alpha in range(first, min(stop, n1)):
        for beta in range(size):
            here = cost[alpha, beta]
            if here == inf:
                continue
            for g in range(spans[alpha, beta, 0], spans[alpha, beta, 1]):
                if not masks[alpha, beta, g]:
                    continue
                duration = dt[beta, g]
                total = here + edge_cost(
                    x1[alpha],
                    x2[beta],
                    0.5 * rdd[beta, g],
                    duration,
                    times[alpha, beta],
                    True,
                    part,
                    weight,
                )
                if total >= cost[alpha + 1, g]:
                    continue
                ok = True
                for i in range(n if use_jerk else 0):
                    a = joint_acceleration(f1, x2, dt, alpha, beta, g, i)
                    spacing = 0.5 * (duration + durations[alpha, beta])
                    if durations[alpha, beta] == 0.0:  # from rest: (25) from zero acceleration
                        spacing = duration
                    jerk = (a - acc[alpha, i, beta]) / spacing
                    if jerk < jerk_bounds[0, i] or jerk > jerk_bounds[1, i]:
                        ok = False
                        break
                if not ok:
                    continue
                if ride > 0 and alpha + 1 >= n1 - ride and g != final_row:
                    continue
                cost[alpha + 1, g] = total
                times[alpha + 1, g] = times[alpha, beta] + duration
                durations[alpha + 1, g] = duration
                parent[alpha + 1, g] = beta
                for i in range(n):
                    acc[alpha + 1, i, g] = joint_acceleration(f1, x2, dt, alpha, beta, g, i)
    return cost, times, acc, durations, parent


@kernel
def _run_ok(alpha, columns, v0, v1, checks):  # pragma: no cover - compiled
    """:func:`_segment_ok` over ``columns`` columns from α at one constant r̈, v0 → v1."""
    if columns == 1:
        return _segment_ok(alpha, v0, v1, checks)
    sq0, step = v0 * v0, (v1 * v1 - v0 * v0) / columns
    for k in range(columns):
        low, high = sq0 + k * step, sq0 + (k + 1) * step
        if low < 0.0 or high < 0.0:
            return False
        if not _segment_ok(alpha + k, np.sqrt(low), np.sqrt(high), checks):
            return False
    return True


@kernel(error_model="numpy")
def _meet(  # noqa: C901 - a numba kernel: its loops run per edge or node, where a call out costs
    forward, tails, edges, checks, use_jerk, part, weight, first, last, halves, reach
):  # pragma: no cover - compiled
    """The least-cost meeting of a forward label (α, β) and a tail (α + 2h, γ).

    ``forward`` and ``tails`` are the :class:`_Labels` of the forward recursion and of the
    tails, on the :class:`_Edges` ``edges``; ``checks`` (:class:`_Checks`) check the runs.
    For h in ``halves`` (columns), α ≥ first and α + 2h ≤ last: two runs of constant r̈ of h columns
    each, through (α + h, v) at the one speed v that makes them last exactly from the
    label's time to the tail's. Only the tails within 2h times the change of x2² that one
    edge of (α, β) may make (its spans) are tried, and α within ``reach`` columns of
    ``first``.

    Returns:
        ``(cost, α, β, γ, v, h)``; cost inf when no meeting meets the limits.
    """
    forward_cost, forward_time, forward_acc, forward_dt = forward
    tail_cost, tail_time, tail_acc, tail_dt = tails
    spans, x1, x2 = edges.spans, edges.x1, edges.x2
    f1_columns, jerk_bounds = edges.f1, edges.jerk_bounds
    size, n = x2.shape[0], f1_columns.shape[1]
    dx1 = x1[1] - x1[0]
    square = x2 * x2
    best, best_alpha, best_beta, best_gamma, best_v, best_h = np.inf, -1, -1, -1, 0.0, 0
    for h in halves:
        span = h * dx1
        for alpha in range(first, min(last - 2 * h, first + reach) + 1):
            end = alpha + 2 * h
            for beta in range(size):
                start = forward_cost[alpha, beta]
                if start == np.inf or (weight >= 0.0 and start >= best):
                    continue  # (with λ >= 0 no edge costs less than 0)
                v0, t0 = x2[beta], forward_time[alpha, beta]
                low, high = spans[alpha, beta, 0], spans[alpha, beta, 1]
                if high <= low:
                    continue
                reach_low = square[beta] + 2 * h * (square[low] - square[beta])
                reach_high = square[beta] + 2 * h * (square[high - 1] - square[beta])
                g_low = np.searchsorted(square, reach_low)
                g_high = min(np.searchsorted(square, reach_high, side="right"), size)
                for g in range(g_low, g_high):
                    if tail_cost[end, g] == np.inf or (
                        weight >= 0.0 and start + tail_cost[end, g] >= best
                    ):
                        continue
                    d = tail_time[end, g] - t0
                    if d <= 0.0:
                        continue
                    v2 = x2[g]
                    qb = d * (v0 + v2) - 4.0 * span
                    qc = d * v0 * v2 - 2.0 * span * (v0 + v2)
                    disc = qb * qb - 4.0 * d * qc
                    if disc < 0.0:
                        continue
                    v = (-qb + np.sqrt(disc)) / (2.0 * d)
                    if v < 0.0 or v0 + v <= 0.0 or v + v2 <= 0.0:
                        continue
                    dt1, dt2 = 2.0 * span / (v0 + v), 2.0 * span / (v + v2)
                    ok = True
                    for i in range(n if use_jerk else 0):  # (24) of each run, (25) between
                        acc1 = (f1_columns[alpha + h, i] * v - f1_columns[alpha, i] * v0) / dt1
                        acc2 = (f1_columns[end, i] * v2 - f1_columns[alpha + h, i] * v) / dt2
                        before = forward_dt[alpha, beta]
                        spacing = 0.5 * (dt1 + before) if before > 0.0 else dt1
                        after = 0.5 * (dt2 + tail_dt[end, g])
                        jerks = (
                            (acc1 - forward_acc[alpha, i, beta]) / spacing,
                            (acc2 - acc1) / (0.5 * (dt1 + dt2)),
                            (tail_acc[end, i, g] - acc2) / after,
                        )
                        for jerk in jerks:
                            if jerk < jerk_bounds[0, i] or jerk > jerk_bounds[1, i]:
                                ok = False
                        if not ok:
                            break
                    if not ok:
                        continue
                    edge1 = edge_cost(
                        x1[alpha], v0, 0.25 * (v * v - v0 * v0) / span, dt1, t0, True, part, weight
                    )
                    edge2 = edge_cost(
                        x1[alpha + h],
                        v,
                        0.25 * (v2 * v2 - v * v) / span,
                        dt2,
                        t0 + dt1,
                        True,
                        part,
                        weight,
                    )
                    total = start + edge1 + edge2 + tail_cost[end, g]
                    if total >= best:
                        continue
                    if _run_ok(alpha, h, v0, v, checks) and _run_ok(alpha + h, h, v, v2, checks):
                        best, best_alpha, best_beta, best_gamma = total, alpha, beta, g
                        best_v, best_h = v, h
    return best, best_alpha, best_beta, best_gamma, best_v, best_h


#: The meeting's runs of h columns each (:func:`_meet`), and how many columns past the first
#: its first node may lie.
MEET_HALVES = (1, 2, 4)
MEET_REACH = 12
#: Longer runs, for a re-plan to try where the short ones find no meeting.
LONG_HALVES = (8,)


def _static_bounds(limits: Limits) -> np.ndarray:
    """Minima and maxima of the static table's kinds, (6, n): torque, velocity, acceleration.

    They are the kinds with ``dp = "table"`` in :data:`~dpct.limit_kinds.KINDS`, in its
    order, which is the order of the kernels' rows.
    """
    table = [kind.name for kind in KINDS if kind.dp == "table"]
    return np.array([b for kind in table for b in limits.bounds(kind)], dtype=float)


class EdgeTable:
    """Edge times, accelerations and the static feasibility of every edge of a grid.

    Args:
        dynamics: path dynamics sampled at the columns and at the segment middles, i.e. at
            r = j / (2 N1), j = 0..2 N1.
        grid: the phase-plane grid.
        limits: the limits to meet.
        check: ``"nodes"``, the acceleration in the discrete form (24), or ``"samples"``,
            the acceleration f' r̈ + f'' ṙ² over each whole segment, like the torque.
        start: the column paths start from: 0, from rest at (0, 0); else the rows
            ``start_rows`` (R,) of that column (all by default), for a re-plan from a moving
            state (:meth:`tails`).

    Attributes:
        ride: the last ``ride`` columns keep the final row (:meth:`riding`); 0 here.
    """

    def __init__(
        self,
        dynamics: PathDynamics,
        grid: Grid,
        limits: Limits,
        check: str = "nodes",
        start: int = 0,
        start_rows: np.ndarray | None = None,
    ) -> None:
        if len(dynamics.r) != 2 * grid.n1 + 1 or not np.allclose(dynamics.r[::2], grid.x1):
            raise ValueError("dynamics must be sampled at r = j / (2 N1), j = 0..2 N1")
        if check not in ("nodes", "samples"):
            raise ValueError(f"check must be 'nodes' or 'samples', got {check!r}")
        self.grid = grid
        self.limits = limits
        self.check = check
        self.start = int(start)
        self.ride = 0
        self._unridden: EdgeTable | None = None  # None: this table is its own base
        self._ridden: dict[int, np.ndarray] = {}  # the masks of riding(columns), by columns
        self.f1 = np.ascontiguousarray(dynamics.path.dq[::2])  # f' at the columns, (N1+1, n)
        x2 = grid.x2
        speed_sum = x2[:, None] + x2[None, :]
        with np.errstate(divide="ignore"):
            self.dt = np.where(speed_sum > 0, 2.0 * grid.dx1 / speed_sum, np.inf)
        self.rdd = (x2[None, :] ** 2 - x2[:, None] ** 2) / (2.0 * grid.dx1)
        a, b, c, f1 = dynamics.a, dynamics.b, dynamics.c, dynamics.path.dq
        bounds = _static_bounds(limits)
        if check == "samples" and limits.has("acceleration"):
            # the acceleration as n more torque-like rows, without velocity or (24) bounds
            zero, unbounded = np.zeros_like(a), np.array([-np.inf, np.inf] * 3)[:, None]
            a, b = np.hstack([a, f1]), np.hstack([b, dynamics.path.ddq])
            c, f1 = np.hstack([c, zero]), np.hstack([f1, zero])
            extra = unbounded * np.ones_like(bounds)
            extra[0:2] = bounds[4:6]  # the acceleration bounds on the new rows' "torque"
            bounds = np.hstack([bounds, extra])
            bounds[4:6] = unbounded[4:6]  # and no (24)
        # the static checks' coefficients, for edges off the rows (:meth:`meet`)
        # C-contiguous and writable, whatever the path dynamics' flags: a read-only array
        # (those of a frozen PathDynamics) is another type to numba, and would compile
        # the kernels a second time next to the writable copies that np.hstack makes.
        a, b, c, f1, bounds = (np.require(v, np.float64, ("C", "W")) for v in (a, b, c, f1, bounds))
        self.checks = _Checks(a, b, c, f1, bounds)
        #: which of each joint's torque-like, velocity and (24) bounds are finite, (3, n')
        self.limited = np.isfinite(bounds[0::2]) | np.isfinite(bounds[1::2])
        self.masks, self.spans = _static_masks(
            np.require(x2, np.float64, ("C", "W")),
            self.dt,
            self.rdd,
            self.checks,
            self.limited,
            self.start,
            np.ones(len(x2), np.bool_) if start_rows is None else start_rows,
        )

    @property
    def base(self) -> EdgeTable:
        """The table without the restriction to a ride (this one, for a table built here).

        A reference to itself would make every table a reference cycle, freed only by the
        garbage collector: a re-plan's table (3 MB of masks on paper case 2) would outlive
        its plan, and each new one would fault in fresh pages.
        """
        return self if self._unridden is None else self._unridden

    def riding(self, columns: int) -> EdgeTable:
        """This table with its last ``columns`` columns kept on the final row.

        A tracking path then rides with the part over them, and is on it columns Δx1 / x̃2
        before tf. The restricted masks are made once per ``columns`` and kept by the base;
        the table around them is made at each call, so that the base holds no table that
        holds it (a reference cycle, which only the garbage collector frees).
        """
        base = self.base
        if columns <= 0:
            return base
        if columns not in base._ridden:
            base._ridden[columns] = base._ridden_masks(columns)
        return base._around(base._ridden[columns], columns)

    def _ridden_masks(self, columns: int) -> np.ndarray:
        """A copy of this (base) table's masks with its last ``columns`` on the final row."""
        masks = self.masks.copy()
        first, final = max(self.grid.n1 - columns, 1), self.grid.final_row
        keep = masks[first - 1 :, :, final].copy()
        masks[first - 1 :] = False  # into the final row, then along it
        masks[first - 1 :, :, final] = keep
        masks[first:, np.arange(masks.shape[1]) != final] = False
        return masks

    def _around(self, masks: np.ndarray, columns: int) -> EdgeTable:
        """A light table of this (base) one around ridden ``masks``."""
        table = copy.copy(self)
        table.masks, table.ride, table._unridden = masks, int(columns), self
        return table

    def fits(self, grid: Grid, limits: Limits, check: str = "nodes", start: int = 0) -> bool:
        """Whether this table is the one of ``grid`` under ``limits`` (same static bounds).

        It must have the edges of paths from column ``start`` on (a re-plan's).
        """
        return (
            check == self.check
            and self.start <= start
            and np.array_equal(grid.x1, self.grid.x1)
            and np.array_equal(grid.x2, self.grid.x2)
            and grid.final_row == self.grid.final_row
            and _static_bounds(limits).tobytes() == _static_bounds(self.limits).tobytes()
        )

    def with_row(self, row: int, speed: float, start: int = 0) -> EdgeTable:
        """This table with ``row``'s speed moved to ``speed`` [1/s] and the final row there.

        Only the edges into and out of that row are checked again (:func:`_move_row`): a
        re-plan for a belt whose speed changed by less than a row's step keeps the rest. The
        speed must stay between the row's neighbours. ``start``: only the columns from there
        on are needed (a re-plan's); the new table's ``start`` is then that column.

        Raises:
            ValueError: it does not.
        """
        base = self.base
        x2 = np.array(base.grid.x2)
        if not (0 < row < len(x2) - 1 and x2[row - 1] < speed < x2[row + 1]):
            raise ValueError("the new speed must lie strictly between the row's neighbours")
        x2[row] = speed
        table = copy.copy(base)
        table.grid = Grid(base.grid.x1, x2, row)
        table.ride, table._unridden, table._ridden = 0, None, {}
        table.start = max(base.start, start)
        speed_sum = x2[:, None] + x2[None, :]
        with np.errstate(divide="ignore"):
            table.dt = np.where(speed_sum > 0, 2.0 * base.grid.dx1 / speed_sum, np.inf)
        table.rdd = (x2[None, :] ** 2 - x2[:, None] ** 2) / (2.0 * base.grid.dx1)
        table.masks, table.spans = base.masks.copy(), base.spans.copy()
        _move_row(
            table.masks,
            table.spans,
            x2,
            row,
            base.checks,
            base.limited,
            table.start,
            np.full(len(x2), speed),
            np.empty(len(x2), dtype=np.bool_),
        )
        return table

    def with_limits(self, limits: Limits) -> EdgeTable:
        """The same table under other limits with the same static bounds (e.g. another jerk).

        Raises:
            ValueError: the static bounds differ, so the masks would.
        """
        if not self.fits(self.grid, limits, self.check):
            raise ValueError("the static bounds differ; build a new EdgeTable")
        table = copy.copy(self.base)
        table.limits, table._unridden, table._ridden = limits, None, {}
        table = table.riding(self.ride)
        return table

    def acceleration(self, alpha: int) -> np.ndarray:
        """Discrete joint accelerations (24) of every edge out of column α, (n, R, R)."""
        x2 = self.grid.x2
        qd_from = self.f1[alpha][:, None, None] * x2[None, :, None]
        qd_to = self.f1[alpha + 1][:, None, None] * x2[None, None, :]
        with np.errstate(invalid="ignore"):
            return (qd_to - qd_from) / self.dt[None]

    def tails(
        self, tracking: Tracking, weight: float = 0.0, ride: int = 0, start: int = 0
    ) -> Tails:
        """The optimal tails from every node of the columns from ``start`` on.

        The pointer recursion (with its jerk variant under a jerk limit) run back to column
        ``start`` only (at least the table's): a re-plan from a moving state joins one of
        these tails. ``ride``: the last columns ride on the final row, as :meth:`riding`
        makes them without copying the masks.
        """
        labels, pointers = _pointer_recursion(
            self._edges(),
            self.limits.has("jerk"),
            True,
            tracking.part,
            weight,
            max(start, self.start),
            max(ride, self.ride),
        )
        cost, times, acc, dt = labels
        return Tails(self, cost, times, acc, dt, pointers, weight)

    def forward(
        self, tracking: Tracking, weight: float, first: int, start: tuple, ride: int = 0, stop=None
    ) -> tuple[_Labels, np.ndarray]:
        """The forward recursion from labels of column ``first``; see :func:`_forward_recursion`.

        Args:
            tracking: the part.
            weight: λ [1/s].
            first: the labelled column.
            start: the labels of column ``first``: cost (R,), time (R,) [s], acceleration
                (n, R) [rad/s²] and duration (R,) [s].
            ride: as in :meth:`tails`.
            stop: the last column to label; N1 by default.

        Returns:
            ``(labels, parent)``: the labels of every column, and each node's parent's row,
            (N1 + 1, R).
        """
        grid = self.grid
        *labels, parent = _forward_recursion(
            self._edges(),
            self.limits.has("jerk"),
            tracking.part,
            weight,
            first,
            _Labels(*(np.ascontiguousarray(v, dtype=float) for v in start)),
            max(ride, self.ride),
            grid.n1 if stop is None else stop,
        )
        return _Labels(*labels), parent

    def meet(
        self,
        forward: _Labels,
        tails: Tails,
        tracking: Tracking,
        first: int,
        last: int,
        halves=MEET_HALVES,
        reach: int = MEET_REACH,
    ):
        """The least-cost meeting of forward labels and tails; see :func:`_meet`.

        It reads the labels of columns ``first`` to ``first + reach`` and the tails from
        ``first + 2`` on.
        """
        return _meet(
            forward,
            _Labels(tails.cost, tails.times, tails.acceleration, tails.duration),
            self._edges(),
            self.checks,
            self.limits.has("jerk"),
            tracking.part,
            tails.weight,
            first,
            last,
            np.array(halves, dtype=np.int64),
            reach,
        )

    def solve(
        self,
        tracking: Tracking | None,
        weight: float = 0.0,
        jerk_method: str = "pointer",
        ride: int = 0,
    ) -> DPSolution | None:
        """Run the backward recursion and the forward march (Steps 1–13).

        Args:
            tracking: the part to track, or None for the time-optimal traverse.
            weight: the Lagrange weight λ on time (tracking only) [1/s].
            jerk_method: ``"pointer"`` or ``"exact"``; ignored without jerk limits.
            ride: the last columns ride on the final row, as in :meth:`riding`: the pointer
                recursion drops the other nodes there, without a copy of the masks; the
                exact one solves a ridden copy, not kept.

        Returns:
            The optimal path, or None when no path reaches the final node (for tracking:
            none that starts at or after t0).
        """
        grid = self.grid
        jerk = self.limits.has("jerk")
        part = tracking.part if tracking is not None else np.zeros(4)
        edges = self._edges()
        path = np.zeros(grid.n1 + 1, dtype=np.int64)
        if jerk and jerk_method == "exact":
            if ride > self.ride:  # the exact recursion rides by the masks only: a copy,
                base = self.base  # not kept, since a search tries many rides
                table = base._around(base._ridden_masks(ride), ride)
                return table.solve(tracking, weight, jerk_method)
            cost, first, pointers = _exact_recursion(edges, tracking is not None, part, weight)
            if not np.isfinite(cost):
                return None
            path[1] = first
            for alpha in range(1, grid.n1):
                path[alpha + 1] = pointers[alpha, path[alpha], path[alpha - 1]]
        else:
            labels, pointers = _pointer_recursion(
                edges, jerk, tracking is not None, part, weight, 0, ride
            )
            cost = labels.cost[0, 0]
            if not np.isfinite(cost):
                return None
            for alpha in range(grid.n1):
                path[alpha + 1] = pointers[alpha, path[alpha]]
        method = "none" if not jerk else jerk_method
        return self._solution(path, float(cost), weight, method, tracking)

    def _edges(self) -> _Edges:
        """The edges, the grid and the jerk bounds, as the recursions take them."""
        grid = self.grid
        jerk_bounds = np.array(self.limits.bounds("jerk"))
        return _Edges(
            self.masks,
            self.spans,
            self.dt,
            self.rdd,
            grid.x1,
            grid.x2,
            grid.final_row,
            self.f1,
            jerk_bounds,
        )

    def _solution(self, path, cost, weight, jerk_method, tracking):
        dt = self.dt[path[:-1], path[1:]]
        if tracking is None:  # from the start of the motion
            times = np.concatenate([[0.0], np.cumsum(dt)])
        else:  # backward from tf, as the recursion timed them; round-off may not move t0
            times = tracking.window - np.concatenate([np.cumsum(dt[::-1])[::-1], [0.0]])
            times[0] = max(times[0], 0.0)
        return DPSolution(path, times, cost, weight, jerk_method)
