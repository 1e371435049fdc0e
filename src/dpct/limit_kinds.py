"""The kinds of joint limit, each one object with all that is particular to it.

A :class:`LimitKind` says what its limit bounds on a trajectory's samples, in which unit,
where the planner holds it and how :func:`~dpct.planning.verification.verify` checks it,
what letter marks it on a sweep map and how the plots draw it. The planner, the dense
checks, ``verify``, the tracking report, the sweeps and the plots loop over :data:`KINDS`
instead of naming kinds; a new kind is one entry there and its two fields in
:class:`~dpct.limits.Limits`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

#: A kind's torque-like rows α r̈ + β ṙ² + γ at the path's samples, each (K, n).
Rows = tuple[np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True)
class Form:
    """A quantity of a trajectory's samples that a limit bounds.

    Attributes:
        field: the :class:`~dpct.planning.trajectory.Trajectory` attribute it is taken from,
            e.g. ``"qdd"``.
        differenced: whether it is that attribute's finite difference between consecutive
            samples over their spacing, at the first sample of each pair, rather than the
            attribute itself.
    """

    field: str
    differenced: bool = False

    @property
    def label(self) -> str:
        """How a check names it: ``"dense"`` or ``"dense, d(qdd)/dt"``."""
        return f"dense, d({self.field})/dt" if self.differenced else "dense"

    def of(self, trajectory: Any) -> np.ndarray:
        """The quantity on the samples, (K, n), or (K - 1, n) when differenced.

        Args:
            trajectory: a :class:`~dpct.planning.trajectory.Trajectory`, or anything with its
                ``field`` (and its times ``t`` [s] when differenced).
        """
        values = getattr(trajectory, self.field)
        if not self.differenced:
            return values
        return np.diff(values, axis=0) / np.diff(trajectory.t)[:, None]

    def at(self, t: np.ndarray) -> np.ndarray:
        """The times of its values on samples at times t [s]: t, or t[:-1] when differenced."""
        return t[:-1] if self.differenced else t


@dataclass(frozen=True)
class Plot:
    """How the plots draw a kind: each joint's values against time, with its limits.

    Attributes:
        figure: the figure's name in :data:`dpct.output.plots.FIGURES`, e.g. ``"torques"``.
        title: the figure's title.
        symbol: the quantity's symbol on the axes, e.g. ``"τ"``.
        unit: its unit on a revolute joint as drawn, e.g. ``"rad/s²"``.
        form: which of the kind's :attr:`LimitKind.forms` is drawn.
    """

    figure: str
    title: str
    symbol: str
    unit: str
    form: int = 0


def _torque_rows(dynamics: Any) -> Rows:
    """τ = a r̈ + b ṙ² + c, eq. (12)."""
    return dynamics.a, dynamics.b, dynamics.c


def _acceleration_rows(dynamics: Any) -> Rows:
    """q̈ = f′ r̈ + f″ ṙ²."""
    slope = dynamics.path.dq
    return slope, dynamics.path.ddq, np.zeros_like(slope)


@dataclass(frozen=True)
class LimitKind:
    """One kind of joint limit.

    Attributes:
        name: its name in :class:`~dpct.limits.Limits` (``<name>_min``, ``<name>_max``),
            in a scenario's ``[limits]``, in a sweep's axes and in :class:`~dpct.Blocking`.
        unit: the unit of its bounds on a revolute joint, e.g. ``"rad/s^2"``.
        prismatic_unit: the unit on a prismatic joint, e.g. ``"m/s^2"``.
        forms: the quantities of the dense samples its bounds hold on, checked in order.
        letter: the letter that marks it on a sweep map.
        mark: what that letter means.
        colour: the letter's colour on a feasibility map.
        dp: where the DP holds it: ``"table"``, a row pair of the static edge table
            (``dpct.planning.dp``, in the order of :data:`KINDS`); ``"nodes"``, across each
            node's two segments, as the jerk (25); ``""``, not at all.
        node_form: with ``check = "nodes"``, the discrete form on the nodes that it holds in
            instead of its forms on the samples, e.g. ``"(24)"``; ``""`` for a kind held on
            the samples either way. The dense check of a kind with a node form applies only
            to a smoothed motion (``check = "samples"``).
        rate_of: the kind whose time derivative it bounds (``"acceleration"`` for the jerk),
            met by widening the smoothing window; ``""`` for none.
        rows: its torque-like rows of a :class:`~dpct.model.path_dynamics.PathDynamics` at the
            path's samples, for a kind the reachable sets hold as bounds on α r̈ + β ṙ² + γ;
            None for none.
        symmetric: whether a symmetric bound ``|value| <= limit`` may give it (a scenario's
            single list, a sweep's axis).
        plot: how the plots draw it; None for no figure of its own.
    """

    name: str
    unit: str
    prismatic_unit: str
    forms: tuple[Form, ...]
    letter: str
    mark: str
    colour: str
    dp: str = ""
    node_form: str = ""
    rate_of: str = ""
    rows: Callable[[Any], Rows] | None = None
    symmetric: bool = True
    plot: Plot | None = None

    @property
    def label(self) -> str:
        """Its name in prose, e.g. ``"torque rate"``."""
        return self.name.replace("_", " ")

    @property
    def smoothed(self) -> bool:
        """Whether its dense check applies only to a smoothed motion (``check = "samples"``)."""
        return bool(self.node_form)

    def unit_on(self, prismatic: bool = False) -> str:
        """Its unit on a revolute (rad, N m) or a prismatic (m, N) joint."""
        return self.prismatic_unit if prismatic else self.unit


TORQUE = LimitKind(
    "torque",
    "N m",
    "N",
    (Form("tau"),),
    "T",
    "torque limit",
    "#9e9ac8",
    dp="table",
    rows=_torque_rows,
    plot=Plot("torques", "Joint torques", "τ", "N m"),
)
VELOCITY = LimitKind(
    "velocity",
    "rad/s",
    "m/s",
    (Form("qd"),),
    "V",
    "velocity limit",
    "#6baed6",
    dp="table",
    plot=Plot("joint_velocities", "Joint velocities", "q̇", "rad/s"),
)
ACCELERATION = LimitKind(
    "acceleration",
    "rad/s^2",
    "m/s^2",
    (Form("qdd"),),
    "A",
    "acceleration limit",
    "#f2d35c",
    dp="table",
    node_form="(24)",
    rows=_acceleration_rows,
    plot=Plot("joint_accelerations", "Joint accelerations", "q̈", "rad/s²"),
)
JERK = LimitKind(
    "jerk",
    "rad/s^3",
    "m/s^3",
    (Form("qddd"), Form("qdd", differenced=True)),
    "J",
    "jerk limit",
    "#e7a1cf",
    dp="nodes",
    node_form="(25)",
    rate_of="acceleration",
    plot=Plot("joint_jerks", "Joint jerks, sampled", "q⁽³⁾", "rad/s³", form=1),
)
TORQUE_RATE = LimitKind(
    "torque_rate",
    "N m/s",
    "N/s",
    (Form("tau", differenced=True),),
    "Q",
    "torque rate limit",
    "#c994c7",
    node_form="nodes, d(tau)/dt",
    rate_of="torque",
)
POSITION = LimitKind(
    "position",
    "rad",
    "m",
    (Form("q"),),
    "P",
    "position limit on the line",
    "#b08d57",
    symmetric=False,
)

#: Every kind of limit, in the order they are reported.
KINDS = (TORQUE, VELOCITY, ACCELERATION, JERK, TORQUE_RATE, POSITION)
#: Their names, in the same order.
NAMES = tuple(kind.name for kind in KINDS)


def named(name: str) -> LimitKind:
    """The kind of limit called ``name``.

    Raises:
        ValueError: no kind has that name.
    """
    for kind in KINDS:
        if kind.name == name:
            return kind
    raise ValueError(f"unknown limit kind {name!r}; expected one of {NAMES}")
