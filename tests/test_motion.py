"""The smoothed path motion against a brute-force moving average of the DP motion."""

from __future__ import annotations

import numpy as np
import pytest

from dpct.planning.motion import SECOND_WINDOW, Motion


@pytest.fixture(scope="module")
def motion():
    """A made-up path of five constant-r̈ segments from rest, ending at a cruise speed."""
    rd = np.array([0.0, 0.8, 1.1, 0.6, 0.5, 0.5])
    x1 = np.array([0.0, 0.1, 0.3, 0.55, 0.75, 1.0])
    times = 0.4 + np.concatenate([[0.0], np.cumsum(2 * np.diff(x1) / (rd[1:] + rd[:-1]))])
    return Motion(x1, rd, times, width=0.12)


def brute_force(motion, t, step=1e-5):
    """The raw motion on a fine grid, averaged over w and then w/2 by summation."""
    raw = Motion(motion.x1, motion.rd, motion.times)
    fine = np.arange(t.min() - motion.width, t.max() + motion.width, step)
    r = raw.state(fine)[0]
    r = np.where(fine > motion.times[-1], 1.0 + motion.rd[-1] * (fine - motion.times[-1]), r)
    out = r
    for width in (motion.width, SECOND_WINDOW * motion.width):
        half = round(0.5 * width / step)
        kernel = np.ones(2 * half + 1) / (2 * half + 1)
        out = np.convolve(out, kernel, mode="same")
    return np.interp(t, fine, out)


def test_average_matches_brute_force(motion):
    t = np.linspace(0.3, motion.times[-1] + 0.2, 400)
    r, expected = motion.state(t)[0], brute_force(motion, t)
    inside = expected <= 1.0  # r itself is clipped to 1 beyond the line
    np.testing.assert_allclose(r[inside], expected[inside], atol=2e-6)


def test_derivatives_are_derivatives(motion):
    t = np.linspace(0.3, motion.times[-1] - 0.05, 300)
    h = 1e-6
    state = motion.state(t)
    up, down = motion.state(t + h), motion.state(t - h)
    for k in range(3):
        central = (up[k] - down[k]) / (2 * h)
        np.testing.assert_allclose(central, state[k + 1], atol=1e-5)


def test_rest_before_and_c3_from_rest(motion):
    start = motion.times[0] - 0.75 * motion.width
    assert motion.start == pytest.approx(start)
    before = motion.state(np.linspace(0.0, start, 50))
    for value in before:
        np.testing.assert_array_equal(value, 0.0)
    _, _, rdd, rddd = motion.state(np.linspace(start, start + 1e-3, 5))
    assert np.abs(rddd).max() < 1.0 and np.abs(rdd).max() < 1e-3


def test_jerk_of_a_step_peaks_at_step_over_w():
    """A jump Δ of r̈ between two long segments becomes a ramp whose jerk peaks at Δ / w."""
    times = np.array([0.0, 1.0, 2.0])
    rd = np.array([0.0, 0.5, 0.5])  # r̈ = 0.5 for 1 s, then a cruise: Δ = -0.5 at t = 1
    x1 = np.array([0.0, 0.25, 0.75])
    step = Motion(x1, rd, times, width=0.2)
    t = np.linspace(0.5, 1.5, 20001)
    rddd = step.state(t)[3]
    assert np.abs(rddd).max() == pytest.approx(0.5 / 0.2, rel=1e-6)


def test_no_smoothing_is_the_dp_motion(motion):
    raw = Motion(motion.x1, motion.rd, motion.times)
    r, rd, _, rddd = raw.state(motion.times)
    np.testing.assert_allclose(r, motion.x1, atol=1e-15)
    np.testing.assert_allclose(rd, motion.rd, atol=1e-15)
    assert np.all(rddd == 0.0)


def test_long_ride_keeps_its_precision():
    """On a 400 s ride (a 1 mm/s belt on a 0.3 m line) the average of a line is the line.

    The double differences once took ∬r from t0, 10⁵ by then, and kept only 1e-8 of r: a
    plan at 1 mm/s failed its own q̇ = dq/dt check by 5e-7 rad/s.
    """
    speed = 1.0 / 300.0
    x1 = np.array([0.0, 0.5 * speed, 1.0])
    times = np.array([0.0, 1.0, 1.0 + (1.0 - 0.5 * speed) / speed])
    ride = Motion(x1, np.array([0.0, speed, speed]), times, width=0.05)
    t = np.linspace(2.0, times[-1] - 1.0, 4001)
    r, rd, rdd, _ = ride.state(t)
    np.testing.assert_allclose(r, x1[1] + speed * (t - 1.0), rtol=0, atol=1e-14)
    np.testing.assert_allclose(rd, speed, rtol=0, atol=1e-14)
    np.testing.assert_allclose(rdd, 0.0, rtol=0, atol=1e-11)
