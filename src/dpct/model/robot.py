"""A fixed-base, nonredundant arm loaded from URDF, with its tip frame, task and limits."""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import os
import tempfile
import threading
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from dpct.errors import (
    FrameNotFound,
    InvalidInput,
    InvalidScenario,
    RobotLoadError,
    TaskMismatch,
    UnsupportedRobot,
)
from dpct.limits import Limits
from dpct.model.batched_dynamics import BatchedDynamics
from dpct.model.kinematics import Chain
from dpct.numbers import is_number, unit_norm_problem

#: Names of the six task coordinates, in world axes: position, then rotation vector.
TASK_COORDINATES = ("x", "y", "z", "rx", "ry", "rz")

# 1-DoF joints that dpct can plan for: revolute and prismatic, aligned or not.
_SUPPORTED_JOINTS = {
    "JointModelRX",
    "JointModelRY",
    "JointModelRZ",
    "JointModelRevoluteUnaligned",
    "JointModelPX",
    "JointModelPY",
    "JointModelPZ",
    "JointModelPrismaticUnaligned",
}


def parse_task(task: str) -> tuple[int, ...]:
    """Parse a task string into indices of the controlled coordinates.

    Args:
        task: ``"pose"`` (all six), or a string of coordinates among ``x y z rx ry rz``
            written without separators, e.g. ``"xy"``, ``"xyz"``, ``"xyzrz"``.

    Returns:
        The sorted indices into ``TASK_COORDINATES``.

    Raises:
        ValueError: if the string is not a task.
    """
    if task == "pose":
        return tuple(range(6))
    rows, i = [], 0
    while i < len(task):
        token = task[i : i + 2] if task[i] == "r" else task[i]
        if token not in TASK_COORDINATES or TASK_COORDINATES.index(token) in rows:
            raise ValueError(
                f"task {task!r} is not 'pose' nor a string of distinct coordinates "
                "among x, y, z, rx, ry, rz (e.g. 'xy', 'xyz', 'xyzrz')"
            )
        rows.append(TASK_COORDINATES.index(token))
        i += len(token)
    if not rows:
        raise ValueError("task is empty; use 'pose', 'xyz', 'xy', ...")
    return tuple(sorted(rows))


@contextlib.contextmanager
def _captured_stderr():
    """Capture what C++ code writes to file descriptor 2; yields a callable returning it."""
    with tempfile.TemporaryFile(mode="w+b") as sink:
        saved = os.dup(2)
        os.dup2(sink.fileno(), 2)
        try:
            yield lambda: (sink.seek(0), sink.read().decode(errors="replace"))[1]
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def _last_line(text: str) -> str:
    lines = [line.strip() for line in text.splitlines() if line.strip().startswith("Error")]
    return lines[-1].removeprefix("Error:").strip() if lines else ""


def _check_joints(model: pin.Model, source: str) -> None:
    """Reject a floating base and joints other than 1-DoF revolute or prismatic ones.

    Continuous joints have been made revolute by :func:`_continuous_as_revolute` before.
    """
    for joint in list(model.joints)[1:]:
        kind = joint.shortname()
        name = model.names[joint.id]
        if kind == "JointModelFreeFlyer":
            raise UnsupportedRobot(
                "the robot has a floating base",
                f"joint {name!r} in {source}",
                "dpct plans for fixed-base arms: load the URDF without a root joint",
            )
        if kind not in _SUPPORTED_JOINTS:
            raise UnsupportedRobot(
                f"joint {name!r} is of type {kind.removeprefix('JointModel')}, "
                "which dpct does not support",
                source,
                "use revolute, continuous or prismatic joints",
            )


#: Pinocchio's continuous (unbounded revolute) joints, (cos θ, sin θ) in q, and the revolute
#: joint of the same axis that dpct plans them as.
_CONTINUOUS = {
    "JointModelRUBX": lambda joint: pin.JointModelRX(),
    "JointModelRUBY": lambda joint: pin.JointModelRY(),
    "JointModelRUBZ": lambda joint: pin.JointModelRZ(),
    "JointModelRevoluteUnboundedUnaligned": lambda joint: pin.JointModelRevoluteUnaligned(
        joint.extract().axis
    ),
}


def _continuous_as_revolute(model: pin.Model) -> tuple[pin.Model, tuple[str, ...]]:
    """The model with each continuous joint made revolute without position limits.

    A continuous joint's configuration in Pinocchio is (cos θ, sin θ), two coordinates for
    one velocity; dpct's joint paths, limits and outputs are one angle θ [rad] per joint, which
    then runs freely past ±π. The tree, inertias, frames, effort and velocity limits, armature
    and friction are kept as they are.

    Returns:
        The model (``model`` itself without continuous joints) and those joints' names.
    """
    kinds = [joint.shortname() for joint in model.joints]
    if not any(kind in _CONTINUOUS for kind in kinds[1:]):
        return model, ()
    new = pin.Model()
    new.name, new.gravity = model.name, model.gravity
    for j in range(1, model.njoints):
        joint, kind = model.joints[j], kinds[j]
        v = slice(joint.idx_v, joint.idx_v + joint.nv)
        q = slice(joint.idx_q, joint.idx_q + joint.nq)
        if kind in _CONTINUOUS:
            joint, lo, hi = _CONTINUOUS[kind](joint), np.full(1, -np.inf), np.full(1, np.inf)
        else:
            lo, hi = model.lowerPositionLimit[q], model.upperPositionLimit[q]
        new.addJoint(
            model.parents[j],
            joint,
            model.jointPlacements[j],
            model.names[j],
            model.effortLimit[v],
            model.velocityLimit[v],
            lo,
            hi,
        )
        new.appendBodyToJoint(j, model.inertias[j], pin.SE3.Identity())
    for name in ("armature", "friction", "damping", "rotorInertia", "rotorGearRatio"):
        setattr(new, name, getattr(model, name).copy())
    for frame in list(model.frames)[1:]:  # frame 0, the universe, every model has
        new.addFrame(pin.Frame(frame), False)
    continuous = tuple(model.names[j] for j in range(1, model.njoints) if kinds[j] in _CONTINUOUS)
    return new, continuous


def _continuous_note(names: tuple[str, ...]) -> tuple[str, ...]:
    if not names:
        return ()
    return (
        f"continuous joint{'s' if len(names) > 1 else ''} {', '.join(names)} planned as "
        "revolute without position limits: one angle each [rad], free to pass ±π",
    )


def _angles(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """A configuration of ``model`` with one angle per continuous joint [rad].

    That is how :func:`_continuous_as_revolute` plans it.
    """
    out: list[float] = []
    for joint in list(model.joints)[1:]:
        part = q[joint.idx_q : joint.idx_q + joint.nq]
        out.extend([np.arctan2(part[1], part[0])] if joint.nq == 2 else part)
    return np.array(out, dtype=float)


#: The frame a name means when several frames share it (e.g. a link and the fixed joint
#: that carries it): the body first.
_FRAME_ORDER = (
    pin.FrameType.BODY,
    pin.FrameType.OP_FRAME,
    pin.FrameType.FIXED_JOINT,
    pin.FrameType.JOINT,
    pin.FrameType.SENSOR,
)


def frame_id(model: pin.Model, name: str) -> int:
    """The id of the frame ``name``: the body's where a link and a joint share the name.

    Raises:
        ValueError: no frame has that name.
    """
    ids = [k for k, frame in enumerate(model.frames) if frame.name == name]
    if not ids:
        raise ValueError(f"no frame {name!r}")
    return min(
        ids,
        key=lambda k: (
            _FRAME_ORDER.index(model.frames[k].type)
            if model.frames[k].type in _FRAME_ORDER
            else 99,
            k,
        ),
    )


#: Words in a joint's name that mark a gripper's joint, the first to lock.
_GRIPPER_WORDS = ("finger", "gripper", "jaw", "claw", "hand")


def is_gripper_joint(name: str) -> bool:
    """Whether a joint's name says it is a gripper's: finger, gripper, jaw, claw or hand."""
    return any(word in name.lower() for word in _GRIPPER_WORDS)


def _locked(model: pin.Model, lock, source: str) -> tuple[pin.Model, tuple[tuple[str, float], ...]]:
    """The model with joints locked at values [rad or m] by Pinocchio's reduced model.

    Raises:
        InvalidScenario: (key ``robot.lock``) a name that is no joint of the model, a value
            that is not a finite number, or one outside the joint's position limits.
    """
    if not lock:
        return model, ()
    names = list(model.names[1:])
    q_ref = pin.neutral(model)
    ids, locks = [], []
    for name, value in dict(lock).items():
        if name not in names:
            raise InvalidScenario(
                "robot.lock",
                f"no joint {name!r} to lock",
                f"lock some of: {', '.join(names)}",
                source,
            )
        if not is_number(value) or not np.isfinite(value):
            raise InvalidScenario(
                "robot.lock",
                f"joint {name!r} must be locked at a finite number, got {value!r}",
                "give its value in rad (or m for a prismatic joint)",
                source,
            )
        joint = model.joints[model.getJointId(name)]
        lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
        if joint.nq == 1 and lo < hi and not lo - 1e-12 <= value <= hi + 1e-12:
            raise InvalidScenario(
                "robot.lock",
                f"joint {name!r} cannot be locked at {value:g}, outside its limits "
                f"[{lo:g}, {hi:g}]",
                "give a value within the joint's limits",
                source,
            )
        q_ref[joint.idx_q] = value
        ids.append(model.getJointId(name))
        locks.append((name, float(value)))
    return pin.buildReducedModel(model, ids, q_ref), tuple(locks)


def _with_tcp(model: pin.Model, tip: str, tcp, source: str):
    """The model with a tool frame ``<tip>_tcp`` at ``tcp`` in the tip frame, and its name.

    Args:
        model: the model; copied, not changed.
        tip: the frame the tool is fixed to.
        tcp: ``{"position": (3,) [m], "orientation": (4,) quaternion [x, y, z, w]}``; the
            orientation is optional (identity).
        source: where the robot came from, for messages.

    Returns:
        ``(model, tool frame name, the tcp as recorded)``, or the inputs and None without tcp.

    Raises:
        InvalidScenario: (key ``robot.tcp``) a bad position or orientation.
    """
    if tcp is None:
        return model, tip, None
    if not isinstance(tcp, dict) or not set(tcp) <= {"position", "orientation"}:
        raise InvalidScenario(
            "robot.tcp",
            f"must be a table of position and orientation, got {tcp!r}",
            "e.g. tcp = { position = [0, 0, 0.1] }",
            source,
        )
    values = {}
    for key, size, default in (("position", 3, (0.0, 0.0, 0.0)), ("orientation", 4, (0, 0, 0, 1))):
        value = tcp.get(key, default)
        numbers = isinstance(value, list | tuple | np.ndarray) and len(value) == size
        numbers = numbers and all(is_number(v) for v in value)
        array = np.asarray(value, dtype=float) if numbers else None
        if array is None or not np.all(np.isfinite(array)):
            raise InvalidScenario(
                f"robot.tcp.{key}",
                f"must be {size} finite numbers, got {value!r}",
                "fix its shape and values",
                source,
            )
        values[key] = array
    problem = unit_norm_problem(values["orientation"])
    if problem:
        raise InvalidScenario(
            "robot.tcp.orientation", problem, "give a unit quaternion [x, y, z, w]", source
        )
    if not model.existFrame(tip):
        return model, tip, None  # Robot reports the missing frame
    unit = values["orientation"] / np.linalg.norm(values["orientation"])
    x, y, z, w = unit
    offset = pin.SE3(pin.Quaternion(w, x, y, z).matrix(), values["position"])
    model = pin.Model(model)
    parent = frame_id(model, tip)
    frame = model.frames[parent]
    name = f"{tip}_tcp"
    model.addFrame(
        pin.Frame(name, frame.parentJoint, parent, frame.placement * offset, pin.FrameType.OP_FRAME)
    )
    record = {
        "frame": tip,
        "position": values["position"].tolist(),
        "orientation": unit.tolist(),
    }
    return model, name, record


def lock_candidates(names, count: int) -> list[str]:
    """``count`` joints to propose locking: a gripper's joints first, then the last ones."""
    gripper = [n for n in names if is_gripper_joint(n)]
    rest = [n for n in reversed(names) if n not in gripper]
    return (gripper + rest)[:count]


def _urdf_limits(model: pin.Model, source: str) -> tuple[Limits, tuple[str, ...]]:
    """Torque, velocity and position limits as Pinocchio read them from the URDF, and notes.

    A URDF effort or velocity of 0 means 'not given' and is read as no limit, and so do
    position limits with lower = upper, which would pin the joint (a note says so).
    """
    _check_joints(model, source)
    n = model.nv
    effort = np.array(model.effortLimit, float)
    velocity = np.array(model.velocityLimit, float)
    unset = [
        f"joint {model.names[1 + int(j)]!r} has {name} 0 in {source}'s <limit>, read as not "
        f"given: no {kind} limit unless [limits] {kind} sets one"
        for values, name, kind in ((effort, "effort", "torque"), (velocity, "velocity", "velocity"))
        for j in np.flatnonzero(values == 0)
    ]
    effort[effort <= 0] = np.inf
    velocity[velocity <= 0] = np.inf
    lo = np.array(model.lowerPositionLimit, float)
    hi = np.array(model.upperPositionLimit, float)
    lo[~np.isfinite(lo) | (lo <= -1e10)] = -np.inf
    hi[~np.isfinite(hi) | (hi >= 1e10)] = np.inf
    pinned = np.isfinite(lo) & (lo == hi)
    notes = tuple(
        f"joint {model.names[1 + int(j)]!r} has position limits lower = upper = {lo[j]:g} in "
        f"{source}, read as not given; lock the joint if it is meant to be fixed"
        for j in np.flatnonzero(pinned)
    )
    lo[pinned], hi[pinned] = -np.inf, np.inf
    inverted = np.flatnonzero(lo > hi)
    if inverted.size:
        j = int(inverted[0])
        raise RobotLoadError(
            source,
            f"joint {model.names[1 + j]!r} has position limits lower = {lo[j]:g} > upper = "
            f"{hi[j]:g}",
            "swap them in the URDF's <limit>",
        )
    limits = Limits.unlimited(n).replace(torque=effort, velocity=velocity, position=(lo, hi))
    return limits, (*unset, *notes)


def _check_inertias(model: pin.Model, source: str) -> None:
    """Every body's mass is finite and >= 0 and its rotational inertia positive semidefinite."""
    for j in range(1, model.njoints):
        mass = float(model.inertias[j].mass)
        rotational = np.asarray(model.inertias[j].inertia, dtype=float)
        finite = np.isfinite(mass) and bool(np.all(np.isfinite(rotational)))
        least = float(np.linalg.eigvalsh(rotational).min()) if finite else np.nan
        tolerance = 1e-9 * max(float(np.abs(rotational).max()), 1e-12) if finite else 0.0
        if not (finite and mass >= 0.0 and least >= -tolerance):
            raise RobotLoadError(
                source,
                f"the body moved by joint {model.names[j]!r} has mass {mass:g} kg and least "
                f"principal inertia {least:g} kg m²: both must be >= 0",
                "fix its <inertial> in the URDF",
            )


def _check_mimics(root: ET.Element, model: pin.Model, source: str) -> None:
    """No joint that mimics another moves in the model, nor one that a locked joint mimics.

    dpct would plan a mimic joint as a joint of its own; both must be locked (a gripper's
    fingers, say).
    """
    moving = set(model.names[1:])
    for joint in root.iter("joint"):
        mimic = joint.find("mimic")
        if mimic is None:
            continue
        name, leader = joint.get("name"), mimic.get("joint")
        if name in moving or leader in moving:
            raise UnsupportedRobot(
                f"joint {name!r} mimics joint {leader!r}, and dpct plans every joint on its own",
                source,
                "lock both ([robot] lock), or remove the <mimic>",
            )


def is_xacro(path: Path, text: str | None = None) -> bool:
    """Whether a robot file is xacro: named ``*.xacro``, or using xacro's elements.

    A URDF that xacro wrote often keeps the namespace declaration, with no element of it
    left: that is plain URDF.
    """
    if path.suffix == ".xacro":
        return True
    return text is not None and "xmlns:xacro" in text and "<xacro:" in text


def urdf_text(path: Path) -> str:
    """The URDF XML of a robot file: its text, or for a xacro file, xacro's expansion.

    xacro (``pip install "dpct[xacro]"``) expands the file as ``xacro FILE`` would, its
    ``$(arg ...)`` at their defaults; ``$(find <package>)`` needs ROS and fails without it.

    Raises:
        RobotLoadError: the file cannot be read, or it is xacro and xacro is not installed
            or cannot expand it.
    """
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise RobotLoadError(
            str(path), f"cannot read the URDF file: {e.strerror or e}", "check the path"
        ) from e
    if not is_xacro(path, text):
        return text
    try:
        import xacro
    except ImportError:
        raise RobotLoadError(
            str(path),
            "the file is xacro, not URDF, and the xacro package is not installed",
            'pip install "dpct[xacro]", or convert it first: xacro FILE -o FILE.urdf',
        ) from None
    try:
        with _captured_stderr():
            return xacro.process_file(str(path)).toprettyxml(indent="  ")
    except Exception as e:  # xacro raises its own XacroException, and more
        reason = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise RobotLoadError(
            str(path),
            f"xacro cannot expand the file: {reason}",
            "fix the file, or convert it where its packages are (xacro FILE -o FILE.urdf)",
        ) from None


@dataclass(frozen=True, eq=False)
class Robot:
    """A fixed-base arm with one tip frame and a task of as many coordinates as joints.

    Build it with :meth:`from_urdf` or :meth:`from_example`.

    Attributes:
        model: the Pinocchio model (fixed base, n 1-DoF joints).
        tip: name of the frame that carries the hand.
        task: the controlled coordinates, e.g. ``"xy"`` or ``"pose"`` (see :func:`parse_task`).
        limits: the joint limits; torque, velocity and position come from the URDF.
        urdf: the URDF file, if the robot came from one.
        package_dirs: directories searched for ``package://`` meshes.
        source: a human-readable origin, used in messages.
        notes: how the model was read where that may surprise, e.g. a URDF limit taken as
            not given, or the model example-robot-data loads for a name.
        locks: the joints locked out of the model and their values [rad or m], in the order
            given (``[robot] lock``).
        tcp: the tool frame, ``{"frame", "position", "orientation"}`` in the frame it is
            fixed to, or None; ``tip`` is then that tool frame, ``<frame>_tcp``.
        posture: a seed posture the robot ships with (example-robot-data's q0), shape
            (n,) [rad], or None; the first seed ``q0 = "auto"`` tries.
    """

    model: pin.Model
    tip: str
    task: str
    limits: Limits
    urdf: Path | None = None
    package_dirs: tuple[str, ...] = ()
    source: str = "robot"
    notes: tuple[str, ...] = ()
    locks: tuple[tuple[str, float], ...] = ()
    tcp: dict | None = None
    posture: np.ndarray | None = None
    tip_id: int = field(init=False)
    task_rows: tuple[int, ...] = field(init=False)
    task_index: np.ndarray | slice = field(init=False, repr=False)
    joint_names: tuple[str, ...] = field(init=False)
    data: pin.Data = field(init=False, repr=False)

    def __post_init__(self) -> None:
        model = self.model
        _check_joints(model, self.source)
        frames = [f.name for f in model.frames]
        if self.tip not in frames or not model.existFrame(self.tip):
            raise FrameNotFound(self.tip, frames, self.source)
        try:
            rows = parse_task(self.task)
        except ValueError as e:
            raise InvalidInput(str(e), self.source, "fix the task string") from e
        if len(rows) != model.nv:
            extra = model.nv - len(rows)
            candidates = lock_candidates(list(model.names[1:]), extra) if extra > 0 else []
            raise TaskMismatch(self.task, len(rows), model.nv, self.source, candidates)
        if self.limits.n != model.nv:
            raise ValueError(f"limits are for {self.limits.n} joints, the model has {model.nv}")
        object.__setattr__(self, "tip_id", frame_id(model, self.tip))
        object.__setattr__(self, "task_rows", rows)
        contiguous = rows == tuple(range(rows[0], rows[0] + len(rows)))
        index = slice(rows[0], rows[0] + len(rows)) if contiguous else np.array(rows)
        object.__setattr__(self, "task_index", index)  # a slice indexes without a copy
        object.__setattr__(self, "joint_names", tuple(model.names[1:]))
        object.__setattr__(self, "data", model.createData())

    # ---------------------------------------------------------------- construction

    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike,
        tip: str,
        task: str,
        package_dirs: list[str] | tuple[str, ...] | None = None,
        lock: dict[str, float] | None = None,
        tcp: dict | None = None,
    ) -> Robot:
        """Load a fixed-base arm from a URDF file.

        Args:
            path: the URDF file.
            tip: name of the frame that carries the hand (a link or a fixed joint's child).
            task: the controlled coordinates (see :func:`parse_task`).
            package_dirs: directories to resolve ``package://`` mesh paths.
            lock: joints to lock, by name, at values [rad or m]: e.g. a gripper's fingers,
                or the joints a redundant arm has beyond its task.
            tcp: a tool frame fixed to ``tip``, ``{"position": [x, y, z] [m],
                "orientation": [x, y, z, w]}`` (optional, identity), which then carries the
                hand.

        Raises:
            RobotLoadError: the file is missing or not a valid URDF.
            UnsupportedRobot: the arm has a floating base or an unsupported joint.
            FrameNotFound: ``tip`` is not a frame of the arm.
            TaskMismatch: the task size differs from the number of joints.
        """
        path = Path(path).expanduser().absolute()
        try:
            if not path.resolve().is_file():
                raise RobotLoadError(str(path), "the URDF file does not exist", "check the path")
        except OSError as e:  # a name too long, a loop of links
            raise RobotLoadError(
                str(path), f"cannot read the URDF file: {e.strerror or e}", "check the path"
            ) from e
        path = path.resolve()
        text = urdf_text(path)
        try:
            root = ET.fromstring(text)
        except ET.ParseError as e:
            raise RobotLoadError(
                str(path), f"the URDF is not valid XML: {e}", "fix the file"
            ) from e
        if root.tag != "robot":
            raise RobotLoadError(
                str(path), f"the root element is <{root.tag}>, not <robot>", "fix the file"
            )
        for joint in root.iter("joint"):
            if joint.get("type") == "floating":
                raise UnsupportedRobot(
                    "the robot has a floating base",
                    f"joint {joint.get('name')!r} in {path}",
                    "dpct plans for fixed-base arms: make the base joint fixed",
                )
        with _captured_stderr() as stderr:
            try:
                model = pin.buildModelFromXML(text)
            except (ValueError, RuntimeError) as e:
                reason = _last_line(stderr()) or str(e)
                raise RobotLoadError(
                    str(path), f"Pinocchio cannot read the URDF: {reason}", "fix the file"
                ) from e
        dirs = tuple(str(d) for d in (package_dirs or ()))
        model, continuous = _continuous_as_revolute(model)
        model, locks = _locked(model, lock, str(path))
        _check_inertias(model, str(path))
        model, tool, record = _with_tcp(model, tip, tcp, str(path))
        limits, notes = _urdf_limits(model, str(path))
        notes = _continuous_note(continuous) + notes
        robot = cls(model, tool, task, limits, path, dirs, str(path), notes, locks, record)
        _check_mimics(root, robot.model, robot.source)  # after the task's count of joints
        return robot

    @classmethod
    def from_example(
        cls,
        name: str,
        tip: str,
        task: str,
        lock: dict[str, float] | None = None,
        tcp: dict | None = None,
    ) -> Robot:
        """Load an arm shipped by example-robot-data, e.g. ``"ur5"``.

        ``lock`` and ``tcp`` are as in :meth:`from_urdf`.

        Raises:
            RobotLoadError: ``name`` is not an example-robot-data robot.
        """
        from example_robot_data.robots_loader import ROBOTS

        if name not in ROBOTS:
            raise RobotLoadError(
                f"example-robot-data:{name}",
                "no such example-robot-data robot",
                f"use one of: {', '.join(sorted(ROBOTS))}",
            )
        loader = ROBOTS[name]()
        source = f"example-robot-data:{name}"
        urdf = Path(loader.df_path).resolve()
        package_dirs = (str(Path(loader.model_path).resolve().parents[1]),)
        model, continuous = _continuous_as_revolute(loader.robot.model)
        shipped = _angles(loader.robot.model, np.asarray(loader.robot.q0, dtype=float))
        model, locks = _locked(model, lock, source)
        model, tool, record = _with_tcp(model, tip, tcp, source)
        limits, notes = _urdf_limits(model, source)
        notes = _continuous_note(continuous) + notes
        if name.split("_")[0] not in urdf.stem:  # e.g. "ur3" loads ur5_robot.urdf
            notes += (
                f"example-robot-data's {name!r} loads {urdf.name} ({type(loader).__name__}); "
                "dpct plans the model it loaded",
            )
        posture = shipped if not locks and shipped.shape == (model.nq,) else None
        robot = cls(
            model, tool, task, limits, urdf, package_dirs, source, notes, locks, record, posture
        )
        _check_mimics(ET.parse(urdf).getroot(), robot.model, source)
        return robot

    @property
    def prismatic(self) -> tuple[bool, ...]:
        """Whether each joint is prismatic (its values in m and N), not revolute."""
        return tuple(j.shortname().startswith("JointModelP") for j in list(self.model.joints)[1:])

    @property
    def arm_locks(self) -> tuple[tuple[str, float], ...]:
        """The locked joints of the arm itself, with their values [rad or m].

        ``locks`` but a gripper's (:func:`is_gripper_joint`), which its own controller drives.
        """
        return tuple((name, value) for name, value in self.locks if not is_gripper_joint(name))

    def describe(self) -> str:
        """One line naming the model: where it came from, its file and its joints."""
        origin = (
            self.source
            if self.urdf is None or str(self.urdf) == self.source
            else (f"{self.source} ({self.urdf})")
        )
        locked = (
            "; locked: " + ", ".join(f"{n} = {v:g}" for n, v in self.locks) if self.locks else ""
        )
        return f"robot           {origin}, {self.n} joints: {', '.join(self.joint_names)}{locked}"

    def with_limits(self, **kinds) -> Robot:
        """Return a copy whose limits are overridden; see :meth:`Limits.replace`."""
        return dataclasses.replace(self, limits=self.limits.replace(**kinds))

    # ---------------------------------------------------------------- kinematics and dynamics

    @functools.cached_property
    def periodic(self) -> np.ndarray:
        """Which joints are revolute without position limits, shape (n,).

        Their angle matters only modulo 2π, as for the continuous joints.
        """
        lo, hi = self.limits.bounds("position")
        revolute = [joint.shortname().startswith("JointModelR") for joint in self.model.joints]
        return np.array(revolute[1:]) & ~np.isfinite(lo) & ~np.isfinite(hi)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.model.nv

    @property
    def batched(self) -> BatchedDynamics:
        """Batched RNEA and ABA of the model on one thread, built once per Robot and thread.

        One per calling thread: a ModelPool's data must not be shared by concurrent calls.
        """
        pools = self.__dict__.setdefault("_batched", {})
        thread = threading.get_ident()
        if thread not in pools:
            pools[thread] = BatchedDynamics(self.model)
        return pools[thread]

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.pop("_batched", None)  # a Pinocchio ModelPool does not pickle
        return state

    @functools.cached_property
    def chain(self) -> Chain:
        """The tip's kinematic chain for the compiled kernels of :mod:`dpct.model.kinematics`."""
        return Chain.from_model(self.model, self.tip_id, self.task_rows)

    def tip_placement(self, q: np.ndarray) -> pin.SE3:
        """Placement of the tip frame in the world for joint positions ``q`` (n,) [rad]."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.tip_id].copy()

    def tip_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Tip Jacobian (6, n): linear [m/rad] then angular [rad/rad] velocity, world axes.

        It also updates ``data.oMf[tip_id]`` to the tip placement at ``q``.
        """
        jacobian = pin.computeFrameJacobian(
            self.model, self.data, q, self.tip_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        return jacobian.reshape(6, self.model.nv)  # eigenpy returns (6,) for one joint

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q) (n, n), from CRBA, symmetrised [kg m^2]."""
        upper = pin.crba(self.model, self.data, q).reshape(self.n, self.n)
        return np.triu(upper) + np.triu(upper, 1).T

    def rnea(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Inverse dynamics M qdd + C(q, qd) qd + g(q) (n,) [N m]."""
        return pin.rnea(self.model, self.data, q, qd, qdd).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Generalised gravity g(q) (n,) [N m]."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()
