"""A tracking catch on every arm of example-robot-data that dpct makes usable (examples/arms.toml).

For each arm of ``examples/arms.toml`` it loads the scenario, plans it once (this first
plan loads the compiled kernels and resolves ``q0 = "auto"``), and then times 3 more
``dpct.plan`` calls, warm, each from the scenario (the branch search for ``q0 = "auto"``
included). An arm that cannot be planned gets an error row with the one-line message of its
error, never a traceback; an error that is not a ``DpctError`` is shown as an internal error
(a bug).

Run: ``python benchmarks/arms.py`` (about 1 minute on 2 cores); ``--repeats N`` times N warm
calls. Prints a Markdown table and writes ``benchmarks/results/arms.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
import tomllib
from pathlib import Path

import example_robot_data

import dpct

ROOT = Path(__file__).resolve().parents[1]
#: example-robot-data's robots directory: the base of the catalogue's URDF paths.
ROBOTS = Path(example_robot_data.getModelPath("so_arm_description/urdf/so101.urdf"))
ARMS = tomllib.loads((ROOT / "examples" / "arms.toml").read_text())["arm"]

#: Locks listed one by one in the table; more are counted, and the arm's note names them.
MAX_LISTED_LOCKS = 3


def measure(arm: dict, repeats: int) -> dict:
    """Plan one arm of the catalogue: its row of the table, as a dict."""
    name, data = arm["name"], arm["scenario"]
    robot_table = data["robot"]
    row = {
        "arm": name,
        "task": robot_table["task"],
        "lock": dict(robot_table.get("lock", {})),
        "note": arm.get("note"),
        "expected_error": arm.get("error"),
    }
    started = time.perf_counter()
    try:
        scenario = dpct.Scenario.from_dict(data, base=ROBOTS, source=name)
        row["load_time"] = time.perf_counter() - started
        row["joints"] = scenario.robot.n
        row["model_joints"] = scenario.robot.n + len(scenario.robot.locks)
        started = time.perf_counter()
        plan = dpct.plan(scenario)
        row["first_plan_time"] = time.perf_counter() - started
        times = []
        for _ in range(repeats):
            started = time.perf_counter()
            dpct.plan(scenario)
            times.append(time.perf_counter() - started)
    except dpct.DpctError as error:
        row["error"] = f"{type(error).__name__}: {error}"
        return row
    except Exception as error:  # a bug in dpct: still one row, not a traceback
        row["error"] = f"internal error (a bug): {type(error).__name__}: {error}"
        return row
    row["verified"] = dpct.verify(plan).ok
    row["settling_time"] = plan.settling_time
    row["tf"] = plan.tf
    row["solve_times"] = times
    row["solve_time"] = statistics.median(times)
    return row


def _lock_text(lock: dict) -> str:
    if not lock:
        return "–"
    if len(lock) > MAX_LISTED_LOCKS:
        return f"{len(lock)} joints"
    return ", ".join(f"{joint} = {value:g}" for joint, value in lock.items())


def table(rows: list[dict]) -> str:
    """The Markdown table, and the arms' notes below it."""
    lines = [
        "| arm | joints | lock | task | settling time [s] | solve time [ms] |",
        "|---|---|---|---|---|---|",
    ]
    for row in rows:
        joints = "–"
        if "joints" in row:
            joints = str(row["joints"])
            if row["model_joints"] != row["joints"]:
                joints += f" of {row['model_joints']}"
        head = f"| {row['arm']} | {joints} | {_lock_text(row['lock'])} | {row['task']} |"
        if "error" in row:
            message = row["error"].replace("|", "\\|")
            lines.append(f"{head} error: {message} | – |")
        else:
            settling = "never" if row["settling_time"] is None else f"{row['settling_time']:.3f}"
            unverified = "" if row["verified"] else " (fails verify)"
            lines.append(f"{head} {settling}{unverified} | {1e3 * row['solve_time']:.0f} |")
    notes = [f"- {row['arm']}: {row['note']}" for row in rows if row.get("note")]
    return "\n".join(lines + (["", *notes] if notes else []))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="warm plans timed per arm")
    parser.add_argument("--quick", action="store_true", help="a smoke run: three arms, once")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/arms.json")
    args = parser.parse_args(argv)
    if args.quick:
        args.repeats = 1
    rows = []
    for arm in ARMS[:3] if args.quick else ARMS:
        rows.append(measure(arm, args.repeats))
        print(f"planned {arm['name']}", file=sys.stderr, flush=True)
    print(table(rows))
    planned = [row for row in rows if "error" not in row]
    print(
        f"\n{len(planned)} of {len(rows)} arms planned; solve time: median of {args.repeats} "
        'warm dpct.plan calls, the q0 = "auto" branch search included'
    )
    unexpected = [
        row["arm"] for row in rows if ("error" in row) != (row["expected_error"] is not None)
    ]
    if unexpected:
        print(f"not as examples/arms.toml expects: {', '.join(unexpected)}")
    results = {
        "machine": {"cpu": platform.processor() or platform.machine(), "repeats": args.repeats},
        "dpct_version": dpct.__version__,
        "arms": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1))
    print(f"\nwrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
