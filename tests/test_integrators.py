from __future__ import annotations

import numpy as np
import pytest

from dpct.simulation.integrators import BPC, bpc, bpc_coefficients, rk4

# ---------------------------------------------------------------------------------------------
# Coefficients


def test_k4_corrector_last_row_is_boole():
    _, c = bpc_coefficients(4)
    np.testing.assert_allclose(c[-1], np.array([14, 64, 24, 64, 14]) / 45, rtol=0, atol=1e-15)


def test_k4_predictor_first_row_is_adams_bashforth_4():
    p, _ = bpc_coefficients(4)
    # columns are oldest first; AB4 is quoted newest first
    np.testing.assert_allclose(p[0, ::-1], np.array([55, -59, 37, -9]) / 24, rtol=0, atol=1e-15)


def test_small_k_are_classic_rules():
    p1, c1 = bpc_coefficients(1)
    np.testing.assert_array_equal(p1, [[1.0]])  # Euler predictor
    np.testing.assert_array_equal(c1, [[0.5, 0.5]])  # trapezoidal corrector
    _, c2 = bpc_coefficients(2)
    np.testing.assert_allclose(c2[-1], np.array([1, 4, 1]) / 3, atol=1e-15)  # Simpson
    np.testing.assert_allclose(c2[0], np.array([5, 8, -1]) / 12, atol=1e-15)  # AM3
    _, c3 = bpc_coefficients(3)
    np.testing.assert_allclose(c3[-1], np.array([3, 9, 9, 3]) / 8, atol=1e-15)  # Simpson 3/8


def residual(weights, nodes, deg):
    """Quadrature error on s^deg over [0, i], and a rounding bound for it."""
    i = np.arange(1, weights.shape[0] + 1, dtype=float)
    exact = i ** (deg + 1) / (deg + 1)  # integral of s^deg over [0, i]
    terms = np.abs(weights) @ np.abs(nodes) ** deg + exact
    return weights @ nodes**deg - exact, 1e-14 * (len(nodes) + 1) * terms


@pytest.mark.parametrize("k", range(1, 9))
def test_shapes_and_rows_integrate_constants(k):
    p, c = bpc_coefficients(k)
    assert p.shape == (k, k)
    assert c.shape == (k, k + 1)
    for weights in (p, c):
        err, bound = residual(weights, np.ones(weights.shape[1]), 0)  # rows sum to i
        assert np.all(np.abs(err) <= bound)


@pytest.mark.parametrize("k", range(1, 9))
def test_coefficients_integrate_polynomials_exactly(k):
    p, c = bpc_coefficients(k)
    corrector_nodes = np.arange(0, k + 1, dtype=float)
    predictor_nodes = np.arange(1 - k, 1, dtype=float)
    for deg in range(k + 1):
        err, bound = residual(c, corrector_nodes, deg)
        assert np.all(np.abs(err) <= bound), deg
        if deg <= k - 1:
            err, bound = residual(p, predictor_nodes, deg)
            assert np.all(np.abs(err) <= bound), deg
    # one degree more is not exact: the rules are no better than claimed ...
    err, bound = residual(p, predictor_nodes, k)
    assert np.all(np.abs(err) > 1e3 * bound)
    err, bound = residual(c, corrector_nodes, k + 1)
    assert np.all(np.abs(err[:-1]) > 1e3 * bound[:-1])
    # ... except the last corrector row for even k (closed Newton-Cotes symmetry)
    assert (abs(err[-1]) <= bound[-1]) == (k % 2 == 0)


def test_coefficients_are_copies():
    p, _ = bpc_coefficients(4)
    p[:] = 0
    assert bpc_coefficients(4)[0][0, -1] == pytest.approx(55 / 24)


# ---------------------------------------------------------------------------------------------
# Convergence on a non-polynomial problem with a closed-form solution

Y1_0 = 0.2  # logistic y1' = y1 (1 - y1)
Y2_0 = 1.0  # forced decay y2' = -y2 + sin t


def rhs(t, y):
    return np.stack(
        [y[:, 0] * (1 - y[:, 0]), -y[:, 1] + np.sin(t), y[:, 3], -y[:, 2]],  # + oscillator
        axis=1,
    )


def exact(t):
    return np.stack(
        [
            1 / (1 + np.exp(-t) * (1 / Y1_0 - 1)),
            (Y2_0 + 0.5) * np.exp(-t) + (np.sin(t) - np.cos(t)) / 2,
            np.cos(t),
            -np.sin(t),
        ],
        axis=1,
    )


Y0 = exact(np.array([0.0]))[0]
T_END = 4.0  # [s]


def observed_order(integrator, steps=(40, 80, 160, 320)):
    hs, errors = [], []
    for n in steps:
        h = T_END / n
        sol = integrator.integrate(rhs, 0.0, Y0, h, n)
        hs.append(h)
        errors.append(np.max(np.abs(sol.y - exact(sol.t))))
    return np.polyfit(np.log(hs), np.log(errors), 1)[0]


@pytest.mark.parametrize(
    ("k", "m", "order"),
    [(2, 1, 3), (2, 2, 4), (4, 1, 5), (4, 2, 6)],  # min(k + m, k + 2) for even k
)
def test_bpc_observed_order(k, m, order):
    integrator = bpc(k, m)
    assert integrator.order == order
    assert abs(observed_order(integrator) - order) < 0.3


def test_bpc_order_formula_odd_k():
    assert bpc(1, 1).order == 2
    assert bpc(3, 1).order == 4
    assert bpc(3, 5).order == 4  # capped at k + 1 for odd k
    assert bpc(4, 5).order == 6  # capped at k + 2 for even k


def test_rk4_observed_order():
    assert abs(observed_order(rk4()) - 4) < 0.3


def test_grid_and_initial_state():
    sol = bpc(4, 2).integrate(rhs, 1.5, Y0, 0.1, 10)
    np.testing.assert_allclose(sol.t, 1.5 + 0.1 * np.arange(13))  # 10 rounded up to 12
    np.testing.assert_array_equal(sol.y[0], Y0)
    assert sol.y.shape == (13, 4)
    sol = rk4().integrate(rhs, 1.5, Y0, 0.1, 10)
    np.testing.assert_allclose(sol.t, 1.5 + 0.1 * np.arange(11))
    assert sol.y.shape == (11, 4)


# ---------------------------------------------------------------------------------------------
# Counting and batching


class Recorder:
    def __init__(self):
        self.calls = []

    def __call__(self, t, y):
        self.calls.append((t.copy(), y.shape))
        return rhs(t, y)


@pytest.mark.parametrize(("k", "m", "n_steps"), [(4, 2, 10), (4, 1, 12), (2, 3, 7), (1, 1, 5)])
def test_bpc_counts(k, m, n_steps):
    blocks = -(-n_steps // k)
    start_sweeps = k + 3
    rounds = 1 + (start_sweeps + 1) + (m + 1) * (blocks - 1)
    evaluations = 1 + k * (rounds - 1)
    rec = Recorder()
    sol = bpc(k, m).integrate(rec, 0.0, Y0, 0.05, n_steps)
    assert bpc(k, m).start_sweeps == start_sweeps
    assert (sol.rounds, sol.evaluations) == (rounds, evaluations)
    assert len(rec.calls) == rounds
    assert sum(shape[0] for _, shape in rec.calls) == evaluations


def test_bpc_counts_literal():
    # k = 4, m = 2, 10 steps -> 3 blocks: 1 + (7 + 1) + 3 * 2 = 15 rounds, 1 + 14 * 4 = 57 states
    sol = bpc(4, 2).integrate(rhs, 0.0, Y0, 0.05, 10)
    assert (sol.rounds, sol.evaluations) == (15, 57)


def test_rk4_counts_and_batch_size():
    rec = Recorder()
    sol = rk4().integrate(rec, 0.0, Y0, 0.05, 9)
    assert (sol.rounds, sol.evaluations) == (36, 36)
    assert all(shape == (1, 4) for _, shape in rec.calls)


def test_bpc_batches_k_points_per_round():
    k, h, t0 = 4, 0.05, 2.0
    rec = Recorder()
    bpc(k, 2).integrate(rec, t0, Y0, h, 12)
    (t_first, shape_first), *rest = rec.calls
    assert shape_first == (1, 4)
    np.testing.assert_array_equal(t_first, [t0])
    block_times = {tuple(np.round((t0 + h * (n * k + np.arange(1, k + 1))), 12)) for n in range(3)}
    for t, shape in rest:
        assert shape == (k, 4)
        assert tuple(np.round(t, 12)) in block_times


def test_zero_steps():
    sol = bpc(4, 2).integrate(rhs, 0.0, Y0, 0.1, 0)
    assert (sol.t.tolist(), sol.evaluations, sol.rounds) == ([0.0], 0, 0)
    sol = rk4().integrate(rhs, 0.0, Y0, 0.1, 0)
    assert (sol.t.tolist(), sol.evaluations, sol.rounds) == ([0.0], 0, 0)


def test_solution_is_read_only():
    sol = bpc(2, 1).integrate(rhs, 0.0, Y0, 0.1, 4)
    with pytest.raises(ValueError):
        sol.y[0, 0] = 1.0


# ---------------------------------------------------------------------------------------------
# Argument validation


@pytest.mark.parametrize(("k", "m"), [(0, 1), (1.5, 1), (True, 1), ("4", 1), (4, 0), (4, 2.0)])
def test_invalid_k_m(k, m):
    with pytest.raises(ValueError):
        bpc(k, m)
    with pytest.raises(ValueError):
        BPC(k=k, m=m)


@pytest.mark.parametrize("k", [0, -1, 2.0])
def test_invalid_coefficient_k(k):
    with pytest.raises(ValueError):
        bpc_coefficients(k)


@pytest.mark.parametrize("integrator", [rk4(), bpc(4, 2)], ids=["rk4", "bpc"])
@pytest.mark.parametrize(
    ("t0", "y0", "h", "n_steps"),
    [
        (0.0, Y0, 0.0, 4),
        (0.0, Y0, -0.1, 4),
        (0.0, Y0, np.nan, 4),
        (0.0, Y0, np.inf, 4),
        (np.nan, Y0, 0.1, 4),
        (0.0, [1.0, np.nan, 0.0, 0.0], 0.1, 4),
        (0.0, [[1.0, 0.0, 0.0, 0.0]], 0.1, 4),
        (0.0, [], 0.1, 4),
        (0.0, Y0, 0.1, -1),
        (0.0, Y0, 0.1, 2.5),
    ],
)
def test_invalid_problem(integrator, t0, y0, h, n_steps):
    with pytest.raises(ValueError):
        integrator.integrate(rhs, t0, y0, h, n_steps)


@pytest.mark.parametrize("integrator", [rk4(), bpc(4, 2)], ids=["rk4", "bpc"])
def test_wrong_rhs_shape(integrator):
    with pytest.raises(ValueError, match="shape"):
        integrator.integrate(lambda t, y: y[:, :2], 0.0, Y0, 0.1, 4)
