"""Figures of a plan: the paper's Figs. 3–7, the phase plane, and cases overlaid.

matplotlib is imported lazily, when a figure is made. Each function takes a
:class:`~dpct.planning.plan_result.Plan` (or a :class:`~dpct.planning.trajectory.Trajectory`,
without the limits and the settling instant that only a plan knows) and returns a
``matplotlib.figure.Figure``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dpct.limit_kinds import KINDS, LimitKind, Plot
from dpct.model.line import Line

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from dpct.planning.analysis import Analysis
    from dpct.planning.plan_result import Plan
    from dpct.planning.trajectory import Trajectory
    from dpct.simulation.result import Simulation
    from dpct.simulation.tracking import TrackingRun
    from dpct.sweeps.run import SweepResult
    from dpct.sweeps.spec import SweepSpec

#: The kinds of limit with a figure of their own, by the figure's name: (kind, its plot).
_PLOTTED = {kind.plot.figure: (kind, kind.plot) for kind in KINDS if kind.plot}
#: The figures :func:`save_all` writes, by file stem.
FIGURES = ("position", "velocity", *_PLOTTED, "phase_plane")


def _pyplot():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _split(obj):
    """(plan or None, trajectory) of a Plan or a Trajectory."""
    trajectory = getattr(obj, "trajectory", None)
    return (obj, trajectory) if trajectory is not None else (None, obj)


def _along(plan, trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Hand and part position and velocity along the line, from x_h(t0) [m], [m/s].

    Along a curved hand path, the distance and speed along it: r L and ṙ L; the part's
    likewise, x̃1(t) L and x̃2 L (before the ride on the conveyor, its coordinate there).
    """
    if plan is not None and not isinstance(plan.scenario.line, Line):
        sc = plan.scenario
        length = sc.line.length
        hand, speed = trajectory.r * length, trajectory.rd * length
        if not sc.tracks_part:
            return hand, speed, None, None
        part = (sc.part_offset + sc.part_speed * trajectory.t) * length
        return hand, speed, part, np.full_like(part, sc.part_speed * length)
    if plan is not None:
        start, direction = plan.scenario.line.start, plan.scenario.line.direction
    else:
        start = trajectory.hand[0]
        span = trajectory.hand[-1] - start
        direction = span / max(np.linalg.norm(span), 1e-12)
    hand = (trajectory.hand - start) @ direction
    hand_speed = trajectory.hand_velocity @ direction
    part = part_speed = None
    if trajectory.part is not None:
        part = (trajectory.part - start) @ direction
        part_speed = trajectory.part_velocity @ direction
    return hand, hand_speed, part, part_speed


def _mark_settling(ax, plan) -> None:
    if plan is not None and plan.settling_time is not None:
        ax.axvline(plan.settling_time, color="0.3", linestyle=":", linewidth=1.2)
        ax.annotate(
            f"settled {plan.settling_time:.3f} s",
            (plan.settling_time, 0.0),
            xycoords=("data", "axes fraction"),
            xytext=(4, 6),
            textcoords="offset points",
            fontsize=8,
            color="0.3",
        )


def _title(plan, what: str) -> str:
    if plan is None:
        return what
    return f"{what} — {Path(plan.scenario.source).stem}"


def _along_line(obj, velocity: bool):
    plt = _pyplot()
    plan, traj = _split(obj)
    hand, hand_speed, part, part_speed = _along(plan, traj)
    hand, part = (hand_speed, part_speed) if velocity else (hand, part)
    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    ax.plot(traj.t, hand, label="hand", linewidth=2)
    if part is not None:
        ax.plot(traj.t, part, label="part", linestyle="--", linewidth=1.5)
    _mark_settling(ax, plan)
    label = (
        "velocity along the line [m/s]"
        if velocity
        else ("position along the line from x_h(t0) [m]")
    )
    ax.set(
        xlabel="time from t0 [s]",
        ylabel=label,
        title=_title(plan, "Velocity" if velocity else "Position"),
    )
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    return fig


def position(obj: Plan | Simulation) -> Figure:
    """Hand and part position along the line against time (paper's Fig. 3)."""
    return _along_line(obj, velocity=False)


def velocity(obj: Plan | Simulation) -> Figure:
    """Hand and part velocity along the line against time (paper's Fig. 4)."""
    return _along_line(obj, velocity=True)


def _drawn(kind: LimitKind, plot: Plot, trajectory: Trajectory) -> np.ndarray:
    """The values of a kind that its figure draws, one per sample, (K, n).

    A differenced form's last sample repeats the one before.
    """
    form = kind.forms[plot.form]
    values = form.of(trajectory)
    if not form.differenced:
        return values
    if not len(values):
        return np.zeros_like(getattr(trajectory, form.field))
    return np.vstack([values, values[-1:]])


def _per_joint(obj, figure: str):
    plt = _pyplot()
    plan, traj = _split(obj)
    kind, plot = _PLOTTED[figure]
    label, unit, what = plot.symbol, plot.unit, plot.title
    values = _drawn(kind, plot, traj)
    n = values.shape[1]
    fig, axes = plt.subplots(
        n, 1, figsize=(7, 1.2 + 1.9 * n), sharex=True, layout="constrained", squeeze=False
    )
    limits = plan.scenario.robot.limits.bounds(kind.name) if plan is not None else None
    prismatic = plan.scenario.robot.prismatic if plan is not None else (False,) * n
    for i, ax in enumerate(axes[:, 0]):
        ax.plot(traj.t, values[:, i], linewidth=1.6, label=traj.joint_names[i])
        if limits is not None:
            for bound in (limits[0][i], limits[1][i]):
                if np.isfinite(bound):
                    ax.axhline(bound, color="tab:red", linestyle="--", linewidth=1.0)
            if np.isfinite(limits[1][i]):
                ax.plot([], [], color="tab:red", linestyle="--", linewidth=1.0, label="limits")
        _mark_settling(ax, plan) if i == 0 else None
        if plan is not None and plan.settling_time is not None and i > 0:
            ax.axvline(plan.settling_time, color="0.3", linestyle=":", linewidth=1.2)
        # a prismatic joint's values are in m and its torque is a force, in N
        shown = unit.replace("N m", "N").replace("rad", "m") if prismatic[i] else unit
        ax.set_ylabel(f"{label} {traj.joint_names[i]} [{shown}]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time from t0 [s]")
    axes[0, 0].set_title(_title(plan, what))
    return fig


def torques(obj: Plan | Simulation) -> Figure:
    """Joint torques τ = RNEA(q, q̇, q̈) with their limits (paper's Fig. 5)."""
    return _per_joint(obj, "torques")


def joint_velocities(obj: Plan | Simulation) -> Figure:
    """Joint velocities with their limits (paper's Fig. 6)."""
    return _per_joint(obj, "joint_velocities")


def joint_accelerations(obj: Plan | Simulation) -> Figure:
    """Joint accelerations q̈ = f′r̈ + f″ṙ² with the acceleration limits (paper's Fig. 7).

    With ``check = "samples"`` q̈ is continuous and within its limits on every sample; with
    ``check = "nodes"`` the limits bind the discrete form (24) on the nodes, and q̈ steps at
    every node, briefly past them.
    """
    return _per_joint(obj, "joint_accelerations")


def sampled_jerk(trajectory: Trajectory) -> np.ndarray:
    """The jerk a controller receives: q̈'s differences between samples over their spacing.

    With ``check = "samples"`` it is q⃛ = f′r⃛ + 3f″ṙr̈ + f‴ṙ³ averaged over a sample; with
    ``check = "nodes"`` it also shows the steps of q̈ at the nodes, which q⃛ between them
    hides. Shape (K, n) [rad/s³]: the last sample repeats the one before.
    """
    return _drawn(*_PLOTTED["joint_jerks"], trajectory)


def joint_jerks(obj: Plan | Simulation) -> Figure:
    """Joint jerks with the jerk limits, as sampled (:func:`sampled_jerk`)."""
    return _per_joint(obj, "joint_jerks")


def phase_plane(plan: Plan, others: dict | None = None) -> Figure:
    """The x1–x2 phase plane: grid, maximum-velocity curve, DP path and the part's state.

    Args:
        plan: a :class:`~dpct.planning.plan_result.Plan` (the grid and dynamics are the plan's).
        others: more plans of the same scenario to draw beside it, by label, e.g. the
            catch (``objective = "catch"``) next to the tracking plan.
    """
    from dpct.planning.max_velocity import max_velocity_curve

    plt = _pyplot()
    grid, traj, scenario = plan.grid, plan.trajectory, plan.scenario
    fig, ax = plt.subplots(figsize=(7, 4.6), layout="constrained")
    x1, x2 = np.meshgrid(grid.x1, grid.x2)
    step = max(1, len(grid.x2) // 100)  # at most about 100 rows of dots
    ax.scatter(
        x1[::step].ravel(),
        x2[::step].ravel(),
        s=1.0,
        color="0.75",
        label="grid nodes",
        rasterized=True,
    )
    mvc = max_velocity_curve(plan.dynamics, scenario.robot.limits)
    # Show the curve when it is near the grid; far above it, only say where it is.
    near = mvc.max() <= 3.0 * grid.x2_max
    top = 1.05 * max(grid.x2_max, float(mvc.max())) if near else 1.15 * grid.x2_max
    capped = np.minimum(mvc, top)
    if mvc.min() > top:
        ax.text(
            0.98,
            0.98,
            f"maximum-velocity curve above the plot: {mvc.min():.2f}–{mvc.max():.2f}/s",
            transform=ax.transAxes,
            ha="right",
            va="top",
            fontsize=8,
            color="tab:red",
        )
    ax.fill_between(
        plan.dynamics.r,
        capped,
        top,
        color="tab:red",
        alpha=0.12,
        label="infeasible: torque or velocity limit",
    )
    ax.plot(plan.dynamics.r, capped, color="tab:red", linewidth=1.5, label="maximum-velocity curve")
    label = "" if not others else f", {plan.scenario.objective}"
    ax.plot(traj.r, traj.rd, color="tab:blue", linewidth=1.2, label=f"hand, dense{label}")
    ax.plot(
        plan.node_r,
        plan.node_rd,
        "o",
        color="tab:blue",
        markersize=3,
        label=f"DP path nodes{label}",
    )
    for k, (name, other) in enumerate((others or {}).items()):
        color = f"C{k + 1}" if k + 1 != 2 else "tab:purple"  # C2 is the part's green
        ax.plot(
            other.trajectory.r,
            other.trajectory.rd,
            color=color,
            linewidth=1.2,
            label=f"hand, dense, {name}",
        )
        ax.plot(
            other.node_r,
            other.node_rd,
            "s",
            color=color,
            markersize=2.5,
            label=f"DP path nodes, {name}",
        )
    if scenario.tracks_part:
        speed = scenario.part_speed
        ax.axhline(
            speed,
            color="tab:green",
            linestyle="--",
            linewidth=1.2,
            label=f"part state x̃2 = {speed:.3f}/s",
        )
        ax.plot([1.0], [speed], "*", color="tab:green", markersize=12, label="final node")
    title = f"Phase plane — {Path(scenario.source).stem}, {grid.n1} x {grid.n2} grid"
    ax.set(
        xlim=(-0.02, 1.02),
        ylim=(0, top),
        xlabel="x1 = r (path parameter)",
        ylabel="x2 = ṙ [1/s]",
        title=title,
    )
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    return fig


def compare(plans: dict, quantity: str = "position") -> Figure:
    """Several plans overlaid on the same axes, as the paper draws its two cases.

    Args:
        plans: label -> Plan (or Trajectory).
        quantity: ``"position"``, ``"velocity"`` (along the line, with the part), or
            ``"torques"``, ``"joint_velocities"``, ``"joint_accelerations"``,
            ``"joint_jerks"`` (per joint).
    """
    plt = _pyplot()
    items = [(label, *_split(obj)) for label, obj in plans.items()]
    if quantity in ("position", "velocity"):
        fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
        for k, (label, plan, traj) in enumerate(items):
            hand, hand_speed, part, part_speed = _along(plan, traj)
            values, reference = (hand, part) if quantity == "position" else (hand_speed, part_speed)
            ax.plot(traj.t, values, linewidth=1.8, color=f"C{k}", label=f"hand, {label}")
            if plan is not None and plan.settling_time is not None:
                ax.axvline(plan.settling_time, color=f"C{k}", linestyle=":", linewidth=1.0)
        if reference is not None:
            ax.plot(traj.t, reference, color="0.2", linestyle="--", linewidth=1.2, label="part")
        unit = "m" if quantity == "position" else "m/s"
        ax.set(
            xlabel="time from t0 [s]",
            ylabel=f"{quantity} along the line [{unit}]",
            title=f"Hand {quantity}: cases overlaid (dotted: settling instants)",
        )
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right")
        return fig
    kind, plot = _PLOTTED[quantity]
    symbol, unit = plot.symbol, plot.unit
    n = items[0][2].q.shape[1]
    fig, axes = plt.subplots(
        n, 1, figsize=(7, 1.2 + 1.9 * n), sharex=True, layout="constrained", squeeze=False
    )
    for k, (label, plan, traj) in enumerate(items):
        values = _drawn(kind, plot, traj)
        for i, ax in enumerate(axes[:, 0]):
            ax.plot(traj.t, values[:, i], linewidth=1.5, color=f"C{k}", label=label)
            if plan is not None:
                lo, hi = plan.scenario.robot.limits.bounds(kind.name)
                for bound in (lo[i], hi[i]):
                    if np.isfinite(bound):
                        ax.axhline(bound, color=f"C{k}", linestyle="--", linewidth=0.9)
            ax.set_ylabel(f"{symbol} {traj.joint_names[i]} [{unit}]")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[0, 0].set_title(
        f"{quantity.replace('_', ' ').capitalize()}: cases overlaid (dashed: each case's limits)"
    )
    axes[-1, 0].set_xlabel("time from t0 [s]")
    return fig


def analysis(result: Analysis) -> Figure:
    """The motion analysis along the line (``dpct check``).

    Three panels: the task Jacobian's conditioning, the holding torque against the limits,
    and the highest steady hand speed each limit allows, against the belt speed.

    Args:
        result: an :class:`~dpct.planning.analysis.Analysis`.
    """
    plt = _pyplot()
    r = result.r
    names = result.scenario.robot.joint_names
    fig, axes = plt.subplots(3, 1, figsize=(7, 8.5), sharex=True, layout="constrained")
    ax = axes[0]
    ax.plot(r, result.condition, label="condition number")
    ax.plot(r, result.manipulability, label="manipulability")
    ax.set_yscale("log")
    ax.set_ylabel("task Jacobian [-]")
    ax.set_title(f"Motion analysis — {Path(result.scenario.source).stem}")
    ax.legend(loc="best", fontsize=8)
    ax = axes[1]
    for i, name in enumerate(names):
        ax.plot(r, result.holding[:, i], label=name)
    ax.axhline(1.0, color="tab:red", linestyle="--", linewidth=1.0, label="limit")
    ax.set_ylabel("holding torque / limit [-]")
    ax.legend(loc="best", fontsize=8, ncol=2)
    ax = axes[2]
    for (kind, i), speed in result.steady.items():
        if np.any(np.isfinite(speed)):
            ax.plot(r, speed, label=f"{names[i]} {kind}")
    if result.belt_speed is not None:
        ax.axhline(result.belt_speed, color="0.2", linestyle="--", label="belt speed")
    pieces = [v[np.isfinite(v)] for v in result.steady.values()]
    finite = np.concatenate(pieces) if pieces else np.array([])
    if finite.size:
        reference = result.belt_speed or float(finite.min())
        ax.set_ylim(0, max(3.0 * reference, 1.1 * float(np.min(finite))))
    ax.set(xlabel="r (path parameter)", ylabel="highest steady hand speed [m/s]")
    ax.legend(loc="best", fontsize=8, ncol=2)
    for ax in axes:
        ax.grid(alpha=0.3)
    return fig


#: The overlays :func:`compare` draws: every figure but the phase plane.
COMPARISONS = tuple(name for name in FIGURES if name != "phase_plane")


def render(name: str, subject: Any, path: str | os.PathLike) -> None:
    """Draw one figure and write it as PNG.

    Args:
        name: one of :data:`FIGURES`, or ``"compare_<quantity>"`` with a quantity of
            :data:`COMPARISONS`.
        subject: the plan (a dict of label -> plan for a comparison; for ``phase_plane``, a
            plan or a pair of a plan and its ``others``).
        path: the PNG file to write.
    """
    plt = _pyplot()
    if name == "analysis":
        fig = analysis(subject)
    elif name == "phase_plane" and isinstance(subject, tuple):
        fig = phase_plane(*subject)
    elif name.startswith("compare_") and name[8:] in COMPARISONS:
        fig = compare(subject, name[8:])
    elif name in FIGURES:
        fig = globals()[name](subject)
    else:
        raise ValueError(f"unknown figure {name!r}")
    try:
        fig.savefig(path, dpi=120, format="png")
    finally:
        plt.close(fig)


def save_all(plan: Plan, directory: str | os.PathLike, prefix: str = "") -> list[Path]:
    """Write every figure of a plan as PNG into a directory; return the files."""
    paths = [Path(directory) / f"{prefix}{name}.png" for name in FIGURES]
    for name, path in zip(FIGURES, paths, strict=True):
        render(name, plan, path)
    return paths


def save_comparison(plans: dict, directory: str | os.PathLike, prefix: str = "") -> list[Path]:
    """Write the overlays of several plans, one PNG per quantity; return the files."""
    paths = [Path(directory) / f"{prefix}compare_{q}.png" for q in COMPARISONS]
    for quantity, path in zip(COMPARISONS, paths, strict=True):
        render(f"compare_{quantity}", plans, path)
    return paths


# -------------------------------------------------------------------- design sweeps


#: The heat maps of a sweep, by file stem ``map_<name>``.
def tracking(run: TrackingRun) -> Figure:
    """Online tracking (:func:`dpct.track`): part and hand along the line, and the error.

    The re-plans are marked: grey where they ran, red where they failed.
    """
    plt = _pyplot()
    line = run.scenario.line
    along = lambda points: (points - line.start) @ line.direction  # noqa: E731
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    top.plot(run.t, 1e3 * along(run.part), color="tab:orange", label="part (true)")
    top.plot(run.t, 1e3 * along(run.hand), color="tab:blue", label="hand (commanded)")
    top.plot(
        run.simulation.t,
        1e3 * along(run.simulation.hand),
        color="tab:green",
        linestyle="--",
        label="hand (simulated)",
    )
    top.plot(
        run.measured[:, 0],
        1e3 * run.measured[:, 1],
        ".",
        color="tab:gray",
        markersize=2,
        label="encoder",
    )
    error = 1e3 * np.linalg.norm(run.hand - run.part, axis=1)
    bottom.plot(run.t, error, color="tab:blue", label="commanded")
    simulated = np.linalg.norm(run.simulation.hand - run.part_positions(run.simulation.t), axis=1)
    bottom.plot(
        run.simulation.t, 1e3 * simulated, color="tab:green", linestyle="--", label="simulated"
    )
    for k, event in enumerate(run.replans):
        ok = event.outcome in ("ok", "stop")
        for ax in (top, bottom):
            ax.axvline(
                event.splice,
                color="tab:gray" if ok else "tab:red",
                alpha=0.25,
                linewidth=0.8,
                label=None if k else "re-plan",
            )
    if run.first_catch is not None:
        bottom.axvline(run.first_catch, color="black", linewidth=1.0, label="first catch")
    bottom.set_ylim(0.0, max(5.0, 1.2 * float(error[run.t >= (run.first_catch or 0.0)].max())))
    top.set_ylabel("along the line [mm]")
    bottom.set_ylabel("|hand - part| [mm]")
    bottom.set_xlabel("t [s]")
    top.set_title(
        f"{run.scenario.source}: tracking a belt of {run.profile.describe()}, "
        f"{run.settings['encoder_rate']:g} Hz encoder",
        fontsize=9,
    )
    top.legend(fontsize=7, loc="upper left")
    bottom.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig


def render_tracking(run: TrackingRun, path: str | os.PathLike) -> None:
    """Draw :func:`tracking` and write it as PNG."""
    plt = _pyplot()
    fig = tracking(run)
    try:
        fig.savefig(path, dpi=120, format="png")
    finally:
        plt.close(fig)


SWEEP_MAPS = ("settling_time", "cost", "feasibility")
#: The marks of a sweep map: letter -> (blocking kind in the results table, or None; what
#: the letter means; its colour on the feasibility map). "" is a planned point.
_SWEEP_MARKS = {
    "": (None, "planned", "#74c476"),
    **{kind.letter: (kind.name, kind.mark, kind.colour) for kind in KINDS},
    "W": ("window", "window too short", "#fd9f4d"),
    "R": ("reach", "line out of reach", "#737373"),
    "S": ("singular", "singular line", "#a3a3a3"),
    "K": ("ik", "IK failure", "#8c8c8c"),
    "?": (None, "infeasible (other)", "#d0d0d0"),
    "I": (None, "invalid point", "#bdbdbd"),
    "E": (None, "internal error", "#e41a1c"),
    "–": (None, "planned, never settles", "#c7e9c0"),
}
#: What each letter on a sweep map means.
SWEEP_LETTERS = {letter: mark[1] for letter, mark in _SWEEP_MARKS.items() if letter}
_SWEEP_COLOURS = {letter: mark[2] for letter, mark in _SWEEP_MARKS.items()}
_KIND_LETTERS = {mark[0]: letter for letter, mark in _SWEEP_MARKS.items() if mark[0]}
_SWEEP_LABELS = {"settling_time": "settling time [s]", "cost": "cost J (eq. 23)"}


def _sweep_letters(row: dict) -> str:
    """The map letters of a point: what blocks it, or its status."""
    from dpct.sweeps.run import blocking_kinds

    if row["status"] == "ok":
        return "–" if row.get("settling_time") is None else ""
    if row["status"] == "invalid":
        return "I"
    if row["status"] == "error":
        return "E"
    return "".join(_KIND_LETTERS.get(k, "?") for k in blocking_kinds(row["blocking"])) or "?"


def sweep_axes(
    spec: SweepSpec, x: str | None = None, y: str | None = None
) -> tuple[str, str | None]:
    """The axes a map of a sweep (a :class:`~dpct.sweeps.spec.SweepSpec`) is drawn over.

    They are those given, else the first two axes that vary; y is None for a single axis.

    Raises:
        ValueError: an axis is not in the sweep, x equals y, or y takes the only axis.
    """
    for name in (x, y):
        if name is not None and name not in spec.names:
            raise ValueError(f"the sweep has no axis {name!r}; its axes: {', '.join(spec.names)}")
    if x is not None and x == y:
        raise ValueError(f"the map needs two different axes, got {x!r} twice")
    varying = [a.name for a in spec.axes if len(a.values) > 1] or list(spec.names)
    free = [n for n in varying + list(spec.names) if n not in (x, y)]
    if x is None:
        if not free:
            raise ValueError(
                f"the sweep's only axis, {y!r}, is the map's y axis, which leaves no axis for x"
            )
        x = free.pop(0)
    if y is None and len(spec.names) > 1:
        y = next((n for n in free if n != x), None)
    return x, y


def _sweep_at(spec, x: str, y: str | None, at) -> dict:
    """The ``at`` of :func:`sweep_map`, checked, with each value as its axis holds it."""
    if at is None:
        return {}
    if not isinstance(at, Mapping):
        raise ValueError(f"at must be a mapping {{axis: value}}, got {at!r}")
    fixed = {}
    for name, value in at.items():
        if name not in spec.names:
            raise ValueError(
                f"at: the sweep has no axis {name!r}; its axes: {', '.join(spec.names)}"
            )
        if name in (x, y):
            raise ValueError(f"at: the axis {name!r} runs along the map, it cannot be held fixed")
        axis = spec.axis(name)
        try:
            wanted = np.asarray(value, dtype=float)
            match = [
                v
                for v in axis.values
                if np.shape(v) == wanted.shape and np.allclose(v, wanted, rtol=1e-9, atol=0.0)
            ]
        except (TypeError, ValueError):
            match = []
        if not match:
            values = ", ".join(axis.format(v) for v in axis.values[:8])
            more = ", ..." if len(axis.values) > 8 else ""
            raise ValueError(
                f"at: {value!r} is not a value of the axis {name!r}; its values: {values}{more}"
            )
        fixed[name] = match[0]
    return fixed


def sweep_map(  # noqa: C901 - to split (issue 32): one long validation or loop
    result: SweepResult,
    quantity: str = "settling_time",
    x: str | None = None,
    y: str | None = None,
    at: Mapping | None = None,
) -> Figure:
    """A heat map of a sweep over two of its axes.

    Failed points are marked with letters for what blocks them (:data:`SWEEP_LETTERS`): a
    kind of limit, a window too short, an IK failure. On the settling-time and cost maps they
    are grey; on the feasibility map each letter has its own colour (the first one, when a
    point has several).

    Args:
        result: a :class:`~dpct.sweeps.run.SweepResult`.
        quantity: ``"settling_time"``, ``"cost"`` (colour scales), or ``"feasibility"``
            (one colour per status or blocking limit).
        x: the axis along the map's x; default: the first axis that varies.
        y: the axis along its y; default: the next axis that varies.
        at: values of the other axes, ``{name: value}``; default: each one's first value.

    Raises:
        ValueError: an unknown map, an axis not in the sweep (see :func:`sweep_axes`), or an
            ``at`` that names no other axis or gives a value that the axis does not have.
    """
    from matplotlib.patches import Patch

    if quantity not in SWEEP_MAPS:
        raise ValueError(f"unknown sweep map {quantity!r}; expected one of {SWEEP_MAPS}")
    plt = _pyplot()
    spec = result.spec
    x, y = sweep_axes(spec, x, y)
    x_axis = spec.axis(x)
    y_axis = spec.axis(y) if y is not None else None
    fixed = {a.name: a.values[0] for a in spec.axes if a.name not in (x, y)}
    fixed |= _sweep_at(spec, x, y, at)
    nx, ny = len(x_axis.values), len(y_axis.values) if y_axis else 1
    cells: dict[tuple[int, int], dict] = {}
    for row in result.rows:
        if all(row[name] == value for name, value in fixed.items()):
            i = x_axis.values.index(row[x])
            j = y_axis.values.index(row[y]) if y_axis else 0
            cells[(j, i)] = row
    values = np.full((ny, nx), np.nan)
    letters = np.full((ny, nx), "", dtype=object)
    for (j, i), row in cells.items():
        letters[j, i] = _sweep_letters(row)
        if quantity != "feasibility" and row["status"] == "ok" and row[quantity] is not None:
            values[j, i] = row[quantity]
    width = min(11.0, 3.2 + 0.62 * nx)
    height = min(9.0, 2.6 + 0.5 * ny) if y_axis else 3.0
    fig, ax = plt.subplots(figsize=(width, height), layout="constrained")
    ax.set_facecolor("0.86")  # failed or missing points
    edges_x, edges_y = np.arange(nx + 1) - 0.5, np.arange(ny + 1) - 0.5
    shown = set()
    if quantity == "feasibility":
        palette = dict(_SWEEP_COLOURS)
        codes = {key: n for n, key in enumerate(palette)}
        index = np.full((ny, nx), np.nan)
        for (j, i), text in np.ndenumerate(letters):
            if (j, i) in cells:
                index[j, i] = codes[text[:1]]
        from matplotlib.colors import ListedColormap

        cmap = ListedColormap(list(palette.values()))
        ax.pcolormesh(
            edges_x,
            edges_y,
            np.ma.masked_invalid(index),
            cmap=cmap,
            vmin=-0.5,
            vmax=len(palette) - 0.5,
            edgecolors="white",
            linewidth=0.8,
        )
        handles = [Patch(facecolor=palette[""], label="planned")]
        present = {c for text in letters.ravel() for c in text}  # every letter drawn
        handles += [
            Patch(facecolor=palette[c], label=f"{c}  {SWEEP_LETTERS[c]}")
            for c in palette
            if c in present
        ]
    else:
        mesh = ax.pcolormesh(
            edges_x,
            edges_y,
            np.ma.masked_invalid(values),
            cmap="viridis",
            edgecolors="white",
            linewidth=0.8,
        )
        fig.colorbar(mesh, ax=ax, label=_SWEEP_LABELS[quantity], shrink=0.9)
        handles = []
    if nx * ny <= 400:
        finite = values[np.isfinite(values)]
        middle = 0.5 * (finite.min() + finite.max()) if finite.size else 0.0
        size = 8 if max(nx, ny) <= 12 else 6
        for (j, i), text in np.ndenumerate(letters):
            if text:
                shown.update(text)
                ax.text(
                    i,
                    j,
                    text,
                    ha="center",
                    va="center",
                    fontsize=size + 1,
                    fontweight="bold",
                    color="0.15",
                )
            elif np.isfinite(values[j, i]):
                colour = "black" if values[j, i] > middle else "white"
                label = (
                    f"{values[j, i]:.2f}" if quantity == "settling_time" else f"{values[j, i]:.3g}"
                )
                ax.text(i, j, label, ha="center", va="center", fontsize=size, color=colour)
    if quantity != "feasibility":
        handles = [
            Patch(facecolor="0.86", label=f"{c}  {SWEEP_LETTERS[c]}")
            for c in SWEEP_LETTERS
            if c in shown
        ]
    step_x = max(1, int(np.ceil(nx / 14)))
    ax.set_xticks(
        range(0, nx, step_x),
        [x_axis.format(v) for v in x_axis.values[::step_x]],
        rotation=45 if x_axis.is_vector or nx > 8 else 0,
    )
    ax.set_xlabel(x_axis.label)
    if y_axis:
        step_y = max(1, int(np.ceil(ny / 14)))
        ax.set_yticks(range(0, ny, step_y), [y_axis.format(v) for v in y_axis.values[::step_y]])
        ax.set_ylabel(y_axis.label)
    else:
        ax.set_yticks([])
    ax.set_xlim(-0.5, nx - 0.5)
    ax.set_ylim(-0.5, ny - 0.5)
    others = [
        f"{n} = {spec.axis(n).format(v)}" for n, v in fixed.items() if len(spec.axis(n).values) > 1
    ]
    what = {
        "feasibility": "Feasibility",
        "settling_time": "Settling time",
        "cost": "Cost J (eq. 23)",
    }[quantity]
    title = f"{what} — {Path(spec.source).stem}"
    ax.set_title(title + (f"\nat {', '.join(others)}" if others else ""), fontsize=11)
    if handles:
        fig.legend(
            handles=handles,
            loc="outside lower center",
            ncol=min(4, len(handles)),
            fontsize=8,
            frameon=False,
        )
    return fig


def render_sweep(
    quantity: str,
    result: SweepResult,
    path: str | os.PathLike,
    x: str | None = None,
    y: str | None = None,
    at: Mapping | None = None,
) -> None:
    """Draw one sweep map (:func:`sweep_map`) and write it as PNG."""
    plt = _pyplot()
    fig = sweep_map(result, quantity, x, y, at)
    try:
        fig.savefig(path, dpi=120, format="png")
    finally:
        plt.close(fig)
