"""Work-precision of the closed-loop simulation: BPC(k = 2, 4, 8) against RK4 and DOP853.

For each arm (the paper's planar2, case 1; the UR5 of ``ur5_tool_down.toml``) it simulates
the whole plan in closed loop and measures, for each integrator and step (or tolerance):

- the wall time of the simulation's own loop (median of repeated runs; for the fixed-step
  methods ``Simulation.wall_time``: reference table, jump compensation and integration; for
  DOP853 the same closed-loop right-hand side under ``solve_ivp``),
- the end-effector error: max over the samples of |x_hand − x_hand,ref|, against DOP853 at
  rtol = atol = 1e-12 integrated piecewise between the plan's nodes,
- the real-time factor: simulated seconds per wall second.

Two closed loops per arm:

- ``nominal``: the planned model. In the compensated state form the deviation obeys
  ë + Kd ė + Kp e = 0 from 0, so every stable method is exact; the table shows it and the
  real-time factor is bounded by the stability limit of the step.
- ``payload``: a tip payload of 20% of the arm's mass that the controller does not know,
  saturation off (with it the planar arm saturates 85% of the time and its error, 7 cm, is
  set by the torque limits, not the integrator). This is the non-trivial closed loop.

It also shows why the state is compensated (the same runs in absolute coordinates), the
effect of a second thread, and a profile of where the time goes.

Run: ``python benchmarks/simulation.py`` (about a minute on 2 cores); ``--quick`` for a
smoke run. Prints tables and writes ``benchmarks/results/simulation.json``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

import dpct
from dpct.errors import InvalidInput
from dpct.simulation.arm import arm_mass, with_payload
from dpct.simulation.closed_loop import ClosedLoop
from dpct.simulation.integrators import bpc, rk4
from dpct.simulation.run import simulate

ROOT = Path(__file__).resolve().parents[1]
ARMS = {"planar2": "paper_case1.toml", "ur5": "ur5_tool_down.toml"}
FIXED = [("rk4", None), ("bpc", 2), ("bpc", 4), ("bpc", 8)]
STEPS = [0.04, 0.02, 0.01, 0.005, 0.0025, 0.00125]
TOLERANCES = [1e-6, 1e-8, 1e-10]
TARGET = 1e-6  # [m]


def method_name(integrator: str, block: int | None) -> str:
    return "rk4" if integrator == "rk4" else f"bpc(k={block}, m=2)"


def hand_positions(model: pin.Model, tip: str, q: np.ndarray) -> np.ndarray:
    data, frame = model.createData(), model.getFrameId(tip)
    out = np.empty((len(q), 3))
    for k, qk in enumerate(q):
        pin.framesForwardKinematics(model, data, qk)
        out[k] = data.oMf[frame].translation
    return out


class Reference:
    """DOP853 at rtol = atol = 1e-12, piecewise between the plan's nodes, dense output."""

    def __init__(self, plan, model, saturate: bool) -> None:
        self.loop = ClosedLoop(plan, 400.0, 40.0, saturate, model)
        self.plan, self.model = plan, model
        f = self._scalar(self.loop)
        breaks = np.unique(np.r_[0.0, plan.node_times, plan.tf])
        y, self.pieces, start = self.loop.initial_state(), [], time.perf_counter()
        for a, b in itertools.pairwise(breaks):
            solution = solve_ivp(
                f, (a, b), y, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True
            )
            self.pieces.append((b, solution.sol))
            y = solution.y[:, -1]
        self.seconds = time.perf_counter() - start
        self.ends = np.array([b for b, _ in self.pieces])

    @staticmethod
    def _scalar(loop):
        def f(t, y):
            return loop(np.array([t]), y[None])[0]

        return f

    def hand(self, t: np.ndarray) -> np.ndarray:
        piece = np.minimum(np.searchsorted(self.ends, t - 1e-12), len(self.pieces) - 1)
        y = np.array([self.pieces[p][1](tk) for p, tk in zip(piece, t, strict=True)])
        x = self.loop.absolute(t, y)
        return hand_positions(self.model, self.plan.scenario.robot.tip, x[:, : self.loop.n])


def run_fixed(plan, integrator, block, step, payload, repeats, threads=1, state=None):
    """Median wall time and the last Simulation, or None when the step is refused."""
    kwargs = dict(integrator=integrator, step=step, payload=payload, threads=threads)
    if block is not None:
        kwargs["block"] = block
    if payload:
        kwargs["saturate"] = False
    try:
        sims = [simulate(plan, **kwargs) for _ in range(repeats)]
    except InvalidInput:
        return None
    return statistics.median(s.wall_time for s in sims), sims[-1]


def run_absolute(plan, method, step, model, saturate, repeats, reference):
    """The same closed loop integrated in absolute coordinates [q, q̇]."""
    walls, t, y = [], None, None
    n_steps = round(plan.tf / step)
    for _ in range(repeats):
        start = time.perf_counter()
        loop = ClosedLoop(plan, 400.0, 40.0, saturate, model, state="absolute")
        if method.name == "rk4":
            loop.use_lattice(0.0, step / 2, 2 * n_steps + 1)
        else:
            loop.use_lattice(0.0, step, -(-n_steps // method.k) * method.k + 1)
        with np.errstate(all="ignore"):
            solution = method.integrate(loop, 0.0, loop.initial_state(), step, n_steps)
        walls.append(time.perf_counter() - start)
        keep = solution.t <= plan.tf + 1e-9
        t, y = solution.t[keep], solution.y[keep]
    if not np.all(np.isfinite(y)):
        return statistics.median(walls), float("nan")
    hand = hand_positions(model, plan.scenario.robot.tip, y[:, : plan.scenario.robot.n])
    return statistics.median(walls), float(np.linalg.norm(hand - reference.hand(t), axis=1).max())


def run_dop853(plan, model, saturate, rtol, repeats, reference):
    walls = []
    for _ in range(repeats):
        start = time.perf_counter()
        loop = ClosedLoop(plan, 400.0, 40.0, saturate, model)
        solution = solve_ivp(
            Reference._scalar(loop),
            (0.0, plan.tf),
            loop.initial_state(),
            method="DOP853",
            rtol=rtol,
            atol=rtol,
            dense_output=True,
        )
        walls.append(time.perf_counter() - start)
    t = np.linspace(0.0, plan.tf, round(plan.tf / 0.005) + 1)
    x = loop.absolute(t, solution.sol(t).T)
    hand = hand_positions(model, plan.scenario.robot.tip, x[:, : loop.n])
    error = float(np.linalg.norm(hand - reference.hand(t), axis=1).max())
    return statistics.median(walls), error, int(solution.nfev)


def _median_us(fn, calls: int, repeats: int) -> float:
    fn()
    runs = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        runs.append((time.perf_counter() - start) / calls)
    return 1e6 * statistics.median(runs)


def profile(plan, repeats: int) -> dict:
    """Where the loop's time goes, part by part, measured alone.

    - the right-hand side for a batch of B states, and the two batched Pinocchio calls in it,
    - each integrator's own work per round (its loop and algebra, with a free right-hand
      side),
    - the setup: the loop's construction (reference, steps at the nodes) and the lattice.
    """
    n = plan.scenario.robot.n
    loop = ClosedLoop(plan, 400.0, 40.0, True)
    loop.use_lattice(0.0, 0.005, round(plan.tf / 0.005) + 1)
    rhs, pinocchio = {}, {}
    for batch in (1, 2, 4, 8):
        t = plan.tf / 2 + 0.005 * np.arange(batch)
        y = np.full((batch, 2 * n), 1e-4)
        q, v, a, out = (np.full((batch, n), 0.1) for _ in range(4))
        rhs[batch] = _median_us(lambda t=t, y=y: loop(t, y), 2000, repeats)

        def calls(q=q, v=v, a=a, out=out):
            loop.planned.inverse(q, v, a, out)
            loop.simulated.forward(q, v, a, out)

        pinocchio[batch] = _median_us(calls, 2000, repeats)

    def free(t, y):
        return np.empty_like(y)

    integrator = {}
    for method in (rk4(), bpc(2, 2), bpc(4, 2), bpc(8, 2)):
        solution = method.integrate(free, 0.0, np.zeros(2 * n), 0.005, 400)
        seconds = _median_us(
            lambda m=method: m.integrate(free, 0.0, np.zeros(2 * n), 0.005, 400), 1, repeats
        )
        integrator[method.name] = seconds / solution.rounds

    def setup():
        ClosedLoop(plan, 400.0, 40.0, True).use_lattice(0.0, 0.005, round(plan.tf / 0.005) + 1)

    return {
        "rhs_us": rhs,
        "pinocchio_us": pinocchio,
        "integrator_us_per_round": integrator,
        "setup_ms": 1e-3 * _median_us(setup, 1, repeats),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="runs per figure (median)")
    parser.add_argument("--quick", action="store_true", help="a smoke run: 2 repeats, 3 steps")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "simulation.json"))
    args = parser.parse_args(argv)
    repeats = 2 if args.quick else args.repeats
    steps = STEPS[1:4] if args.quick else STEPS
    results = {
        "machine": {
            "python": sys.version.split()[0],
            "pinocchio": pin.__version__,
            "numpy": np.__version__,
            "cpus": os.cpu_count(),
            "platform": platform.platform(),
            "load_average_at_start": os.getloadavg(),
        },
        "repeats": repeats,
        "target_error": TARGET,
        "arms": {},
    }
    for arm, toml in ARMS.items():
        plan = dpct.plan(dpct.Scenario.from_toml(ROOT / "examples" / toml))
        robot = plan.scenario.robot
        payload = 0.2 * arm_mass(robot.model)
        arm_result = {
            "tf": plan.tf,
            "payload": payload,
            "cases": {},
            "absolute_state": [],
            "threads": {},
            "profile": {},
        }
        for case in ("nominal", "payload"):
            model = (
                robot.model if case == "nominal" else with_payload(robot.model, robot.tip, payload)
            )
            reference = Reference(plan, model, saturate=case == "nominal")
            rows = []
            for (integrator, block), step in itertools.product(FIXED, steps):
                name = method_name(integrator, block)
                run = run_fixed(
                    plan, integrator, block, step, payload if case == "payload" else 0, repeats
                )
                if run is None:
                    rows.append({"method": name, "step": step, "refused": True})
                    continue
                wall, sim = run
                error = float(np.linalg.norm(sim.hand - reference.hand(sim.t), axis=1).max())
                rows.append(
                    {
                        "method": name,
                        "step": step,
                        "wall_ms": 1e3 * wall,
                        "error_m": error,
                        "rtf": plan.tf / wall,
                        "rounds": sim.rounds,
                        "evaluations": sim.evaluations,
                    }
                )
            saturate = case == "nominal"
            for rtol in TOLERANCES:
                wall, error, nfev = run_dop853(
                    plan, model, saturate, rtol, max(1, repeats // 2), reference
                )
                rows.append(
                    {
                        "method": "dop853",
                        "rtol": rtol,
                        "wall_ms": 1e3 * wall,
                        "error_m": error,
                        "rtf": plan.tf / wall,
                        "rounds": nfev,
                        "evaluations": nfev,
                    }
                )
            arm_result["cases"][case] = {
                "rows": rows,
                "best": best_at_target(rows),
                "reference_seconds": reference.seconds,
            }
            print_table(arm, case, plan.tf, rows)
            if case == "payload":
                for method, step in ((rk4(), 0.005), (bpc(4, 2), 0.005), (bpc(8, 2), 0.005)):
                    wall, error = run_absolute(plan, method, step, model, False, repeats, reference)
                    arm_result["absolute_state"].append(
                        {
                            "method": method.name,
                            "step": step,
                            "wall_ms": 1e3 * wall,
                            "error_m": error,
                        }
                    )
        for threads in (1, 2):
            wall, sim = run_fixed(plan, "bpc", 4, 0.005, 0, repeats, threads=threads)
            arm_result["threads"][str(threads)] = {"wall_ms": 1e3 * wall, "rtf": plan.tf / wall}
        arm_result["profile"] = profile(plan, repeats)
        results["arms"][arm] = arm_result
        print_extras(arm, arm_result)
    results["machine"]["load_average_at_end"] = os.getloadavg()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1, allow_nan=True))
    print(f"\nwrote {out}")
    return 0


def best_at_target(rows) -> dict:
    """Per method, the fastest run whose error is <= TARGET; BPC's best over RK4's best."""
    best = {}
    for row in rows:
        if row.get("refused") or not np.isfinite(row["error_m"]) or row["error_m"] > TARGET:
            continue
        name = row["method"]
        if name not in best or row["wall_ms"] < best[name]["wall_ms"]:
            best[name] = row
    bpcs = [r for n, r in best.items() if n.startswith("bpc")]
    summary = {"per_method": best}
    if bpcs and "rk4" in best:
        fastest = min(bpcs, key=lambda r: r["wall_ms"])
        summary["bpc_vs_rk4"] = {
            "bpc": fastest["method"],
            "bpc_step": fastest["step"],
            "rk4_step": best["rk4"]["step"],
            "rk4_wall_over_bpc_wall": best["rk4"]["wall_ms"] / fastest["wall_ms"],
        }
    return summary


def print_table(arm, case, tf, rows) -> None:
    print(f"\n{arm}, {case} (tf = {tf:.3f} s): median wall time of the loop, end-effector error")
    print(
        f"{'method':<16}{'h / rtol':>10}{'rounds':>8}{'wall [ms]':>11}{'RTF':>8}"
        f"{'EE error [m]':>14}"
    )
    for row in rows:
        setting = f"{row['step']:g}" if "step" in row else f"{row['rtol']:.0e}"
        if row.get("refused"):
            print(f"{row['method']:<16}{setting:>10}{'refused: outside the stability range':>41}")
            continue
        print(
            f"{row['method']:<16}{setting:>10}{row['rounds']:>8}{row['wall_ms']:>11.2f}"
            f"{row['rtf']:>8.0f}{row['error_m']:>14.2e}"
        )
    summary = best_at_target(rows)
    for name, row in summary["per_method"].items():
        setting = f"h = {row['step']:g}" if "step" in row else f"rtol = {row['rtol']:.0e}"
        print(f"  <= 1 um: {name:<15} {setting:<14} {row['rtf']:6.0f}x real time")
    if "bpc_vs_rk4" in summary:
        ratio = summary["bpc_vs_rk4"]
        print(
            f"  BPC vs RK4 at <= 1 um: RK4 wall / {ratio['bpc']} wall = "
            f"{ratio['rk4_wall_over_bpc_wall']:.2f}"
        )


def print_extras(arm, result) -> None:
    print(
        f"\n{arm}: the payload loop in absolute coordinates [q, q̇] (why the state is compensated)"
    )
    for row in result["absolute_state"]:
        print(
            f"  {row['method']:<16} h = {row['step']:g}: {row['wall_ms']:7.2f} ms,"
            f" error {row['error_m']:.2e} m"
        )
    threads = result["threads"]
    print(
        f"{arm}: bpc(4, 2), h = 0.005: 1 thread {threads['1']['wall_ms']:.2f} ms, "
        f"2 threads {threads['2']['wall_ms']:.2f} ms"
    )
    prof = result["profile"]
    print(f"{arm}: where a round's time goes [us] (setup {prof['setup_ms']:.2f} ms per run)")
    print(f"  {'B states':<10}{'rhs':>8}{'pinocchio':>11}{'numpy/numba glue':>18}")
    for batch, rhs in prof["rhs_us"].items():
        pinocchio = prof["pinocchio_us"][batch]
        print(f"  {batch:<10}{rhs:>8.2f}{pinocchio:>11.2f}{rhs - pinocchio:>18.2f}")
    print(
        f"  {'integrator':<16}{'own work per round':>20}{'rounds per step':>17}{'round [us]':>12}"
    )
    for name, own in prof["integrator_us_per_round"].items():
        batch = 1 if name == "rk4" else int(name.split("k=")[1].split(",")[0])
        per_step = 4.0 if name == "rk4" else 3.0 / batch
        print(f"  {name:<16}{own:>20.2f}{per_step:>17.2f}{own + prof['rhs_us'][batch]:>12.2f}")


if __name__ == "__main__":
    sys.exit(main())
