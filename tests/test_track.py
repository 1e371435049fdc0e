"""Online tracking in closed loop (dpct.track) and the belt profile it runs on."""

from __future__ import annotations

import json

import numpy as np
import pytest

import dpct
from dpct.errors import Infeasible, InvalidInput, InvalidScenario
from dpct.model.belt import BeltProfile
from dpct.simulation.tracking import _latest_stop, track

from conftest import EXAMPLES


def test_the_belt_runs_the_integral_of_its_speed():
    """The closed-form distance against a fine trapezoid of the speed (and a constant)."""
    belt = BeltProfile.parse([[0.2, 0.2], [0.5, 0.26], [0.9, 0.1], [1.4, 0.1]])
    t = np.linspace(0.0, 2.0, 200001)
    numeric = np.concatenate([[0.0], np.cumsum(0.5 * (belt.speed(t)[1:] + belt.speed(t)[:-1])
                                               * np.diff(t))])  # fmt: skip
    np.testing.assert_allclose(belt.distance(t), numeric, atol=1e-9)
    assert float(BeltProfile.constant(0.3).distance(2.0)) == pytest.approx(0.6)


@pytest.mark.parametrize(
    ("profile", "what"),
    [([[0.5, 0.2], [0.2, 0.2]], "increasing"), ([[-1, 0.2]], ">= 0"),
     ([[0, -0.1]], "speeds must be >= 0"), ([[0, 0.2, 1]], "pairs"), ("fast", "pairs"),
     ([[0, True]], "pairs"), ([["0", "0.2"]], "pairs")],
)  # fmt: skip
def test_bad_profiles_are_named(profile, what):
    with pytest.raises(InvalidInput, match=what):
        BeltProfile.parse(profile)
    base = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    with pytest.raises(InvalidScenario) as info:
        base.replace(belt_profile=profile)
    assert info.value.key == "conveyor.profile"


@pytest.fixture(scope="module")
def constant():
    """Case 1 with the earliest-catch objective (each re-plan catches again at once), the
    constant belt seen through the default noisy 100 Hz encoder."""
    base = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    return track(base.replace(objective="catch", cost=None))


def test_a_constant_belt_is_caught_and_held_within_the_limits(constant):
    run = constant
    assert run.first_catch is not None and run.stopped is None
    assert run.errors["reference"][0] <= 2e-3 and run.errors["simulation"][0] <= 2e-3
    for where, peaks in run.peaks.items():
        assert peaks and max(peaks.values()) <= 1.0 + 1e-6, (where, peaks)
    # the last plan's motion is the spliced reference from t0: at rest at hand.start there
    np.testing.assert_allclose(run.hand[0], run.scenario.hand_start, atol=1e-9)
    assert len(run.measured) == int(np.floor((run.t[-1] - 0.005) * 100.0 + 1e-9))


def test_the_report_and_its_files(constant, tmp_path):
    document = json.loads(constant.to_json())
    report = document["tracking"]
    assert set(report) >= {"settings", "profile", "first_catch", "error_after_catch",
                           "peak_ratios", "replans", "stopped", "real_time_factor"}  # fmt: skip
    replans = report["replans"]
    assert replans["count"] == sum(e["outcome"] == "ok" for e in replans["events"])
    assert report["settings"]["encoder_rate"] == 100.0
    rows = constant.to_csv().splitlines()
    assert rows[0] == "t,part,hand,error,simulated_hand" and len(rows) == len(constant.t) + 1
    # the simulated hand only where the simulation ran: none repeated past its last step
    last = constant.simulation.t[-1]
    cells = [row.split(",") for row in rows[1:]]
    assert all((cell[4] == "") == (float(cell[0]) > last) for cell in cells)


def test_the_same_seed_gives_the_same_run(constant):
    again = track(constant.scenario)
    np.testing.assert_array_equal(again.measured, constant.measured)
    other = track(constant.scenario, seed=1)
    assert not np.array_equal(other.measured[:, 1], constant.measured[:, 1])


def test_a_stopping_belt_stops_the_hand():
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case1_belt_stop.toml")
    run = track(scenario)
    assert run.stopped is not None and "too slow" in run.stopped
    assert not run.plan.scenario.tracks_part  # the stop plan
    np.testing.assert_allclose(run.plan.trajectory.qd[-1], 0.0, atol=1e-9)
    assert max(run.peaks["reference"].values()) <= 1.0 + 1e-6


def test_a_belt_step_is_caught_again_within_the_limits():
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case1_belt_step.toml")
    run = track(scenario, encoder_rate=50.0)
    assert run.first_catch is not None
    assert max(run.peaks["reference"].values()) <= 1.0 + 1e-6
    error = np.linalg.norm(run.hand - run.part, axis=1)
    assert error[run.t >= run.t[-1] - 0.2].max() <= 2e-3  # on the part again, within 2 mm


def test_the_ur10_stays_within_2_mm_of_a_part_on_a_sinusoidal_belt():
    """Issue 30's target: after the first catch, the hand stays within 2 mm of the part on a
    ±10 % sinusoidal belt (100 Hz encoder, 0.1 mm noise, 5 ms latency), within the limits."""
    run = track(dpct.Scenario.from_toml(EXAMPLES / "ur10_belt_sine.toml"))
    assert run.first_catch is not None and run.stopped is None
    assert run.errors["reference"][0] <= 2e-3 and run.errors["simulation"][0] <= 2e-3
    for where, peaks in run.peaks.items():
        assert max(peaks.values()) <= 1.0 + 1e-6, (where, peaks)


def test_a_belt_the_arm_cannot_follow_ends_with_a_stop_within_the_limits():
    """A belt stepping to 2.5 times its speed: every re-plan fails, and the loop stops the
    arm on the line, at rest, once the part has left it."""
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case1_belt_step.toml")
    run = track(scenario, profile=[(0.0, 0.2), (0.3, 0.2), (0.35, 0.5)], encoder_rate=50.0)
    assert run.stopped is not None and "past hand.end" in run.stopped
    # the part passes the hand (within 1 mm of it at some instant), but is never caught
    gap = np.linalg.norm(run.hand - run.part, axis=1)
    assert gap.min() <= run.scenario.settle_position_tol and run.first_catch is None
    assert not run.plan.scenario.tracks_part
    np.testing.assert_allclose(run.plan.trajectory.qd[-1], 0.0, atol=1e-9)
    assert run.plan.trajectory.r[-1] <= 1.0
    assert max(run.peaks["reference"].values()) <= 1.0 + 1e-6
    assert dpct.verify(run.plan).ok


def test_the_latest_stop_is_the_last_instant_a_stop_fits():
    plan = dpct.plan(dpct.Scenario.from_toml(EXAMPLES / "paper_case2.toml"))
    latest = _latest_stop(plan, 0.5, 0.01)
    assert 0.5 < latest < plan.tf
    assert dpct.verify(dpct.stop(plan, latest)).ok
    with pytest.raises(Infeasible, match="cannot stop on the line"):
        dpct.stop(plan, latest + 0.01)


@pytest.mark.parametrize(
    ("kwargs", "what", "arguments", "where"),
    [({"encoder_rate": 0.0}, "encoder rate", ("encoder_rate",), "track(encoder_rate=...)"),
     ({"noise": -1.0}, "noise", ("noise",), "track(noise=...)"),
     ({"latency": float("nan")}, "latency", ("latency",), "track(latency=...)"),
     ({"seed": 1.5}, "seed", ("seed",), "track(seed=...)"),
     ({"seed": -1}, "seed", ("seed",), "track(seed=...)"),
     ({"profile": [[1.0, 0.2], [0.5, 0.2]]}, "increasing", None, None),
     ({"latency": 5.0}, "never re-plan", ("encoder_rate", "latency"),
      "track(encoder_rate=..., latency=...)"),
     ({"encoder_rate": 1e-3}, "never re-plan", ("encoder_rate", "latency"),
      "track(encoder_rate=..., latency=...)"),
     ({"encoder_rate": 1e6}, r"1e\+06 Hz is above the controller's 1000 Hz \(output.rate\)",
      ("encoder_rate",), "track(encoder_rate=...)")],
)  # fmt: skip
def test_bad_settings_are_named(kwargs, what, arguments, where):
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    with pytest.raises(InvalidInput, match=what) as info:
        track(scenario, **kwargs)
    if arguments is not None:  # the arguments at fault, which the command line names as flags
        assert isinstance(info.value, dpct.InvalidArgument)
        assert info.value.arguments == arguments
        assert info.value.where == where


@pytest.mark.parametrize(
    ("flags", "where"),
    [(["--encoder-rate", "-5"], "(--encoder-rate);"), (["--seed", "-1"], "(--seed);"),
     (["--latency", "5"], "(--encoder-rate, --latency);"),
     (["--encoder-rate", "1e6"], "(--encoder-rate); give at most 1000 Hz")],
)  # fmt: skip
def test_the_command_line_names_its_flags(flags, where, capsys):
    from dpct.cli import main

    assert main(["track", str(EXAMPLES / "paper_case1.toml"), *flags]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("dpct: error: ") and where in error and "track(" not in error
    assert len(error.splitlines()) == 1


def test_the_command_line_writes_every_output(tmp_path, capsys):
    from dpct.cli import main

    out = tmp_path / "figures"
    out.mkdir()
    code = main(["track", str(EXAMPLES / "paper_case1_belt_stop.toml"), "--encoder-rate", "50",
                 "--json", str(tmp_path / "t.json"), "--csv", str(tmp_path / "t.csv"),
                 "--plots", str(out)])  # fmt: skip
    assert code == 0
    assert "re-plans" in capsys.readouterr().out
    assert json.loads((tmp_path / "t.json").read_text())["tracking"]["stopped"]
    assert (tmp_path / "t.csv").stat().st_size > 0 and (out / "tracking.png").stat().st_size > 0


def test_a_long_loop_shows_its_progress_in_simulated_time():
    """Every update redrawn (tqdm reads TQDM_MININTERVAL as it is imported: a new process)."""
    import os
    import re
    import subprocess
    import sys

    code = (
        "import dpct; from dpct.simulation.tracking import track; "
        f"run = track(dpct.Scenario.from_toml({str(EXAMPLES / 'paper_case1.toml')!r}), "
        "encoder_rate=20.0, progress=True); print(run.t[-1])"
    )
    env = os.environ | {"TQDM_MININTERVAL": "0"}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=300, check=True)  # fmt: skip
    shown = [float(now) for now in re.findall(r"([\d.]+) of [\d.]+ s simulated", done.stderr)]
    assert len(shown) >= 10 and shown == sorted(shown) and shown[-1] <= float(done.stdout)
