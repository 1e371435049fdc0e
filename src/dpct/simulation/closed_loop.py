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

import numpy as np
import pinocchio as pin

from dpct.kernel_cache import kernel
from dpct.model.batched_dynamics import THREADS, BatchedDynamics
from dpct.planning.plan_result import Plan
from dpct.simulation.reference import Reference

# ------------------------------------------------------------------------------------ closed loop


@kernel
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


@kernel
def _clip(tau, lower, upper):
    """Clip τ (B, n) to [lower, upper] (n,) in place."""
    for b in range(tau.shape[0]):
        for i in range(tau.shape[1]):
            tau[b, i] = min(max(tau[b, i], lower[i]), upper[i])


@kernel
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


def load_kernels() -> None:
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
