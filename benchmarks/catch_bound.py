"""dpct's earliest catch against the continuous-time optimum: how far from the bound it settles.

For each case, dpct's catch plan (``[objective] kind = "catch"``) from rest, which must pass
``dpct.verify``, next to the earliest catch that the scenario's limits allow in continuous
time, from the independent optimal-control tool ``../shared/tools/ocp_bound`` (CasADi and
IPOPT, it does not import dpct; its README.md says what it computes). The tool gives two
times: the exact catch (the hand's position and speed equal the part's, r̈ = 0) and the
tolerance-settled one (within 1 mm and 1 mm/s of the part from then on), which is what
``Plan.settling_time`` measures. The ratio is dpct's settling time over the exact bound.

The cases: the UR10 and UR5 examples, paper case 1, paper case 2 on the samples, and both
paper cases on a 0.7 m line (``hand.end`` at x = -0.1 m, the part starting at x = -0.9 m:
a 4 s window). With ``--replan``, also re-catches on the UR10 example and paper case 1:
``dpct.replan`` half and three quarters of the way from the motion's start to the catch, with
the belt 2 % and 5 % faster, against the tool's bound from the catch plan's state then
(``--start-state T,R,RD,RDD``, ``--belt-scale F``); and on the UR10, halfway, the part seen
5 mm ahead of and behind its prediction (the tool's ``--set conveyor.part_start=...``, the
part's start moved by as much).

A bound takes 0.5-3 minutes on 2 cores, so each is cached in
``benchmarks/results/ocp_bound/<case>.json`` (the tool's own JSON, its command line, the date
and how long it took) and computed only when it is missing, when ``--recompute`` is given or,
for a re-catch, when dpct's start state has moved by more than 1e-6 from the cached one. The
tool needs a venv of its own (``python3 -m venv V && V/bin/pip install casadi pin
example-robot-data-loaders numpy scipy tomli``), given as ``--ocp-python``; the bounds are
computed one at a time, before any dpct plan is timed.

Run::

    python benchmarks/catch_bound.py             # from the cached bounds: seconds
    python benchmarks/catch_bound.py --replan    # with the re-catches
    python benchmarks/catch_bound.py --replan --recompute --ocp-python V/bin/python  # ~20 min
    python benchmarks/catch_bound.py --quick     # smoke run: paper case 1, never the tool

It prints a table and writes ``benchmarks/results/catch_bound.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

import dpct
from first_run import probe  # benchmarks/: the VM's phase

ROOT = Path(__file__).resolve().parents[1]
#: The bound's tool, as run from the project's root.
TOOL = "../shared/tools/ocp_bound/bound.py"
CACHE = ROOT / "benchmarks/results/ocp_bound"
DEFAULT_OCP_PYTHON = Path("/work/ocp-venv/bin/python")

#: Paper case 2's limits on a 0.7 m line, with a 4 s window: the keys as the tool's --set
#: takes them.
LONG_LINE = {"hand.end": [-0.1, 1.732, 0.0], "conveyor.part_start": [-0.9, 1.732, 0.0]}
#: name: (scenario file from the root, keys changed in it)
CASES = {
    "ur10_tool_down": ("examples/ur10_tool_down.toml", {}),
    "ur5_tool_down": ("examples/ur5_tool_down.toml", {}),
    "paper_case1": ("examples/paper_case1.toml", {}),
    "paper_case2_samples": ("examples/paper_case2_samples.toml", {}),
    "case2_long_line": ("examples/paper_case2_samples.toml", LONG_LINE),
    "case1_long_line": ("benchmarks/scenarios/case1_long_line.toml", {}),
}
#: dpct's Scenario field for each key of the tool's --set above.
FIELDS = {"hand.end": "hand_end", "conveyor.part_start": "part_start"}
REPLAN_CASES = ("ur10_tool_down", "paper_case1")
BELT_SCALES = (1.02, 1.05)
#: Where the re-plans start: this share of the way from the motion's start to the catch.
FRACTIONS = (0.5, 0.75)
#: Re-catches of a part seen off its prediction: (case, fraction, this far ahead [m]).
SEEN_OFF = (("ur10_tool_down", 0.5, 0.005), ("ur10_tool_down", 0.5, -0.005))
#: A cached re-catch bound is reused while dpct's start state is within this of its own.
STATE_TOLERANCE = 1e-6
#: At most this long for one bound [s].
TOOL_TIMEOUT = 3600


def replan_name(name: str, fraction: float, scale: float, ahead: float = 0.0) -> str:
    if ahead:
        return f"{name}_replan_{fraction:g}_part_{1e3 * ahead:+g}mm"
    return f"{name}_replan_{fraction:g}_belt_x{scale:g}"


def scenario(path: str, changes: dict) -> dpct.Scenario:
    sc = dpct.Scenario.from_toml(ROOT / path).replace(objective="catch")
    if changes:
        sc = sc.replace(**{FIELDS[k]: np.asarray(v, float) for k, v in changes.items()})
    return sc


# ---------------------------------------------------------------- the bounds


def request(path: str, changes: dict, state=None, scale=None) -> dict:
    """What a bound is of: it is recomputed when the cached one was of something else."""
    return {"scenario": path, "set": changes, "start_state": state, "belt_scale": scale}


def command(python: Path, wanted: dict, out: str) -> list[str]:
    cmd = [str(python), TOOL, wanted["scenario"], "--json", out]
    for key, value in wanted["set"].items():
        cmd += ["--set", f"{key}={json.dumps(value, separators=(',', ':'))}"]
    if wanted["start_state"] is not None:
        cmd += ["--start-state", ",".join(f"{x:.12g}" for x in wanted["start_state"])]
    if wanted["belt_scale"] is not None:
        cmd += ["--belt-scale", f"{wanted['belt_scale']:g}"]
    return cmd


def fits(cached: dict, wanted: dict) -> bool:
    """Whether a cached bound is of the wanted case (the start state within the tolerance)."""
    have = cached.get("request", {})
    if any(have.get(k) != wanted[k] for k in ("scenario", "set", "belt_scale")):
        return False
    a, b = have.get("start_state"), wanted["start_state"]
    if a is None or b is None:
        return a is b
    return max(abs(x - y) for x, y in zip(a, b, strict=True)) <= STATE_TOLERANCE


def run_tool(name: str, python: Path, wanted: dict) -> dict:
    """Run the tool from the project's root and cache its JSON with how it was made."""
    with tempfile.TemporaryDirectory() as folder:
        out = str(Path(folder) / f"{name}.json")
        cmd = command(python, wanted, out)
        shown = shlex.join([*cmd[:4], f"benchmarks/results/ocp_bound/{name}.json", *cmd[5:]])
        print(f"bound {name}: {shown}", flush=True)
        date = datetime.now(UTC).isoformat(timespec="seconds")
        started = time.perf_counter()
        done = subprocess.run(
            cmd, cwd=ROOT, capture_output=True, text=True, timeout=TOOL_TIMEOUT, check=False
        )
        seconds = time.perf_counter() - started
        if done.returncode != 0 or not Path(out).exists():
            tail = "\n".join((done.stdout + done.stderr).splitlines()[-20:])
            raise RuntimeError(f"the bound of {name} failed ({done.returncode}):\n{tail}")
        bound = json.loads(Path(out).read_text())
    record = {
        "case": name,
        "request": wanted,
        "command": shown,
        "cwd": "the project's root",
        "note": "the tool's --json went to a temporary file; its content is 'bound' here",
        "date": date,
        "seconds": seconds,
        "bound": bound,
        "log": done.stdout.splitlines(),
    }
    CACHE.mkdir(parents=True, exist_ok=True)
    (CACHE / f"{name}.json").write_text(json.dumps(record, indent=1) + "\n")
    print(f"  {seconds:.0f} s", flush=True)
    return record


def bound(name: str, wanted: dict, python: Path | None, recompute: bool) -> dict | None:
    """The cached bound of a case, computed when missing, stale or ``recompute``; None when
    it would need computing and there is no tool's Python to do it.
    """
    path = CACHE / f"{name}.json"
    if not recompute and path.exists():
        cached = json.loads(path.read_text())
        if fits(cached, wanted):
            return cached
    if python is None:
        return None
    return run_tool(name, python, wanted)


def figures(record: dict | None) -> dict:
    """The bound's times from a cached record, or why there are none."""
    if record is None:
        return {"missing": "no cached bound for this case: give --ocp-python"}
    out = record["bound"]
    row = {"window": out.get("tf"), "seconds": record["seconds"], "date": record["date"]}
    row["command"] = record["command"]
    if "catch_time" not in out:  # no catch inside the line: the fastest traverse instead
        return row | {"exact": None, "settled": None, "traverse": out.get("traverse_time")}
    dense = [x for v in out["catch_dense"].values() for x in v if x is not None]
    return row | {
        "exact": out["catch_time"],
        "settled": out.get("tol_time"),
        "extrapolated": out.get("catch_extrapolated"),
        "mesh": out["catch_refinement"][-1]["N"],
        "worst_dense_ratio": max(dense) if dense else None,
    }


# ---------------------------------------------------------------- dpct


def timed(function, repeats: int):
    """The result of ``function`` and the median of its plans' solve_time and wall time [s]."""
    solves, walls = [], []
    for _ in range(repeats):
        started = time.perf_counter()
        result = function()
        walls.append(time.perf_counter() - started)
        solves.append(result.solve_time)
    return result, statistics.median(solves), statistics.median(walls)


def dpct_row(function, repeats: int) -> tuple[dpct.Plan | None, dict]:
    try:
        plan, solve, wall = timed(function, repeats)
    except dpct.DpctError as e:
        return None, {"error": f"{type(e).__name__}: {e}"}
    report = dpct.verify(plan)
    row = {
        "settling_time": plan.settling_time,
        "verify_ok": report.ok,
        "solve_time": solve,
        "wall_seconds": wall,
        "grid": [plan.grid.n1, plan.grid.n2],
        "jerk_method": plan.jerk_method,
        "notes": list(plan.notes),
    }
    if not report.ok:
        row["verify_failures"] = [f"{c.name}: {c.worst:.4g} against {c.bound:.4g} {c.unit}"
                                  for c in report.failures]  # fmt: skip
    return plan, row


def compare(row: dict) -> dict:
    """dpct's settling time over the exact and the tolerance-settled bound."""
    settles = row["dpct"].get("settling_time")
    for key, label in (("exact", "ratio"), ("settled", "ratio_settled")):
        reference = row["bound"].get(key)
        row[label] = settles / reference if settles and reference else None
    return row


def start_state(plan: dpct.Plan, fraction: float) -> list[float]:
    """T, r, ṙ, r̈ of the catch plan ``fraction`` of the way from its start to its catch
    (as ``catch_replan.py`` takes it), for the tool's --start-state."""
    t = plan.dwell + fraction * (plan.settling_time - plan.dwell)
    r, rd, rdd, _ = plan.motion.state(t)
    return [t, float(r), float(rd), float(rdd)]


def run(args) -> dict:
    python = args.ocp_python
    names = args.case or list(CASES)
    records = {}
    for name in names:  # the bounds from rest first: they do not depend on dpct
        path, changes = CASES[name]
        records[name] = bound(name, request(path, changes), python, args.recompute)
    if args.bounds_only:
        return {"bounds": {name: figures(record) for name, record in records.items()}}
    dpct.plan(scenario("examples/paper_case1.toml", {}).replace(n1=10, n2=20))  # the kernels
    probes = [probe()]
    cases, plans = {}, {}
    for name in names:
        path, changes = CASES[name]
        sc = scenario(path, changes)
        plan, row = dpct_row(lambda sc=sc: dpct.plan(sc), args.repeats)
        plans[name] = plan
        cases[name] = compare(
            {"scenario": path, "set": changes, "bound": figures(records[name]), "dpct": row}
        )
    if args.replan:
        belts = [(n, f, s, 0.0) for n in REPLAN_CASES for f in FRACTIONS for s in BELT_SCALES]
        for name, fraction, scale, ahead in belts + [(n, f, 1.0, a) for n, f, a in SEEN_OFF]:
            if name not in names:
                continue
            plan = plans[name]
            label = replan_name(name, fraction, scale, ahead)
            path, changes = CASES[name]
            row = {"scenario": path, "set": changes, "belt_scale": scale, "fraction": fraction}
            if plan is None or not plan.settling_time:
                cases[label] = row | {"error": "no catch plan from rest to re-plan from"}
                continue
            state = start_state(plan, fraction)
            base = plan.scenario
            seen = base.part_position(state[0]) + ahead * base.line.direction  # at t
            if ahead:  # the part as seen, from t0 on the same belt: the tool's --set
                start = base.part_start + ahead * base.line.direction
                changes = changes | {"conveyor.part_start": [float(x) for x in start]}
                row |= {"set": changes, "part_ahead": ahead}
            wanted = request(path, changes, state=state, scale=scale if not ahead else None)
            record = bound(label, wanted, python, args.recompute)
            seen_as = {"belt_velocity": scale * base.belt_velocity}
            if ahead:
                seen_as["part_position"] = seen
            _, replanned = dpct_row(
                lambda p=plan, t=state[0], kw=seen_as: dpct.replan(p, t, **kw), args.repeats
            )
            cases[label] = compare(
                row | {"start_state": state, "bound": figures(record), "dpct": replanned}
            )
    return {
        "machine": {
            "cpu": platform.processor() or platform.machine(),
            "cores": os.cpu_count(),
            "python": platform.python_version(),
            "repeats": args.repeats,
        },
        "dpct_version": dpct.__version__,
        "git": git_state(),
        "tool": TOOL,
        "cases": cases,
        "probe_seconds": [*probes, probe()],
    }


def git_state() -> dict:
    """The checkout's commit, and whether src/ has changes on top of it."""

    def git(*words: str) -> str:
        done = subprocess.run(["git", *words], cwd=ROOT, capture_output=True, text=True)
        return done.stdout.strip()

    return {"commit": git("rev-parse", "HEAD"), "src_changed": bool(git("status", "-s", "src"))}


def seconds(x, digits: int = 4) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


def report(results: dict) -> str:
    lines = [
        "| case | window [s] | bound exact / settled [s] | dpct settles [s] | dpct / exact "
        "| dpct / settled | verify | dpct solve [ms] | bound took [s] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, row in results["cases"].items():
        found, plan = row.get("bound", {}), row.get("dpct", {})
        if "error" in row or "missing" in found:
            lines.append(f"| {name} | {row.get('error') or found['missing']} |||||||")
            continue
        if found["exact"] is None:
            limit = f"no catch (traverse {seconds(found['traverse'])} s)"
        else:
            limit = f"{seconds(found['exact'])} / {seconds(found['settled'])}"
        if "error" in plan:
            dpct_cells = f"{plan['error']} | | | | |"
        else:
            ok = "ok" if plan["verify_ok"] else "FAILED"
            dpct_cells = (
                f"{seconds(plan['settling_time'])} | {seconds(row['ratio'], 3)} "
                f"| {seconds(row['ratio_settled'], 3)} | {ok} | {1e3 * plan['solve_time']:.1f}"
            )
        lines.append(
            f"| {name} | {seconds(found['window'], 3)} | {limit} | {dpct_cells} "
            f"| {found['seconds']:.0f} |"
        )
    for name, row in results["cases"].items():
        for failure in row.get("dpct", {}).get("verify_failures", []):
            lines.append(f"\n{name}: verify failed: {failure}")
        if "start_state" in row:
            t, r, rd, rdd = row["start_state"]
            lines.append(
                f"\n{name}: from t = {t:.6g} s, r = {r:.6g}, ṙ = {rd:.6g} /s, r̈ = {rdd:.6g} /s²"
            )
    before, after = results["probe_seconds"]
    lines.append(f"\nCPU probe (first_run.py's), before / after: {before:.3f} / {after:.3f} s")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--ocp-python",
        type=Path,
        default=DEFAULT_OCP_PYTHON if DEFAULT_OCP_PYTHON.exists() else None,
        help="the Python of the tool's venv, to compute missing bounds "
        f"(default {DEFAULT_OCP_PYTHON} if it exists)",
    )
    parser.add_argument("--recompute", action="store_true", help="compute every bound afresh")
    parser.add_argument("--replan", action="store_true", help="add the re-catch cases")
    parser.add_argument(
        "--bounds-only", action="store_true", help="only compute the missing bounds from rest"
    )
    parser.add_argument("--case", action="append", choices=list(CASES), help="only these")
    parser.add_argument("--repeats", type=int, default=3, help="plans per case (median time)")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/catch_bound.json")
    parser.add_argument(
        "--quick", action="store_true", help="smoke run: paper case 1, one plan, no tool"
    )
    args = parser.parse_args(argv)
    if args.quick:
        args.case, args.repeats, args.ocp_python, args.replan = ["paper_case1"], 1, None, False
    if args.ocp_python is None and args.recompute:
        parser.error("--recompute needs --ocp-python")
    results = run(args)
    if args.bounds_only:
        print(json.dumps(results, indent=1))
        return 0
    print(report(results))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1) + "\n")
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
