"""The DPCT recursion with time in the state: exact tracking over grid paths, up to binning.

Why. :meth:`dpct.planning.dp.EdgeTable.solve` keeps one label per node, the cost and the time of its
optimal tail, timed backward from tf. The cost of an edge into a node depends on that node's
time, because the part x̃1(t) = x̃1(t0) + x̃2 t moves on. So a head may prefer a tail of another
duration than the node's cheapest tail, Bellman's principle fails and the recursion's path is
not the cheapest grid path (docs/design.md §2.5).

What. Here the state is (α, β, b): the node and the bin b = ⌊D / w⌋ of its tail duration D,
the time to go from the node to tf, over [0, tf − t0] with bin width w. Each state keeps the
cheapest label of its bin: the exact tail cost, the exact D (not the bin centre) and a
pointer to its successor state (γ, b'). Going backward over the columns, every label of every
end node (α + 1, γ) is extended through every statically feasible edge β → γ: D' = D + Δt,
the edge starts at t = tf − D', and its cost is the closed-form integral of (19) over the
segment, as in :func:`dpct.planning.dp.segment_cost`, plus λ Δt. A label with D' > tf − t0 is
dropped:
its motion would have to start before t0; so is one whose D' plus the shortest time from the
root to its node (over statically feasible edges, a lower bound on any head) exceeds the
window, which prunes most labels and changes nothing else. At the root (0, 0) the cost of
dwelling at rest until the start is added and the cheapest label wins; the root keeps a
single label, so the root itself loses nothing to binning.

Binning error. Two labels of one node whose durations fall in one bin are merged: the one kept
is the cheaper tail, but its D may differ by less than w from the one dropped, and a head
through the dropped one might have been cheaper in total. With w → 0 only labels of equal D
are merged (tails that permute the same edges, for instance), and for them the cheaper tail
is the right choice (without jerk limits), so the result is the exact optimum over grid paths
that start at or after t0. The cost returned is always the exact cost of the path returned
(each edge is costed at its own time), not an estimate. On the paper's case 1 (50 x 100 grid)
w = 2 ms is within 0.2 % of w = 0.5 ms; the result need not be monotone in w.

Window. Since every label carries its own duration and those longer than the window are
dropped, the optimum found always fits the window: unlike the one-label recursion, no
Lagrange weight λ on time is needed to make the path start at or after t0 (λ is still
accepted, as an extra cost per second).

Jerk. The jerk (25) of an edge needs the acceleration of the next edge. Each label knows its
own outgoing edge (its pointer), so an edge is checked against the outgoing edge of the
label it extends, with the formula of the pointer variant of :mod:`dpct.planning.dp` (there per
node),
and the root edge also from rest with zero acceleration. Every pair of consecutive edges of
the path returned therefore meets the jerk limit. This is still a heuristic in the β_prev
sense of docs/design.md §2.4: when two labels are merged in a bin, even two of exactly equal D, the
one dropped may have been the only one whose first edge a head's jerk admits. It is richer
than the per-node pointer, which keeps one outgoing edge per node instead of one per label;
with a tiny w it matched the brute-force optimum in 399 of 400 random small problems (the
other lost to an equal-D merge).

Complexity. O(N1 R² B) time with B = ⌊(tf − t0) / w⌋ + 1 bins (far fewer labels are alive),
4 N1 R B bytes of int32 pointers, and for the labels of two columns only 2 × 2 R B float64
plus a packed copy of one column's live labels (with, for jerk, their outgoing edge's
accelerations, n + 1 floats each). For N1 = 50, R = 101, a 2 s window and w = 2 ms that is
20 MB of pointers and about 6 MB more.
"""

from __future__ import annotations

import math

import numpy as np

from dpct.kernel_cache import kernel
from dpct.planning.dp import (
    DPSolution,
    EdgeTable,
    Tracking,
    dwell_cost,
    joint_acceleration,
    segment_cost,
)


@kernel
def _head_times(dt, masks):  # pragma: no cover - compiled
    """Shortest time from the root (0, 0) to every node over statically feasible edges, [s].

    A lower bound on the duration of any head (jerk limits only remove heads), so a label
    whose tail plus this bound exceeds the window can reach no root.
    """
    n1, size = masks.shape[0], masks.shape[1]
    head = np.full((n1 + 1, size), np.inf)
    head[0, 0] = 0.0
    for alpha in range(n1):
        for beta in range(size):
            reach = head[alpha, beta]
            if reach == np.inf:
                continue
            for gamma in range(size):
                if masks[alpha, beta, gamma] and reach + dt[beta, gamma] < head[alpha + 1, gamma]:
                    head[alpha + 1, gamma] = reach + dt[beta, gamma]
    return head


@kernel
def _timed_kernel(  # noqa: C901 - a numba kernel: its loops run per edge or node, where a call out costs
    edges, use_jerk, part, window, weight, bin_width
):  # pragma: no cover - compiled
    """Backward recursion over (α, β, b) and forward march; see the module docstring.

    The arguments are the grid and :class:`EdgeTable` arrays with the jerk bounds
    (:class:`~dpct.planning.dp._Edges`; the jerk bounds used when ``use_jerk``),
    ``part = (x̃1(t0), x̃2 [1/s])``, the window tf − t0 [s], λ [1/s] and the bin width w [s].

    Returns:
        ``(found, cost, rows)``: whether a label reached the root, its cost and the rows of
        its path, (N1 + 1,).
    """
    x1, x2, dt, rdd, masks, f1 = edges.x1, edges.x2, edges.dt, edges.rdd, edges.masks, edges.f1
    jerk_lo, jerk_hi, final_row = edges.jerk_bounds[0], edges.jerk_bounds[1], edges.final_row
    offset, speed = part[0], part[1]
    n1 = masks.shape[0]
    size = x2.shape[0]
    n = f1.shape[1]
    nbins = math.floor(window / bin_width) + 1
    inv_width = 1.0 / bin_width
    inf = np.inf
    head = _head_times(dt, masks)
    slack = 1e-9 * (1.0 + window)  # the head bound only prunes: round-off must not cut

    # Labels of the end column α + 1, by bin; the final node has one label, D = 0.
    next_cost = np.full((size, nbins), inf)
    next_duration = np.zeros((size, nbins))
    next_cost[final_row, 0] = 0.0
    cur_cost = np.empty((size, nbins))
    cur_duration = np.zeros((size, nbins))
    # pointers[α, β, b] = γ nbins + b' for the labels of column α ≥ 1.
    pointers = np.empty((n1, size, nbins), dtype=np.int32)

    # The alive labels of column α + 1, packed by row, by increasing D within a row, with the
    # acceleration and Δt of each label's outgoing edge (none at the final node: Δt = inf).
    capacity = size * nbins
    label_cost = np.empty(capacity)
    label_duration = np.empty(capacity)
    label_bin = np.empty(capacity, dtype=np.int32)
    label_acc = np.zeros((capacity, n) if use_jerk else (1, n))
    label_dt = np.full(capacity if use_jerk else 1, inf)
    first_label = np.zeros(size + 1, dtype=np.int64)
    acc = np.empty(n)

    root_cost, root_row, root_bin = inf, -1, -1
    path = np.zeros(n1 + 1, dtype=np.int64)
    for alpha in range(n1 - 1, -1, -1):
        count = 0
        for gamma in range(size):
            first_label[gamma] = count
            for b in range(nbins):
                if next_cost[gamma, b] < inf:
                    label_cost[count] = next_cost[gamma, b]
                    label_duration[count] = next_duration[gamma, b]
                    label_bin[count] = b
                    if use_jerk and alpha + 1 < n1:  # the label's outgoing edge γ → δ
                        delta = pointers[alpha + 1, gamma, b] // nbins
                        step = dt[gamma, delta]
                        label_dt[count] = step
                        for i in range(n):
                            label_acc[count, i] = joint_acceleration(
                                f1, x2, dt, alpha + 1, gamma, delta, i
                            )
                    count += 1
        first_label[size] = count
        if count == 0:
            return False, inf, path

        cur_cost[:] = inf
        for beta in range(size if alpha > 0 else 1):
            if head[alpha, beta] == inf:
                continue
            longest = window - head[alpha, beta] + slack  # the longest tail a head can use
            speed_error = x2[beta] - speed
            for gamma in range(size):
                lo, hi = first_label[gamma], first_label[gamma + 1]
                if lo == hi or not masks[alpha, beta, gamma]:
                    continue
                step = dt[beta, gamma]
                half_rdd = 0.5 * rdd[beta, gamma]
                if use_jerk:
                    ok = True
                    for i in range(n):
                        acc[i] = joint_acceleration(f1, x2, dt, alpha, beta, gamma, i)
                        if alpha == 0:  # from rest with zero acceleration
                            jerk = acc[i] / step
                            ok &= jerk >= jerk_lo[i] and jerk <= jerk_hi[i]
                    if not ok:
                        continue
                for k in range(lo, hi):
                    duration = label_duration[k] + step
                    if duration > window or duration > longest:
                        break  # the labels are sorted by D: the rest are longer still
                    if use_jerk and label_dt[k] < inf:
                        spacing = 0.5 * (step + label_dt[k])
                        ok = True
                        for i in range(n):
                            jerk = (label_acc[k, i] - acc[i]) / spacing
                            ok &= jerk >= jerk_lo[i] and jerk <= jerk_hi[i]
                        if not ok:
                            continue
                    start = window - duration
                    error = x1[alpha] - (offset + speed * start)
                    edge = segment_cost(error, speed_error, half_rdd, step) + weight * step
                    if alpha == 0:  # the root keeps one label, with the dwell until start
                        total = (edge + dwell_cost(offset, speed, start)) + label_cost[k]
                        if total < root_cost:
                            root_cost, root_row, root_bin = total, gamma, label_bin[k]
                        continue
                    total = edge + label_cost[k]
                    b = min(int(duration * inv_width), nbins - 1)
                    if total < cur_cost[beta, b]:
                        cur_cost[beta, b] = total
                        cur_duration[beta, b] = duration
                        pointers[alpha, beta, b] = gamma * nbins + label_bin[k]
        next_cost, cur_cost = cur_cost, next_cost
        next_duration, cur_duration = cur_duration, next_duration

    if root_row < 0:
        return False, inf, path
    path[1] = root_row
    b = root_bin
    for alpha in range(1, n1):
        pointer = pointers[alpha, path[alpha], b]
        path[alpha + 1] = pointer // nbins
        b = pointer % nbins
    return True, root_cost, path


def solve_timed(
    table: EdgeTable,
    tracking: Tracking,
    weight: float = 0.0,
    *,
    bin_width: float = 2e-3,
    jerk: bool | None = None,
) -> DPSolution | None:
    """The cheapest tracking path on the grid, with the tail duration in the DP state.

    See the module docstring for the method, the binning error and the jerk heuristic. Only
    tracking is meaningful: the traverse's edge cost Δt does not depend on time, so
    :meth:`EdgeTable.solve` is already exact there.

    Args:
        table: the grid's edges and static feasibility.
        tracking: the part to track.
        weight: the Lagrange weight λ on time [1/s]; 0 is enough to fit the window.
        bin_width: width w of the duration bins [s]. Labels of one node whose tail durations
            fall in one bin are merged (the cheaper kept). Time O(N1 R² B) and pointer memory
            4 N1 R B bytes, with B = ⌊(tf − t0) / w⌋ + 1.
        jerk: check the jerk limit per label (pointer style); default: when the table's
            limits have a jerk bound.

    Returns:
        The path, with node times from t0 (``times[0]`` is the dwell, ``times[-1]`` the
        window) and its exact cost J including the λ term and the dwell; ``jerk_method`` is
        ``"timed-pointer"`` with jerk checks, else ``"timed"``. None when no path of the grid
        reaches the final node starting at or after t0.

    Raises:
        ValueError: tracking is None, the window is not finite and ≥ 0, the bin width is
            not finite and > 0, or R B reaches 2³¹ (the int32 pointers would overflow).
    """
    if tracking is None:
        raise ValueError(
            "solve_timed needs tracking: the traverse cost does not depend on time, "
            "so EdgeTable.solve is exact there"
        )
    window = float(tracking.window)
    if not (math.isfinite(window) and window >= 0.0):
        raise ValueError(f"the tracking window must be finite and >= 0, got {window}")
    if not (math.isfinite(bin_width) and bin_width > 0.0):
        raise ValueError(f"bin_width must be finite and > 0, got {bin_width}")
    size = len(table.grid.x2)
    if size * (math.floor(window / bin_width) + 1) >= 2**31:
        raise ValueError(
            f"{size} rows x {window / bin_width:.3g} duration bins overflow the int32 "
            "pointers; raise bin_width"
        )
    if jerk is None:
        jerk = table.limits.has("jerk")
    found, cost, rows = _timed_kernel(
        table._edges(),
        bool(jerk),
        (float(tracking.offset), float(tracking.speed)),
        window,
        float(weight),
        float(bin_width),
    )
    if not found:
        return None
    dt = table.dt[rows[:-1], rows[1:]]
    times = window - np.concatenate([np.cumsum(dt[::-1])[::-1], [0.0]])
    times[0] = max(times[0], 0.0)  # as EdgeTable._solution; the kernel kept start >= 0
    return DPSolution(rows, times, float(cost), weight, "timed-pointer" if jerk else "timed")
