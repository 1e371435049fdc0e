"""The arm's visuals for the replay.

Meshes are read with trimesh, one meshcat object per material, because meshcat 0.3.2's
own COLLADA path drops every sub-mesh of a geometry that has more than one material (the
joint housings of the UR arms). COLLADA colors are linear and are encoded to sRGB for
meshcat's linear renderer; URDF ``<material>`` colors are shown as written. A robot whose
visuals cannot be read is drawn with stand-ins, with a warning.
"""

from __future__ import annotations

import contextlib
import functools
import os
import tempfile
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from dpct.errors import DpctError

if TYPE_CHECKING:
    pass


# -------------------------------------------------------------------- the robot


@dataclass(frozen=True)
class Visual:
    """One visual of the robot: meshcat geometry and material pairs, in the visual's frame.

    Attributes:
        name: the Pinocchio geometry's name, also its meshcat path under ``robot/``.
        parts: (geometry, material) pairs; a mesh has one per material.
        corners: its bounding box's 8 corners in its frame, shape (8, 3) [m].
    """

    name: str
    parts: tuple
    corners: np.ndarray


#: How many folders above the URDF's own are searched for meshes: enough for a ROS
#: package's ``<package>/urdf/<robot>/<file>.urdf``.
PARENTS = 3


def mesh_dirs(robot) -> list[Path]:
    """The folders a mesh path of the robot's URDF is looked up in, first match first.

    ``[robot] package_dirs`` (``Robot.package_dirs``), then the URDF's own folder and the
    :data:`PARENTS` above it, then ``ROS_PACKAGE_PATH``'s entries: so a relative path, and
    a ``package://<package>/...`` one where the URDF lies in or beside its package, are
    found as RViz finds them.
    """
    dirs = [Path(d) for d in robot.package_dirs]
    if robot.urdf is not None:
        folder = Path(robot.urdf).parent
        dirs += [folder, *list(folder.parents)[:PARENTS]]
    dirs += [Path(d) for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]
    return list(dict.fromkeys(dirs))  # each once, in order


def resolve_mesh(filename: str, urdf: Path, dirs: list[Path]) -> Path | None:
    """The file a URDF's ``<mesh filename>`` names, or None where none is found.

    ``package://<package>/<path>``: ``<dir>/<package>/<path>`` in the first of ``dirs``
    that has it. ``file://<path>`` and absolute paths: themselves. A relative path: beside
    the URDF first, then in each of ``dirs``.
    """
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        candidates = [d / rest for d in dirs]
    elif filename.startswith("file://"):
        candidates = [Path(filename[len("file://") :])]
    elif Path(filename).is_absolute():
        candidates = [Path(filename)]
    else:
        candidates = [urdf.parent / filename, *(d / filename for d in dirs)]
    return next((c.resolve() for c in candidates if c.is_file()), None)


def _resolved_urdf(robot, folder: Path) -> tuple[Path, list[str]]:
    """The robot's URDF with every mesh path made absolute, written into ``folder``.

    A visual or collision element whose mesh is not found is left out of the copy, so that
    the rest of the robot still loads. Returns the copy and the meshes left out, as
    ``link: filename``.
    """
    from dpct.model.robot import urdf_text

    urdf = Path(robot.urdf)
    root = ET.fromstring(urdf_text(urdf))
    dirs = mesh_dirs(robot)
    missing = []
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in list(link.findall(tag)):
                mesh = element.find("geometry/mesh")
                filename = mesh.get("filename") if mesh is not None else None
                if mesh is None or filename is None:
                    continue
                found = resolve_mesh(filename, urdf, dirs)
                if found is None:
                    link.remove(element)
                    if tag == "visual":
                        missing.append(f"{link.get('name')}: {filename}")
                else:
                    mesh.set("filename", str(found))
    copy = folder / f"{urdf.name.removesuffix('.xacro').removesuffix('.urdf')}.urdf"
    ET.ElementTree(root).write(copy)
    return copy, missing


def robot_geometry(robot) -> tuple[pin.GeometryModel, str | None]:
    """The geometry the replay draws the robot with, and a warning when it is not its visuals.

    The URDF's visual geometry, each mesh looked up by :func:`resolve_mesh` in
    :func:`mesh_dirs`; a visual whose mesh is not found is left out, with a warning that
    names it, and the others are drawn. Where no visual can be drawn, its collision
    geometry; where that fails too, or without a URDF, a sphere at each joint and at the
    tip. :func:`replay` warns with the text returned; ``dpct plan`` and ``dpct simulate``
    call this before planning, so the warning comes first.
    """
    reasons = []
    if robot.urdf is not None:
        with tempfile.TemporaryDirectory(prefix="dpct-urdf-") as folder:
            try:
                urdf, missing = _resolved_urdf(robot, Path(folder))
            except (ET.ParseError, DpctError):  # changed since it loaded: Pinocchio says why
                urdf, missing = Path(robot.urdf), []
            fix = (
                "; dpct looks for meshes in [robot] package_dirs, beside the URDF and in "
                f"the {PARENTS} folders above it, and in ROS_PACKAGE_PATH: for "
                "package://<package>/..., give the folder that contains <package>"
            )
            for kind in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION):
                label = str(kind).rsplit(".", 1)[-1].lower()
                try:
                    model = pin.buildGeomFromUrdf(robot.model, str(urdf), kind, None, [])
                except (ValueError, RuntimeError) as e:
                    reasons.append(f"Pinocchio cannot read its {label} geometry ({e})")
                    continue
                if model.ngeoms == 0:
                    reasons.append(
                        f"its URDF has no {label} geometry"
                        + (
                            f" left: no mesh is found ({', '.join(missing)}){fix}"
                            if (missing and kind == pin.GeometryType.VISUAL)
                            else ""
                        )
                    )
                    continue
                if reasons:
                    return model, (
                        f"the replay draws {robot.source} with its collision geometry: {reasons[0]}"
                    )
                if missing:
                    return model, (
                        f"the replay leaves out {len(missing)} of "
                        f"{model.ngeoms + len(missing)} visuals of {robot.source}, whose "
                        f"meshes are not found ({', '.join(missing)}){fix}"
                    )
                return model, None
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


def read_visuals(robot) -> tuple[pin.GeometryModel, list[Visual]]:
    """The robot's geometry (:func:`robot_geometry`), each object turned into meshcat parts."""
    model, warning = robot_geometry(robot)
    if warning:
        warnings.warn(f"dpct.replay: {warning}", stacklevel=3)
    visuals = []
    for geometry in model.geometryObjects:
        parts = _parts(geometry)
        if parts:
            visuals.append(Visual(geometry.name, tuple(parts), _corners(geometry)))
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
