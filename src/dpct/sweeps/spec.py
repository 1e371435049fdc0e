"""The sweep file: a base scenario and the axes to vary over it (``dpct sweep``).

A sweep is the full cartesian product of its axes. Each point is the base scenario with the
axes' values applied by :meth:`SweepSpec.scenario`. The file is TOML::

    base = "paper_case2.toml"            # the base scenario, relative to this file

    [axes]                               # in this order; the first axis varies slowest
    belt_speed = {start = 0.05, stop = 0.3, num = 6}     # [m/s]
    part_offset = {start = 0.05, stop = 0.3, step = 0.05} # [m]
    torque_scale = [0.8, 1.0]            # a list of values

Every value is validated when the spec is made; a bad one raises
:class:`~dpct.errors.InvalidScenario` naming its key, e.g. ``axes.belt_speed.num``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import pickle
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from dpct._version import __version__
from dpct.errors import InvalidScenario
from dpct.limit_kinds import KINDS, named
from dpct.model.scenario import MAX_EDGES, Scenario, brief, check_count, read_toml
from dpct.numbers import is_count, is_number

#: The kinds of limit a sweep's axes set or scale, by name: those a symmetric bound gives.
LIMIT_AXES = tuple(kind.name for kind in KINDS if kind.symmetric)
#: Largest number of points in one sweep.
MAX_POINTS = 100_000
#: Every axis, with its unit and what it changes in the base scenario.
AXES = {
    "belt_speed": ("m/s", "belt speed |v_b|, along the line's direction"),
    "part_offset": ("m", "distance of the part upstream of hand.start at t0"),
    **{
        f"line_{c}": ("m", f"translation of the line (hand and part) along world {c}")
        for c in "xyz"
    },
    **{f"base_{c}": ("m", f"translation of the robot base along world {c}") for c in "xyz"},
    **{f"{k}_scale": ("", f"factor on every joint's {k} limits") for k in LIMIT_AXES},
    **{k: ("per joint", f"symmetric {k} limits, one list per point") for k in LIMIT_AXES},
    "n1": ("", "grid columns"),
    "n2": ("", "grid rows"),
    "objective_kind": ("", 'the objective, "tracking" or "catch"'),
}
#: The axes whose values are strings; every other axis takes numbers.
TEXT_AXES = {"objective_kind": ("tracking", "catch")}
_RANGE_KEYS = {"start", "stop", "num", "step"}
_TRANSLATIONS = {f"{kind}_{c}" for kind in ("line", "base") for c in "xyz"}


@dataclass(frozen=True, eq=False)
class Axis:
    """One axis of a sweep: a name of :data:`AXES` and its values, in order.

    Attributes:
        name: the axis, e.g. ``"belt_speed"``.
        values: its values: floats, ints for ``n1`` and ``n2``, or tuples of n floats for the
            per-joint limit axes (``torque``, ``velocity``, ...).
    """

    name: str
    values: tuple

    @property
    def unit(self) -> str:
        """The unit of the values, e.g. ``"m/s"`` ("" when dimensionless)."""
        return named(self.name).unit if self.is_vector else AXES[self.name][0]

    @property
    def label(self) -> str:
        """The axis name with its unit, for plots, e.g. ``"belt_speed [m/s]"``."""
        return f"{self.name} [{self.unit}]" if self.unit else self.name

    @property
    def is_vector(self) -> bool:
        """Whether each value is a per-joint list."""
        return self.name in LIMIT_AXES

    @property
    def is_text(self) -> bool:
        """Whether each value is a string (:data:`TEXT_AXES`)."""
        return self.name in TEXT_AXES

    def format(self, value) -> str:
        """A short text for one value, e.g. ``"0.15"``, ``"[0.2, 0.21]"`` or ``"catch"``."""
        if self.is_text:
            return str(value)
        if self.is_vector:
            return "[" + ", ".join(f"{v:g}" for v in value) + "]"
        return f"{value:g}"


@dataclass(frozen=True, eq=False)
class SweepSpec:
    """A design sweep: a base scenario and the axes whose cartesian product is planned.

    Point ``i`` is the ``i``-th element of the product in row-major order (the first axis
    varies slowest), so a point's index is stable as long as the axes do not change.

    How the axes change the base scenario (:meth:`scenario`), with u the unit vector of the
    line, from hand.start to hand.end:

    - ``belt_speed`` v [m/s]: the belt velocity becomes v u.
    - ``part_offset`` d [m]: the part starts d upstream of the hand, part_start =
      hand.start − d u (after any translation). The base paper case has d = 0.1 m. A negative
      d puts the part already on the line, ahead of the hand; d must exceed −L. This is a
      distance in metres, positive upstream; it is not :attr:`Scenario.part_offset
      <dpct.model.scenario.Scenario.part_offset>`, the dimensionless path coordinate x̃1(t0) of
      eq. 17, which is −d / L (the paper's case: d = 0.1 m on L = 0.3 m is x̃1(t0) = −1/3).
    - ``line_x``, ``line_y``, ``line_z`` [m]: the line is translated in the world: hand.start,
      hand.end and part_start move together. The arm stays where it is.
    - ``base_x``, ``base_y``, ``base_z`` [m]: the robot base is translated. Gravity is
      uniform, so this equals translating the line by the opposite vector, which is how it is
      done; both kinds may be given and add up (line − base).
    - A translation axis along a coordinate that the robot's task does not control (``line_z``
      for the task ``"xy"``) is refused: the plan could not follow it.
    - ``torque_scale``, ``velocity_scale``, ... (> 0): every joint's bounds of that kind,
      after any per-joint axis, are multiplied by the factor (a disabled bound stays so).
    - ``torque``, ``velocity``, ``acceleration``, ``jerk``: per-joint symmetric limits, one
      list of n values per point, as in the scenario's [limits] (inf disables one).
    - ``n1``, ``n2``: the grid; the largest n1 x n2 of the sweep (with the base's size for
      an axis not given) must stay within the scenario's cap on DP edges.

    Every axis is checked when the spec is made, so a bad file fails before any planning.
    What can only be seen on a point's own scenario (e.g. a window that needs too many dense
    samples) gives that point the status ``invalid`` when it is planned.

    Attributes:
        base: the base scenario.
        axes: the axes, in order; a mapping of name -> values is accepted and converted.
        source: where the sweep came from, used in messages.
    """

    base: Scenario
    axes: tuple[Axis, ...]
    source: str = "<python>"

    def __post_init__(self) -> None:
        self._check_base()
        given: Any = self.axes
        if isinstance(given, Mapping):
            given = [(name, value) for name, value in given.items()]
        else:
            if isinstance(given, Axis | str) or not isinstance(given, Iterable):
                self._fail(
                    "axes",
                    f"must be a mapping of name -> values or Axis objects, got {brief(given)}",
                    "use {name: values} or a tuple of dpct.sweeps.spec.Axis",
                )
            given = list(given)
            for axis in given:
                if not isinstance(axis, Axis):
                    self._fail(
                        "axes",
                        f"must be Axis objects, got {brief(axis)}",
                        "use dpct.sweeps.spec.Axis",
                    )
            given = [(axis.name, axis.values) for axis in given]
        if not given:
            self._fail("axes", "the sweep has no axes", "give at least one axis under [axes]")
        names = [name for name, _ in given]
        for name in names:
            if names.count(name) > 1:
                self._fail(f"axes.{name}", "the axis is given twice", "give it once")
        # New Axis objects: the caller's (frozen) ones are never changed.
        axes = tuple(
            Axis(name, _values(name, value, self.base, self.source)) for name, value in given
        )
        object.__setattr__(self, "axes", axes)
        if self.size > MAX_POINTS:
            shape = " x ".join(str(s) for s in self.shape)
            self._fail(
                "axes",
                f"the sweep has {self.size} points ({shape}), more than {MAX_POINTS}",
                "use fewer values per axis, or split the sweep into several files",
            )
        if not self.base.tracks_part:
            for name in ("belt_speed", "part_offset"):
                if name in names:
                    self._fail(
                        f"axes.{name}",
                        f"the base scenario's objective is {self.base.objective!r}, which has "
                        "no belt",
                        "use a tracking base scenario, or remove the axis",
                    )
        self._check_translations()
        self._check_grid()

    def _check_translations(self) -> None:
        """A translation along a coordinate the task does not control would change nothing."""
        robot = self.base.robot
        for name in self.names:
            kind, _, coordinate = name.partition("_")
            if name in _TRANSLATIONS and "xyz".index(coordinate) not in robot.task_rows:
                what = "line" if kind == "line" else "robot base"
                self._fail(
                    f"axes.{name}",
                    f"the task {robot.task!r} does not control {coordinate}, so the {what} "
                    "cannot move along it",
                    f"remove the axis, or use a robot task that controls {coordinate}",
                )

    def _check_grid(self) -> None:
        """Every grid of the sweep must be within the scenario's size caps (MAX_EDGES)."""
        if "n1" not in self.names and "n2" not in self.names:
            return
        n1 = max(self.axis("n1").values) if "n1" in self.names else self.base.n1
        n2 = max(self.axis("n2").values) if "n2" in self.names else self.base.n2
        edges = n1 * (n2 + 1) ** 2
        if edges > MAX_EDGES:
            key = "axes.n2" if "n2" in self.names else "axes.n1"
            self._fail(
                key,
                f"the {n1} x {n2} grid (n1 x n2) has {edges:,} edges, more than {MAX_EDGES:,}",
                "use fewer rows (n2) or columns (n1)",
            )

    def _fail(self, key: str, what: str, fix: str) -> NoReturn:
        raise InvalidScenario(key, what, fix, self.source)

    def _check_base(self) -> None:
        """A sweep moves a straight line and its belt: the base must have them."""
        if self.base.hand_path is not None or self.base.belt_arc is not None:
            self._fail(
                "base",
                "a sweep moves a straight line and its belt; this base has a [[hand.path]] "
                "or an arc conveyor, which sweeps do not vary",
                "sweep a base scenario with hand.start, hand.end and a straight belt",
            )

    # ---------------------------------------------------------------- the points

    @property
    def names(self) -> tuple[str, ...]:
        """The axis names, in order."""
        return tuple(axis.name for axis in self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        """The number of values of each axis."""
        return tuple(len(axis.values) for axis in self.axes)

    @property
    def size(self) -> int:
        """The number of points, the product of :attr:`shape`."""
        return math.prod(self.shape)

    def axis(self, name: str) -> Axis:
        """The axis of that name.

        Raises:
            KeyError: the sweep has no such axis.
        """
        for axis in self.axes:
            if axis.name == name:
                return axis
        raise KeyError(name)

    def point(self, index: int) -> dict:
        """The axis values of point ``index``, as ``{name: value}`` (row-major order)."""
        if not (isinstance(index, int | np.integer) and 0 <= index < self.size):
            raise IndexError(f"point {index!r} is not in a sweep of {self.size} points")
        index = int(index)
        positions = []
        for size in reversed(self.shape):  # the last axis varies fastest
            index, position = divmod(index, size)
            positions.append(position)
        return {
            axis.name: axis.values[position]
            for axis, position in zip(self.axes, reversed(positions), strict=True)
        }

    def points(self) -> Iterator[tuple[int, dict]]:
        """Every ``(index, values)``, in index order (see :meth:`point`)."""
        for index in range(self.size):
            yield index, self.point(index)

    def scenario(self, values: Mapping) -> Scenario:
        """The base scenario with the axis values of one point applied (see the class doc).

        Raises:
            InvalidScenario: the point's scenario is not valid, e.g. its rate makes too many
                samples.
        """
        base = self.base
        shift = np.zeros(3)
        for i, c in enumerate("xyz"):
            shift[i] = float(values.get(f"line_{c}", 0.0)) - float(values.get(f"base_{c}", 0.0))
        hand_start, hand_end = base.hand_start + shift, base.hand_end + shift
        changes: dict[str, Any] = {"hand_start": hand_start, "hand_end": hand_end}
        direction = base.line.direction
        if base.part_start is not None:
            changes["part_start"] = base.part_start + shift
        if "part_offset" in values:
            changes["part_start"] = hand_start - float(values["part_offset"]) * direction
        if "belt_speed" in values:
            changes["belt_velocity"] = float(values["belt_speed"]) * direction
        overrides: dict[str, Any] = {}
        for kind in LIMIT_AXES:
            lo, hi = base.robot.limits.bounds(kind)
            if kind in values:
                hi = np.asarray(values[kind], float)
                lo = -hi
            if f"{kind}_scale" in values:
                scale = float(values[f"{kind}_scale"])
                lo, hi = lo * scale, hi * scale
            if kind in values or f"{kind}_scale" in values:
                overrides[kind] = (lo, hi)
        # Always a new Robot: it owns a pinocchio Data, which threads must not share.
        changes["robot"] = base.robot.with_limits(**overrides)
        for name in ("n1", "n2"):
            if name in values:
                changes[name] = int(values[name])
        if "objective_kind" in values:
            changes["objective"] = values["objective_kind"]
        return base.replace(**changes)

    # ---------------------------------------------------------------- identity

    def digests(self) -> dict[str, str]:
        """Digests of what a point's result depends on: ``{"axes", "base"}``.

        The base digest covers the resolved scenario (every default filled in) and the robot
        model, not the file paths, so a moved checkout still matches.
        """
        axes = [[a.name, [list(v) if a.is_vector else v for v in a.values]] for a in self.axes]
        base = self.base.to_dict()
        base["robot"].pop("urdf", None)
        base["robot"].pop("source", None)
        base["robot"]["model"] = hashlib.sha256(pickle.dumps(self.base.robot.model)).hexdigest()
        return {"axes": _digest(axes), "base": _digest(base)}

    # ---------------------------------------------------------------- I/O

    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> SweepSpec:
        """Load and validate a sweep file; its ``base`` path is relative to the file.

        Raises:
            InvalidScenario: the file is missing, not TOML, or has a bad key or value; or the
                base scenario is invalid.
            RobotLoadError, FrameNotFound, UnsupportedRobot, TaskMismatch: from the robot.
        """
        path = Path(path)
        data = read_toml(path, "sweep file")
        return cls.from_dict(data, base=path.parent, source=str(path))

    @classmethod
    def from_dict(cls, data: dict, base: str | os.PathLike = ".", source: str = "<dict>"):
        """Build a sweep from the TOML schema as a dict; see :meth:`from_toml`.

        Args:
            data: ``{"base": path, "axes": {name: list or range}}``.
            base: the directory the base scenario's path is relative to.
            source: where the data came from, for messages.
        """
        for key in data:
            if key not in ("base", "axes"):
                raise InvalidScenario(
                    key, "unknown key", "a sweep file takes base and [axes]", source
                )
        scenario = data.get("base")
        if not isinstance(scenario, str):
            what = "missing" if scenario is None else f"must be a path, got {scenario!r}"
            raise InvalidScenario(
                "base",
                what,
                "give the base scenario, e.g. base = "
                '"paper_case2.toml" (relative to the sweep file)',
                source,
            )
        axes = data.get("axes")
        if not isinstance(axes, dict):
            what = "the [axes] section is missing" if axes is None else "must be a table"
            raise InvalidScenario(
                "axes", what, "add an [axes] section with at least one axis", source
            )
        for name in axes:
            if name not in AXES:
                raise InvalidScenario(
                    f"axes.{name}", "unknown axis", f"use one of {', '.join(AXES)}", source
                )
        base_path = Path(base) / Path(scenario).expanduser()
        if not base_path.is_file():
            raise InvalidScenario(
                "base",
                f"the base scenario {str(base_path)!r} does not exist",
                "check the path (it is relative to the sweep file)",
                source,
            )
        return cls(Scenario.from_toml(base_path), axes, source)  # type: ignore[arg-type]


# -------------------------------------------------------------------- helpers


def _digest(value) -> str:
    text = json.dumps([__version__, value], sort_keys=True, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _values(name: str, value, base: Scenario, source: str) -> tuple:  # noqa: C901 - to split (issue 32): one long validation or loop
    """Validate the values of one axis, a list or a range table; return them as a tuple."""
    key = f"axes.{name}"

    def fail(what: str, fix: str) -> NoReturn:
        raise InvalidScenario(key, what, fix, source)

    if name not in AXES:
        fail("unknown axis", f"use one of {', '.join(AXES)}")
    if name in TEXT_AXES:
        accepted = TEXT_AXES[name]
        if not isinstance(value, list | tuple) or not value:
            fail(
                f"must be a list of strings, got {brief(value)}",
                f"e.g. {name} = {list(accepted)}",
            )
        for item in value:
            if item not in accepted:
                fail(f"unknown value {brief(item)}", f"use {' or '.join(map(repr, accepted))}")
        if len(set(value)) != len(value):
            fail("the axis repeats a value", "give each value once")
        if not base.tracks_part:
            fail("the base scenario has no part to track or catch", "use a tracking base scenario")
        if base.cost is not None and "catch" in value:
            fail(
                'the base scenario sets objective.cost, which kind = "catch" does not take',
                "remove objective.cost from the base scenario",
            )
        return tuple(value)
    if isinstance(value, dict):
        if name in LIMIT_AXES:
            fail(
                "a per-joint limit axis takes a list of per-joint lists, not a range",
                f"e.g. {name} = [[0.2, 0.21], [0.3, 0.3]], or use {name}_scale for a range",
            )
        values = _range(key, value, source)
    elif isinstance(value, list | tuple | np.ndarray):
        values = list(value)
    else:
        fail(
            f"must be a list of values or a range {{start, stop, num}} or {{start, stop, "
            f"step}}, got {brief(value)}",
            "e.g. belt_speed = [0.1, 0.2] or {start = 0.1, stop = 0.3, num = 5}",
        )
    if not values:
        fail("the axis has no values", "give at least one value")
    if len(values) > MAX_POINTS:
        fail(f"the axis has {len(values)} values, more than {MAX_POINTS}", "use fewer")
    if name in LIMIT_AXES:
        n = base.robot.n
        out = []
        for item in values:
            if not (
                isinstance(item, list | tuple | np.ndarray)
                and len(item) == n
                and all(is_number(v) for v in item)
            ):
                fail(
                    f"each value must be a list of {n} numbers (one per joint), got {brief(item)}",
                    "fix its shape",
                )
            vector = tuple(float(v) for v in item)
            if any(math.isnan(v) or v <= 0 for v in vector):
                fail(
                    f"limits must be > 0 (inf disables one), got {brief(item)}",
                    "give positive limits",
                )
            out.append(vector)
        values = out
    else:
        for item in values:
            if not is_number(item):
                fail(f"values must be numbers, got {brief(item)}", "give a list of numbers")
        if name in ("n1", "n2"):
            integral = [
                v if isinstance(v, int) or not float(v).is_integer() else int(v) for v in values
            ]
            for item in integral:
                check_count(key, item, minimum=2, source=source)
            values = [int(v) for v in integral]
        else:
            values = [float(v) for v in values]
            if not all(math.isfinite(v) for v in values):
                fail("values must be finite", "give finite numbers")
            positive = name == "belt_speed" or name.endswith("_scale")
            if positive and any(v <= 0 for v in values):
                fail(f"values must be > 0, got {min(values):g}", "give positive values")
            if name == "part_offset" and base.part_start is not None:
                length = base.line.length
                if min(values) <= -length * (1 - 1e-9):
                    fail(
                        f"an offset of {min(values):g} m puts the part at or past the end of "
                        f"the {length:g} m line",
                        f"give offsets above {-length:g} m",
                    )
    if len(set(values)) != len(values):
        fail("the axis repeats a value", "give each value once")
    return tuple(values)


def _range(key: str, table: dict, source: str) -> list:  # noqa: C901 - to split (issue 32): one long validation or loop
    """The values of a range table {start, stop, num} or {start, stop, step}, stop included."""

    def fail(what: str, fix: str) -> NoReturn:
        raise InvalidScenario(key, what, fix, source)

    for name in table:
        if name not in _RANGE_KEYS:
            raise InvalidScenario(
                f"{key}.{name}",
                "unknown key",
                "a range takes start, stop and one of num, step",
                source,
            )
    for name in ("start", "stop"):
        if name not in table:
            raise InvalidScenario(
                f"{key}.{name}", "missing", "a range needs start and stop", source
            )
        value = table[name]
        if not is_number(value) or not math.isfinite(value):
            raise InvalidScenario(
                f"{key}.{name}",
                f"must be a finite number, got {brief(value)}",
                "give a finite number",
                source,
            )
    if ("num" in table) == ("step" in table):
        fail("a range needs exactly one of num and step", "e.g. {start = 0.1, stop = 0.3, num = 5}")
    start, stop = float(table["start"]), float(table["stop"])
    if "num" in table:
        num = table["num"]
        if not (is_count(num) and 1 <= num <= MAX_POINTS):
            raise InvalidScenario(
                f"{key}.num",
                f"must be an integer in [1, {MAX_POINTS}], got {brief(num)}",
                f"give an integer from 1 to {MAX_POINTS}",
                source,
            )
        if num == 1 and start != stop:
            raise InvalidScenario(
                f"{key}.num", "num = 1 with start != stop", "give num >= 2, or start = stop", source
            )
        values = np.linspace(start, stop, num)
    else:
        step = table["step"]
        if not is_number(step) or not math.isfinite(step) or step <= 0:
            raise InvalidScenario(
                f"{key}.step",
                f"must be a finite number > 0, got {brief(step)}",
                "give a positive step",
                source,
            )
        step = float(step)
        count = (stop - start) / step
        if count < 0:
            fail(f"stop = {stop:g} is below start = {start:g}", "swap them")
        if count + 1 > MAX_POINTS:
            raise InvalidScenario(
                f"{key}.step",
                f"the range has more than {MAX_POINTS} values",
                "use a larger step",
                source,
            )
        whole = round(count)
        if abs(count - whole) > 1e-9 * max(1.0, count):
            raise InvalidScenario(
                f"{key}.step",
                f"stop = {stop:g} is not start = {start:g} plus a whole number of steps "
                f"{step:g} (it would end at {start + math.floor(count) * step:.12g})",
                "give a step that divides stop - start, or use num",
                source,
            )
        values = start + step * np.arange(whole + 1.0)
    integral = all(
        is_number(table[k]) and float(table[k]).is_integer()
        for k in ("start", "stop", "step")
        if k in table
    )
    # 12 significant digits: 0.15, not the 0.15000000000000002 of float steps.
    return [round(v) if integral and "step" in table else float(f"{v:.12g}") for v in values]
