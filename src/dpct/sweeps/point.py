"""One point of a sweep: plan, verify and simulate it, and give its row, or its error's."""

from __future__ import annotations

import hashlib
import pickle
import threading
import time
from dataclasses import dataclass

import numpy as np

from dpct._version import __version__
from dpct.errors import (
    Blocking,
    DpctError,
    IKFailed,
    JointLimitCrossed,
    SingularLine,
    Unreachable,
    WindowTooShort,
)
from dpct.sweeps.spec import SweepSpec

#: The status of a point.
STATUSES = ("ok", "infeasible", "invalid", "error")
#: Columns that hold wall times, which differ from run to run.
TIMING_COLUMNS = ("solve_time", "point_time", "sim_wall_time")


#: Columns that hold text.
STRING_COLUMNS = ("status", "error", "blocking", "grid", "jerk_method")


def columns(spec: SweepSpec, simulate: bool = False) -> tuple[str, ...]:
    """The results table's columns for a sweep.

    ``point``, the axes, ``status``, ``error``, ``blocking``, then the plan's
    ``settling_time`` [s], ``cost``, ``window`` [s], ``dwell`` [s], the peak ratios
    ``torque_ratio_<joint>`` of τ and ``velocity_ratio_<joint>`` of q̇ (each sample against
    the bound on its own side, :func:`dpct.planning.plan_result.peak_ratios`: 1 reaches a bound,
    0 for a joint without a finite bound), the ``grid`` and ``jerk_method`` used; with ``simulate``,
    ``sim_settling_time`` [s], ``sim_max_error`` and ``sim_max_error_after_settling`` [m],
    ``sim_torque_ratio_<joint>`` and ``sim_saturated_fraction``; last the timings of
    :data:`TIMING_COLUMNS` [s].
    """
    joints = spec.base.robot.joint_names
    names = ["point", *spec.names, "status", "error", "blocking"]
    names += ["settling_time", "cost", "window", "dwell"]
    names += [f"torque_ratio_{j}" for j in joints] + [f"velocity_ratio_{j}" for j in joints]
    names += ["grid", "jerk_method"]
    if simulate:
        names += ["sim_settling_time", "sim_max_error", "sim_max_error_after_settling"]
        names += [f"sim_torque_ratio_{j}" for j in joints] + ["sim_saturated_fraction"]
    names += ["solve_time", "point_time"] + (["sim_wall_time"] if simulate else [])
    return tuple(names)


# -------------------------------------------------------------------- one point


@dataclass(frozen=True)
class Payload:
    """The pickled sweep sent to the workers once, with its digest as a cache key."""

    key: str
    blob: bytes

    @classmethod
    def of(cls, spec: SweepSpec, simulate: bool) -> Payload:
        """The sweep pickled once, with a digest that names it."""
        blob = pickle.dumps((__version__, spec, simulate), protocol=pickle.HIGHEST_PROTOCOL)
        return cls(hashlib.sha256(blob).hexdigest(), blob)


_LOADED: dict[str, tuple[SweepSpec, bool]] = {}
#: The last plan of this thread, reused by the next point where it can be. Per thread, as a
#: plan's joint path holds a pinocchio Data that threads must not share.
_LAST_PLAN = threading.local()


def load_payload(payload: Payload) -> tuple[SweepSpec, bool]:
    """The sweep of a payload, unpickled on the first call in a process and kept."""
    loaded = _LOADED.get(payload.key)
    if loaded is None:
        try:
            version, spec, simulate = pickle.loads(payload.blob)
        except Exception as e:
            raise RuntimeError(
                f"this worker cannot load the sweep ({type(e).__name__}: {e}); "
                f"install dpct {__version__} on the workers"
            ) from e
        if version != __version__:
            raise RuntimeError(
                f"the sweep comes from dpct {version}, this worker runs dpct "
                f"{__version__}; install the same version on the workers"
            )
        _LOADED.clear()  # one sweep at a time per process
        loaded = _LOADED[payload.key] = (spec, simulate)
    return loaded


def run_point(payload: Payload, index: int) -> dict:
    """Plan one point of a sweep on a worker and return its row (see :func:`evaluate`)."""
    return evaluate(*load_payload(payload), index)


def evaluate(spec: SweepSpec, simulate: bool, index: int) -> dict:
    """Plan, verify and optionally simulate point ``index``; return its row."""
    from dpct.planning import planner
    from dpct.planning.verification import verify

    started = time.perf_counter()
    values = spec.point(index)
    row = dict.fromkeys(columns(spec, simulate))
    row |= {"point": index, **values, "status": "ok", "error": "", "blocking": ""}
    row |= {"grid": "", "jerk_method": ""}
    try:
        scenario = spec.scenario(values)
        if scenario.tracks_part:
            row["window"] = scenario.window
        # Points that share the arm, line, seed and n1 share the IK; those on the same belt
        # speed and limits share the edge table too. The result equals a fresh plan, so a
        # catch plans afresh: its re-plan does not try other columns (dpct.plan's reuse=).
        earlier = getattr(_LAST_PLAN, "plan", None)
        if earlier is not None and (
            scenario.objective == "catch" or not planner.reusable(scenario, earlier)
        ):
            earlier = None
        result = planner.plan(scenario, reuse=earlier)  # looked up now: tests wrap it
        _LAST_PLAN.plan = result
        _fill_plan(row, result)
        report = verify(result)
        if not report.ok:
            failed = ", ".join(check.name for check in report.failures)
            row |= {"status": "error", "error": f"the plan fails its own verification: {failed}"}
        elif simulate:
            from dpct.simulation.run import simulate as run_simulation

            try:
                _fill_simulation(row, run_simulation(result))
            except DpctError as e:
                row |= {"status": _status(e), "error": f"simulation: {one_line(str(e))}"}
    except DpctError as e:
        row |= {"status": _status(e), "error": one_line(str(e)), "blocking": _blocking(e)}
    except Exception as e:  # a bug: record it, go on with the sweep
        row |= {"status": "error", "error": one_line(f"internal error: {type(e).__name__}: {e}")}
    row["point_time"] = time.perf_counter() - started
    return row


def _status(error: DpctError) -> str:
    return {2: "invalid", 3: "infeasible"}.get(error.exit_code, "error")


def _blocking(error: DpctError) -> str:
    """What blocks a failed point: the error's limits, or the kind of IK failure."""
    return "; ".join(str(entry) for entry in _blocks(error))


def _blocks(error: DpctError) -> tuple[Blocking, ...]:
    blocking = getattr(error, "blocking", ())
    if blocking:
        return blocking
    if isinstance(error, WindowTooShort):
        return (Blocking("window"),)
    if isinstance(error, JointLimitCrossed):
        return (Blocking("position", error.joint),)
    if isinstance(error, SingularLine):
        return (Blocking("singular"),)
    if isinstance(error, Unreachable):
        return (Blocking("reach"),)
    if isinstance(error, IKFailed):
        return (Blocking("ik"),)
    return ()


def _ratios(values: np.ndarray, limits: tuple[np.ndarray, np.ndarray]) -> list[float]:
    """The peak ratio per joint, each side against its own bound (:func:`peak_ratios`)."""
    from dpct.planning.plan_result import peak_ratios

    return [float(r) for r in peak_ratios(values, *limits)]


def _fill_plan(row: dict, result) -> None:
    scenario = result.scenario
    limits, joints = scenario.robot.limits, scenario.robot.joint_names
    row |= {
        "settling_time": result.settling_time,
        "cost": float(result.cost),
        "window": float(result.tf),
        "dwell": result.dwell,
        "grid": f"{result.grid.n1}x{result.grid.n2}",
        "jerk_method": result.jerk_method,
        "solve_time": float(result.solve_time),
    }
    for kind, values in (("torque", result.trajectory.tau), ("velocity", result.trajectory.qd)):
        for joint, ratio in zip(joints, _ratios(values, limits.bounds(kind)), strict=True):
            row[f"{kind}_ratio_{joint}"] = ratio


def _fill_simulation(row: dict, simulation) -> None:
    robot = simulation.plan.scenario.robot
    ratios = _ratios(simulation.tau, robot.limits.bounds("torque"))
    row |= {
        "sim_settling_time": simulation.settling_time,
        "sim_max_error": float(simulation.tracking_error.max()),
        "sim_max_error_after_settling": simulation.max_error_after_settling,
        "sim_saturated_fraction": simulation.saturated_fraction,
        "sim_wall_time": float(simulation.wall_time),
    }
    for joint, ratio in zip(robot.joint_names, ratios, strict=True):
        row[f"sim_torque_ratio_{joint}"] = ratio


def error_row(spec: SweepSpec, simulate: bool, index: int, message: str) -> dict:
    """The row of a point whose task failed with an internal error (``message``)."""
    row = dict.fromkeys(columns(spec, simulate))
    row |= {"point": index, **spec.point(index), "status": "error", "blocking": ""}
    row |= {"error": one_line(message), "grid": "", "jerk_method": ""}
    return row


def one_line(text: str) -> str:
    """``text`` on one line, its runs of whitespace as single spaces."""
    return " ".join(text.split())
