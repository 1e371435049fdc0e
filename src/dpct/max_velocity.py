"""The maximum-velocity curve: the highest path speed the torque and velocity limits allow."""

from __future__ import annotations

import numpy as np

from dpct.limits import Limits
from dpct.path_dynamics import PathDynamics


def max_velocity_curve(dynamics: PathDynamics, limits: Limits) -> np.ndarray:
    """Largest ṙ at each sample for which some r̈ meets every torque and velocity limit.

    With s = ṙ², each joint's torque limit lo ≤ a r̈ + b s + c ≤ hi bounds r̈ between two
    lines in s; a speed is feasible when the largest lower bound is below the smallest upper
    bound, i.e. when every pair of lines does not cross. The curve is exact for the static
    limits, found from the pairwise crossings.

    Args:
        dynamics: the path dynamics.
        limits: the limits; acceleration and jerk limits are not used.

    Returns:
        The speed bound at each sample, shape (N,) [1/s]; ``inf`` where nothing bounds it,
        0 where even rest needs too much torque.
    """
    a, b, c = dynamics.a, dynamics.b, dynamics.c
    lo, hi = limits.bounds("torque")
    size = len(dynamics.r)
    # Each joint gives r̈ >= p + q s (lower) and r̈ <= u + v s (upper); where a = 0 it gives
    # lo <= b s + c <= hi instead.
    with np.errstate(divide="ignore", invalid="ignore"):
        positive = a > 0
        first = (lo - c) / a
        second = (hi - c) / a
        low_p = np.where(positive, first, second)
        up_p = np.where(positive, second, first)
        low_q = up_q = -b / a
    s_max = np.full(size, np.inf)
    feasible_at_rest = np.all((c >= lo) & (c <= hi), axis=1)
    n = limits.n
    for i in range(n):
        for j in range(n):
            # need low_p[i] + low_q[i] s <= up_p[j] + up_q[j] s  <=>  k s <= m
            with np.errstate(invalid="ignore"):  # inf - inf where a joint is unlimited
                k = low_q[:, i] - up_q[:, j]
                m = up_p[:, j] - low_p[:, i]
            valid = np.isfinite(k) & np.isfinite(m) & (np.abs(a[:, i]) > 0) & (np.abs(a[:, j]) > 0)
            with np.errstate(divide="ignore", invalid="ignore"):
                bound = np.where(valid & (k > 0), m / k, np.inf)
            s_max = np.minimum(s_max, bound)
        zero = np.abs(a[:, i]) == 0
        if np.any(zero):
            # lo <= b s + c <= hi with b > 0 caps s from the upper limit, b < 0 from the lower.
            with np.errstate(divide="ignore", invalid="ignore"):
                cap = np.where(
                    b[:, i] > 0,
                    (hi[i] - c[:, i]) / b[:, i],
                    np.where(b[:, i] < 0, (lo[i] - c[:, i]) / b[:, i], np.inf),
                )
            s_max = np.where(zero, np.minimum(s_max, cap), s_max)
    speed = np.sqrt(np.clip(s_max, 0.0, None))
    speed = np.where(feasible_at_rest, speed, 0.0)
    f1 = dynamics.path.dq
    v_lo, v_hi = limits.bounds("velocity")
    with np.errstate(divide="ignore", invalid="ignore"):
        by_velocity = np.where(f1 > 0, v_hi / f1, np.where(f1 < 0, v_lo / f1, np.inf))
    return np.minimum(speed, np.min(by_velocity, axis=1))


def reachable_speed(dynamics: PathDynamics, limits: Limits) -> np.ndarray:
    """Highest ṙ reachable from rest at r = 0 that can still stop at rest at r = 1.

    A forward pass at the largest r̈ the torque and (continuous) acceleration limits allow,
    and a backward pass at the smallest, each capped by the maximum-velocity curve: the
    bang-bang envelope of the time-optimal traverse, on the dynamics' samples (explicit steps
    in s = ṙ², so it is accurate to the samples' spacing).

    Args:
        dynamics: the path dynamics.
        limits: the limits; jerk limits are not used.

    Returns:
        The speed envelope at each sample, shape (N,) [1/s].
    """
    a, b, c = dynamics.a, dynamics.b, dynamics.c
    f1, f2 = dynamics.path.dq, dynamics.path.ddq
    cap = max_velocity_curve(dynamics, limits) ** 2
    lo_u, hi_u = limits.bounds("torque")
    lo_a, hi_a = limits.bounds("acceleration")

    def rdd_bounds(k: int, s: float) -> tuple[float, float]:
        # lo <= a r̈ + (b s + c) <= hi for torque; lo <= f' r̈ + f'' s <= hi for acceleration.
        low, high = -np.inf, np.inf
        for gain, offset, lo, hi in ((a[k], b[k] * s + c[k], lo_u, hi_u),
                                     (f1[k], f2[k] * s, lo_a, hi_a)):  # fmt: skip
            with np.errstate(divide="ignore", invalid="ignore"):
                first, second = (lo - offset) / gain, (hi - offset) / gain
            valid = gain != 0
            low = max(low, np.max(np.where(valid, np.minimum(first, second), -np.inf)))
            high = min(high, np.min(np.where(valid, np.maximum(first, second), np.inf)))
        return low, high

    r = dynamics.r
    forward = np.zeros(len(r))
    for k in range(len(r) - 1):
        step = 2.0 * (r[k + 1] - r[k]) * max(rdd_bounds(k, forward[k])[1], 0.0)
        forward[k + 1] = min(cap[k + 1], forward[k] + step)
    backward = np.zeros(len(r))
    for k in range(len(r) - 1, 0, -1):
        step = -2.0 * (r[k] - r[k - 1]) * min(rdd_bounds(k, backward[k])[0], 0.0)
        backward[k - 1] = min(cap[k - 1], backward[k] + step)
    return np.sqrt(np.minimum(forward, backward))
