"""The scenario: the arm, the belt, the hand's line, the limits and the solver settings.

A scenario is loaded from TOML (:meth:`Scenario.from_toml`, schema in docs/design.md §4) or built in
Python. Every value is validated when the scenario is made; a bad one raises
:class:`~dpct.errors.InvalidScenario` naming its key.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import math
import os
import tomllib
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from dpct.errors import DpctError, InvalidInput, InvalidScenario, RobotLoadError, TaskMismatch
from dpct.limit_kinds import NAMES, named
from dpct.limits import CHECK_RATE
from dpct.model.belt import BeltProfile
from dpct.model.conveyor import Conveyor
from dpct.model.hand_path import HandPath
from dpct.model.line import Line
from dpct.model.robot import Robot, parse_task
from dpct.numbers import is_count, is_number, real_array, unit_norm_problem

OBJECTIVES = ("tracking", "catch", "time")
#: The edge costs of ``objective = "tracking"``: the paper's (30), or (19) integrated.
COSTS = ("paper", "integral")
#: The scenario's sections and their keys ([limits] is checked per kind).
_SECTIONS = {
    "robot": {"urdf", "example", "tip", "task", "q0", "package_dirs", "lock", "tcp"},
    "conveyor": {"kind", "velocity", "part_start", "profile", "center", "axis", "speed", "rate"},
    "hand": {"start", "end", "orientation", "path"},
    "limits": set(),
    "grid": {"n1", "n2", "x2_max", "jerk_method", "timing"},
    "objective": {"kind", "cost"},
    "output": {"rate", "settle_position_tol", "settle_velocity_tol"},
    "simulation": {"integrator", "step", "block", "corrections", "kp", "kd"},
}
JERK_METHODS = ("auto", "pointer", "exact")
TIMINGS = ("node", "state")
#: Where the limits hold: on the dense samples (continuous time, the default) or in the
#: paper's discrete forms (24)–(25) on the nodes.
CHECKS = ("samples", "nodes")
INTEGRATORS = ("bpc", "rk4")
#: Largest grid size along either axis, and largest number of grid edges N1 (N2 + 1)².
MAX_GRID = 10_000
MAX_EDGES = 1_000_000_000
#: Largest number of dense samples, window x rate.
MAX_SAMPLES = 10_000_000
#: Largest number of samples a plan from rest is checked on, window x check rate: a 1000 s
#: window at 1 kHz. On paper case 1 a plan and its verify take 8-25 µs and 0.45 kB a
#: sample, so 8-25 s and 0.76 GB at this bound (docs/design.md §2.8).
MAX_CHECKED_SAMPLES = 1_000_000
#: The largest BPC block: the equispaced quadrature's weights grow with k, and from k = 10
#: on, the default 5 ms step is outside the stability region on paper case 1's loop (at
#: k = 32 the stable step is 5e-11 s).
MAX_BLOCK = 8
#: The scenario's geometric checks (docs/design.md §2.7): the shortest line, the largest move along
#: a coordinate the task leaves free and the part's path's miss of hand.start [m], and the
#: belt's angle to the line [rad]. verify's ON_LINE is a plan's own, separate tolerance.
GEOMETRY_TOLERANCE = 1e-6
#: Samples of a curved hand path checked against the conveyor for where it rides on it.
RIDE_SAMPLES = 401
#: The largest entry a scenario's vectors may have [m, m/s or rad]: no arm reaches 1000 km, and
#: past 1e154 the squares that lengths and angles need overflow.
MAGNITUDE = 1e6


@dataclass(frozen=True)
class SimulationSettings:
    """Settings of ``dpct simulate`` (docs/design.md §8).

    Attributes:
        integrator: ``"bpc"`` or ``"rk4"``.
        step: integration step h [s].
        block: BPC block size k, 1 to :data:`MAX_BLOCK`.
        corrections: BPC corrector sweeps m.
        kp: proportional gain of the computed-torque controller [1/s^2].
        kd: derivative gain [1/s].
    """

    integrator: str = "bpc"
    step: float = 0.005
    block: int = 4
    corrections: int = 2
    kp: float = 400.0
    kd: float = 40.0

    def __post_init__(self) -> None:
        if self.integrator not in INTEGRATORS:
            raise InvalidScenario(
                "simulation.integrator",
                f"unknown integrator {self.integrator!r}",
                f"use one of {', '.join(INTEGRATORS)}",
            )
        _positive("simulation.step", self.step)
        check_count("simulation.block", self.block, maximum=MAX_BLOCK)
        check_count("simulation.corrections", self.corrections)
        for key in ("kp", "kd"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0):
                raise InvalidScenario(
                    f"simulation.{key}",
                    f"must be a finite number >= 0, got {value}",
                    "give a finite gain >= 0 [1/s² for kp, 1/s for kd]",
                )


@dataclass(frozen=True, eq=False)
class Scenario:
    """A conveyor-tracking problem, fully resolved.

    Attributes:
        robot: the arm, with the limits the plan must meet.
        hand_start: x_h(t0), where the hand rests at t0, shape (3,) [m].
        hand_end: x_h(tf), the end of the tracking line, shape (3,) [m]; the end of
            ``hand_path`` where that is given (then leave it None).
        belt_velocity: v_b, shape (3,) [m/s]; required for ``objective = "tracking"``.
        part_start: x_p(t0), shape (3,) [m]; required for ``objective = "tracking"``.
        q0: seed that selects the IK branch at the start, shape (n,) [rad]; or ``"auto"``,
            which :func:`dpct.model.seeds.resolve_seed` turns into the best conditioned branch
            that follows the whole line (the planner and ``dpct check`` do).
        orientation: fixed hand orientation, quaternion [x, y, z, w]; defaults to the tip's
            orientation at q0. Used by tasks that control rotation coordinates.
        objective: ``"tracking"`` (eq. 23 against the part), ``"catch"`` (the earliest
            settling on the part, then tracking it to tf) or ``"time"`` (shortest traverse).
        cost: for ``"tracking"``, the DP's edge cost: ``"paper"``, eq. (30) as written, the
            integrand of (19) at each segment's start times Δt; or ``"integral"``, (19)
            integrated over the segment. None: ``"paper"``, or ``"integral"`` with
            ``timing = "state"``, whose recursion integrates (19). See :attr:`edge_cost`.
        n1: grid columns on x1 = r.
        n2: grid rows on x2 = ṙ.
        x2_max: top row of the grid [1/s]; default 2 x̃2 for tracking, from the limits for time.
        jerk_method: ``"auto"``, ``"pointer"`` (the paper's) or ``"exact"`` (docs/design.md §2.4).
        timing: ``"node"``, the paper's recursion, one time per node (the time of its optimal
            tail), or ``"state"``, time in the DP state (:mod:`dpct.planning.dp_timed`,
            docs/design.md §2.5).
        check: where the limits hold: ``"samples"`` (the default), on every sample of a C²
            trajectory, continuous in time; or ``"nodes"``, the paper's discrete acceleration
            and jerk forms (24)–(25) on node velocities, with a step in r̈ at every node
            (for reproducing the paper), which holds no torque rate limit.
        rate: dense trajectory samples per second [Hz].
        settle_position_tol: settling tolerance on |x_h - x_p| [m].
        settle_velocity_tol: settling tolerance on |ẋ_h - ẋ_p| [m/s].
        simulation: settings of the closed-loop simulation.
        belt_profile: the belt's speed over time for :func:`dpct.track`, or None for the
            constant ``belt_velocity`` (planning always uses ``belt_velocity``).
        hand_path: the hand's path from ``hand_start`` as segments (``[[hand.path]]``:
            line, arc or spline, docs/design.md §17), or None for the line to ``hand_end``.
            :attr:`line` is then a :class:`dpct.model.hand_path.HandPath`.
        belt_arc: a conveyor that turns the part on an arc (a curved belt, a rotary table):
            ``{"center": (3,) [m], "axis": (3,) unit, "speed": [m/s] or "rate": [rad/s]}``
            (``[conveyor] kind = "arc"``), with ``part_start`` and no ``belt_velocity``;
            None for a straight belt. See :attr:`conveyor`.
        source: where the scenario came from, used in messages.
    """

    robot: Robot
    hand_start: np.ndarray
    hand_end: np.ndarray
    belt_velocity: np.ndarray | None = None
    part_start: np.ndarray | None = None
    q0: np.ndarray | str | None = None
    orientation: np.ndarray | None = None
    objective: str = "tracking"
    cost: str | None = None
    n1: int = 50
    n2: int = 100
    x2_max: float | None = None
    jerk_method: str = "auto"
    timing: str = "node"
    check: str = "samples"
    rate: float = 1000.0
    settle_position_tol: float = 1e-3
    settle_velocity_tol: float = 1e-3
    simulation: SimulationSettings = field(default_factory=SimulationSettings)
    belt_profile: BeltProfile | None = None
    hand_path: tuple[dict, ...] | None = None
    belt_arc: dict | None = None
    source: str = "<python>"

    def __post_init__(self) -> None:  # noqa: C901 - to split (issue 32): one long validation or loop
        n = self.robot.n
        vectors = {
            "hand_start": ("hand.start", 3),
            "hand_end": ("hand.end", 3),
            "belt_velocity": ("conveyor.velocity", 3),
            "part_start": ("conveyor.part_start", 3),
            "q0": ("robot.q0", n),
            "orientation": ("hand.orientation", 4),
        }
        if isinstance(self.q0, str) and self.q0 != "auto":
            self._fail(
                "robot.q0",
                f'must be a list of {n} numbers or "auto", got {self.q0!r}',
                'give the seed posture [rad], or "auto" to search the IK branches',
            )
        for name, (key, size) in vectors.items():
            value = getattr(self, name)
            if value is not None and not (name == "q0" and self.seed_is_auto):
                object.__setattr__(self, name, self._vector(key, value, size))
        self._resolve_path()
        self._resolve_arc()
        if self.belt_profile is not None and not isinstance(self.belt_profile, BeltProfile):
            try:
                profile = BeltProfile.parse(self.belt_profile, "conveyor.profile")
            except InvalidInput as e:
                self._fail("conveyor.profile", e.what, e.fix)
            object.__setattr__(self, "belt_profile", profile)
        if self.objective not in OBJECTIVES:
            self._fail(
                "objective.kind",
                f"unknown objective {self.objective!r}",
                f"use one of {', '.join(OBJECTIVES)}",
            )
        if self.cost is not None:
            if self.objective != "tracking":
                self._fail(
                    "objective.cost",
                    f'a cost applies to kind = "tracking" only, not {self.objective!r}',
                    'remove objective.cost, or use kind = "tracking"',
                )
            if self.cost not in COSTS:
                self._fail(
                    "objective.cost",
                    f"unknown cost {self.cost!r}",
                    f"use one of {', '.join(COSTS)}",
                )
            if self.cost == "paper" and self.timing == "state":
                self._fail(
                    "objective.cost",
                    'grid.timing = "state" integrates (19) over each segment',
                    'use cost = "integral" with it, or timing = "node"',
                )
        if self.jerk_method not in JERK_METHODS:
            self._fail(
                "grid.jerk_method",
                f"unknown jerk method {self.jerk_method!r}",
                f"use one of {', '.join(JERK_METHODS)}",
            )
        if self.timing == "exact":  # its old name; "exact" is now only a jerk method
            self._fail(
                "grid.timing",
                'timing "exact" is now called "state" (time carried in the DP state)',
                'use timing = "state"',
            )
        if self.timing not in TIMINGS:
            self._fail(
                "grid.timing", f"unknown timing {self.timing!r}", f"use one of {', '.join(TIMINGS)}"
            )
        if self.check not in CHECKS:
            self._fail(
                "limits.check", f"unknown check {self.check!r}", f"use one of {', '.join(CHECKS)}"
            )
        if self.check == "nodes" and self.robot.limits.has("torque_rate"):
            # the DP holds only (24)-(25) on the nodes; verify checks the torque rate's
            # discrete form there all the same (docs/design.md §2.4)
            self._fail(
                "limits.torque_rate",
                'check = "nodes" cannot hold a torque rate limit: the DP bounds only the '
                "acceleration and jerk forms (24)-(25) on the nodes",
                'remove limits.torque_rate (or make it inf), or use limits.check = "samples"',
            )
        for key, value in (("grid.n1", self.n1), ("grid.n2", self.n2)):
            check_count(key, value, minimum=2, source=self.source)
        if self.n1 * (self.n2 + 1) ** 2 > MAX_EDGES:
            self._fail(
                "grid.n2",
                f"the {self.n1} x {self.n2} grid has "
                f"{self.n1 * (self.n2 + 1) ** 2:,} edges, more than {MAX_EDGES:,}",
                "use fewer rows or columns",
            )
        if self.x2_max is not None:
            _positive("grid.x2_max", self.x2_max, self.source)
        _positive("output.rate", self.rate, self.source)
        _positive("output.settle_position_tol", self.settle_position_tol, self.source)
        _positive("output.settle_velocity_tol", self.settle_velocity_tol, self.source)
        self._check_line()
        if self.tracks_part:
            self._check_belt()
            self._check_belt_speed()

    # ---------------------------------------------------------------- validation

    def _fail(self, key: str, what: str, fix: str) -> NoReturn:
        raise InvalidScenario(key, what, fix, self.source)

    def _vector(self, key: str, value, size: int) -> np.ndarray:
        array = real_array(value)
        if array is None or array.shape != (size,):
            self._fail(
                key,
                f"must be a list of {size} finite numbers, got {brief(value)}",
                "fix its shape and values",
            )
        if not np.all(np.isfinite(array)):
            self._fail(key, f"must be finite, got {brief(value)}", "replace NaN or inf by a number")
        if np.any(np.abs(array) > MAGNITUDE):
            self._fail(
                key,
                f"{brief(value)} has an entry beyond ±{MAGNITUDE:g}, far outside any workspace",
                "give positions in m, velocities in m/s and angles in rad",
            )
        array.setflags(write=False)
        return array

    def _resolve_path(self) -> None:
        """The hand's path: a line to hand.end, or ``hand_path``'s segments.

        The path's end is then hand.end. One straight segment that does not turn is the
        line itself.
        """
        if self.hand_path is None:
            if self.hand_end is None:
                self._fail("hand.end", "missing", "give hand.end, or the path as [[hand.path]]")
            return
        if isinstance(self.hand_path, dict) or not all(
            isinstance(segment, dict) for segment in self.hand_path
        ):
            self._fail("hand.path", "must be a list of segment tables", "give [[hand.path]] tables")
        segments = tuple({k: _plain(v) for k, v in segment.items()} for segment in self.hand_path)
        object.__setattr__(self, "hand_path", segments)
        if self.orientation is not None and (problem := unit_norm_problem(self.orientation)):
            self._fail("hand.orientation", problem, "give a unit quaternion [x, y, z, w]")
        path = _hand_path(self.hand_start.tobytes(), self.rotation.tobytes(), repr(segments))
        if self.hand_end is not None and not np.allclose(self.hand_end, path.end, atol=1e-9):
            self._fail(
                "hand.end",
                f"{brief(self.hand_end)} is not where [[hand.path]] ends, {brief(path.end)}",
                "remove hand.end (the last segment ends the path), or make them agree",
            )
        object.__setattr__(self, "hand_end", path.end)
        line = Line(self.hand_start, path.end, self.rotation) if path.is_line else path
        self.__dict__["line"] = line  # the cached property's value, built once

    def _resolve_arc(self) -> None:
        """An arc conveyor's centre, axis and rate, checked (a speed becomes the rate)."""
        arc = self.belt_arc
        if arc is None:
            return
        if not isinstance(arc, dict):
            self._fail("conveyor.kind", "an arc conveyor must be a table", "give its keys")
        unknown = set(arc) - {"center", "axis", "speed", "rate"}
        if unknown:
            self._fail(f"conveyor.{sorted(unknown)[0]}", "unknown key on an arc", "remove it")
        if self.belt_velocity is not None:
            self._fail(
                "conveyor.velocity",
                "an arc conveyor turns the part: it takes speed or rate, not velocity",
                "remove velocity, or use kind = 'line'",
            )
        if self.part_start is None:
            self._fail("conveyor.part_start", "missing", "give the part's position at t0 [m]")
        center = self._vector("conveyor.center", arc.get("center"), 3)
        axis = self._vector("conveyor.axis", arc.get("axis"), 3)
        if abs(float(np.linalg.norm(axis)) - 1.0) > 1e-9:
            self._fail(
                "conveyor.axis",
                f"the axis {brief(arc.get('axis'))} is not a unit vector "
                f"(its length is {float(np.linalg.norm(axis)):.6g})",
                "give a unit axis, e.g. [0, 0, 1]",
            )
        given = [key for key in ("speed", "rate") if arc.get(key) is not None]
        if not given:
            self._fail(
                "conveyor.speed",
                "an arc conveyor needs one of speed [m/s] or rate [rad/s]",
                "give speed (tangential, at the part) or rate (about the axis)",
            )
        for key in given:
            value = arc[key]
            if not is_number(value) or not 0.0 < float(value) < math.inf:
                self._fail(
                    f"conveyor.{key}",
                    f"must be a number > 0, got {brief(value)}",
                    "give a positive number",
                )
        offset = self.part_start - center
        radius = float(np.linalg.norm(offset - (offset @ axis) * axis))
        if radius < GEOMETRY_TOLERANCE:
            self._fail(
                "conveyor.center",
                f"the part starts on the arc's axis (radius {radius:.3g} m): it would not move",
                "put the centre and axis where the part turns about them",
            )
        rate = float(arc["rate"]) if "rate" in given else float(arc["speed"]) / radius
        if len(given) == 2 and abs(float(arc["speed"]) - rate * radius) > 1e-9 * rate * radius:
            self._fail(
                "conveyor.speed",
                f"speed {arc['speed']!r} m/s and rate {arc['rate']!r} rad/s disagree at the "
                f"part's radius {radius:.6g} m",
                "give one of speed or rate",
            )
        resolved = {"center": center, "axis": axis, "rate": rate, "speed": rate * radius}
        object.__setattr__(self, "belt_arc", resolved)

    def _check_line(self) -> None:
        if self.hand_path is not None and not isinstance(self.line, Line):
            self._check_path()
            return
        delta = self.hand_end - self.hand_start
        if np.linalg.norm(delta) < GEOMETRY_TOLERANCE:
            self._fail(
                "hand.end",
                "the line has zero length: hand.end equals hand.start",
                "give a distinct end of the tracking line",
            )
        free = [i for i in range(3) if i not in self.robot.task_rows]
        for i in free:
            if abs(delta[i]) > GEOMETRY_TOLERANCE:
                self._fail(
                    "hand.end",
                    f"the line moves along {'xyz'[i]} by {delta[i]:.3g} m, "
                    f"which task {self.robot.task!r} does not control",
                    f"keep hand.end {'xyz'[i]} equal to hand.start's",
                )
        problem = None if self.orientation is None else unit_norm_problem(self.orientation)
        if problem:
            self._fail("hand.orientation", problem, "give a unit quaternion [x, y, z, w]")
        self._check_orientation()

    def _check_orientation(self) -> None:
        """A task that holds the hand's orientation needs one: given, or the tip's at q0."""
        needs_rotation = self.robot.task_rows[-1] >= 3
        if needs_rotation and self.orientation is None and (self.q0 is None or self.seed_is_auto):
            self._fail(
                "robot.q0" if self.q0 is None else "hand.orientation",
                f"task {self.robot.task!r} holds the hand orientation, "
                "but neither hand.orientation nor a robot.q0 posture is given",
                "give robot.q0 (the orientation at q0 is used) or hand.orientation",
            )

    def _check_path(self) -> None:
        """A curved path keeps to the coordinates the task controls."""
        free = [i for i in range(3) if i not in self.robot.task_rows]
        points = self.line.point(np.linspace(0.0, 1.0, 1001))
        for i in free:
            move = float(np.max(np.abs(points[:, i] - self.hand_start[i])))
            if move > GEOMETRY_TOLERANCE:
                self._fail(
                    "hand.path",
                    f"the path moves along {'xyz'[i]} by up to {move:.3g} m, which task "
                    f"{self.robot.task!r} does not control",
                    f"keep the path in the plane {'xyz'[i]} = {self.hand_start[i]:.6g}",
                )
        self._check_orientation()

    def _check_belt(self) -> None:
        if self.belt_arc is not None or not isinstance(self.line, Line):
            self._check_ride()
            return
        _ = self.conveyor  # it names the missing key where there is none
        speed = self.belt_speed
        if speed <= 0:
            self._fail(
                "conveyor.velocity",
                "the belt does not move",
                "give a nonzero belt velocity along the line",
            )
        direction = self.line.direction
        cosine = float(np.clip(self.belt_velocity @ direction / speed, -1, 1))
        angle = math.acos(cosine)
        if angle > GEOMETRY_TOLERANCE:
            self._fail(
                "conveyor.velocity",
                f"the belt runs at {math.degrees(angle):.4g} deg to the hand line",
                "make the belt velocity point from hand.start to hand.end",
            )
        offset = self.hand_start - self.part_start
        distance = float(np.linalg.norm(offset - (offset @ direction) * direction))
        if distance > GEOMETRY_TOLERANCE:
            self._fail(
                "conveyor.part_start",
                f"the part's path misses hand.start by {distance:.4g} m",
                "put the part on the line through hand.start along the belt",
            )
        if self.part_offset >= 1.0:
            self._fail(
                "conveyor.part_start",
                "the part starts at or past the end of the line, so there is no window",
                "start the part upstream of hand.end",
            )

    def _check_ride(self) -> None:
        """The hand's path rides on the conveyor from some r_b to its end (docs/design.md §17)."""
        _ = self.conveyor  # it names the missing key where there is none
        if self.belt_speed <= 0:
            self._fail("conveyor.velocity", "the belt does not move", "give a moving belt")
        if self.part_offset >= 1.0:
            self._fail(
                "conveyor.part_start",
                "the part starts at or past the end of the hand's path, so there is no window",
                "start the part upstream of the path's end",
            )

    @functools.cached_property
    def _ride(self) -> tuple[float, float, float]:
        """Where the hand's path rides on the conveyor: ``(r_b, σ_b, dσ/dr)``.

        r_b is where the ride begins (0 for a path on the conveyor throughout), σ_b the
        conveyor's coordinate there (:meth:`Conveyor.coordinate`; on an arc, the part
        starts within half a turn of it, ahead or behind), and dσ/dr [m] the
        constant rate at which σ grows with r along the ride. The part then has the path
        coordinate x̃1(t) = r_b + (σ_p(t) - σ_b) / (dσ/dr).

        Raises:
            InvalidScenario: the path does not end riding on the conveyor, the way the part
                travels and at its pace.
        """
        conveyor, path = self.conveyor, self.line
        key = "hand.path" if self.hand_path is not None else "hand.end"
        fix = "end the hand's path along the conveyor, the way the part travels"
        r = np.linspace(0.0, 1.0, RIDE_SAMPLES)
        points = path.point(r)
        on = conveyor.miss(points) <= GEOMETRY_TOLERANCE
        if not on[-1]:
            self._fail(key, "the hand's path does not end on the conveyor", fix)
        first = len(on) - int(np.argmin(on[::-1])) if not on.all() else 0
        sigma = conveyor.coordinate(points[first:])
        if conveyor.kind == "arc":  # past half a turn from the part's start: go on round
            sigma = conveyor.radius * np.unwrap(sigma / conveyor.radius)
        slope = (sigma[-1] - sigma[0]) / (1.0 - r[first]) if first < len(r) - 1 else 0.0
        if slope <= 0.0:
            self._fail(key, "the hand's path rides on the conveyor against the part's travel", fix)
        drift = np.abs(sigma - (sigma[0] + slope * (r[first:] - r[first])))
        if float(drift.max()) > GEOMETRY_TOLERANCE * max(1.0, slope):
            self._fail(
                key,
                "the hand's path does not keep pace with the conveyor along the ride (its "
                "speed along the path changes there)",
                "ride along one line or arc of the conveyor",
            )
        return float(r[first]), float(sigma[0]), float(slope)

    @property
    def ride_start(self) -> float:
        """r_b, where the hand's path begins to ride on the conveyor.

        The catch is at or after it: 0 on the straight line, where the part's path is the
        hand's throughout.
        """
        if not self.tracks_part or self.is_straight:
            return 0.0
        return self._ride[0]

    @functools.cached_property
    def conveyor(self) -> Conveyor:
        """The conveyor that carries the part (:class:`dpct.model.conveyor.Conveyor`).

        Raises:
            InvalidScenario: the scenario has no conveyor (a traverse may have none).
        """
        velocity = self.belt_velocity
        if self.part_start is None or (self.belt_arc is None and velocity is None):
            self._fail(
                "conveyor.velocity" if velocity is None else "conveyor.part_start",
                f"missing, but objective '{self.objective}' needs the conveyor",
                "give [conveyor] velocity and part_start, or use objective kind 'time'",
            )
        if self.belt_arc is not None:
            arc = self.belt_arc
            return Conveyor(
                "arc", self.part_start, center=arc["center"], axis=arc["axis"], rate=arc["rate"]
            )
        assert velocity is not None  # a straight belt's, checked above
        return Conveyor("line", self.part_start, velocity)

    def _check_belt_speed(self) -> None:
        """Refuse a belt slower than :attr:`slowest_belt` (docs/design.md §2.8)."""
        speed, tolerance, slowest = self.belt_speed, self.settle_velocity_tol, self.slowest_belt
        if speed < tolerance:
            self._fail(
                "conveyor.velocity",
                f"the belt speed {speed:.3g} m/s is below {tolerance:.3g} m/s, the settling "
                "velocity tolerance, so a hand standing still would count as moving with the "
                "part",
                f"give a belt of at least {slowest:.3g} m/s, or a smaller "
                "output.settle_velocity_tol",
            )
        rate = self.check_rate
        if speed < slowest:
            travel = (1.0 - self.part_offset) * self.line.length
            high_rate = rate > CHECK_RATE or self.check == "nodes"
            # a rate above the samples' own 1 kHz is to blame when the belt would do at 1 kHz
            blame_rate = high_rate and self.window * CHECK_RATE <= MAX_CHECKED_SAMPLES
            self._fail(
                "output.rate" if blame_rate else "conveyor.velocity",
                f"the belt speed {speed:.3g} m/s is below {slowest:.3g} m/s, at which the "
                f"part takes {MAX_CHECKED_SAMPLES / rate:.4g} s to cover the {travel:.3g} m "
                f"to hand.end: {MAX_CHECKED_SAMPLES:.0e} samples at {rate:.4g} Hz, the most "
                "a plan is checked on",
                f"give a belt of at least {slowest:.3g} m/s, or start the part closer to "
                "hand.end" + (", or lower output.rate" if high_rate else ""),
            )

    # ---------------------------------------------------------------- derived quantities

    @property
    def rotation(self) -> np.ndarray:
        """Fixed hand orientation as a rotation matrix (3, 3)."""
        if self.orientation is not None:
            x, y, z, w = self.orientation
            return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
        if self.seed is not None:
            return self.robot.tip_placement(self.seed).rotation
        return np.eye(3)

    @property
    def seed_is_auto(self) -> bool:
        """Whether q0 is ``"auto"``, still to be resolved to an IK branch."""
        return isinstance(self.q0, str)

    @functools.cached_property
    def line(self) -> Line:
        """The hand's tracking line."""
        return Line(self.hand_start, self.hand_end, self.rotation)

    @property
    def tracks_part(self) -> bool:
        """Whether the objective has a part on a belt (``"tracking"`` or ``"catch"``)."""
        return self.objective != "time"

    @property
    def edge_cost(self) -> str:
        """The DP's edge cost, resolved: ``"paper"`` or ``"integral"`` (see ``cost``)."""
        if self.cost is not None:
            return self.cost
        return "integral" if self.timing == "state" else "paper"

    @property
    def check_rate(self) -> float:
        """The rate the limits are checked at [Hz].

        max(output rate, 1 kHz) on the samples (``check = "samples"``), the output rate on
        the nodes.
        """
        return max(self.rate, CHECK_RATE) if self.check == "samples" else self.rate

    @property
    def slowest_belt(self) -> float:
        """The slowest belt this scenario accepts [m/s] (docs/design.md §2.8).

        The larger of the settling velocity tolerance, below which a hand at rest would
        count as moving with the part, and the speed at which the part's travel to hand.end
        lasts :data:`MAX_CHECKED_SAMPLES` samples at the check rate. 0 for ``objective =
        "time"``, which has no part and ignores the belt.
        """
        if not self.tracks_part:
            return 0.0
        travel = (1.0 - self.part_offset) * self.line.length
        return max(self.settle_velocity_tol, travel * self.check_rate / MAX_CHECKED_SAMPLES)

    @property
    def part_speed(self) -> float:
        """x̃2 = |v_b| / L, the part's path speed (eq. 18) [1/s]; 0 without a belt.

        Along a curved path or conveyor, the belt speed over dσ/dr (:attr:`_ride`).
        """
        if self.is_straight or not self.tracks_part:
            return self.belt_speed / self.line.length
        return self.belt_speed / self._ride[2]

    @property
    def belt_speed(self) -> float:
        """|v_b|, the belt's speed [m/s] (an arc's ω ρ, at the part); 0 without a belt."""
        if self.belt_arc is not None:
            return float(self.belt_arc["speed"])
        return 0.0 if self.belt_velocity is None else float(np.linalg.norm(self.belt_velocity))

    @property
    def is_straight(self) -> bool:
        """The paper's case: a straight belt under the hand's straight line."""
        return self.belt_arc is None and isinstance(self.line, Line)

    @property
    def seed(self) -> np.ndarray | None:
        """q0 as the IK seed (n,) [rad]: None when it is not given or still ``"auto"``."""
        return self.q0 if isinstance(self.q0, np.ndarray) else None

    @property
    def part_offset(self) -> float:
        """x̃1(t0), the part's path coordinate at t0 (eq. 17); negative when behind the hand."""
        line = self.line
        if self.is_straight:
            return float((self.part_start - self.hand_start) @ line.direction) / line.length
        start, sigma, slope = self._ride
        return start - sigma / slope  # the part is at σ = 0 at t0

    @property
    def window(self) -> float:
        """The window tf - t0 = (1 - x̃1(t0)) / x̃2: until the part reaches the end [s]."""
        return (1.0 - self.part_offset) / self.part_speed

    def part_position(self, t: ArrayLike) -> np.ndarray:
        """x_p(t) for times t [s] from t0, shape (..., 3) [m].

        x_p(t0) + v_b t on a straight belt; on an arc, turned about its axis at its rate.
        """
        t = np.asarray(t, dtype=float)
        if self.belt_arc is not None:
            return self.conveyor.position(t)
        return self.part_start + t[..., None] * self.belt_velocity

    def part_velocity(self, t: ArrayLike) -> np.ndarray:
        """ẋ_p(t) for times t [s] from t0, shape (..., 3) [m/s]: v_b, or on an arc ω a × r."""
        return self.conveyor.part_velocity(t)

    def replace(self, **changes) -> Scenario:
        """Return a validated copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    # ---------------------------------------------------------------- I/O

    def to_dict(self) -> dict:
        """The resolved inputs, every default filled in, as plain JSON types."""
        limits: dict[str, Any] = {}
        for kind in NAMES:
            lo, hi = self.robot.limits.bounds(kind)
            limits[kind] = {"min": _json_list(lo), "max": _json_list(hi)}
        limits["check"] = self.check
        q0 = self.q0 if self.seed_is_auto else _json_list(self.q0)
        robot: dict[str, Any] = {"tip": self.robot.tip, "task": self.robot.task, "q0": q0}
        if self.robot.urdf is not None:
            robot["urdf"] = str(self.robot.urdf)
        robot["source"] = self.robot.source
        return {
            "robot": robot,
            "conveyor": (
                {
                    "velocity": _json_list(self.belt_velocity),
                    "part_start": _json_list(self.part_start),
                }
                if self.belt_arc is None
                else {
                    "kind": "arc",
                    "part_start": _json_list(self.part_start),
                    **{
                        k: _json_list(v) if k in ("center", "axis") else v
                        for k, v in self.belt_arc.items()
                    },
                }
            )
            | ({"profile": self.belt_profile.to_list()} if self.belt_profile is not None else {}),
            "hand": {
                "start": _json_list(self.hand_start),
                "end": _json_list(self.hand_end),
                "orientation": _json_list(
                    self.orientation if self.orientation is not None else _quaternion(self.rotation)
                ),
                **({"path": list(self.hand_path)} if self.hand_path is not None else {}),
            },
            "limits": limits,
            "grid": {
                "n1": self.n1,
                "n2": self.n2,
                "x2_max": self.x2_max,
                "jerk_method": self.jerk_method,
                "timing": self.timing,
            },
            "objective": {"kind": self.objective}
            | ({"cost": self.edge_cost} if self.objective == "tracking" else {}),
            "output": {
                "rate": self.rate,
                "settle_position_tol": self.settle_position_tol,
                "settle_velocity_tol": self.settle_velocity_tol,
            },
            "simulation": dataclasses.asdict(self.simulation),
        }

    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> Scenario:
        """Load and validate a scenario file (docs/design.md §4).

        Paths inside the file are relative to the file.

        Raises:
            InvalidScenario: the file is missing, not TOML, or has a bad key or value.
            RobotLoadError, FrameNotFound, UnsupportedRobot, TaskMismatch: from the robot.
        """
        path = Path(path)
        data = read_toml(path, "scenario file")
        return cls.from_dict(data, base=path.parent, source=str(path))

    @classmethod
    def from_dict(cls, data: dict, base: str | os.PathLike = ".", source: str = "<dict>"):
        """Build a scenario from the TOML schema as a dict; see :meth:`from_toml`."""
        reader = _Reader(data, source)
        for key in data:
            if key not in _SECTIONS:
                raise InvalidScenario(key, "unknown section", "remove it or fix its name", source)
        tables = {}
        for name, keys in _SECTIONS.items():
            tables[name] = reader.table(name, required=name in ("robot", "hand"))
            if name != "limits":
                reader.keys(name, tables[name], keys)
        robot_table, conveyor, hand = tables["robot"], tables["conveyor"], tables["hand"]
        try:
            robot = _load_robot(reader, robot_table, Path(base), source)
        except TaskMismatch as e:
            if e.n_joints <= e.task_size:
                raise
            raise _measured_locks(e, reader, robot_table, hand, Path(base), source) from None
        robot = robot.with_limits(**_limits(reader, robot.n))
        defaults = {f.name: f.default for f in dataclasses.fields(cls)}
        sim_defaults = dataclasses.asdict(SimulationSettings())

        def get(section: str, key: str, default, kind: type = float):
            value = tables[section].get(key, default)
            if value is None:
                return None
            key = f"{section}.{key}"
            return reader.number(key, value) if kind is float else reader.value(key, value, kind)

        sim_types = {"integrator": str, "block": int, "corrections": int}
        # a path's last segment ends it: hand.end is then optional
        end: Any = (
            hand.get("end") if "path" in hand else reader.required("hand.end", hand.get("end"))
        )
        settings = SimulationSettings(
            **{k: get("simulation", k, v, sim_types.get(k, float)) for k, v in sim_defaults.items()}
        )
        return cls(
            robot=robot,
            hand_start=reader.required("hand.start", hand.get("start")),
            hand_end=end,
            hand_path=hand.get("path"),
            belt_velocity=conveyor.get("velocity"),
            part_start=conveyor.get("part_start"),
            belt_arc=_belt_arc(reader, conveyor),
            belt_profile=conveyor.get("profile"),
            q0=robot_table.get("q0"),
            orientation=hand.get("orientation"),
            objective=get("objective", "kind", "tracking", str),
            cost=get("objective", "cost", None, str),
            n1=get("grid", "n1", defaults["n1"], int),
            n2=get("grid", "n2", defaults["n2"], int),
            x2_max=get("grid", "x2_max", None),
            jerk_method=get("grid", "jerk_method", defaults["jerk_method"], str),
            timing=get("grid", "timing", defaults["timing"], str),
            check=get("limits", "check", defaults["check"], str),
            rate=get("output", "rate", defaults["rate"]),
            settle_position_tol=get(
                "output", "settle_position_tol", defaults["settle_position_tol"]
            ),
            settle_velocity_tol=get(
                "output", "settle_velocity_tol", defaults["settle_velocity_tol"]
            ),
            simulation=settings,
            source=source,
        )


# -------------------------------------------------------------------- helpers


def read_toml(path: Path, what: str) -> dict:
    """The table of a TOML file; a missing, unreadable or malformed file is InvalidScenario.

    Args:
        path: the file.
        what: what the file is, for the message, e.g. ``"scenario file"``.
    """
    source = str(path)
    try:
        with path.open("rb") as handle:
            return tomllib.load(handle)
    except tomllib.TOMLDecodeError as e:
        raise InvalidScenario("<file>", f"not valid TOML: {e}", "fix the syntax", source) from e
    except (FileNotFoundError, NotADirectoryError) as e:
        missing = f"the {what} does not exist"
        raise InvalidScenario("<file>", missing, "check the path", source) from e
    except (OSError, UnicodeDecodeError) as e:  # a directory, a name too long, no permission
        reason = e.strerror if isinstance(e, OSError) and e.strerror else e
        raise InvalidScenario(
            "<file>", f"cannot read the file: {reason}", "check the path", source
        ) from e


def _numeric_list(value) -> bool:
    if isinstance(value, np.ndarray):
        return value.dtype.kind in "fiu"
    return isinstance(value, list | tuple) and all(is_number(v) for v in value)


def _belt_arc(reader: _Reader, conveyor: dict) -> dict | None:
    """``[conveyor] kind = "arc"``'s keys (center, axis, speed or rate), or None for a line."""
    kind = conveyor.get("kind", "line")
    if kind not in ("line", "arc"):
        reader.fail("conveyor.kind", f"unknown conveyor {kind!r}", 'use "line" or "arc"')
    arc_keys = ("center", "axis", "speed", "rate")
    if kind == "line":
        for key in arc_keys:
            if key in conveyor:
                reader.fail(
                    f"conveyor.{key}", 'a key of kind = "arc"', 'add kind = "arc", or remove it'
                )
        return None
    return {key: conveyor[key] for key in arc_keys if key in conveyor}


@functools.lru_cache(maxsize=64)
def _hand_path(start: bytes, rotation: bytes, segments: str) -> HandPath:
    """The hand's path from its start, orientation and segments, built once per set of them.

    A scenario's copies (``replace``: another objective, grid or belt) keep their path, which
    takes milliseconds to fit; the arguments are hashable forms of the arrays and of the
    segments' ``repr`` (plain lists and numbers, :func:`_plain`).
    """
    return HandPath.from_segments(
        np.frombuffer(start),
        np.frombuffer(rotation).reshape(3, 3),
        list(ast.literal_eval(segments)),
    )


def _plain(value):
    """A segment's value with arrays as nested lists of floats, so that segments compare."""
    if isinstance(value, list | tuple | np.ndarray):
        try:
            return np.asarray(value, dtype=float).tolist()
        except (TypeError, ValueError):  # the path's own checks name what is wrong
            return value
    return value


def _json_list(value):
    if value is None:
        return None
    # JSON has no infinity: a disabled bound is null.
    return [float(v) if math.isfinite(v) else None for v in np.asarray(value, float)]


def _quaternion(rotation: np.ndarray) -> np.ndarray:
    quat = pin.Quaternion(rotation)
    return np.array([quat.x, quat.y, quat.z, quat.w])


def brief(value) -> str:
    """Return the repr of a value, cut short: TOML integers can have any number of digits."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _floats(value) -> np.ndarray | None:
    """The value as a float array, or None if a number is too large for a float."""
    try:
        return np.array(value, dtype=float)
    except OverflowError:
        return None


def _positive(key: str, value, source: str | None = None) -> None:
    number = _floats(value) if is_number(value) else None
    if number is None or not (np.isfinite(number) and number > 0):
        raise InvalidScenario(
            key,
            f"must be a finite number > 0, got {brief(value)}",
            "give a positive number",
            source,
        )


def check_count(
    key: str, value, minimum: int = 1, source: str | None = None, maximum: int = MAX_GRID
) -> None:
    """Refuse a value of ``key`` that is not an integer in [minimum, maximum].

    Raises:
        InvalidScenario: naming ``key``.
    """
    if not (is_count(value) and minimum <= value <= maximum):
        raise InvalidScenario(
            key,
            f"must be an integer in [{minimum}, {maximum}], got {brief(value)}",
            f"give an integer from {minimum} to {maximum}",
            source,
        )


class _Reader:
    """Typed access to the TOML tables, raising InvalidScenario that names the key."""

    def __init__(self, data: dict, source: str) -> None:
        self.data = data
        self.source = source

    def fail(self, key: str, what: str, fix: str) -> NoReturn:
        raise InvalidScenario(key, what, fix, self.source)

    def table(self, name: str, required: bool = False) -> dict:
        value = self.data.get(name)
        if value is None:
            if required:
                self.fail(name, f"the [{name}] section is missing", f"add a [{name}] section")
            return {}
        if not isinstance(value, dict):
            self.fail(name, f"must be a table, got {value!r}", f"write it as [{name}]")
        return value

    def keys(self, name: str, table: dict, allowed: set[str]) -> None:
        for key in table:
            if key not in allowed:
                self.fail(
                    f"{name}.{key}",
                    "unknown key",
                    f"remove it; [{name}] takes {', '.join(sorted(allowed))}",
                )

    def value(self, key: str, value, kind: type):
        if not isinstance(value, kind) or isinstance(value, bool):
            self.fail(
                key,
                f"must be of type {kind.__name__}, got {value!r}",
                f"give {'an' if kind.__name__[0] in 'aeiou' else 'a'} {kind.__name__}",
            )
        return value

    def number(self, key: str, value) -> float:
        number = _floats(value) if is_number(value) else None
        if number is None:
            self.fail(
                key, f"must be a number of float range, got {brief(value)}", "give a finite number"
            )
        return float(number)

    def required(self, key: str, value):
        if value is None:
            self.fail(key, "missing", f"give {key}")
        return value


def _measured_locks(e, reader: _Reader, table: dict, hand: dict, base: Path, source: str):
    """The arm's TaskMismatch, with the joint to lock measured along the file's line.

    Each candidate is locked in turn and the ``q0 = "auto"`` branch search follows the line
    (:func:`dpct.model.seeds.rank_locks`); the best is proposed, with the figures. Without a
    line and an orientation to hold (``hand.orientation``, or the tip's at a ``q0`` of
    every joint), the error is the unmeasured one.
    """
    from dpct.model.seeds import rank_locks

    start, end = hand.get("start"), hand.get("end")
    orientation = hand.get("orientation")
    lock = table.get("lock", {})
    model = _full_model(table, base)
    if model is None:
        return e
    if orientation is None and _task_size(table) > 3:
        orientation = _orientation_at(table, model, e.n_joints)
    if start is None or end is None or (orientation is None and _task_size(table) > 3):
        return e
    names = [n for n in model.names[1:] if n not in lock]

    def load(extra: dict) -> Robot:
        return _load_robot(reader, {**table, "lock": {**lock, **extra}}, base, source)

    def line(robot: Robot) -> Scenario:
        return Scenario(robot, start, end, q0="auto", orientation=orientation, objective="time")

    choices = rank_locks(load, names, e.n_joints - e.task_size, line)
    if not choices or choices[0].max_condition is None:
        return e
    best = choices[0]
    others = "; ".join(
        f"{c.joint}: "
        + (f"condition {c.max_condition:.3g}" if c.max_condition is not None else "no branch")
        for c in choices[1:4]
    )
    measured = (
        f"measured along hand.start-hand.end, each joint locked at 0: with {best.joint} "
        f"locked an IK branch follows the line at condition <= {best.max_condition:.3g}"
        + (f"; {others}" if others else "")
    )
    return TaskMismatch(e.task, e.task_size, e.n_joints, e.where, list(best.lock), measured)


def _task_size(table: dict) -> int:
    """The controlled coordinates of the file's task, 0 where it is not a valid one."""
    try:
        return len(parse_task(str(table.get("task", ""))))
    except ValueError:
        return 0


def _full_model(table: dict, base: Path):
    """The Pinocchio model of the file's URDF, every joint free; None for an example."""
    if "urdf" not in table:
        return None
    from dpct.model.robot import urdf_text

    try:
        return pin.buildModelFromXML(urdf_text(base / Path(str(table["urdf"])).expanduser()))
    except (DpctError, ValueError, RuntimeError):
        return None


def _orientation_at(table: dict, model, n: int):
    """The tip's orientation [x, y, z, w] at the file's q0 when it gives every joint."""
    q0 = table.get("q0")
    if not isinstance(q0, list) or len(q0) != model.nq or model.nq != n:
        return None
    if not all(is_number(v) for v in q0):
        return None
    tip = str(table.get("tip", ""))
    if not model.existFrame(tip):
        return None
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q0, dtype=float))
    return pin.Quaternion(data.oMf[model.getFrameId(tip)].rotation).coeffs().tolist()


def _load_robot(reader: _Reader, table: dict, base: Path, source: str) -> Robot:
    tip = reader.value("robot.tip", reader.required("robot.tip", table.get("tip")), str)
    task = reader.value("robot.task", reader.required("robot.task", table.get("task")), str)
    try:
        parse_task(task)
    except ValueError as e:
        reader.fail("robot.task", str(e), 'e.g. task = "xy", "xyz" or "pose"')
    if ("urdf" in table) == ("example" in table):
        reader.fail(
            "robot.urdf",
            "give exactly one of robot.urdf and robot.example",
            'e.g. urdf = "robots/planar2.urdf" or example = "ur5"',
        )
    lock = table.get("lock", {})
    if not isinstance(lock, dict):
        reader.fail(
            "robot.lock",
            f"must be a table of joint = value, got {brief(lock)}",
            "e.g. lock = { finger_joint1 = 0.0 }",
        )
    tcp = table.get("tcp")
    if "example" in table:
        name = reader.value("robot.example", table["example"], str)
        load = partial(Robot.from_example, name, tip, task, lock, tcp)
    else:
        urdf = Path(reader.value("robot.urdf", table["urdf"], str)).expanduser()
        try:
            missing = not (base / urdf).exists()
        except OSError:  # a name too long: Robot.from_urdf says so
            missing = False
        if missing:
            raise RobotLoadError(
                str(base / urdf),
                f"the URDF file does not exist (robot.urdf in {source})",
                f"paths in a scenario file are relative to its own folder, {base}: fix robot.urdf",
            )
        dirs = table.get("package_dirs", [])
        if not isinstance(dirs, list) or not all(isinstance(d, str) for d in dirs):
            reader.fail(
                "robot.package_dirs",
                "must be a list of directory paths",
                'e.g. package_dirs = ["../ros_ws/src"], the folders that contain the '
                "package folders",
            )
        load = partial(
            Robot.from_urdf, base / urdf, tip, task, [str(base / d) for d in dirs], lock, tcp
        )
    try:
        return load()
    except InvalidScenario as e:  # robot.lock and robot.tcp are keys of this file, not the URDF's
        raise InvalidScenario(e.key, e.what, e.fix, source) from e


def _limits(reader: _Reader, n: int) -> dict:
    """The [limits] overrides as ``Limits.replace`` arguments."""
    table = reader.table("limits")
    reader.keys("limits", table, {*NAMES, "check"})
    overrides: dict[str, Any] = {}
    for kind, value in table.items():
        if kind == "check":
            continue  # where the limits hold, not a limit: read with the scenario's fields
        key = f"limits.{kind}"
        if isinstance(value, dict):
            reader.keys(key, value, {"min", "max"})
            if "min" not in value or "max" not in value:
                reader.fail(
                    key,
                    "a {min, max} limit needs both min and max",
                    "give min = [...] and max = [...]",
                )
            lo = _limit_vector(reader, f"{key}.min", value["min"], n)
            hi = _limit_vector(reader, f"{key}.max", value["max"], n)
            if np.any(lo >= hi):
                reader.fail(
                    key,
                    f"min must be below max, got min = {value['min']}, max = {value['max']}",
                    "give each joint's min below its max",
                )
            overrides[kind] = (lo, hi)
        else:
            limit = named(kind)
            if not limit.symmetric:
                reader.fail(
                    key,
                    f"{kind} limits must be given as {{min = [...], max = [...]}}",
                    f"give min = [...] and max = [...] [{limit.unit} or {limit.prismatic_unit}]",
                )
            hi = _limit_vector(reader, key, value, n)
            if np.any(hi <= 0):
                reader.fail(
                    key,
                    f"must be > 0 (a symmetric bound |value| <= limit), got {value}",
                    "give positive limits, or inf to disable one",
                )
            overrides[kind] = hi
    return overrides


def _limit_vector(reader: _Reader, key: str, value, n: int) -> np.ndarray:
    if not _numeric_list(value) or len(value) != n:
        reader.fail(
            key, f"must be a list of {n} numbers (one per joint), got {value!r}", "fix its shape"
        )
    array = _floats(value)
    if array is None:
        reader.fail(
            key,
            f"has a number too large for a float: {brief(value)}",
            "give a finite number, or inf to disable the limit",
        )
    if np.any(np.isnan(array)):
        reader.fail(key, f"contains NaN: {value!r}", "give a number, or inf to disable")
    return array
