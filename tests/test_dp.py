import numpy as np
from scipy.integrate import quad

from dpct.dp import Tracking, _segment_cost, _within


def test_segment_cost_is_the_integral_of_19():
    rng = np.random.default_rng(6)
    for _ in range(20):
        position, speed, rdd = rng.normal(size=3)
        dt = rng.uniform(0.01, 0.5)

        def integrand(tau, position=position, speed=speed, rdd=rdd):
            e1 = position + speed * tau + 0.5 * rdd * tau**2
            e2 = speed + rdd * tau
            return e1**2 + e2**2

        expected, _ = quad(integrand, 0.0, dt, epsabs=1e-14, epsrel=1e-13)
        assert np.isclose(_segment_cost(position, speed, 0.5 * rdd, dt), expected, rtol=1e-12)


def test_dwell_cost_is_the_integral_at_rest():
    tracking = Tracking(offset=-1 / 3, speed=2 / 3, window=2.0)
    t = 0.37
    expected, _ = quad(lambda s: (0 - (-1 / 3 + 2 / 3 * s)) ** 2 + (2 / 3) ** 2, 0, t)
    assert np.isclose(tracking.dwell_cost(np.array(t)), expected, rtol=1e-13)


def test_within_is_the_bound_check_of_the_quadratic_over_the_segment():
    rng = np.random.default_rng(7)
    start, middle, end = rng.normal(size=(3, 2000))
    lower, upper = -rng.uniform(0.0, 2.0, 2000), rng.uniform(0.0, 2.0, 2000)
    s = np.linspace(0, 1, 20001)[:, None]
    # The quadratic through (0, start), (1/2, middle), (1, end), in Lagrange form.
    values = start * (2 * s - 1) * (s - 1) - middle * 4 * s * (s - 1) + end * s * (2 * s - 1)
    low, high = values.min(axis=0), values.max(axis=0)
    expected = (low >= lower) & (high <= upper)
    clear = np.minimum(np.abs(low - lower), np.abs(high - upper)) > 1e-6  # no sampling tie
    got = np.array([_within(*v) for v in zip(start, middle, end, lower, upper, strict=True)])
    assert clear.sum() > 1900 and 0.2 < expected.mean() < 0.8
    np.testing.assert_array_equal(got[clear], expected[clear])
