"""The dense-sample checks of a planned motion, and the tightening they call for.

A plan held on its samples (``check = "samples"``) is checked at max(output rate, 1 kHz):
torque, velocity and acceleration against their limits (:func:`excess`), and the jerk and
torque rate against theirs (:func:`rate_ratio`). A limit that a sample passes is tightened
in the DP by the excess (:func:`tighten`) and the motion planned again.
"""

from __future__ import annotations

import numpy as np

from dpct.limit_kinds import KINDS
from dpct.limits import Limits
from dpct.planning.plan_result import peak_ratios, sample_path, sample_times

#: Relative excess over a limit that the dense check tolerates (round-off).
TOLERANCE = 1e-9


def sample_check(scenario, path, motion, start: float, smooth: bool = True):
    """A motion's dense samples from ``start`` to the window's end [s], and their check.

    Returns:
        ``(checked, excess, ratio)``: the samples, :func:`excess` of the scenario's limits
        (the acceleration with ``smooth``), and :func:`rate_ratio` with ``smooth`` (else 0).
    """
    times = sample_times(float(scenario.window), scenario.check_rate, start)
    checked = sample_path(scenario, path, times, *motion.state(times))
    limits = scenario.robot.limits
    ratio = rate_ratio(checked, limits) if smooth else 0.0
    return checked, excess(checked, limits, smooth), ratio


def holds(over: dict, ratio: float) -> bool:
    """Whether a :func:`sample_check` found no excess and no jerk or torque rate over."""
    return not over and ratio <= 1.0 + TOLERANCE


def excess(trajectory, limits: Limits, acceleration: bool = False) -> dict:
    """Relative excess of each (kind, joint) over its limit on the dense samples.

    The kinds are those of the DP's static table (torque, velocity, acceleration), which
    :func:`tighten` narrows. Those held in a discrete form on the nodes with ``check =
    "nodes"`` (the acceleration, (24)) count only with ``acceleration`` (``check =
    "samples"``).
    """
    excess: dict = {}
    for kind in KINDS:
        if kind.dp != "table" or (kind.smoothed and not acceleration):
            continue
        lo, hi = limits.bounds(kind.name)
        for form in kind.forms:
            values = form.of(trajectory)
            # column by column: a reduction along axis 0 of a (K, n) array is 5x slower here
            low = np.array([column.min() for column in values.T])
            high = np.array([column.max() for column in values.T])
            with np.errstate(invalid="ignore"):  # inf / inf, NaN, for an unbounded side
                over = np.fmax((high - hi) / np.abs(hi), (lo - low) / np.abs(lo))
            for j in np.flatnonzero(np.nan_to_num(over, nan=-np.inf) > TOLERANCE):
                key = (kind.name, int(j))
                excess[key] = max(excess.get(key, 0.0), float(over[j]))
    return excess


def rate_ratio(trajectory, limits: Limits) -> float:
    """Largest ratio of the jerk or torque rate on the samples to its limit (0: unlimited).

    The jerk is both q⃛ itself and the finite difference of q̈ between samples; the torque
    rate, the finite difference of τ.
    """
    return max(rate_ratios(trajectory, limits).values(), default=0.0)


def rate_ratios(trajectory, limits: Limits) -> dict:
    """:func:`rate_ratio` of each limited (kind, joint): ``{("jerk", 1): 2.5, ...}``.

    The kinds are those that bound a rate (:attr:`~dpct.limit_kinds.LimitKind.rate_of`),
    each on all its forms.
    """
    ratios: dict = {}
    for kind in KINDS:
        if not kind.rate_of or not limits.has(kind.name):
            continue
        lo, hi = limits.bounds(kind.name)
        for form in kind.forms:
            values = form.of(trajectory)
            if not len(values):
                continue
            peaks = peak_ratios(values, lo, hi)
            for j in np.flatnonzero(np.isfinite(lo) | np.isfinite(hi)):
                key = (kind.name, int(j))
                ratios[key] = max(ratios.get(key, 0.0), float(peaks[j]))
    return ratios


def tighten(limits: Limits, excess: dict) -> Limits:
    """The limits narrowed by twice each (kind, joint)'s relative excess (and round-off)."""
    for (kind, j), e in excess.items():
        lo, hi = (np.array(b) for b in limits.bounds(kind))
        factor = 1.0 - 2.0 * e - 1e-9
        lo[j] *= factor
        hi[j] *= factor
        limits = limits.replace(**{kind: (lo, hi)})
    return limits
