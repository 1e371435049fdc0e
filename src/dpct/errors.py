"""The one exception hierarchy of dpct.

Every error that dpct raises on purpose is a :class:`DpctError`. Its message reads
``<what> (<where>); <how to fix>``, the form the command line prints after ``dpct: error:``.
Each subclass carries the data it talks about as attributes, and an ``exit_code`` that the
command line returns (docs/design.md §6): 2 for invalid input, 3 for an infeasible problem,
4 for a Dask cluster lost in the middle of a sweep.
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class Blocking:
    """What blocks a plan: a kind of limit, and the joint where one was found.

    Its text, ``"joint2 velocity"`` or ``"jerk"``, is what the messages and a sweep's table
    show (entries joined by ``"; "``); :meth:`parse` reads it back.

    Attributes:
        kind: a limit kind (``"torque"``, ``"velocity"``, ``"acceleration"``, ``"jerk"``,
            ``"torque_rate"``, ``"position"``), or what else ends the plan: ``"window"``
            (the part's time on the line), ``"reach"``, ``"singular"`` or ``"ik"``.
        joint: the joint's name; None for the kind on several joints, or on none in
            particular.
    """

    kind: str
    joint: str | None = None

    def __str__(self) -> str:
        return self.kind if self.joint is None else f"{self.joint} {self.kind}"

    @classmethod
    def parse(cls, text: str) -> Blocking:
        """The entry of its text: the kind is the last word, the joint the words before."""
        *joint, kind = text.split()
        return cls(kind, " ".join(joint) or None)


class DpctError(Exception):
    """Base of every dpct error.

    Attributes:
        what: what went wrong.
        where: where it went wrong (a key, a file, a point on the line).
        fix: how to fix it.
        exit_code: the command-line exit code for this error.
    """

    exit_code = 1

    def __init__(self, what: str, where: str, fix: str) -> None:
        self.what = what
        self.where = where
        self.fix = fix
        super().__init__(f"{what} ({where}); {fix}")


class InvalidInput(DpctError):
    """The input is wrong: a scenario, a URDF, a frame or a task (exit code 2)."""

    exit_code = 2


class InvalidScenario(InvalidInput):
    """A scenario value is missing, unknown, malformed or out of range.

    Attributes:
        key: the dotted scenario key, e.g. ``"limits.torque"``.
    """

    def __init__(self, key: str, what: str, fix: str, source: str | None = None) -> None:
        self.key = key
        where = f"{key} in {source}" if source else key
        super().__init__(what, where, fix)


class InvalidArgument(InvalidInput):
    """An argument of a dpct function is out of range.

    The message names the arguments only in ``where``, ``function(name=...)``, so that the
    command line can name its own flags there instead (docs/design.md §6).

    Attributes:
        function: the function, e.g. ``"track"``.
        arguments: the arguments at fault, e.g. ``("encoder_rate",)``.
    """

    def __init__(self, function: str, arguments: tuple[str, ...], what: str, fix: str) -> None:
        self.function, self.arguments = function, arguments
        named = ", ".join(f"{name}=..." for name in arguments)
        super().__init__(what, f"{function}({named})", fix)


class RobotLoadError(InvalidInput):
    """A URDF file is missing or cannot be parsed.

    Attributes:
        path: the file that failed.
    """

    def __init__(self, path: str, what: str, fix: str) -> None:
        self.path = path
        super().__init__(what, path, fix)


class FrameNotFound(InvalidInput):
    """The tip frame does not exist in the robot model.

    Attributes:
        frame: the requested frame.
        available: the frames that exist.
    """

    def __init__(self, frame: str, available: list[str], source: str) -> None:
        self.frame = frame
        self.available = list(available)
        super().__init__(
            f"frame {frame!r} is not in the robot",
            source,
            f"use one of: {', '.join(self.available)}",
        )


class UnsupportedRobot(InvalidInput):
    """The robot has a joint dpct cannot plan for (a floating base or a multi-DoF joint)."""


class TaskMismatch(InvalidInput):
    """The number of controlled task coordinates differs from the number of joints.

    Attributes:
        task: the task string.
        task_size: the number of controlled coordinates.
        n_joints: the number of joints.
        candidates: joints to propose locking when the arm has more joints than the task,
            a gripper's first; measured along the scenario's line where it is known.
    """

    def __init__(
        self, task: str, task_size: int, n_joints: int, source: str, candidates=(), measured=""
    ) -> None:
        self.task = task
        self.task_size = task_size
        self.n_joints = n_joints
        self.candidates = list(candidates)
        extra = n_joints - task_size
        if extra > 0:
            example = ", ".join(f"{name} = 0.0" for name in self.candidates)
            python = ", ".join(f"{name!r}: 0.0" for name in self.candidates)
            fix = (
                f"dpct plans for nonredundant arms: lock {extra} joint"
                f"{'s' if extra > 1 else ''} with [robot] lock = {{ {example} }} in a "
                f"scenario file, or lock={{{python}}} in Python (values in rad or m)"
                + (f" ({measured})" if measured else "")
                + (f", or choose a task with {n_joints} coordinates" if n_joints <= 6 else "")
            )
        else:
            fix = (
                f"dpct plans for nonredundant arms: choose a task with {n_joints} coordinates "
                "(e.g. 'pose' for 6 joints, 'xyz' for 3, 'xy' for 2)"
            )
        super().__init__(
            f"task {task!r} controls {task_size} coordinates but the arm has {n_joints} joints",
            source,
            fix,
        )


class Infeasible(DpctError):
    """No plan can meet the problem's limits (exit code 3).

    Attributes:
        blocking: the limits found to block the plan, e.g. ``(Blocking("velocity",
            "joint2"),)``; several kinds where the check could not tell which of them (a
            sample over a "jerk or torque rate" limit lists both).
        details: objects that describe them, e.g. :class:`dpct.planning.analysis.SpeedLimit`.
        attempts: what :func:`dpct.plan` or :func:`dpct.replan` tried before it gave up
            (:class:`dpct.Attempt`); empty where raised elsewhere.
    """

    exit_code = 3

    def __init__(self, what: str, where: str, fix: str, blocking=(), details=()) -> None:
        self.attempts: tuple = ()
        self.blocking: tuple[Blocking, ...] = tuple(blocking)
        if not all(isinstance(b, Blocking) for b in self.blocking):
            raise TypeError(f"Infeasible.blocking takes Blocking entries, got {blocking!r}")
        self.details = tuple(details)
        super().__init__(what, where, fix)


class IKFailed(Infeasible):
    """Inverse kinematics failed at a point on the tracking line.

    Attributes:
        r: the path parameter in [0, 1] where it failed.
        point: the hand position there, in the world frame [m].
    """

    def __init__(self, r: float, point, what: str, fix: str) -> None:
        self.r = float(r)
        self.point = tuple(float(v) for v in point)
        where = f"r = {self.r:.4f}, hand at ({', '.join(f'{v:.4f}' for v in self.point)}) m"
        super().__init__(what, where, fix)


class Unreachable(IKFailed):
    """The line leaves the arm's workspace."""


class SingularLine(IKFailed):
    """The task Jacobian is near-singular on the line.

    Attributes:
        condition: the condition number of the task Jacobian.
    """

    def __init__(self, r: float, point, condition: float, fix: str) -> None:
        self.condition = float(condition)
        super().__init__(
            r, point, f"the task Jacobian is near-singular (condition number {condition:.3g})", fix
        )


class BranchJump(IKFailed):
    """Continuation along the line jumped to another IK branch."""


class JointLimitCrossed(IKFailed):
    """The line drives a joint past its position limit.

    Attributes:
        joint: the joint's name.
    """

    def __init__(self, r: float, point, joint: str, value: float, lo: float, hi: float) -> None:
        self.joint = joint
        super().__init__(
            r,
            point,
            f"{joint} reaches {value:.4f}, outside its position limits [{lo:.4f}, {hi:.4f}]",
            "shorten or move the line, or seed another IK branch with robot.q0",
        )


class WindowTooShort(Infeasible):
    """The part leaves the line before the hand can catch it.

    Attributes:
        window: the available window tf - t0 [s].
        needed: the shortest window that would fit [s]: a bound, or with ``grids`` the
            fastest catch the planner found on them, which a finer grid may shorten.
        grids: the grids the planner tried, or None for a bound that holds on any grid.
    """

    def __init__(
        self, window: float, needed: float, where: str, blocking=(), grids: str | None = None
    ) -> None:
        self.window = float(window)
        self.needed = float(needed)
        self.grids = grids
        if grids is None:
            what = f"catching the part needs at least {needed:.3f} s"
            fix = "lengthen the line, slow the belt, or start the part further upstream"
        else:
            what = f"the fastest catch found on the grids tried ({grids}) takes {needed:.3f} s"
            fix = (
                "lengthen the line, slow the belt, start the part further upstream, or refine "
                "the grid (grid.n1, grid.n2)"
            )
        super().__init__(f"the window is {window:.3f} s; {what}", where, fix, blocking)


class OutOfBudget(DpctError):
    """A plan's :class:`dpct.Budget` ran out before it found a plan (exit code 3).

    Attributes:
        attempts: what was tried within it (:class:`dpct.Attempt`).
    """

    exit_code = 3

    def __init__(self, budget: str, searches: int, attempts: tuple, where: str) -> None:
        self.attempts = attempts
        super().__init__(
            f"the budget of {budget} ran out after {searches} searches, before a plan was found",
            where,
            "give a larger budget, or none",
        )


class ClusterLost(DpctError):
    """The Dask cluster of a sweep went away: its scheduler, or every worker (exit code 4).

    The points that were not done have no row, so that a rerun on a working cluster with
    the same results directory plans them.

    Attributes:
        scheduler: the scheduler's address.
    """

    exit_code = 4

    def __init__(self, scheduler: str, what: str) -> None:
        self.scheduler = scheduler
        super().__init__(
            what,
            scheduler,
            "start the cluster again (or use another) and rerun the same command: the points "
            "done are kept, and the others are planned",
        )
