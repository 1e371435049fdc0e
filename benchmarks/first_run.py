"""The first run as a newcomer meets it: the cold compile, a warm CLI call and the import.

Each measure is its own fresh process, as a user's shell would start it:

- **cold**: ``dpct plan examples/paper_case1.toml`` with ``NUMBA_CACHE_DIR`` set to an empty
  folder, so that every kernel it needs compiles (the first run after ``pip install .``);
- **warm**: the same command again, the kernels now loaded from that cache;
- **import**: ``python -c "import dpct"`` (the public names load lazily);
- **probe**: a fixed pure-Python loop, before and after the rest, for the phase this VM
  was in: its slow phases run everything up to twice as long.

It also records where a cold plan's compile goes: every kernel that numba compiles from
Python (not the kernels it compiles as their callees), in order, with its start and its
compile time including those callees, from numba's compile events. Each kernel is
compiled once; a later kernel that calls an earlier one links the compiled code.

Run: ``python benchmarks/first_run.py`` (about two minutes on 2 cores); ``--quick`` for a
smoke run, which skips the cold compiles (each takes half a minute) and times the warm call,
on numba's own cache, and the import once. Prints a table and writes
``benchmarks/results/first_run.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "examples" / "paper_case1.toml"
PLAN = [sys.executable, "-m", "dpct.cli", "plan", str(SCENARIO)]

#: Run in a fresh process with an empty cache: the top-level compiles of one plan, as JSON.
TIMELINE = """
import json, sys, time
from numba.core import event
start, depth, top, rows = time.perf_counter(), [0], [], []

class Kernels(event.Listener):
    def on_start(self, e):
        if depth[0] == 0:
            top.append(time.perf_counter())
        depth[0] += 1

    def on_end(self, e):
        depth[0] -= 1
        if depth[0] == 0:
            began = top.pop()
            function = e.data["dispatcher"].py_func
            rows.append({"kernel": f"{function.__module__}.{function.__qualname__}",
                         "start": began - start, "seconds": time.perf_counter() - began})

event.register("numba:compile", Kernels())
import dpct
dpct.plan(dpct.Scenario.from_toml(sys.argv[1]))
json.dump({"total": time.perf_counter() - start, "kernels": rows}, sys.stdout)
"""


def wall(command: list[str], cache: str | None) -> float:
    """The wall time [s] of one command in a fresh process with numba's cache at ``cache``.

    None: numba's own cache (beside the installed package, or the environment's).
    """
    env = os.environ if cache is None else os.environ | {"NUMBA_CACHE_DIR": cache}
    began = time.perf_counter()
    subprocess.run(command, env=env, check=True, capture_output=True, cwd=ROOT)
    return time.perf_counter() - began


#: A fixed CPU workload, timed beside the measures: this VM runs in phases up to twice as
#: slow as each other, and a figure over this probe's time compares across them.
PROBE = "s = 0\nfor i in range(1_000_000):\n    s += i"


def probe() -> float:
    """The median wall time [s] of :data:`PROBE` over three runs, in this process."""
    runs = []
    for _ in range(3):
        began = time.perf_counter()
        exec(PROBE, {})
        runs.append(time.perf_counter() - began)
    return statistics.median(runs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="cold runs (warm: 7)")
    parser.add_argument("--quick", action="store_true", help="no cold compiles, one warm run")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/first_run.json")
    args = parser.parse_args()
    results: dict = {
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
        "scenario": SCENARIO.name,
    }
    results["probe_seconds"] = [probe()]
    with tempfile.TemporaryDirectory() as shared:
        if args.quick:
            wall(PLAN, None)  # compiles only what numba's own cache lacks, untimed
            results["warm_seconds"] = [wall(PLAN, None)]
        else:
            cold = []
            for _ in range(args.repeats):
                with tempfile.TemporaryDirectory() as empty:
                    cold.append(wall(PLAN, empty))
            results["cold_seconds"] = cold
            with tempfile.TemporaryDirectory() as empty:
                done = subprocess.run(
                    [sys.executable, "-c", TIMELINE, str(SCENARIO)],
                    env=os.environ | {"NUMBA_CACHE_DIR": empty},
                    check=True,
                    capture_output=True,
                    text=True,
                    cwd=ROOT,
                )
                results["timeline"] = json.loads(done.stdout)
            wall(PLAN, shared)
            results["warm_seconds"] = [wall(PLAN, shared) for _ in range(7)]
        import_ = [sys.executable, "-c", "import dpct"]
        results["import_seconds"] = [wall(import_, shared) for _ in range(1 if args.quick else 7)]
    results["probe_seconds"].append(probe())
    rows = [
        ("warm `dpct plan`", "warm_seconds"),
        ("`import dpct`", "import_seconds"),
        ("CPU probe (before, after)", "probe_seconds"),
    ]
    if "cold_seconds" in results:
        rows.insert(0, ("cold `dpct plan` (numba's cache empty)", "cold_seconds"))
    print(f"| {SCENARIO.name} | median [s] | runs [s] |\n|---|---|---|")
    for label, key in rows:
        runs = results[key]
        listed = ", ".join(f"{r:.2f}" for r in runs)
        print(f"| {label} | {statistics.median(runs):.2f} | {listed} |")
    if "cold_seconds" in results:
        ratio = statistics.median(results["cold_seconds"]) / statistics.median(
            results["probe_seconds"]
        )
        print(f"\ncold plan / CPU probe: {ratio:.1f}")
    if "timeline" in results:
        timeline = results["timeline"]
        print(f"\nWhere one cold plan's compile goes ({timeline['total']:.1f} s in all):\n")
        print("| kernel | starts at [s] | compiles in [s], with its callees |\n|---|---|---|")
        for row in timeline["kernels"]:
            print(f"| `{row['kernel']}` | {row['start']:.1f} | {row['seconds']:.2f} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
