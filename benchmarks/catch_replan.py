"""Re-planning a catch from the moving arm: how long it takes, and how late it catches.

For each example with the catch objective (``kind = "catch"``), the plan from rest, then
``dpct.replan`` from its state at a quarter, a half and three quarters of the way from the
motion's start to the catch, for each observation: the part seen 5 mm ahead of or behind its
prediction, and the belt 2 % and 5 % slower or faster. For each re-plan: its median time over
``--repeats`` runs, and where it settles, next to the plan from rest on the belt it sees (the
same scenario with the part and the belt as observed: what a plan that knew it from t0 makes).

Issue 30's targets, which this measures: a median at most 5 ms on paper case 1 and 15 ms on
the UR examples, the max at most 3 times the median, and a catch within 3 % (or 20 ms) of the
continuous-time bound from the same state (``../shared/tools/ocp_bound``, ``--start-state``;
a benchmark of minutes per case, not run here).

Run: ``python benchmarks/catch_replan.py`` (about 3 minutes on 2 cores); ``--quick`` for a
smoke run. Prints a table and writes ``benchmarks/results/catch_replan.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import dpct
from first_run import probe  # benchmarks/: the VM's phase

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ["paper_case1.toml", "ur10_tool_down.toml", "ur5_tool_down.toml"]
FRACTIONS = (0.25, 0.5, 0.75)
#: The observations: the part seen this far ahead of its prediction [m], the belt scaled.
OBSERVATIONS = {
    "part +5 mm": (5e-3, 1.0),
    "part -5 mm": (-5e-3, 1.0),
    "belt x0.95": (0.0, 0.95),
    "belt x0.98": (0.0, 0.98),
    "belt x1.02": (0.0, 1.02),
    "belt x1.05": (0.0, 1.05),
}


def _observed(plan, t: float, ahead: float, scale: float):
    scenario = plan.scenario
    seen = scenario.part_position(t) + ahead * scenario.line.direction
    return seen, scale * scenario.belt_velocity


def _from_rest(plan, t: float, seen, velocity) -> float | str:
    """Where a plan from rest that knew the observed part and belt from t0 settles."""
    scenario = plan.scenario
    try:
        known = dpct.plan(scenario.replace(part_start=seen - t * velocity, belt_velocity=velocity))
    except dpct.DpctError as e:
        return type(e).__name__
    return known.settling_time


def case(name: str, repeats: int, fractions, observations) -> dict:
    scenario = dpct.Scenario.from_toml(ROOT / "examples" / name).replace(
        objective="catch", cost=None
    )
    plan = dpct.plan(scenario)
    rows = []
    for fraction in fractions:
        t = plan.dwell + fraction * (plan.settling_time - plan.dwell)
        for label, (ahead, scale) in observations.items():
            seen, velocity = _observed(plan, t, ahead, scale)
            row = {"fraction": fraction, "observation": label, "t": t}
            times = []
            for _ in range(repeats):
                started = time.perf_counter()
                try:
                    replanned = dpct.replan(plan, t, part_position=seen, belt_velocity=velocity)
                except dpct.DpctError as e:
                    row["error"] = type(e).__name__
                    break
                times.append(time.perf_counter() - started)
            if times:
                row["seconds"] = statistics.median(times)
                row["settling_time"] = replanned.settling_time
            row["from_rest_settling_time"] = _from_rest(plan, t, seen, velocity)
            rows.append(row)
    timed = [row["seconds"] for row in rows if "seconds" in row]
    return {
        "catch_from_rest": plan.settling_time,
        "rows": rows,
        "median_seconds": statistics.median(timed) if timed else None,
        "max_seconds": max(timed) if timed else None,
    }


def report(results: dict) -> str:
    lines = []
    for name, result in results["cases"].items():
        median, most = result["median_seconds"], result["max_seconds"]
        spread = f", max {1e3 * most:.1f} ms ({most / median:.1f}x)" if median else ""
        lines += [
            f"\n{name}: catch from rest {result['catch_from_rest']:.3f} s; re-plan median "
            f"{1e3 * median:.1f} ms{spread}"
            if median
            else f"\n{name}: no re-plan succeeded",
            "",
            "| at | observed | re-plan [ms] | settles [s] | from rest, knowing it [s] |",
            "|---|---|---|---|---|",
        ]
        for row in result["rows"]:
            timing = f"{1e3 * row['seconds']:.1f}" if "seconds" in row else row["error"]
            settles = row.get("settling_time")
            settled = f"{settles:.3f}" if isinstance(settles, float) else str(settles)
            known = row["from_rest_settling_time"]
            known = f"{known:.3f}" if isinstance(known, float) else str(known)
            lines.append(
                f"| {row['fraction']:.2f} | {row['observation']} | {timing} | {settled} | {known} |"
            )
    before, after = results["probe_seconds"]
    lines.append(f"\nCPU probe (first_run.py's), before / after: {before:.3f} / {after:.3f} s")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs per re-plan (median)")
    parser.add_argument("--quick", action="store_true", help="a smoke run: case 1, 2 re-plans")
    parser.add_argument("--out", default=str(ROOT / "benchmarks/results/catch_replan.json"))
    args = parser.parse_args(argv)
    examples, fractions, observations = EXAMPLES, FRACTIONS, OBSERVATIONS
    if args.quick:
        examples, fractions, args.repeats = EXAMPLES[:1], (0.5,), 1
        observations = {k: OBSERVATIONS[k] for k in ("part +5 mm", "belt x1.02")}
    first = probe()
    cases = {name: case(name, args.repeats, fractions, observations) for name in examples}
    results = {
        "machine": {"cpu": platform.processor() or platform.machine(), "repeats": args.repeats},
        "dpct_version": dpct.__version__,
        "cases": cases,
        "probe_seconds": [first, probe()],
    }
    print(report(results))
    Path(args.out).write_text(json.dumps(results, indent=1) + "\n")
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
