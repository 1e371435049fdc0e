"""Online tracking in closed loop (``dpct.track``): the README's tracking table.

For each example it runs the loop with the defaults (100 Hz encoder unless stated, 0.1 mm
noise, 5 ms latency, seed 0) and reports the re-plans (ran, late, failed), their latency
(median and max), the first catch, the error after it on the reference (max and RMS), the
largest limit ratio on the reference and the real-time factor of the whole loop. The errors
and counts are deterministic (the encoder is seeded); the timings are not, so every example
runs once to warm up and then ``--repeats`` times, and the table gives the real-time
factors' range and the latencies of the last run.

Run: ``python benchmarks/tracking.py`` (about half a minute on 2 cores); ``--quick`` for a
smoke run (case 1 only, one run). Prints a table and writes
``benchmarks/results/tracking.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
from pathlib import Path

import numpy as np

import dpct
from first_run import probe  # benchmarks/: the VM's phase

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def examples(quick: bool) -> list[tuple[str, dpct.Scenario, dict]]:
    """(label, scenario, keyword arguments of ``dpct.track``) for each row of the table."""
    catch = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml").replace(
        objective="catch", cost=None
    )
    if quick:
        return [("paper case 1, catch, constant belt", catch, {})]
    step, stop, ur5, ur10, sine = (
        dpct.Scenario.from_toml(EXAMPLES / name)
        for name in (
            "paper_case1_belt_step.toml",
            "paper_case1_belt_stop.toml",
            "ur5_belt_sine.toml",
            "ur10_belt_sine.toml",
            "paper_case2_belt_sine.toml",
        )
    )
    return [
        ("paper case 1, catch, constant belt", catch, {}),
        ("paper case 1, catch, ±10 % sinusoid", catch, {"profile": sine.belt_profile}),
        ("paper_case1_belt_step.toml", step, {}),
        ("paper_case1_belt_stop.toml", stop, {}),
        ("ur5_belt_sine.toml", ur5, {}),
        ("ur5_belt_sine.toml, 20 Hz", ur5, {"encoder_rate": 20.0}),
        ("ur10_belt_sine.toml", ur10, {}),
        ("paper_case2_belt_sine.toml", sine, {}),
    ]


def measure(scenario: dpct.Scenario, kwargs: dict, repeats: int) -> dict:
    """One example: the figures of its last run, and every run's real-time factor."""
    dpct.track(scenario, **kwargs)  # warm: kernels loaded, tables built
    factors = []
    for _ in range(repeats):
        run = dpct.track(scenario, **kwargs)
        factors.append(run.real_time_factor)
    ran = [r for r in run.replans if r.outcome in ("ok", "stop")]
    latencies = run.latencies
    error = run.errors["reference"]
    kind, ratio = max(run.peaks["reference"].items(), key=lambda item: item[1])
    return {
        "ran": len(ran),
        "late": run.late,
        "failed": len(run.replans) - len(ran),
        "latency_median": float(np.median(latencies)) if len(latencies) else None,
        "latency_max": float(latencies.max()) if len(latencies) else None,
        "first_catch": run.first_catch,
        "error_max": None if error is None else error[0],
        "error_rms": None if error is None else error[1],
        "peak": [kind, ratio],
        "stopped": run.stopped,
        "real_time_factors": factors,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--quick", action="store_true", help="case 1 only, one run")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/tracking.json")
    args = parser.parse_args()
    repeats = 1 if args.quick else args.repeats
    results: dict = {
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
        "examples": {},
        "probe_seconds": [probe()],  # before and after
    }
    print(
        "| example | re-plans (late), failed | latency median / max [ms] | first catch [s] "
        "| error after catch, max / RMS [mm] | peak ratio on the reference | real time |\n"
        "|---|---|---|---|---|---|---|"
    )
    for label, scenario, kwargs in examples(args.quick):
        row = measure(scenario, kwargs, repeats)
        results["examples"][label] = row
        latency = (
            f"{1e3 * row['latency_median']:.1f} / {1e3 * row['latency_max']:.0f}"
            if row["latency_median"] is not None
            else "—"
        )
        error = (
            f"{1e3 * row['error_max']:.2f} / {1e3 * row['error_rms']:.2f}"
            if row["error_max"] is not None
            else "— (stopped)"
        )
        catch = f"{row['first_catch']:.3f}" if row["first_catch"] is not None else "—"
        factors = row["real_time_factors"]
        print(
            f"| {label} | {row['ran']} ({row['late']}), {row['failed']} | {latency} | {catch} "
            f"| {error} | {row['peak'][1]:.3f} {row['peak'][0]} "
            f"| {min(factors):.2f}–{max(factors):.2f}× |",
            flush=True,
        )
    results["probe_seconds"].append(probe())
    before, after = results["probe_seconds"]
    print(f"\nCPU probe (first_run.py's), before / after: {before:.3f} / {after:.3f} s")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
