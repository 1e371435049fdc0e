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

import math
import os
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dpct.errors import (
    Blocking,
    ClusterLost,
    InvalidInput,
)
from dpct.numbers import is_count
from dpct.sweeps.engines import connect, quiet_dask, run_dask, run_pool
from dpct.sweeps.point import STATUSES, STRING_COLUMNS, columns, evaluate
from dpct.sweeps.spec import SweepSpec
from dpct.sweeps.table import Table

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
        if name in STRING_COLUMNS or (axis is not None and (axis.is_vector or axis.is_text)):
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


def blocking_kinds(blocking: str) -> list[str]:
    """The kinds of limit in a table's ``blocking`` entry (the maps mark each with a letter).

    For example ``"joint1 velocity; jerk"`` gives ``["velocity", "jerk"]``.
    """
    kinds = []
    for item in filter(None, (part.strip() for part in blocking.split(";"))):
        kind = Blocking.parse(item).kind
        if kind not in kinds:
            kinds.append(kind)
    return kinds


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
        InvalidInput: ``out`` holds another sweep's results or another sweep is writing
            it, the scheduler cannot be reached, or the options are inconsistent.
        ClusterLost: the Dask scheduler was lost, or no worker was left for a minute; the
            points not done have no row, and a rerun with the same ``out`` plans them.
        KeyboardInterrupt: SIGINT (``Terminated`` for SIGTERM, within
            :func:`dpct.interrupts.handled`): the pool is stopped, its workers gone, and the
            table keeps the rows done.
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
    client, own = connect(scheduler) if scheduler is not None else (None, False)
    try:
        return _sweep(spec, out, workers, client, simulate, progress, names)
    except ClusterLost:
        if own and client is not None:
            with quiet_dask():
                client.close(timeout=5)
            own = False
        raise
    finally:
        if own and client is not None:
            client.close()


def _sweep(spec, out, workers, client, simulate, progress, names) -> SweepResult:
    table = Table(Path(out), spec, simulate, names) if out is not None else None
    rows = table.open() if table is not None else {}
    try:
        return _fill(spec, out, workers, client, simulate, progress, names, table, rows)
    finally:
        if table is not None:
            table.release()


def _fill(spec, out, workers, client, simulate, progress, names, table, rows) -> SweepResult:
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
            engine = run_dask(spec, simulate, pending, client, record)
        elif workers == 1 or len(pending) == 1:
            engine = "this process"
            for index in pending:
                record(evaluate(spec, simulate, index))
        else:
            engine = run_pool(spec, simulate, pending, min(workers, len(pending)), record)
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
