"""Seeded mutations of the shipped examples: never a bug (exit 1), never a hang.

The quick run here: 60 cases of the paper's arm, in this process, each bounded by an alarm.
``benchmarks/faults.py`` runs hundreds, on every example, each in its own process.
"""

from __future__ import annotations

import signal

import pytest

from dpct.cli import main

from conftest import EXAMPLES
from fuzzing import cases

#: The examples on the paper's arm, which plan in well under a second once compiled.
NAMES = ["paper_case1.toml", "paper_case2.toml", "paper_case2_samples.toml",
            "paper_case1_belt_step.toml"]  # fmt: skip
#: How long one case may take [s]: a warm plan takes 0.1-2 s; a cold compile is done first.
TIMEOUT = 60


class Hang(BaseException):
    """The alarm: a BaseException, so that dpct's own error handling does not catch it."""


def _alarm(signum, frame):
    raise Hang()


@pytest.fixture(scope="module", autouse=True)
def compiled():
    """Compile the kernels before any case is timed."""
    for name in NAMES:
        assert main(["plan", str(EXAMPLES / name)]) == 0


@pytest.mark.parametrize("case", cases(NAMES, 60, seed=29), ids=lambda c: c.mutation)
def test_a_mutated_example_ends_in_a_plan_or_a_clear_error(case, tmp_path, capsys):
    path = tmp_path / "scenario.toml"
    path.write_text(case.text)
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(TIMEOUT)
    try:
        code = main(["plan", str(path)])
    except Hang:
        pytest.fail(f"{case.example} with {case.mutation}: still running after {TIMEOUT} s")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    err = capsys.readouterr().err
    assert code in (0, 2, 3), f"{case.example} with {case.mutation}: exit {code}: {err}"
    if code:
        lines = [line for line in err.splitlines() if not line.startswith("dpct: warning:")]
        assert len(lines) == 1 and lines[0].startswith("dpct: error: "), err
