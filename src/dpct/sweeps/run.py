"""``sweep(spec)``: plan every point of a design sweep, locally or on a Dask cluster.

Each point of a :class:`~dpct.sweeps.spec.SweepSpec` is planned, verified and optionally
simulated, and gives one row: its axis values, a status, the error and the limit that blocks
it when it fails, and the plan's figures. A failing point records its error; it never stops
the sweep.

- **Engines.** The default runs a local process pool over the machine's cores. Each worker
  unpickles the sweep (base scenario and robot model) once and keeps it. ``scheduler=``
  runs the same tasks on a Dask distributed cluster: the sweep travels with the tasks, as
  data, so the workers need dpct installed but no access to the scenario or URDF files.
- **The table.** With ``out=DIR`` each completed row is appended to ``DIR/results.csv`` and
  flushed, and ``DIR/sweep.json`` records what the sweep was. A rerun with the same ``DIR``
  skips the points already there (the ones that failed with an internal error are retried),
  and refuses a table that another sweep wrote. When the sweep completes, the table is
  rewritten in point order.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import math
import os
import pickle
import signal
import sys
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn, TextIO

import numpy as np

from dpct._version import __version__
from dpct.atomic import write_text
from dpct.errors import (
    DpctError,
    IKFailed,
    InvalidInput,
    JointLimitCrossed,
    SingularLine,
    Unreachable,
    WindowTooShort,
)
from dpct.numbers import is_count
from dpct.sweeps.spec import SweepSpec

#: The status of a point.
STATUSES = ("ok", "infeasible", "invalid", "error")
#: Columns that hold wall times, which differ from run to run.
TIMING_COLUMNS = ("solve_time", "point_time", "sim_wall_time")
_STRINGS = ("status", "error", "blocking", "grid", "jerk_method")
#: How many tasks per worker the local pool holds at once (a crash affects only these).
_IN_FLIGHT = 2


# -------------------------------------------------------------------- the result


@dataclass(frozen=True, eq=False)
class SweepResult:
    """The rows of a sweep, one per point, in point order.

    Attributes:
        spec: the sweep.
        columns: the table's columns, in order.
        rows: one ``{column: value}`` per point, sorted by ``point``. Missing figures (a
            failed point's cost, say) are None; strings are "" when empty.
        computed: the points this call planned; the others were read from the table.
        wall_time: wall time of this call's planning [s].
        engine: what ran the points, e.g. ``"local pool of 2 workers"``.
        out: the results directory, or None.
    """

    spec: SweepSpec
    columns: tuple[str, ...]
    rows: tuple[dict, ...]
    computed: tuple[int, ...]
    wall_time: float
    engine: str
    out: Path | None = None

    def __post_init__(self) -> None:
        if len(self.rows) != self.spec.size:
            raise ValueError(f"SweepResult has {len(self.rows)} rows, expected {self.spec.size}")

    @property
    def throughput(self) -> float:
        """Points planned per second of wall time by this call [1/s]."""
        return len(self.computed) / self.wall_time if self.wall_time > 0 else math.nan

    def counts(self) -> dict[str, int]:
        """The number of points of each status, in :data:`STATUSES` order."""
        counts = Counter(row["status"] for row in self.rows)
        return {status: counts[status] for status in STATUSES if counts[status]}

    def column(self, name: str) -> np.ndarray:
        """One column over the points: floats (None -> NaN) or objects, shape (size,)."""
        values = [row[name] for row in self.rows]
        axis = self.spec.axis(name) if name in self.spec.names else None
        if name in _STRINGS or (axis is not None and (axis.is_vector or axis.is_text)):
            return np.array(values, dtype=object)
        return np.array([np.nan if v is None else v for v in values], dtype=float)

    def summary(self) -> str:
        """A short report: the axes, the statuses, the throughput and the best point."""
        spec = self.spec
        shape = " x ".join(f"{n} {name}" for name, n in zip(spec.names, spec.shape, strict=True))
        counts = ", ".join(f"{count} {status}" for status, count in self.counts().items())
        lines = [
            f"sweep           {spec.size} points: {shape}",
            f"points          {counts}",
            f"computed        {len(self.computed)} now, {spec.size - len(self.computed)} "
            "resumed from the table",
        ]
        if self.computed:
            lines.append(
                f"wall time       {self.wall_time:.2f} s on {self.engine}, "
                f"{self.throughput:.3g} points/s"
            )
        ok = [r for r in self.rows if r["status"] == "ok" and r["settling_time"] is not None]
        if ok:
            best = min(ok, key=lambda r: r["settling_time"])
            where = ", ".join(f"{n} = {spec.axis(n).format(best[n])}" for n in spec.names)
            lines.append(f"fastest catch   {best['settling_time']:.3f} s at {where}")
        return "\n".join(lines)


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


def blocking_kinds(blocking: str) -> list[str]:
    """The kinds of limit in a ``blocking`` entry (the maps mark each with a letter).

    For example ``"joint1 velocity; jerk"`` gives ``["velocity", "jerk"]``.
    """
    kinds = []
    for item in filter(None, (part.strip() for part in blocking.split(";"))):
        words = item.split(" (")[0].split()
        kind = words[-1] if words else item
        if kind not in kinds:
            kinds.append(kind)
    return kinds


# -------------------------------------------------------------------- one point


@dataclass(frozen=True)
class _Payload:
    """The pickled sweep sent to the workers once, with its digest as a cache key."""

    key: str
    blob: bytes

    @classmethod
    def of(cls, spec: SweepSpec, simulate: bool) -> _Payload:
        blob = pickle.dumps((__version__, spec, simulate), protocol=pickle.HIGHEST_PROTOCOL)
        return cls(hashlib.sha256(blob).hexdigest(), blob)


_LOADED: dict[str, tuple[SweepSpec, bool]] = {}
#: The last plan of this thread, reused by the next point where it can be. Per thread, as a
#: plan's joint path holds a pinocchio Data that threads must not share.
_LAST_PLAN = threading.local()


def _load(payload: _Payload) -> tuple[SweepSpec, bool]:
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


def run_point(payload: _Payload, index: int) -> dict:
    """Plan one point of a sweep on a worker and return its row (see :func:`evaluate`)."""
    return evaluate(*_load(payload), index)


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
        # speed and limits share the edge table too. The result equals a fresh plan.
        earlier = getattr(_LAST_PLAN, "plan", None)
        if earlier is not None and not planner.reusable(scenario, earlier):
            earlier = None
        result = planner.plan(scenario, reuse=earlier)  # looked up now: tests wrap it
        _LAST_PLAN.plan = result
        _fill_plan(row, result)
        report = verify(result)
        if not report.ok:
            failed = ", ".join(check.name for check in report.failures)
            row |= {"status": "error", "error": f"the plan fails its own verification: {failed}"}
        elif simulate:
            from dpct.simulation.closed_loop import simulate as run_simulation

            try:
                _fill_simulation(row, run_simulation(result))
            except DpctError as e:
                row |= {"status": _status(e), "error": f"simulation: {_one_line(str(e))}"}
    except DpctError as e:
        row |= {"status": _status(e), "error": _one_line(str(e)), "blocking": _blocking(e)}
    except Exception as e:  # a bug: record it, go on with the sweep
        row |= {"status": "error", "error": _one_line(f"internal error: {type(e).__name__}: {e}")}
    row["point_time"] = time.perf_counter() - started
    return row


def _status(error: DpctError) -> str:
    return {2: "invalid", 3: "infeasible"}.get(error.exit_code, "error")


def _blocking(error: DpctError) -> str:
    """What blocks a failed point: the error's limits, or the kind of IK failure."""
    blocking = getattr(error, "blocking", None)
    if blocking:
        return "; ".join(blocking)
    if isinstance(error, WindowTooShort):
        return "window"
    if isinstance(error, JointLimitCrossed):
        return f"{error.joint} position"
    if isinstance(error, SingularLine):
        return "singular"
    if isinstance(error, Unreachable):
        return "reach"
    if isinstance(error, IKFailed):
        return "ik"
    return ""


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


def _error_row(spec: SweepSpec, simulate: bool, index: int, message: str) -> dict:
    row = dict.fromkeys(columns(spec, simulate))
    row |= {"point": index, **spec.point(index), "status": "error", "blocking": ""}
    row |= {"error": _one_line(message), "grid": "", "jerk_method": ""}
    return row


def _one_line(text: str) -> str:
    return " ".join(text.split())


# -------------------------------------------------------------------- the API


def sweep(
    spec: SweepSpec | str | os.PathLike,
    out: str | os.PathLike | None = None,
    *,
    workers: int | None = None,
    scheduler: str | Any | None = None,
    simulate: bool = False,
    progress: bool | None = None,
) -> SweepResult:
    """Plan every point of a sweep.

    Args:
        spec: the sweep, or the path of a sweep file.
        out: a results directory: the table is written there as it fills, and a rerun with
            the same directory resumes. None keeps the rows in memory only.
        workers: size of the local process pool; default: the cores this process may use.
            1 plans in this process.
        scheduler: a Dask scheduler address (``"tcp://host:8786"``) or a
            ``distributed.Client``: plan on that cluster instead of the local pool.
        simulate: also simulate each plan (:func:`dpct.simulate`) and record its figures.
        progress: show a progress bar on stderr; default: when stderr is a terminal.

    Returns:
        The rows of every point, in point order.

    Raises:
        InvalidScenario: the sweep file or its base scenario is invalid.
        InvalidInput: ``out`` holds another sweep's results, the scheduler cannot be
            reached, or the options are inconsistent.
    """
    if not isinstance(spec, SweepSpec):
        spec = SweepSpec.from_toml(spec)
    if scheduler is not None and workers is not None:
        raise InvalidInput(
            "workers and a scheduler were both given",
            "sweep(workers=...)",
            "drop workers: the Dask cluster sets its own",
        )
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
        workers = workers or os.cpu_count() or 1
    if not (is_count(workers) and workers >= 1):
        raise InvalidInput(
            f"workers must be an integer >= 1, got {workers!r}",
            "sweep(workers=...)",
            "give a number of processes >= 1",
        )
    names = columns(spec, simulate)
    client, own = _connect(scheduler) if scheduler is not None else (None, False)
    try:
        return _sweep(spec, out, workers, client, simulate, progress, names)
    finally:
        if own and client is not None:
            client.close()


def _sweep(spec, out, workers, client, simulate, progress, names) -> SweepResult:
    table = _Table(Path(out), spec, simulate, names) if out is not None else None
    rows = table.open() if table is not None else {}
    pending = [index for index in range(spec.size) if index not in rows]
    if progress is None:
        progress = sys.stderr.isatty()
    bar = _progress(spec.size, len(rows), progress)
    statuses = Counter(row["status"] for row in rows.values())

    def record(row: dict) -> None:
        rows[row["point"]] = row
        if table is not None:
            table.append(row)
        statuses[row["status"]] += 1
        if bar is not None:
            bar.set_postfix_str(
                ", ".join(f"{s} {statuses[s]}" for s in STATUSES if statuses[s]), refresh=False
            )
            bar.update()

    started = time.perf_counter()
    try:
        if not pending:
            engine = "nothing: every point was in the table"
        elif client is not None:
            engine = _run_dask(spec, simulate, pending, client, record)
        elif workers == 1 or len(pending) == 1:
            engine = "this process"
            for index in pending:
                record(evaluate(spec, simulate, index))
        else:
            engine = _run_pool(spec, simulate, pending, min(workers, len(pending)), record)
    finally:
        if bar is not None:
            bar.close()
        if table is not None:
            table.close()
    wall_time = time.perf_counter() - started
    ordered = tuple(rows[index] for index in range(spec.size))
    if table is not None:
        table.rewrite(ordered)
    return SweepResult(
        spec,
        names,
        ordered,
        tuple(pending),
        wall_time,
        engine,
        Path(out) if out is not None else None,
    )


def _progress(total: int, done: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=done,
        unit="pt",
        desc="sweep",
        file=sys.stderr,
        dynamic_ncols=True,
        smoothing=0.1,
    )


# -------------------------------------------------------------------- engines


_WORKER_PAYLOAD: _Payload | None = None


def _init_worker(payload: _Payload) -> None:
    """Pool initializer: load the sweep; leave Ctrl-C to the parent, which stops the pool."""
    global _WORKER_PAYLOAD
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _WORKER_PAYLOAD = payload
    with contextlib.suppress(Exception):  # a failure shows in the first task
        _load(payload)


def _pool_task(index: int) -> dict:
    if _WORKER_PAYLOAD is None:
        raise RuntimeError("the sweep's worker process was not initialised")
    return run_point(_WORKER_PAYLOAD, index)


def _pool_context():
    import multiprocessing

    # forkserver: workers fork from a clean server that has imported dpct once, without the
    # parent's threads (a progress bar, a Dask client); spawn where there is no fork.
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(["dpct.sweeps.run"])
        return context
    return multiprocessing.get_context("spawn")


def _run_pool(
    spec: SweepSpec,
    simulate: bool,
    pending: list[int],
    workers: int,
    record: Callable[[dict], None],
) -> str:
    """Plan the points on a local process pool.

    At most ``_IN_FLIGHT`` tasks per worker are queued at once. A task that raises (a worker
    that cannot load the sweep, say) gives its point an ``error`` row, and the pool goes on.
    If a worker dies (a crash in native code, the kernel's OOM killer), the pool is broken:
    it is shut down, its workers gone, and the points whose rows were lost are rerun one at
    a time in a new pool; one that kills its worker alone is recorded as an error.
    """
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    payload = _Payload.of(spec, simulate)
    queue, suspects = deque(pending), deque[int]()
    context = _pool_context()

    def finish(future, index: int) -> bool:
        """Record the row of a done task; False if its pool broke before it gave one."""
        try:
            row = future.result()
        except BrokenProcessPool:
            return False
        except Exception as e:  # raised by the task itself, not a crash
            message = f"internal error: the worker failed: {type(e).__name__}: {e}"
            row = _error_row(spec, simulate, index, message)
        record(row)
        return True

    while queue or suspects:
        pool = ProcessPoolExecutor(workers, context, _init_worker, (payload,))
        in_flight: dict = {}  # future -> (point, whether it runs alone)
        try:
            while queue or suspects or in_flight:
                if suspects:  # alone in the pool, so that a crash names its point
                    if not in_flight:
                        future = pool.submit(_pool_task, suspects[0])
                        in_flight[future] = (suspects.popleft(), True)
                else:
                    while queue and len(in_flight) < _IN_FLIGHT * workers:
                        future = pool.submit(_pool_task, queue[0])
                        in_flight[future] = (queue.popleft(), False)
                done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                for future in done:  # only these: others may finish while this loop runs
                    if not finish(future, in_flight[future][0]):
                        raise BrokenProcessPool("a worker died")
                    del in_flight[future]
        except BrokenProcessPool:
            # A broken pool ends all its tasks; those that gave their row before keep it.
            wait(in_flight, timeout=60)
            for future, (index, alone) in in_flight.items():
                if future.done() and finish(future, index):
                    continue
                if alone:
                    message = "internal error: the worker process died planning this point"
                    record(_error_row(spec, simulate, index, message))
                else:
                    suspects.append(index)
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True, cancel_futures=True)  # no old worker outlives its pool
    return f"a local pool of {workers} worker processes"


def _connect(scheduler):
    """A ``distributed.Client`` for a scheduler address or client, and whether it is ours."""
    from distributed import Client
    from distributed.comm import parse_address
    from distributed.comm.registry import get_backend

    if isinstance(scheduler, Client):
        return scheduler, False
    fix = "start it (dask scheduler), or check the address (e.g. tcp://10.0.0.5:8786)"
    try:  # a bad scheme, before a Client is half made (it would linger on exit)
        get_backend(parse_address(str(scheduler))[0])
    except (ValueError, TypeError) as e:
        raise InvalidInput(
            f"not a Dask scheduler address: {_one_line(str(e))}", str(scheduler), fix
        ) from e
    try:
        return Client(scheduler, timeout="20s", set_as_default=False), True
    except (OSError, TimeoutError, ValueError, TypeError) as e:
        raise InvalidInput(
            f"cannot connect to the Dask scheduler: {_one_line(str(e))}", str(scheduler), fix
        ) from e


def _run_dask(
    spec: SweepSpec, simulate: bool, pending: list[int], client, record: Callable[[dict], None]
) -> str:
    """Plan the points on a Dask distributed cluster; the sweep is scattered once."""
    from distributed import as_completed

    futures = []
    try:
        data = client.scatter(_Payload.of(spec, simulate), broadcast=True)
        futures = [client.submit(run_point, data, index, pure=False) for index in pending]
        index_of = {future.key: index for future, index in zip(futures, pending, strict=True)}
        for future in as_completed(futures, loop=client.loop):
            index = index_of[future.key]
            try:
                row = future.result()
            except Exception as e:  # KilledWorker, a lost connection, a worker's RuntimeError
                message = f"internal error: the Dask task failed: {type(e).__name__}: {e}"
                row = _error_row(spec, simulate, index, message)
            record(row)
            future.release()
    except BaseException:
        with contextlib.suppress(Exception):
            client.cancel(futures)
        raise
    return f"the Dask cluster at {client.scheduler.address}"


# -------------------------------------------------------------------- the table


class _Table:
    """``DIR/results.csv``, appended row by row, and ``DIR/sweep.json``, what made it."""

    def __init__(self, directory: Path, spec: SweepSpec, simulate: bool, names: tuple) -> None:
        self.directory = directory
        self.spec, self.simulate, self.names = spec, simulate, names
        self.path = directory / "results.csv"
        self.manifest = directory / "sweep.json"
        self.handle: TextIO | None = None
        self.writer: Any = None  # a csv writer on handle

    def _fail(self, what: str, where: Path | None = None) -> NoReturn:
        raise InvalidInput(
            what,
            str(where or self.directory),
            f"use another --out directory, or delete {self.path} and {self.manifest.name} to "
            "start over",
        )

    def _identity(self) -> dict:
        return {
            "dpct_version": __version__,
            "simulate": self.simulate,
            "digests": self.spec.digests(),
            "columns": list(self.names),
        }

    def open(self) -> dict[int, dict]:
        """Check or create the directory; return the rows already done, by point."""
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise InvalidInput(
                f"cannot create the output directory: {e.strerror or e}",
                str(self.directory),
                "check the path and its permissions",
            ) from e
        identity = self._identity()
        rows: dict[int, dict] = {}
        if self.manifest.exists():
            self._check(identity)
            if self.path.exists():
                rows, clean = self._read()
                if not clean:
                    self.rewrite(rows[i] for i in sorted(rows))
        elif self.path.exists():
            self._fail(
                "results.csv is there without the sweep.json that says what made it", self.path
            )
        else:
            spec = self.spec
            manifest = identity | {
                "sweep": spec.source,
                "base": spec.base.source,
                "points": spec.size,
                "axes": {
                    a.name: [list(v) if a.is_vector else v for v in a.values] for a in spec.axes
                },
            }
            write_text(self.manifest, json.dumps(manifest, indent=1, allow_nan=True) + "\n")
        if not self.path.exists():
            self.rewrite(())
        try:
            self.handle = self.path.open("a", newline="", encoding="utf-8")
        except OSError as e:
            raise InvalidInput(
                f"cannot write the table: {e.strerror or e}",
                str(self.path),
                "check the path and its permissions",
            ) from e
        self.writer = csv.writer(self.handle, lineterminator="\n")
        return rows

    def _check(self, identity: dict) -> None:
        try:
            old = json.loads(self.manifest.read_text(encoding="utf-8"))
            if not isinstance(old, dict):
                raise ValueError("not an object")
        except (OSError, ValueError) as e:
            self._fail(f"cannot read the sweep record: {e}", self.manifest)
        if old.get("dpct_version") != identity["dpct_version"]:
            self._fail(
                f"the results there come from dpct {old.get('dpct_version')}, this is "
                f"dpct {__version__}"
            )
        digests = old.get("digests") or {}
        if digests.get("axes") != identity["digests"]["axes"]:
            self._fail("the results there come from a sweep with other axes or values")
        if digests.get("base") != identity["digests"]["base"]:
            self._fail(
                "the results there were planned on another base scenario (a changed "
                "value, limit or robot)"
            )
        if old.get("simulate") != identity["simulate"]:
            self._fail(
                "the results there were made "
                + ("without" if identity["simulate"] else "with")
                + " --simulate"
            )
        if old.get("columns") != identity["columns"]:
            self._fail("the results there have other columns")

    def _read(self) -> tuple[dict[int, dict], bool]:
        """The complete rows of the table; ``clean`` is False if some were dropped."""
        try:
            text = self.path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            self._fail(f"cannot read the table: {e}", self.path)
        lines = text.split("\n")
        header = next(csv.reader(lines[:1]), None)
        if header != list(self.names):
            self._fail("the table's header differs from this sweep's columns", self.path)
        # A run stopped mid-write leaves a last line without its newline: drop it.
        body, clean = lines[1:-1], lines[-1] == ""
        rows: dict[int, dict] = {}
        for fields in csv.reader(body):
            row = self._parse(fields)
            if row is None or row["point"] in rows or row["status"] == "error":
                clean = False  # incomplete, repeated, or an internal error to retry
                continue
            rows[row["point"]] = row
        return rows, clean

    def _parse(self, fields: list[str]) -> dict | None:
        if len(fields) != len(self.names):
            return None
        spec = self.spec
        row: dict[str, Any] = {}
        try:
            for name, text in zip(self.names, fields, strict=True):
                if name == "point":
                    row[name] = int(text)
                elif name in _STRINGS or (name in spec.names and spec.axis(name).is_text):
                    row[name] = text
                elif name in spec.names and spec.axis(name).is_vector:
                    row[name] = tuple(float(v) for v in json.loads(text))
                elif name in ("n1", "n2") and name in spec.names:
                    row[name] = int(text)
                else:
                    row[name] = float(text) if text else None
            if not 0 <= row["point"] < spec.size or row["status"] not in STATUSES:
                return None
            if any(row[k] != v for k, v in spec.point(row["point"]).items()):
                return None
        except (ValueError, TypeError):
            return None
        return row

    def _format(self, row: dict) -> list[str]:
        fields = []
        for name in self.names:
            value = row[name]
            if value is None:
                fields.append("")
            elif isinstance(value, str):
                fields.append(_one_line(value))
            elif isinstance(value, tuple | list):
                fields.append(json.dumps([float(v) for v in value]))
            elif is_count(value):
                fields.append(str(int(value)))
            else:
                fields.append(repr(float(value)))  # repr round-trips exactly
        return fields

    def append(self, row: dict) -> None:
        """Write one row and flush it to the file."""
        if self.handle is None:
            raise RuntimeError("the table is not open for appending")
        try:
            self.writer.writerow(self._format(row))
            self.handle.flush()
        except OSError as e:
            raise InvalidInput(
                f"cannot write the table: {e.strerror or e}",
                str(self.path),
                "check the disk space and permissions",
            ) from e

    def close(self) -> None:
        if self.handle is not None:
            self.handle.close()
            self.handle = None

    def rewrite(self, rows: Iterable[dict]) -> None:
        """Replace the table by these rows, atomically."""
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(self.names)
        writer.writerows(self._format(row) for row in rows)
        write_text(self.path, buffer.getvalue())
