"""Closed-loop simulation of a plan: computed-torque tracking of the arm's forward dynamics.

The closed loop of docs/design.md §8 is plan → controller → arm. The controller is
computed-torque on the *planned* model,

    τ = RNEA(q, q̇, q̈_d + Kp e + Kd ė),   e = q_d − q,

optionally saturated at the planned torque limits, and the arm is the forward dynamics
q̈ = ABA(q, q̇, τ) of the *simulated* model, which may carry a payload at the tip (or be any
other model of the same joints) to study robustness. :mod:`dpct.simulation.integrators` (BPC or RK4,
fixed step) integrates it in a state that is the deviation from the plan, with the plan's
steps of q̈_d at its nodes taken out (:class:`ClosedLoop` says why).

Both RNEA and ABA are evaluated for a whole batch of states in one call of
``pinocchio.rneaInParallel`` / ``pinocchio.abaInParallel`` over a ``ModelPool``, so the k
points of one BPC sweep cost one batched round (the method's temporal parallelism). On one
thread the batched call already beats a Python loop of ``pin.aba`` (UR5, 4 states: 6.7 µs
against 12 µs). A second thread helps only from about 4 UR5 states per batch on an idle
machine, and costs several times more when the cores are shared, so the default is one.

The reference q_d = f(r), q̇_d = f′ṙ, q̈_d = f′r̈ + f″ṙ² uses the plan's exact r(t)
(:meth:`~dpct.planning.plan_result.Plan.path_state`) and the quintic Hermite interpolant of the
plan's own IK samples, checked against exact IK (:meth:`~dpct.model.joint_path.JointPath.at`).
It matches exact IK to about 1e-13 rad in q, 1e-10 in f′ and 3e-8 in f″ (the finite-difference
noise of f″ itself), costs no IK at run time and is defined at any time, so fixed-step and
adaptive integrators see the same right-hand side. Before the plan's dwell ends the reference is
rest at q(0); after tf it is rest at the end of the line (the hand stops; the part moves on).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numba
import numpy as np
import pinocchio as pin

from dpct.errors import InvalidInput
from dpct.model.batched_dynamics import THREADS, BatchedDynamics
from dpct.model.robot import frame_id
from dpct.model.scenario import INTEGRATORS, SimulationSettings
from dpct.numbers import is_count, is_number
from dpct.planning.plan_result import Plan, first_settled
from dpct.simulation.integrators import BPC, RK4, RightHandSide, bpc, bpc_coefficients, rk4

#: The stability check asks the method to be stable at MARGIN times h·λ for every eigenvalue
#: λ of the linearised closed loop, to cover what the linearisation leaves out (Coriolis
#: terms, the configuration changing along the path).
MARGIN = 1.25
#: A state whose joint speed exceeds this has diverged [rad/s].
DIVERGED_SPEED = 1e6


# ------------------------------------------------------------------------------------ dynamics


def with_payload(model: pin.Model, frame: str, mass: float) -> pin.Model:
    """A copy of ``model`` with a point mass rigidly attached at a frame's origin.

    Args:
        model: the arm.
        frame: the frame that carries the mass, e.g. the tip.
        mass: the payload [kg], >= 0.

    Returns:
        A new model; ``model`` is unchanged.
    """
    copy = pin.Model(model)
    placement = copy.frames[frame_id(copy, frame)].placement
    joint = copy.frames[frame_id(copy, frame)].parentJoint
    point = pin.Inertia(float(mass), placement.translation.copy(), np.zeros((3, 3)))
    copy.inertias[joint] = copy.inertias[joint] + point
    return copy


def arm_mass(model: pin.Model) -> float:
    """Total mass of the model's bodies [kg]."""
    return float(sum(inertia.mass for inertia in model.inertias))


def open_loop(model: pin.Model, torque: np.ndarray, threads: int = THREADS) -> RightHandSide:
    """The batched right-hand side of the arm's open-loop dynamics under constant torque.

    Args:
        model: the arm.
        torque: the joint torques, shape (n,) [N m].
        threads: threads of the batched ABA.

    Returns:
        ``f(t (B,), y (B, 2n)) -> (B, 2n)``: y = [q, q̇], ẏ = [q̇, ABA(q, q̇, τ)].
    """
    dynamics = BatchedDynamics(model, threads)
    n = model.nv
    torque = np.asarray(torque, dtype=float)
    if torque.shape != (n,):
        raise ValueError(f"torque has shape {torque.shape}, expected ({n},)")

    def f(t: np.ndarray, y: np.ndarray) -> np.ndarray:
        q, v = np.ascontiguousarray(y[:, :n]), np.ascontiguousarray(y[:, n:])
        qdd = np.empty_like(q)
        dynamics.forward(q, v, np.tile(torque, (len(y), 1)), qdd)
        return np.concatenate((v, qdd), axis=1)

    return f


# ------------------------------------------------------------------------------------ reference


class Reference:
    """The plan's joint reference q_d, q̇_d, q̈_d at any time (see the module docstring).

    Args:
        plan: the plan.
        hold: the reference after tf at all times: rest at the end of the line.

    Attributes:
        plan, hold: as given.
    """

    def __init__(self, plan: Plan, hold: bool = False) -> None:
        self.plan = plan
        self.hold = bool(hold)

    def path(self, r) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """f(r), f′(r), f″(r) at path parameters r (K,), each (K, n) [rad]."""
        return self.plan.path.at(r)

    def __call__(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reference at times t from t0, shape (K,) [s].

        Returns:
            ``(q_d [rad], q̇_d [rad/s], q̈_d [rad/s^2])``, each (K, n).
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        tf = self.plan.tf
        r, rd, rdd = self.plan.path_state(np.minimum(t, tf))
        after = (t > tf) | self.hold
        r = np.where(after, 1.0, r)
        rd, rdd = np.where(after, 0.0, rd), np.where(after, 0.0, rdd)
        f, f1, f2 = self.path(r)
        return f, f1 * rd[:, None], f1 * rdd[:, None] + f2 * (rd**2)[:, None]

    def hand(self, t) -> np.ndarray:
        """The planned hand position x_h(r(t)) on the line at times t, shape (K, 3) [m]."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        r, _, _ = self.plan.path_state(np.minimum(t, self.plan.tf))
        return self.plan.scenario.line.point(np.where(self.hold, 1.0, r))


# ------------------------------------------------------------------------------------ closed loop


@numba.njit(cache=True)
def _command(y, table, j0, kp, kd):
    """q, q̇ and the commanded acceleration for states y (B, 2n), rows j0.. of a table."""
    batch, n = y.shape[0], y.shape[1] // 2
    q, v, a = np.empty((batch, n)), np.empty((batch, n)), np.empty((batch, n))
    for b in range(batch):
        row = j0 + b
        for i in range(n):
            dq, dv = y[b, i], y[b, n + i]
            q[b, i] = dq + table[row, i]
            v[b, i] = dv + table[row, n + i]
            a[b, i] = table[row, 2 * n + i] - kp * dq - kd * dv
    return q, v, a


@numba.njit(cache=True)
def _clip(tau, lower, upper):
    """Clip τ (B, n) to [lower, upper] (n,) in place."""
    for b in range(tau.shape[0]):
        for i in range(tau.shape[1]):
            tau[b, i] = min(max(tau[b, i], lower[i]), upper[i])


@numba.njit(cache=True)
def _finish(y, qdd, table, j0):
    """ẏ = [y_q̇, q̈ − c] for states y (B, 2n), accelerations q̈ (B, n), rows j0.."""
    batch, n = y.shape[0], y.shape[1] // 2
    out = np.empty((batch, 2 * n))
    for b in range(batch):
        row = j0 + b
        for i in range(n):
            out[b, i] = y[b, n + i]
            out[b, n + i] = qdd[b, i] - table[row, 3 * n + i]
    return out


def _load_kernels() -> None:
    """Compile (or load from the cache) the kernels of the right-hand side."""
    y, table = np.zeros((1, 2)), np.zeros((1, 4))
    q, _, _ = _command(y, table, 0, 0.0, 0.0)
    _clip(q, np.zeros(1), np.zeros(1))
    _finish(y, q, table, 0)


#: The state forms of :class:`ClosedLoop`.
STATES = ("absolute", "deviation", "compensated")


class ClosedLoop:
    """The batched right-hand side of the closed loop, ``f(t (B,), y (B, 2n)) -> (B, 2n)``.

    Three state forms describe the same motion:

    - ``"absolute"``: y = [q, q̇].
    - ``"deviation"``: y = [δ, δ̇] = [q − q_d, q̇ − q̇_d].
    - ``"compensated"`` (the default): y = [δ − H(t), δ̇ − G(t)], where s(t) = Σ_{t_i <= t}
      J_i adds up the steps J_i that the deviation's right-hand side takes on the
      reference at the plan's nodes t_i, G = ∫ s and H = ∫ G (closed forms).

    Why: the plan's r̈, hence q̈_d, steps at every node. In absolute coordinates each step
    is a discontinuity of the right-hand side, which a fixed-step method crosses with an
    O(h²) local error; BPC's interpolating polynomials spread it over the block (for k = 8
    the whole run diverges). In deviation coordinates the step enters only through the
    model mismatch, (M_sim⁻¹ M_plan − I) Δq̈_d; with the planned model the deviation obeys
    ë + Kd ė + Kp e = 0 exactly, a smooth ODE that stays at 0. The compensated form also
    takes the mismatch's step J_i (computed once, at δ = 0) out of the state, so what is
    left is an O(δ) step and kinks. Saturation along the simulated motion brings its own
    steps back, which no state form removes. (Removing the kinks too, the steps of ḟ, was
    tried: it changed the error by less than 1e-9 m on both paper arms.)

    Args:
        plan: the plan to track; its robot is the controller's model and its torque limits
            are the saturation bounds.
        kp: proportional gain [1/s^2].
        kd: derivative gain [1/s].
        saturate: clip the controller's torque to the planned limits.
        model: the simulated arm's model; defaults to the planned one. It must have the
            planned joints.
        threads: threads of the batched Pinocchio calls.
        lattice: ``(t0, spacing, count)``: tabulate the reference at ``t0 + j spacing``,
            j < count, once. Calls whose times are consecutive lattice points then look it
            up; other times are computed directly.
        state: the state form, one of :data:`STATES`.
        hold: track the reference after tf (rest at the end of the line) at all times.

    Attributes:
        plan, kp, kd, saturate, state: as given.
        n: number of joints.
        reference: the plan's :class:`Reference`.
        planned: batched dynamics of the controller's model.
        simulated: batched dynamics of the simulated arm.
        lower, upper: the saturation bounds, shape (n,) [N m]; ±inf when off.
        jump_times: the nodes t_i whose steps the compensated form removes, shape (J,) [s].
        jumps: the steps J_i there, shape (J, n) [rad/s^2]; zeros for the other forms.
    """

    def __init__(
        self,
        plan: Plan,
        kp: float,
        kd: float,
        saturate: bool = True,
        model: pin.Model | None = None,
        threads: int = THREADS,
        lattice: tuple[float, float, int] | None = None,
        state: str = "compensated",
        hold: bool = False,
    ) -> None:
        if state not in STATES:
            raise ValueError(f"state must be one of {STATES}, got {state!r}")
        robot = plan.scenario.robot
        self.plan = plan
        self.kp = float(kp)
        self.kd = float(kd)
        self.saturate = bool(saturate)
        self.state = state
        self.reference = Reference(plan, hold)
        self.planned = BatchedDynamics(robot.model, threads)
        self.simulated = BatchedDynamics(robot.model if model is None else model, threads)
        n = self.n = robot.n
        lo, hi = robot.limits.bounds("torque")
        off = np.full(n, np.inf)
        self.lower = np.array(lo, dtype=float) if saturate else -off
        self.upper = np.array(hi, dtype=float) if saturate else off
        self._clip = bool(saturate and np.isfinite(np.concatenate([lo, hi])).any())
        # r̈ steps at the nodes only when the plan is not smoothed (check = "nodes")
        jumps = not hold and plan.smoothing == 0.0
        self.jump_times = plan.node_times[:-1].copy() if jumps else np.zeros(0)
        self.jumps = self._jumps()
        # cumulative sums of J_i, J_i t_i, J_i t_i^2 over the nodes passed; row 0: none
        powers = self.jump_times[None, :, None] ** np.arange(3)[:, None, None]
        self._sums = np.zeros((3, len(self.jump_times) + 1, n))
        self._sums[:, 1:] = np.cumsum(powers * self.jumps[None], axis=1)
        self._table: np.ndarray | None = None
        if lattice is not None:
            self.use_lattice(*lattice)

    def use_lattice(self, t0: float, spacing: float, count: int) -> None:
        """Tabulate the reference at ``t0 + j spacing``, j < count (see the class docstring)."""
        self._t0, self._inverse_spacing = float(t0), 1.0 / float(spacing)
        self._table = self._tabulate(t0 + spacing * np.arange(int(count)))

    # ---------------------------------------------------------------- the state's offsets

    def _jumps(self) -> np.ndarray:
        """J_i = f(t_i+) − f(t_i−) of the deviation's right-hand side at δ = 0, (J, n).

        Zeros unless the state is compensated.
        """
        times = self.jump_times
        if self.state != "compensated" or len(times) == 0:
            return np.zeros((len(times), self.n))
        rdd = self.plan.segment_rdd
        before = np.concatenate([[0.0], rdd[:-1]])  # the hand rests before the first node
        r, rd, _ = self.plan.path_state(times)
        f, f1, f2 = self.reference.path(r)
        q, v = np.vstack([f, f]), np.vstack([f1, f1]) * np.tile(rd, 2)[:, None]
        a = np.vstack([f1, f1]) * np.concatenate([rdd, before])[:, None]
        a += np.vstack([f2, f2]) * np.tile(rd**2, 2)[:, None]
        tau = np.empty_like(a)
        self.planned.inverse(q, v, a, tau)
        np.clip(tau, self.lower, self.upper, out=tau)
        qdd = np.empty_like(a)
        self.simulated.forward(q, v, tau, qdd)
        rhs = qdd - a
        return rhs[: len(times)] - rhs[len(times) :]

    def offsets(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """H(t), G(t), s(t): the compensated form's offsets at times t (B,), each (B, n).

        s = Σ J_i, G = Σ J_i (t − t_i) and H = Σ J_i (t − t_i)² / 2 over the nodes t_i <= t.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        j = np.searchsorted(self.jump_times, t, side="right")
        s0, s1, s2 = self._sums[:, j]
        tt = t[:, None]
        return 0.5 * (s0 * tt**2 - 2.0 * s1 * tt + s2), s0 * tt - s1, s0

    def _tabulate(self, t: np.ndarray) -> np.ndarray:
        """Rows [x_0, w, c] at times t, shape (len(t), 4n).

        The absolute state is x = y + x_0, the commanded acceleration w − Kp y_q − Kd y_q̇,
        and the second half of ẏ is q̈ − c.
        """
        q, qd, qdd = self.reference(t)
        if self.state == "absolute":
            zero = np.zeros_like(q)
            return np.hstack([zero, zero, qdd + self.kp * q + self.kd * qd, zero])
        big_h, big_g, steps = self.offsets(t)
        w = qdd - self.kp * big_h - self.kd * big_g
        return np.hstack([q + big_h, qd + big_g, w, qdd + steps])

    def _rows(self, t: np.ndarray) -> tuple[np.ndarray, int]:
        """A table and the first of its rows for times t, one row per time.

        The lattice table when t are consecutive points of it, else rows computed now.
        """
        if self._table is not None:
            times = t.tolist()
            j0 = round((times[0] - self._t0) * self._inverse_spacing)
            if j0 >= 0 and j0 + len(times) <= len(self._table):
                for i, ti in enumerate(times):
                    if abs((ti - self._t0) * self._inverse_spacing - (j0 + i)) > 1e-6:
                        break
                else:
                    return self._table, j0
        return self._tabulate(t), 0

    # ---------------------------------------------------------------- the right-hand side

    def __call__(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
        """ẏ for states y (B, 2n) at times t (B,).

        With q̈ = ABA_sim(q, q̇, sat(RNEA_plan(q, q̇, q̈_d + Kp e + Kd ė))): absolute
        ẏ = [q̇, q̈]; deviation ẏ = [δ̇, q̈ − q̈_d]; compensated ẏ = [δ̇ − G, q̈ − q̈_d − s].
        The arithmetic around the two batched Pinocchio calls is compiled (it is half the
        time of a round in NumPy).
        """
        table, j0 = self._rows(t)
        q, v, a = _command(y, table, j0, self.kp, self.kd)
        tau = np.empty_like(a)
        self.planned.inverse(q, v, a, tau)
        if self._clip:
            _clip(tau, self.lower, self.upper)
        qdd = np.empty_like(a)
        self.simulated.forward(q, v, tau, qdd)
        return _finish(y, qdd, table, j0)

    def initial_state(self) -> np.ndarray:
        """The state at t = 0 with the arm at rest on the plan, shape (2n,)."""
        zero = np.zeros(1)
        return self.state_of(zero, self.reference(zero)[0], np.zeros((1, self.n)))[0]

    def state_of(self, t, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The states (B, 2n) of joint positions q and velocities qd (B, n) at times t (B,)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.hstack([q, qd]) - self._tabulate(t)[:, : 2 * self.n]

    def absolute(self, t, y: np.ndarray) -> np.ndarray:
        """The absolute states [q, q̇] (B, 2n) of states y (B, 2n) at times t (B,)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.asarray(y, dtype=float) + self._tabulate(t)[:, : 2 * self.n]

    def torque(self, t, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The applied torque and where it was clipped, at absolute states x = [q, q̇].

        Args:
            t: times, shape (B,) [s].
            x: absolute states, shape (B, 2n).

        Returns:
            ``(τ (B, n) [N m], clipped (B, n) bool)``.
        """
        n = self.n
        x = np.asarray(x, dtype=float)
        q, v = np.ascontiguousarray(x[:, :n]), np.ascontiguousarray(x[:, n:])
        q_d, qd_d, qdd_d = self.reference(np.atleast_1d(np.asarray(t, dtype=float)))
        a = qdd_d + self.kp * (q_d - q) + self.kd * (qd_d - v)
        tau = np.empty_like(a)
        self.planned.inverse(q, v, a, tau)
        clipped = (tau > self.upper) | (tau < self.lower)
        return np.clip(tau, self.lower, self.upper), clipped


# ------------------------------------------------------------------------------------ stability


def amplification(integrator: RK4 | BPC, z: complex) -> float:
    """Spectral radius of the integrator's linear map on y' = λy, with z = hλ.

    For RK4 it is the step's |R(z)|; for BPC(k, m) the spectral radius of the map from one
    block's k points to the next's. The method is stable at z when it is <= 1.

    Args:
        integrator: an :class:`~dpct.simulation.integrators.RK4` or
            :class:`~dpct.simulation.integrators.BPC`.
        z: h times an eigenvalue of the Jacobian.
    """
    if isinstance(integrator, RK4):
        return abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)
    k, m = integrator.k, integrator.m
    p, c = bpc_coefficients(k)
    c0, c1 = c[:, 0], c[:, 1:]
    # state: the previous block's points y_{n-1,1..k}; y_{n,0} is its last entry
    start = np.zeros((k, k), dtype=complex)
    start[:, -1] = 1.0
    block = start + z * p
    for _ in range(m):
        block = start + z * (np.outer(c0, start[-1]) + c1 @ block)
    return float(np.abs(np.linalg.eigvals(block)).max())


def jacobian_eigenvalues(loop: ClosedLoop, times: np.ndarray) -> np.ndarray:
    """Eigenvalues of the closed loop's Jacobian ∂ẋ/∂x on the reference, saturation off.

    Central differences of the absolute right-hand side at x = [q_d, q̇_d], all
    perturbations at all times in one batched call. Saturation is left out: it only cuts
    the feedback, and the stiff modes are the feedback's.

    Args:
        loop: the closed loop (its plan, gains and simulated model are used).
        times: times to linearise at, shape (T,) [s].

    Returns:
        All eigenvalues, shape (T 2n,) [1/s].
    """
    unsaturated = ClosedLoop(
        loop.plan,
        loop.kp,
        loop.kd,
        saturate=False,
        model=loop.simulated.model,
        threads=loop.planned.threads,
        state="absolute",
    )
    d = 2 * loop.n
    times = np.asarray(times, dtype=float)
    q, qd, _ = loop.reference(times)
    x = np.hstack([q, qd])
    eps = 1e-6 * np.maximum(1.0, np.abs(x))  # (T, d)
    offsets = np.concatenate([np.eye(d), -np.eye(d)])  # (2d, d)
    states = (x[:, None, :] + offsets[None] * eps[:, None, :]).reshape(-1, d)
    f = unsaturated(np.repeat(times, 2 * d), states).reshape(len(times), 2 * d, d)
    columns = (f[:, :d] - f[:, d:]) / (2 * eps[:, :, None])  # [T, column j, row i]
    return np.concatenate([np.linalg.eigvals(c.T) for c in columns])


def stable_step(integrator: RK4 | BPC, eigenvalues: np.ndarray, margin: float = MARGIN) -> float:
    """The largest step h for which the integrator is stable at margin · h · λ for every λ.

    Bisection on h, from the step where h·max|λ| = 4 down (no method here is stable beyond).

    Args:
        integrator: the integrator.
        eigenvalues: the Jacobian's eigenvalues [1/s].
        margin: safety factor on h·λ.

    Returns:
        The step [s]; inf when every eigenvalue is 0.
    """
    scale = float(np.abs(eigenvalues).max()) if len(eigenvalues) else 0.0
    if scale == 0.0:
        return math.inf

    def stable(h: float) -> bool:
        return all(amplification(integrator, margin * h * lam) <= 1 + 1e-9 for lam in eigenvalues)

    lo, hi = 0.0, 4.0 / scale
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


# ------------------------------------------------------------------------------------ result


@dataclass(frozen=True, eq=False)
class Simulation:
    """The simulated motion of the arm under the tracking controller.

    Attributes:
        plan: the simulated plan.
        settings: the integrator and gains that ran.
        saturate: whether the torque was clipped to the planned limits.
        payload: the point mass added at the tip of the simulated arm [kg].
        t: sample times from t0, the integrator's grid 0, h, 2h, ... <= duration, shape (K,) [s].
        q: joint positions, shape (K, n) [rad].
        qd: joint velocities, shape (K, n) [rad/s].
        tau: the applied (saturated) controller torques, shape (K, n) [N m].
        saturated: where the controller's torque was clipped, shape (K, n) bool.
        hand: tip position of the simulated arm in the world, shape (K, 3) [m].
        hand_velocity: its linear velocity J q̇, shape (K, 3) [m/s].
        target: what the hand should be at: the part, or for ``objective = "time"`` the
            planned hand point on the line, shape (K, 3) [m].
        tracking_error: |x_h − target| over the task's position axes, shape (K,) [m].
        velocity_error: |ẋ_h − target velocity| over the same axes, shape (K,) [m/s].
        settling_time: first sample time after which, up to tf, both errors are within the
            scenario's tolerances (docs/design.md §2.6), on the simulated hand; None if never, and
            always None for ``objective = "time"`` [s].
        max_error_after_settling: max tracking error over [t_s, tf], t_s the *plan's*
            settling time (what the plan promised), else the simulation's own; None if
            neither exists [m].
        max_abs_torque: peak |τ| per joint, shape (n,) [N m].
        evaluations: states at which the right-hand side was evaluated.
        rounds: batched calls of the right-hand side.
        wall_time: wall time of the simulation's loop: reference table and integration [s].
        total_time: wall time of :func:`simulate`, checks and outputs included [s].
        real_time_factor: simulated seconds per wall second of the loop, t[-1] / wall_time.
    """

    plan: Plan
    settings: SimulationSettings
    saturate: bool
    payload: float
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    saturated: np.ndarray
    hand: np.ndarray
    hand_velocity: np.ndarray
    target: np.ndarray
    tracking_error: np.ndarray
    velocity_error: np.ndarray
    settling_time: float | None
    max_error_after_settling: float | None
    max_abs_torque: np.ndarray
    evaluations: int
    rounds: int
    wall_time: float
    total_time: float
    real_time_factor: float

    def __post_init__(self) -> None:
        size, n = len(self.t), self.plan.scenario.robot.n
        shapes: dict[str, tuple[int, ...]] = {
            "t": (size,),
            "tracking_error": (size,),
            "velocity_error": (size,),
        }
        shapes |= {k: (size, n) for k in ("q", "qd", "tau", "saturated")}
        shapes |= {k: (size, 3) for k in ("hand", "hand_velocity", "target")}
        shapes["max_abs_torque"] = (n,)
        for name, shape in shapes.items():
            value = np.asarray(getattr(self, name), dtype=bool if name == "saturated" else float)
            if value.shape != shape:
                raise ValueError(f"Simulation.{name} has shape {value.shape}, expected {shape}")
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def integrator(self) -> str:
        """The integrator's name, e.g. ``"bpc(k=4, m=2)"``."""
        s = self.settings
        return "rk4" if s.integrator == "rk4" else f"bpc(k={s.block}, m={s.corrections})"

    @property
    def saturated_fraction(self) -> float:
        """Fraction of samples at which at least one joint's torque was clipped."""
        return float(self.saturated.any(axis=1).mean()) if len(self.t) else 0.0

    def to_dict(self) -> dict:
        """The ``simulation`` key of the result JSON (docs/design.md §8), plain JSON types.

        Beyond §8 it carries the gains, ``saturate``, ``payload`` [kg],
        ``saturated_fraction`` and ``total_time`` [s]. ``block`` and ``corrections`` are null
        for RK4.
        """
        s = self.settings
        is_bpc = s.integrator == "bpc"
        return {
            "integrator": s.integrator,
            "step": float(s.step),
            "block": int(s.block) if is_bpc else None,
            "corrections": int(s.corrections) if is_bpc else None,
            "kp": float(s.kp),
            "kd": float(s.kd),
            "saturate": self.saturate,
            "payload": float(self.payload),
            "t": self.t.tolist(),
            "q": self.q.tolist(),
            "qd": self.qd.tolist(),
            "tau": self.tau.tolist(),
            "hand": self.hand.tolist(),
            "tracking_error": self.tracking_error.tolist(),
            "settling_time": _float_or_none(self.settling_time),
            "max_error_after_settling": _float_or_none(self.max_error_after_settling),
            "max_abs_torque": self.max_abs_torque.tolist(),
            "saturated_fraction": self.saturated_fraction,
            "evaluations": int(self.evaluations),
            "rounds": int(self.rounds),
            "wall_time": float(self.wall_time),
            "total_time": float(self.total_time),
            "real_time_factor": float(self.real_time_factor),
        }

    def summary(self) -> str:
        """A short human-readable report: tracking, torques, saturation, integrator work."""
        robot = self.plan.scenario.robot
        settle = "never" if self.settling_time is None else f"{self.settling_time:.3f} s"
        at = self.plan.settling_time
        planned = "never" if at is None else f"{at:.3f} s"
        worst = self.max_error_after_settling
        error = "n/a" if worst is None else f"{worst * 1e3:.4g} mm"
        target = "part"
        if not self.plan.scenario.tracks_part:
            settle, planned, target = "n/a", "n/a", "planned hand"
        lines = [
            f"simulated       {self.t[-1]:.3f} s with {self.integrator},"
            f" h = {self.settings.step} s, kp = {self.settings.kp:g},"
            f" kd = {self.settings.kd:g}, payload {self.payload:g} kg",
            f"settling time   {settle} (plan: {planned})",
            f"error after t_s {error}",
            f"max error       {self.tracking_error.max() * 1e3:.4g} mm to the {target}",
            f"saturated       {self.saturated_fraction:.1%} of samples"
            + ("" if self.saturate else " (saturation off)"),
            f"work            {self.evaluations} evaluations in {self.rounds} rounds",
            f"wall time       {self.wall_time * 1e3:.2f} ms,"
            f" {self.real_time_factor:.0f}x real time",
            "",
        ]
        width = max(16, 2 + max(len(name) for name in robot.joint_names))
        lines.append(f"{'joint':<{width}}{'peak |tau| [N m]':>18}{'limit':>10}{'ratio':>8}")
        lo, hi = robot.limits.bounds("torque")
        for i, name in enumerate(robot.joint_names):
            limit = max(-lo[i], hi[i])
            ratio = self.max_abs_torque[i] / limit if np.isfinite(limit) else 0.0
            lines.append(
                f"{name:<{width}}{self.max_abs_torque[i]:>18.4f}{limit:>10.4g}{ratio:>8.3f}"
            )
        return "\n".join(lines)


def _float_or_none(value: float | None) -> float | None:
    return None if value is None else float(value)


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
    robot = plan.scenario.robot
    simulated = robot.model if model is None else _check_model(model, robot)
    if payload > 0:
        simulated = with_payload(simulated, robot.tip, payload)
    h = settings.step
    method = rk4() if settings.integrator == "rk4" else bpc(settings.block, settings.corrections)
    _load_kernels()  # once per process, so that it stays out of the loop's wall time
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
        target_velocity = np.broadcast_to(scenario.belt_velocity, target.shape)
    else:
        target = loop.reference.hand(t)
        _, rd, _ = plan.path_state(np.minimum(t, plan.tf))
        target_velocity = np.where(t > plan.tf, 0.0, rd)[:, None] * scenario.line.delta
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
    for name, value in (("block", block), ("corrections", corrections)):
        if value is not None:
            if not is_count(value) or value < 1:
                raise _bad(name, value, "pass an integer >= 1")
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
