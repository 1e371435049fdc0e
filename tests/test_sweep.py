import csv
import itertools
import math
import shutil

import numpy as np
import pytest

import dpct
import dpct.planning.planner
from dpct.cli import main
from dpct.errors import InvalidScenario
from dpct.planning.plan_result import peak_ratios
from dpct.sweeps.point import TIMING_COLUMNS
from dpct.sweeps.run import sweep
from dpct.sweeps.spec import Axis, SweepSpec

from conftest import EXAMPLES, PAPER_END, PAPER_START

CASE2 = EXAMPLES / "paper_case2.toml"
#: Case 2 on a small grid: 0.1 m/s plans; at 0.2 m/s a part 5 cm upstream leaves the line
#: before the arm can catch it; 0.3 m/s is beyond what joint1's velocity limit of 0.2 rad/s
#: lets the hand follow (0.17-0.234 m/s along the line).
SMALL = f"""
base = "{CASE2}"
[axes]
belt_speed = {{start = 0.1, stop = 0.3, step = 0.1}}
part_offset = [0.05, 0.2]
n1 = [20]
n2 = [40]
"""


def write(tmp_path, text, name="sweep.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def direct(base, belt_speed, part_offset, line_x=0.0, n1=20, n2=40, **limits):
    """The point's scenario built by hand: the paper's line runs along +x."""
    shift = np.array([line_x, 0.0, 0.0])
    start = PAPER_START + shift
    robot = base.robot.with_limits(**limits) if limits else base.robot
    return base.replace(
        robot=robot,
        hand_start=start,
        hand_end=PAPER_END + shift,
        belt_velocity=[belt_speed, 0.0, 0.0],
        part_start=start - [part_offset, 0.0, 0.0],
        n1=n1,
        n2=n2,
    )


def read_table(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def deterministic(rows):
    return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in rows]


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The small sweep, run once on the local pool of 2 workers into a results directory."""
    tmp = tmp_path_factory.mktemp("sweep")
    path = write(tmp, SMALL)
    out = tmp / "out"
    return path, out, sweep(path, out, workers=2, progress=False)


def test_rows_match_direct_plans_and_failures_are_recorded(small):
    _, out, result = small
    spec = result.spec
    assert spec.shape == (3, 2, 1, 1)
    assert len(result.rows) == 6 == len(read_table(out / "results.csv"))
    # Point order: the cartesian product with the first axis slowest.
    expected = list(itertools.product([0.1, 0.2, 0.3], [0.05, 0.2]))
    assert [(r["belt_speed"], r["part_offset"]) for r in result.rows] == expected
    assert [r["point"] for r in result.rows] == list(range(6))
    base = dpct.Scenario.from_toml(CASE2)
    statuses = {}
    for row in result.rows:
        scenario = direct(base, row["belt_speed"], row["part_offset"])
        statuses[(row["belt_speed"], row["part_offset"])] = row["status"]
        if row["status"] == "ok":
            plan = dpct.plan(scenario)
            assert row["settling_time"] == pytest.approx(plan.settling_time, rel=1e-12)
            assert row["cost"] == pytest.approx(plan.cost, rel=1e-12)
            window = (0.3 + row["part_offset"]) / row["belt_speed"]  # (L + d) / |v_b|
            assert row["window"] == pytest.approx(window, rel=1e-12)
            peak = np.abs(plan.trajectory.tau).max(axis=0) / [0.5, 0.2]
            assert [row["torque_ratio_joint1"], row["torque_ratio_joint2"]] == pytest.approx(peak)
            assert max(peak) <= 1 + 1e-9 and row["error"] == "" and row["blocking"] == ""
        else:
            with pytest.raises(dpct.Infeasible) as caught:
                dpct.plan(scenario)
            assert row["status"] == "infeasible" and row["error"] == str(caught.value)
            assert row["settling_time"] is None and row["cost"] is None
    assert statuses == {
        (0.1, 0.05): "ok", (0.1, 0.2): "ok", (0.2, 0.05): "infeasible", (0.2, 0.2): "ok",
        (0.3, 0.05): "infeasible", (0.3, 0.2): "infeasible",
    }  # fmt: skip
    blocking = {(r["belt_speed"], r["part_offset"]): r["blocking"] for r in result.rows}
    assert blocking[(0.2, 0.05)] == "window"
    assert blocking[(0.3, 0.05)] == blocking[(0.3, 0.2)] == "joint1 velocity"
    assert result.counts() == {"ok": 3, "infeasible": 3}


def test_resume_computes_only_the_missing_points(small, tmp_path, monkeypatch):
    _, out, full = small
    partial = tmp_path / "partial"
    partial.mkdir()
    shutil.copy(out / "sweep.json", partial)
    lines = (out / "results.csv").read_text().splitlines(keepends=True)
    # Points 0, 2 and 5 done, then a run killed in the middle of writing point 3.
    kept = [lines[0], lines[1], lines[3], lines[6], lines[4][:25]]
    (partial / "results.csv").write_text("".join(kept))
    planned = []
    original = dpct.planning.planner.plan

    def spy(scenario, **options):
        planned.append((float(scenario.belt_velocity[0]), float(scenario.part_start[0])))
        return original(scenario, **options)

    monkeypatch.setattr(dpct.planning.planner, "plan", spy)
    result = sweep(full.spec, partial, workers=1, progress=False)
    missing = [1, 3, 4]
    assert result.computed == tuple(missing)
    points = [full.spec.point(i) for i in missing]
    expected = [(p["belt_speed"], -0.8 - p["part_offset"]) for p in points]
    np.testing.assert_allclose(planned, expected, rtol=1e-12)
    assert deterministic(read_table(partial / "results.csv")) == deterministic(
        read_table(out / "results.csv")
    )
    # Everything is done: a third run plans nothing.
    planned.clear()
    again = sweep(full.spec, partial, workers=1, progress=False)
    assert planned == [] and again.computed == ()
    assert deterministic(again.rows) == deterministic(full.rows)


def test_points_on_one_line_reuse_the_ik_of_the_point_before(small, tmp_path, monkeypatch):
    """In one process every point after the first re-plans on the last plan's joint path
    (the rows still equal direct plans, as test_rows_match_direct_plans_... checks)."""
    _, _, full = small
    reused = []
    original = dpct.planning.planner.plan

    def spy(scenario, **options):
        reused.append(options.get("reuse") is not None)
        return original(scenario, **options)

    monkeypatch.setattr(dpct.planning.planner, "plan", spy)
    result = sweep(full.spec, tmp_path / "again", workers=1, progress=False)
    assert len(reused) == len(result.rows) and reused[1:] == [True] * (len(reused) - 1)
    assert deterministic(result.rows) == deterministic(full.rows)


def test_internal_errors_are_recorded_then_retried(tmp_path, monkeypatch, capsys):
    path = write(tmp_path, SMALL.replace("step = 0.1", "step = 0.2"))  # 0.1 and 0.3 m/s
    original = dpct.planning.planner.plan

    def broken(scenario, **options):
        if scenario.belt_velocity[0] == 0.1 and scenario.part_start[0] == pytest.approx(-1.0):
            raise ZeroDivisionError("a bug")
        return original(scenario, **options)

    monkeypatch.setattr(dpct.planning.planner, "plan", broken)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 1
    captured = capsys.readouterr()
    assert captured.err.startswith("dpct: error: 1 of 4 points failed with an internal error")
    rows = read_table(out / "results.csv")
    assert [r["status"] for r in rows] == ["ok", "error", "infeasible", "infeasible"]
    assert rows[1]["error"] == "internal error: ZeroDivisionError: a bug"
    monkeypatch.setattr(dpct.planning.planner, "plan", original)
    result = sweep(path, out, workers=1, progress=False)
    assert result.computed == (1,) and result.rows[1]["status"] == "ok"


def test_local_cluster_gives_the_local_results(small):
    from distributed import LocalCluster

    path, _, local = small
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:  # fmt: skip
        remote = sweep(path, scheduler=cluster.scheduler_address, progress=False)
    assert remote.engine.startswith("the Dask cluster at tcp://127.0.0.1:")
    assert len(remote.computed) == 6
    assert deterministic(remote.rows) == deterministic(local.rows)


def test_translations_limits_and_simulation(tmp_path):
    base = dpct.Scenario.from_toml(CASE2)
    # Translating the base by +5 cm in x is translating the line by -5 cm.
    spec = SweepSpec(base, {"belt_speed": [0.1], "part_offset": [0.1], "base_x": [0.0, 0.05],
                            "velocity": [[0.2, 0.21], [math.inf, math.inf]], "n1": [20],
                            "n2": [40]})  # fmt: skip
    result = sweep(spec, workers=1, simulate=True, progress=False)
    assert len(result.rows) == 4
    for row in result.rows:
        velocity = np.array(row["velocity"])
        scenario = direct(base, 0.1, 0.1, line_x=-row["base_x"], velocity=velocity)
        plan = dpct.plan(scenario)
        assert row["status"] == "ok" and row["cost"] == pytest.approx(plan.cost, rel=1e-12)
        assert row["settling_time"] == pytest.approx(plan.settling_time, rel=1e-12)
        ratios = [row["velocity_ratio_joint1"], row["velocity_ratio_joint2"]]
        if np.all(np.isfinite(velocity)):
            assert ratios == pytest.approx(np.abs(plan.trajectory.qd).max(axis=0) / velocity)
        else:
            assert ratios == [0.0, 0.0]  # no finite bound: nothing to reach
        simulation = dpct.simulate(plan)
        assert row["sim_settling_time"] == pytest.approx(simulation.settling_time, rel=1e-12)
        assert row["sim_max_error"] == pytest.approx(simulation.tracking_error.max(), rel=1e-9)
    # Without the velocity limits the 0.3 m/s belt is no longer blocked by joint1 velocity.
    fast = SweepSpec(base, {"belt_speed": [0.3], "part_offset": [0.2], "velocity_scale": [1, 2],
                            "n1": [20], "n2": [40]})  # fmt: skip
    rows = sweep(fast, workers=1, progress=False).rows
    assert rows[0]["status"] == "infeasible" and rows[0]["blocking"] == "joint1 velocity"
    assert rows[1]["status"] == "ok" and rows[1]["blocking"] == "" and rows[1]["error"] == ""


def test_cli_writes_table_and_maps_and_refuses_another_sweep(small, tmp_path, capsys):
    path = small[0]
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--plots"]) == 0
    printed = capsys.readouterr().out
    assert "6 points: 3 belt_speed x 2 part_offset" in printed and "3 ok, 3 infeasible" in printed
    for name in ("settling_time", "cost", "feasibility"):
        assert (out / f"map_{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert deterministic(read_table(out / "results.csv")) == deterministic(
        read_table(small[1] / "results.csv")
    )
    changed = write(tmp_path, SMALL.replace("[0.05, 0.2]", "[0.05, 0.25]"), "changed.toml")
    assert main(["sweep", str(changed), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("dpct: error: the results there come from a sweep with other axes")
    assert main(["sweep", str(path), "--out", str(out), "--simulate"]) == 2
    assert "made without --simulate" in capsys.readouterr().err
    assert main(["sweep", str(path), "--out", str(out), "--plots", "--x", "speed"]) == 2
    assert "the sweep has no axis 'speed'" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("change", "key"),
    [
        (("belt_speed = {", "belt_sped = {"), "axes.belt_sped"),
        (("step = 0.1}", "step = 0.1, nmu = 3}"), "axes.belt_speed.nmu"),
        (("step = 0.1}", "step = 0.1, num = 3}"), "axes.belt_speed"),
        (("step = 0.1}", "step = -0.1}"), "axes.belt_speed.step"),
        (("step = 0.1}", "step = 0.15}"), "axes.belt_speed.step"),  # 0.3 not a step on
        (("[0.05, 0.2]", "[]"), "axes.part_offset"),
        (("[0.05, 0.2]", "[0.05, 0.05]"), "axes.part_offset"),
        (("[0.05, 0.2]", "[-0.35]"), "axes.part_offset"),
        (("[0.05, 0.2]", '["far"]'), "axes.part_offset"),
        (("n1 = [20]", "n1 = [20.5]"), "axes.n1"),
        (("n1 = [20]", "velocity = [[0.2]]"), "axes.velocity"),
        (
            (
                "n1 = [20]",
                "n1 = {start = 2, stop = 1001, step = 1}\nline_x = {start = 0, stop = 1, num = 99}",
            ),
            "axes",
        ),
        (("[axes]", "seed = 3\n[axes]"), "seed"),
        ((str(CASE2), "missing.toml"), "base"),
        # The arm's task is xy: a shift along z would change nothing (or fail the IK).
        (("n1 = [20]", "n1 = [20]\nline_z = [0.0, 0.01]"), "axes.line_z"),
        (("n1 = [20]", "n1 = [20]\nbase_z = [0.05]"), "axes.base_z"),
        # 20 x 9500 is 1.8e9 DP edges, over the cap: refused before planning.
        (("n2 = [40]", "n2 = [9000, 9500]"), "axes.n2"),
        (("n1 = [20]", "n1 = [10001]"), "axes.n1"),
    ],
)
def test_bad_sweep_file_exits_2_naming_the_key(tmp_path, capsys, change, key):
    path = write(tmp_path, SMALL.replace(*change))
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"({key} in {path})" in err
    assert not out.exists()


def test_ranges_and_point_order():
    base = dpct.Scenario.from_toml(CASE2)
    spec = SweepSpec(base, {"belt_speed": {"start": 0.05, "stop": 0.3, "step": 0.05},
                            "part_offset": {"start": 0.1, "stop": 0.2, "num": 3},
                            "n2": {"start": 40, "stop": 60, "step": 10}})  # fmt: skip
    assert spec.axis("belt_speed").values == (0.05, 0.1, 0.15, 0.2, 0.25, 0.3)
    assert spec.axis("part_offset").values == (0.1, 0.15, 0.2)  # not 0.15000000000000002
    assert spec.axis("n2").values == (40, 50, 60)
    assert spec.size == 6 * 3 * 3
    for index, values in spec.points():
        assert spec.point(index) == values
    product = list(itertools.product(*(a.values for a in spec.axes)))
    assert [tuple(v.values()) for _, v in spec.points()] == product
    point = spec.scenario(spec.point(spec.size - 1))
    np.testing.assert_allclose(point.belt_velocity, [0.3, 0, 0])
    np.testing.assert_allclose(point.part_start, PAPER_START - [0.2, 0, 0])
    assert point.part_offset == pytest.approx(-0.2 / 0.3) and point.n2 == 60


def test_a_killed_worker_loses_no_point(small, tmp_path):
    import signal
    import threading
    import time

    import psutil

    path, out, full = small
    results = {}
    thread = threading.Thread(target=lambda: results.update(
        result=sweep(path, tmp_path / "out", workers=2, progress=False)))  # fmt: skip
    thread.start()
    table = tmp_path / "out" / "results.csv"
    killed = None
    while thread.is_alive() and killed is None:
        workers = [p for c in psutil.Process().children() for p in c.children()]
        if workers and table.exists() and len(table.read_text().splitlines()) >= 2:
            killed = len(table.read_text().splitlines()) - 1
            workers[0].send_signal(signal.SIGKILL)
        time.sleep(0.01)
    thread.join()
    assert killed is not None and killed < 6  # a worker died mid-sweep
    assert deterministic(results["result"].rows) == deterministic(full.rows)
    assert deterministic(read_table(table)) == deterministic(read_table(out / "results.csv"))


def test_bad_scheduler_address_exits_2_and_writes_nothing(small, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["sweep", str(small[0]), "--out", str(out), "--scheduler", "nonsense://x"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("dpct: error: not a Dask scheduler address: unknown address scheme")
    assert not out.exists()


def test_bad_axis_messages_name_the_task_and_the_grid():
    base = dpct.Scenario.from_toml(CASE2)
    with pytest.raises(dpct.InvalidInput) as caught:
        SweepSpec(base, {"line_z": [0.0, 0.01]})
    assert caught.value.exit_code == 2 and caught.value.key == "axes.line_z"
    assert caught.value.what == "the task 'xy' does not control z, so the line cannot move along it"
    with pytest.raises(dpct.InvalidInput) as caught:
        SweepSpec(base, {"n2": [9000, 9500]})  # with the base's n1 = 50
    assert caught.value.key == "axes.n2" and "50 x 9500 grid" in caught.value.what
    with pytest.raises(dpct.InvalidInput) as caught:
        SweepSpec(base, ["belt_speed"])
    assert caught.value.key == "axes" and "must be Axis objects" in caught.value.what


def test_axis_objects_are_validated_into_new_ones():
    base = dpct.Scenario.from_toml(CASE2)
    given = (Axis("belt_speed", [0.2, 0.1]), Axis("n1", [20.0]))
    spec = SweepSpec(base, given)
    assert given[0].values == [0.2, 0.1] and given[1].values == [20.0]  # left as they were
    assert spec.axis("belt_speed").values == (0.2, 0.1) and spec.axis("n1").values == (20,)
    assert spec.axes[0] is not given[0]
    assert isinstance(spec.axis("n1").values[0], int)


def test_peak_ratios_measure_each_side_against_its_own_bound():
    inf = math.inf
    values = np.array([[-0.2, 0.1, 3.0, 0.2], [0.25, -0.45, -1.0, -5.0]])
    lo = np.array([-0.2, -0.6, -inf, -inf])
    hi = np.array([0.5, 0.2, inf, 0.4])
    # joint1: -0.2 on a -0.2 bound is 1 (not 0.2 / 0.5); joint2: max(0.1 / 0.2, -0.45 / -0.6);
    # joint3: no finite bound; joint4: only hi = 0.4 is finite, 0.2 / 0.4.
    np.testing.assert_allclose(peak_ratios(values, lo, hi), [1.0, 0.75, 0.0, 0.5])


def test_asymmetric_limits_give_the_same_ratio_in_the_rows_and_the_summary():
    base = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml").replace(n1=20, n2=40)
    lo, hi = np.array([-0.5, -0.2]), np.array([0.6, 0.35])
    base = base.replace(robot=base.robot.with_limits(torque=(lo, hi)))
    row = sweep(SweepSpec(base, {"belt_speed": [0.2]}), workers=1, progress=False).rows[0]
    plan = dpct.plan(base)
    tau = plan.trajectory.tau
    expected = np.maximum(tau / hi, tau / lo).max(axis=0)  # by hand: both bounds finite
    assert row["status"] == "ok"
    assert [row["torque_ratio_joint1"], row["torque_ratio_joint2"]] == pytest.approx(expected)
    table = plan.summary().splitlines()
    joint2 = next(line for line in table if line.startswith("joint2"))
    assert joint2.split()[-2:] == ["-0.2/0.35", f"{expected[1]:.3f}"]


def _reversed_line(base):
    """Case 1 run from hand.end back to hand.start: the line runs along -x."""
    return base.replace(
        hand_start=base.hand_end,
        hand_end=base.hand_start,
        part_start=base.hand_end + np.array([0.1, 0.0, 0.0]),
        belt_velocity=[-0.2, 0.0, 0.0],
    )


def _oblique_line(base):
    """Case 1 with the line turned to run along (0.6, -0.8) from the same hand.start."""
    start = base.hand_start
    return base.replace(hand_end=start + 0.3 * np.array([0.6, -0.8, 0.0]),
                        part_start=start - 0.1 * np.array([0.6, -0.8, 0.0]),
                        belt_velocity=0.2 * np.array([0.6, -0.8, 0.0]))  # fmt: skip


@pytest.mark.parametrize("turn", [_reversed_line, _oblique_line])
def test_belt_speed_and_part_offset_follow_a_line_not_along_x(turn):
    base = turn(dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml"))
    u = (base.hand_end - base.hand_start) / np.linalg.norm(base.hand_end - base.hand_start)
    spec = SweepSpec(base, {"belt_speed": [0.15], "part_offset": [0.05, 0.15],
                            "line_y": [0.0, -0.02], "n1": [20], "n2": [40]})  # fmt: skip
    result = sweep(spec, workers=1, progress=False)
    for row in result.rows:
        shift = np.array([0.0, row["line_y"], 0.0])
        start = base.hand_start + shift
        direct = base.replace(hand_start=start, hand_end=base.hand_end + shift,
                              belt_velocity=0.15 * u, part_start=start - row["part_offset"] * u,
                              n1=20, n2=40)  # fmt: skip
        point = spec.scenario(spec.point(row["point"]))
        for name in ("hand_start", "hand_end", "belt_velocity", "part_start"):
            np.testing.assert_allclose(getattr(point, name), getattr(direct, name), atol=1e-15)
        # The dimensionless x̃1(t0) of the scenario is -d / L: d is metres upstream.
        assert point.part_offset == pytest.approx(-row["part_offset"] / 0.3)
        assert row["status"] == "ok", row["error"]
        plan = dpct.plan(direct)
        assert row["cost"] == pytest.approx(plan.cost, rel=1e-12)
        assert row["settling_time"] == pytest.approx(plan.settling_time, rel=1e-12)


def test_refuses_a_changed_base_and_a_table_without_its_record(small, tmp_path, capsys):
    path, out, _ = small
    base = CASE2.read_text().replace('"../robots/', f'"{EXAMPLES.parent}/robots/')
    (tmp_path / "base.toml").write_text(base.replace("torque = [0.5, 0.2]", "torque = [0.5, 0.25]"))
    changed = write(tmp_path, SMALL.replace(str(CASE2), str(tmp_path / "base.toml")))
    before = (out / "results.csv").read_text()
    assert main(["sweep", str(changed), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("dpct: error: the results there were planned on another base scenario")
    assert (out / "results.csv").read_text() == before
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(out / "results.csv", alone)
    assert main(["sweep", str(path), "--out", str(alone)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("dpct: error: results.csv is there without the sweep.json")
    assert sorted(p.name for p in alone.iterdir()) == ["results.csv"]


def test_maps_of_a_one_axis_sweep_need_an_x_axis(tmp_path, capsys):
    path = write(tmp_path, f'base = "{CASE2}"\n[axes]\nbelt_speed = [0.1, 0.2]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--plots", "--y", "belt_speed"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("dpct: error: the sweep's only axis, 'belt_speed', is the map's y axis")
    assert not out.exists()


def test_a_task_that_raises_gives_error_rows_without_a_new_pool(tmp_path, monkeypatch):
    import concurrent.futures
    import importlib
    import pickle

    sweep_module = importlib.import_module("dpct.sweeps.point")

    pools = []

    class Counted(concurrent.futures.ProcessPoolExecutor):
        def __init__(self, *args, **kwargs):
            pools.append(self)
            super().__init__(*args, **kwargs)

    def stale(cls, spec, simulate):  # a sweep pickled by another dpct: every task raises
        return cls("stale", pickle.dumps(("0.0.0", spec, simulate)))

    monkeypatch.setattr(concurrent.futures, "ProcessPoolExecutor", Counted)
    monkeypatch.setattr(sweep_module.Payload, "of", classmethod(stale))
    spec = SweepSpec.from_toml(write(tmp_path, SMALL.replace("step = 0.1", "step = 0.2")))
    result = sweep(spec, workers=2, progress=False)
    assert len(pools) == 1
    assert [row["status"] for row in result.rows] == ["error"] * 4
    for row in result.rows:
        assert row["error"].startswith("internal error: the worker failed: RuntimeError: the "
                                       "sweep comes from dpct 0.0.0")  # fmt: skip


def test_objective_kind_is_a_string_axis(tmp_path):
    """``objective_kind = ["tracking", "catch"]``: each point plans its own objective, the
    catch never settles later than tracking, and the CSV reads back with the strings."""
    text = f"""
base = "{EXAMPLES / "paper_case1.toml"}"
[axes]
objective_kind = ["tracking", "catch"]
belt_speed = [0.15, 0.2]
"""
    spec = SweepSpec.from_toml(write(tmp_path, text))
    assert spec.axis("objective_kind").is_text and spec.size == 4
    kinds = [spec.scenario(spec.point(i)).objective for i in range(4)]
    assert kinds == ["tracking"] * 2 + ["catch"] * 2
    result = dpct.sweep(spec, tmp_path / "out", workers=1)
    kinds, settle = result.column("objective_kind"), result.column("settling_time")
    assert list(kinds) == ["tracking", "tracking", "catch", "catch"]
    assert np.all(settle[2:] <= settle[:2] + 1e-3)
    again = dpct.sweep(spec, tmp_path / "out", workers=1)  # resumes from the CSV
    assert list(again.column("objective_kind")) == list(kinds)


@pytest.mark.parametrize(
    ("axis", "what"),
    [
        ('objective_kind = ["fastest"]', "unknown value"),
        ("objective_kind = [1.0]", "unknown value"),
    ],
)
def test_bad_string_axis_is_named(tmp_path, axis, what):
    text = f'base = "{EXAMPLES / "paper_case1.toml"}"\n[axes]\n{axis}\n'
    with pytest.raises(InvalidScenario, match=what) as info:
        SweepSpec.from_toml(write(tmp_path, text))
    assert info.value.key == "axes.objective_kind"


def test_bad_worker_counts_name_the_call_or_the_flag(small, tmp_path, capsys):
    """The library names its own argument, the command line its flag."""
    from dpct.errors import InvalidInput

    path, _, _ = small
    with pytest.raises(InvalidInput) as info:
        sweep(path, tmp_path / "a", workers=0, progress=False)
    assert info.value.where == "sweep(workers=...)" and "--workers" not in str(info.value)
    assert main(["sweep", str(path), "--out", str(tmp_path / "b"), "--workers", "0"]) == 2
    assert "(--workers)" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


#: Two points that plan in a blink.
TINY = f"""
base = "{CASE2}"
[axes]
belt_speed = [0.1]
part_offset = [0.05, 0.2]
n1 = [20]
n2 = [40]
"""


def test_a_directory_another_sweep_writes_is_refused_in_one_line(tmp_path, capsys):
    import fcntl
    import os

    path = write(tmp_path, TINY)
    out = tmp_path / "out"
    out.mkdir()
    held = os.open(out, os.O_RDONLY)  # as a running sweep holds it
    try:
        fcntl.flock(held, fcntl.LOCK_EX)
        assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 2
        assert capsys.readouterr().err == (
            f"dpct: error: another sweep is writing this results directory ({out}); wait for "
            "it to end, or use another --out directory\n"
        )
        assert list(out.iterdir()) == []
    finally:
        os.close(held)
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0
    # The lock goes with the sweep, also when it fails.
    (out / "sweep.json").write_text("{")
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 2
    assert capsys.readouterr().err.startswith("dpct: error: cannot read the sweep record")
    again = os.open(out, os.O_RDONLY)
    try:
        fcntl.flock(again, fcntl.LOCK_EX | fcntl.LOCK_NB)
    finally:
        os.close(again)


def test_an_empty_table_is_read_as_no_rows(tmp_path):
    path = write(tmp_path, TINY)
    out = tmp_path / "out"
    full = sweep(path, out, workers=1, progress=False)
    (out / "results.csv").write_text("")  # a sweep stopped as it made the table
    again = sweep(path, out, workers=1, progress=False)
    assert again.computed == (0, 1) and deterministic(again.rows) == deterministic(full.rows)
    (out / "sweep.json").unlink()
    (out / "results.csv").write_text("")  # and before it wrote its record
    third = sweep(path, out, workers=1, progress=False)
    assert third.computed == (0, 1) and deterministic(third.rows) == deterministic(full.rows)


def test_a_blocking_entry_is_typed_and_its_table_text_reads_back():
    """Each entry is a kind and a joint; the table's text gives them back, so that the map
    marks "jerk or torque rate" with both letters (it read the last word, "rate", once)."""
    from dpct.errors import Blocking
    from dpct.output.plots import _sweep_letters
    from dpct.sweeps.run import blocking_kinds

    entries = (Blocking("velocity", "joint2"), Blocking("jerk"), Blocking("torque_rate"))
    text = "; ".join(map(str, entries))
    assert text == "joint2 velocity; jerk; torque_rate"
    assert tuple(Blocking.parse(part) for part in text.split("; ")) == entries
    assert blocking_kinds(text) == ["velocity", "jerk", "torque_rate"]
    assert _sweep_letters({"status": "infeasible", "blocking": "jerk; torque_rate"}) == "JQ"
    with pytest.raises(TypeError, match="Blocking entries"):
        dpct.Infeasible("what", "where", "fix", ["joint1 velocity"])
