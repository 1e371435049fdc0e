import errno
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import dpct
from dpct.cli import main

from conftest import EXAMPLES, PLANAR2

CASE1 = EXAMPLES / "paper_case1.toml"
#: Case 1 with an absolute URDF path, to be written anywhere.
CASE1_TEXT = CASE1.read_text().replace("../robots/planar2.urdf", str(PLANAR2))


def write(tmp_path, text, name="scenario.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_plan_writes_json_and_csv(tmp_path, capsys):
    out_json, out_csv = tmp_path / "plan.json", tmp_path / "plan.csv"
    assert main(["plan", str(CASE1), "--json", str(out_json), "--csv", str(out_csv)]) == 0
    printed = capsys.readouterr().out
    assert "settling time" in printed and "verify          passed" in printed
    result = json.loads(out_json.read_text())
    expected = {
        "status", "dpct_version", "robot", "scenario", "t0", "tf", "settling_time", "dwell",
        "cost", "solve_time", "max_abs_torque", "nodes", "trajectory",
    }  # fmt: skip
    assert expected <= set(result)
    assert result["status"] == "ok" and result["t0"] == 0.0 and result["tf"] == 2.0
    assert result["robot"]["joints"] == ["joint1", "joint2"]
    assert result["robot"]["urdf"] == str(PLANAR2)
    nodes, traj = result["nodes"], result["trajectory"]
    assert len(nodes["t"]) == 51 and np.shape(nodes["q"]) == (51, 2)
    size = len(traj["t"])
    assert size == 2001 and traj["rate"] == 1000.0
    for key in ("q", "qd", "qdd", "tau"):
        assert np.shape(traj[key]) == (size, 2)
    assert np.shape(traj["hand"]) == np.shape(traj["part"]) == (size, 3)
    # The part rides the belt: x_p(t) = x_p(t0) + v_b t.
    np.testing.assert_allclose(traj["part"][-1], [-0.9 + 0.2 * 2.0, 1.732, 0.0], atol=1e-12)
    header = out_csv.read_text().splitlines()[0].split(",")
    assert header[:3] == ["t", "q_joint1", "q_joint2"]
    assert header[-3:] == ["part_x", "part_y", "part_z"]
    assert len(out_csv.read_text().splitlines()) == size + 1


def test_invalid_scenario_exits_2_with_one_line(tmp_path, capsys):
    path = write(tmp_path, CASE1_TEXT.replace("[grid]", "[grid]\nn3 = 2"))
    out = tmp_path / "never.json"
    assert main(["plan", path, "--json", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("dpct: error: unknown key (grid.n3 in ")
    assert "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[robot\n", "not valid TOML"),
        (CASE1_TEXT.replace('tip = "hand"', 'tip = "gripper"'), "frame 'gripper'"),
        (CASE1_TEXT.replace('task = "xy"', 'task = "pose"'), "6 coordinates"),
        (CASE1_TEXT.replace(str(PLANAR2), "nowhere.urdf"), "does not exist"),
        (
            CASE1_TEXT.replace("velocity = [0.2, 0.0, 0.0]", "velocity = [0.0005, 0.0, 0.0]"),
            "the belt speed 0.0005 m/s is below 0.001 m/s, the settling velocity tolerance",
        ),
    ],
)
def test_bad_inputs_exit_2(tmp_path, capsys, text, needle):
    assert main(["plan", write(tmp_path, text)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("dpct: error: ") and needle in err and err.count("\n") == 1


def test_a_torque_rate_with_check_nodes_exits_2(tmp_path, capsys):
    """Issue 29: paper case 2 (check = "nodes") with a torque rate limit used to plan and
    pass verify with the limit unheld; it is refused instead."""
    text = (
        (EXAMPLES / "paper_case2.toml").read_text().replace("../robots/planar2.urdf", str(PLANAR2))
    )
    text = text.replace("jerk = [0.96, 0.96]", "jerk = [0.96, 0.96]\ntorque_rate = [1e-9, 1e-9]")
    out = tmp_path / "never.json"
    assert main(["plan", write(tmp_path, text), "--json", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('dpct: error: check = "nodes" cannot hold a torque rate limit')
    assert "(limits.torque_rate in " in err and 'limits.check = "samples"' in err
    assert err.count("\n") == 1 and not out.exists()


def test_missing_scenario_exits_2(tmp_path, capsys):
    assert main(["plan", str(tmp_path / "none.toml")]) == 2
    assert "does not exist" in capsys.readouterr().err


#: A path component longer than the 255 bytes a Linux file system allows.
LONG = "a" * 300


@pytest.mark.parametrize(
    "arguments",
    [
        ["plan", f"{LONG}.toml"],
        ["plan", "{urdf}"],
        ["plan", str(CASE1), "--json", f"{LONG}.json"],
        ["plan", str(CASE1), "--plots", LONG],
        ["sweep", str(EXAMPLES / "sweep_belt_speed.toml"), "--out", LONG],
    ],
    ids=["scenario", "robot.urdf", "--json", "--plots", "sweep --out"],
)
def test_a_name_too_long_exits_2_before_any_work(tmp_path, capsys, monkeypatch, arguments):
    monkeypatch.chdir(tmp_path)
    urdf = write(tmp_path, CASE1_TEXT.replace(str(PLANAR2), f"{LONG}.urdf"))
    assert main([a.replace("{urdf}", urdf) for a in arguments]) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith("dpct: error: cannot ") and captured.err.count("\n") == 1
    assert "File name too long (" in captured.err and captured.out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scenario.toml"]


def test_infeasible_exits_3_and_writes_nothing(tmp_path, capsys):
    text = CASE1_TEXT.replace("part_start = [-0.9,", "part_start = [-0.55,")
    out_json, out_csv = tmp_path / "a.json", tmp_path / "a.csv"
    code = main(["plan", write(tmp_path, text), "--json", str(out_json), "--csv", str(out_csv)])
    assert code == 3
    err = capsys.readouterr().err
    assert err.startswith("dpct: error: the window is 0.250 s; the fastest catch found on the")
    assert not out_json.exists() and not out_csv.exists()
    assert list(tmp_path.iterdir()) == [tmp_path / "scenario.toml"]


def test_unwritable_output_exits_2_before_any_work(tmp_path, capsys):
    for command in (["plan", str(CASE1)], ["track", str(CASE1)], ["simulate", str(CASE1)]):
        code = main([*command, "--json", str(tmp_path / "no" / "dir" / "x.json")])
        assert code == 2
        captured = capsys.readouterr()
        assert "output directory does not exist" in captured.err
        assert captured.out == ""  # refused before planning: no summary printed
    (tmp_path / "file").write_text("")
    assert main(["plan", str(CASE1), "--plots", str(tmp_path / "file")]) == 2
    assert capsys.readouterr().err.startswith("dpct: error: is a file, not a directory (--plots")
    code = main(["track", str(CASE1), "--plots", str(tmp_path / "file" / "figures")])
    assert code == 2
    captured = capsys.readouterr()
    assert captured.err.startswith(f"dpct: error: holds a file, {tmp_path / 'file'}, not a")
    assert captured.out == ""
    assert main(["plan", str(CASE1), "--json", str(tmp_path)]) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith("dpct: error: is a directory, not a file (--json")
    assert captured.out == ""


def test_a_plots_directory_is_made_and_a_failed_write_takes_it_back(tmp_path, capsys, monkeypatch):
    figures = tmp_path / "new" / "figures"
    assert main(["plan", str(CASE1), "--plots", str(figures)]) == 0
    assert {"torques.png", "phase_plane.png"} <= {p.name for p in figures.iterdir()}

    def disk_full(self, path):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(dpct.Plan, "to_json", disk_full)
    json_path, plots = tmp_path / "x.json", tmp_path / "more" / "figures"
    code = main(["plan", str(CASE1), "--json", str(json_path), "--plots", str(plots)])
    assert code == 2 and "cannot write x.json: No space left on device" in capsys.readouterr().err
    assert not (tmp_path / "more").exists() and not json_path.exists()


def test_debug_shows_the_traceback(tmp_path, capsys):
    assert main(["--debug", "plan", str(tmp_path / "none.toml")]) == 2
    assert "Traceback" in capsys.readouterr().err


def test_demo_writes_both_cases(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["demo"]) == 0
    names = {p.name for p in (tmp_path / "dpct-demo").iterdir()}
    for case in ("paper_case1", "paper_case2", "paper_case2_samples"):
        assert {f"{case}.json", f"{case}.csv", f"{case}.html", f"{case}_torques.png"} <= names
        assert {f"{case}_phase_plane.png", f"{case}_joint_jerks.png"} <= names
    assert "compare_torques.png" in names and not [n for n in names if n.startswith(".")]
    printed = capsys.readouterr().out
    assert printed.count("verify          passed") == 3


def test_console_script_is_installed():
    done = subprocess.run(
        [sys.executable, "-m", "dpct.cli", "--version"], capture_output=True, text=True, check=True
    )
    assert done.stdout.startswith("dpct ")


def test_simulate_writes_the_simulation_key(tmp_path, capsys):
    out = tmp_path / "sim.json"
    assert main(["simulate", str(CASE1), "--json", str(out)]) == 0
    assert "real time" in capsys.readouterr().out
    document = json.loads(out.read_text())
    simulation = document["simulation"]
    keys = (
        "integrator step block corrections t q qd tau hand tracking_error settling_time "
        "max_error_after_settling max_abs_torque evaluations rounds wall_time real_time_factor"
    )
    assert set(keys.split()) <= set(simulation)
    assert document["status"] == "ok" and len(simulation["t"]) == len(simulation["hand"])
    # Computed-torque tracking of the planned arm stays on the part after settling.
    assert simulation["max_error_after_settling"] <= 1e-3


def test_a_closed_pipe_ends_quietly_with_the_sigpipe_status():
    done = subprocess.run(
        ["bash", "-c", f"{sys.executable} -m dpct.cli plan {CASE1} | head -1; "
         "echo ${PIPESTATUS[0]} >&2"],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert done.stdout.startswith("robot ")
    assert done.stderr.strip().splitlines() == ["141"]


def test_the_torque_table_aligns_long_joint_names(tmp_path):
    long = "a_very_long_shoulder_joint_name"
    urdf = tmp_path / "long.urdf"
    urdf.write_text(PLANAR2.read_text().replace('"joint1"', f'"{long}"'))
    robot = dpct.Robot.from_urdf(urdf, "hand", "xy")
    base = dpct.Scenario.from_toml(CASE1)
    summary = dpct.plan(base.replace(robot=robot.with_limits(torque=[0.5, 0.2]))).summary()
    rows = [line for line in summary.splitlines() if line.startswith(("joint ", long, "joint2"))]
    assert len(rows) == 3 and len({len(row) for row in rows}) == 1


def test_a_missing_mesh_warns_once_before_planning_and_the_replay_falls_back(tmp_path, capsys):
    """A visual mesh that cannot be found: one warning line, first, naming it and the key;
    every output written."""
    import re

    text = PLANAR2.read_text()
    start = text.index("<visual>")
    end = text.index("</visual>", start)
    visual = re.sub(
        r"<geometry>.*?</geometry>",
        '<geometry><mesh filename="package://missing/part.stl"/></geometry>',
        text[start:end],
        flags=re.S,
    )
    (tmp_path / "arm.urdf").write_text(text[:start] + visual + text[end:])
    (tmp_path / "s.toml").write_text(CASE1_TEXT.replace(str(PLANAR2), str(tmp_path / "arm.urdf")))
    out_json, out_html = tmp_path / "p.json", tmp_path / "p.html"
    assert main(["plan", str(tmp_path / "s.toml"), "--json", str(out_json), "--html",
                 str(out_html)]) == 0  # fmt: skip
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("dpct: warning:")]
    # the visual whose mesh is missing is left out, the other five are drawn
    assert len(lines) == 1 and "leaves out 1 of 6 visuals" in lines[0]
    assert "package://missing/part.stl" in lines[0] and "[robot] package_dirs" in lines[0]
    assert out_json.is_file() and out_html.stat().st_size > 100_000


def test_a_compile_is_announced_once_on_a_terminal(monkeypatch):
    """The first real numba compile after main() starts prints one notice, on a terminal."""
    import io

    import numba

    from dpct import cli

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    terminal = Terminal()
    monkeypatch.setattr(cli, "_announced", [])
    monkeypatch.setattr("sys.stderr", terminal)
    cli._announce_compiles()
    numba.njit(lambda x: x + 1)(1)  # compiled now: never cached
    numba.njit(lambda x: x + 2)(1)
    assert terminal.getvalue() == cli.COMPILE_NOTICE + "\n"
