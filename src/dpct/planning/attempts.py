"""What a plan tried: its attempts, as data, and the budget that bounds them.

Every step of :func:`dpct.plan`, :func:`dpct.replan` and :func:`dpct.stop` (a DP solve on
a grid, a round of smoothing and checking on the samples, a candidate plan, a search of
the reachable sets) is an :class:`Attempt`: its stage, grid, method, weight, outcome and
seconds. A step that runs others holds theirs in ``steps``. A plan's notes are rendered
from its attempts (:func:`render`), and the planner's diagnosis of a failure reads them
(docs/design.md §12).
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import math
import time
from collections.abc import Iterator

from dpct.errors import InvalidInput, OutOfBudget
from dpct.numbers import is_count, is_number


class Stage(enum.Enum):
    """What a step of planning did."""

    #: The seed q0 resolved (``q0 = "auto"``).
    SEED = "seed"
    #: IK and path dynamics along the line, or an earlier plan's reused.
    PATH = "path"
    #: The earliest catch by reachable sets (:mod:`dpct.planning.catch`): one round.
    REACHABLE_SETS = "reachable sets"
    #: A re-catch by the averaged hand's jerk-limited profile (:mod:`jerk_catch`).
    AVERAGED = "averaged hand"
    #: An earlier plan's edge table reused (same grid and static limits).
    REUSE = "reuse"
    #: The DP on the jerk-free limits, its jerk and torque rate held by the smoothing.
    SMOOTHING = "smoothing"
    #: The DP with the jerk limit between its segments (25) as well.
    SEGMENT_JERK = "segment jerk"
    #: A motion solved, smoothed and checked on its samples.
    ROUND = "round"
    #: The DP on one grid by one jerk method (the ladder's default grid, or the exact
    #: recursion on it).
    GRID = "grid"
    #: The DP on finer x2 rows.
    ROWS = "rows"
    #: The DP without the jerk limit: how fast a jerk-free plan goes.
    JERK_FREE = "jerk-free"
    #: Another catch plan, planned in full: on twice the columns, or the tracking plan.
    CANDIDATE = "candidate"
    #: The tracking plan, after the catch's own search found no plan.
    FALLBACK = "fallback"
    #: A re-plan's decision (continue, stop, from rest, splice).
    REPLAN = "replan"
    #: A re-plan's DP route from the splice.
    ROUTE = "route"
    #: Braking to rest on the line (:func:`dpct.stop`).
    STOP = "stop"


#: The stages that search for a motion: each counts against a budget's solves.
SEARCHES = frozenset(
    {Stage.REACHABLE_SETS, Stage.AVERAGED, Stage.GRID, Stage.ROWS, Stage.JERK_FREE, Stage.ROUTE}
)


class Outcome(enum.Enum):
    """How a step ended."""

    #: It found what it looked for: a path, a motion that holds on the samples, a plan.
    FOUND = "found"
    #: Paths exist, but the fastest (``needed`` seconds) is longer than the window.
    TOO_SLOW = "too slow"
    #: No path reaches the end.
    NO_PATH = "no path"
    #: Its motion passed a limit on the samples: the next round tightens or widens.
    OVER = "over a limit"
    #: A candidate plan that came earlier, and is now the plan.
    KEPT = "kept"
    #: A candidate plan that failed or came no earlier.
    DROPPED = "dropped"
    #: An error ended it (``detail`` says which).
    FAILED = "failed"
    #: A step that searches nothing: a path built, a decision taken.
    DONE = "done"


#: The outcomes whose steps' notes are the plan's: the branch it came from.
_KEPT = frozenset({Outcome.FOUND, Outcome.KEPT, Outcome.DONE})


@dataclasses.dataclass(frozen=True)
class Attempt:
    """One step of planning, and the steps it ran.

    Attributes:
        stage: what the step did.
        outcome: how it ended.
        seconds: its wall time, its steps' included [s].
        grid: ``(n1, n2)`` of the grid it ran on, or None.
        method: the jerk recursion (``"pointer"``, ``"exact"``), or None.
        weight: the Lagrange weight λ on time of its path [1/s], or None.
        needed: for ``TOO_SLOW``, the fastest path's duration [s]; else None.
        notes: the sentences it adds to the plan's notes.
        detail: for ``FAILED`` and ``DROPPED``, why; else None.
        steps: the steps it ran, in order.
    """

    stage: Stage
    outcome: Outcome
    seconds: float = 0.0
    grid: tuple[int, int] | None = None
    method: str | None = None
    weight: float | None = None
    needed: float | None = None
    notes: tuple[str, ...] = ()
    detail: str | None = None
    steps: tuple[Attempt, ...] = ()

    def walk(self) -> Iterator[Attempt]:
        """This attempt and every step under it, depth first."""
        yield self
        for step in self.steps:
            yield from step.walk()

    def rendered(self) -> tuple[str, ...]:
        """Its notes, then its steps' where it found, kept or did what it set out to.

        A failed round's or a dropped candidate's own steps describe a motion that is not
        the plan's, so only its own notes (what was done next) are shown.
        """
        if self.outcome not in _KEPT:
            return self.notes
        return self.notes + tuple(note for step in self.steps for note in step.rendered())

    def to_dict(self) -> dict:
        """The attempt as JSON-ready values (enums by their text, NaN and ∞ as None)."""
        return {
            "stage": self.stage.value,
            "outcome": self.outcome.value,
            "seconds": self.seconds,
            "grid": list(self.grid) if self.grid is not None else None,
            "method": self.method,
            "weight": _finite(self.weight),
            "needed": _finite(self.needed),
            "notes": list(self.notes),
            "detail": self.detail,
            "steps": [step.to_dict() for step in self.steps],
        }


def render(attempts: tuple[Attempt, ...]) -> tuple[str, ...]:
    """The notes a plan renders from its attempts (:meth:`Attempt.rendered`, in order).

    A sentence said twice (by a kept candidate's own joint path, say) is shown once.
    """
    return tuple(dict.fromkeys(note for attempt in attempts for note in attempt.rendered()))


def find(attempts: tuple[Attempt, ...], stage: Stage) -> list[Attempt]:
    """Every attempt of a stage, at any depth, in order."""
    return [a for attempt in attempts for a in attempt.walk() if a.stage is stage]


def _finite(value: float | None) -> float | None:
    return value if value is not None and math.isfinite(value) else None


@dataclasses.dataclass(frozen=True)
class Budget:
    """A bound on the work of one :func:`dpct.plan`, :func:`dpct.replan` or :func:`dpct.stop`.

    Checked before each step starts, so a step under way runs to its end: a deadline is
    passed by at most one step (a DP solve, or a round of samples).

    Attributes:
        solves: the most searches (DP solves on a grid, reachable-set rounds, averaged-hand
            profiles), or None for no bound.
        seconds: the most wall time from the call [s], or None for no bound.
    """

    solves: int | None = None
    seconds: float | None = None

    def __post_init__(self) -> None:
        if self.solves is not None and not (is_count(self.solves) and self.solves >= 1):
            raise InvalidInput(f"solves is {self.solves!r}", "Budget", "give a count >= 1, or None")
        seconds = self.seconds
        if seconds is not None and not (is_number(seconds) and 0 < seconds < math.inf):
            raise InvalidInput(f"seconds is {seconds!r}", "Budget", "give seconds > 0, or None")

    def __str__(self) -> str:
        bounds = [f"{self.solves} searches"] if self.solves is not None else []
        bounds += [f"{self.seconds:.3g} s"] if self.seconds is not None else []
        return " or ".join(bounds) or "no bound"


class Step:
    """An attempt being made: :meth:`Log.step` records it, and :meth:`end` says how it ended.

    A step may be ended again after it has run, by the caller that compares it with
    others (a catch candidate that a later one beat).
    """

    def __init__(self, stage: Stage, fields: dict) -> None:
        self.stage = stage
        self.outcome: Outcome | None = None
        self.fields = fields
        self.seconds = 0.0
        self.steps: list[Step | Attempt] = []

    def end(self, outcome: Outcome, **fields) -> None:
        """Set how the step ended, and any of :class:`Attempt`'s fields it has learnt.

        Notes are added to those it has (:meth:`Log.note`), not put in their place.
        """
        self.outcome = outcome
        self.fields.update(fields, notes=self.notes + tuple(fields.get("notes", ())))

    @property
    def notes(self) -> tuple[str, ...]:
        """Its notes so far."""
        return tuple(self.fields.get("notes", ()))

    def attempt(self) -> Attempt:
        """The step as it stands, frozen (``DONE`` where nothing ended it)."""
        return Attempt(
            self.stage,
            self.outcome or Outcome.DONE,
            self.seconds,
            steps=_frozen(self.steps),
            **self.fields,
        )


def _frozen(steps: list[Step | Attempt]) -> tuple[Attempt, ...]:
    return tuple(s if isinstance(s, Attempt) else s.attempt() for s in steps)


class Log:
    """The attempts of one call as they are made, under its budget.

    Args:
        budget: the bound on the call's work, or None.
        where: where an exhausted budget is reported (e.g. the scenario's source).
    """

    def __init__(self, budget: Budget | None = None, where: str = "plan") -> None:
        self.budget = budget
        self.where = where
        self.started = time.perf_counter()
        self.searches = 0
        self._open: list[list[Step | Attempt]] = [[]]
        self._steps: list[Step] = []  # the steps under way, innermost last

    @property
    def attempts(self) -> tuple[Attempt, ...]:
        """The attempts so far at the top level."""
        return _frozen(self._open[0])

    def current(self) -> tuple[Attempt, ...]:
        """The attempts so far of the innermost step under way (the top level outside one)."""
        return _frozen(self._open[-1])

    def add(self, *attempts: Attempt) -> None:
        """Record attempts made elsewhere (an earlier plan's) or a fact, where we are."""
        self._open[-1].extend(attempts)

    def note(self, *notes: str) -> None:
        """Add notes to the innermost step under way (what its plan is, once found)."""
        step = self._steps[-1]
        step.fields["notes"] = step.notes + notes

    @contextlib.contextmanager
    def step(self, stage: Stage, **fields) -> Iterator[Step]:
        """Make one attempt: the steps run inside are its own.

        It ends as the body sets (:meth:`Step.end`), ``DONE`` if it sets nothing; a body
        that raises before it sets one ends it ``FAILED``, the error its detail, and the
        error goes on. A search first checks the budget.

        Raises:
            OutOfBudget: the budget is spent (checked before a search starts).
        """
        if stage in SEARCHES:
            self._spend()
        step = Step(stage, fields)
        began = time.perf_counter()
        self._open[-1].append(step)
        self._open.append(step.steps)
        self._steps.append(step)
        try:
            yield step
        except BaseException as e:
            if step.outcome is None:
                step.end(Outcome.FAILED, detail=str(e) or type(e).__name__)
            raise
        finally:
            self._open.pop()
            self._steps.pop()
            step.seconds = time.perf_counter() - began

    def _spend(self) -> None:
        budget = self.budget
        if budget is not None and (
            (budget.solves is not None and self.searches >= budget.solves)
            or (budget.seconds is not None and time.perf_counter() - self.started >= budget.seconds)
        ):
            raise OutOfBudget(str(budget), self.searches, self.attempts, self.where)
        self.searches += 1
