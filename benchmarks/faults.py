"""The slow fault suite: a large seeded fuzz, and signals at many moments of real runs.

Two parts, each bounded in count and time:

- **fuzz**: ``--cases`` mutated scenarios of every shipped example (``tests/fuzzing.py``),
  each planned by its own ``dpct plan`` process under a ``--timeout``. A case passes when it
  exits 0, 2 or 3 in time, with one ``dpct: error:`` line when it fails.
- **signals**: ``dpct plan`` (with ``--json``, ``--csv`` and ``--plots``), ``dpct plan --html``
  and ``dpct sweep`` (a 6-point sweep on the local pool), each started in a session of its
  own and sent SIGINT, SIGTERM or SIGKILL at ``--moments`` delays spread over the run's own
  length (measured first). A run passes when, within 10 s of the signal, nothing of its
  session is left, no socket of it listens, it exits 130 or 143 with one line (SIGKILL:
  killed), and its folder holds no output of the interrupted kind: ``plan`` none at all (or
  complete files, when the signal came after the move), ``sweep`` a whole-row table that a
  rerun completes to the clean run's rows.

The quick tests (``tests/test_fuzz.py``, ``tests/test_faults_*.py``) hold the same properties
on fewer cases. Run: ``python benchmarks/faults.py`` (about 20 minutes on 2 cores);
``--quick`` for a smoke run. Prints a table and writes ``benchmarks/results/faults.json``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import dpct

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from fuzzing import cases  # noqa: E402
from processes import listening, session  # noqa: E402

EXAMPLES = ROOT / "examples"
#: Every example that ``dpct plan`` takes (the sweep file and the arms table are not scenarios).
PLANNABLE = sorted(
    p.name for p in EXAMPLES.glob("*.toml") if p.stem not in {"arms", "sweep_belt_speed"}
)
DPCT = [sys.executable, "-m", "dpct.cli"]
SWEEP = """base = "{base}"

[axes]
belt_speed = {{start = 0.1, stop = 0.2, num = 3}}
part_offset = {{start = 0.1, stop = 0.2, num = 2}}
"""


def fuzz(count: int, seed: int, timeout: float) -> dict:
    """Plan each mutated case in its own process; count the outcomes."""
    outcomes: Counter = Counter()
    failures, seconds = [], []
    with tempfile.TemporaryDirectory() as folder:
        for case in cases(PLANNABLE, count, seed):
            path = Path(folder) / "scenario.toml"
            path.write_text(case.text)
            started = time.perf_counter()
            try:
                done = subprocess.run([*DPCT, "plan", str(path)], capture_output=True, text=True,
                                      timeout=timeout, cwd=folder)  # fmt: skip
                code, err = done.returncode, done.stderr
            except subprocess.TimeoutExpired:
                code, err = "timeout", ""
            seconds.append(time.perf_counter() - started)
            outcomes[str(code)] += 1
            lines = [x for x in err.splitlines() if not x.startswith("dpct: warning:")]
            one_line = code == 0 or (len(lines) == 1 and lines[0].startswith("dpct: error: "))
            if code not in (0, 2, 3) or not one_line:
                failures.append({"example": case.example, "mutation": case.mutation,
                                 "exit": code, "stderr": err[-500:]})  # fmt: skip
    return {
        "cases": count,
        "seed": seed,
        "outcomes": dict(outcomes),
        "median_s": statistics.median(seconds),
        "max_s": max(seconds),
        "failures": failures,
    }


def _commands(folder: Path) -> dict[str, list[str]]:
    (folder / "sweep.toml").write_text(SWEEP.format(base=EXAMPLES / "paper_case1.toml"))
    case1 = str(EXAMPLES / "paper_case1.toml")
    return {
        "plan": [*DPCT, "plan", case1, "--json", "a.json", "--csv", "a.csv", "--plots", "p"],
        "plan --html": [*DPCT, "plan", case1, "--html", "a.html"],
        "sweep": [*DPCT, "sweep", "sweep.toml", "--out", "table", "--workers", "2"],
    }


def _rows(table: Path) -> list[list[str]]:
    """The table's rows without the point time, which differs from run to run."""
    with open(table / "results.csv", newline="") as handle:
        rows = list(csv.reader(handle))
    keep = [i for i, name in enumerate(rows[0]) if name not in {"point_time", "solve_time"}]
    return sorted([row[i] for i in keep] for row in rows[1:])


def signals(moments: int) -> dict:
    """Each command, each signal, at ``moments`` delays over the command's own length."""
    results: dict = {}
    with tempfile.TemporaryDirectory() as scratch:
        lengths, clean = {}, {}
        for name, command in _commands(Path(scratch)).items():  # the run's length, and rows
            folder = Path(tempfile.mkdtemp(dir=scratch))
            _commands(folder)
            started = time.perf_counter()
            subprocess.run(command, cwd=folder, capture_output=True, timeout=600, check=True)
            lengths[name] = time.perf_counter() - started
            if name == "sweep":
                clean[name] = _rows(folder / "table")
        for name in lengths:
            for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
                for k in range(moments):
                    delay = lengths[name] * (k + 0.5) / moments
                    folder = Path(tempfile.mkdtemp(dir=scratch))
                    command = _commands(folder)[name]
                    outcome = _signalled(command, folder, signum, delay, name, clean.get(name))
                    results.setdefault(name, []).append(
                        {"signal": signal.Signals(signum).name, "delay_s": delay} | outcome
                    )
    return {"lengths_s": lengths, "runs": results}


def _signalled(command, folder: Path, signum, delay: float, name: str, clean) -> dict:
    log = folder.parent / f"{folder.name}.stderr"  # not a pipe: an orphan would hold it open
    with open(log, "w") as stderr:
        process = subprocess.Popen(
            command, cwd=folder, stdout=subprocess.DEVNULL, stderr=stderr, start_new_session=True
        )
    time.sleep(delay)
    members = [pid for pid, _ in session(process.pid)]
    sockets_before = listening(members)
    sent = time.perf_counter()
    os.kill(process.pid, signum)  # the run's own process, as `kill PID` does
    try:
        process.wait(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
        return {"ok": False, "why": "did not end within 60 s"}
    ended = time.perf_counter() - sent
    err = log.read_text()
    deadline = time.monotonic() + 10
    while [pid for pid, _ in session(process.pid)] and time.monotonic() < deadline:
        time.sleep(0.1)
    left = [pid for pid, _ in session(process.pid)]
    problems = []
    if left:
        problems.append(f"{len(left)} processes left")
        os.killpg(process.pid, signal.SIGKILL)
    if listening(members):
        problems.append("a socket still listens")
    code = process.returncode
    # the signal came after the run's work, as it exited: its outputs are all there
    finished = code in (0, -signum) and _complete(folder, name)
    lines = err.strip().splitlines()
    if signum != signal.SIGKILL and not finished:
        if code != 128 + signum:
            problems.append(f"exit {code}, not {128 + signum}")
        if len(lines) != 1 or not lines[0].startswith("dpct: error: "):
            problems.append(f"stderr is not one error line: {err[-300:]!r}")
    problems += _leftovers(folder, name, clean, finished, signum == signal.SIGKILL)
    return {
        "exit": code,
        "seconds_to_exit": ended,
        "sockets_while_running": sockets_before,
        "ok": not problems,
        "why": "; ".join(problems),
    }


def _complete(folder: Path, name: str) -> bool:
    """Whether every output of the command is in place."""
    expected = {
        "plan": ["a.json", "a.csv", "p/phase_plane.png"],
        "plan --html": ["a.html"],
        "sweep": ["table/sweep.json"],
    }[name]
    return all((folder / path).is_file() for path in expected)


def _leftovers(folder: Path, name: str, clean, finished: bool, killed: bool) -> list[str]:
    """What the interrupted run left that it should not have."""
    problems = []
    files = [p for p in folder.rglob("*") if p.is_file() and p.name != "sweep.toml"]
    stale = [p for p in files if p.name.startswith(".") and p.name.endswith(".dpct-tmp")]
    if stale and not killed:
        problems.append(f"{len(stale)} temporary files left")
    outputs = [p for p in files if p not in stale]
    if name.startswith("plan") and outputs:
        try:
            for path in outputs:
                if path.suffix == ".json":
                    json.loads(path.read_text())
        except ValueError:
            problems.append("a torn JSON output")
        if not finished and not killed and outputs:
            problems.append(f"{len(outputs)} outputs written by an interrupted run")
    if name == "sweep" and (folder / "table" / "results.csv").exists():
        rerun = subprocess.run(_commands(folder)["sweep"], cwd=folder, capture_output=True,
                               text=True, timeout=600)  # fmt: skip
        if rerun.returncode != 0:
            problems.append(f"the rerun exits {rerun.returncode}: {rerun.stderr[-300:]!r}")
        elif _rows(folder / "table") != clean:
            problems.append("the resumed table differs from a clean run's")
    return problems


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=300, help="fuzzed scenarios")
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--timeout", type=float, default=120.0, help="per fuzzed case [s]")
    parser.add_argument("--moments", type=int, default=5, help="signal delays per command")
    parser.add_argument("--quick", action="store_true", help="a smoke run: 4 cases, 1 moment")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "faults.json"))
    args = parser.parse_args(argv)
    if args.quick:
        args.cases, args.moments = 4, 1
    started = time.perf_counter()
    results = {
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "platform": platform.platform(),
        },
        "dpct_version": dpct.__version__,
        "fuzz": fuzz(args.cases, args.seed, args.timeout),
        "signals": signals(args.moments),
    }
    results["wall_s"] = time.perf_counter() - started
    Path(args.out).write_text(json.dumps(results, indent=1) + "\n")
    fuzzed = results["fuzz"]
    print(f"fuzz      {fuzzed['cases']} cases: {fuzzed['outcomes']}, median "
          f"{fuzzed['median_s']:.2f} s, max {fuzzed['max_s']:.1f} s, "
          f"{len(fuzzed['failures'])} failures")  # fmt: skip
    print(f"{'command':12} {'signal':8} {'runs':>4} {'ok':>4} {'median s to exit':>17}")
    failed = len(fuzzed["failures"])
    for name, runs in results["signals"]["runs"].items():
        for sig in ("SIGINT", "SIGTERM", "SIGKILL"):
            these = [r for r in runs if r["signal"] == sig]
            ok = sum(r["ok"] for r in these)
            failed += len(these) - ok
            exits = [r["seconds_to_exit"] for r in these if "seconds_to_exit" in r]
            median = statistics.median(exits) if exits else float("nan")
            print(f"{name:12} {sig:8} {len(these):>4} {ok:>4} {median:>17.2f}")
            for r in these:
                if not r["ok"]:
                    print(f"    at {r['delay_s']:.2f} s: {r['why']}")
    print(f"wrote {args.out}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
