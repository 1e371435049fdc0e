"""The maximum-velocity curve: the highest path speed the torque and velocity limits allow."""

from __future__ import annotations

import numpy as np

from dpct.limits import Limits
from dpct.model.path_dynamics import PathDynamics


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


def _path_acceleration_bounds(dynamics, limits, k: int, square: float) -> tuple[float, float]:
    """Lowest and highest r̈ at sample k and ṙ² = square that torque and acceleration allow."""
    low, high = -np.inf, np.inf
    for gain, offset, kind in (
        (dynamics.a[k], dynamics.b[k] * square + dynamics.c[k], "torque"),
        (dynamics.path.dq[k], dynamics.path.ddq[k] * square, "acceleration"),
    ):
        lo, hi = limits.bounds(kind)
        with np.errstate(divide="ignore", invalid="ignore"):
            first, second = (lo - offset) / gain, (hi - offset) / gain
        valid = gain != 0
        low = max(low, np.max(np.where(valid, np.minimum(first, second), -np.inf)))
        high = min(high, np.min(np.where(valid, np.maximum(first, second), np.inf)))
    return low, high


def _sweep(dynamics: PathDynamics, limits: Limits, backward: bool) -> np.ndarray:
    """ṙ² from rest at one end, at the extreme r̈, capped by the maximum-velocity curve."""
    cap = max_velocity_curve(dynamics, limits) ** 2
    r = dynamics.r
    square = np.zeros(len(r))
    order = range(len(r) - 1, 0, -1) if backward else range(len(r) - 1)
    for k in order:
        j = k - 1 if backward else k + 1
        low, high = _path_acceleration_bounds(dynamics, limits, k, square[k])
        gain = -min(low, 0.0) if backward else max(high, 0.0)
        square[j] = min(cap[j], square[k] + 2.0 * abs(r[j] - r[k]) * gain)
    return square


def forward_speed(dynamics: PathDynamics, limits: Limits) -> np.ndarray:
    """ṙ after accelerating from rest at r = 0 as hard as the limits allow, shape (N,) [1/s].

    Explicit steps in s = ṙ² on the dynamics' samples, at the largest r̈ the torque and
    (continuous) acceleration limits allow, capped by the maximum-velocity curve.
    """
    return np.sqrt(_sweep(dynamics, limits, backward=False))


def reachable_speed(dynamics: PathDynamics, limits: Limits) -> np.ndarray:
    """Highest ṙ reachable from rest at r = 0 that can still stop at rest at r = 1.

    The bang-bang envelope of the time-optimal traverse: :func:`forward_speed` and the same
    sweep backward from rest at r = 1, at the smallest r̈.

    Args:
        dynamics: the path dynamics.
        limits: the limits; jerk limits are not used.

    Returns:
        The speed envelope at each sample, shape (N,) [1/s].
    """
    forward = _sweep(dynamics, limits, backward=False)
    return np.sqrt(np.minimum(forward, _sweep(dynamics, limits, backward=True)))


def steady_speeds(dynamics: PathDynamics, limits: Limits) -> dict[tuple[str, int], np.ndarray]:
    """Highest constant path speed each limit allows at each sample (r̈ = 0).

    This is the speed at which the hand can ride with the belt: the velocity limit allows
    |f'_i| ṙ <= V_i, the torque limit lo <= b_i ṙ² + c_i <= hi, and the acceleration limit
    lo <= f''_i ṙ² <= hi (riding at a constant ṙ still accelerates a joint where the line
    curves in joint space).

    Args:
        dynamics: the path dynamics.
        limits: the limits.

    Returns:
        ``{(kind, joint): speed (N,) [1/s]}`` for the finite torque, velocity and
        acceleration limits; 0
        where even rest breaks the torque limit, ``inf`` where the limit never binds.
    """
    speeds = {}
    lo_v, hi_v = limits.bounds("velocity")
    lo_u, hi_u = limits.bounds("torque")
    lo_a, hi_a = limits.bounds("acceleration")
    f1, f2, b, c = dynamics.path.dq, dynamics.path.ddq, dynamics.b, dynamics.c
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(limits.n):
            if np.isfinite(lo_v[i]) or np.isfinite(hi_v[i]):
                speed = np.where(
                    f1[:, i] > 0,
                    hi_v[i] / f1[:, i],
                    np.where(f1[:, i] < 0, lo_v[i] / f1[:, i], np.inf),
                )
                speeds[("velocity", i)] = np.nan_to_num(speed, nan=np.inf)
            if np.isfinite(lo_u[i]) or np.isfinite(hi_u[i]):
                # b s + c must stay in [lo, hi] for s in [0, s_max].
                up, down = (hi_u[i] - c[:, i]) / b[:, i], (lo_u[i] - c[:, i]) / b[:, i]
                square = np.where(b[:, i] > 0, up, np.where(b[:, i] < 0, down, np.inf))
                holds = (c[:, i] >= lo_u[i]) & (c[:, i] <= hi_u[i])
                speed = np.where(holds, np.sqrt(np.clip(square, 0.0, None)), 0.0)
                speeds[("torque", i)] = np.nan_to_num(speed, nan=np.inf)
            if np.isfinite(lo_a[i]) or np.isfinite(hi_a[i]):
                square = np.where(
                    f2[:, i] > 0,
                    hi_a[i] / f2[:, i],
                    np.where(f2[:, i] < 0, lo_a[i] / f2[:, i], np.inf),
                )
                speed = np.sqrt(np.clip(np.nan_to_num(square, nan=np.inf), 0.0, None))
                speeds[("acceleration", i)] = speed
    return speeds
