"""The path motion r(t) of a plan: the DP's nodes, smoothed in time to be C³.

The DP path has constant r̈ on each segment, so r̈ steps at every node (docs/design.md §2.2). A
controller needs q, q̇ and q̈ continuous and the jerk bounded, so a plan checked on its samples
(``[limits] check = "samples"``, the default) follows that motion averaged twice: over a
window w, then over w/2, each window centred on its instant,

    r̃ = B_{w/2} B_w r,   (B_w f)(t) = (1/w) ∫ f(s) ds over [t − w/2, t + w/2].

Averaging commutes with differentiation, and B_w f' = (f(t + w/2) − f(t − w/2)) / w, so each
derivative of r̃ is a double difference, in closed form, of a lower derivative or an
antiderivative of r: r̃ of ∬r, ṙ̃ of ∫r, r̃̈ of r and r̃⃛ of ṙ (:func:`_averaged`, with
the integrals taken from the window's start, so that a long window keeps r to 1e-15). Since ṙ is
continuous, the jerk r̃⃛ is too (a controller that interpolates quintically between samples
then sees no step of jerk to overshoot), and r̃⁗ is bounded. A jump Δ of r̈ becomes a ramp of
r̃̈ over 1.5 w whose jerk peaks at Δ / w, as in an S-curve, so a wider window bounds the jerk
more tightly.

Where r is linear over [t − 0.75 w, t + 0.75 w], r̃ = r (the average of a line is the line):
once the hand has ridden with the part for 0.75 w, the smoothed hand is on it too. Before the
motion starts r = 0, and after the last node r goes on at the last node's speed (the part's
speed for tracking, rest for the traverse). So the smoothed motion leaves rest 0.75 w before
the DP motion does (the planner starts the DP that much late), with r̈ = r⃛ = 0.

A width of 0 gives the DP motion itself, with its steps in r̈ (``check = "nodes"``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dpct.arrays import frozen
from dpct.kernel_cache import kernel

#: The second average's window, as a fraction of the first's.
SECOND_WINDOW = 0.5


@dataclass(frozen=True, eq=False)
class Motion:
    """r(t) of a path of constant-r̈ segments, rest before it, averaged over two windows.

    Attributes:
        x1: path parameter at the nodes, increasing from 0 to 1, shape (N + 1,).
        rd: path speed at the nodes, shape (N + 1,) [1/s]; rd[0] = 0 (from rest).
        times: node times from t0, increasing, shape (N + 1,) [s].
        width: the first average's window w [s]; 0 for none.
        second: the second average's window as a fraction of w, in (0, 1].
    """

    x1: np.ndarray
    rd: np.ndarray
    times: np.ndarray
    width: float = 0.0
    second: float = SECOND_WINDOW

    def __post_init__(self) -> None:
        size = len(self.x1)
        for name in ("x1", "rd", "times"):
            value = frozen(getattr(self, name), contiguous=True)
            if value.shape != (size,):
                raise ValueError(f"Motion.{name} has shape {value.shape}, expected ({size},)")
            object.__setattr__(self, name, value)
        if not (np.isfinite(self.width) and self.width >= 0.0):
            raise ValueError(f"Motion.width must be finite and >= 0, got {self.width}")
        if not 0.0 < self.second <= 1.0:
            raise ValueError(f"Motion.second must be in (0, 1], got {self.second}")

    @property
    def lead(self) -> float:
        """How long before the DP motion the smoothed one leaves rest [s]; :func:`lead`."""
        return lead(self.width, self.second)

    @property
    def start(self) -> float:
        """First instant at which the motion leaves rest [s]."""
        return float(self.times[0]) - self.lead

    @property
    def end(self) -> float:
        """Instant from which r̈ = 0 for good: the last node, plus 0.75 w [s]."""
        return float(self.times[-1]) + self.lead

    def state(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """r, ṙ [1/s], r̈ [1/s²] and r⃛ [1/s³] at times t from t0 [s], each shaped like t.

        Without smoothing r⃛ is 0 inside each segment (its steps at the nodes are impulses).
        r is clipped to [0, 1] against round-off.
        """
        t = np.asarray(t, dtype=float)
        flat = np.ascontiguousarray(t).reshape(-1)
        if self.width == 0.0:
            _, _, r, rd, rdd = _levels(self.x1, self.rd, self.times, flat)
            state = (r, rd, rdd, np.zeros_like(r))
        else:
            a, b = 0.5 * self.width, 0.5 * self.second * self.width
            state = tuple(_averaged(self.x1, self.rd, self.times, flat, a, b) / (4.0 * a * b))
        state = (np.clip(state[0], 0.0, 1.0), *state[1:])
        return tuple(value.reshape(t.shape) for value in state)

    def first_average(self, t: float) -> tuple[float, float, float]:
        """F, Ḟ [1/s] and F̈ [1/s²] of the nodes averaged over the first window w alone, at t.

        F = B_w r is what the second window then averages; a re-plan that plans F itself
        (:mod:`dpct.planning.jerk_catch`) starts from it. Needs ``width`` > 0.
        """
        a = 0.5 * self.width
        levels = _levels(self.x1, self.rd, self.times, np.array([t - a, t + a]))
        first, r, rd = levels[1], levels[2], levels[3]
        return (
            float(first[1] - first[0]) / (2 * a),
            float(r[1] - r[0]) / (2 * a),
            float(rd[1] - rd[0]) / (2 * a),
        )


def lead(width: float, second: float = SECOND_WINDOW) -> float:
    """How long a motion averaged over ``width`` [s], then ``second`` of it, leads its nodes.

    That is (1 + second) w / 2 [s]: 0.75 w with the default second window.
    """
    return 0.5 * (1.0 + second) * width


def _levels(x1, rd, times, t) -> np.ndarray:
    """∬r, ∫r (from the start), r, ṙ and r̈ of the unsmoothed motion at times t (K,), (5, K).

    Rest at r = 0 until times[0]; constant r̈ between nodes; after the last node, r goes on
    at the last node's speed, from r = x1[-1]. The segments are found here, and the arrays
    made, so that the compiled kernel needs neither numba's searchsorted nor its allocators.
    """
    n = len(x1) - 1
    segments = np.clip(np.searchsorted(times, t, side="right") - 1, 0, n - 1)
    out, integrals = np.zeros((5, len(t))), np.zeros((2, n + 1))
    _levels_into(x1, rd, times, t, segments, out, integrals)
    return out


#: The four corners of the double average, earliest first: shifts in units of (a, b) and signs.
_CORNERS = ((-1.0, -1.0, 1.0), (-1.0, 1.0, -1.0), (1.0, -1.0, -1.0), (1.0, 1.0, 1.0))


def _averaged(x1, rd, times, t, a: float, b: float) -> np.ndarray:
    """4ab times r̃ and its first three derivatives at times t (K,): double differences, (4, K).

    Each is Σ ± L(t ± a ± b) of a level L of :func:`_levels` (∬r for r̃, ∫r for its speed,
    r and ṙ for the rest). Affine terms in t cancel from that sum, so ∫r and ∬r are taken from
    the earliest corner, t - a - b, on, in time measured from t, rather than from t0: ∬r from
    t0 grows like t² (10⁵ after 400 s), and its double difference over a 50 ms window kept
    only 10⁻⁸ of r, which differentiating q at 1 kHz turned into a velocity error of
    10⁻⁷ rad/s on a slow belt (docs/design.md §10).
    """
    n = len(x1) - 1
    shifts = np.array([da * a + db * b for da, db, _ in _CORNERS])
    signs = np.array([sign for _, _, sign in _CORNERS])
    corners = t[None, :] + shifts[:, None]
    segments = np.clip(np.searchsorted(times, corners, side="right") - 1, 0, n - 1)
    segments[corners >= times[n]] = n
    out = np.zeros((4, len(t)))
    _averaged_into(x1, rd, times, t, shifts, signs, segments, out)
    return out


@kernel
def _averaged_into(x1, rd, times, t, shifts, signs, segments, out) -> None:  # pragma: no cover
    """:func:`_averaged` into out (4, K); ``segments`` (4, K) holds each corner's segment.

    Segment n is the ride after the last node. For each sample a walk steps from the
    earliest corner (or node 0, if that is before the motion, where r and its integrals are
    0) to the others through the nodes between, accumulating ∫r and ∬r, in time from t.
    """
    n = len(x1) - 1
    for j in range(len(t)):
        origin = t[j]
        k, p, r, v, first, second = -1, 0.0, 0.0, 0.0, 0.0, 0.0
        for c in range(4):
            s = shifts[c]
            if origin + s <= times[0]:
                continue  # at rest: every level is 0
            if k < 0:  # the walk starts at the first corner in motion, or at node 0
                k, p = (segments[0, j], s) if c == 0 else (0, times[0] - origin)
                acc = 0.0 if k == n else (rd[k + 1] - rd[k]) / (times[k + 1] - times[k])
                tau = p - (times[k] - origin)
                r, v = x1[k] + tau * (rd[k] + 0.5 * acc * tau), rd[k] + acc * tau
            while True:  # on to the corner, one node at a time
                acc = 0.0 if k == n else (rd[k + 1] - rd[k]) / (times[k + 1] - times[k])
                last = k >= segments[c, j]
                tau = (s if last else times[k + 1] - origin) - p
                second += tau * (first + tau * (0.5 * r + tau * (v / 6.0 + tau * acc / 24.0)))
                first += tau * (r + tau * (0.5 * v + tau * acc / 6.0))
                r += tau * (v + 0.5 * acc * tau)
                v += acc * tau
                if last:
                    p = s
                    break
                k += 1
                p, r, v = times[k] - origin, x1[k], rd[k]
            sign = signs[c]
            out[0, j] += sign * second
            out[1, j] += sign * first
            out[2, j] += sign * r
            out[3, j] += sign * v


@kernel
def _levels_into(x1, rd, times, t, segments, out, integrals) -> None:  # pragma: no cover
    """:func:`_levels` into out; ``integrals`` (2, N + 1) receives ∫r and ∬r at the nodes."""
    n = len(x1) - 1
    first, second = integrals[0], integrals[1]
    for k in range(n):
        dt = times[k + 1] - times[k]
        a = (rd[k + 1] - rd[k]) / dt
        first[k + 1] = first[k] + dt * (x1[k] + dt * (0.5 * rd[k] + dt * a / 6.0))
        second[k + 1] = second[k] + dt * (
            first[k] + dt * (0.5 * x1[k] + dt * (rd[k] / 6.0 + dt * a / 24.0))
        )
    for j in range(len(t)):
        if t[j] <= times[0]:
            continue  # at rest
        if t[j] >= times[n]:
            k, a, tau = n, 0.0, t[j] - times[n]
        else:
            k = segments[j]
            a, tau = (rd[k + 1] - rd[k]) / (times[k + 1] - times[k]), t[j] - times[k]
        out[0, j] = second[k] + tau * (
            first[k] + tau * (0.5 * x1[k] + tau * (rd[k] / 6.0 + tau * a / 24.0))
        )
        out[1, j] = first[k] + tau * (x1[k] + tau * (0.5 * rd[k] + tau * a / 6.0))
        out[2, j] = x1[k] + tau * (rd[k] + 0.5 * a * tau)
        out[3, j] = rd[k] + a * tau
        out[4, j] = a
