"""The joint path q = f(r) along the tracking line, with f'(r) and f''(r) (eqs. 11–13).

IK is continued from the seed along r, so that one IK branch is followed. The derivatives are
finite differences of the IK solution.

Finite-difference step. The derivatives use the five-point central stencil in r with step
``h = fd_step / L`` (fd_step in metres along the line, L the line length), so that the step is
a fixed distance whatever the line's length. The stencil's truncation error is
``h^4 f^(5) / 30`` for f' and ``h^4 f^(6) / 90`` for f''; its round-off is about ``eps / h`` and
``5 eps / h^2``, with eps ≈ 1e-15 rad the IK's own error (each solve is polished by one Newton
step past its tolerance). Against the closed-form two-link IK on the paper's line, the worst
f'' error is 9e-8 at 5 mm (truncation, falling as h^4), 1.8e-10 at 1 mm, 6e-10 at 0.5 mm and
2e-8 at 0.1 mm (round-off, rising as 1/h^2): the default fd_step = 1 mm sits at the minimum,
where f' is good to 7e-11 and f'' to 2e-10 (``tests/test_joint_path.py`` asserts both). At an
end of the line whose extension leaves the workspace, a one-sided five-point stencil is used.

Between its samples the path is the quintic Hermite interpolant of f, f' and f'' (C², no IK at
run time). :meth:`JointPath.at` uses it where a check against exact IK at every interval's
middle, where its error peaks, finds it within ``INTERPOLATION_TOLERANCE``, and exact IK
elsewhere. On the paper's line at N1 = 50 it matches exact IK to 1e-13 rad in q, 1e-10 in f'
and 4e-8 in f'' (the finite-difference noise of f'' divided by the sample spacing).
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass
from typing import NoReturn

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from dpct.arrays import frozen
from dpct.errors import BranchJump, InvalidInput, JointLimitCrossed, SingularLine, Unreachable
from dpct.kernel_cache import kernel
from dpct.model import kinematics
from dpct.model.ik import IKResult, solve_ik, solve_ik_batch
from dpct.model.kinematics import MAX_DEPTH, writable
from dpct.model.line import Line
from dpct.model.robot import Robot

#: Condition number above which a continuation step that cannot be made is a singularity.
_FAILING_STEP_CONDITION = 100.0
#: An IK residual below which Newton that did not converge stalled at the point [m, rad].
_STALLED_RESIDUAL = 1e-6
_SINGULAR_FIX = "move the line away from the singular configuration (e.g. a stretched arm)"
_CENTRAL = (-2, -1, 1, 2)
_FORWARD = (1, 2, 3, 4)
_BACKWARD = (-1, -2, -3, -4)
#: Largest error of the interpolant at an interval's middle, against exact IK, for
#: :meth:`JointPath.at` to use it there [rad]. It keeps the tip within about 1e-9 m of the
#: line, a thousandth of what verification allows.
INTERPOLATION_TOLERANCE = 1e-9
#: Largest distance of the tip from the line along a coordinate the task does not control,
#: the line tolerance of verification [m].
_FREE_TOLERANCE = 1e-6
#: Monomial coefficients (rows: s^0..s^5) of the quintic Hermite basis on [0, 1], for the
#: values, first and second derivatives at s = 0, then at s = 1.
_HERMITE5 = np.array(
    [
        [1.0, 0.0, 0.0, -10.0, 15.0, -6.0],
        [0.0, 1.0, 0.0, -6.0, 8.0, -3.0],
        [0.0, 0.0, 0.5, -1.5, 1.5, -0.5],
        [0.0, 0.0, 0.0, 10.0, -15.0, 6.0],
        [0.0, 0.0, 0.0, -4.0, 7.0, -3.0],
        [0.0, 0.0, 0.0, 0.5, -1.0, 0.5],
    ]
)


@functools.cache
def fd_weights(offsets: tuple[int, ...], order: int) -> np.ndarray:
    """Finite-difference weights of a derivative on integer offsets (0 included first).

    Args:
        offsets: the stencil's offsets other than 0, in units of the step.
        order: the derivative's order.

    Returns:
        Weights (len(offsets) + 1,) for the values at ``(0, *offsets)``, for step 1.
    """
    points = np.array((0, *offsets), dtype=float)
    vandermonde = np.vander(points, increasing=True).T
    rhs = np.zeros(len(points))
    rhs[order] = float(np.prod(np.arange(1, order + 1)))
    weights = np.linalg.solve(vandermonde, rhs)
    weights.setflags(write=False)
    return weights


#: Weights of the central five-point stencil for f' and f'' (rows), at offsets (0, *_CENTRAL),
#: the order :func:`dpct.model.kinematics.stencil` takes them in.
_STENCIL_WEIGHTS = np.array([fd_weights(_CENTRAL, order) for order in (1, 2)])


def _row_max(x: np.ndarray) -> np.ndarray:
    """The largest entry of each row of x (K, n); 10x faster than x.max(axis=1) for small n."""
    return functools.reduce(np.maximum, x.T)


def _evaluate_quintics(samples, coefficients, r):
    """f, f' and f'' of the per-interval quintics (N - 1, 6, n) at r (K,); see interpolate.

    The intervals are found here, and the arrays made, so that the compiled kernel needs
    neither numba's searchsorted nor its allocators (seconds of a cold compile).
    """
    intervals = np.clip(np.searchsorted(samples, r, side="right") - 1, 0, len(samples) - 2)
    size, n = len(r), coefficients.shape[2]
    q, dq, ddq = np.empty((size, n)), np.empty((size, n)), np.empty((size, n))
    _quintics_into(samples, coefficients, r, intervals, q, dq, ddq)
    return q, dq, ddq


@kernel
def _quintics_into(samples, coefficients, r, intervals, q, dq, ddq) -> None:  # pragma: no cover
    """:func:`_evaluate_quintics` into q, dq and ddq."""
    for k in range(len(r)):
        i = intervals[k]
        width = samples[i + 1] - samples[i]
        s = (r[k] - samples[i]) / width
        for j in range(coefficients.shape[2]):
            c = coefficients[i, :, j]
            f, f1, f2 = c[5], 5.0 * c[5], 20.0 * c[5]
            for p in range(4, -1, -1):
                f = f * s + c[p]
                if p >= 1:
                    f1 = f1 * s + p * c[p]
                if p >= 2:
                    f2 = f2 * s + p * (p - 1) * c[p]
            q[k, j], dq[k, j], ddq[k, j] = f, f1 / width, f2 / (width * width)


@dataclass(frozen=True, eq=False)
class JointPath:
    """The joint path along a line, sampled at path parameters r.

    Attributes:
        robot: the arm.
        line: the tracking line.
        r: path parameters, increasing, shape (N,).
        q: joint positions f(r), shape (N, n) [rad].
        dq: f'(r) = dq/dr, shape (N, n) [rad].
        ddq: f''(r) = d^2q/dr^2, shape (N, n) [rad].
        condition: condition number of the task Jacobian at each r, shape (N,).
        fd_step: the finite-difference step along the line [m].
    """

    robot: Robot
    line: Line
    r: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    condition: np.ndarray
    fd_step: float

    def __post_init__(self) -> None:
        n, size = self.robot.n, len(self.r)
        for name, shape in (
            ("r", (size,)),
            ("q", (size, n)),
            ("dq", (size, n)),
            ("ddq", (size, n)),
            ("condition", (size,)),
        ):
            value = frozen(getattr(self, name))
            if value.shape != shape:
                raise ValueError(f"JointPath.{name} has shape {value.shape}, expected {shape}")
            object.__setattr__(self, name, value)

    def _interval(self, r: np.ndarray) -> np.ndarray:
        """Index i of the interval [r_i, r_i+1] of each r (the end ones beyond the ends)."""
        return np.clip(np.searchsorted(self.r, r, side="right") - 1, 0, len(self.r) - 2)

    @functools.cached_property
    def _quintics(self) -> np.ndarray:
        """One quintic per interval in s = (r - r_i) / width: coefficients (N - 1, 6, n)."""
        width = np.diff(self.r)[:, None]
        # built on q - q_i so that no coefficient carries the size of q itself
        ends = [
            np.zeros_like(self.q[:-1]),
            width * self.dq[:-1],
            width**2 * self.ddq[:-1],
            np.diff(self.q, axis=0),
            width * self.dq[1:],
            width**2 * self.ddq[1:],
        ]
        coefficients = np.einsum("bp,bin->ipn", _HERMITE5, np.stack(ends))
        coefficients[:, 0] += self.q[:-1]
        return np.ascontiguousarray(coefficients)

    def interpolate(self, r: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The quintic Hermite interpolant of the samples' f, f' and f'' (C², no IK).

        Args:
            r: path parameters, shape (K,); outside [r_0, r_N-1] the end quintics extend.

        Returns:
            ``(q, dq, ddq)``, each (K, n): f(r), f'(r), f''(r) [rad].
        """
        r = np.atleast_1d(np.asarray(r, dtype=float))
        return _evaluate_quintics(writable(self.r), self._quintics, writable(r))

    def third(self, r: ArrayLike) -> np.ndarray:
        """f‴(r) = d³q/dr³, the third derivative of the quintic interpolant.

        The interpolant matches f, f' and f'' at both ends of each interval, so its third
        derivative is good to about h³ f⁽⁶⁾ plus the finite-difference noise of f'' divided by
        the sample spacing h: on the paper's line at 100 intervals, within 5e-5 of its peak
        against the closed form (``tests/test_joint_path.py``). It is one-sided at the
        samples, where it may step.

        Args:
            r: path parameters, shape (K,); outside [r_0, r_N-1] the end quintics extend.

        Returns:
            f‴ at r, shape (K, n) [rad].
        """
        r = np.atleast_1d(np.asarray(r, dtype=float))
        i = self._interval(r)
        width = (self.r[i + 1] - self.r[i])[:, None]
        s = ((r - self.r[i]) / width[:, 0])[:, None]
        c = self._quintics[i]  # (K, 6, n)
        return (6.0 * c[:, 3] + s * (24.0 * c[:, 4] + s * 60.0 * c[:, 5])) / width**3

    @functools.cached_property
    def interpolation_error(self) -> np.ndarray:
        """Per interval, max |interpolant - exact IK| at its middle, shape (N - 1,) [rad].

        Infinite where IK from the interpolant does not converge.
        """
        middle = 0.5 * (self.r[1:] + self.r[:-1])
        guess = self.interpolate(middle)[0]
        exact, converged = _tracer(self.robot, self.line, self.fd_step).refine(middle, guess)
        return np.where(converged, _row_max(np.abs(exact - guess)), np.inf)

    def at(self, r: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """f, f' and f'' at arbitrary path parameters, fast where that is exact enough.

        The interpolant where :attr:`interpolation_error` is within
        ``INTERPOLATION_TOLERANCE``, exact IK (:meth:`evaluate`) in the other intervals.

        Args:
            r: path parameters in [r_0, r_N-1], shape (K,).

        Returns:
            ``(q, dq, ddq)``, each (K, n) [rad].
        """
        r = np.atleast_1d(np.asarray(r, dtype=float))
        q, dq, ddq = self.interpolate(r)
        coarse = self.interpolation_error[self._interval(r)] > INTERPOLATION_TOLERANCE
        if coarse.any():
            unique, inverse = np.unique(r[coarse], return_inverse=True)
            exact = self.evaluate(unique)
            q[coarse], dq[coarse], ddq[coarse] = (value[inverse] for value in exact)
        return q, dq, ddq

    def evaluate(self, r: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact IK and its derivatives at arbitrary path parameters.

        Each point is continued from the nearest sample of this path, so it stays on the
        path's IK branch.

        Args:
            r: path parameters, shape (K,).

        Returns:
            ``(q, dq, ddq)``, each (K, n): f(r), f'(r), f''(r) [rad].
        """
        r = np.atleast_1d(np.asarray(r, dtype=float))
        nearest = np.clip(np.searchsorted(self.r, r), 0, len(self.r) - 1)
        left = np.clip(nearest - 1, 0, len(self.r) - 1)
        closer = np.abs(self.r[left] - r) < np.abs(self.r[nearest] - r)
        nearest = np.where(closer, left, nearest)
        tracer = _tracer(self.robot, self.line, self.fd_step)
        q, jacobian, ok = tracer.batch(
            r, self.r[nearest], self.q[nearest], self.dq[nearest], self.ddq[nearest]
        )
        dq, ddq, ok_fd = tracer.batch_derivatives(r, q, jacobian, self.ddq[nearest])
        for k in np.flatnonzero(~(ok & ok_fd)):  # the careful way, point by point
            j = nearest[k]
            q[k], dq[k], ddq[k] = tracer.derivatives(r[k], tracer.step(self.r[j], self.q[j], r[k]))
        return q, dq, ddq


class _Tracer:
    """IK along a line: continuation with branch-jump checks and finite differences.

    The continuation runs compiled (:func:`dpct.model.kinematics.trace`); this class turns its
    failures into errors.
    """

    def __init__(
        self,
        robot: Robot,
        line: Line,
        fd_step: float,
        max_condition: float = 1e4,
        max_joint_step: float = 0.05,
    ) -> None:
        self.robot = robot
        self.line = line
        self.h = fd_step / line.length
        self.max_condition = max_condition
        twist = np.concatenate([line.delta, np.zeros(3)])  # dp/dr, no rotation along the line
        #: the line, as the compiled continuation takes it
        self.task = kinematics.LineTask(
            writable(line.start),
            writable(line.delta),
            robot.chain.target_rotation(line.rotation),
            writable(twist[list(robot.task_rows)]),
            max_joint_step,
        )

    def solve(self, r: float, seed: np.ndarray) -> IKResult:
        return solve_ik(self.robot, self.line.point(r), self.line.rotation, seed)

    def trace(self, r: np.ndarray, q0: np.ndarray):
        """Continue q0 at r[0] along r: :func:`dpct.model.kinematics.trace`'s result."""
        return kinematics.trace(self.robot.chain, self.task, writable(r), q0)

    def refine(self, r: np.ndarray, seeds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Newton from good seeds at many r: ``(q (K, n), converged (K,))``."""
        q, _, converged = solve_ik_batch(self.robot, self.line.point(r), self.line.rotation, seeds)
        return q, converged

    def batch(
        self, r, r_from, q_from, dq_from, ddq_from=0.0
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Continue many solutions at once from nearby ones, with :meth:`step`'s criterion.

        The seeds are the Taylor predictor q + f' δ + f'' δ² / 2: with an estimate of f''
        Newton starts about δ³ f''' from the solution, one iteration less than from the
        tangent alone.

        Returns:
            ``(q (K, n), jacobian (K, n, n), accepted (K,))``; the points not accepted need
            :meth:`step`.
        """
        delta = (r - r_from)[:, None]
        seeds = q_from + dq_from * delta + 0.5 * ddq_from * delta**2
        task = self.task
        return kinematics.continue_batch(
            self.robot.chain,
            self.line.point(r),
            task.rotation,
            writable(q_from),
            seeds,
            task.max_joint_step,
        )

    def batch_derivatives(
        self, r, q, jacobian, ddq_guess=None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Central five-point f' and f'' at many solutions at once.

        Args:
            r: increasing path parameters (K,).
            q: the solutions there (K, n) [rad].
            jacobian: their task Jacobians (K, n, n).
            ddq_guess: an estimate of f'' there, for the stencil's seeds (K, n) [rad];
                by default the central differences of the exact tangents J⁻¹ ṗ along r.

        Returns:
            ``(dq, ddq, accepted)``; the points not accepted need :meth:`derivatives`.
        """
        estimate = ddq_guess is None
        guess = np.empty_like(q) if estimate else writable(ddq_guess)
        return kinematics.stencil(
            self.robot.chain,
            self.task,
            writable(r),
            writable(q),
            writable(jacobian),
            self.h,
            _STENCIL_WEIGHTS,
            guess,
            estimate,
        )

    def step(self, r_from: float, q: np.ndarray, r: float) -> np.ndarray:
        """Continue the solution q at r_from to r, halving the step as needed.

        A step is accepted when IK converges from the tangent predictor, the predicted joint
        step is at most ``max_joint_step``, and Newton's correction is at most a quarter of
        it: a correction of the order of the step itself means another branch was reached.

        Returns:
            The solution at r (n,) [rad].

        Raises:
            Unreachable, SingularLine, BranchJump: see :meth:`fail`.
        """
        status, _, q, jacobian, _, failure = kinematics.trace(
            self.robot.chain, self.task, np.array([r_from, r]), q
        )
        if status != kinematics.OK:
            self.fail(status, failure, jacobian[1])
        return q[1]

    def fail(self, status: int, failure: np.ndarray, jacobian: np.ndarray) -> NoReturn:
        """Raise the error of a failed continuation step.

        Args:
            status: the kernel's status code, not ``OK``.
            failure: the failed step's target r, its IK residual and Newton's correction.
            jacobian: the failed attempt's task Jacobian.
        """
        r, residual, correction = float(failure[0]), failure[1], failure[2]
        point = self.line.point(r)
        # A step that keeps failing where the Jacobian is ill-conditioned is the edge of
        # the workspace or a singularity, not a jump to another branch; Newton stalling
        # there within a hair of the point (a residual of 1e-8, not centimetres) is that
        # too, not a point out of reach (as dpct plan says of the same line).
        condition = float(np.linalg.cond(jacobian))
        singular = condition > min(self.max_condition, _FAILING_STEP_CONDITION)
        stalled = singular and residual < _STALLED_RESIDUAL
        if status == kinematics.NOT_CONVERGED and not stalled:
            raise Unreachable(
                r,
                point,
                f"IK does not converge (residual {residual:.2e}): the point is "
                "out of the arm's reach",
                "move or shorten the line so that the arm can reach all of it",
            )
        if status in (kinematics.SINGULAR_START, kinematics.NOT_CONVERGED) or singular:
            raise SingularLine(r, point, condition, _SINGULAR_FIX)
        raise BranchJump(
            r,
            point,
            f"IK continuation jumps by {correction:.3g} rad between neighbouring points",
            "the line passes through a singularity; move the line or seed another branch",
        )

    def derivatives(self, r: float, q: np.ndarray) -> tuple[np.ndarray, ...]:
        """f, f' and f'' at r by five-point finite differences around a solution q."""
        for offsets in (_CENTRAL, _FORWARD, _BACKWARD):
            solutions = {0: q}
            try:
                # Continue outwards from the centre, one step h at a time.
                for k in sorted(offsets, key=abs):
                    inner = k - int(np.sign(k))
                    solutions[k] = self.step(r + inner * self.h, solutions[inner], r + k * self.h)
            except (Unreachable, BranchJump, SingularLine):
                continue
            values = np.array([q] + [solutions[k] for k in offsets])
            dq = fd_weights(offsets, 1) @ values / self.h
            ddq = fd_weights(offsets, 2) @ values / self.h**2
            return q, dq, ddq
        raise Unreachable(
            r,
            self.line.point(r),
            "IK fails within a finite-difference step of this point",
            "move the line away from the workspace boundary",
        )


class _PathTracer(_Tracer):
    """IK along a curved hand path (:class:`dpct.model.hand_path.HandPath`), as along a line.

    The line's compiled continuation and stencil target the points start + r·delta at one
    orientation. Along a curve each target has its own point and, where the path turns,
    its own orientation: the same steps run over targets computed here. The tangent
    predictor is J⁻¹ d(task)/dr, with d(task)/dr the task rows of [dp/dr, ω_r]; the steps
    run compiled (:func:`kinematics.trace_targets`), and only a step that must be halved
    runs in Python (:meth:`_advance`), with the kernels' acceptance
    (:func:`kinematics.accepted`); the stencil is the same five-point one
    (:meth:`batch_derivatives`).
    """

    def __init__(
        self,
        robot: Robot,
        path,
        fd_step: float,
        max_condition: float = 1e4,
        max_joint_step: float = 0.05,
    ) -> None:
        self.robot, self.line = robot, path
        self.h = fd_step / path.length
        self.max_condition, self.max_joint_step = max_condition, max_joint_step
        self._halved: dict = {}  # the targets of halved steps, by r

    def _rotations(self, r: np.ndarray) -> list:
        """The target orientations at r (K,) as the kernels take them (None: position task).

        One for all where the path does not turn.
        """
        chain = self.robot.chain
        if not self.line.turns:
            return [chain.target_rotation(self.line.rotation_at(float(r[0])))] * len(r)
        return [chain.target_rotation(rotation) for rotation in self.line.rotation_at(r)]

    def _twists(self, r: np.ndarray) -> np.ndarray:
        """d(task)/dr at r (K,): the task rows of [dp/dr, ω_r], (K, m) [m, rad]."""
        twist = np.concatenate([self.line.tangent(r), self.line.angular(r)], axis=-1)
        return twist[:, list(self.robot.task_rows)]

    def _target(self, x: float):
        """``(point, orientation, twist)`` at r = x, for a halved step (:meth:`_advance`)."""
        if x not in self._halved:
            at = np.array([x])
            self._halved[x] = (self.line.point(at)[0], self._rotations(at)[0], self._twists(at)[0])
        return self._halved[x]

    def solve(self, r: float, seed: np.ndarray) -> IKResult:
        return solve_ik(self.robot, self.line.point(r), self.line.rotation_at(r), seed)

    def _oriented(self) -> bool:
        """Whether each target has an orientation of its own: a turning path, a pose task."""
        return self.line.turns and self.robot.task_rows[-1] >= 3

    def refine(self, r: np.ndarray, seeds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        chain, points, seeds = self.robot.chain, writable(self.line.point(r)), writable(seeds)
        if self._oriented():
            rotations = writable(self.line.rotation_at(r))
            q, _, _, converged = kinematics.continue_targets(
                chain, points, rotations, seeds, seeds, self.max_joint_step
            )
            return q, converged
        rotation = self._rotations(r[:1])[0]
        q, _, converged = kinematics.solve_ik_batch(chain, points, rotation, seeds, 1e-12, 8)
        return q, converged

    def _continued(self, r: np.ndarray, q_from: np.ndarray, seeds: np.ndarray):
        """:func:`dpct.model.kinematics.continue_batch` to the path's points at r."""
        chain, points = self.robot.chain, writable(self.line.point(r))
        q_from, seeds = writable(q_from), writable(seeds)
        if self._oriented():
            rotations = writable(self.line.rotation_at(r))
            return kinematics.continue_targets(
                chain, points, rotations, q_from, seeds, self.max_joint_step
            )[:3]
        rotation = self._rotations(r[:1])[0]
        return kinematics.continue_batch(
            chain, points, rotation, q_from, seeds, self.max_joint_step
        )

    def batch(self, r, r_from, q_from, dq_from, ddq_from=0.0):
        delta = (r - r_from)[:, None]
        return self._continued(r, q_from, q_from + dq_from * delta + 0.5 * ddq_from * delta**2)

    def batch_derivatives(self, r, q, jacobian, ddq_guess=None):
        size, n = q.shape
        tangent = np.linalg.solve(jacobian, self._twists(r)[..., None])[..., 0]
        if ddq_guess is None:  # the central differences of the tangents, as the kernel's
            lo, hi = np.maximum(np.arange(size) - 1, 0), np.minimum(np.arange(size) + 1, size - 1)
            with np.errstate(invalid="ignore", divide="ignore"):
                guess = (tangent[hi] - tangent[lo]) / (r[hi] - r[lo])[:, None]
            guess = np.nan_to_num(guess)
        else:
            guess = ddq_guess
        steps = np.repeat(np.array(_CENTRAL, dtype=float) * self.h, size)[:, None]
        origins, ahead = np.tile(q, (4, 1)), np.tile(tangent, (4, 1))
        seeds = origins + ahead * steps + 0.5 * np.tile(guess, (4, 1)) * steps**2
        targets = np.tile(r, 4) + steps[:, 0]
        values, _, ok = self._continued(targets, origins, seeds)
        values, ok = values.reshape(4, size, n), ok.reshape(4, size)
        stencil = np.concatenate([q[None], values])
        dq = np.einsum("j,jkn->kn", _STENCIL_WEIGHTS[0], stencil) / self.h
        ddq = np.einsum("j,jkn->kn", _STENCIL_WEIGHTS[1], stencil) / self.h**2
        return dq, ddq, ok.all(axis=0)

    def step(self, r_from: float, q: np.ndarray, r: float) -> np.ndarray:
        status, _, solutions, jacobian, _, failure = self.trace(np.array([r_from, r]), q)
        if status != kinematics.OK:
            self.fail(status, failure, jacobian[1])
        return solutions[1]

    def trace(self, r: np.ndarray, q0: np.ndarray):
        """As :func:`dpct.model.kinematics.trace`, along the path.

        The steps run compiled over the targets at r (:func:`kinematics.trace_targets`);
        a step that needs halving runs here (:meth:`_advance`), and the kernel goes on.
        """
        size, n = len(r), len(q0)
        q, jacobians = np.empty((size, n)), np.empty((size, n, n))
        failure = np.zeros(4)
        chain, r = self.robot.chain, writable(r)
        points, twists = writable(self.line.point(r)), writable(self._twists(r))
        rotations = writable(self.line.rotation_at(r)) if self._oriented() else None
        first = self._rotations(r[:1])[0]
        q[0] = q0
        jacobians[0] = kinematics.task_errors(chain, q[:1], points[:1], first)[1][0]
        i = 1
        while i < size:
            turns = None if rotations is None else rotations[i - 1 :]
            stop = i - 1 + kinematics.trace_targets(
                chain, r[i - 1 :], points[i - 1 :], turns, twists[i - 1 :], q[i - 1 :],
                jacobians[i - 1 :], self.max_joint_step,
            )  # fmt: skip
            if stop >= size:
                break
            status, q[stop], jacobians[stop] = self._advance(
                r[stop - 1], q[stop - 1], jacobians[stop - 1], r[stop], failure
            )
            if status != kinematics.OK:
                return status, stop, q, jacobians, np.empty((size, 3)), failure
            i = stop + 1
        tips = kinematics.task_errors(chain, q, points, first)[2]  # tips need no orientation
        return kinematics.OK, size, q, jacobians, tips, failure

    def _advance(self, r_from, q, jac, r_to, failure):
        """One continuation step, halved up to ``MAX_DEPTH`` times: ``(status, q, jac)``.

        As :func:`dpct.model.kinematics._advance`: ``failure`` receives a failed step's
        target r, IK residual and Newton's correction, and jac is then the failed attempt's.
        """
        chain, at = self.robot.chain, self._target
        targets, depths, current = [r_to], [0], r_from
        while targets:
            target, depth = targets[-1], depths[-1]
            tangent = _solved(jac, at(current)[2])
            if tangent is None:
                failure[0] = current
                return kinematics.SINGULAR_START, q, jac
            seed = q + tangent * (target - current)
            predicted = float(np.max(np.abs(seed - q)))
            point, rotation, _ = at(target)
            new_q, error, new_jac, converged, _ = kinematics.solve_ik(
                chain, writable(point), rotation, seed, 1e-12, 60
            )
            correction = float(np.max(np.abs(new_q - seed))) if converged else np.inf
            if kinematics.accepted(converged, predicted, correction, self.max_joint_step):
                q, jac, current = new_q, new_jac, target
                targets.pop()
                depths.pop()
            elif depth >= MAX_DEPTH:
                failure[:3] = target, float(np.max(np.abs(error))), correction
                return (kinematics.JUMPED if converged else kinematics.NOT_CONVERGED), q, new_jac
            else:
                depths[-1] = depth + 1
                targets.append(0.5 * (current + target))
                depths.append(depth + 1)
        return kinematics.OK, q, jac


def _solved(matrix: np.ndarray, rhs: np.ndarray) -> np.ndarray | None:
    """matrix⁻¹ rhs, or None where the matrix is singular."""
    try:
        x = np.linalg.solve(matrix, rhs)
    except np.linalg.LinAlgError:
        return None
    return x if np.all(np.isfinite(x)) else None


def _tracer(robot: Robot, path, fd_step: float, max_condition: float = 1e4) -> _Tracer:
    """The IK tracer of a hand path: compiled along a :class:`Line`, else :class:`_PathTracer`."""
    kind = _Tracer if isinstance(path, Line) else _PathTracer
    return kind(robot, path, fd_step, max_condition)


def _wrap_into_limits(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Shift each revolute joint by whole turns so that it lies within its position limits.

    A revolute joint at q and at q ± 2π puts the arm in the same pose; IK from a seed may land
    on a turn outside the limits, where another lies inside.
    """
    q = np.array(q, dtype=float)
    lo, hi = robot.limits.bounds("position")
    for i, joint in enumerate(list(robot.model.joints)[1:]):
        if joint.shortname().startswith("JointModelR") and not lo[i] <= q[i] <= hi[i]:
            middle = 0.5 * (lo[i] + hi[i]) if np.isfinite(lo[i] + hi[i]) else 0.0
            shifted = q[i] + 2.0 * np.pi * np.round((middle - q[i]) / (2.0 * np.pi))
            if lo[i] <= shifted <= hi[i]:
                q[i] = shifted
    return q


def build_joint_path(
    robot: Robot,
    line: Line,
    r: np.ndarray,
    q0: np.ndarray | None = None,
    *,
    fd_step: float = 1e-3,
    max_condition: float = 1e4,
) -> JointPath:
    """Solve the IK along a line and differentiate it.

    Args:
        robot: the arm.
        line: the tracking line and fixed orientation.
        r: increasing path parameters in [0, 1], shape (N,).
        q0: seed at r = 0 that selects the IK branch (n,) [rad]; defaults to the middle of
            the position limits (or zero where unlimited).
        fd_step: finite-difference step along the line [m] (see the module docstring).
        max_condition: largest condition number of the task Jacobian accepted.

    Returns:
        The joint path at r.

    Raises:
        Unreachable: IK fails at some r.
        SingularLine: the task Jacobian is near-singular at some r.
        BranchJump: continuation cannot follow one branch.
        JointLimitCrossed: the path leaves a joint's position limits.
    """
    r = np.asarray(r, dtype=float)
    if r.ndim != 1 or len(r) < 2 or np.any(np.diff(r) <= 0):
        raise ValueError("r must be an increasing (N,) array with N >= 2")
    seed = "q0"
    if q0 is None:
        lo, hi = robot.limits.bounds("position")
        q0 = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)
        seed = "the default seed (robot.q0 not given: the middle of the position limits)"
    _check_rank(robot, np.asarray(q0, dtype=float), seed)
    tracer = _tracer(robot, line, fd_step, max_condition)
    first = tracer.solve(r[0], np.asarray(q0, dtype=float))
    if not first.converged:
        raise _not_converged(robot, line, first)
    q_first = _wrap_into_limits(robot, first.q)
    status, reached, q, jacobian, tips, failure = tracer.trace(r, q_first)
    lo, hi = robot.limits.bounds("position")
    outside = np.argwhere((q[:reached] < lo - 1e-12) | (q[:reached] > hi + 1e-12))
    if outside.size:
        i, j = (int(k) for k in outside[0])
        _conditions(jacobian[: i + 1], r, line, max_condition)  # a singular point first
        raise JointLimitCrossed(r[i], line.point(r[i]), robot.joint_names[j], q[i, j], lo[j], hi[j])
    if status != kinematics.OK:
        _conditions(jacobian[:reached], r, line, max_condition)
        tracer.fail(status, failure, jacobian[reached])
    condition = _conditions(jacobian, r, line, max_condition)
    dq, ddq, accepted = tracer.batch_derivatives(r, q, jacobian)
    for row in np.flatnonzero(~accepted):  # e.g. an end whose stencil leaves the workspace
        _, dq[row], ddq[row] = tracer.derivatives(r[row], q[row])
    _check_free_coordinates(robot, line, r, tips)
    return JointPath(robot, line, r, q, dq, ddq, condition, fd_step)


def _not_converged(robot: Robot, line: Line, result: IKResult) -> Unreachable:
    """Why the IK at the line's start failed: out of reach, or only not from this seed.

    The tip stays within the sum of the distances between consecutive joint origins, and
    from the last one to the tip, of the first joint's origin (they do not change with q).
    A start beyond that sphere is out of reach by the difference; within it, IK did not
    converge from this seed.
    """
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    points = [data.oMi[j].translation for j in range(1, model.njoints)]
    points.append(data.oMf[robot.tip_id].translation)
    radius = sum(float(np.linalg.norm(b - a)) for a, b in itertools.pairwise(points))
    distance = float(np.linalg.norm(line.point(0.0) - points[0]))
    if distance > radius * (1.0 + 1e-9):
        return Unreachable(
            0.0,
            line.point(0.0),
            f"the line's start is out of reach: {(distance - radius) * 1e3:.4g} mm beyond the "
            f"{radius:.4g} m the arm can reach from its first joint",
            "move the line toward the arm",
        )
    return Unreachable(
        0.0,
        line.point(0.0),
        f"IK from the seed q0 did not converge at the line's start (left {result.residual:.2e} "
        "from it)",
        "give a seed q0 nearer the start's posture (another IK branch may reach it)",
    )


#: The task coordinates by row of the tip Jacobian.
_COORDINATES = ("x", "y", "z", "rx", "ry", "rz")


def _check_rank(robot: Robot, q0: np.ndarray, seed: str = "q0") -> None:
    """Before any IK: every joint moves a controlled coordinate, and each is moved by one.

    A zero column of the task Jacobian at q0 is a joint that cannot move the tip there (e.g.
    a tip on the joint's own axis); a zero row, a controlled coordinate that no joint moves.
    ``seed`` says in the message what q0 is.

    Raises:
        InvalidInput: either, naming the joint or the coordinate.
    """
    jacobian = robot.tip_jacobian(q0)[robot.task_index]
    tiny = 1e-9 * max(float(np.abs(jacobian).max()), 1e-12)
    for j in range(robot.n):
        if np.abs(jacobian[:, j]).max() <= tiny:
            raise InvalidInput(
                f"joint {robot.joint_names[j]!r} cannot move the tip {robot.tip!r} in any "
                f"controlled coordinate of the task {robot.task!r} at {seed}",
                robot.source,
                "move the tip off the joint's axis with [robot] tcp, choose another tip or "
                "task, or lock the joint",
            )
    for i, row in enumerate(robot.task_rows):
        if np.abs(jacobian[i]).max() <= tiny:
            raise InvalidInput(
                f"no joint moves the tip {robot.tip!r} along {_COORDINATES[row]} at {seed}",
                robot.source,
                "drop that coordinate from the task, or choose another tip or seed q0",
            )


def _conditions(jacobian: np.ndarray, r: np.ndarray, line: Line, max_condition: float):
    """Condition numbers of the task Jacobians (K, n, n) of the first K solutions.

    Raises:
        SingularLine: at the first solution whose condition number exceeds max_condition.
    """
    if not len(jacobian):
        return np.empty(0)
    # the 2-norm condition number from the eigenvalues of JᵀJ: half the cost of the SVD,
    # and exact enough (relative error ~ eps cond²) below max_condition
    eigenvalues = np.linalg.eigvalsh(np.einsum("kji,kjl->kil", jacobian, jacobian))
    with np.errstate(divide="ignore", invalid="ignore"):
        condition = np.sqrt(eigenvalues[:, -1] / eigenvalues[:, 0])
    condition[~(eigenvalues[:, 0] > 0.0)] = np.inf  # singular
    singular = np.flatnonzero(~(condition <= max_condition))
    if singular.size:
        i = int(singular[0])
        raise SingularLine(r[i], line.point(r[i]), condition[i], _SINGULAR_FIX)
    return condition


def _check_free_coordinates(robot: Robot, line: Line, r: np.ndarray, tips: np.ndarray) -> None:
    """The tip must be on the line also in the coordinates the task does not control.

    IK holds only the task's coordinates, so a planar arm's line drawn at another height, or
    a tip that drifts off the line in a free coordinate, would leave the hand away from the
    part with every controlled coordinate on target.

    Args:
        robot: the arm.
        line: the line.
        r: path parameters (N,).
        tips: the tip positions of the IK solutions there (N, 3) [m].
    """
    free = [i for i in range(3) if i not in robot.task_rows]
    if not free:
        return
    points = line.point(r)
    gaps = np.abs(tips[:, free] - points[:, free])
    off = np.flatnonzero(~(_row_max(gaps) <= _FREE_TOLERANCE))
    if off.size:
        i = int(off[0])
        tip, point = tips[i], points[i]
        axis = free[int(np.argmax(gaps[i]))]
        name = "xyz"[axis]
        raise Unreachable(
            r[i],
            point,
            f"the tip is at {name} = {tip[axis]:.12g} m there, not on the line at "
            f"{name} = {point[axis]:.12g} m, and task {robot.task!r} does not control {name}",
            f"put the line where the arm's tip is in {name}, or use a task that controls it",
        )
