"""A sweep's faults: signals at any moment, a killed parent, a lost Dask cluster.

Each test runs ``dpct sweep`` as a subprocess in its own session, so that its descendants
(the forkserver, the resource tracker, the workers) are found by their session id in /proc
even once they have lost their parent, and a signal can be sent to the whole group as a
terminal's Ctrl-C is.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dpct.sweeps.point import TIMING_COLUMNS
from dpct.sweeps.run import sweep

from conftest import EXAMPLES, ROOT
from processes import gone, session

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses /proc")

#: Six points that each plan afresh (n1 varies fastest, and a re-plan needs the same n1),
#: about 0.5 s each: long enough to be caught running.
SLOW = f"""
base = "{EXAMPLES / "paper_case2.toml"}"
[axes]
belt_speed = [0.1]
part_offset = [0.1, 0.2]
n1 = [60, 64, 68]
n2 = [1500]
"""
DPCT = [str(Path(sys.executable).parent / "dpct")]
ENV = {"PYTHONPATH": str(ROOT / "src"), **os.environ}


@pytest.fixture(scope="module")
def slow(tmp_path_factory):
    """The sweep file, and its rows from a clean run in this process."""
    path = tmp_path_factory.mktemp("faults") / "slow.toml"
    path.write_text(SLOW)
    return path, deterministic(sweep(path, workers=1, progress=False).rows)


def deterministic(rows):
    return [{k: str(v) for k, v in row.items() if k not in TIMING_COLUMNS} for row in rows]


def kill_quietly(pid: int) -> None:
    with contextlib.suppress(OSError):
        os.kill(pid, signal.SIGKILL)


def start(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [*DPCT, "sweep", *args],
        env=ENV,
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_until(condition, timeout: float = 60.0, what: str = "") -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.01)


def rows_done(table: Path) -> int:
    return max(0, len(table.read_text().splitlines()) - 1) if table.exists() else 0


def whole_rows(table: Path) -> list[dict]:
    """The table's rows, each checked whole: a full set of fields, ended by a newline."""
    if not table.exists():
        return []
    text = table.read_text()
    assert text == "" or text.endswith("\n")
    rows = list(csv.DictReader(text.splitlines()))
    assert all(None not in row and None not in row.values() for row in rows)
    assert all(row["status"] in ("ok", "infeasible", "invalid") for row in rows)
    return rows


def finish(process: subprocess.Popen, timeout: float = 30.0) -> tuple[int, list[str], float]:
    """Its exit code, its stderr lines, and how long it took to end [s]."""
    started = time.monotonic()
    try:
        _, err = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        raise AssertionError(f"the sweep did not end within {timeout} s of the signal") from None
    return process.returncode, err.splitlines(), time.monotonic() - started


CODES = {"SIGINT": 130, "SIGTERM": 143, "SIGKILL": -signal.SIGKILL}
WHAT = {"SIGINT": "interrupted", "SIGTERM": "terminated (SIGTERM)"}


@pytest.mark.parametrize(
    ("signals", "moment"),
    [
        (["SIGINT", "SIGINT"], "running"),
        (["SIGINT", "SIGINT", "SIGINT"], "starting"),
        (["SIGTERM"], "running"),
        (["SIGINT"], "forking"),
        (["SIGKILL"], "running"),
    ],
)
def test_a_signal_ends_the_sweep_cleanly_and_it_resumes(slow, tmp_path, signals, moment):
    path, clean = slow
    out = tmp_path / "out"
    table = out / "results.csv"
    process = start(str(path), "--out", str(out), "--workers", "2")
    try:
        if moment == "starting":  # the forkserver is importing dpct, no worker yet
            wait_until(
                lambda: any("forkserver" in c for _, c in session(process.pid)),
                what="the pool's forkserver",
            )
        elif moment == "forking":  # a first worker is forked, and loads the sweep
            wait_until(
                lambda: sum("forkserver" in c for _, c in session(process.pid)) >= 2,
                what="a first worker",
            )
        else:
            wait_until(lambda: rows_done(table) >= 1, what="a first row")
        assert process.poll() is None
        # The whole group, as a terminal's Ctrl-C; SIGKILL only the sweep, as the OOM
        # killer does, so that its children must notice it is gone.
        for number, name in enumerate(signals):
            if number:
                time.sleep(0.05)
            if name == "SIGKILL":
                os.kill(process.pid, signal.SIGKILL)
            else:
                os.killpg(process.pid, getattr(signal, name))
        code, err, _ = finish(process)
    finally:
        left = gone(process.pid)
    assert code == CODES[signals[0]]
    if signals[0] != "SIGKILL":  # its resource tracker may warn of the semaphores it frees
        assert err == [
            f"dpct: error: {WHAT[signals[0]]} ({table} keeps the points done); rerun the "
            "same command to resume"
        ]
    assert left == []  # no worker, forkserver or resource tracker outlives the sweep
    done = whole_rows(table)
    assert len(done) < len(clean)
    resumed = sweep(path, out, workers=1, progress=False)
    assert len(resumed.computed) == len(clean) - len(done)
    assert deterministic(resumed.rows) == clean


def test_a_second_sweep_on_the_same_directory_is_refused(slow, tmp_path):
    path, _ = slow
    out = tmp_path / "out"
    first = start(str(path), "--out", str(out), "--workers", "1")
    try:
        wait_until(lambda: (out / "results.csv").exists(), what="the first sweep's table")
        second = start(str(path), "--out", str(out), "--workers", "1")
        code, err, _ = finish(second)
        assert code == 2
        assert err == [
            f"dpct: error: another sweep is writing this results directory ({out}); wait for "
            "it to end, or use another --out directory"
        ]
        assert first.poll() is None
        first.send_signal(signal.SIGINT)
        assert finish(first)[0] == 130
    finally:
        gone(first.pid)
        if first.poll() is None:
            first.kill()


# -------------------------------------------------------------------- Dask


class Cluster:
    """A scheduler and its workers on loopback, each a subprocess in its own session."""

    def __init__(self, directory: Path, workers: int) -> None:
        self.directory = directory
        file = directory / f"scheduler-{len(list(directory.glob('scheduler-*')))}.json"
        self.scheduler = self._spawn(
            "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
            "--scheduler-file", str(file),
        )  # fmt: skip
        self.workers: list[subprocess.Popen] = []
        try:
            wait_until(file.exists, 60, "the scheduler")
            time.sleep(0.2)
            self.address = json.loads(file.read_text())["address"]
            for _ in range(workers):
                self.add_worker()
        except BaseException:
            self.close()
            raise

    def _spawn(self, *args: str) -> subprocess.Popen:
        return subprocess.Popen(
            [str(Path(sys.executable).parent / "dask"), *args],
            env=ENV,
            start_new_session=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )

    def add_worker(self) -> subprocess.Popen:
        worker = self._spawn(
            "worker", self.address, "--host", "127.0.0.1", "--nthreads", "1",
            "--no-nanny", "--no-dashboard",
        )  # fmt: skip
        self.workers.append(worker)
        return worker

    @staticmethod
    def kill(process: subprocess.Popen) -> None:
        with contextlib.suppress(OSError):
            os.killpg(process.pid, signal.SIGKILL)
        process.wait(10)

    def close(self) -> None:
        for process in [self.scheduler, *self.workers]:
            self.kill(process)


@pytest.fixture
def cluster(tmp_path):
    clusters: list[Cluster] = []

    def make(workers: int) -> Cluster:
        clusters.append(Cluster(tmp_path, workers))
        return clusters[-1]

    yield make
    for made in clusters:
        made.close()


def test_a_lost_scheduler_is_reported_and_a_rerun_resumes(slow, tmp_path, cluster):
    path, clean = slow
    out = tmp_path / "out"
    table = out / "results.csv"
    first = cluster(2)
    process = start(str(path), "--out", str(out), "--scheduler", first.address)
    try:
        wait_until(lambda: rows_done(table) >= 1, what="a first row")
        first.kill(first.scheduler)
        code, err, _ = finish(process)
    finally:
        left = gone(process.pid)
    assert code == 4, "\n".join(err)
    assert err == [
        f"dpct: error: lost the Dask scheduler in the middle of the sweep ({first.address}); "
        "start the cluster again (or use another) and rerun the same command: the points "
        "done are kept, and the others are planned"
    ]
    assert left == []
    done = whole_rows(table)  # no 'error' row: the points not done are left to the rerun
    assert 1 <= len(done) < len(clean)
    first.close()
    second = cluster(1)
    resumed = sweep(path, out, scheduler=second.address, progress=False)
    assert len(resumed.computed) == len(clean) - len(done)
    assert deterministic(resumed.rows) == clean


class _LostOnFetch:
    """A finished future whose result is lost with the scheduler while it is fetched."""

    status = "finished"

    def __init__(self, client):
        self.client = client

    def result(self):
        from concurrent.futures import CancelledError

        self.client.status = "connecting"  # what distributed's client does when it loses it
        raise CancelledError("scheduler-connection-lost")


class _LosingClient:
    """Just enough of a ``distributed.Client`` for :func:`run_dask`'s bookkeeping."""

    status = "running"
    scheduler = type("Scheduler", (), {"address": "tcp://127.0.0.1:1"})()

    def submit(self, *args, **kwargs):
        return _LostOnFetch(self)

    def as_current(self):
        return contextlib.nullcontext()

    def cancel(self, futures):
        pass


def test_a_result_lost_with_the_scheduler_is_a_lost_cluster(slow, monkeypatch):
    """The race CI met: a task done just as the scheduler died, whose row cannot be fetched."""
    import distributed

    from dpct.errors import ClusterLost
    from dpct.sweeps.engines import run_dask
    from dpct.sweeps.spec import SweepSpec

    monkeypatch.setattr(distributed, "wait", lambda futures, *a, **k: (set(futures), set()))
    rows = []
    with pytest.raises(ClusterLost, match="lost the Dask scheduler in the middle of the sweep"):
        run_dask(SweepSpec.from_toml(slow[0]), False, [0, 1], _LosingClient(), rows.append)
    assert rows == []


def test_points_of_workers_that_die_run_on_the_others_and_on_new_ones(slow, tmp_path, cluster):
    path, clean = slow
    out = tmp_path / "out"
    table = out / "results.csv"
    made = cluster(2)
    process = start(str(path), "--out", str(out), "--scheduler", made.address)
    try:
        wait_until(lambda: rows_done(table) >= 1, what="a first row")
        made.kill(made.workers[0])  # one of two: the other takes its points
        wait_until(lambda: rows_done(table) >= 2 or process.poll() is not None, what="a row")
        made.kill(made.workers[1])  # then none, until a new one comes
        time.sleep(1.0)
        made.add_worker()
        code, err, _ = finish(process, timeout=60)
    finally:
        gone(process.pid)
    assert (code, err) == (0, [])
    assert len(whole_rows(table)) == len(clean)  # every point, and none an 'error'
    result = sweep(path, out, workers=1, progress=False)
    assert result.computed == () and deterministic(result.rows) == clean
