"""Value objects keep read-only arrays of their own, and leave the caller's arrays alone."""

from __future__ import annotations

import numpy as np
import pytest

import dpct
from dpct.arrays import frozen
from dpct.limits import Limits
from dpct.model.line import Line
from dpct.planning.grid import Grid
from dpct.planning.motion import Motion

from conftest import EXAMPLES


def test_a_writable_array_is_copied_and_a_read_only_one_shared():
    mine = np.arange(3.0)
    kept = frozen(mine)
    assert mine.flags.writeable and not kept.flags.writeable
    mine[0] = 9.0
    assert kept[0] == 0.0
    assert frozen(kept) is kept  # already read-only: nothing to copy
    view = frozen(np.arange(6.0)[::2], contiguous=True)
    assert view.flags.c_contiguous and not view.flags.writeable


@pytest.mark.parametrize(
    "make",
    [
        lambda a: Limits(*([-a[:2] - 1.0, a[:2] + 1.0] * 6)),
        lambda a: Line(a[:3], a[:3] + 1.0, np.eye(3)),
        lambda a: Grid(a, a, 0),
        lambda a: Motion(a, a + 1.0, a, 0.05),
    ],
    ids=["Limits", "Line", "Grid", "Motion"],
)
def test_a_value_object_neither_freezes_nor_follows_the_callers_array(make):
    mine = np.array([0.1, 0.2, 0.3])
    made = make(mine)
    assert mine.flags.writeable
    before = {k: np.array(v) for k, v in vars(made).items() if isinstance(v, np.ndarray)}
    mine[:] = -5.0
    after = {k: v for k, v in vars(made).items() if isinstance(v, np.ndarray)}
    assert all(not v.flags.writeable for v in after.values())
    assert all(np.array_equal(before[k], after[k]) for k in before)


def test_a_scenario_leaves_the_callers_array_writable():
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    start = np.array(scenario.part_start)
    moved = scenario.replace(part_start=start)
    assert start.flags.writeable and not moved.part_start.flags.writeable
