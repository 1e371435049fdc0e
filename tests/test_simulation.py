"""Closed-loop simulation (docs/design.md §8), checked against independent computations.

The references here are built from plain Pinocchio calls (``pin.aba``, ``pin.rnea``, one
state at a time), exact IK (``JointPath.evaluate``), scipy's DOP853 at rtol = atol = 1e-12,
and the part's closed-form motion x_p(t0) + v_b t. The arm masses come from the models.
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

import dpct
from dpct.errors import InvalidInput
from dpct.model.batched_dynamics import BatchedDynamics
from dpct.simulation.arm import arm_mass, open_loop, with_payload
from dpct.simulation.closed_loop import STATES, ClosedLoop
from dpct.simulation.integrators import bpc, rk4
from dpct.simulation.reference import Reference
from dpct.simulation.result import Simulation
from dpct.simulation.run import simulate
from dpct.simulation.stability import amplification, jacobian_eigenvalues, stable_step

#: The keys docs/design.md §8 requires in the ``simulation`` result.
SECTION_8_KEYS = {
    "integrator",
    "step",
    "block",
    "corrections",
    "t",
    "q",
    "qd",
    "tau",
    "hand",
    "tracking_error",
    "settling_time",
    "max_error_after_settling",
    "max_abs_torque",
    "evaluations",
    "rounds",
    "wall_time",
    "real_time_factor",
}


@pytest.fixture(scope="module")
def case1(paper_plans):
    return paper_plans["case1"]


@pytest.fixture(scope="module")
def stepped(case1):
    """Case 1 with the paper's steps in r̈ at the nodes (check = "nodes")."""
    return dpct.plan(case1.scenario.replace(check="nodes"))


@pytest.fixture(scope="module")
def nominal(paper_plans):
    return {case: simulate(plan) for case, plan in paper_plans.items()}


@pytest.fixture(scope="module")
def loaded(case1):
    """Case 1 with a tip payload of 20% of the arm's mass, saturation on and off."""
    payload = 0.2 * arm_mass(case1.scenario.robot.model)
    return {
        "payload": payload,
        "saturated": simulate(case1, payload=payload),
        "unsaturated": simulate(case1, payload=payload, saturate=False),
    }


def tip_position(robot, model, q: np.ndarray) -> np.ndarray:
    """Tip positions (K, 3) by plain forward kinematics."""
    data = model.createData()
    out = np.empty((len(q), 3))
    for k, qk in enumerate(q):
        pin.framesForwardKinematics(model, data, qk)
        out[k] = data.oMf[model.getFrameId(robot.tip)].translation
    return out


def exact_reference(plan, t: float):
    """q_d, q̇_d, q̈_d at one time from exact IK at the plan's r(t)."""
    r, rd, rdd = (float(v[0]) for v in plan.path_state(np.array([t])))
    q, f1, f2 = (v[0] for v in plan.path.evaluate(np.array([r])))
    return q, f1 * rd, f1 * rdd + f2 * rd**2


# ---------------------------------------------------------------------------------------------
# Building blocks


@pytest.mark.parametrize("robot_name", ["planar2", "ur5"])
def test_batched_dynamics_equal_one_state_calls(robot_name, request):
    robot = request.getfixturevalue(robot_name)
    model, data, n = robot.model, robot.model.createData(), robot.n
    rng = np.random.default_rng(1)
    q, v, u = (rng.uniform(-1, 1, (5, n)) for _ in range(3))
    dynamics = BatchedDynamics(model)
    qdd, tau = np.empty((5, n)), np.empty((5, n))
    dynamics.forward(q, v, u, qdd)
    dynamics.inverse(q, v, u, tau)
    for k in range(5):
        np.testing.assert_allclose(qdd[k], pin.aba(model, data, q[k], v[k], u[k]), atol=1e-10)
        np.testing.assert_allclose(tau[k], pin.rnea(model, data, q[k], v[k], u[k]), atol=1e-10)


def test_payload_adds_a_point_mass_at_the_tip(ur5):
    mass = 2.5
    loaded = with_payload(ur5.model, ur5.tip, mass)
    assert arm_mass(loaded) == pytest.approx(arm_mass(ur5.model) + mass, abs=1e-12)
    assert arm_mass(ur5.model) == pytest.approx(sum(i.mass for i in ur5.model.inertias))
    q = np.array([0.3, -1.2, 1.0, -0.5, 0.7, 0.2])
    # gravity of a point mass m at the tip: tau = J_v^T m g_up
    jacobian = ur5.tip_jacobian(q)[:3]
    expected = jacobian.T @ (mass * np.array([0.0, 0.0, 9.81]))
    g0 = pin.computeGeneralizedGravity(ur5.model, ur5.model.createData(), q)
    g1 = pin.computeGeneralizedGravity(loaded, loaded.createData(), q)
    np.testing.assert_allclose(g1 - g0, expected, atol=1e-9)


def test_reference_matches_exact_ik(case1):
    reference = Reference(case1)
    rng = np.random.default_rng(2)
    times = np.sort(rng.uniform(case1.dwell, case1.tf, 12))
    q, qd, qdd = reference(times)
    for k, t in enumerate(times):
        q_exact, qd_exact, qdd_exact = exact_reference(case1, t)
        np.testing.assert_allclose(q[k], q_exact, atol=1e-10)
        np.testing.assert_allclose(qd[k], qd_exact, atol=1e-9)
        np.testing.assert_allclose(qdd[k], qdd_exact, atol=1e-6)  # f'' is a finite difference
    # rest at q(0) before the dwell ends, rest at the end of the line after tf
    q, qd, qdd = reference(np.array([0.0, case1.dwell / 2, case1.tf + 0.3]))
    q_end = case1.path.evaluate(np.array([1.0]))[0][0]
    np.testing.assert_allclose(q[:2], case1.path.q[[0, 0]], atol=1e-12)
    np.testing.assert_allclose(q[2], q_end, atol=1e-10)
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)


def test_state_forms_describe_the_same_motion(stepped):
    """ẋ = ẏ + d/dt x_0(t) in every form, and the compensated offsets integrate each other."""
    model = with_payload(stepped.scenario.robot.model, stepped.scenario.robot.tip, 0.3)
    loops = {s: ClosedLoop(stepped, 400, 40, True, model, state=s) for s in STATES}
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0.0, stepped.tf, 6))
    q_d, qd_d, qdd_d = loops["absolute"].reference(t)
    x = np.hstack([q_d, qd_d]) + rng.normal(0, 1e-3, (6, 4))
    expected = loops["absolute"](t, x)
    for state, loop in loops.items():
        big_h, big_g, steps = loop.offsets(t)
        if state != "compensated":
            assert np.all(big_h == 0) and np.all(steps == 0)
        y = loop.state_of(t, x[:, :2], x[:, 2:])
        np.testing.assert_allclose(loop.absolute(t, y), x, atol=1e-13)
        drift = np.hstack([qd_d + big_g, qdd_d + steps]) if state != "absolute" else 0.0
        np.testing.assert_allclose(loop(t, y) + drift, expected, atol=1e-9)
    # H' = G and G' = s between nodes (central differences)
    loop, eps = loops["compensated"], 1e-6
    mid = 0.5 * (stepped.node_times[10] + stepped.node_times[11])
    h_plus, g_plus, _ = loop.offsets([mid + eps])
    h_minus, g_minus, _ = loop.offsets([mid - eps])
    _, g_mid, s_mid = loop.offsets([mid])
    np.testing.assert_allclose((h_plus - h_minus) / (2 * eps), g_mid, atol=1e-8)
    np.testing.assert_allclose((g_plus - g_minus) / (2 * eps), s_mid, atol=1e-8)
    assert np.abs(loop.jumps).max() > 1e-3  # the payload makes the steps real


# ---------------------------------------------------------------------------------------------
# Stability


@pytest.mark.parametrize(("k", "m"), [(2, 2), (4, 2), (4, 1), (8, 2)])
@pytest.mark.parametrize("z", [-0.1, -0.3, -0.2 + 0.2j, 0.05j])
def test_bpc_amplification_matches_the_integrator(k, m, z):
    """The spectral radius equals the per-block growth of BPC run on y' = λy."""
    lam, h, blocks = z / 0.01, 0.01, 120
    f = lambda t, y: y @ np.array([[lam.real, lam.imag], [-lam.imag, lam.real]])  # noqa: E731
    solution = bpc(k, m).integrate(f, 0.0, np.array([1.0, 0.0]), h, k * blocks)
    norms = np.linalg.norm(solution.y[k * 80 :: k], axis=1)
    growth = (norms[-1] / norms[0]) ** (1 / (len(norms) - 1))
    assert growth == pytest.approx(amplification(bpc(k, m), complex(z)), rel=2e-3, abs=1e-12)


def test_rk4_amplification_is_its_stability_polynomial():
    for z in (-0.5, -2.78, 2.8j, -1 + 1j):
        assert amplification(rk4(), z) == pytest.approx(
            abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)
        )


def test_jacobian_eigenvalues_are_the_gains_roots(case1):
    kp, kd = 300.0, 50.0
    eigenvalues = jacobian_eigenvalues(ClosedLoop(case1, kp, kd), np.array([0.0, 1.0]))
    roots = np.roots([1.0, kd, kp])
    for lam in eigenvalues:
        assert np.min(np.abs(roots - lam)) < 1e-4 * abs(lam)


def test_an_unstable_step_is_refused_with_the_largest_stable_one(case1):
    with pytest.raises(InvalidInput, match="stability range") as info:
        simulate(case1, step=0.02)
    limit = float(info.value.fix.split("step <= ")[1].split(" s")[0])
    assert 0.005 < limit < 0.02
    eigenvalues = np.array([-20.0, -20.0])  # kp = 400, kd = 40: a double root
    assert stable_step(bpc(4, 2), eigenvalues) == pytest.approx(limit, rel=1e-2)
    simulate(case1, step=0.98 * limit, duration=0.2)
    simulate(case1, step=0.02, integrator="rk4", duration=0.2)  # RK4 is stable there


# ---------------------------------------------------------------------------------------------
# Agreement with DOP853


def _open_loop_reference(robot, y0, torque, times):
    model, data, n = robot.model, robot.model.createData(), robot.n

    def f(_, y):
        return np.concatenate([y[n:], pin.aba(model, data, y[:n], y[n:], torque)])

    solution = solve_ivp(
        f, (0.0, times[-1]), y0, method="DOP853", rtol=1e-12, atol=1e-12, t_eval=times
    )
    return solution.y.T


@pytest.mark.parametrize(
    ("robot_name", "q0", "v0", "torque"),
    [
        # the paper's arm (gravity along -z plays no part) under constant torque
        ("planar2", [1.699, 0.609], [0.2, -0.1], [0.1, -0.05]),
        # the UR5 swinging under gravity, zero torque, from 0.3 rad off its hanging rest
        ("ur5", np.array([0, np.pi / 2, 0, -np.pi / 2, 0, 0]) + 0.3, np.zeros(6), np.zeros(6)),
    ],
)
def test_open_loop_matches_dop853(robot_name, q0, v0, torque, request):
    robot = request.getfixturevalue(robot_name)
    y0 = np.concatenate([q0, v0]).astype(float)
    h, duration = 0.005, 2.0
    solution = bpc(4, 2).integrate(open_loop(robot.model, np.array(torque, float)), 0, y0, h, 400)
    reference = _open_loop_reference(robot, y0, np.array(torque, float), solution.t)
    n = robot.n
    hand = tip_position(robot, robot.model, solution.y[:, :n])
    hand_reference = tip_position(robot, robot.model, reference[:, :n])
    assert solution.t[-1] == pytest.approx(duration)
    assert np.abs(reference[:, n:]).max() > 1.0  # it really moves [rad/s]
    assert np.linalg.norm(hand - hand_reference, axis=1).max() < 1e-6  # micron level


def test_closed_loop_with_payload_matches_dop853(case1):
    """An independent closed loop (exact IK, one-state Pinocchio calls) under DOP853."""
    robot = case1.scenario.robot
    n, kp, kd = robot.n, 400.0, 40.0
    payload = 0.2 * arm_mass(robot.model)
    model = with_payload(robot.model, robot.tip, payload)
    planned, simulated = robot.model.createData(), model.createData()

    def f(t, y):
        q_d, qd_d, qdd_d = exact_reference(case1, t)
        a = qdd_d + kp * (q_d - y[:n]) + kd * (qd_d - y[n:])
        tau = pin.rnea(robot.model, planned, y[:n], y[n:], a)
        return np.concatenate([y[n:], pin.aba(model, simulated, y[:n], y[n:], tau)])

    duration = 0.6
    sim = simulate(case1, payload=payload, saturate=False, duration=duration)
    # integrate piecewise between the plan's nodes, where r̈ steps
    breaks = np.unique(np.clip(np.r_[0.0, case1.node_times, duration], 0.0, duration))
    state = np.concatenate([case1.path.q[0], np.zeros(n)])
    reference = np.empty((len(sim.t), 2 * n))
    reference[0] = state
    for a, b in itertools.pairwise(breaks):
        inside = np.flatnonzero((sim.t > a) & (sim.t <= b))
        times = sim.t[inside]
        if not inside.size or times[-1] < b:
            times = np.r_[times, b]
        piece = solve_ivp(f, (a, b), state, "DOP853", rtol=1e-12, atol=1e-12, t_eval=times)
        reference[inside] = piece.y.T[: len(inside)]
        state = piece.y[:, -1]
    hand_reference = tip_position(robot, model, reference[:, :n])
    assert np.abs(reference[:, n:] - sim.qd).max() < 1e-4
    assert np.linalg.norm(sim.hand - hand_reference, axis=1).max() < 1e-6


# ---------------------------------------------------------------------------------------------
# The closed loop on the paper's cases


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_hand_stays_on_the_part_after_the_plan_settles(case, paper_plans, nominal):
    plan, sim = paper_plans[case], nominal[case]
    scenario, robot = plan.scenario, plan.scenario.robot
    assert isinstance(sim, Simulation)
    np.testing.assert_allclose(sim.t, 0.005 * np.arange(len(sim.t)), atol=1e-12)
    assert sim.t[-1] == pytest.approx(plan.tf)
    np.testing.assert_allclose(sim.q[0], plan.trajectory.q[0], atol=1e-12)
    np.testing.assert_array_equal(sim.qd[0], 0.0)
    hand = tip_position(robot, robot.model, sim.q)
    part = scenario.part_start + sim.t[:, None] * scenario.belt_velocity  # closed form
    error = np.linalg.norm((hand - part)[:, :2], axis=1)  # task "xy"
    np.testing.assert_allclose(sim.hand, hand, atol=1e-12)
    np.testing.assert_allclose(sim.tracking_error, error, atol=1e-12)
    after = sim.t >= plan.settling_time
    assert error[after].max() <= 1e-3
    assert sim.max_error_after_settling == pytest.approx(error[after].max())
    assert sim.settling_time is not None
    assert abs(sim.settling_time - plan.settling_time) <= 0.01
    assert sim.saturated_fraction == 0.0
    assert sim.evaluations > sim.rounds > 0
    assert sim.real_time_factor == pytest.approx(sim.t[-1] / sim.wall_time)


def test_payload_error_grows_and_saturation_is_reported(case1, nominal, loaded):
    robot = case1.scenario.robot
    n = robot.n
    lo, hi = robot.limits.bounds("torque")
    sat, unsat, base = loaded["saturated"], loaded["unsaturated"], nominal["case1"]
    assert loaded["payload"] == pytest.approx(0.4)  # 20% of the two 1 kg links
    # the reported error grows with the payload, and more where torque was clipped
    assert base.max_error_after_settling <= 1e-3
    assert unsat.max_error_after_settling > 2 * base.max_error_after_settling
    assert sat.max_error_after_settling > 1e-2 > unsat.max_error_after_settling
    assert sat.settling_time is None
    assert unsat.settling_time is None or unsat.settling_time > case1.settling_time
    # the controller's torque, recomputed with plain RNEA on the simulated states
    data = robot.model.createData()
    raw = np.empty_like(sat.tau)
    for k, t in enumerate(sat.t):
        q_d, qd_d, qdd_d = Reference(case1)(np.array([t]))
        a = qdd_d[0] + 400 * (q_d[0] - sat.q[k]) + 40 * (qd_d[0] - sat.qd[k])
        raw[k] = pin.rnea(robot.model, data, sat.q[k], sat.qd[k], a)
    clipped = (raw > hi) | (raw < lo)
    np.testing.assert_allclose(sat.tau, np.clip(raw, lo, hi), atol=1e-10)
    np.testing.assert_array_equal(sat.saturated, clipped)
    assert sat.saturated_fraction == pytest.approx(clipped.any(axis=1).mean())
    assert sat.saturated_fraction > 0.1
    assert np.all(sat.max_abs_torque <= np.maximum(-lo, hi) + 1e-12)
    # without saturation nothing is clipped, and the torque needed exceeds the limits
    assert unsat.saturated_fraction == 0.0
    assert np.any(unsat.max_abs_torque > np.maximum(-lo, hi))
    report = sat.to_dict()
    assert report["payload"] == pytest.approx(0.4)
    assert report["saturated_fraction"] == pytest.approx(sat.saturated_fraction)
    assert "saturated" in sat.summary() and "payload 0.4 kg" in sat.summary()
    assert sat.q.shape == (len(sat.t), n)


def test_rk4_and_bpc_agree(case1, loaded):
    sim = simulate(case1, integrator="rk4", payload=loaded["payload"], saturate=False)
    other = loaded["unsaturated"]
    assert sim.rounds == sim.evaluations == 4 * (len(sim.t) - 1)
    assert np.linalg.norm(sim.hand - other.hand, axis=1).max() < 1e-6


def test_beyond_tf_the_arm_comes_to_rest_at_the_end_of_the_line(case1):
    sim = simulate(case1, duration=case1.tf + 1.0, saturate=False)
    assert sim.t[-1] == pytest.approx(case1.tf + 1.0)
    assert np.any(np.isclose(sim.t, case1.tf))
    q_end = case1.path.evaluate(np.array([1.0]))[0][0]
    np.testing.assert_allclose(sim.q[-1], q_end, atol=1e-5)
    np.testing.assert_allclose(sim.qd[-1], 0.0, atol=1e-4)
    short = simulate(case1, duration=0.5)
    assert short.t[-1] == pytest.approx(0.5)
    assert short.settling_time is None  # the hand has not caught the part yet


def test_to_dict_is_json_safe_and_has_the_section_8_keys(nominal):
    sim = nominal["case1"]
    report = json.loads(json.dumps(sim.to_dict(), allow_nan=False))
    assert set(report) >= SECTION_8_KEYS
    size, n = len(sim.t), 2
    assert len(report["t"]) == len(report["tracking_error"]) == size
    for key in ("q", "qd", "tau"):
        assert np.shape(report[key]) == (size, n)
    assert np.shape(report["hand"]) == (size, 3)
    assert report["integrator"] == "bpc" and report["block"] == 4 and report["corrections"] == 2
    assert report["settling_time"] == pytest.approx(sim.settling_time)
    assert isinstance(report["evaluations"], int) and isinstance(report["rounds"], int)
    with pytest.raises(ValueError):
        sim.t[0] = 1.0  # frozen arrays


# ---------------------------------------------------------------------------------------------
# Errors


@pytest.mark.parametrize(
    ("argument", "value"),
    [
        ("integrator", "euler"),
        ("step", 0.0),
        ("step", float("nan")),
        ("step", "0.005"),
        ("block", 0),
        ("block", 2.5),
        ("block", 9),  # beyond 8 the block's stable step collapses
        ("step", 1e-9),  # 2e9 steps: refused rather than run out of memory
        ("corrections", True),
        ("kp", -1.0),
        ("kd", float("inf")),
        ("payload", -0.1),
        ("duration", 0.0),
        ("saturate", 1),
        ("threads", 0),
        ("model", "ur5"),
    ],
)
def test_bad_arguments_raise_invalid_input(case1, argument, value):
    with pytest.raises(InvalidInput, match=f"simulate\\({argument}=") as info:
        simulate(case1, **{argument: value})
    assert info.value.fix


def test_a_model_of_another_arm_is_refused(case1, ur5):
    with pytest.raises(InvalidInput, match="planned arm"):
        simulate(case1, model=ur5.model)


def test_not_a_plan_is_refused(case1):
    with pytest.raises(InvalidInput, match="needs a Plan"):
        simulate(case1.scenario)
