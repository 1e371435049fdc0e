"""Replay a plan or a simulation as one self-contained, offline meshcat HTML page.

The page shows the workcell moving in real time from t0 to tf: the arm from its URDF
visuals, the conveyor belt under the part's path, the part riding it, the hand's straight
tracking line and a marker where the hand settles on the part. The motion loops; meshcat's
control panel (*Open Controls*, then *Animations*) has play, pause, reset and a time slider.

The page is made in this process, with no server: meshcat's own server code keeps the scene
and packs it into the page (:class:`_Scene`), so the export starts no process and opens no
socket. A Ctrl-C during it is never lost: while meshcat and trimesh are imported and the meshes
read, it is held back and raised right after (:func:`dpct.interrupts.deferred`; docs/design.md §3,
§6).
meshcat and trimesh are imported only when :func:`replay` runs.

The arm's meshes are read by :mod:`dpct.output.meshes`, the workcell and its camera placed by
:mod:`dpct.output.scene`.
"""

from __future__ import annotations

import itertools
import math
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from dpct import interrupts
from dpct.atomic import write_text
from dpct.errors import InvalidInput
from dpct.model.line import Line
from dpct.numbers import is_number

if TYPE_CHECKING:
    from dpct.planning.plan_result import Plan
    from dpct.simulation.result import Simulation

from dpct.output.meshes import read_visuals
from dpct.output.scene import FOV, Workcell, frame_along, frame_camera, grid_floor, translation

#: Animation frames per second of the page [Hz].
FPS = 30.0

#: meshcat paths of the scene's parts, under the visualizer's root ``/meshcat``.
ROBOT, BELT, PART, LINE, SETTLE, FLOOR = "robot", "belt", "part", "line", "settle", "floor"

_BELT_COLOR = 0x3A3A3A
_PART_COLOR = 0xD62728
_LINE_COLOR = 0x2CA02C
#: Straight pieces a curved hand path is drawn with.
_PATH_PIECES = 48
_SETTLE_COLOR = 0xFFD000
_FLOOR_COLOR = 0x8A8A8A


@dataclass(frozen=True)
class ReplayInfo:
    """What :func:`replay` wrote.

    Attributes:
        path: the HTML file.
        size: its size [bytes].
        frames: number of animation frames.
        duration: animated time span from t0 [s].
        export_time: wall time of the export, imports included [s].
    """

    path: Path
    size: int
    frames: int
    duration: float
    export_time: float


def replay(
    plan_or_simulation: Plan | Simulation | SimpleNamespace,
    path: str | os.PathLike,
    fps: float = FPS,
) -> ReplayInfo:
    """Write a replay of a plan or a simulation as one offline meshcat HTML page.

    Args:
        plan_or_simulation: a :class:`~dpct.Plan` (its dense trajectory is shown) or a
            simulation: any object with ``.plan`` (the plan it ran, for the scene),
            ``.t`` (K,) [s] and ``.q`` (K, n) [rad] (the motion shown).
        path: the HTML file to write. It is replaced atomically: a failed export leaves
            no partial file and any previous file as it was.
        fps: animation frames per second [Hz]; the motion is resampled to it.

    Returns:
        What was written: the path, its size and the export time.

    Raises:
        InvalidInput: the object is neither a plan nor a simulation, its motion is
            malformed, or ``path`` cannot be written. A robot whose visuals cannot be read
            is drawn with stand-ins, with a warning (:func:`robot_geometry`).
        RuntimeError: meshcat refused a scene command (a bug).
        KeyboardInterrupt: a Ctrl-C; nothing is written.
    """
    start = time.perf_counter()
    plan, t, q = _motion(plan_or_simulation)
    target = _output_path(path)
    if not (is_number(fps) and math.isfinite(fps) and fps > 0):
        raise InvalidInput(f"fps is {fps!r}", "replay(fps=...)", "give a positive frame rate")
    with interrupts.deferred():  # trimesh would swallow a KeyboardInterrupt
        _import_meshcat()
        robot_visuals = read_visuals(plan.scenario.robot)
    frame_times = _frame_times(float(t[-1] - t[0]), fps)
    frame_q = np.column_stack([np.interp(frame_times + t[0], t, qj) for qj in q.T])
    settle = _settling_point(plan_or_simulation, plan)
    parts = getattr(plan_or_simulation, "part_positions", None)  # a belt that changes speed
    html = _export(plan, robot_visuals, frame_times, float(t[0]), frame_q, fps, settle, parts)
    write_text(target, html)
    return ReplayInfo(
        path=target,
        size=target.stat().st_size,
        frames=len(frame_times),
        duration=float(frame_times[-1]),
        export_time=time.perf_counter() - start,
    )


def _import_meshcat() -> None:
    """Import meshcat, quietly: meshcat 0.3.2 imports a deprecated pyzmq module.

    Pinocchio's ``pinocchio.visualize`` also imports trimesh, for its viser visualizer.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat  # noqa: F401
        import pinocchio.visualize.meshcat_visualizer  # noqa: F401


# -------------------------------------------------------------------- inputs


def _motion(obj) -> tuple:
    """The plan for the scene, and the times (K,) [s] and joints (K, n) [rad] to show."""
    if hasattr(obj, "trajectory"):
        plan, t, q, where = obj, obj.trajectory.t, obj.trajectory.q, "plan.trajectory"
    elif all(hasattr(obj, name) for name in ("plan", "t", "q")):
        plan, t, q, where = obj.plan, obj.t, obj.q, "simulation.t, simulation.q"
    else:
        raise InvalidInput(
            f"cannot replay a {type(obj).__name__}",
            "replay(plan_or_simulation)",
            "pass a dpct.Plan, or a simulation with .plan, .t and .q",
        )
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    n = plan.scenario.robot.model.nq
    if t.ndim != 1 or len(t) < 1 or q.shape != (len(t), n):
        raise InvalidInput(
            f"the motion has t of shape {t.shape} and q of shape {q.shape}",
            where,
            f"give t of shape (K,) and q of shape (K, {n})",
        )
    if not (np.isfinite(t).all() and np.isfinite(q).all() and (np.diff(t) > 0).all()):
        raise InvalidInput(
            "the motion has non-finite values or times that do not increase",
            where,
            "give finite joint positions at strictly increasing times",
        )
    return plan, t, q


def _settling_point(obj, plan) -> np.ndarray | None:
    """Where the hand settles on the part [m]: a simulation's own, else the plan's; or None."""
    if obj is not plan and hasattr(obj, "settling_time") and hasattr(obj, "hand"):
        time, t, hand = obj.settling_time, obj.t, obj.hand
    else:
        time, t, hand = plan.settling_time, plan.trajectory.t, plan.trajectory.hand
    if time is None:
        return None
    t, hand = np.asarray(t, dtype=float), np.asarray(hand, dtype=float)
    if hand.shape != (len(t), 3):
        return None
    return np.array([np.interp(float(time), t, x) for x in hand.T])


def _output_path(path) -> Path:
    """The output file, checked to be writable before any work is done."""
    try:
        target = Path(path).expanduser()
    except TypeError as e:
        raise InvalidInput(
            f"the output path is a {type(path).__name__}", "replay(path)", "give a file path"
        ) from e
    if target.is_dir():
        raise InvalidInput(
            "the output path is a directory", str(target), "give a file name, e.g. replay.html"
        )
    parent = target.parent.resolve()
    if not parent.is_dir():
        raise InvalidInput(
            "the output directory does not exist", str(parent), "create it or choose another path"
        )
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InvalidInput(
            "the output directory is not writable", str(parent), "choose another path"
        )
    return parent / target.name


def _frame_times(duration: float, fps: float) -> np.ndarray:
    """Frame k at k / fps from t0; the last frame is at or just past the end [s]."""
    count = max(1, math.ceil(duration * fps - 1e-9)) + 1
    return np.arange(count) / fps


def _export(plan, robot_visuals, frame_times, t0, frame_q, fps, settle, parts=None) -> str:
    """Build the scene in meshcat, in this process (:class:`_Scene`), and return its page.

    Frame k shows joints ``frame_q[k]`` and the part at time ``t0 + frame_times[k]`` [s];
    ``settle`` is the settling point [m], or None.
    """
    import meshcat
    import meshcat.animation
    import meshcat.geometry as mg

    scenario = plan.scenario
    model = scenario.robot.model
    visual_model, visuals = robot_visuals
    index = {g.name: i for i, g in enumerate(visual_model.geometryObjects)}
    line = scenario.line

    # Every placement, the workcell and the camera first; then the scene's commands.
    data = model.createData()
    geom_data = visual_model.createData()
    placements = []
    corners: list[np.ndarray] = []
    for qk in frame_q:
        pin.forwardKinematics(model, data, qk)
        pin.updateGeometryPlacements(model, data, visual_model, geom_data)
        frame = []
        for visual in visuals:
            placement = geom_data.oMg[index[visual.name]]
            frame.append(placement.homogeneous.copy())
            corners += list(visual.corners @ placement.rotation.T + placement.translation)
        corners += [data.oMi[i].translation.copy() for i in range(model.njoints)]
        placements.append(frame)
    path_points = _path_points(line)
    points = np.array([*corners, *path_points])
    reach = float(np.max(points.max(0) - points.min(0)))
    cell = Workcell.of(plan, t0 + frame_times, reach, settle, parts)
    points = np.vstack([points, cell.points(line)])
    base = data.oMi[0].translation
    belt_center = cell.belt[0][:3, 3] if cell.belt is not None else 0.5 * (line.start + line.end)
    chord = line.end - line.start
    along = chord / np.linalg.norm(chord) if np.linalg.norm(chord) > 1e-9 else line.tangent(0.0)
    along = along / np.linalg.norm(along)
    target, eye = frame_camera(points, base, along, belt_center)
    floor = grid_floor(points.min(0), points.max(0))

    vis = meshcat.Visualizer(window=_Scene())
    for visual, placement in zip(visuals, placements[0], strict=True):
        node = vis[f"{ROBOT}/{visual.name}"]
        for k, (geometry, material) in enumerate(visual.parts):
            node[str(k)].set_object(geometry, material)
        node.set_transform(placement)
    for k, (belt_frame, size) in enumerate(cell.pieces):
        node = vis[BELT] if len(cell.pieces) == 1 else vis[BELT][str(k)]
        node.set_object(mg.Box(size), mg.MeshLambertMaterial(color=_BELT_COLOR))
        node.set_transform(belt_frame)
    part_frame = None
    if cell.parts is not None:
        material = mg.MeshLambertMaterial(color=_PART_COLOR)
        vis[PART].set_object(mg.Box([cell.part] * 3), material)
        heading = along if cell.turns is None else plan.scenario.part_velocity(t0)
        part_frame = frame_along(heading, cell.parts[0])
        vis[PART].set_transform(part_frame)
    heading_frame = part_frame[:3, :3].copy() if part_frame is not None else None
    _draw_path(vis[LINE], line, path_points, 0.08 * cell.part)
    if cell.settle is not None:
        marker = mg.Sphere(0.3 * cell.part)
        vis[SETTLE].set_object(marker, mg.MeshLambertMaterial(color=_SETTLE_COLOR))
        vis[SETTLE].set_transform(translation(cell.settle))
    vis[FLOOR].set_object(
        mg.LineSegments(
            mg.PointsGeometry(floor.astype(np.float32)),
            mg.LineBasicMaterial(color=_FLOOR_COLOR),
        )
    )

    # The motion, in real time: frame k at k / fps.
    animation = meshcat.animation.Animation(default_framerate=fps)
    for k, frame in enumerate(placements):
        with animation.at_frame(vis, k) as f:
            for visual, placement in zip(visuals, frame, strict=True):
                f[f"{ROBOT}/{visual.name}"].set_transform(placement)
            if part_frame is not None and cell.parts is not None:
                part_frame[:3, 3] = cell.parts[k]
                if cell.turns is not None:  # the part turns with an arc conveyor
                    part_frame[:3, :3] = cell.turns[k] @ cell.turns[0].T @ heading_frame
                f[PART].set_transform(part_frame)
    vis.set_animation(animation, play=True, repetitions=math.inf)

    # meshcat's camera looks at, and orbits about, the world origin: move the workcell's
    # center there.
    vis.set_transform(translation(-target))
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    # The camera sits in a frame turned by +90 degrees about x: its (x, y, z) are the
    # world's (x, z, -y).
    offset = eye - target
    camera = vis["/Cameras/default/rotated/<object>"]
    camera.set_property("fov", FOV)
    camera.set_property("position", [float(offset[0]), float(offset[2]), float(-offset[1])])
    return vis.static_html()


class _Scene:
    """meshcat's viewer window without its server, for :class:`meshcat.Visualizer`.

    In meshcat 0.3.2 the static page is made by its ZMQ server: the server keeps the scene
    tree from the commands it gets and packs it, with the viewer's script, into the page
    (``get_scene``); the visualizer only sends commands. This window gives each command,
    packed as ``ViewerWindow.send`` packs it, straight to the server's own handler
    (``ZMQWebSocketBridge.handle_zmq``) on a bridge made without its ``__init__``, which
    would bind the ports: the same scene and the same page, with no process and no socket.
    """

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree
        from meshcat.servers.zmqserver import ZMQWebSocketBridge

        self.replies: list[bytes] = []
        bridge = object.__new__(ZMQWebSocketBridge)
        bridge.tree = SceneTree()
        bridge.websocket_pool = set()  # no browser to forward the commands to
        bridge.zmq_socket = SimpleNamespace(send=self.replies.append)  # where it answers
        self.bridge = bridge

    def send(self, command) -> None:
        """Add one meshcat command (``SetObject``, ``SetTransform``, ...) to the scene."""
        import umsgpack

        data = command.lower()
        frames = [data["type"].encode("utf-8"), data["path"].encode("utf-8")]
        reply = self._ask([*frames, umsgpack.packb(data)])
        if reply != b"ok":
            raise RuntimeError(
                f"meshcat refused the {data['type']} command at {data['path']}: "
                f"{reply.decode('utf-8', 'replace')} (dpct.output.replay); this is a bug"
            )

    def get_scene(self) -> str:
        """The static page of the scene: meshcat's viewer and every command, as one HTML."""
        return self._ask([b"get_scene"]).decode("utf-8")

    def _ask(self, frames: list[bytes]) -> bytes:
        self.replies.clear()
        self.bridge.handle_zmq(frames)
        (reply,) = self.replies
        return reply


def _path_points(line) -> np.ndarray:
    """The hand's line, its two ends; or points along its curved path (K, 3) [m]."""
    if isinstance(line, Line):
        return np.array([line.start, line.end])
    return line.point(np.linspace(0.0, 1.0, _PATH_PIECES + 1))


def _draw_path(node, line, points: np.ndarray, radius: float) -> None:
    """The line as a thin cylinder; a curved path as one between each two of its points."""
    if isinstance(line, Line):
        _cylinder(node, line.start, line.end, radius)
        return
    for k, (a, b) in enumerate(itertools.pairwise(points)):
        _cylinder(node[str(k)], a, b, radius)


def _cylinder(node, start: np.ndarray, end: np.ndarray, radius: float) -> None:
    """A thin cylinder from start to end [m] at ``node`` (meshcat's run along their y axis)."""
    import meshcat.geometry as mg

    span = end - start
    axis = frame_along(span / np.linalg.norm(span), 0.5 * (start + end))
    axis[:3, :3] = axis[:3, :3] @ np.array([[0.0, 1, 0], [-1, 0, 0], [0, 0, 1]])
    node.set_object(
        mg.Cylinder(float(np.linalg.norm(span)), radius), mg.MeshLambertMaterial(color=_LINE_COLOR)
    )
    node.set_transform(axis)
