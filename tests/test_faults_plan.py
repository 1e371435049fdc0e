"""Signals to ``dpct plan``: one line and exit 128 + N, no output torn or left behind, ever.

Each run is a real ``dpct`` process in its own session, signalled at a moment that its own
output marks (started, planned, writing), so that the test does not race the machine.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from conftest import EXAMPLES
from processes import gone

CASE1 = EXAMPLES / "paper_case1.toml"


def _start(tmp_path, *outputs: str) -> subprocess.Popen:
    command = [sys.executable, "-m", "dpct.cli", "plan", str(CASE1), *outputs]
    return subprocess.Popen(
        command,
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _wait_for(process: subprocess.Popen, text: str, timeout: float = 240.0) -> None:
    """Read the process's stdout until a line holds ``text``."""
    deadline = time.monotonic() + timeout
    assert process.stdout is not None
    for line in process.stdout:
        if text in line:
            return
        assert time.monotonic() < deadline, f"no {text!r} in {timeout} s"
    raise AssertionError(f"the run ended before printing {text!r}")


def _outputs(tmp_path) -> list[str]:
    return sorted(p.name for p in tmp_path.rglob("*"))


@pytest.fixture(scope="module", autouse=True)
def warm():
    """Compile the kernels once, so that each signalled run reaches its moment quickly."""
    subprocess.run(
        [sys.executable, "-m", "dpct.cli", "plan", str(CASE1)],
        capture_output=True,
        timeout=600,
        check=True,
    )


@pytest.mark.parametrize(
    ("signum", "moment", "code", "what"),
    [
        (signal.SIGINT, "settling time", 130, "interrupted"),
        (signal.SIGTERM, "settling time", 143, "terminated (SIGTERM)"),
        (signal.SIGINT, "verify", 130, "interrupted"),
        (signal.SIGTERM, "verify", 143, "terminated (SIGTERM)"),
    ],
)
def test_a_signal_ends_the_run_with_one_line_and_no_output(tmp_path, signum, moment, code, what):
    """At the summary (planned, not verified) and at verify's line (the outputs being
    written: plots take seconds), the run stops with no file, final or temporary."""
    process = _start(tmp_path, "--json", "a.json", "--csv", "a.csv", "--plots", "figures")
    _wait_for(process, moment)
    os.kill(process.pid, signum)
    _, err = process.communicate(timeout=60)
    assert process.returncode == code
    assert err == f"dpct: error: {what} (no output written); rerun the command\n"
    assert _outputs(tmp_path) == []  # --plots figures/, made for the run, is taken back too
    assert gone(process.pid) == []


def test_sigkill_while_writing_leaves_no_torn_output_and_the_rerun_cleans_up(tmp_path):
    """SIGKILL cannot be caught: what it leaves is temporary files, never a partial output;
    the next write of the same outputs removes them."""
    process = _start(tmp_path, "--json", "a.json", "--csv", "a.csv", "--plots", ".")
    _wait_for(process, "verify")
    time.sleep(0.5)  # the plots are being rendered to their temporary files
    process.kill()
    process.communicate(timeout=60)
    left = _outputs(tmp_path)
    assert all(name.endswith(".dpct-tmp") for name in left if name.startswith("."))
    if "a.json" in left:  # every output moved in is whole
        json.loads((tmp_path / "a.json").read_text())
    rerun = _start(tmp_path, "--json", "a.json", "--csv", "a.csv", "--plots", ".")
    rerun.communicate(timeout=300)
    assert rerun.returncode == 0
    assert [name for name in _outputs(tmp_path) if name.startswith(".")] == []
    assert json.loads((tmp_path / "a.json").read_text())["status"] == "ok"
