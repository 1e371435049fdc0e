"""dpct's time-optimal traverse against toppra's TOPPRA on the same joint path and limits.

Both tools get the same joint path q = f(r), r in [0, 1]: dpct builds it from its own IK, and
toppra gets a cubic spline (``toppra.SplineInterpolator``) through ``SAMPLES`` exact IK
samples of it (``dpct.build_joint_path``); toppra's path parameter s is dpct's r, so toppra's
ṡ is dpct's x2 = ṙ. The limits are the scenario's: torque through
``JointTorqueConstraint`` with ``pinocchio.rnea`` as inverse dynamics (no friction), velocity
through ``JointVelocityConstraint`` and acceleration through ``JointAccelerationConstraint``,
torque and acceleration with toppra's first-order interpolation discretization. toppra's
duration is Σ 2 Δs / (ṡ_i + ṡ_{i+1}), exactly what ``compute_trajectory`` reports, and it is
refined by doubling the grid until it changes by less than ``CONVERGED`` (0.01 %).

One difference in the limits: dpct checks joint acceleration in the paper's discrete form
(24), q̈(k) = (q̇(k+1) - q̇(k)) / Δt on node velocities, i.e. the mean of the continuous q̈
over a segment, while toppra bounds the continuous q̈ = f' r̈ + f'' ṙ² at its grid points. The
discrete form is the weaker of the two, so on the acceleration cases dpct could, in
principle, come out a little faster than toppra's converged value; the torque-only and
torque + velocity cases compare like with like.

Cases: planar2 along the paper's line with torque limits only (paper case 1), with torque and
velocity, and with torque, velocity and acceleration (paper case 2 without its jerk limit);
the UR5 tool-down line with the URDF's torque and velocity limits, with and without the
example's acceleration limits [2, 2, 2, 4, 4, 4] rad/s².

dpct runs on each grid of ``GRIDS`` under two grid tops: its default (1.05 x the highest
speed reachable from rest that can still stop, a forward–backward pass) and a tight one,
1.05 x the peak ṙ of toppra's converged solution. Each row gives the recursion on that fixed
grid, and what ``dpct.plan`` returns for it: the planner doubles the rows of a traverse until
its time changes by less than 0.5 %. Times are medians of ``--repeats`` runs: ``dpct plan``
is the whole ``dpct.plan`` call (IK, path dynamics, the DP and the dense trajectory),
``dpct DP`` the edge table and the recursion alone on the row's fixed grid, ``toppra`` the
``TOPPRA`` construction (which evaluates the constraints, with one Python ``rnea`` call per
grid point and term) and its parameterization, given the spline.

Run::

    python benchmarks/toppra_comparison.py            # all cases, 3 repeats, ~2 min on 2 cores
    python benchmarks/toppra_comparison.py --quick    # 50 x 100 .. 50 x 400, 1 repeat

It prints the tables and writes ``benchmarks/results/toppra.json`` and ``toppra.md``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import statistics
import time
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pinocchio as pin
import toppra
import toppra.algorithm as ta
import toppra.constraint as tc

import dpct
from dpct.planning.dp import EdgeTable

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
RESULTS = Path(__file__).resolve().parent / "results" / "toppra.json"

#: dpct grids (N1, N2).
GRIDS = ((50, 100), (50, 200), (50, 400), (50, 800), (100, 200), (100, 400), (200, 400))
QUICK_GRIDS = ((50, 100), (50, 200), (50, 400))
#: toppra grid intervals, refined by doubling until the duration converges.
TOPPRA_GRIDS = (50, 125, 250, 500, 1000, 2000, 4000, 8000)
#: Relative change of toppra's duration between two doublings that counts as converged.
CONVERGED = 1e-4
#: The smallest toppra grid accepted as converged ("toppra at a fine grid").
FINE = 2000
#: Exact IK samples the spline given to toppra goes through.
SAMPLES = 2001
#: The tight grid top, as a multiple of the peak ṙ of toppra's converged solution.
TIGHT = 1.05
#: A stand-in for an infinite limit in toppra's linear constraints.
_BIG = 1e9

CASES = {
    "planar2 torque": ("paper_case1.toml", {"jerk": np.inf}),
    "planar2 torque+velocity": ("paper_case2.toml", {"jerk": np.inf, "acceleration": np.inf}),
    "planar2 torque+velocity+acceleration": ("paper_case2.toml", {"jerk": np.inf}),
    "ur5 torque+velocity": ("ur5_tool_down.toml", {"acceleration": np.inf}),
    "ur5 torque+velocity+acceleration": ("ur5_tool_down.toml", {}),
}

logging.getLogger("toppra").setLevel(logging.WARNING)


def scenario(case: str) -> dpct.Scenario:
    """The time-optimal traverse of one case.

    Args:
        case: a key of ``CASES``.

    Returns:
        The scenario, with ``objective = "time"``, the case's limits and ``check = "nodes"``:
        toppra's motion, like the DP's nodes, steps in acceleration (``run`` adds dpct's C²
        motion, ``check = "samples"``, on the requested grid).
    """
    toml, overrides = CASES[case]
    base = dpct.Scenario.from_toml(EXAMPLES / toml)
    robot = base.robot.with_limits(**overrides)
    return base.replace(objective="time", check="nodes", robot=robot)


def _finite(values: np.ndarray) -> np.ndarray:
    return np.where(np.isfinite(values), values, np.sign(values) * _BIG)


def toppra_problem(sc: dpct.Scenario, samples: int = SAMPLES):
    """toppra's path and constraints for a scenario.

    Args:
        sc: the scenario.
        samples: exact IK samples the spline goes through.

    Returns:
        ``(path, constraints)``: the ``SplineInterpolator`` over s = r in [0, 1] and the list
        of toppra constraints for the scenario's finite torque, velocity and acceleration
        limits.
    """
    s = np.linspace(0.0, 1.0, samples)
    joint_path = dpct.build_joint_path(sc.robot, sc.line, s, sc.q0)
    path = toppra.SplineInterpolator(s, joint_path.q)
    model = sc.robot.model
    data = model.createData()
    limits = sc.robot.limits
    interpolation = tc.DiscretizationType.Interpolation

    def inverse_dynamics(q, qd, qdd):
        return pin.rnea(model, data, q, qd, qdd)

    constraints = []
    if limits.has("torque"):
        bounds = np.column_stack([_finite(b) for b in limits.bounds("torque")])
        constraints.append(
            tc.JointTorqueConstraint(
                inverse_dynamics, bounds, np.zeros(limits.n), discretization_scheme=interpolation
            )
        )
    if limits.has("velocity"):
        bounds = np.column_stack([_finite(b) for b in limits.bounds("velocity")])
        constraints.append(tc.JointVelocityConstraint(bounds))
    if limits.has("acceleration"):
        bounds = np.column_stack([_finite(b) for b in limits.bounds("acceleration")])
        constraints.append(
            tc.JointAccelerationConstraint(bounds, discretization_scheme=interpolation)
        )
    return path, constraints


def toppra_solve(path, constraints, intervals: int) -> tuple[float, float, float]:
    """One TOPPRA solve, rest to rest.

    Args:
        path: toppra's geometric path over [0, 1].
        constraints: toppra constraints.
        intervals: grid intervals N (N + 1 uniform grid points).

    Returns:
        ``(duration, peak, seconds)``: the duration [s], the peak ṡ [1/s] and the wall time
        of the construction and the parameterization [s].
    """
    started = time.perf_counter()
    grid = np.linspace(0.0, 1.0, intervals + 1)
    algorithm = ta.TOPPRA(constraints, path, gridpoints=grid, solver_wrapper="seidel")
    algorithm.compute_parameterization(0.0, 0.0)
    seconds = time.perf_counter() - started
    data = algorithm.problem_data
    if data.return_code != ta.ParameterizationReturnCode.Ok:
        raise RuntimeError(f"toppra failed on {intervals} intervals: {data.return_code}")
    speed = np.asarray(data.sd_vec)
    duration = float(np.sum(2.0 * np.diff(grid) / (speed[1:] + speed[:-1])))
    return duration, float(speed.max()), seconds


def toppra_converged(sc: dpct.Scenario, repeats: int = 1, samples: int = SAMPLES) -> dict:
    """toppra's duration on refined grids, until it changes by less than ``CONVERGED``.

    Args:
        sc: the scenario.
        repeats: solves per grid; the time is their median.
        samples: exact IK samples the spline goes through.

    Returns:
        ``{"grids": [{"n", "duration", "peak", "seconds"}...], "duration", "peak", "n",
        "extrapolated"}``: ``duration``, ``peak`` and ``n`` from the first grid of at least
        ``FINE`` intervals whose duration is within ``CONVERGED`` of the previous grid's, and
        the Richardson estimate of the limit from the last two grids.
    """
    path, constraints = toppra_problem(sc, samples)
    rows = []
    for n in TOPPRA_GRIDS:
        runs = [toppra_solve(path, constraints, n) for _ in range(repeats)]
        duration, peak, _ = runs[0]
        seconds = statistics.median(r[2] for r in runs)
        rows.append({"n": n, "duration": duration, "peak": peak, "seconds": seconds})
        if n >= FINE and abs(duration / rows[-2]["duration"] - 1.0) < CONVERGED:
            break
    else:
        raise RuntimeError(f"toppra did not converge to {CONVERGED:g} by {TOPPRA_GRIDS[-1]}")
    last, previous = rows[-1], rows[-2]
    return {
        "grids": rows,
        "duration": last["duration"],
        "peak": last["peak"],
        "n": last["n"],
        # toppra converges like 1/N here, so the limit is about 2 T(N) - T(N/2).
        "extrapolated": 2.0 * last["duration"] - previous["duration"],
    }


def dpct_solve(sc: dpct.Scenario, n1: int, n2: int, x2_max: float | None, repeats: int = 1) -> dict:
    """dpct's time-optimal traverse on one grid.

    Args:
        sc: the scenario.
        n1: grid columns.
        n2: grid rows.
        x2_max: grid top [1/s], or None for dpct's default.
        repeats: runs; the times are their medians.

    Returns:
        ``{"duration", "x2_max", "peak", "plan_seconds", "dp_seconds", "notes"}``.
    """
    problem = sc.replace(n1=n1, n2=n2, x2_max=x2_max)
    plans, dp_seconds, solutions = [], [], []
    for _ in range(repeats):
        plan = dpct.plan(problem)
        plans.append(plan)
        grid = dpct.Grid.traverse(n1, n2, plan.grid.x2_max)
        started = time.perf_counter()
        solutions.append(
            EdgeTable(plan.dynamics, grid, plan.scenario.robot.limits).solve(None, 0.0)
        )
        dp_seconds.append(time.perf_counter() - started)
    plan, solution = plans[0], solutions[0]
    return {
        "duration": float(solution.times[-1]),
        "x2_max": plan.grid.x2_max,
        "peak": float(grid.x2[solution.rows].max()),
        "planned": float(plan.tf),
        "planned_n2": plan.grid.n2,
        "plan_seconds": statistics.median(p.solve_time for p in plans),
        "dp_seconds": statistics.median(dp_seconds),
        "notes": list(plan.notes),
    }


def run(cases, grids, repeats: int) -> dict:
    """Solve every case with toppra (converged) and dpct (each grid, both grid tops).

    Args:
        cases: keys of ``CASES``.
        grids: dpct grids (N1, N2).
        repeats: runs per timing.

    Returns:
        The results, as plain JSON types.
    """
    dpct.plan(scenario(cases[0]).replace(n1=10, n2=10))  # load the compiled kernels
    results = {}
    for case in cases:
        sc = scenario(case)
        reference = toppra_converged(sc, repeats)
        rows = []
        for label, top in (("default", None), ("tight", TIGHT * reference["peak"])):
            for n1, n2 in grids:
                row = dpct_solve(sc, n1, n2, top, repeats)
                row.update(
                    n1=n1,
                    n2=n2,
                    top=label,
                    error=row["duration"] / reference["duration"] - 1.0,
                )
                rows.append(row)
        smooth = dpct.plan(sc.replace(check="samples", n1=grids[0][0], n2=grids[0][1]))
        results[case] = {
            "toppra": reference,
            "dpct": rows,
            # the C² motion a controller can execute: the DP's smoothed over its window w
            "samples": {"tf": smooth.tf, "smoothing": smooth.smoothing, "n2": smooth.grid.n2},
        }
    return results


def tables(results: dict) -> str:
    """The results as Markdown tables: dpct per grid, then toppra's convergence."""
    lines = [
        "| case | grid N1×N2 | x2_max [1/s] | DP on this grid: tf [s] | toppra tf [s] "
        "| DP − toppra | dpct.plan: tf [s] (rows) | plan − toppra | dpct plan [ms] "
        "| dpct DP [ms] | toppra [ms] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for case, result in results.items():
        ref = result["toppra"]
        fine = next(g for g in ref["grids"] if g["n"] == ref["n"])
        for row in result["dpct"]:
            lines.append(
                f"| {case} | {row['n1']}×{row['n2']} | {row['x2_max']:.3f} ({row['top']}) "
                f"| {row['duration']:.4f} | {ref['duration']:.4f} | {100 * row['error']:+.2f} % "
                f"| {row['planned']:.4f} ({row['planned_n2']}) "
                f"| {100 * (row['planned'] / ref['duration'] - 1):+.2f} % "
                f"| {1e3 * row['plan_seconds']:.0f} | {1e3 * row['dp_seconds']:.1f} "
                f"| {1e3 * fine['seconds']:.1f} (N={ref['n']}) |"
            )
    lines += [
        "",
        "| case | grid | dpct.plan on the samples (C²): tf [s] (rows) | window w [s] | − toppra |",
        "|---|---|---|---|---|",
    ]
    first = next(iter(results.values()))["dpct"][0]
    for case, result in results.items():
        smooth, ref = result["samples"], result["toppra"]
        lines.append(
            f"| {case} | {first['n1']}×{first['n2']} | {smooth['tf']:.4f} ({smooth['n2']}) "
            f"| {smooth['smoothing']:.3f} | {100 * (smooth['tf'] / ref['duration'] - 1):+.2f} % |"
        )
    lines += [
        "",
        "| case | toppra N | toppra tf [s] | vs converged | peak ṙ [1/s] | toppra [ms] |",
        "|---|---|---|---|---|---|",
    ]
    for case, result in results.items():
        ref = result["toppra"]
        for g in ref["grids"]:
            lines.append(
                f"| {case} | {g['n']} | {g['duration']:.5f} "
                f"| {100 * (g['duration'] / ref['duration'] - 1):+.3f} % | {g['peak']:.4f} "
                f"| {1e3 * g['seconds']:.1f} |"
            )
    return "\n".join(lines)


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--case", action="append", choices=list(CASES), help="repeatable")
    parser.add_argument("--repeats", type=int, default=3, help="runs per timing (median)")
    parser.add_argument("--quick", action="store_true", help="three grids, one repeat")
    parser.add_argument("--out", type=Path, default=RESULTS, help="JSON results file")
    args = parser.parse_args(argv)
    cases = args.case or list(CASES)
    grids = QUICK_GRIDS if args.quick else GRIDS
    repeats = 1 if args.quick else args.repeats
    started = time.perf_counter()
    results = run(cases, grids, repeats)
    elapsed = time.perf_counter() - started
    print(tables(results))
    print(f"\n{len(cases)} cases in {elapsed:.0f} s")
    machine = {
        "cpus": os.cpu_count(),
        "processor": _cpu_name(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "toppra": version("toppra"),
        "dpct": dpct.__version__,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "machine": machine,
        "repeats": repeats,
        "samples": SAMPLES,
        "converged": CONVERGED,
        "tight": TIGHT,
        "elapsed_seconds": elapsed,
        "cases": results,
    }
    args.out.write_text(json.dumps(payload, indent=2) + "\n")
    table = args.out.with_suffix(".md")
    table.write_text(
        f"Machine: {machine['cpus']} cores, {machine['processor']}; times are medians of "
        f"{repeats} runs.\n\n{tables(results)}\n"
    )
    print(f"wrote {args.out} and {table}")


if __name__ == "__main__":
    main()
