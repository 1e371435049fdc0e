"""A plan's attempts (dpct.planning.attempts): the record, the notes it renders, the budget."""

import json
import re

import numpy as np
import pytest

import dpct
from dpct.errors import InvalidInput, OutOfBudget, WindowTooShort
from dpct.planning.attempts import SEARCHES, Attempt, Budget, Outcome, Stage, render
from dpct.planning.planner import SMOOTHING

from conftest import EXAMPLES


def test_notes_render_the_kept_branch_and_what_each_failed_step_did_next():
    """A round over a limit shows its own note, not its solve's; a found one shows both; a
    dropped candidate's steps are not shown, and a sentence said twice is shown once."""
    attempts = (
        Attempt(Stage.PATH, Outcome.DONE, notes=("path",)),
        Attempt(
            Stage.ROUND,
            Outcome.OVER,
            notes=("tightened",),
            steps=(Attempt(Stage.GRID, Outcome.FOUND, notes=("refined, then dropped",)),),
        ),
        Attempt(
            Stage.ROUND,
            Outcome.FOUND,
            steps=(Attempt(Stage.GRID, Outcome.FOUND, notes=("refined",)),),
        ),
        Attempt(
            Stage.CANDIDATE,
            Outcome.DROPPED,
            steps=(Attempt(Stage.PATH, Outcome.DONE, notes=("its own path",)),),
        ),
        Attempt(
            Stage.CANDIDATE,
            Outcome.KEPT,
            notes=("kept",),
            steps=(Attempt(Stage.PATH, Outcome.DONE, notes=("path",)),),  # said once already
        ),
    )
    assert render(attempts) == ("path", "tightened", "refined", "kept")


def test_the_paper_case_2_plan_records_its_ladder(paper_plans):
    """Case 2's default grid is too slow for the window, so the rows are refined: the
    attempts say so in the order it happened, with the grid each step ran on."""
    plan = paper_plans["case2"]
    s = plan.scenario
    steps = [a for a in plan.attempts[-1].walk() if a.stage in (Stage.GRID, Stage.ROWS)]
    assert steps[0].stage is Stage.GRID and steps[0].grid == (s.n1, s.n2)
    assert steps[0].outcome is Outcome.TOO_SLOW and steps[0].needed > s.window
    assert steps[-1].stage is Stage.ROWS and steps[-1].outcome is Outcome.FOUND
    assert steps[-1].grid == (plan.grid.n1, plan.grid.n2)
    assert steps[-1].grid[1] > s.n2
    # every step's time includes its steps'
    for attempt in plan.attempts:
        for a in attempt.walk():
            assert sum(step.seconds for step in a.steps) <= a.seconds + 1e-9
    assert plan.notes == render(plan.attempts)


def test_attempts_are_in_the_json(paper_plans):
    plan = paper_plans["case1"]
    solver = json.loads(plan.to_json())["solver"]
    assert solver["notes"] == list(plan.notes)
    assert [a["stage"] for a in solver["attempts"]] == [a.stage.value for a in plan.attempts]
    assert solver["attempts"] == [a.to_dict() for a in plan.attempts]


def test_a_budget_of_enough_searches_changes_nothing_and_one_too_few_stops(paper_plans):
    """The budget counts searches: the plan's own count plans the same motion, one fewer
    raises OutOfBudget (exit code 3) with what was tried."""
    plan = paper_plans["case2"]
    searches = sum(1 for a in plan.attempts for s in a.walk() if s.stage in SEARCHES)
    assert searches > 2
    same = dpct.plan(plan.scenario, budget=Budget(solves=searches))
    np.testing.assert_array_equal(same.trajectory.q, plan.trajectory.q)
    assert [a.stage for a in same.attempts] == [a.stage for a in plan.attempts]
    with pytest.raises(OutOfBudget, match=f"ran out after {searches - 1} searches") as info:
        dpct.plan(plan.scenario, budget=Budget(solves=searches - 1))
    assert info.value.exit_code == 3
    tried = [s for a in info.value.attempts for s in a.walk() if s.stage in SEARCHES]
    assert len(tried) == searches - 1


def test_a_deadline_stops_a_plan_before_its_first_search():
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    with pytest.raises(OutOfBudget, match="1e-09 s"):
        dpct.plan(scenario.replace(objective="tracking"), budget=Budget(seconds=1e-9))


def test_a_re_plan_keeps_to_its_budget(paper_plans):
    """Its REPLAN step says what it decided and holds its searches: as many plan the same
    re-plan, and a deadline already past stops it."""
    plan = paper_plans["case1"]
    belt = 1.05 * plan.scenario.belt_velocity
    replanned = dpct.replan(plan, 0.5, belt_velocity=belt)
    decided = replanned.attempts[0]
    assert decided.stage is Stage.REPLAN and decided.method == "splice"
    searches = sum(1 for s in decided.walk() if s.stage in SEARCHES)
    same = dpct.replan(plan, 0.5, belt_velocity=belt, budget=Budget(solves=searches))
    np.testing.assert_array_equal(same.trajectory.q, replanned.trajectory.q)
    with pytest.raises(OutOfBudget, match=re.escape("(replan at t = 0.5 s)")):
        dpct.replan(plan, 0.5, belt_velocity=belt, budget=Budget(seconds=1e-9))


def test_a_window_too_short_is_diagnosed_from_the_attempts():
    """The part leaves 0.25 s after t0: every grid tried is too slow, and the error's
    figure is the fastest of them plus the smoothing's lead of 0.75 w."""
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case1.toml")
    late = scenario.replace(part_start=np.array([-0.55, 1.732, 0.0]))
    with pytest.raises(WindowTooShort) as info:
        dpct.plan(late)
    tried = [a for a in info.value.attempts for a in a.walk() if a.stage in SEARCHES]
    assert tried and all(a.outcome is Outcome.TOO_SLOW for a in tried)
    rows = [a.grid[1] for a in tried]
    assert all(a.grid[0] == late.n1 for a in tried) and rows == sorted(set(rows))  # finer each
    fastest = min(a.needed for a in tried)
    assert info.value.needed == pytest.approx(fastest + 0.75 * SMOOTHING, rel=1e-12)


@pytest.mark.parametrize(
    "budget",
    [{"solves": 0}, {"solves": 1.5}, {"solves": True}, {"seconds": 0.0}, {"seconds": np.nan}],
)
def test_a_bad_budget_is_refused(budget):
    with pytest.raises(InvalidInput, match="Budget"):
        Budget(**budget)
