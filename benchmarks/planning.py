"""Planning speed: end to end and the DP alone, scaling, memory, and the NumPy reference.

Each figure is the median of ``--repeats`` runs in this process. The speed-up is the ratio of
the NumPy reference (:mod:`dpct.planning.reference`) to the compiled kernels on the same edge
table and recursion, measured in the same run. "Re-plan" is ``dpct.plan(moved,
reuse=earlier)`` for the part seen 1 % of the line later: the IK and path dynamics of the
earlier plan are reused. "Moving re-plan" is ``dpct.replan`` halfway from the motion's start
to the catch, from the arm's state then: for the part seen 1 mm ahead of its prediction (the
belt's speed, and so the edge table, unchanged) and for a belt 2 % faster (a new edge table).
The profile splits one plan into its stages (cProfile, cumulative). Last, every shipped
example is planned with the tracking and the catch objective, side by side.

Run::

    python benchmarks/planning.py              # ~2 min on 2 cores
    python benchmarks/planning.py --repeats 3  # quicker
    python benchmarks/planning.py --out F      # write the JSON elsewhere (e.g. an old checkout)

It prints the tables and writes ``benchmarks/results/planning.json``.
"""

from __future__ import annotations

import argparse
import cProfile
import inspect
import json
import platform
import pstats
import statistics
import time
import tracemalloc
from pathlib import Path

import numpy as np

import dpct
from dpct.planning.dp import EdgeTable, Tracking
from dpct.planning.grid import Grid
from dpct.planning.reference import ReferenceTable
from first_run import probe  # benchmarks/: the VM's phase

ROOT = Path(__file__).resolve().parents[1]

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


#: Stages of a plan, by the functions that run each (file name, function name).
STAGES = {
    "IK along the line": (("joint_path.py", "build_joint_path"),),
    "path dynamics": (("path_dynamics.py", "build_path_dynamics"),),
    "edge tables": (("dp.py", "__init__"),),
    "recursions": (("dp.py", "solve"),),
    "dense trajectory": (("plan_result.py", "sample_path"),),
    # the continuous-time stage: the smoothed r(t) and the checks of jerk and torque rate
    "smoothing and checks": (
        ("motion.py", "state"),
        ("dense.py", "excess"),
        ("dense.py", "rate_ratio"),
    ),
}


def profile(sc: dpct.Scenario) -> dict:
    """Cumulative seconds of each stage of one plan, and the plan's total, under cProfile."""
    profiler = cProfile.Profile()
    profiler.enable()
    dpct.plan(sc)
    profiler.disable()
    stats = pstats.Stats(profiler).stats
    stages = dict.fromkeys(STAGES, 0.0)
    for (filename, _, function), (_, _, _, cumulative, _) in stats.items():
        for stage, functions in STAGES.items():
            if any(filename.endswith(file) and function == name for file, name in functions):
                stages[stage] += cumulative
    total = sum(v[3] for k, v in stats.items() if k[2] == "plan" and k[0].endswith("planner.py"))
    return {"total_seconds": total} | {f"{k} seconds": v for k, v in stages.items()}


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


def exact_jerk(repeats: int, quick: bool = False) -> list[dict]:
    """Both jerk recursions (docs/design.md §2.4) on paper case 2, on rows like those the planner
    refines to (its x2_max and spacing): DP recursion alone, and the NumPy reference of the
    exact one up to 200 rows.
    """
    sc = scenario("paper_case2.toml", 50, 100)
    r = np.linspace(0.0, 1.0, 2 * sc.n1 + 1)
    dynamics = dpct.build_path_dynamics(dpct.build_joint_path(sc.robot, sc.line, r, sc.q0))
    refined = dpct.plan(sc).grid
    x2_max, spacing = refined.x2_max, refined.spacing
    tracking = Tracking(sc.part_offset, sc.part_speed, sc.window)
    rows = []
    for n2 in (40,) if quick else (100, 200, 400):
        grid = Grid.tracking(sc.n1, n2, x2_max, sc.part_speed, spacing)
        table = EdgeTable(dynamics, grid, sc.robot.limits)
        row = {"n1": sc.n1, "n2": n2, "x2_max": x2_max, "spacing": spacing}
        for method in ("pointer", "exact"):
            solution = table.solve(tracking, 0.0, method)
            row[f"{method}_cost"] = None if solution is None else solution.cost
            row[f"{method}_seconds"] = median_time(
                lambda t=table, m=method: t.solve(tracking, 0.0, m), repeats if n2 < 400 else 1
            )
        if n2 <= 200:
            plain = ReferenceTable(dynamics, grid, sc.robot.limits)
            row["reference_seconds"] = median_time(
                lambda p=plain: p.solve(tracking, 0.0, "exact"), max(1, repeats // 3)
            )
            row["speedup"] = row["reference_seconds"] / row["exact_seconds"]
        rows.append(row)
    return rows


def run(repeats: int, quick: bool = False) -> dict:
    """Every figure; ``quick``: a smoke run on small grids (for CI), not for the results."""
    dpct.plan(scenario("paper_case1.toml", 10, 20))  # load the compiled kernels
    probes = [probe()]
    cases = {
        "paper case 1, 50x100": scenario("paper_case1.toml", 50, 100),
        "paper case 2, 50x100": scenario("paper_case2.toml", 50, 100),
        "ur5 all limits, 100x200": scenario("ur5_tool_down.toml", 100, 200, **UR5_LIMITS),
        "ur5 all limits, 200x400": scenario("ur5_tool_down.toml", 200, 400, **UR5_LIMITS),
        "ur10 example, 100x200": scenario("ur10_tool_down.toml", 100, 200),
        "paper case 2 on the samples, 50x100": scenario("paper_case2_samples.toml", 50, 100),
    }
    if quick:
        cases = {
            "paper case 1, 20x40": scenario("paper_case1.toml", 20, 40),
            "ur5 all limits, 20x40": scenario("ur5_tool_down.toml", 20, 40, **UR5_LIMITS),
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
            "check": plan.scenario.check,
            "smoothing_seconds": plan.smoothing,
            "settling_time": plan.settling_time,
        }
        if "reuse" in inspect.signature(dpct.plan).parameters:  # older checkouts have none
            moved = sc.replace(part_start=sc.part_start + 0.01 * sc.line.delta)
            row["replan_seconds"] = median_time(
                lambda m=moved, p=plan: dpct.plan(m, reuse=p), repeats
            )
        if hasattr(dpct, "replan") and plan.settling_time:  # from the moving arm, mid-catch
            t = 0.5 * (plan.dwell + plan.settling_time)
            seen = sc.part_position(t) + 1e-3 * sc.line.direction
            row["moving_replan_seconds"] = median_time(
                lambda p=plan, t=t, seen=seen: dpct.replan(p, t, part_position=seen), repeats
            )
            row["moving_replan_new_speed_seconds"] = median_time(
                lambda p=plan, t=t, v=1.02 * sc.belt_velocity: dpct.replan(p, t, belt_velocity=v),
                repeats,
            )
        row |= dp_case(sc, plan.grid, plan.dynamics, repeats, reference=plan.grid.n2 <= 400)
        row["profile"] = profile(sc)
        results["cases"][name] = row
    results["exact_jerk"] = exact_jerk(repeats, quick)
    results["catch_vs_tracking"] = catch_vs_tracking(repeats, quick)
    results["curved_vs_straight"] = curved_vs_straight(repeats, quick)
    base = scenario("paper_case1.toml", 50, 100)
    scaling = (("N1", [(25, 100), (50, 100), (100, 100), (200, 100)]),
               ("N2", [(50, 50), (50, 100), (50, 200), (50, 400)]))  # fmt: skip
    if quick:
        scaling = (("N1", [(10, 20), (20, 20)]), ("N2", [(10, 20), (10, 40)]))
    for axis, grids in scaling:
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
    results["probe_seconds"] = [*probes, probe()]  # before and after
    return results


#: The examples that plan a part (not the sweep file, the arms table or the time traverse).
CATCH_EXAMPLES = sorted(
    p.name for p in EXAMPLES.glob("*.toml") if p.stem not in {"arms", "sweep_belt_speed"}
)


def catch_vs_tracking(repeats: int, quick: bool) -> dict:
    """Each example planned with ``kind = "tracking"`` and ``kind = "catch"``, side by side.

    A row holds, for each objective, the median plan time [s] and the settling time [s], or
    the error's class where the objective has no plan (paper case 2's window, say).
    """
    names = ["paper_case1.toml", "paper_case2_samples.toml"] if quick else CATCH_EXAMPLES
    rows = {}
    for name in names:
        base = dpct.Scenario.from_toml(EXAMPLES / name)
        row = {}
        for kind in ("tracking", "catch"):
            try:  # (a traverse's example has no conveyor to track)
                sc = base.replace(objective=kind, cost=None)
                plan = dpct.plan(sc)
            except dpct.DpctError as e:
                row[kind] = {"error": type(e).__name__}
                continue
            row[kind] = {
                "seconds": median_time(lambda sc=sc: dpct.plan(sc), repeats),
                "settling_time": plan.settling_time,
            }
        if all("seconds" in row[kind] for kind in ("tracking", "catch")):
            row["ratio"] = row["catch"]["seconds"] / row["tracking"]["seconds"]
        rows[name] = row
    return rows


def _straightened(curved: dpct.Scenario) -> dpct.Scenario:
    """A curved scenario's straight twin: a line as long as its path along its chord, the
    part as far behind along a straight belt of the same speed."""
    path, start = curved.line, curved.hand_start
    chord = (path.end - start) / np.linalg.norm(path.end - start)
    changes = {"hand_path": None, "belt_arc": None, "hand_end": start + path.length * chord}
    if curved.tracks_part:
        behind = (curved.ride_start - curved.part_offset) * path.length
        changes |= {
            "part_start": start - behind * chord,
            "belt_velocity": curved.belt_speed * chord,
        }
    return curved.replace(**changes)


def curved_vs_straight(repeats: int, quick: bool) -> dict:
    """Each curved example against its straight twin of the same length, grid and limits.

    The plan end to end, and the IK along the path alone (:func:`dpct.build_joint_path` on
    the plan's columns): a curved path runs its continuation from Python over the compiled
    IK, a line in one kernel.
    """
    names = ["ur10_curved_belt.toml"] if quick else [
        "ur5_helix_traverse.toml", "ur5_rotary_table.toml", "ur10_curved_belt.toml"
    ]  # fmt: skip
    rows = {}
    for name in names:
        curved = dpct.Scenario.from_toml(EXAMPLES / name)
        row = {}
        for label, sc in (("curved", curved), ("straight", _straightened(curved))):
            plan = dpct.plan(sc)
            r = np.linspace(0.0, 1.0, 2 * sc.n1 + 1)
            row[label] = {
                "seconds": median_time(lambda sc=sc: dpct.plan(sc), repeats),
                "ik_seconds": median_time(
                    lambda sc=sc, r=r: dpct.build_joint_path(sc.robot, sc.line, r, sc.seed), repeats
                ),
                "length": sc.line.length,
                "settling_time": plan.settling_time if sc.tracks_part else plan.tf,
            }
        row["ratio"] = row["curved"]["seconds"] / row["straight"]["seconds"]
        row["ik_ratio"] = row["curved"]["ik_seconds"] / row["straight"]["ik_seconds"]
        rows[name] = row
    return rows


def report(results: dict) -> str:
    lines = [
        "| case | grid used | check, window w | plan end to end [ms] | re-plan [ms] "
        "| moving re-plan, part 1 mm on / belt +2 % [ms] "
        "| DP alone [ms] | NumPy reference [ms] | speed-up | peak memory [MB] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, row in results["cases"].items():
        reference = row.get("reference_seconds")
        plain = "" if reference is None else f"{1e3 * reference:.1f}"
        ratio = "" if reference is None else f"{row['speedup']:.0f}x"
        replan = f"{1e3 * row['replan_seconds']:.1f}" if "replan_seconds" in row else ""
        moving = (
            f"{1e3 * row['moving_replan_seconds']:.1f} / "
            f"{1e3 * row['moving_replan_new_speed_seconds']:.1f}"
            if "moving_replan_seconds" in row
            else ""
        )
        lines.append(
            f"| {name} | {row['grid_used'][0]}x{row['grid_used'][1]} ({row['jerk_method']}) "
            f"| {row.get('check', 'nodes')}, {1e3 * row.get('smoothing_seconds', 0.0):.0f} ms "
            f"| {1e3 * row['end_to_end_seconds']:.1f} | {replan} | {moving} "
            f"| {1e3 * row['dp_seconds']:.2f} "
            f"| {plain} | {ratio} | {row['peak_memory_mb']:.1f} |"
        )
    lines += ["", "Where one plan's time goes (cProfile, cumulative ms):", "",
              "| case | total | " + " | ".join(STAGES) + " |",
              "|---|---|" + "---|" * len(STAGES)]  # fmt: skip
    for name, row in results["cases"].items():
        stages = row["profile"]
        cells = " | ".join(f"{1e3 * stages[f'{k} seconds']:.1f}" for k in STAGES)
        lines.append(f"| {name} | {1e3 * stages['total_seconds']:.1f} | {cells} |")
    lines += [
        "",
        "Jerk recursions, paper case 2 (recursion alone, the refined x2_max and spacing):",
        "",
    ]
    for row in results["exact_jerk"]:
        extra = (f", NumPy reference {1e3 * row['reference_seconds']:.0f} ms "
                 f"({row['speedup']:.0f}x)" if "reference_seconds" in row else "")  # fmt: skip
        costs = ", ".join(f"{m} J = {row[f'{m}_cost']:.5f}" if row[f"{m}_cost"] is not None
                          else f"{m}: no path" for m in ("pointer", "exact"))  # fmt: skip
        lines.append(f"- {row['n1']}x{row['n2']}: pointer {1e3 * row['pointer_seconds']:.1f} ms, "
                     f"exact {1e3 * row['exact_seconds']:.1f} ms{extra}; {costs}")  # fmt: skip
    for axis, scaling in results["scaling"].items():
        cells = ", ".join(f"{r['n1']}x{r['n2']}: {1e3 * r['dp_seconds']:.2f} ms"
                          for r in scaling["rows"])  # fmt: skip
        lines.append(f"\nDP scaling in {axis} (paper case 1): {cells}; log-log slope "
                     f"{scaling['slope']:.2f}")  # fmt: skip
    lines += [
        "",
        "The catch against the tracking plan, each example as shipped:",
        "",
        "| example | tracking | catch | catch / tracking |",
        "|---|---|---|---|",
    ]
    for name, row in results.get("catch_vs_tracking", {}).items():
        cells = [
            row[k]["error"]
            if "error" in row[k]
            else f"{1e3 * row[k]['seconds']:.1f} ms, settles {row[k]['settling_time']:.3f} s"
            for k in ("tracking", "catch")
        ]
        ratio = f"{row['ratio']:.1f}x" if "ratio" in row else ""
        lines.append(f"| {name} | {cells[0]} | {cells[1]} | {ratio} |")
    lines += [
        "",
        "Curved paths against a straight line of the same length, grid and limits:",
        "",
        "| example | curved plan | straight plan | ratio | IK curved / straight | ratio |",
        "|---|---|---|---|---|---|",
    ]
    for name, row in results.get("curved_vs_straight", {}).items():
        c, s = row["curved"], row["straight"]
        lines.append(
            f"| {name} | {1e3 * c['seconds']:.1f} ms | {1e3 * s['seconds']:.1f} ms "
            f"| {row['ratio']:.2f}x | {1e3 * c['ik_seconds']:.1f} / {1e3 * s['ik_seconds']:.1f} ms "
            f"| {row['ik_ratio']:.2f}x |"
        )
    before, after = results["probe_seconds"]
    lines.append(f"\nCPU probe (first_run.py's), before / after: {before:.3f} / {after:.3f} s")
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--quick", action="store_true", help="a smoke run: small grids")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/planning.json")
    args = parser.parse_args(argv)
    results = run(args.repeats, args.quick)
    print(report(results))
    out = args.out
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1))
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
