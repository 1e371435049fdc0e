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
  interval, found from the next one in O(m) per node for m constraints (:func:`_search`);
  the controllable sets back from the catch state (s, x̃2²) follow node by node.
- The greedy pass that takes the largest u keeping x in those sets is the time-optimal motion
  to the catch state (:func:`_search` too); the smallest u gives the slowest.
- A catch at s is possible when the hand, leaving no earlier than it may, arrives no later
  than the part: the fastest motion takes at most t̃(s) − t_leave. From a moving state the
  hand cannot wait, so the slowest motion must not arrive before the part either. Either
  way a catch at s can ride with the part to any later s', so the earliest s is found by
  bisection, first over the nodes, then between two of them, to 2⁻⁷ of a node spacing.

The torque, velocity and acceleration limits are held at the nodes; the jerk and torque
rate are the smoothing's (:func:`window`). Where the smoothed motion passes a limit on the
samples, it is narrowed locally: :func:`stages` takes a factor per node for each kind and
joint (:func:`tightened`). Bounds on u alone (a re-plan's, near its splice) are the stages'
own (:meth:`Stages.bounded`).
"""

from __future__ import annotations

import functools
import weakref
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from dpct.kernel_cache import kernel
from dpct.limit_kinds import ACCELERATION, KINDS, named
from dpct.limits import Limits
from dpct.model.path_dynamics import PathDynamics

#: Bisection steps of the catch position between two nodes: to a node spacing / 2⁷, some
#: 0.05 ms of the part's travel on the examples.
SUBSTEPS = 7
#: Relative slack on the sets' bounds against round-off.
SLACK = 1e-12


@dataclass(frozen=True, eq=False)
class Stages:
    """The linear constraints A u + B x <= C of each node, and bounds on x and u alone.

    A node's rows bind u of both segments it ends (at its own x), as its bounds on u do.

    Attributes:
        r: the nodes, increasing, shape (K,).
        A, B, C: the constraints of each node, shape (K, m); a row (0, 0, 1) is none.
        xv: the largest x = ṙ² the velocity limits allow at each node, shape (K,) [1/s²].
        ulo, uhi: bounds on u = r̈ at each node, shape (K,) [1/s²]; ±inf (the default) for
            none.
    """

    r: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    xv: np.ndarray
    ulo: np.ndarray = None  # type: ignore[assignment]  # None: filled in __post_init__
    uhi: np.ndarray = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        for name, fill in (("ulo", -np.inf), ("uhi", np.inf)):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.full(len(self.r), fill))

    @functools.cached_property
    def segments(self) -> np.ndarray:
        """The x at each segment's start from which it meets its own rows, (2, K − 1).

        Rows low and high; high < low where there is none. The bounds on u and the target of
        a search cut these further in O(m) per node (:func:`_search`); this part, O(m²), is
        done once.
        """
        out = np.empty((2, max(len(self.r) - 1, 0)))
        _intervals(self.nodes, out)
        return out

    @property
    def nodes(self) -> _Nodes:
        """The constraints as the kernels take them."""
        return _Nodes(self.A, self.B, self.C, self.xv, self.r, self.ulo, self.uhi)

    def at(self, s: float) -> Stages:
        """The constraints at one path position, linear between the nodes, as one node.

        A bound infinite at either node is the tighter of the two there.
        """
        k = int(np.clip(np.searchsorted(self.r, s) - 1, 0, len(self.r) - 2))
        w = (s - self.r[k]) / (self.r[k + 1] - self.r[k])

        def mix(v):
            return ((1.0 - w) * v[k] + w * v[k + 1])[None]

        def bound(v, tighter):
            a, b = v[k], v[k + 1]
            return np.array([(1.0 - w) * a + w * b if np.isfinite(a + b) else tighter(a, b)])

        return Stages(
            np.array([s]), mix(self.A), mix(self.B), mix(self.C),
            bound(self.xv, min), bound(self.ulo, max), bound(self.uhi, min),
        )  # fmt: skip

    def part(self, lo: int, hi: int) -> Stages:
        """Nodes lo..hi-1."""
        return Stages(
            *(getattr(self, name)[lo:hi] for name in ("r", "A", "B", "C", "xv", "ulo", "uhi"))
        )

    def bounded(self, low: np.ndarray, high: np.ndarray) -> Stages:
        """These constraints with low <= u <= high at each node too, (K,) each."""
        bounded = Stages(
            self.r, self.A, self.B, self.C, self.xv,
            np.maximum(self.ulo, low), np.minimum(self.uhi, high),
        )  # fmt: skip
        bounded.__dict__["segments"] = self.segments  # the rows' own: the same
        return bounded

    def riding(self, x: float) -> np.ndarray:
        """Whether each node can ride at x = ṙ² with u = 0, shape (K,)."""
        ok = (self.B * x <= self.C + SLACK * np.abs(self.C)).all(axis=1)
        return ok & (x <= self.xv * (1.0 + SLACK)) & (self.ulo <= 0.0) & (self.uhi >= 0.0)


#: The stages of each path dynamics and limits without factors, kept while the dynamics live:
#: every re-plan of a plan asks for the same ones, and their segments (:attr:`Stages.segments`).
_PLAIN: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def stages(dynamics: PathDynamics, limits: Limits, factors: dict | None = None) -> Stages:
    """The constraints at the joint path's samples.

    Args:
        dynamics: the path dynamics (a, b, c, and the path's f', f'').
        limits: the torque, velocity and acceleration limits (others are ignored).
        factors: ``{kind: (K, n) array}`` scaling that kind's bounds at each node (the local
            tightening of the dense check); 1 where absent.
    """
    if factors:
        return _stages(dynamics, limits, factors)
    known = _PLAIN.setdefault(dynamics, {})  # both are compared by identity
    if limits not in known:
        built = _stages(dynamics, limits, {})
        for value in (built.A, built.B, built.C, built.xv):
            value.setflags(write=False)  # shared by every caller: fresh arrays, kept unchanged
        known[limits] = built
    return known[limits]


def _stages(dynamics: PathDynamics, limits: Limits, factors: dict) -> Stages:
    """:func:`stages`, built."""
    f1 = dynamics.path.dq
    size, n = f1.shape
    rows = []
    for kind in KINDS:
        if kind.rows is None:
            continue
        slope, curve, offset = kind.rows(dynamics)
        lo, hi = limits.bounds(kind.name)
        scale = factors.get(kind.name, np.ones((size, n)))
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
    ends = (_node(stages, 0), _node(stages, size - 1))
    lo, hi, fast, slow = (np.empty(size) for _ in range(4))
    durations = _search(
        stages.nodes, stages.segments, _Path(*ends, 1, size), x0, *target, not fastest,
        _Sets(lo, hi, fast, slow),
    )  # fmt: skip
    duration = durations[0] if fastest else durations[1]
    if duration < 0.0:
        return None
    return Reach(stages, lo, hi, fast if fastest else slow, duration)


def _node(stages: Stages, k: int) -> tuple:
    """Node k, as the kernels take one node (:class:`_Path`)."""
    return (
        stages.A[k], stages.B[k], stages.C[k], float(stages.xv[k]), float(stages.r[k]),
        float(stages.ulo[k]), float(stages.uhi[k]),
    )  # fmt: skip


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
        head = Stages(head.r, head.A, head.B, head.C, np.array([start.x]), head.ulo, head.uhi)
    rides = base.riding(target)
    # the earliest node from which the hand can ride with the part to the end of the line
    tail = len(rides) - int(np.argmin(rides[::-1])) if not rides.all() else 0
    lowest = max(start.r, base.r[tail - 1] if tail > 0 else start.r)

    def part_time(s: float) -> float:
        return (s - offset) / speed

    base_nodes, segments = base.nodes, base.segments
    first_node = _node(head, 0)

    def attempt(s: float):
        """(fits, motion) for a catch at s; fits is None when s is out of reach.

        The motion is (the nodes' r, the fastest x, the slowest x or None).
        """
        k = int(np.searchsorted(base.r, s - 1e-12, side="left"))  # base.r[k] >= s
        on_node = k < len(base.r) and abs(base.r[k] - s) <= 1e-12
        end = base.part(k, k + 1) if on_node else base.at(s)
        if not end.riding(target)[0]:
            return None, None
        count = max(k - first, 0) + 2
        lo, hi, fast, slow = (np.empty(count) for _ in range(4))
        quick, slowest = _search(
            base_nodes, segments, _Path(first_node, _node(end, 0), first, count), start.x, target,
            target, start.moving, _Sets(lo, hi, fast, slow),
        )  # fmt: skip
        if quick < 0.0:
            return None, None
        arrive = part_time(s) - start.time
        nodes = np.concatenate([[start.r], base.r[first : first + count - 2], [s]])
        motion = (nodes, fast, slow if start.moving else None)
        if not start.moving:
            return quick <= arrive, motion
        if quick > arrive:
            return False, motion
        return (slowest >= 0.0 and arrive <= slowest * (1.0 + 1e-9)), motion

    top = min(latest, 1.0)
    fits, motion = attempt(top)
    if fits is None:
        raise NoCatch("speed")
    if not fits:
        late = part_time(top) - start.time
        quick = float(np.sum(durations(motion[0], motion[1])))
        if quick > late:
            raise NoCatch("window", quick - late)
        raise NoCatch("ahead")
    found = _bisected(base.r, attempt, lowest, (top, motion), start.r)
    return _motion(base, *found, part_time(found[0]), start, speed)


def _bisected(r: np.ndarray, attempt, lowest: float, found, after: float) -> tuple[float, tuple]:
    """The earliest catch position that ``attempt`` fits, bisected.

    Over the nodes ``r`` first, then :data:`SUBSTEPS` times between two of them.

    Args:
        r: the nodes' path positions.
        attempt: ``s -> (fits, motion)``, monotone in s (all past a fit fit too).
        lowest: the earliest position a catch may be at.
        found: ``(s, motion)`` of a catch known to fit (the latest there may be).
        after: the start's path position; no catch at or before it.

    Returns:
        ``(s, motion)`` of the earliest fit found.
    """
    low_k = int(np.searchsorted(r, lowest, side="right"))
    high_k = int(np.searchsorted(r, found[0] - 1e-12, side="left"))  # r[high_k] >= the fit
    lo, hi = low_k - 1, min(high_k, len(r) - 1)
    while hi - lo > 1:
        middle = (lo + hi) // 2
        fits, motion = attempt(float(r[middle]))
        if fits:
            hi, found = middle, (float(r[middle]), motion)
        else:
            lo = middle
    a = max(float(r[lo]), lowest) if lo >= 0 else lowest
    b = found[0]
    for _ in range(SUBSTEPS):
        between = 0.5 * (a + b)
        if between <= after:
            break
        fits, motion = attempt(between)
        if fits:
            b, found = between, (between, motion)
        else:
            a = between
    return found


def _motion(base: Stages, s: float, motion, catch_time: float, start: Start, speed: float):
    """The nodes of the catch found: the motion to it, then riding with the part to r = 1."""
    r, x, slow = motion
    if slow is not None:
        x = _blended(r, x, slow, catch_time - start.time)
    dt = durations(r, x)
    # from rest the hand waits to arrive with the part; from a moving state it cannot
    leave = start.time if start.moving else catch_time - float(np.sum(dt))
    times = leave + np.concatenate([[0.0], np.cumsum(dt)])
    after = base.r[base.r > s + 1e-12]
    nodes = np.concatenate([r, after])
    rd = np.concatenate([np.sqrt(np.maximum(x, 0.0)), np.full(len(after), speed)])
    times = np.concatenate([times, times[-1] + (after - s) / speed])
    return Catch(nodes, rd, times, s, float(times[len(r) - 1]))


def _blended(r: np.ndarray, fast: np.ndarray, slow: np.ndarray, duration: float) -> np.ndarray:
    """The blend of the slowest and the fastest motion that lasts ``duration``.

    Every limit is linear in the nodes' x (u is their difference), so the motions that
    meet them form a convex set: (1 − λ) slow + λ fast meets them for any λ in [0, 1],
    and lasts longer as λ falls; λ is bisected.
    """
    if float(np.sum(durations(r, fast))) >= duration:
        return fast
    share = _share(r, fast, slow, duration)
    return (1.0 - share) * slow + share * fast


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
    reach = motion.lead + 1e-9
    spacing = float(np.max(np.diff(base.r)))
    for (kind, j), e in excess.items():
        lo, hi = limits.bounds(kind)
        column = named(kind).forms[0].of(checked)[:, j]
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
    steps = _steps(found.r, found.rd, found.times, dynamics, limits, rest=True)
    if steps is None:
        return width
    w = width
    for _ in range(20):
        need = float(_spread(*steps, w, -np.inf).max())
        if need <= w * (1.0 + 1e-6):
            break
        w = need
    return w


def rate_ratio(motion, dynamics: PathDynamics, limits: Limits, since: float) -> float:
    """The largest jerk or torque rate over its limit that a motion's new nodes ask, averaged.

    :func:`window`'s reckoning over the motion's own window, on the spans that end at or
    after ``since`` [s] (where the new nodes begin; the spans before are the old motion's).
    """
    _, steps = _recent_steps(motion, dynamics, limits, since)
    if steps is None or motion.width <= 0.0:
        return 0.0
    return float(_spread(*steps, motion.width, since).max()) / motion.width


def over_rate(motion, dynamics: PathDynamics, limits: Limits, since: float, mark: float):
    """Which of a motion's segments are in a span w that asks too much jerk or torque rate.

    Too much is more than ``mark`` times the limits, by :func:`rate_ratio`'s reckoning; only
    the spans that end at or after ``since`` [s] count. Returns a mask over the segments.
    """
    first, steps = _recent_steps(motion, dynamics, limits, since)
    mask = np.zeros(len(motion.times) - 1, bool)
    if steps is None or motion.width <= 0.0:
        return mask
    points = _over(*steps, motion.width, since, mark * motion.width)
    # point 2 k is segment k's start, 2 k + 1 its end (the last, the ride after it)
    segments = np.flatnonzero(points) // 2
    mask[first + np.minimum(segments, len(mask) - 1 - first)] = True
    return mask


def _recent_steps(motion, dynamics: PathDynamics, limits: Limits, since: float):
    """The segments from one window before ``since`` [s] on: the first's index, their steps.

    :func:`_steps` of them; None without jerk and torque rate limits.
    """
    keep = motion.times >= since - motion.width
    first = max(int(np.argmax(keep)) - 1, 0)
    steps = _steps(
        motion.x1[first:], motion.rd[first:], motion.times[first:], dynamics, limits, rest=False
    )
    return first, steps


def _steps(r, rd, times, dynamics: PathDynamics, limits: Limits, rest: bool):
    """q̈ (and τ) at each segment's start and end over their limits, with their times.

    Returns:
        ``(t (P,), values (P, columns))``, or None without jerk and torque rate limits.
        ``rest``: the motion leaves rest at its first node (a 0 comes before).
    """
    kinds = [k for k in KINDS if k.rate_of and limits.has(k.name)]
    if not kinds:
        return None
    x = rd * rd
    u = np.diff(x) / (2.0 * np.diff(r))
    _, f1, f2 = dynamics.path.at(r)
    columns = []
    for kind in kinds:
        lo, hi = limits.bounds(kind.name)
        bound = np.minimum(-lo, hi)
        if kind.rate_of == ACCELERATION.name:
            slope, curve = f1, f2
        else:
            slope, curve = (
                np.stack([np.interp(r, dynamics.r, c) for c in v.T], axis=1)
                for v in (dynamics.a, dynamics.b)
            )
        start = slope[:-1] * u[:, None] + curve[:-1] * x[:-1, None]
        end = slope[1:] * u[:, None] + curve[1:] * x[1:, None]
        columns.append((start / bound, end / bound))
    # each segment's values at its start and end, then the ride after the last node
    t = np.concatenate([np.repeat(times, 2)[1:-1], [times[-1]]])
    values = []
    for start, end in columns:
        inner = np.stack([start, end], axis=1).reshape(-1, start.shape[1])
        values.append(np.vstack([inner, end[-1:]]))
    if rest:
        t = np.concatenate([[times[0]], t])
        values = [np.vstack([np.zeros((1, v.shape[1])), v]) for v in values]
    v = np.ascontiguousarray(np.hstack(values))
    return np.ascontiguousarray(t), np.where(np.isfinite(v), v, 0.0)


# -------------------------------------------------------------------- kernels

# The kernels' arguments (numba types a named tuple by field): K nodes with m rows
# A u + B x <= C each, u = r̈ and x = ṙ² [1/s²].


class _Nodes(NamedTuple):
    """The constraints of every node, as the kernels take them (:attr:`Stages.nodes`)."""

    A: np.ndarray  # (K, m), the rows' coefficients of u
    B: np.ndarray  # (K, m), their coefficients of x
    C: np.ndarray  # (K, m), their right-hand sides
    xv: np.ndarray  # (K,), the largest x the velocity limits allow [1/s²]
    r: np.ndarray  # (K,), the nodes' path positions [-]
    ulo: np.ndarray  # (K,), the lowest u [1/s²]
    uhi: np.ndarray  # (K,), the highest u [1/s²]


class _Path(NamedTuple):
    """A search's nodes: ``head``, the base's nodes from ``first`` on, then ``tail``.

    One node is a plain tuple (A (m,), B (m,), C (m,), x_v, r, lowest u, highest u), a row
    of :class:`_Nodes` (:func:`_node`): numba unifies a node of read-only arrays (the
    shared stages') with one of writable arrays as plain tuples, not as named ones.
    """

    head: tuple  # the first node
    tail: tuple  # the last node
    first: int  # the base's node that comes second
    size: int  # the search's nodes, head and tail included


class _Sets(NamedTuple):
    """What a search finds at each of its nodes (:func:`_search`, :attr:`_Path.size`)."""

    lo: np.ndarray  # (size,), the controllable intervals' lowest x [1/s²]
    hi: np.ndarray  # (size,), their highest x [1/s²]
    fast: np.ndarray  # (size,), the fastest motion's x [1/s²]
    slow: np.ndarray  # (size,), the slowest motion's x [1/s²], when asked for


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
def _pair(node, after, ua, ub, uc):  # pragma: no cover
    """The interval of x at a node k from which the segment to the next, n, meets its rows.

    The segment's constraints on (u, x): node k's rows at (u, x), node n's at
    (u, x + 2 h u), x <= x_v at both nodes and x + 2 h u >= 0. u is eliminated pairwise
    (Fourier–Motzkin): every lower bound on u must lie below every upper bound. ``node``
    and ``after``: nodes k and n (as :class:`_Path` holds one); ``ua``, ``ub``, ``uc``: room
    for 2 m + 2 rows. The bounds on u alone are not read.
    """
    Ak, Bk, Ck, xk, rk, _, _ = node
    An, Bn, Cn, xn, rn, _, _ = after
    m = len(Ak)
    h2 = 2.0 * (rn - rk)
    count = 0
    low, high = 0.0, xk
    for side in range(2):
        for i in range(m):
            if side == 0:
                a, b, c = Ak[i], Bk[i], Ck[i]
            else:
                a, b, c = An[i] + h2 * Bn[i], Bn[i], Cn[i]
            if a == 0.0:
                low, high = _bounds_of(b, c, low, high)
            else:
                ua[count], ub[count], uc[count] = a, b, c
                count += 1
    ua[count], ub[count], uc[count] = h2, 1.0, xn  # x + 2hu <= x_v at node n
    ua[count + 1], ub[count + 1], uc[count + 1] = -h2, -1.0, 0.0  # x + 2hu >= 0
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
def _intervals(nodes, out) -> None:  # pragma: no cover
    """:func:`_pair` of every segment of the :class:`_Nodes` into out (2, K − 1)."""
    A, B, C, xv, r, ulo, uhi = nodes
    m = A.shape[1]
    ua, ub, uc = np.empty(2 * m + 2), np.empty(2 * m + 2), np.empty(2 * m + 2)
    for k in range(len(r) - 1):
        out[0, k], out[1, k] = _pair(
            (A[k], B[k], C[k], xv[k], r[k], ulo[k], uhi[k]),
            (A[k + 1], B[k + 1], C[k + 1], xv[k + 1], r[k + 1], ulo[k + 1], uhi[k + 1]),
            ua, ub, uc,
        )  # fmt: skip


@kernel
def _pick(nodes, path, i):  # pragma: no cover
    """Node i of a search's :class:`_Path` on the base's :class:`_Nodes`, as a path's."""
    if i == 0:
        return path.head
    if i == path.size - 1:
        return path.tail
    j = path.first + i - 1
    return nodes.A[j], nodes.B[j], nodes.C[j], nodes.xv[j], nodes.r[j], nodes.ulo[j], nodes.uhi[j]


@kernel
def _search(  # noqa: C901 - a numba kernel: its loops run per edge or node, where a call out costs
    nodes, seg, path, x0, lt, ht, both, sets
):  # pragma: no cover
    """Controllable intervals toward [lt, ht] at the last node, and the motions within them.

    Over a search's nodes, the :class:`_Path` ``path`` on the base's :class:`_Nodes`
    (:func:`_pick`). A node's interval is its segment's own (``seg`` (2, K − 1) for the
    base's, :attr:`Stages.segments`; :func:`_pair` for the first and the last), cut by the
    bounds on u and by the next node's interval: some u within the rows and the bounds must
    bring x + 2 h u into [lo, hi] there, each condition linear in x. Then the greedy pass
    from x0 takes the largest u that keeps x in the intervals (and, with ``both``, a second
    pass the smallest). Into ``sets``, a :class:`_Sets`.

    Returns:
        The two motions' durations [s]: −1 where there is none (or it was not asked), inf
        for a motion that stops on the way (x then goes on from 0).
    """
    first, count = path.first, path.size
    lo, hi, fast, slow = sets
    m = nodes.A.shape[1]
    ua, ub, uc = np.empty(2 * m + 2), np.empty(2 * m + 2), np.empty(2 * m + 2)
    last = _pick(nodes, path, count - 1)
    lo[count - 1] = max(lt, 0.0)
    hi[count - 1] = min(ht, last[3])
    if hi[count - 1] < lo[count - 1] - SLACK * (1.0 + lo[count - 1]):
        return -1.0, -1.0
    for k in range(count - 2, -1, -1):
        node, after = _pick(nodes, path, k), _pick(nodes, path, k + 1)
        Ak, Bk, Ck, _, rk, lk, hk = node
        An, Bn, Cn, xn, rn, ln, hn = after
        if k == 0 or k == count - 2:
            low, high = _pair(node, after, ua, ub, uc)
        else:
            low, high = seg[0, first + k - 1], seg[1, first + k - 1]
        h2 = 2.0 * (rn - rk)
        top, bottom = hi[k + 1], lo[k + 1]
        under, over = max(lk, ln), min(hk, hn)  # the bounds on this segment's u
        if top < 0.0 or bottom > xn or under > over:
            return -1.0, -1.0
        low, high = _bounds_of(-1.0, h2 * over - bottom, low, high)  # x + 2 h over >= bottom
        low, high = _bounds_of(1.0, top - h2 * under, low, high)  # x + 2 h under <= top
        for side in range(2):
            for i in range(m):
                if side == 0:
                    a, b, c = Ak[i], Bk[i], Ck[i]
                else:
                    a, b, c = An[i] + h2 * Bn[i], Bn[i], Cn[i]
                if a < 0.0:  # u >= (c - b x) / a must allow x + 2hu <= top, and u <= over
                    low, high = _bounds_of(1.0 - h2 * b / a, top - h2 * c / a, low, high)
                    low, high = _bounds_of(b, c - a * over, low, high)
                elif a > 0.0:  # u <= (c - b x) / a must allow x + 2hu >= bottom, u >= under
                    low, high = _bounds_of(h2 * b / a - 1.0, h2 * c / a - bottom, low, high)
                    low, high = _bounds_of(b, c - a * under, low, high)
        if high < low - SLACK * (1.0 + abs(low)):
            return -1.0, -1.0
        lo[k], hi[k] = low, max(high, low)
    if not (lo[0] - SLACK * (1.0 + lo[0]) <= x0 <= hi[0] + SLACK * (1.0 + hi[0])):
        return -1.0, -1.0
    durations = np.full(2, -1.0)
    for pass_ in range(2 if both else 1):
        x = fast if pass_ == 0 else slow
        x[0] = min(max(x0, lo[0]), hi[0])
        duration = 0.0
        for k in range(count - 1):
            Ak, Bk, Ck, _, rk, lk, hk = _pick(nodes, path, k)
            An, Bn, Cn, xn, rn, ln, hn = _pick(nodes, path, k + 1)
            h2 = 2.0 * (rn - rk)
            now = x[k]
            umin = max((max(lo[k + 1], 0.0) - now) / h2, lk, ln)
            umax = min((min(hi[k + 1], xn) - now) / h2, hk, hn)
            for side in range(2):
                for i in range(m):
                    if side == 0:
                        a, b, c = Ak[i], Bk[i], Ck[i]
                    else:  # node n's row at (u, x_k + 2 h u)
                        a, b, c = An[i] + h2 * Bn[i], Bn[i], Cn[i]
                    if a > 0.0:
                        umax = min(umax, (c - b * now) / a)
                    elif a < 0.0:
                        umin = max(umin, (c - b * now) / a)
            if umax < umin - SLACK * (1.0 + abs(umin)):
                duration = -1.0
                break
            u = umax if pass_ == 0 else min(umin, umax)
            x[k + 1] = min(max(now + h2 * u, lo[k + 1]), hi[k + 1])
            speed = np.sqrt(max(now, 0.0)) + np.sqrt(max(x[k + 1], 0.0))
            duration += h2 / speed if speed > 0.0 else np.inf  # stopped: it may wait there
        durations[pass_] = duration
    return durations[0], durations[1]


@kernel
def _spread(t, v, w, after):  # pragma: no cover
    """The largest change of each column of v (P, n) over any span of w of the times t (P,).

    Only the spans that end at or after ``after`` count.
    """
    size, n = v.shape
    out = np.zeros(n)
    for i in range(size):
        for k in range(i + 1, size):
            if t[k] - t[i] > w:
                break
            if t[k] < after:
                continue
            for j in range(n):
                change = abs(v[k, j] - v[i, j])
                if change > out[j]:
                    out[j] = change
    return out


@kernel
def _over(t, v, w, after, limit):  # pragma: no cover
    """The points of the spans of w whose change of some column of v passes ``limit``.

    Only the spans ending at or after ``after`` count. Returns a mask (P,).
    """
    size, n = v.shape
    out = np.zeros(size, np.bool_)
    for i in range(size):
        for k in range(i + 1, size):
            if t[k] - t[i] > w:
                break
            if t[k] < after:
                continue
            for j in range(n):
                if abs(v[k, j] - v[i, j]) > limit:
                    for p in range(i, k + 1):
                        out[p] = True
                    break
    return out


@kernel
def _share(r, fast, slow, duration):  # pragma: no cover
    """The λ for which (1 − λ) slow + λ fast lasts ``duration``."""
    low, high = 0.0, 1.0
    for _ in range(50):
        share = 0.5 * (low + high)
        total = 0.0
        for k in range(len(r) - 1):
            a = np.sqrt(max((1.0 - share) * slow[k] + share * fast[k], 0.0))
            b = np.sqrt(max((1.0 - share) * slow[k + 1] + share * fast[k + 1], 0.0))
            total += 2.0 * (r[k + 1] - r[k]) / (a + b) if a + b > 0.0 else np.inf
        if total > duration:
            low = share
        else:
            high = share
    return high
