"""Every benchmark still runs: a smoke run of each (``--quick``), its JSON to a temporary file.

These time nothing; the figures come from the full runs (``benchmarks/``), whose committed
results these never overwrite.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SMOKE = {
    "planning.py": ["--quick", "--repeats", "1"],
    "simulation.py": ["--quick"],
    "toppra_comparison.py": ["--quick"],
    "sweep.py": ["--quick"],
    "arms.py": ["--quick"],
    "first_run.py": ["--quick"],
    "tracking.py": ["--quick"],
    "faults.py": ["--quick"],
    "catch_replan.py": ["--quick"],
    "catch_bound.py": ["--quick"],
}


def test_every_benchmark_has_a_smoke_run():
    assert set(SMOKE) == {path.name for path in (ROOT / "benchmarks").glob("*.py")}


@pytest.mark.parametrize("name", sorted(SMOKE))
def test_benchmark_runs(name, tmp_path):
    out = tmp_path / "results.json"
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / name), *SMOKE[name], "--out", str(out)],
        capture_output=True, text=True, timeout=600, cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads(out.read_text())
