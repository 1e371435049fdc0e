"""A re-catch planned as a jerk-limited motion of the averaged hand (docs/design.md §11.3).

A re-plan keeps the old window w = 2a, so its new nodes must keep the averaged motion's
jerk, (u(τ + a) − u(τ − a)) / (2a) of the nodes' r̈ u, within the limit for every τ: a
condition between nodes a time apart, which the reachable sets of
:mod:`dpct.planning.catch` cannot hold. Here the averaged motion is planned itself:

- F = B_a r, the nodes averaged over the first window, is a third-order motion. From its
  state at τ0 = anchor − a, which the old nodes alone fix, Ruckig (Berscheid and Kröger,
  RSS 2021) gives the time-optimal jerk-limited motion onto the part, in the part's frame
  (a constant belt speed), under constant bounds on ṙ, r̈ and r⃛ that hold along the rest of
  the line: the torque, velocity and acceleration rows of every node at the slowest and
  fastest speed the motion may take, and the jerk less what f'' and f''' take at those.
- The nodes follow by deconvolution: F⃛(τ) = (u(τ + a) − u(τ − a)) / (2a), so
  u(θ) = u(θ − w) + w F⃛(θ − a) from the anchor on, from the old nodes' r̈ before it. After
  the catch F⃛ = 0 and u repeats with period w: the nodes weave about the part's line by a
  millimetre or so, and their average rides it exactly.
- The motion handed on is the second average of F, over s w: within (s w)² F⃛ / 24 of F
  while the jerk steps, and on the part from s w / 2 after F is.

Samples over a limit scale the bounds down by their ratio, for a few rounds; where no
round holds, or Ruckig finds no motion, the caller's reachable-set search plans instead.
"""

from __future__ import annotations

import numpy as np

from dpct.limits import Limits
from dpct.planning.catch import Stages
from dpct.planning.motion import Motion

#: How much faster than the faster of the hand and the part the motion may go, for the
#: bounds on r̈ and r⃛ that depend on the speed.
SPEED_ROOM = 1.3


def bounds(
    stages: Stages, path, limits: Limits, start: float, end: float, speed: float, accel: float
) -> tuple[float, float, float, float] | None:
    """Constant (ṙ_max, r̈_min, r̈_max, r⃛_max) that hold on the nodes from ``start`` to ``end``.

    Args:
        stages: the node constraints (torque, acceleration, velocity).
        path: the joint path (f', f'', f''').
        limits: the limits, for the jerk.
        start: where the stretch of line the motion covers until the catch begins [-].
        end: where it ends [-].
        speed: the highest speed it may take [1/s].
        accel: the largest |r̈| it may take [1/s²].

    Returns:
        None where the bounds leave no room: a node that cannot hold the speed, or a jerk
        that f'' and f''' use up.
    """
    spacing = stages.r[1] - stages.r[0]
    keep = (stages.r >= start - spacing) & (stages.r <= end + spacing)
    xv = float(np.min(stages.xv[keep]))
    top = min(speed, np.sqrt(xv))
    x = top * top
    A, B, C = stages.A[keep], stages.B[keep], stages.C[keep]
    with np.errstate(divide="ignore", invalid="ignore"):
        at = [(C - B * s) / A for s in (0.0, x)]  # A u <= C - B x at both speeds
    high = min(float(np.min(np.where(A > 0, v, np.inf))) for v in at)
    low = max(float(np.max(np.where(A < 0, v, -np.inf))) for v in at)
    if not (low < 0.0 < high):
        return None
    lo, hi = limits.bounds("jerk")
    jerk = np.minimum(-lo, hi)
    r = stages.r[keep]
    _, f1, f2 = path.at(r)
    f3 = path.third(r)
    reach = max(abs(low), high, abs(accel))
    room = jerk[None, :] - 3.0 * np.abs(f2) * top * reach - np.abs(f3) * top**3
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = np.where(np.abs(f1) > 1e-12, room / np.abs(f1), np.inf)
    j = float(np.min(rate))
    if not (np.isfinite(j) and j > 0.0):
        return None
    return top, low, high, j


def reach(state, part_speed: float, phases) -> tuple[float, float]:
    """The highest speed [1/s] and |r̈| [1/s²] of the averaged hand along ``phases``."""
    v, acc = state[1] + part_speed, state[2]
    fastest, hardest = v, abs(acc)
    for duration, jerk in phases:
        ends = [duration]
        if jerk != 0.0 and 0.0 < -acc / jerk < duration:
            ends.insert(0, -acc / jerk)  # where r̈ crosses 0: a speed extreme
        for t in ends:
            fastest = max(fastest, v + acc * t + 0.5 * jerk * t * t)
        v, acc = v + acc * duration + 0.5 * jerk * duration**2, acc + jerk * duration
        hardest = max(hardest, abs(acc))
    return fastest, hardest


def profile(state, part_speed: float, limits4) -> list[tuple[float, float]] | None:
    """The time-optimal jerk profile onto the part: (duration [s], r⃛ [1/s³]) phases.

    ``state`` is (e, ė, ë), the averaged hand less the part, in path units. None where
    Ruckig finds none.
    """
    from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

    top, low, high, jerk = limits4
    given = InputParameter(1)
    given.current_position, given.current_velocity = [state[0]], [state[1]]
    given.current_acceleration = [state[2]]  # Ruckig brakes first where it is over a bound
    given.target_position, given.target_velocity, given.target_acceleration = [0.0], [0.0], [0.0]
    given.max_velocity, given.min_velocity = [top - part_speed], [-part_speed]
    given.max_acceleration, given.min_acceleration = [high], [low]
    given.max_jerk = [jerk]
    trajectory = Trajectory(1)
    try:  # Ruckig refuses a state it cannot bring within the bounds, among others
        result = Ruckig(1).calculate(given, trajectory)
    except RuckigError:
        return None
    if result not in (Result.Working, Result.Finished):
        return None
    found = trajectory.profiles[0][0]
    phases = []
    brake = found.brake
    if brake.duration > 0.0:
        phases += [(float(t), float(j)) for t, j in zip(brake.t, brake.j, strict=True) if t > 0]
    phases += [(float(t), float(j)) for t, j in zip(found.t, found.j, strict=True) if t > 0]
    return phases


def nodes(motion: Motion, anchor, phases, until: float):
    """The nodes from the anchor on whose first average follows the jerk ``phases``.

    Args:
        motion: the old motion (its nodes before the anchor give u there).
        anchor: the anchor: the old nodes kept before it, and their time, r and ṙ there.
        phases: (duration, r⃛) of the averaged motion from τ0 = anchor − a on.
        until: the last time the nodes must reach [s].

    Returns:
        (x1, rd, times) from the anchor on, or None where the nodes would stop.
    """
    w = motion.width
    a = 0.5 * w
    start = anchor.time - a
    edges = start + np.concatenate([[0.0], np.cumsum([d for d, _ in phases])])
    jerks = np.array([j for _, j in phases])
    old_times = motion.times[: anchor.kept + 1]
    old_u = np.diff(motion.rd[: anchor.kept + 1]) / np.maximum(np.diff(old_times), 1e-300)

    def jerk_at(tau: np.ndarray) -> np.ndarray:
        k = np.searchsorted(edges, tau, side="right") - 1
        inside = (k >= 0) & (k < len(jerks))
        return np.where(inside, jerks[np.clip(k, 0, len(jerks) - 1)], 0.0)

    def old_at(theta: np.ndarray) -> np.ndarray:
        k = np.clip(np.searchsorted(old_times, theta, side="right") - 1, 0, len(old_u) - 1)
        return np.where(theta < old_times[0], 0.0, old_u[k])  # at rest before the first node

    periods = int(np.ceil((until - anchor.time) / w)) + 1
    # the breakpoints of u: the old ones and the jerk's, a window apart from the anchor on
    seeds = np.concatenate([old_times[old_times >= anchor.time - w] + w, edges + a])
    points = np.concatenate([seeds + k * w for k in range(periods)] + [[anchor.time]])
    points = np.unique(points[(points >= anchor.time) & (points <= until)])
    points = np.append(points, until) if points[-1] < until else points
    middles = 0.5 * (points[:-1] + points[1:])
    u = np.zeros_like(middles)
    back = middles.copy()
    while True:  # u(θ) = u(θ − w) + w F⃛(θ − a), back to the old nodes
        live = back >= anchor.time
        if not live.any():
            break
        u[live] += w * jerk_at(back[live] - a)
        back[live] -= w
    u += old_at(back)
    dt = np.diff(points)
    rd = anchor.rd + np.concatenate([[0.0], np.cumsum(u * dt)])
    if np.any(rd[1:] <= 0.0):
        return None
    x1 = anchor.r + np.concatenate([[0.0], np.cumsum(rd[:-1] * dt + 0.5 * u * dt * dt)])
    return x1, rd, points
