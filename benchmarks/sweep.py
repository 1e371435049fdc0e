"""Throughput of design sweeps: in one process, on the local pool, and on a Dask LocalCluster.

Two sweeps:

- ``example``: ``examples/sweep_belt_speed.toml``, 11 x 11 points on the paper's case 2
  (about 2/3 of them plan, the rest are infeasible: window too short, jerk limit or joint1
  velocity).
- ``trivial``: 400 points that fail at once (a belt so slow that the window would need more
  than 10^7 dense samples): no planning, so its time per point is the engine's own
  overhead: dispatch, pickling the row back, appending it to the table.

For each engine it measures the sweep's wall time (``dpct.sweep`` from call to return, with
the table written to a temporary directory; pool start-up and, for Dask, connecting and
scattering the sweep included) and the sum of the points' own times (``point_time``: plan,
verify). The overhead per point is (wall x workers - sum of point times) / points: what the
engine adds on top of the work, spread over its workers. The LocalCluster (2 worker
processes, 1 thread each, on loopback) is started once per repeat; its start-up is reported
apart. Figures are medians over the repeats.

Run: ``python benchmarks/sweep.py`` (about 2 minutes on 2 cores); ``--repeats 1`` for a
smoke run. Prints a table and writes ``benchmarks/results/sweep.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import dpct
from dpct.sweeps.run import sweep
from dpct.sweeps.spec import SweepSpec

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "sweep_belt_speed.toml"


def trivial_spec() -> SweepSpec:
    base = dpct.Scenario.from_toml(ROOT / "examples" / "paper_case2.toml")
    return SweepSpec(base, {"belt_speed": {"start": 1e-9, "stop": 2e-9, "num": 400}}, "trivial")


def run(spec: SweepSpec, engine: str, scheduler=None) -> dict:
    workers = {"inline": 1, "pool": 2}.get(engine)
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        result = sweep(spec, out, workers=workers, scheduler=scheduler, progress=False)
        wall = time.perf_counter() - started
    work = sum(row["point_time"] for row in result.rows)
    parallel = 1 if engine == "inline" else 2
    return {
        "wall_s": wall,
        "points_per_s": spec.size / wall,
        "point_time_sum_s": work,
        "overhead_per_point_ms": 1e3 * (wall * parallel - work) / spec.size,
        "counts": result.counts(),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs per figure (median)")
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run: 2 x 2 + 20 points, one repeat")  # fmt: skip
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "sweep.json"))
    args = parser.parse_args(argv)
    from distributed import LocalCluster

    specs = {"example": SweepSpec.from_toml(EXAMPLE), "trivial": trivial_spec()}
    if args.quick:
        example, trivial = specs["example"], specs["trivial"]
        specs = {
            "example": dataclasses.replace(example, axes=tuple(
                dataclasses.replace(axis, values=axis.values[:2]) for axis in example.axes)),
            "trivial": dataclasses.replace(trivial, axes=tuple(
                dataclasses.replace(axis, values=axis.values[:20]) for axis in trivial.axes)),
        }  # fmt: skip
        args.repeats = 1
    runs: dict = {(s, e): [] for s in specs for e in ("inline", "pool", "dask")}
    cluster_start = []
    for repeat in range(args.repeats):
        for name, spec in specs.items():
            for engine in ("inline", "pool"):
                runs[(name, engine)].append(run(spec, engine))
        started = time.perf_counter()
        with LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster:
            cluster_start.append(time.perf_counter() - started)
            for name, spec in specs.items():
                runs[(name, "dask")].append(run(spec, "dask", cluster.scheduler_address))
        print(f"repeat {repeat + 1}/{args.repeats} done", file=sys.stderr)
    figures = {}
    for (name, engine), samples in runs.items():
        keys = ("wall_s", "points_per_s", "point_time_sum_s", "overhead_per_point_ms")
        figures.setdefault(name, {})[engine] = {
            k: statistics.median(s[k] for s in samples) for k in keys
        } | {"counts": samples[0]["counts"]}
    results = {
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "platform": platform.platform(),
        },
        "dpct_version": dpct.__version__,
        "repeats": args.repeats,
        "points": {name: spec.size for name, spec in specs.items()},
        "local_cluster_start_s": statistics.median(cluster_start),
        "sweeps": figures,
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(results, indent=1) + "\n")
    labels = {
        "inline": "one process",
        "pool": "local pool, 2 workers",
        "dask": "LocalCluster, 2 workers",
    }
    print(
        f"\nmedians of {args.repeats} runs; LocalCluster start-up "
        f"{results['local_cluster_start_s']:.2f} s (not in the sweep times)"
    )
    print(
        f"{'sweep':<10}{'engine':<26}{'wall [s]':>10}{'points/s':>10}{'work [s]':>10}"
        f"{'overhead/pt [ms]':>18}"
    )
    for name, engines in figures.items():
        for engine, f in engines.items():
            print(
                f"{name:<10}{labels[engine]:<26}{f['wall_s']:>10.2f}{f['points_per_s']:>10.1f}"
                f"{f['point_time_sum_s']:>10.2f}{f['overhead_per_point_ms']:>18.2f}"
            )
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
