"""Compiled kinematics of the arm's chain: tip placement, task error, IK and continuation.

Pinocchio evaluates one configuration per Python call, a few microseconds each with the
bindings' overhead, and the IK along a line needs about two thousand of them. These numba
kernels are the forward kinematics, the damped Newton IK behind :mod:`dpct.model.ik` and the
continuation behind :mod:`dpct.model.joint_path`, in compiled loops: 0.1 µs per evaluation of the
two-link arm's task error, 0.3 µs for a UR5 pose. The chain is read from the Pinocchio model
(:meth:`Chain.from_model`) and checked against Pinocchio's ``computeFrameJacobian``, ``log3``
and ``Jlog3`` in ``tests/test_kinematics.py``. Dynamics stay with Pinocchio.

Conventions follow :func:`dpct.model.ik.task_error`: the error is ``[p - p_d, log3(R R_d^T)]`` in
world axes, its Jacobian the tip's LOCAL_WORLD_ALIGNED Jacobian with the rotation rows
multiplied by ``Jlog3(R R_d^T)^T``, both restricted to the task's rows.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from dpct.kernel_cache import kernel


class _Work(NamedTuple):
    """Scratch arrays of one kinematics evaluation with n joints."""

    world_rotations: np.ndarray  # (n, 3, 3)
    world_positions: np.ndarray  # (n, 3)
    jacobian: np.ndarray  # (6, n), the tip's
    tip_rotation: np.ndarray  # (3, 3)
    tip_position: np.ndarray  # (3,)
    error: np.ndarray  # (6,), the 6-vector error
    relative: np.ndarray  # (3, 3), the relative rotation, then Jlog3
    log: np.ndarray  # (3,), log3 of it
    local: np.ndarray  # (3, 3), a joint's rotation in its parent's frame
    joint: np.ndarray  # (3, 3), a joint's own rotation
    shift: np.ndarray  # (3,), a joint's own translation, then a joint's world axis


class _IKWork(NamedTuple):
    """Scratch arrays of one IK solve with n joints."""

    step: np.ndarray  # (n,)
    trial: np.ndarray  # (n,)
    trial_error: np.ndarray  # (n,)
    trial_jacobian: np.ndarray  # (n, n)
    normal: np.ndarray  # (n, n), the damped normal matrix
    rhs: np.ndarray  # (n,)
    elimination: np.ndarray  # (n, n + 1), :func:`_solve`'s scratch


class _StepWork(NamedTuple):
    """Scratch arrays of one continuation step with n joints."""

    targets: np.ndarray  # (MAX_DEPTH + 2,), the r of the pending steps
    depths: np.ndarray  # (MAX_DEPTH + 2,), their halvings
    tangent: np.ndarray  # (n,)
    seed: np.ndarray  # (n,)
    solution: np.ndarray  # (n,), the new solution
    error: np.ndarray  # (n,), its error
    jacobian: np.ndarray  # (n, n), its Jacobian
    point: np.ndarray  # (3,), the target point


class _Batch(NamedTuple):
    """The solutions of K points at once, n joints."""

    q: np.ndarray  # (K, n) [rad]
    jacobians: np.ndarray  # (K, n, n)
    converged: np.ndarray  # (K,)
    accepted: np.ndarray  # (K,), by the continuation's step criterion


class LineTask(NamedTuple):
    """The line the tip follows, as the compiled continuation takes it.

    Attributes:
        start: the line's start (3,) [m].
        delta: the line's end minus its start (3,) [m].
        rotation: the target orientation (3, 3), or None (:meth:`Chain.target_rotation`).
        task_delta: the task rows of the twist [delta, 0], d(task)/dr, shape (task size,)
            [m or rad], so that f' = J⁻¹ task_delta.
        max_joint_step: the largest predicted joint step a continuation step accepts [rad].
    """

    start: np.ndarray
    delta: np.ndarray
    rotation: np.ndarray | None
    task_delta: np.ndarray
    max_joint_step: float


#: Status codes of :func:`trace`.
OK, NOT_CONVERGED, JUMPED, SINGULAR_START = 0, 1, 2, 3
#: Step halvings of the continuation before a step counts as failed (as in ``_Tracer.step``).
MAX_DEPTH = 12


def writable(x) -> np.ndarray:
    """A C-contiguous, writable float64 view or copy of x, the one array type the kernels take.

    Read-only inputs (e.g. a Line's arrays) would otherwise compile the kernels a second time.
    """
    return np.require(x, np.float64, ("C", "W"))


class Chain(NamedTuple):
    """The arm's kinematic tree as arrays, as the compiled kernels take it.

    Numba types a named tuple by field. Joint i (0-based, Pinocchio's joint i + 1) moves
    coordinate i of q.

    Attributes:
        parents: parent joint of each joint, -1 for the base (n,).
        rotations: rotation of each joint's placement in its parent's frame (n, 3, 3).
        translations: translation of each joint's placement in its parent's frame (n, 3) [m].
        axes: unit axis of each joint in its own frame (n, 3).
        prismatic: whether each joint is prismatic, else revolute (n,).
        support: whether each joint moves the tip (n,).
        tip_joint: the joint the tip frame is fixed to, -1 for the base.
        tip_rotation: the tip frame's rotation in that joint's frame (3, 3).
        tip_translation: the tip frame's translation in that joint's frame (3,) [m].
        rows: the task's rows of the 6-vector [position, rotation] (m,).
    """

    parents: np.ndarray
    rotations: np.ndarray
    translations: np.ndarray
    axes: np.ndarray
    prismatic: np.ndarray
    support: np.ndarray
    tip_joint: int
    tip_rotation: np.ndarray
    tip_translation: np.ndarray
    rows: np.ndarray

    @classmethod
    def from_model(cls, model: pin.Model, tip_id: int, rows: tuple[int, ...]) -> Chain:
        """Read the chain of a model of 1-DoF revolute and prismatic joints.

        Args:
            model: the Pinocchio model, its joints all with nq = nv = 1.
            tip_id: the tip frame's id.
            rows: the task's rows of [position, rotation], e.g. (0, 1) for ``"xy"``.
        """
        n = model.nv
        parents = np.empty(n, dtype=np.int64)
        rotations, translations = np.empty((n, 3, 3)), np.empty((n, 3))
        axes, prismatic = np.empty((n, 3)), np.empty(n, dtype=np.bool_)
        for joint in list(model.joints)[1:]:
            i = joint.idx_v
            if joint.idx_q != i or joint.nq != 1 or joint.nv != 1:
                raise ValueError(f"joint {model.names[joint.id]!r} is not a 1-DoF joint")
            parent = model.parents[joint.id]
            parents[i] = model.joints[parent].idx_v if parent > 0 else -1
            placement = model.jointPlacements[joint.id]
            rotations[i], translations[i] = placement.rotation, placement.translation
            data = joint.createData()
            joint.calc(data, np.zeros(model.nq))
            subspace = np.asarray(data.S, dtype=float).reshape(6)  # [linear, angular]
            prismatic[i] = not np.any(subspace[3:])
            axes[i] = subspace[:3] if prismatic[i] else subspace[3:]
        frame = model.frames[tip_id]
        tip_joint = model.joints[frame.parentJoint].idx_v if frame.parentJoint > 0 else -1
        support = np.zeros(n, dtype=np.bool_)
        j = tip_joint
        while j >= 0:
            support[j] = True
            j = parents[j]
        return cls(
            parents,
            rotations,
            translations,
            axes,
            prismatic,
            support,
            tip_joint,
            np.array(frame.placement.rotation),
            np.array(frame.placement.translation),
            np.array(rows, dtype=np.int64),
        )

    def target_rotation(self, rotation: np.ndarray) -> np.ndarray | None:
        """The target orientation as the kernels take it: None when the task has none.

        Args:
            rotation: the target orientation (3, 3).
        """
        if self.rows[-1] < 3:
            return None
        return writable(rotation)


# ------------------------------------------------------------------ small dense algebra


@kernel
def _solve(matrix, rhs, out, work) -> bool:  # noqa: C901 - a numba kernel: its loops run per edge or node, where a call out costs
    """Solve matrix @ out = rhs by Gaussian elimination with partial pivoting (n <= 6).

    ``work`` is an (n, n + 1) scratch array. False, with ``out`` undefined, for an exactly
    singular matrix (LAPACK's dgesv criterion).
    """
    n = len(rhs)
    for i in range(n):
        for j in range(n):
            work[i, j] = matrix[i, j]
        work[i, n] = rhs[i]
    for k in range(n):
        pivot = k
        for i in range(k + 1, n):
            if abs(work[i, k]) > abs(work[pivot, k]):
                pivot = i
        if work[pivot, k] == 0.0:
            return False
        if pivot != k:
            for j in range(k, n + 1):
                work[k, j], work[pivot, j] = work[pivot, j], work[k, j]
        for i in range(k + 1, n):
            factor = work[i, k] / work[k, k]
            for j in range(k, n + 1):
                work[i, j] -= factor * work[k, j]
    for i in range(n - 1, -1, -1):
        total = work[i, n]
        for j in range(i + 1, n):
            total -= work[i, j] * out[j]
        out[i] = total / work[i, i]
    return True


@kernel
def _max_abs(x) -> float:
    """Largest |x|, NaN if any entry is NaN (as numpy's max)."""
    best = 0.0
    for value in x:
        if value != value:
            return np.nan
        best = max(best, abs(value))
    return best


@kernel
def _copy(source, target) -> None:
    """target[:] = source for vectors; numba's slice assignment costs about 300 ns."""
    for i in range(len(source)):
        target[i] = source[i]


@kernel
def _copy2(source, target) -> None:
    """target[:] = source for matrices, as :func:`_copy`."""
    for i in range(source.shape[0]):
        for j in range(source.shape[1]):
            target[i, j] = source[i, j]


@kernel
def accepted(converged, predicted, correction, max_joint_step) -> bool:
    """Whether a continuation step is accepted (``_Tracer.step``).

    IK converged from the predictor, the predicted joint step is at most max_joint_step and
    Newton's correction at most a quarter of it: a correction of the step's own size means
    another branch was reached.
    """
    return converged and correction <= 0.25 * predicted + 1e-9 and predicted <= max_joint_step


@kernel
def _squared_norm(x) -> float:
    """Σ x², without the BLAS call of np.dot (costly for a few entries)."""
    total = 0.0
    for value in x:
        total += value * value
    return total


@kernel
def log3(rotation, out) -> None:
    """The rotation vector ω with exp([ω]×) = rotation, |ω| <= π, written into out (3,)."""
    r = rotation
    vx, vy, vz = 0.5 * (r[2, 1] - r[1, 2]), 0.5 * (r[0, 2] - r[2, 0]), 0.5 * (r[1, 0] - r[0, 1])
    sine = np.sqrt(vx * vx + vy * vy + vz * vz)
    cosine = 0.5 * (r[0, 0] + r[1, 1] + r[2, 2] - 1.0)
    theta = np.arctan2(sine, cosine)
    if theta < np.pi - 1e-2:
        factor = 1.0 + theta * theta / 6.0 if theta < 1e-4 else theta / sine  # θ / sin θ
        out[0], out[1], out[2] = factor * vx, factor * vy, factor * vz
        return
    # Near π the antisymmetric part vanishes: the axis a comes from R + Rᵀ = 2 c I + 2 (1 - c) a aᵀ.
    scale = 1.0 - cosine
    k = 0
    for i in range(1, 3):
        if r[i, i] > r[k, k]:
            k = i
    axis = out  # the axis first, scaled to ω below
    axis[k] = np.sqrt(max((r[k, k] - cosine) / scale, 0.0))
    for i in range(3):
        if i != k:
            axis[i] = 0.5 * (r[i, k] + r[k, i]) / (scale * axis[k])
    # the antisymmetric part is sin θ a, which fixes the sign of a
    theta_sign = -1.0 if axis[0] * vx + axis[1] * vy + axis[2] * vz < 0.0 else 1.0
    factor = theta_sign * theta / np.sqrt(axis[0] ** 2 + axis[1] ** 2 + axis[2] ** 2)
    for i in range(3):
        out[i] = factor * axis[i]


@kernel
def jlog3(omega, out) -> None:
    """Pinocchio's Jlog3 at the rotation exp([ω]×): the inverse right Jacobian of SO(3).

    ``I + [ω]×/2 + (1/θ² - (1 + cos θ) / (2 θ sin θ)) [ω]×²``, written into out (3, 3).
    """
    theta2 = omega[0] ** 2 + omega[1] ** 2 + omega[2] ** 2
    theta = np.sqrt(theta2)
    if theta < 0.1:  # the series, where the closed form cancels (truncation ~1e-16)
        beta = 1.0 / 12.0 + theta2 * (1.0 / 720.0 + theta2 * (1.0 / 30240.0 + theta2 / 1209600.0))
    else:
        beta = 1.0 / theta2 - (1.0 + np.cos(theta)) / (2.0 * theta * np.sin(theta))
    wx, wy, wz = omega[0], omega[1], omega[2]
    # [ω]×² = ω ωᵀ - θ² I
    out[0, 0], out[0, 1], out[0, 2] = 1.0, -0.5 * wz, 0.5 * wy
    out[1, 0], out[1, 1], out[1, 2] = 0.5 * wz, 1.0, -0.5 * wx
    out[2, 0], out[2, 1], out[2, 2] = -0.5 * wy, 0.5 * wx, 1.0
    for i in range(3):
        for j in range(3):
            out[i, j] += beta * (omega[i] * omega[j] - (theta2 if i == j else 0.0))


# ------------------------------------------------------------------ forward kinematics


def _work(n: int) -> _Work:
    """Scratch arrays of one kinematics evaluation with n joints."""
    return _Work(
        np.empty((n, 3, 3)),
        np.empty((n, 3)),
        np.empty((6, n)),
        np.empty((3, 3)),
        np.empty(3),
        np.empty(6),
        np.empty((3, 3)),
        np.empty(3),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty(3),
    )


@kernel(inline="always")
def _forward(chain, q, work) -> None:  # noqa: C901 - a numba kernel: its loops run per edge or node, where a call out costs
    """Joint and tip placements in the world at q, into ``work``'s world and tip arrays."""
    parents, rotations, translations = chain.parents, chain.rotations, chain.translations
    axes, prismatic = chain.axes, chain.prismatic
    tip_joint, tip_rotation, tip_translation = (
        chain.tip_joint,
        chain.tip_rotation,
        chain.tip_translation,
    )
    world_r, world_p = work.world_rotations, work.world_positions
    local, joint, shift = work.local, work.joint, work.shift
    for i in range(len(parents)):
        ax, ay, az = axes[i, 0], axes[i, 1], axes[i, 2]
        shift[0], shift[1], shift[2] = 0.0, 0.0, 0.0
        if prismatic[i]:
            for a in range(3):
                for b in range(3):
                    local[a, b] = rotations[i, a, b]
            for a in range(3):
                shift[a] = q[i] * (
                    rotations[i, a, 0] * ax + rotations[i, a, 1] * ay + rotations[i, a, 2] * az
                )
        else:  # R = placement · (I + sin q [a]× + (1 - cos q) [a]×²)
            s, c = np.sin(q[i]), np.cos(q[i])
            v = 1.0 - c
            joint[0, 0], joint[0, 1], joint[0, 2] = (
                c + v * ax * ax,
                v * ax * ay - s * az,
                v * ax * az + s * ay,
            )
            joint[1, 0], joint[1, 1], joint[1, 2] = (
                v * ay * ax + s * az,
                c + v * ay * ay,
                v * ay * az - s * ax,
            )
            joint[2, 0], joint[2, 1], joint[2, 2] = (
                v * az * ax - s * ay,
                v * az * ay + s * ax,
                c + v * az * az,
            )
            for a in range(3):
                for b in range(3):
                    local[a, b] = (
                        rotations[i, a, 0] * joint[0, b]
                        + rotations[i, a, 1] * joint[1, b]
                        + rotations[i, a, 2] * joint[2, b]
                    )
        parent = parents[i]
        for a in range(3):
            offset = translations[i, a] + shift[a]
            if parent < 0:
                world_p[i, a] = offset
                for b in range(3):
                    world_r[i, a, b] = local[a, b]
        if parent >= 0:
            for a in range(3):
                total = world_p[parent, a]
                for b in range(3):
                    total += world_r[parent, a, b] * (translations[i, b] + shift[b])
                world_p[i, a] = total
                for b in range(3):
                    world_r[i, a, b] = (
                        world_r[parent, a, 0] * local[0, b]
                        + world_r[parent, a, 1] * local[1, b]
                        + world_r[parent, a, 2] * local[2, b]
                    )
    tip_r, tip_p = work.tip_rotation, work.tip_position
    for a in range(3):
        if tip_joint < 0:
            tip_p[a] = tip_translation[a]
            for b in range(3):
                tip_r[a, b] = tip_rotation[a, b]
        else:
            total = world_p[tip_joint, a]
            for b in range(3):
                total += world_r[tip_joint, a, b] * tip_translation[b]
                tip_r[a, b] = (
                    world_r[tip_joint, a, 0] * tip_rotation[0, b]
                    + world_r[tip_joint, a, 1] * tip_rotation[1, b]
                    + world_r[tip_joint, a, 2] * tip_rotation[2, b]
                )
            tip_p[a] = total


@kernel(inline="always")
def _jacobian(chain, work) -> None:
    """The tip's LOCAL_WORLD_ALIGNED Jacobian into ``work.jacobian``, after :func:`_forward`."""
    axes, prismatic, support = chain.axes, chain.prismatic, chain.support
    world_r, world_p, jac = work.world_rotations, work.world_positions, work.jacobian
    tip_p, w = work.tip_position, work.shift
    for j in range(len(support)):
        if not support[j]:
            for a in range(6):
                jac[a, j] = 0.0
            continue
        for a in range(3):
            w[a] = world_r[j, a, 0] * axes[j, 0] + world_r[j, a, 1] * axes[j, 1]
            w[a] += world_r[j, a, 2] * axes[j, 2]
        if prismatic[j]:
            for a in range(3):
                jac[a, j] = w[a]
                jac[3 + a, j] = 0.0
        else:
            dx, dy, dz = (
                tip_p[0] - world_p[j, 0],
                tip_p[1] - world_p[j, 1],
                tip_p[2] - world_p[j, 2],
            )
            jac[0, j] = w[1] * dz - w[2] * dy
            jac[1, j] = w[2] * dx - w[0] * dz
            jac[2, j] = w[0] * dy - w[1] * dx
            for a in range(3):
                jac[3 + a, j] = w[a]


@kernel
def _rotation_error(tip_r, rotation, full, jac, relative, omega) -> None:
    """The rotation rows: full[3:] = log3(R R_d^T), jac[3:] = Jlog3(R R_d^T)^T jac[3:]."""
    for a in range(3):
        for b in range(3):
            relative[a, b] = (
                tip_r[a, 0] * rotation[b, 0]
                + tip_r[a, 1] * rotation[b, 1]
                + tip_r[a, 2] * rotation[b, 2]
            )
    log3(relative, omega)
    jlog3(omega, relative)  # relative now holds Jlog3
    for a in range(3):
        full[3 + a] = omega[a]
    for j in range(jac.shape[1]):
        w0, w1, w2 = jac[3, j], jac[4, j], jac[5, j]
        for a in range(3):  # Jlog3ᵀ · angular column
            jac[3 + a, j] = relative[0, a] * w0 + relative[1, a] * w1 + relative[2, a] * w2


@kernel
def _task_error(chain, q, position, rotation, error, jacobian, work) -> None:
    """The task error (m,) and its Jacobian (m, n) at q, into error and jacobian.

    ``rotation`` is None for a task without rotation rows (:attr:`Chain.target_rotation`):
    the kernels are then compiled without the rotation code, which would otherwise slow
    every evaluation about threefold.
    """
    rows = chain.rows
    _forward(chain, q, work)
    _jacobian(chain, work)
    jac, full = work.jacobian, work.error
    for a in range(3):
        full[a] = work.tip_position[a] - position[a]
    if rotation is not None:  # compiled away for position tasks, which pass None
        _rotation_error(work.tip_rotation, rotation, full, jac, work.relative, work.log)
    for k in range(len(rows)):
        error[k] = full[rows[k]]
        for j in range(jac.shape[1]):
            jacobian[k, j] = jac[rows[k], j]


def task_errors(chain, q, positions, rotation):
    """:func:`dpct.model.ik.task_error` at many configurations, and the tip positions.

    Args:
        chain: :class:`Chain`.
        q: joint positions (K, n) [rad].
        positions: target tip positions (K, 3) [m].
        rotation: target tip orientation (3, 3), or None (:meth:`Chain.target_rotation`).

    Returns:
        ``(errors (K, m), jacobians (K, m, n), tips (K, 3) [m])``. One kernel for both, so
        that the tip positions need no kernel of their own to compile.
    """
    size, n = q.shape
    m = len(chain.rows)
    errors, jacobians, tips = np.empty((size, m)), np.empty((size, m, n)), np.empty((size, 3))
    _task_errors(chain, q, positions, rotation, errors, jacobians, tips, _work(n))
    return errors, jacobians, tips


@kernel
def _task_errors(chain, q, positions, rotation, errors, jacobians, tips, work) -> None:
    """:func:`task_errors` into errors, jacobians and tips."""
    for k in range(q.shape[0]):
        _task_error(chain, q[k], positions[k], rotation, errors[k], jacobians[k], work)
        _copy(work.tip_position, tips[k])


# ------------------------------------------------------------------ IK


def _ik_work(n: int) -> _IKWork:
    """Scratch arrays of one IK solve with n joints."""
    return _IKWork(
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty((n, n)),
        np.empty((n, n)),
        np.empty(n),
        np.empty((n, n + 1)),
    )


@kernel
def _solve_ik(chain, position, rotation, seed, tol, max_iterations, q, error, jac, work, ik):  # noqa: C901 - a numba kernel: its loops run per edge or node, where a call out costs
    """:func:`dpct.model.ik.solve_ik` into q, error, jac; returns ``(converged, iterations)``.

    Each iteration evaluates one trial point, the Newton or damped step or, once converged,
    the polishing step, at a single call site.
    """
    n = len(seed)
    _copy(seed, q)
    _task_error(chain, q, position, rotation, error, jac, work)
    cost = _squared_norm(error)
    damping = 0.0
    step, trial, trial_error, trial_jac, normal, rhs, scratch = ik
    for iteration in range(max_iterations):
        residual = _max_abs(error)
        polish = residual <= tol
        if polish:
            # One more Newton step from a converged iterate lands at round-off.
            solved = _solve(jac, error, step, scratch)
            for i in range(n):
                trial[i] = q[i] - step[i]
        else:
            if damping == 0.0:
                for i in range(n):
                    rhs[i] = -error[i]
                solved = _solve(jac, rhs, step, scratch)
            else:
                for i in range(n):  # Jᵀ J + damping I and -Jᵀ e, small enough for loops
                    rhs[i] = 0.0
                    for j in range(n):
                        normal[i, j] = damping if i == j else 0.0
                    for k in range(n):
                        rhs[i] -= jac[k, i] * error[k]
                        for j in range(n):
                            normal[i, j] += jac[k, i] * jac[k, j]
                solved = _solve(normal, rhs, step, scratch)
            for i in range(n):
                trial[i] = q[i] + step[i]
        if not solved:
            for i in range(n):
                trial[i] = q[i]
        _task_error(chain, trial, position, rotation, trial_error, trial_jac, work)
        if polish:
            if solved and _max_abs(trial_error) <= residual:
                _copy(trial, q)
                _copy(trial_error, error)
                _copy2(trial_jac, jac)
            return True, iteration + 1
        if not solved:
            damping = max(damping, 1e-6)
            continue
        trial_cost = _squared_norm(trial_error)
        if trial_cost < cost:
            _copy(trial, q)
            _copy(trial_error, error)
            _copy2(trial_jac, jac)
            cost = trial_cost
            damping = 0.0 if damping < 1e-9 else damping * 0.1
        else:
            damping = max(damping * 10.0, 1e-6)
            if damping > 1e8:
                break
    return _max_abs(error) <= tol, max_iterations


def solve_ik(chain, position, rotation, seed, tol, max_iterations):
    """:func:`dpct.model.ik.solve_ik`: ``(q, error, jacobian, converged, iterations)``.

    The entry points make their arrays here, in Python, and pass them to the compiled
    kernels: a compiled kernel that allocates compiles numba's allocators for each shape, and
    each compiled entry point compiles its callees into itself again. Both cost seconds of a
    cold compile (docs/design.md §15) for a microsecond per call.
    """
    n = len(seed)
    q, error, jac = np.empty(n), np.empty(n), np.empty((n, n))
    converged, iterations = _solve_ik(
        chain,
        position,
        rotation,
        seed,
        tol,
        np.int64(max_iterations),
        q,
        error,
        jac,
        _work(n),
        _ik_work(n),
    )
    return q, error, jac, converged, iterations


def solve_ik_batch(chain, positions, rotation, seeds, tol, max_iterations):
    """:func:`dpct.model.ik.solve_ik_batch`: Newton from good seeds, point by point.

    Each point takes Newton steps until one from a converged iterate (the polish) or
    ``max_iterations + 1`` steps; a NaN error or a singular Jacobian stops that point.

    Returns:
        ``(q (K, n), jacobian (K, n, n), converged (K,))``.
    """
    size, n = seeds.shape
    batch = _batch(size, n)
    batch.q[...] = seeds
    _solve_ik_batch(
        chain, positions, rotation, tol, np.int64(max_iterations), batch, _work(n), _ik_work(n)
    )
    return batch.q, batch.jacobians, batch.converged


@kernel
def _solve_ik_batch(chain, positions, rotation, tol, max_iterations, batch, work, ik) -> None:
    """:func:`solve_ik_batch` from the seeds in ``batch.q``, into ``batch``."""
    q, jacobians, converged = batch.q, batch.jacobians, batch.converged
    for k in range(q.shape[0]):
        converged[k] = _newton(
            chain, positions[k], rotation, q[k], jacobians[k], tol, max_iterations, work, ik
        )


@kernel(inline="always")
def _newton(chain, target, rotation, qk, jk, tol, max_iterations, work, ik) -> bool:
    """Newton's steps from qk (in place) to the target, the Jacobian into jk: converged?

    Each point takes steps until one from a converged iterate (the polish) or
    ``max_iterations + 1`` steps; a NaN error or a singular Jacobian stops it.
    """
    error, rhs, step, scratch = ik.trial_error, ik.rhs, ik.step, ik.elimination
    n = len(qk)
    _task_error(chain, qk, target, rotation, error, jk, work)
    for _ in range(max_iterations + 1):
        residual = _max_abs(error)
        for i in range(n):
            rhs[i] = -error[i]
        if residual != residual or not _solve(jk, rhs, step, scratch):
            break
        for i in range(n):
            qk[i] += step[i]
        _task_error(chain, qk, target, rotation, error, jk, work)
        if residual <= tol:  # that step polished a converged point
            break
    return _max_abs(error) <= tol


# ------------------------------------------------------------------ continuation along a line


def continue_batch(chain, positions, rotation, q_from, seeds, max_joint_step):
    """Continue many solutions at once: Newton from predictor seeds, then the step criterion.

    Args:
        chain: :class:`Chain`.
        positions: target tip positions (K, 3) [m].
        rotation: the target orientation (3, 3), or None (:meth:`Chain.target_rotation`).
        q_from: the solutions continued from (K, n) [rad].
        seeds: the predictors (K, n) [rad].
        max_joint_step: largest predicted joint step accepted [rad].

    Returns:
        ``(q (K, n), jacobian (K, n, n), accepted (K,))``; see :func:`accepted`.
    """
    size, n = seeds.shape
    batch = _batch(size, n)
    _continue_batch(
        chain, positions, rotation, q_from, seeds, max_joint_step, batch, _work(n), _ik_work(n)
    )
    return batch.q, batch.jacobians, batch.accepted


@kernel(inline="always")
def _continue_batch(chain, positions, rotation, q_from, seeds, max_joint_step, batch, work, ik):
    """:func:`continue_batch` into ``batch``."""
    q = batch.q
    _copy2(seeds, q)
    # np.int64: a bare 8 would type as Literal[int](8) and compile _solve_ik_batch a second
    # time, next to the int64 signature that Python callers compile.
    _solve_ik_batch(chain, positions, rotation, 1e-12, np.int64(8), batch, work, ik)
    for k in range(q.shape[0]):
        predicted, correction = 0.0, 0.0
        for i in range(q.shape[1]):
            predicted = max(predicted, abs(seeds[k, i] - q_from[k, i]))
            correction = max(correction, abs(q[k, i] - seeds[k, i]))
        batch.accepted[k] = accepted(batch.converged[k], predicted, correction, max_joint_step)


def continue_targets(chain, positions, rotations, q_from, seeds, max_joint_step):
    """:func:`continue_batch` to targets each with its own orientation (a turning path).

    Args:
        chain: :class:`Chain`.
        positions: target tip positions (K, 3) [m].
        rotations: the target orientations (K, 3, 3) (a pose task's).
        q_from: the solutions continued from (K, n) [rad].
        seeds: the predictors (K, n) [rad].
        max_joint_step: largest predicted joint step accepted [rad].

    Returns:
        ``(q (K, n), jacobian (K, n, n), accepted (K,), converged (K,))``: accepted by the
        step criterion (:func:`accepted`), converged by Newton alone.
    """
    size, n = seeds.shape
    batch = _batch(size, n)
    _continue_targets(
        chain, positions, rotations, q_from, seeds, max_joint_step, batch, _work(n), _ik_work(n)
    )
    return batch.q, batch.jacobians, batch.accepted, batch.converged


@kernel
def _continue_targets(chain, positions, rotations, q_from, seeds, max_joint_step, batch, work, ik):
    """:func:`continue_targets` into ``batch``."""
    q = batch.q
    _copy2(seeds, q)
    for k in range(q.shape[0]):
        converged = _newton(
            chain, positions[k], rotations[k], q[k], batch.jacobians[k], 1e-12, 8, work, ik
        )
        predicted, correction = 0.0, 0.0
        for i in range(q.shape[1]):
            predicted = max(predicted, abs(seeds[k, i] - q_from[k, i]))
            correction = max(correction, abs(q[k, i] - seeds[k, i]))
        batch.converged[k] = converged
        batch.accepted[k] = accepted(converged, predicted, correction, max_joint_step)


def trace_targets(chain, r, points, rotations, twists, q, jacobians, max_joint_step) -> int:
    """Continue q[0] along precomputed targets, one step each, no halving, into q, jacobians.

    The compiled fast path of a curved path's continuation: each step predicts with the
    tangent J⁻¹ twist, solves the IK at the next target and keeps it by :func:`accepted`.

    Args:
        chain: :class:`Chain`.
        r: the path parameters (N,).
        points: the targets (N, 3) [m].
        rotations: their orientations (N, 3, 3), or None for a position task.
        twists: d(task)/dr at each r (N, m).
        q: (N, n), its first row the solution at r[0]; filled up to the return [rad].
        jacobians: (N, n, n), its first the Jacobian there.
        max_joint_step: largest predicted joint step accepted [rad].

    Returns:
        The first index not reached (N where all were): the caller halves that step.
    """
    n = q.shape[1]
    return _trace_targets(
        chain, r, points, rotations, twists, q, jacobians, max_joint_step, _work(n), _ik_work(n),
        _step_work(n),
    )  # fmt: skip


@kernel
def _trace_targets(
    chain, r, points, rotations, twists, q, jacobians, max_joint_step, work, ik, steps
):
    """:func:`trace_targets`: returns the first index not reached."""
    n = q.shape[1]
    tangent, seed, new_q, error, new_jac = (
        steps.tangent, steps.seed, steps.solution, steps.error, steps.jacobian
    )  # fmt: skip
    for i in range(1, len(r)):
        if not _solve(jacobians[i - 1], twists[i - 1], tangent, ik.elimination):
            return i
        predicted = 0.0
        for j in range(n):
            seed[j] = q[i - 1, j] + tangent[j] * (r[i] - r[i - 1])
            predicted = max(predicted, abs(seed[j] - q[i - 1, j]))
        if rotations is None:
            converged, _ = _solve_ik(
                chain, points[i], None, seed, 1e-12, np.int64(60), new_q, error, new_jac, work, ik
            )
        else:
            converged, _ = _solve_ik(
                chain, points[i], rotations[i], seed, 1e-12, np.int64(60), new_q, error, new_jac,
                work, ik,
            )  # fmt: skip
        correction = np.inf
        if converged:
            correction = 0.0
            for j in range(n):
                correction = max(correction, abs(new_q[j] - seed[j]))
        if not accepted(converged, predicted, correction, max_joint_step):
            return i
        _copy(new_q, q[i])
        _copy2(new_jac, jacobians[i])
    return len(r)


def _step_work(n: int) -> _StepWork:
    """Scratch arrays of one continuation step with n joints."""
    return _StepWork(
        np.empty(MAX_DEPTH + 2),
        np.empty(MAX_DEPTH + 2, dtype=np.int64),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty((n, n)),
        np.empty(3),
    )


def _batch(size: int, n: int) -> _Batch:
    """The arrays of K = size points' solutions with n joints."""
    return _Batch(
        np.empty((size, n)),
        np.empty((size, n, n)),
        np.zeros(size, dtype=np.bool_),
        np.zeros(size, dtype=np.bool_),
    )


@kernel(inline="always")
def _advance(chain, task, r_from, q, jac, r_to, out, work, ik, steps):
    """Continue the solution (q, jac) at r_from to r_to along ``task``, as ``_Tracer.step`` does.

    A step is accepted when IK converges from the tangent predictor, the predicted joint step
    is at most ``task.max_joint_step`` and Newton's correction at most a quarter of it; a
    failed step is halved, up to ``MAX_DEPTH`` times. On success q and jac hold the solution
    at r_to.

    ``out`` (4,) receives, for a failed step, its target r, the IK residual and Newton's
    correction; jac then holds the failed attempt's Jacobian.

    Returns:
        ``OK``, ``NOT_CONVERGED``, ``JUMPED`` or ``SINGULAR_START`` (no tangent at r_from).
    """
    n = len(q)
    targets, depths, tangent, seed, new_q, error, new_jac, point = steps
    start, delta, rotation, task_delta, max_joint_step = task
    scratch = ik.elimination
    targets[0], depths[0], top = r_to, 0, 1
    current = r_from
    while top > 0:
        target, depth = targets[top - 1], depths[top - 1]
        if not _solve(jac, task_delta, tangent, scratch):
            out[0] = current
            return SINGULAR_START
        predicted = 0.0
        for i in range(n):
            seed[i] = q[i] + tangent[i] * (target - current)
            predicted = max(predicted, abs(seed[i] - q[i]))
        for a in range(3):
            point[a] = start[a] + target * delta[a]
        converged, _ = _solve_ik(
            chain, point, rotation, seed, 1e-12, np.int64(60), new_q, error, new_jac, work, ik
        )  # np.int64: a bare 60 would compile _solve_ik again for Literal[int](60)
        correction = np.inf
        if converged:
            correction = 0.0
            for i in range(n):
                correction = max(correction, abs(new_q[i] - seed[i]))
        if accepted(converged, predicted, correction, max_joint_step):
            _copy(new_q, q)
            _copy2(new_jac, jac)
            current = target
            top -= 1
        elif depth >= MAX_DEPTH:
            _copy2(new_jac, jac)
            out[0], out[1], out[2] = target, _max_abs(error), correction
            return JUMPED if converged else NOT_CONVERGED
        else:
            depths[top - 1] = depth + 1
            targets[top], depths[top] = 0.5 * (current + target), depth + 1
            top += 1
    return OK


def trace(chain, task, r, q0):
    """Continue the solution q0 at r[0] along all of r, on the :class:`LineTask`.

    Returns:
        ``(status, index, q (N, n), jacobian (N, n, n), tips (N, 3) [m], failure (4,))``:
        on failure, index is the first r not reached and rows from it on are undefined,
        but for the failed attempt's Jacobian; see :func:`_advance`.
    """
    size, n = len(r), len(q0)
    q, jacobians, tips = np.empty((size, n)), np.empty((size, n, n)), np.empty((size, 3))
    out = np.zeros(4)
    q[0] = q0
    status, index = _trace(
        chain,
        task,
        r,
        q,
        jacobians,
        tips,
        out,
        np.empty(n),
        np.empty((n, n)),
        _work(n),
        _ik_work(n),
        _step_work(n),
    )
    return status, index, q, jacobians, tips, out


@kernel
def _trace(chain, task, r, q, jacobians, tips, out, current, current_jac, work, ik, steps):
    """:func:`trace` into q, jacobians and tips from q's first row: ``(status, index)``.

    ``current`` and ``current_jac`` follow the continuation. The task error is evaluated once
    more at each solution, for its tip (0.1–0.3 µs each), and at q[0] it gives the Jacobian
    that the continuation starts from, so that a plan needs no kernel of its own for either
    (docs/design.md §15).
    """
    start, delta, rotation = task.start, task.delta, task.rotation
    point, error, jacobian = steps.point, steps.error, steps.jacobian
    size = len(r)
    for i in range(size):
        if i > 0:
            status = _advance(
                chain, task, r[i - 1], current, current_jac, r[i], out, work, ik, steps
            )
            if status != OK:
                _copy2(current_jac, jacobians[i])
                return status, i
            _copy(current, q[i])
            _copy2(current_jac, jacobians[i])
        for a in range(3):
            point[a] = start[a] + r[i] * delta[a]
        _task_error(chain, q[i], point, rotation, error, jacobian, work)
        _copy(work.tip_position, tips[i])
        if i == 0:
            _copy(q[0], current)
            _copy2(jacobian, current_jac)
            _copy2(jacobian, jacobians[0])
    return OK, size


def stencil(chain, task, r, q, jac, h, weights, ddq_guess, estimate):
    """Five-point central f' and f'' at solutions, by one batched continuation to the stencil.

    Each stencil point r + k h (k = -2, -1, 1, 2) is continued from the solution at r with the
    predictor q + f' δ + f'' δ² / 2, f' = J⁻¹ ṗ exact and f'' from ``ddq_guess``.

    Args:
        chain: :class:`Chain`.
        task: the :class:`LineTask`.
        r: path parameters, increasing (K,).
        q: the solutions there (K, n) [rad].
        jac: their task Jacobians (K, n, n).
        h: the stencil's step in r.
        weights: the stencil's weights for f' and f'' at offsets (0, -2, -1, 1, 2), (2, 5).
        ddq_guess: an estimate of f'' (K, n) [rad], for the predictor.
        estimate: replace ddq_guess by the differences of the exact f' along r.

    Returns:
        ``(dq (K, n), ddq (K, n), accepted (K,))``; see :func:`accepted`.
    """
    size, n = q.shape
    guess = np.zeros((size, n)) if estimate else ddq_guess
    dq, ddq = np.empty((size, n)), np.empty((size, n))
    accepted = np.empty(size, dtype=np.bool_)
    _stencil(
        chain,
        task,
        r,
        q,
        jac,
        h,
        weights,
        guess,
        estimate,
        np.empty((size, n)),
        np.empty((4 * size, 3)),
        np.empty((4 * size, n)),
        np.empty((4 * size, n)),
        _batch(4 * size, n),
        dq,
        ddq,
        accepted,
        _work(n),
        _ik_work(n),
    )
    return dq, ddq, accepted


@kernel
def _stencil(  # noqa: C901 - a numba kernel: its loops run per edge or node, where a call out costs
    chain,
    task,
    r,
    q,
    jac,
    h,
    weights,
    guess,
    estimate,
    tangent,
    points,
    seeds,
    origins,
    batch,
    dq,
    ddq,
    accepted,
    work,
    ik,
) -> None:
    """:func:`stencil` into dq, ddq and accepted, through scratch arrays.

    The scratch: the tangents (K, n), the stencil's points (4K, 3), seeds and origins
    (4K, n), and their continuation ``batch``.
    """
    size, n = q.shape
    start, delta, rotation, task_delta, max_joint_step = task
    for k in range(size):
        _solve(jac[k], task_delta, tangent[k], ik.elimination)
    if estimate:
        for k in range(size):
            lo, hi = max(k - 1, 0), min(k + 1, size - 1)
            if hi > lo:
                for i in range(n):
                    guess[k, i] = (tangent[hi, i] - tangent[lo, i]) / (r[hi] - r[lo])
    offsets = (-2.0, -1.0, 1.0, 2.0)
    for j in range(4):
        step = offsets[j] * h
        for k in range(size):
            row = j * size + k
            for a in range(3):
                points[row, a] = start[a] + (r[k] + step) * delta[a]
            for i in range(n):
                origins[row, i] = q[k, i]
                seeds[row, i] = q[k, i] + tangent[k, i] * step + 0.5 * guess[k, i] * step * step
    _continue_batch(chain, points, rotation, origins, seeds, max_joint_step, batch, work, ik)
    values, ok = batch.q, batch.accepted
    for k in range(size):
        accepted[k] = ok[k] and ok[size + k] and ok[2 * size + k] and ok[3 * size + k]
        for i in range(n):
            first, second = weights[0, 0] * q[k, i], weights[1, 0] * q[k, i]
            for j in range(4):
                first += weights[0, j + 1] * values[j * size + k, i]
                second += weights[1, j + 1] * values[j * size + k, i]
            dq[k, i], ddq[k, i] = first / h, second / (h * h)
