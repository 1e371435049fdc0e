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
#: Each bound of the profile is loosened up to this factor over the stretch's constant one,
#: in this many bisection steps, against the limits along the profile itself (:func:`loosened`).
LOOSEN = 1.5
LOOSEN_STEPS = 4
#: Samples of each phase of the profile, its ends included, for :func:`holds`.
PHASE_SAMPLES = 12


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


def profile(
    state, part_speed: float, limits4, speed_only: bool = False
) -> list[tuple[float, float]] | None:
    """The time-optimal jerk profile onto the part: (duration [s], r⃛ [1/s³]) phases.

    ``state`` is (e, ė, ë), the averaged hand less the part, in path units. With
    ``speed_only``, onto the part's speed only (ė = ë = 0), its offset e left as it comes.
    None where Ruckig finds none.
    """
    from ruckig import ControlInterface, InputParameter, Result, Ruckig, RuckigError, Trajectory

    top, low, high, jerk = limits4
    given = InputParameter(1)
    given.current_position, given.current_velocity = [state[0]], [state[1]]
    given.current_acceleration = [state[2]]  # Ruckig brakes first where it is over a bound
    given.target_position, given.target_velocity, given.target_acceleration = [0.0], [0.0], [0.0]
    given.max_velocity, given.min_velocity = [top - part_speed], [-part_speed]
    given.max_acceleration, given.min_acceleration = [high], [low]
    given.max_jerk = [jerk]
    if speed_only:
        given.control_interface = ControlInterface.Velocity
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


def trace(
    state: tuple[float, float, float], part_speed: float, start: tuple[float, float], phases
) -> tuple[np.ndarray, ...]:
    """Samples (r, ṙ, r̈, r⃛) of the averaged hand along ``phases``, each phase's ends included.

    Args:
        state: (e, ė, ë) at τ0, the averaged hand less the part [-, 1/s, 1/s²].
        part_speed: the part's speed [1/s].
        start: (τ0 [s], the part's r at τ = 0 [-]).
        phases: (duration [s], r⃛ [1/s³]) from τ0 on.
    """
    durations = np.array([d for d, _ in phases])
    jerks = np.array([j for _, j in phases])
    begins = np.empty((len(phases), 4))  # e, ė, ë, τ at each phase's start
    (e, v, a), tau = state, start[0]
    for k, (duration, jerk) in enumerate(phases):
        begins[k] = e, v, a, tau
        e += duration * (v + duration * (0.5 * a + duration * jerk / 6.0))
        v += duration * (a + 0.5 * jerk * duration)
        a += jerk * duration
        tau += duration
    s = durations[:, None] * np.linspace(0.0, 1.0, PHASE_SAMPLES)[None, :]
    e0, v0, a0, tau0 = (begins[:, i, None] for i in range(4))
    j = jerks[:, None]
    r = start[1] + part_speed * (tau0 + s) + e0 + s * (v0 + s * (0.5 * a0 + s * j / 6.0))
    rd = part_speed + v0 + s * (a0 + 0.5 * j * s)
    return r.ravel(), rd.ravel(), (a0 + j * s).ravel(), np.broadcast_to(j, s.shape).ravel()


def holds(stages: Stages, jerk_rows, samples) -> bool:
    """Whether the limits hold at each of the averaged hand's ``samples`` (:func:`trace`).

    At both nodes about each sample (so on their linear blend between them too): the
    torque, velocity and acceleration rows at its r̈ and ṙ, and the joint jerk
    f′ r⃛ + 3 f″ ṙ r̈ + f‴ ṙ³.

    Args:
        stages: the node constraints (torque, acceleration, velocity).
        jerk_rows: (f′, f″, f‴ at the nodes, each (K, n) [rad], the jerk's (min, max) [rad/s³]).
        samples: (r, ṙ, r̈, r⃛), each (S,).
    """
    r, rd, rdd, rddd = samples
    k = np.clip(np.searchsorted(stages.r, r) - 1, 0, len(stages.r) - 2)
    node = np.concatenate([k, k + 1])
    rd, rdd, rddd = np.tile(rd, 2), np.tile(rdd, 2), np.tile(rddd, 2)
    x = rd * rd
    C = stages.C[node]
    over = stages.A[node] * rdd[:, None] + stages.B[node] * x[:, None] - C
    if np.any(over > 1e-9 * np.abs(C)) or np.any(x > stages.xv[node]):
        return False
    if np.any(rdd < stages.ulo[node]) or np.any(rdd > stages.uhi[node]):
        return False
    f1, f2, f3, (lo, hi) = jerk_rows
    jerk = (
        f1[node] * rddd[:, None]
        + 3.0 * f2[node] * (rd * rdd)[:, None]
        + f3[node] * (x * rd)[:, None]
    )
    return bool(np.all(jerk >= lo) and np.all(jerk <= hi))


def loosened(stages: Stages, path, limits: Limits, state, part_speed: float, start, held):
    """The bounds ``held`` loosened as far as the profile they give still holds the limits.

    The constant bounds hold on the whole stretch at its worst speed, far tighter than the
    limits where the profile actually is: a hand accelerating at 3.5/s² where the stretch's
    end allows 3.0/s² would first brake to 3.0. Here r̈_max, r̈_min and r⃛_max in turn are
    bisected up to :data:`LOOSEN` times their value, for the loosest whose profile
    :func:`holds` at every sample.

    Args:
        stages: the node constraints (torque, acceleration, velocity).
        path: the joint path (f′, f″, f‴).
        limits: the limits, for the jerk.
        state: (e, ė, ë) at τ0, the averaged hand less the part [-, 1/s, 1/s²].
        part_speed: the part's speed [1/s].
        start: (τ0 [s], the part's r at τ = 0 [-]).
        held: (ṙ_max, r̈_min, r̈_max, r⃛_max) from :func:`bounds`.

    Returns:
        The bounds, and their profile (None where Ruckig finds none).
    """
    _, f1, f2 = path.at(stages.r)
    jerk_rows = (f1, f2, path.third(stages.r), limits.bounds("jerk"))
    best = list(held)
    for index in (2, 1, 3):  # r̈_max, r̈_min, r⃛_max
        low, high = 1.0, LOOSEN
        for step in range(LOOSEN_STEPS + 1):  # the loosest first: it often holds
            factor = high if step == 0 else 0.5 * (low + high)
            trial = (*best[:index], held[index] * factor, *best[index + 1 :])
            phases = profile(state, part_speed, trial)
            fits = phases is not None and holds(
                stages, jerk_rows, trace(state, part_speed, start, phases)
            )
            low, high = (factor, high) if fits else (low, factor)
            if fits and step == 0:
                break
        best[index] = held[index] * low
    return tuple(best), profile(state, part_speed, tuple(best))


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
    points = points[np.concatenate([[True], np.diff(points) > 1e-9])]  # no zero-length segments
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
