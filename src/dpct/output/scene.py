"""The replay's workcell: the belt, the part's path, the floor, and a camera that frames them."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from dpct.model.line import Line

if TYPE_CHECKING:
    pass


#: Vertical field of view of the camera [deg]; meshcat's 75 degrees distort the workcell.
FOV = 40.0
#: The narrowest width/height ratio of a browser window the camera framing allows for.
_ASPECT = 4.0 / 3.0
#: Fraction of the half field of view the workcell may fill.
_FILL = 0.92


# -------------------------------------------------------------------- the workcell


def frame_along(x_axis: np.ndarray, center: np.ndarray) -> np.ndarray:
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


def translation(point) -> np.ndarray:
    """The homogeneous transform (4, 4) that moves by ``point`` [m]."""
    transform = np.eye(4)
    transform[:3, 3] = point
    return transform


@dataclass(frozen=True)
class Workcell:
    """The belt, the part and the settling point.

    Attributes:
        part: the part's edge [m].
        parts: the part's position at each frame, shape (F, 3) [m], or None without a part.
        belt: the belt's transform (its center; x along the belt, z up) and its size
            (length, width, thickness) [m], or None without a part. An arc conveyor's is
            its first piece.
        settle: the hand's position at the settling time, shape (3,) [m], or None.
        pieces: the boxes an arc conveyor is drawn with, as ``belt`` (the straight belt's
            one box, or none without a part).
        turns: the part's rotation at each frame (F, 3, 3), or None where it does not turn.
    """

    part: float
    parts: np.ndarray | None
    belt: tuple[np.ndarray, tuple[float, float, float]] | None
    settle: np.ndarray | None
    pieces: tuple = ()
    turns: np.ndarray | None = None

    @classmethod
    def of(cls, plan, times: np.ndarray, reach: float, settle, parts=None) -> Workcell:
        """The workcell of a plan at the frames' times [s], its part sized for ``reach`` [m].

        ``parts``: where the part is at given times, (K, 3) [m]; the scenario's belt if None.
        """
        scenario = plan.scenario
        line = scenario.line
        size = float(np.clip(max(0.15 * line.length, 0.04 * reach), 0.02, 0.3 * line.length))
        if not scenario.tracks_part or scenario.part_start is None:
            return cls(size, None, None, settle)
        parts = scenario.part_position(times) if parts is None else parts(times)
        if scenario.belt_arc is not None:
            return cls._on_arc(scenario, times, size, parts, settle)
        if isinstance(line, Line):
            u, origin, ride = line.direction, line.start, np.array([0.0, line.length])
        else:  # a curved approach onto the belt: the belt spans the hand's ride on it
            u = scenario.belt_velocity / np.linalg.norm(scenario.belt_velocity)
            points = line.point(np.linspace(scenario.ride_start, 1.0, 9))
            origin, ride = points[0], (points - points[0]) @ u
        # The belt spans the part's path and the line, with a margin at both ends, and
        # lies under the part.
        s = np.concatenate([(parts - origin) @ u, ride])
        margin = 0.25 * line.length + size
        lo, hi = s.min() - margin, s.max() + margin
        frame = frame_along(u, origin + 0.5 * (lo + hi) * u)
        thickness = 0.5 * size
        frame[:3, 3] -= frame[:3, 2] * (0.5 * size + 0.5 * thickness)
        belt = (frame, (hi - lo, 3.0 * size, thickness))
        return cls(size, parts, belt, settle, (belt,))

    @classmethod
    def _on_arc(cls, scenario, times: np.ndarray, size: float, parts, settle) -> Workcell:
        """An arc conveyor's workcell, the part turning with it.

        Boxes along the arc under the part's travel and the hand's ride, with a margin at
        both ends.
        """
        conveyor = scenario.conveyor
        ride = scenario.line.point(np.linspace(scenario.ride_start, 1.0, 9))
        radius = conveyor.radius
        sigma = conveyor.coordinate(np.concatenate([parts, ride]))
        margin = 0.25 * scenario.line.length + size
        lo, hi = sigma.min() - margin, sigma.max() + margin
        count = max(int(np.ceil((hi - lo) / radius / np.radians(10.0))), 1)
        edges = np.linspace(lo, hi, count + 1) / radius  # angles from the part's start
        start = conveyor.part_start - conveyor.center
        thickness = 0.5 * size
        pieces = []
        for a, b in itertools.pairwise(edges):
            middle = 0.5 * (a + b)
            turn = conveyor.turn(middle / conveyor.rate)
            point = conveyor.center + turn @ start
            frame = frame_along(conveyor.travel(point), point)
            frame[:3, 3] -= frame[:3, 2] * (0.5 * size + 0.5 * thickness)
            chord = 2.0 * (radius + 1.5 * size) * np.sin(0.5 * (b - a))  # closed at the rim
            pieces.append((frame, (1.02 * chord, 3.0 * size, thickness)))
        return cls(size, parts, pieces[0], settle, tuple(pieces), conveyor.turn(times))

    def points(self, line) -> list[np.ndarray]:
        """Points the camera must see: the line, the part's path and the belt's corners."""
        points = [line.start, line.end]
        if self.parts is not None:
            points += list(self.parts)
        for frame, (length, width, thickness) in self.pieces:
            for a in (-0.5, 0.5):
                for b in (-0.5, 0.5):
                    for c in (-0.5, 0.5):
                        offset = np.array([a * length, b * width, c * thickness])
                        points.append(frame[:3, 3] + frame[:3, :3] @ offset)
        return points


def frame_camera(points: np.ndarray, base: np.ndarray, belt: np.ndarray, belt_center: np.ndarray):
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
    tan_v = math.tan(math.radians(FOV) / 2)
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
    tan_v = math.tan(math.radians(FOV) / 2) * _FILL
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


def grid_floor(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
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
