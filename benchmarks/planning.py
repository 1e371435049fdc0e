"""Planning speed: end to end and the DP alone, scaling, memory, and the NumPy reference.

Each figure is the median of ``--repeats`` runs in this process. The speed-up is the ratio of
the NumPy reference (``tests/dp_reference.py``) to the compiled kernels on the same edge
table and recursion, measured in the same run.

Run::

    python benchmarks/planning.py              # ~2 min on 2 cores
    python benchmarks/planning.py --repeats 3  # quicker

It prints the tables and writes ``benchmarks/results/planning.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

import dpct
from dpct.dp import EdgeTable, Tracking
from dpct.grid import Grid

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from dp_reference import ReferenceTable  # noqa: E402

EXAMPLES = ROOT / "examples"
UR5_LIMITS = {"acceleration": [2.0, 2.0, 2.0, 4.0, 4.0, 4.0], "jerk": [20.0] * 6}


def median_time(function, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        function()
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def scenario(example: str, n1: int, n2: int, **limits) -> dpct.Scenario:
    base = dpct.Scenario.from_toml(EXAMPLES / example)
    robot = base.robot.with_limits(**limits) if limits else base.robot
    return base.replace(robot=robot, n1=n1, n2=n2)


def dp_case(sc: dpct.Scenario, grid: Grid, dynamics, repeats: int, reference: bool) -> dict:
    """Time the edge table and the recursion, compiled and (optionally) NumPy."""
    tracking = Tracking(sc.part_offset, sc.part_speed, sc.window)
    limits = sc.robot.limits
    fast = median_time(lambda: EdgeTable(dynamics, grid, limits).solve(tracking), repeats)
    row = {"dp_seconds": fast, "edges": grid.n1 * len(grid.x2) ** 2}
    if reference:
        plain = median_time(
            lambda: ReferenceTable(dynamics, grid, limits).solve(tracking), max(1, repeats // 3)
        )
        row |= {"reference_seconds": plain, "speedup": plain / fast}
    return row


def run(repeats: int) -> dict:
    dpct.plan(scenario("paper_case1.toml", 10, 20))  # load the compiled kernels
    cases = {
        "paper case 1, 50x100": scenario("paper_case1.toml", 50, 100),
        "paper case 2, 50x100": scenario("paper_case2.toml", 50, 100),
        "ur5 all limits, 100x200": scenario("ur5_tool_down.toml", 100, 200, **UR5_LIMITS),
        "ur5 all limits, 200x400": scenario("ur5_tool_down.toml", 200, 400, **UR5_LIMITS),
    }
    results = {"cases": {}, "scaling": {}}
    for name, sc in cases.items():
        end_to_end = median_time(lambda sc=sc: dpct.plan(sc), repeats)
        plan = dpct.plan(sc)
        tracemalloc.start()
        dpct.plan(sc)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        row = {
            "end_to_end_seconds": end_to_end,
            "peak_memory_mb": peak / 2**20,
            "grid_used": [plan.grid.n1, plan.grid.n2],
            "jerk_method": plan.jerk_method,
        }
        row |= dp_case(sc, plan.grid, plan.dynamics, repeats, reference=plan.grid.n2 <= 400)
        results["cases"][name] = row
    base = scenario("paper_case1.toml", 50, 100)
    for axis, grids in (("N1", [(25, 100), (50, 100), (100, 100), (200, 100)]),
                        ("N2", [(50, 50), (50, 100), (50, 200), (50, 400)])):  # fmt: skip
        rows = []
        for n1, n2 in grids:
            r = np.linspace(0.0, 1.0, 2 * n1 + 1)
            path = dpct.build_joint_path(base.robot, base.line, r, base.q0)
            dynamics = dpct.build_path_dynamics(path)
            grid = Grid.tracking(n1, n2, 2.0 * base.part_speed, base.part_speed)
            rows.append({"n1": n1, "n2": n2} | dp_case(base, grid, dynamics, repeats, False))
        size = np.array([row["n1" if axis == "N1" else "n2"] for row in rows], float)
        seconds = np.array([row["dp_seconds"] for row in rows])
        slope = float(np.polyfit(np.log(size), np.log(seconds), 1)[0])
        results["scaling"][axis] = {"rows": rows, "slope": slope}
    results["machine"] = {"cpu": platform.processor() or platform.machine(), "repeats": repeats}
    return results


def report(results: dict) -> str:
    lines = [
        "| case | grid used | plan end to end [ms] | DP alone [ms] | NumPy reference [ms] "
        "| speed-up | peak memory [MB] |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, row in results["cases"].items():
        reference = row.get("reference_seconds")
        plain = "" if reference is None else f"{1e3 * reference:.1f}"
        ratio = "" if reference is None else f"{row['speedup']:.0f}x"
        lines.append(
            f"| {name} | {row['grid_used'][0]}x{row['grid_used'][1]} ({row['jerk_method']}) "
            f"| {1e3 * row['end_to_end_seconds']:.1f} | {1e3 * row['dp_seconds']:.2f} "
            f"| {plain} | {ratio} "
            f"| {row['peak_memory_mb']:.1f} |"
        )
    for axis, scaling in results["scaling"].items():
        cells = ", ".join(f"{r['n1']}x{r['n2']}: {1e3 * r['dp_seconds']:.2f} ms"
                          for r in scaling["rows"])  # fmt: skip
        lines.append(f"\nDP scaling in {axis} (paper case 1): {cells}; log-log slope "
                     f"{scaling['slope']:.2f}")  # fmt: skip
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)
    results = run(args.repeats)
    print(report(results))
    out = ROOT / "benchmarks" / "results" / "planning.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1))
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
