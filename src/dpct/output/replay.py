"""Replay a plan or a simulation as one self-contained, offline meshcat HTML page.

The page shows the workcell moving in real time from t0 to tf: the arm from its URDF
visuals, the conveyor belt under the part's path, the part riding it, the hand's straight
tracking line and a marker where the hand settles on the part. The motion loops; meshcat's
control panel (*Open Controls*, then *Animations*) has play, pause, reset and a time slider.

The export starts meshcat's local server (a subprocess on 127.0.0.1) and always stops it,
also when the export fails. meshcat and trimesh are imported only when :func:`replay` runs.

Meshes are read with trimesh, one meshcat object per material, because meshcat 0.3.2's
own COLLADA path drops every sub-mesh of a geometry that has more than one material (the
joint housings of the UR arms). COLLADA colors are linear and are encoded to sRGB for
meshcat's linear renderer; URDF ``<material>`` colors are shown as written.
"""

from __future__ import annotations

import contextlib
import functools
import io
import math
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from dpct.atomic import write_text
from dpct.errors import InvalidInput

if TYPE_CHECKING:
    from dpct.planning.plan_result import Plan
    from dpct.simulation.result import Simulation

#: Animation frames per second of the page [Hz].
FPS = 30.0

#: meshcat paths of the scene's parts, under the visualizer's root ``/meshcat``.
ROBOT, BELT, PART, LINE, SETTLE, FLOOR = "robot", "belt", "part", "line", "settle", "floor"

#: Vertical field of view of the camera [deg]; meshcat's 75 degrees distort the workcell.
_FOV = 40.0
#: The narrowest width/height ratio of a browser window the camera framing allows for.
_ASPECT = 4.0 / 3.0
#: Fraction of the half field of view the workcell may fill.
_FILL = 0.92
#: Longest wait for one answer of the meshcat server [ms].
_TIMEOUT_MS = 60_000

_BELT_COLOR = 0x3A3A3A
_PART_COLOR = 0xD62728
_LINE_COLOR = 0x2CA02C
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
        export_time: wall time of the export, server start and stop included [s].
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
        RuntimeError: the meshcat server failed.
    """
    start = time.perf_counter()
    plan, t, q = _motion(plan_or_simulation)
    target = _output_path(path)
    if not (isinstance(fps, int | float | np.number) and math.isfinite(fps) and fps > 0):
        raise InvalidInput(f"fps is {fps!r}", "replay(fps=...)", "give a positive frame rate")
    _import_meshcat()
    robot_visuals = _robot_visuals(plan.scenario.robot)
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
    """Import meshcat, quietly: meshcat 0.3.2 imports a deprecated pyzmq module."""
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


# -------------------------------------------------------------------- the robot


@dataclass(frozen=True)
class _Visual:
    """One visual of the robot: meshcat geometry and material pairs, in the visual's frame.

    Attributes:
        name: the Pinocchio geometry's name, also its meshcat path under ``robot/``.
        parts: (geometry, material) pairs; a mesh has one per material.
        corners: its bounding box's 8 corners in its frame, shape (8, 3) [m].
    """

    name: str
    parts: tuple
    corners: np.ndarray


def robot_geometry(robot) -> tuple[pin.GeometryModel, str | None]:
    """The geometry the replay draws the robot with, and a warning when it is not its visuals.

    The URDF's visual geometry; where Pinocchio cannot read it (e.g. a mesh that cannot be
    found), its collision geometry; where that fails too, or without a URDF, a sphere at
    each joint and at the tip. :func:`replay` warns with the text returned; ``dpct plan``
    and ``dpct simulate`` call this before planning, so the warning comes first.
    """
    reasons = []
    if robot.urdf is not None:
        for kind in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION):
            try:
                model = pin.buildGeomFromUrdf(
                    robot.model, str(robot.urdf), kind, None, list(robot.package_dirs)
                )
            except (ValueError, RuntimeError) as e:
                reasons.append(
                    f"Pinocchio cannot read its {str(kind).rsplit('.', 1)[-1].lower()} "
                    f"geometry ({e})"
                )
                continue
            if model.ngeoms == 0:
                reasons.append(f"its URDF has no {str(kind).rsplit('.', 1)[-1].lower()} geometry")
                continue
            if not reasons:
                return model, None
            return model, (
                f"the replay draws {robot.source} with its collision geometry: {reasons[0]}"
            )
    else:
        reasons.append("it has no URDF")
    import coal

    model = pin.GeometryModel()
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, pin.neutral(robot.model))
    size = max(0.02, 0.05 * max(float(np.linalg.norm(data.oMf[robot.tip_id].translation)), 0.1))
    for j in range(1, robot.model.njoints):
        ball = pin.GeometryObject(f"joint_{j}", j, pin.SE3.Identity(), coal.Sphere(size))
        ball.meshColor = np.array([0.9, 0.55, 0.2, 1.0])
        model.addGeometryObject(ball)
    tip = robot.model.frames[robot.tip_id]
    ball = pin.GeometryObject("tip", tip.parentJoint, tip.placement, coal.Sphere(0.7 * size))
    ball.meshColor = np.array([0.2, 0.5, 0.9, 1.0])
    model.addGeometryObject(ball)
    return model, (
        f"the replay draws {robot.source} as spheres at its joints and tip, since "
        + "; ".join(reasons)
    )


def _robot_visuals(robot) -> tuple[pin.GeometryModel, list[_Visual]]:
    """The robot's geometry (:func:`robot_geometry`), each object turned into meshcat parts."""
    model, warning = robot_geometry(robot)
    if warning:
        warnings.warn(f"dpct.replay: {warning}", stacklevel=3)
    visuals = []
    for geometry in model.geometryObjects:
        parts = _parts(geometry)
        if parts:
            visuals.append(_Visual(geometry.name, tuple(parts), _corners(geometry)))
    return model, visuals


def _corners(geometry: pin.GeometryObject) -> np.ndarray:
    """The 8 corners of a visual's bounding box in its own frame, shape (8, 3) [m]."""
    lo, hi = _aabb(geometry)
    grid = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
    return lo + grid * (hi - lo)


def _aabb(geometry: pin.GeometryObject) -> tuple[np.ndarray, np.ndarray]:
    """Coal's bounding box of a visual, scale included [m]; zeros if it has none."""
    try:
        geometry.geometry.computeLocalAABB()
        box = geometry.geometry.aabb_local
        lo, hi = np.array(box.min_, dtype=float), np.array(box.max_, dtype=float)
    except (AttributeError, RuntimeError):
        return np.zeros(3), np.zeros(3)
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        return np.zeros(3), np.zeros(3)
    return lo, hi


def _parts(geometry: pin.GeometryObject) -> list:
    """The meshcat (geometry, material) pairs of one Pinocchio visual."""
    import meshcat.geometry as mg
    from pinocchio.visualize import meshcat_visualizer as pmv

    color = np.asarray(geometry.meshColor, dtype=float)
    if geometry.meshPath and Path(geometry.meshPath).is_file():
        parts = _mesh_parts(geometry, color if geometry.overrideMaterial else None)
        if parts:
            return parts
    obj = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with contextlib.suppress(Exception):
            obj = pmv.loadPrimitive(geometry)
        if obj is None:
            with contextlib.suppress(Exception):
                obj = pmv.loadMesh(geometry.geometry)
    if obj is None or not isinstance(obj, mg.Geometry):
        warnings.warn(
            f"dpct.replay: the visual {geometry.name!r} cannot be shown and is left out",
            stacklevel=3,
        )
        return []
    return [(obj, _material(color))]


def _material(rgba):
    """A meshcat Phong material of an RGBA color in [0, 1]."""
    import meshcat.geometry as mg

    rgb = np.clip(np.asarray(rgba[:3], dtype=float), 0.0, 1.0)
    red, green, blue = (round(float(c) * 255) for c in rgb)
    value = red << 16 | green << 8 | blue
    opacity = float(np.clip(rgba[3], 0.0, 1.0)) if len(rgba) > 3 else 1.0
    return mg.MeshPhongMaterial(color=value, opacity=opacity)


def _srgb(linear: np.ndarray) -> np.ndarray:
    """Encode linear color components in [0, 1] to sRGB."""
    c = np.clip(linear, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


def _mesh_parts(geometry: pin.GeometryObject, override) -> list:
    """A mesh file read with trimesh: one (geometry, material) per sub-mesh.

    The result is checked against coal's bounding box of the same mesh, and rescaled when
    the two differ by a uniform factor (a COLLADA unit that trimesh does not apply).
    Returns [] if the file cannot be read this way.
    """
    try:
        import trimesh

        scene: Any = trimesh.load(geometry.meshPath, force="scene", process=False)
    except Exception:
        return []
    scale = np.asarray(geometry.meshScale, dtype=float)
    meshes = []
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        mesh = scene.geometry.get(name)
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            continue
        rotation = np.asarray(transform, dtype=float)[:3, :3]
        vertices = (mesh.vertices @ rotation.T + transform[:3, 3]) * scale
        normals = (np.asarray(mesh.vertex_normals) @ np.linalg.inv(rotation)) / scale
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        meshes.append((vertices, normals, np.asarray(mesh.faces), _mesh_color(mesh, override)))
    if not meshes:
        return []
    lo = np.min([v.min(0) for v, *_ in meshes], axis=0)
    hi = np.max([v.max(0) for v, *_ in meshes], axis=0)
    coal_lo, coal_hi = _aabb(geometry)
    size, coal_size = float(np.max(hi - lo)), float(np.max(coal_hi - coal_lo))
    if coal_size > 0 and size > 0:
        factor = coal_size / size
        if abs(factor - 1) > 1e-3:
            meshes = [(v * factor, n, f, c) for v, n, f, c in meshes]
            lo, hi = lo * factor, hi * factor
        if np.max(np.abs(lo - coal_lo)) + np.max(np.abs(hi - coal_hi)) > 0.02 * coal_size + 1e-5:
            return []
    mesh_geometry = _mesh_geometry_class()
    return [(mesh_geometry(v, n, f), _material(c)) for v, n, f, c in meshes]


def _mesh_color(mesh, override) -> np.ndarray:
    """RGBA in [0, 1] of one trimesh sub-mesh: the URDF's color, or the file's."""
    if override is not None:
        return np.asarray(override, dtype=float)
    visual = mesh.visual
    color = None
    material = getattr(visual, "material", None)
    if material is not None:
        color = getattr(material, "main_color", None)
    elif getattr(visual, "kind", None) is not None:
        color = getattr(visual, "main_color", None)
    if color is None:
        return np.array([0.9, 0.9, 0.9, 1.0])
    rgba = np.asarray(color, dtype=float) / 255.0
    return np.concatenate([_srgb(rgba[:3]), rgba[3:4]])


@functools.cache
def _mesh_geometry_class():
    """A meshcat geometry of an indexed triangle mesh with vertex normals."""
    import meshcat.geometry as mg

    class MeshWithNormals(mg.Geometry):
        def __init__(self, vertices, normals, faces):
            super().__init__()
            self.vertices = np.asarray(vertices, dtype=np.float32)
            self.normals = np.asarray(normals, dtype=np.float32)
            self.faces = np.asarray(faces, dtype=np.uint32)

        def lower(self, object_data):
            return {
                "uuid": self.uuid,
                "type": "BufferGeometry",
                "data": {
                    "attributes": {
                        "position": mg.pack_numpy_array(self.vertices.T),
                        "normal": mg.pack_numpy_array(self.normals.T),
                    },
                    "index": mg.pack_numpy_array(self.faces.T),
                },
            }

    return MeshWithNormals


# -------------------------------------------------------------------- the workcell


def _frame(x_axis: np.ndarray, center: np.ndarray) -> np.ndarray:
    """A 4x4 transform at ``center`` with x along ``x_axis`` and z as near up as can be."""
    x = np.asarray(x_axis, dtype=float) / np.linalg.norm(x_axis)
    up = np.array([0.0, 0.0, 1.0])
    if abs(x @ up) > 0.99:
        up = np.array([0.0, 1.0, 0.0])
    z = up - (up @ x) * x
    z /= np.linalg.norm(z)
    transform = np.eye(4)
    transform[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    transform[:3, 3] = center
    return transform


def _translation(point) -> np.ndarray:
    transform = np.eye(4)
    transform[:3, 3] = point
    return transform


@dataclass(frozen=True)
class _Workcell:
    """The belt, the part and the settling point.

    Attributes:
        part: the part's edge [m].
        parts: the part's position at each frame, shape (F, 3) [m], or None without a part.
        belt: the belt's transform (its center; x along the belt, z up) and its size
            (length, width, thickness) [m], or None without a part.
        settle: the hand's position at the settling time, shape (3,) [m], or None.
    """

    part: float
    parts: np.ndarray | None
    belt: tuple[np.ndarray, tuple[float, float, float]] | None
    settle: np.ndarray | None

    @classmethod
    def of(cls, plan, times: np.ndarray, reach: float, settle, parts=None) -> _Workcell:
        """The workcell of a plan at the frames' times [s], its part sized for ``reach`` [m].

        ``parts``: where the part is at given times, (K, 3) [m]; the scenario's belt if None.
        """
        scenario = plan.scenario
        line = scenario.line
        size = float(np.clip(max(0.15 * line.length, 0.04 * reach), 0.02, 0.3 * line.length))
        if not scenario.tracks_part or scenario.part_start is None:
            return cls(size, None, None, settle)
        parts = scenario.part_position(times) if parts is None else parts(times)
        u = line.direction
        # The belt spans the part's path and the line, with a margin at both ends, and
        # lies under the part.
        s = np.concatenate([(parts - line.start) @ u, [0.0, line.length]])
        margin = 0.25 * line.length + size
        lo, hi = s.min() - margin, s.max() + margin
        frame = _frame(u, line.start + 0.5 * (lo + hi) * u)
        thickness = 0.5 * size
        frame[:3, 3] -= frame[:3, 2] * (0.5 * size + 0.5 * thickness)
        return cls(size, parts, (frame, (hi - lo, 3.0 * size, thickness)), settle)

    def points(self, line) -> list[np.ndarray]:
        """Points the camera must see: the line, the part's path and the belt's corners."""
        points = [line.start, line.end]
        if self.parts is not None:
            points += list(self.parts)
        if self.belt is not None:
            frame, (length, width, thickness) = self.belt
            for a in (-0.5, 0.5):
                for b in (-0.5, 0.5):
                    for c in (-0.5, 0.5):
                        offset = np.array([a * length, b * width, c * thickness])
                        points.append(frame[:3, 3] + frame[:3, :3] @ offset)
        return points


def _camera(points: np.ndarray, base: np.ndarray, belt: np.ndarray, belt_center: np.ndarray):
    """Camera target and eye [m] that frame ``points`` in meshcat's default camera.

    An arm that moves in a horizontal plane is seen from 65 degrees up, from the side that
    fills the view best. A spatial arm is seen across the belt from its far side, from 30
    degrees up and 30 degrees aside.
    """
    lo, hi = points.min(0), points.max(0)
    target = 0.5 * (lo + hi)
    extent = hi - lo
    across = np.cross([0.0, 0.0, 1.0], belt)
    if np.linalg.norm(across) < 1e-6:
        across = np.array([1.0, 0.0, 0.0])
    across /= np.linalg.norm(across)
    if across @ (belt_center - base) < 0:
        across = -across
    along = np.cross(across, [0.0, 0.0, 1.0])
    if extent[2] < 0.25 * max(extent[:2].max(), 1e-6):
        elevation, azimuths = math.radians(65.0), np.radians(np.arange(0.0, 360.0, 15.0))
    else:
        elevation, azimuths = math.radians(30.0), np.radians([30.0])
    # The side whose orthographic picture fits the window best; perspective would favor
    # looking along the workcell's length, which makes its near end loom large.
    tan_v = math.tan(math.radians(_FOV) / 2)
    best: tuple[float, np.ndarray] | None = None
    for azimuth in azimuths:
        horizontal = math.cos(azimuth) * across + math.sin(azimuth) * along
        back = math.cos(elevation) * horizontal + np.array([0.0, 0.0, math.sin(elevation)])
        right = np.cross(back, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, back)
        size = max(np.ptp(points @ right) / (tan_v * _ASPECT), np.ptp(points @ up) / tan_v)
        if best is None or size < best[0] - 1e-9:
            best = (size, back)
    assert best is not None  # the loop ran
    back = best[1]
    distance, target = _view(points, target, back)
    return target, target + distance * back


def _view(points: np.ndarray, target: np.ndarray, back: np.ndarray) -> tuple[float, np.ndarray]:
    """Distance from the target along ``back`` and target that frame ``points`` [m].

    The target moves so that the points' picture is centered: perspective makes the near
    side of the workcell look larger than the far side.
    """
    right = np.cross(back, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, back)
    tan_v = math.tan(math.radians(_FOV) / 2) * _FILL
    tan_h = tan_v * _ASPECT
    for _ in range(4):
        rel = points - target
        need = np.maximum(np.abs(rel @ right) / tan_h, np.abs(rel @ up) / tan_v)
        distance = max(float(np.max(rel @ back + need)), 0.2)
        depth = distance - rel @ back
        u = (rel @ right) / (depth * tan_h)
        v = (rel @ up) / (depth * tan_v)
        shift = 0.5 * (u.max() + u.min()) * tan_h * right + 0.5 * (v.max() + v.min()) * tan_v * up
        target = target + distance * shift
    rel = points - target
    need = np.maximum(np.abs(rel @ right) / tan_h, np.abs(rel @ up) / tan_v)
    return max(float(np.max(rel @ back + need)), 0.2), target


def _floor(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Line segments of a square grid under the box [lo, hi], shape (3, 2 M) [m].

    The grid replaces meshcat's 20 m one, which reaches behind the camera, where software
    WebGL (SwiftShader) drops lines instead of clipping them.
    """
    size = float(np.max(hi[:2] - lo[:2]))
    cell = 0.1 if size <= 3.0 else 0.5
    center = 0.5 * (lo[:2] + hi[:2])
    half = cell * math.ceil(0.75 * size / cell)
    x0, y0 = cell * np.round(center / cell)
    ticks = np.arange(-half, half + 0.5 * cell, cell)
    segments = []
    for tick in ticks:
        segments += [[x0 - half, y0 + tick], [x0 + half, y0 + tick]]
        segments += [[x0 + tick, y0 - half], [x0 + tick, y0 + half]]
    xy = np.array(segments)
    return np.vstack([xy.T, np.full(len(xy), lo[2])])


def _export(plan, robot_visuals, frame_times, t0, frame_q, fps, settle, parts=None) -> str:
    """Build the scene in a fresh meshcat server and return its static HTML.

    Frame k shows joints ``frame_q[k]`` and the part at time ``t0 + frame_times[k]`` [s];
    ``settle`` is the settling point [m], or None.
    """
    import meshcat
    import meshcat.animation
    import meshcat.geometry as mg
    import zmq

    scenario = plan.scenario
    model = scenario.robot.model
    visual_model, visuals = robot_visuals
    index = {g.name: i for i, g in enumerate(visual_model.geometryObjects)}
    line = scenario.line

    # Every placement, the workcell and the camera first: the server runs only for meshcat.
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
    points = np.array([*corners, line.start, line.end])
    reach = float(np.max(points.max(0) - points.min(0)))
    cell = _Workcell.of(plan, t0 + frame_times, reach, settle, parts)
    points = np.vstack([points, cell.points(line)])
    base = data.oMi[0].translation
    belt_center = cell.belt[0][:3, 3] if cell.belt is not None else 0.5 * (line.start + line.end)
    target, eye = _camera(points, base, line.direction, belt_center)
    floor = _floor(points.min(0), points.max(0))

    said = io.StringIO()
    try:
        with contextlib.redirect_stdout(said):
            vis = meshcat.Visualizer()
    except Exception as e:
        raise RuntimeError(f"the meshcat server did not start: {e}\n{said.getvalue()}") from e
    window = vis.window
    try:
        window.zmq_socket.setsockopt(zmq.RCVTIMEO, _TIMEOUT_MS)
        window.zmq_socket.setsockopt(zmq.SNDTIMEO, _TIMEOUT_MS)

        for visual, placement in zip(visuals, placements[0], strict=True):
            node = vis[f"{ROBOT}/{visual.name}"]
            for k, (geometry, material) in enumerate(visual.parts):
                node[str(k)].set_object(geometry, material)
            node.set_transform(placement)
        if cell.belt is not None:
            belt_frame, size = cell.belt
            vis[BELT].set_object(mg.Box(size), mg.MeshLambertMaterial(color=_BELT_COLOR))
            vis[BELT].set_transform(belt_frame)
        part_frame = None
        if cell.parts is not None:
            material = mg.MeshLambertMaterial(color=_PART_COLOR)
            vis[PART].set_object(mg.Box([cell.part] * 3), material)
            part_frame = _frame(line.direction, cell.parts[0])
            vis[PART].set_transform(part_frame)
        # The line: a thin cylinder; meshcat's cylinders run along their y axis.
        axis = _frame(line.direction, 0.5 * (line.start + line.end))
        axis[:3, :3] = axis[:3, :3] @ np.array([[0.0, 1, 0], [-1, 0, 0], [0, 0, 1]])
        vis[LINE].set_object(
            mg.Cylinder(line.length, 0.08 * cell.part), mg.MeshLambertMaterial(color=_LINE_COLOR)
        )
        vis[LINE].set_transform(axis)
        if cell.settle is not None:
            marker = mg.Sphere(0.3 * cell.part)
            vis[SETTLE].set_object(marker, mg.MeshLambertMaterial(color=_SETTLE_COLOR))
            vis[SETTLE].set_transform(_translation(cell.settle))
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
                    f[PART].set_transform(part_frame)
        vis.set_animation(animation, play=True, repetitions=math.inf)

        # meshcat's camera looks at, and orbits about, the world origin: move the workcell's
        # center there.
        vis.set_transform(_translation(-target))
        vis["/Grid"].set_property("visible", False)
        vis["/Axes"].set_property("visible", False)
        # The camera sits in a frame turned by +90 degrees about x: its (x, y, z) are the
        # world's (x, z, -y).
        offset = eye - target
        camera = vis["/Cameras/default/rotated/<object>"]
        camera.set_property("fov", _FOV)
        camera.set_property("position", [float(offset[0]), float(offset[2]), float(-offset[1])])
        return vis.static_html()
    except zmq.ZMQError as e:
        raise RuntimeError(f"the meshcat server did not answer: {e}") from e
    finally:
        _stop(window)


def _stop(window) -> None:
    """Close the client socket and stop the meshcat server subprocess, waiting for it."""
    with contextlib.suppress(Exception):
        window.zmq_socket.close(linger=0)
    proc = getattr(window, "server_proc", None)
    if proc is None:
        return
    if proc.poll() is None:
        proc.kill()
    proc.wait()
    for stream in (proc.stdout, proc.stderr):
        if stream is not None:
            stream.close()
