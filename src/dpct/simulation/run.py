"""``simulate(plan)``: the arm's forward dynamics under computed-torque tracking of a plan.

See :mod:`dpct.simulation.closed_loop` for the model, and docs/design.md §8.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pinocchio as pin

from dpct.errors import InvalidInput
from dpct.model.batched_dynamics import THREADS
from dpct.model.robot import frame_id
from dpct.model.scenario import INTEGRATORS, MAX_BLOCK, MAX_SAMPLES, SimulationSettings
from dpct.numbers import is_count, is_number
from dpct.planning.plan_result import Plan, first_settled
from dpct.simulation.arm import with_payload
from dpct.simulation.closed_loop import ClosedLoop, load_kernels
from dpct.simulation.integrators import RK4, bpc, rk4
from dpct.simulation.result import Simulation
from dpct.simulation.stability import MARGIN, amplification, jacobian_eigenvalues, stable_step

#: A state whose joint speed exceeds this has diverged [rad/s].
DIVERGED_SPEED = 1e6


# ------------------------------------------------------------------------------------ simulate


def simulate(
    plan: Plan,
    *,
    integrator: str | None = None,
    step: float | None = None,
    block: int | None = None,
    corrections: int | None = None,
    kp: float | None = None,
    kd: float | None = None,
    saturate: bool = True,
    payload: float = 0.0,
    duration: float | None = None,
    model: pin.Model | None = None,
    threads: int = THREADS,
) -> Simulation:
    """Simulate the arm tracking a plan under computed-torque control (docs/design.md §8).

    The arm starts at rest at q(0) on the plan and is integrated with a fixed step on
    [0, duration], in the compensated state form of :class:`ClosedLoop`. Arguments left at
    None come from ``plan.scenario.simulation``. Beyond ``plan.tf`` the reference is rest
    at the end of the line; its velocity steps there, so the integration restarts at tf.

    Args:
        plan: the plan to track.
        integrator: ``"bpc"`` or ``"rk4"``.
        step: the integration step h [s].
        block: BPC block size k.
        corrections: BPC corrector sweeps m.
        kp: proportional gain [1/s^2].
        kd: derivative gain [1/s].
        saturate: clip the controller's torque to the planned limits (reported, never
            silent: see :attr:`Simulation.saturated`).
        payload: point mass added at the tip frame of the simulated arm [kg], >= 0; the
            controller keeps the planned model.
        duration: simulated time [s]; default ``plan.tf``.
        model: the simulated arm's Pinocchio model (same joints as the plan's robot);
            default the planned model. ``payload`` is added to it.
        threads: threads of the batched Pinocchio calls.

    Returns:
        The simulation, sampled at 0, h, 2h, ... <= duration (and at tf when the run goes
        beyond it).

    Raises:
        InvalidInput: an argument is malformed or out of range; the step is outside the
            integrator's stability range for this closed loop (the message gives the
            largest stable step); or the integration diverged.
    """
    start = time.perf_counter()
    if not isinstance(plan, Plan):
        raise InvalidInput(
            f"simulate() needs a Plan, got {type(plan).__name__}",
            "simulate(plan)",
            "pass the result of dpct.plan(scenario)",
        )
    settings = _settings(plan, integrator, step, block, corrections, kp, kd)
    if not isinstance(saturate, bool | np.bool_):
        raise _bad("saturate", saturate, "pass True or False")
    payload = _number("payload", payload, minimum=0.0, strict=False)
    duration = plan.tf if duration is None else _number("duration", duration, 0.0, strict=True)
    if not is_count(threads) or threads < 1:
        raise _bad("threads", threads, "pass an integer >= 1")
    if duration / settings.step > MAX_SAMPLES:
        raise InvalidInput(
            f"a {duration:.4g} s simulation at a step of {settings.step:.3g} s makes more than "
            f"{MAX_SAMPLES:.0e} steps",
            "simulate(step=...), or [simulation] step",
            "raise the step",
        )
    robot = plan.scenario.robot
    simulated = robot.model if model is None else _check_model(model, robot)
    if payload > 0:
        simulated = with_payload(simulated, robot.tip, payload)
    h = settings.step
    method = rk4() if settings.integrator == "rk4" else bpc(settings.block, settings.corrections)
    load_kernels()  # once per process, so that it stays out of the loop's wall time
    setup_start = time.perf_counter()
    loop = ClosedLoop(plan, settings.kp, settings.kd, bool(saturate), simulated, int(threads))
    setup_time = time.perf_counter() - setup_start
    _check_stability(loop, method, settings)

    # the loop proper: the reference tabulated on the integrator's lattice, integration
    loop_start = time.perf_counter()
    n = robot.n
    t, y, evaluations, rounds = _integrate(loop, method, 0.0, min(duration, plan.tf), h)
    x = loop.absolute(t, y)
    if duration > plan.tf * (1 + 1e-12):
        # the reference's velocity steps at tf: restart there, tracking the rest it holds
        if t[-1] < plan.tf - 1e-9 * h:
            bridge = rk4().integrate(loop, float(t[-1]), y[-1], plan.tf - float(t[-1]), 1)
            evaluations, rounds = evaluations + bridge.evaluations, rounds + bridge.rounds
            t = np.append(t, plan.tf)
            x = np.vstack([x, loop.absolute(t[-1:], bridge.y[-1:])])
        hold = ClosedLoop(plan, loop.kp, loop.kd, loop.saturate, simulated, int(threads), hold=True)
        held = hold.state_of(t[-1:], x[-1:, :n], x[-1:, n:])[0]
        t2, y2, e2, r2 = _integrate(hold, method, float(t[-1]), duration, h, held)
        t, x = np.append(t, t2[1:]), np.vstack([x, hold.absolute(t2[1:], y2[1:])])
        evaluations, rounds = evaluations + e2, rounds + r2
    wall_time = setup_time + time.perf_counter() - loop_start
    return _result(
        plan, loop, settings, bool(saturate), payload, t, x, evaluations, rounds, wall_time, start
    )


def _integrate(loop: ClosedLoop, method, a: float, b: float, h: float, y0=None):
    """Integrate the loop on [a, b] with step h, the reference tabulated on the lattice.

    Returns:
        ``(t (K,), y (K, 2n), evaluations, rounds)`` at a + i h <= b.
    """
    n_steps = max(1, math.ceil((b - a) / h - 1e-9))
    if isinstance(method, RK4):
        loop.use_lattice(a, h / 2, 2 * n_steps + 1)
    else:
        loop.use_lattice(a, h, -(-n_steps // method.k) * method.k + 1)
    y0 = loop.initial_state() if y0 is None else y0
    solution = method.integrate(loop, a, y0, h, n_steps)
    keep = solution.t <= b + 1e-9 * h
    return solution.t[keep], solution.y[keep], solution.evaluations, solution.rounds


def _result(plan, loop, settings, saturate, payload, t, x, evaluations, rounds, wall_time, start):
    """Check the integrated motion and derive the outputs of a :class:`Simulation`."""
    robot, scenario = plan.scenario.robot, plan.scenario
    n = robot.n
    finite = np.all(np.isfinite(x), axis=1)
    finite[finite] &= np.abs(x[finite, n:]).max(axis=1) < DIVERGED_SPEED
    if not finite.all():
        raise InvalidInput(
            f"the simulation diverged at t = {float(t[np.argmin(finite)]):.4g} s",
            f"simulate(integrator={settings.integrator!r}, step={settings.step})",
            "reduce the step, lower kp and kd, or use integrator 'rk4'",
        )
    tau, clipped = loop.torque(t, x)
    hand, hand_velocity = _hand(loop.simulated.model, robot.tip, x[:, :n], x[:, n:])
    axes = [i for i in robot.task_rows if i < 3]
    if scenario.tracks_part:
        target = scenario.part_position(t)
        target_velocity = scenario.part_velocity(t)
    else:
        target = loop.reference.hand(t)
        r, rd, _ = plan.path_state(np.minimum(t, plan.tf))
        target_velocity = np.where(t > plan.tf, 0.0, rd)[:, None] * scenario.line.tangent(r)
    error = np.linalg.norm(hand[:, axes] - target[:, axes], axis=1)
    velocity_error = np.linalg.norm(hand_velocity[:, axes] - target_velocity[:, axes], axis=1)
    within = t <= plan.tf + 1e-9
    settling = None
    if scenario.tracks_part:
        settling = first_settled(
            t[within],
            error[within],
            velocity_error[within],
            scenario.settle_position_tol,
            scenario.settle_velocity_tol,
        )
    since = plan.settling_time if plan.settling_time is not None else settling
    after = None
    if since is not None:
        window = within & (t >= since - 1e-9)
        after = float(error[window].max()) if window.any() else None
    return Simulation(
        plan=plan,
        settings=settings,
        saturate=saturate,
        payload=payload,
        t=t,
        q=x[:, :n],
        qd=x[:, n:],
        tau=tau,
        saturated=clipped,
        hand=hand,
        hand_velocity=hand_velocity,
        target=target,
        tracking_error=error,
        velocity_error=velocity_error,
        settling_time=settling,
        max_error_after_settling=after,
        max_abs_torque=np.abs(tau).max(axis=0),
        evaluations=evaluations,
        rounds=rounds,
        wall_time=wall_time,
        total_time=time.perf_counter() - start,
        real_time_factor=float(t[-1] - t[0]) / wall_time,
    )


def _hand(model: pin.Model, tip: str, q: np.ndarray, v: np.ndarray):
    """Tip position and linear velocity (world axes) along a motion, each (K, 3) [m, m/s]."""
    data = model.createData()
    tip_id = frame_id(model, tip)
    frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    hand = np.empty((len(q), 3))
    velocity = np.empty((len(q), 3))
    for k in range(len(q)):
        pin.forwardKinematics(model, data, q[k], v[k])
        hand[k] = pin.updateFramePlacement(model, data, tip_id).translation
        velocity[k] = pin.getFrameVelocity(model, data, tip_id, frame).linear
    return hand, velocity


def _check_stability(loop: ClosedLoop, method, settings: SimulationSettings) -> None:
    """Refuse a step outside the integrator's stability range for the closed loop."""
    plan = loop.plan
    times = np.linspace(0.0, plan.tf, 5)
    eigenvalues = jacobian_eigenvalues(loop, times)
    h = settings.step
    if all(amplification(method, MARGIN * h * lam) <= 1 + 1e-9 for lam in eigenvalues):
        return
    omega = float(np.abs(eigenvalues).max())
    limit = stable_step(method, eigenvalues)
    raise InvalidInput(
        f"step {h} s is outside the stability range of {method.name} for this closed loop: "
        f"h·ω_max = {h * omega:.3g}, ω_max = {omega:.3g} rad/s (kp = {settings.kp:g}, "
        f"kd = {settings.kd:g}; a margin of {MARGIN} included)",
        f"simulate(integrator={settings.integrator!r}, step={h})",
        f"use step <= {limit:.3g} s, lower kp and kd, or use integrator 'rk4'",
    )


def _check_model(model, robot) -> pin.Model:
    if not isinstance(model, pin.Model):
        raise _bad("model", type(model).__name__, "pass a pinocchio.Model of the planned arm")
    if model.nq != robot.model.nq or model.nv != robot.model.nv or not model.existFrame(robot.tip):
        raise InvalidInput(
            f"the simulated model has nq = {model.nq}, nv = {model.nv}"
            + ("" if model.existFrame(robot.tip) else f" and no frame {robot.tip!r}"),
            "simulate(model=...)",
            f"pass a model of the planned arm: nq = nv = {robot.n} with the tip frame",
        )
    return model


def _settings(plan, integrator, step, block, corrections, kp, kd) -> SimulationSettings:
    """The scenario's simulation settings with the given overrides, validated."""
    base = plan.scenario.simulation
    changes = {}
    if integrator is not None:
        if integrator not in INTEGRATORS:
            raise _bad("integrator", integrator, f"use one of {', '.join(INTEGRATORS)}")
        changes["integrator"] = integrator
    if step is not None:
        changes["step"] = _number("step", step, 0.0, strict=True)
    for name, value, most in (("block", block, MAX_BLOCK), ("corrections", corrections, None)):
        if value is not None:
            if not is_count(value) or value < 1 or (most is not None and value > most):
                bound = "from 1 to " + str(most) if most is not None else ">= 1"
                raise _bad(name, value, f"pass an integer {bound}")
            changes[name] = int(value)
    for name, value in (("kp", kp), ("kd", kd)):
        if value is not None:
            changes[name] = _number(name, value, 0.0, strict=False)
    return dataclasses.replace(base, **changes)


def _number(name: str, value, minimum: float, strict: bool) -> float:
    ok = is_number(value)
    if ok:
        value = float(value)
        ok = math.isfinite(value) and (value > minimum if strict else value >= minimum)
    if not ok:
        relation = ">" if strict else ">="
        raise _bad(name, value, f"pass a finite number {relation} {minimum:g}")
    return value


def _bad(name: str, value, fix: str) -> InvalidInput:
    return InvalidInput(f"{name} = {value!r} is invalid", f"simulate({name}=...)", fix)
