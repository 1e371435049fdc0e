"""The earliest catch by reachable sets in the phase plane (docs/design.md §11.3).

The catch objective does not need the DP's grid of speeds. Along the path's nodes r_k, with
x = ṙ² and a constant u = r̈ on each segment, x_{k+1} = x_k + 2 h_k u_k; every limit at a
node is linear in (u, x):

- torque a u + b x + c (eq. 14), acceleration f' u + f'' x, each within its bounds;
- velocity |f'| ṙ within its bound, i.e. x <= x_v.

A segment obeys the constraints of its start node at (u, x_k) and of its end node at
(u, x_k + 2 h u), as the DP's edges do at their ends. This is the discretisation of TOPP-RA
(Pham and Pham, IEEE T-RO 2018), here with a catch as its target:

- The set of x from which a node can still reach a target set of the next node is an
  interval, found from the next one in O(m) per node for m constraints (:func:`_backward`);
  the controllable sets back from the catch state (s, x̃2²) follow node by node.
- The greedy pass that takes the largest u keeping x in those sets is the time-optimal motion
  to the catch state (:func:`_forward`); the smallest u gives the slowest.
- A catch at s is possible when the hand, leaving no earlier than it may, arrives no later
  than the part: the fastest motion takes at most t̃(s) − t_leave. From a moving state the
  hand cannot wait, so the slowest motion must not arrive before the part either. Either
  way a catch at s can ride with the part to any later s', so the earliest s is found by
  bisection, first over the nodes, then between two of them, to 1e-4 of a node spacing.

The limits are tightened locally where the smoothed motion passes them on the samples:
:class:`Stages` takes a factor per node for each kind and joint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dpct.kernel_cache import kernel
from dpct.limits import Limits
from dpct.model.path_dynamics import PathDynamics

#: The kinds of limit held at the nodes; jerk and torque rate are the smoothing's.
KINDS = ("torque", "velocity", "acceleration")
#: Bisection steps of the catch position between two nodes (a node spacing / 2¹⁴).
SUBSTEPS = 14
#: Relative slack on the sets' bounds against round-off.
SLACK = 1e-12


@dataclass(frozen=True, eq=False)
class Stages:
    """The linear constraints A u + B x <= C of each node, and the velocity bound x <= x_v.

    Attributes:
        r: the nodes, increasing, shape (K,).
        A, B, C: the constraints of each node, shape (K, m); a row (0, 0, 1) is none.
        xv: the largest x = ṙ² the velocity limits allow at each node, shape (K,) [1/s²].
    """

    r: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    xv: np.ndarray

    def at(self, s: float) -> Stages:
        """The constraints at one path position, linear between the nodes, as one node."""
        k = int(np.clip(np.searchsorted(self.r, s) - 1, 0, len(self.r) - 2))
        w = (s - self.r[k]) / (self.r[k + 1] - self.r[k])

        def mix(v):
            return ((1.0 - w) * v[k] + w * v[k + 1])[None]

        a, b = self.xv[k], self.xv[k + 1]
        xv = (1.0 - w) * a + w * b if np.isfinite(a) and np.isfinite(b) else min(a, b)
        return Stages(np.array([s]), mix(self.A), mix(self.B), mix(self.C), np.array([xv]))

    def joined(self, first: Stages | None, lo: int, hi: int, last: Stages | None) -> Stages:
        """Nodes lo..hi-1 of these, after ``first`` and before ``last`` (one node each)."""
        parts = [p for p in (first, self.part(lo, hi), last) if p is not None]
        return Stages(
            *(
                np.concatenate([getattr(p, name) for p in parts])
                for name in ("r", "A", "B", "C", "xv")
            )
        )

    def part(self, lo: int, hi: int) -> Stages:
        """Nodes lo..hi-1."""
        return Stages(self.r[lo:hi], self.A[lo:hi], self.B[lo:hi], self.C[lo:hi], self.xv[lo:hi])

    def bounded(self, low: np.ndarray, high: np.ndarray) -> Stages:
        """These constraints with low <= u <= high at each node, (K,) each (±inf: none)."""
        low, high = np.asarray(low, float), np.asarray(high, float)
        rows = [(np.isfinite(high), 1.0, high), (np.isfinite(low), -1.0, -low)]
        A = np.hstack([self.A] + [np.where(on, sign, 0.0)[:, None] for on, sign, _ in rows])
        B = np.hstack([self.B, np.zeros((len(self.r), 2))])
        C = np.hstack([self.C] + [np.where(on, c, 1.0)[:, None] for on, _, c in rows])
        return Stages(self.r, A, B, C, self.xv)

    def riding(self, x: float) -> np.ndarray:
        """Whether each node can ride at x = ṙ² with u = 0, shape (K,)."""
        ok = (self.B * x <= self.C + SLACK * np.abs(self.C)).all(axis=1)
        return ok & (x <= self.xv * (1.0 + SLACK))


def stages(dynamics: PathDynamics, limits: Limits, factors: dict | None = None) -> Stages:
    """The constraints at the joint path's samples.

    Args:
        dynamics: the path dynamics (a, b, c, and the path's f', f'').
        limits: the torque, velocity and acceleration limits (others are ignored).
        factors: ``{kind: (K, n) array}`` scaling that kind's bounds at each node (the local
            tightening of the dense check); 1 where absent.
    """
    path = dynamics.path
    f1, f2 = path.dq, path.ddq
    size, n = f1.shape
    factors = factors or {}
    rows = []
    for kind, slope, curve, offset in (
        ("torque", dynamics.a, dynamics.b, dynamics.c),
        ("acceleration", f1, f2, np.zeros_like(f1)),
    ):
        lo, hi = limits.bounds(kind)
        scale = factors.get(kind, np.ones((size, n)))
        for sign, bound in ((1.0, hi), (-1.0, lo)):
            finite = np.isfinite(bound)
            rows.append(
                (
                    np.where(finite, sign * slope, 0.0),
                    np.where(finite, sign * curve, 0.0),
                    np.where(finite, sign * (scale * np.where(finite, bound, 0.0) - offset), 1.0),
                )
            )
    A, B, C = (
        np.ascontiguousarray(np.concatenate([row[i] for row in rows], axis=1)) for i in range(3)
    )
    lo, hi = limits.bounds("velocity")
    scale = factors.get("velocity", np.ones((size, n)))
    with np.errstate(divide="ignore", invalid="ignore"):
        top = np.where(f1 > 0.0, scale * hi / f1, np.where(f1 < 0.0, scale * lo / f1, np.inf))
    top = np.where(np.isnan(top), np.inf, top)
    xv = np.min(np.maximum(top, 0.0), axis=1) ** 2
    return Stages(np.asarray(dynamics.r, float), A, B, C, xv)


@dataclass(frozen=True)
class Reach:
    """The controllable sets toward a target and the fastest (or slowest) motion in them.

    Attributes:
        stages: the nodes.
        lo, hi: the controllable interval of x at each node, shape (K,) [1/s²].
        x: the motion's x = ṙ² at each node, shape (K,) [1/s²].
        duration: its time from the first node to the last [s]; inf when it stops.
    """

    stages: Stages
    lo: np.ndarray
    hi: np.ndarray
    x: np.ndarray
    duration: float


def reach(stages: Stages, x0: float, target: tuple[float, float], fastest: bool = True):
    """The fastest (or slowest) motion from x0 at the first node into ``target`` at the last.

    Returns:
        A :class:`Reach`, or None when x0 cannot reach the target within the limits.
    """
    size = len(stages.r)
    lo, hi = np.empty(size), np.empty(size)
    ok = _backward(stages.A, stages.B, stages.C, stages.xv, stages.r, target[0], target[1], lo, hi)
    if not ok or not (lo[0] - SLACK * (1.0 + lo[0]) <= x0 <= hi[0] + SLACK * (1.0 + hi[0])):
        return None
    x = np.empty(size)
    duration = _forward(stages.A, stages.B, stages.C, stages.xv, stages.r, x0, lo, hi, fastest, x)
    if duration < 0.0:
        return None
    return Reach(stages, lo, hi, x, duration)


def durations(r: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Each segment's duration at constant r̈ between nodes of speeds √x [s]."""
    rd = np.sqrt(np.maximum(x, 0.0))
    with np.errstate(divide="ignore"):
        return 2.0 * np.diff(r) / (rd[:-1] + rd[1:])


# -------------------------------------------------------------------- the search


@dataclass(frozen=True)
class Start:
    """Where the motion starts: at rest at r = 0, free to wait, or from a moving state.

    Attributes:
        r: path position [-].
        x: ṙ² there [1/s²].
        time: from t0 [s]: the earliest the hand may leave rest, or the moving state's time.
        moving: whether it is a moving state (which cannot wait).
    """

    r: float = 0.0
    x: float = 0.0
    time: float = 0.0
    moving: bool = False


@dataclass(frozen=True)
class Catch:
    """The earliest catch found: the motion's nodes, through the catch and on to r = 1.

    Attributes:
        r, rd, times: the nodes, their speeds [1/s] and their times from t0 [s], shape (K,).
        position: the catch's path position s.
        time: when the hand reaches it with the part [s].
    """

    r: np.ndarray
    rd: np.ndarray
    times: np.ndarray
    position: float
    time: float


class NoCatch(Exception):
    """No catch fits.

    ``reason`` is ``"speed"`` (the hand cannot reach the part's speed and ride with it on
    the rest of the line), ``"window"`` (it can, but not before the part leaves) or
    ``"ahead"`` (a moving hand cannot slow down enough for the part to reach it on the
    line); ``needed`` is how much longer the window would have to be [s] (``"window"``).
    """

    def __init__(self, reason: str, needed: float = np.nan) -> None:
        super().__init__(reason)
        self.reason, self.needed = reason, needed


def earliest(base: Stages, offset: float, speed: float, start: Start, latest: float) -> Catch:
    """The earliest catch of a part at x̃1(t) = offset + speed t on the nodes ``base``.

    Args:
        base: the constraints at the path's samples.
        offset: the part's path position at t0.
        speed: its path speed x̃2 > 0 [1/s].
        start: where the hand starts.
        latest: the last path position the catch may be at (the smoothed hand must ride with
            the part for a while before it leaves).

    Raises:
        NoCatch: when none fits.
    """
    target = speed * speed
    # the first segment runs from the start to a node a quarter spacing or more past it
    first = int(np.searchsorted(base.r, start.r + 0.25 * (base.r[1] - base.r[0]), side="left"))
    head = base.at(start.r)
    if start.x > head.xv[0]:  # a moving state a little over the bound between two nodes
        head = Stages(head.r, head.A, head.B, head.C, np.array([start.x]))
    rides = base.riding(target)
    # the earliest node from which the hand can ride with the part to the end of the line
    tail = len(rides) - int(np.argmin(rides[::-1])) if not rides.all() else 0
    lowest = max(start.r, base.r[tail - 1] if tail > 0 else start.r)

    def part_time(s: float) -> float:
        return (s - offset) / speed

    def attempt(s: float):
        """(fits, reach, slow) for a catch at s: fits is None when s is out of reach."""
        k = int(np.searchsorted(base.r, s - 1e-12, side="left"))  # base.r[k] >= s
        on_node = k < len(base.r) and abs(base.r[k] - s) <= 1e-12
        end = base.part(k, k + 1) if on_node else base.at(s)
        if not end.riding(target)[0]:
            return None, None, None
        nodes = base.joined(head, first, k, end)
        fast = reach(nodes, start.x, (target, target), True)
        if fast is None:
            return None, None, None
        arrive = part_time(s) - start.time
        if not start.moving:
            return fast.duration <= arrive, fast, None
        if fast.duration > arrive:
            return False, fast, None
        slow = reach(nodes, start.x, (target, target), False)
        return (slow is not None and arrive <= slow.duration * (1.0 + 1e-9)), fast, slow

    top = min(latest, 1.0)
    fits, fast, slow = attempt(top)
    if fits is None:
        raise NoCatch("speed")
    if not fits:
        late = part_time(top) - start.time
        if fast.duration > late:
            raise NoCatch("window", fast.duration - late)
        raise NoCatch("ahead")
    # bisection over the nodes, then between two of them
    low_k = int(np.searchsorted(base.r, lowest, side="right"))
    high_k = int(np.searchsorted(base.r, top - 1e-12, side="left"))  # base.r[high_k] >= top
    found = (top, fast, slow)
    lo, hi = low_k - 1, min(high_k, len(base.r) - 1)
    while hi - lo > 1:
        middle = (lo + hi) // 2
        result = attempt(float(base.r[middle]))
        if result[0]:
            hi, found = middle, (float(base.r[middle]), result[1], result[2])
        else:
            lo = middle
    a = max(float(base.r[lo]), lowest) if lo >= 0 else lowest
    b = found[0]
    for _ in range(SUBSTEPS):
        middle = 0.5 * (a + b)
        if middle <= start.r:
            break
        result = attempt(middle)
        if result[0]:
            b, found = middle, (middle, result[1], result[2])
        else:
            a = middle
    return _motion(base, found, part_time(found[0]), start, speed, target)


def _motion(base: Stages, found, catch_time: float, start: Start, speed: float, target: float):
    """The nodes of the catch found: the motion to it, then riding with the part to r = 1."""
    s, fast, slow = found
    nodes = fast.stages
    x = fast.x
    if start.moving and slow is not None:
        x = _capped(nodes.r, fast.x, slow.x, catch_time - start.time)
    dt = durations(nodes.r, x)
    # from rest the hand waits to arrive with the part; from a moving state it cannot
    leave = start.time if start.moving else catch_time - float(np.sum(dt))
    times = leave + np.concatenate([[0.0], np.cumsum(dt)])
    after = base.r[base.r > s + 1e-12]
    r = np.concatenate([nodes.r, after])
    rd = np.concatenate([np.sqrt(np.maximum(x, 0.0)), np.full(len(after), speed)])
    times = np.concatenate([times, times[-1] + (after - s) / speed])
    return Catch(r, rd, times, s, float(times[len(nodes.r) - 1]))


def _capped(r: np.ndarray, fast: np.ndarray, slow: np.ndarray, duration: float) -> np.ndarray:
    """The motion between the slowest and the fastest, under a speed cap, that lasts ``duration``.

    max(slow, min(fast, c)) lasts longer as the cap c falls; c is bisected.
    """
    if float(np.sum(durations(r, fast))) >= duration:
        return fast
    low, high = 0.0, float(fast.max())
    for _ in range(60):
        cap = 0.5 * (low + high)
        x = np.maximum(slow, np.minimum(fast, cap))
        if float(np.sum(durations(r, x))) > duration:
            low = cap
        else:
            high = cap
    return np.maximum(slow, np.minimum(fast, high))


def tightened(factors: dict, base: Stages, motion, checked, limits: Limits, excess: dict) -> dict:
    """The node factors narrowed where the smoothed motion passed a limit on the samples.

    A sample at t averages the nodes' motion over [t − 0.75 w, t + 0.75 w]; each
    (kind, joint) that a sample passed by a relative excess e is narrowed by twice e
    (and round-off) at the nodes between those instants' positions, one node beyond, for
    every sample that passed it.

    Args:
        factors: ``{kind: (K, n) array}`` so far (not changed).
        base: the constraints at the path's samples (for the nodes' positions).
        motion: the motion checked (:class:`dpct.planning.motion.Motion`).
        checked: its dense samples.
        limits: the limits the samples were checked against.
        excess: :func:`dpct.planning.dense.excess` of those samples.
    """
    factors = {kind: value.copy() for kind, value in factors.items()}
    values = {"torque": checked.tau, "velocity": checked.qd, "acceleration": checked.qdd}
    reach = motion.lead + 1e-9
    spacing = float(np.max(np.diff(base.r)))
    for (kind, j), e in excess.items():
        lo, hi = limits.bounds(kind)
        column = values[kind][:, j]
        over = (column > hi[j] * (1.0 + 1e-12)) | (column < lo[j] * (1.0 + 1e-12))
        times = checked.t[over]
        if not len(times):
            continue
        low = np.interp(times - reach, motion.times, motion.x1) - spacing
        high = np.interp(times + reach, motion.times, motion.x1) + spacing
        nodes = ((base.r[:, None] >= low) & (base.r[:, None] <= high)).any(axis=1)
        factor = factors.setdefault(kind, np.ones((len(base.r), limits.n)))
        factor[nodes, j] *= 1.0 - 2.0 * e - 1e-9
    return factors


def window(found: Catch, dynamics: PathDynamics, limits: Limits, width: float) -> float:
    """The smoothing window that the jerk and torque rate limits ask of a catch's motion [s].

    Averaging over w turns a step Δ of q̈ (or τ) into a ramp whose rate peaks at Δ / w, and
    any change over a span of w at Δ / w at most. So w must be at least the largest change
    of q̈_j over any span of w, divided by the jerk limit J_j (likewise τ and the torque rate
    limit): a fixed point, reached from ``width`` up in a few steps. The dense check that
    follows has the last word.
    """
    kinds = [k for k in ("jerk", "torque_rate") if limits.has(k)]
    if not kinds:
        return width
    r, rd, times = found.r, found.rd, found.times
    x = rd * rd
    u = np.diff(x) / (2.0 * np.diff(r))
    path = dynamics.path
    _, f1, f2 = path.at(r)
    columns = []
    for kind in kinds:
        lo, hi = limits.bounds(kind)
        bound = np.minimum(-lo, hi)
        if kind == "jerk":
            start, end = (
                f1[:-1] * u[:, None] + f2[:-1] * x[:-1, None],
                f1[1:] * u[:, None] + f2[1:] * x[1:, None],
            )
        else:
            a, b = (
                np.stack([np.interp(r, dynamics.r, c) for c in v.T], axis=1)
                for v in (dynamics.a, dynamics.b)
            )
            start, end = (
                a[:-1] * u[:, None] + b[:-1] * x[:-1, None],
                a[1:] * u[:, None] + b[1:] * x[1:, None],
            )
        columns.append((start / bound, end / bound))
    # each segment's values at its start and end, after rest (0) and before the ride
    t = np.concatenate([[times[0]], np.repeat(times, 2)[1:-1], [times[-1]]])
    values = []
    for start, end in columns:
        inner = np.stack([start, end], axis=1).reshape(-1, start.shape[1])
        values.append(np.vstack([np.zeros((1, start.shape[1])), inner, end[-1:]]))
    v = np.ascontiguousarray(np.hstack(values))
    v = np.where(np.isfinite(v), v, 0.0)
    w = width
    for _ in range(20):
        need = float(_spread(t, v, w).max())
        if need <= w * (1.0 + 1e-6):
            break
        w = need
    return w


# -------------------------------------------------------------------- kernels


@kernel
def _bounds_of(alpha, beta, low, high):  # pragma: no cover
    """The interval [low, high] cut by α x <= β; high < low when it is empty."""
    if alpha > 0.0:
        high = min(high, beta / alpha)
    elif alpha < 0.0:
        low = max(low, beta / alpha)
    elif beta < 0.0:
        high = -1.0
    return low, high


@kernel
def _segment(A, B, C, xv, r, k, lt, ht):  # pragma: no cover
    """The x at node k from which one segment reaches [lt, ht] at node k + 1: (low, high).

    The segment's constraints on (u, x): node k's rows at (u, x), node k + 1's at
    (u, x + 2 h u), x <= x_v at both nodes, x + 2 h u >= 0, and the target. u is eliminated
    pairwise (Fourier–Motzkin): every lower bound on u must lie below every upper bound.
    """
    m = A.shape[1]
    h2 = 2.0 * (r[k + 1] - r[k])
    total = 2 * m + 4
    ua = np.empty(total)
    ub = np.empty(total)
    uc = np.empty(total)
    count = 0
    low, high = 0.0, xv[k]
    for side in range(2):
        for i in range(m):
            if side == 0:
                a, b, c = A[k, i], B[k, i], C[k, i]
            else:
                a, b, c = A[k + 1, i] + h2 * B[k + 1, i], B[k + 1, i], C[k + 1, i]
            if a == 0.0:
                low, high = _bounds_of(b, c, low, high)
            else:
                ua[count], ub[count], uc[count] = a, b, c
                count += 1
    # x + 2hu <= min(xv[k + 1], ht), x + 2hu >= max(0, lt)
    ua[count], ub[count], uc[count] = h2, 1.0, min(xv[k + 1], ht)
    ua[count + 1], ub[count + 1], uc[count + 1] = -h2, -1.0, -max(0.0, lt)
    count += 2
    for i in range(count):
        if ua[i] <= 0.0:
            continue
        for j in range(count):
            if ua[j] >= 0.0:
                continue
            # (C_j - B_j x) / A_j <= (C_i - B_i x) / A_i
            low, high = _bounds_of(
                ub[i] / ua[i] - ub[j] / ua[j], uc[i] / ua[i] - uc[j] / ua[j], low, high
            )
    return low, high


@kernel
def _backward(A, B, C, xv, r, lt, ht, lo, hi) -> bool:  # pragma: no cover
    """The controllable intervals [lo, hi] of every node toward [lt, ht] at the last one.

    Returns:
        False where some node has none.
    """
    size = len(r)
    lo[size - 1] = max(lt, 0.0)
    hi[size - 1] = min(ht, xv[size - 1])
    # the last node's own rows hold at u = 0 for the ride; its own x must satisfy B x <= C
    # only through the segment before it, so nothing more here
    if hi[size - 1] < lo[size - 1] - SLACK * (1.0 + lo[size - 1]):
        return False
    for k in range(size - 2, -1, -1):
        low, high = _segment(A, B, C, xv, r, k, lo[k + 1], hi[k + 1])
        if high < low - SLACK * (1.0 + abs(low)):
            return False
        lo[k], hi[k] = low, max(high, low)
    return True


@kernel
def _forward(A, B, C, xv, r, x0, lo, hi, fastest, x) -> float:  # pragma: no cover
    """The greedy motion from x0 within the sets: the largest (or smallest) u at each node.

    Returns:
        Its duration [s], inf when it stops on the way (x then goes on from 0), -1 where the
        sets do not hold.
    """
    size, m = A.shape
    x[0] = min(max(x0, lo[0]), hi[0])
    duration = 0.0
    for k in range(size - 1):
        h2 = 2.0 * (r[k + 1] - r[k])
        xk = x[k]
        umin = (max(lo[k + 1], 0.0) - xk) / h2
        umax = (min(hi[k + 1], xv[k + 1]) - xk) / h2
        for side in range(2):
            for i in range(m):
                if side == 0:
                    a, b, c = A[k, i], B[k, i], C[k, i]
                else:  # node k + 1's row at (u, x_k + 2 h u)
                    a, b, c = A[k + 1, i] + h2 * B[k + 1, i], B[k + 1, i], C[k + 1, i]
                if a > 0.0:
                    umax = min(umax, (c - b * xk) / a)
                elif a < 0.0:
                    umin = max(umin, (c - b * xk) / a)
        if umax < umin - SLACK * (1.0 + abs(umin)):
            return -1.0
        u = umax if fastest else min(umin, umax)
        x[k + 1] = min(max(xk + h2 * u, lo[k + 1]), hi[k + 1])
        speed = np.sqrt(max(xk, 0.0)) + np.sqrt(max(x[k + 1], 0.0))
        duration += h2 / speed if speed > 0.0 else np.inf  # stopped: it may wait there
    return duration


@kernel
def _spread(t, v, w):  # pragma: no cover
    """The largest change of each column of v (P, n) over any span of w of the times t (P,)."""
    size, n = v.shape
    out = np.zeros(n)
    for i in range(size):
        for k in range(i + 1, size):
            if t[k] - t[i] > w:
                break
            for j in range(n):
                change = abs(v[k, j] - v[i, j])
                if change > out[j]:
                    out[j] = change
    return out
