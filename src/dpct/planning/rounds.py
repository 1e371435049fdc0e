"""One loop for a motion held on its samples: propose, check, adjust, and again.

:func:`dpct.plan`'s smoothing rounds, :func:`dpct.replan`'s DP route and :func:`dpct.stop`'s
braking all find a motion, check it on the dense samples and, where a sample passes a
limit, change what they plan under and try again. :func:`held` is that loop, once; what
each changes is its :class:`Policy` (docs/design.md §16).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Protocol

from dpct.errors import DpctError
from dpct.planning import dense
from dpct.planning.attempts import Log, Outcome, Stage


@dataclasses.dataclass(frozen=True)
class Proposal:
    """A motion proposed by a round, and its check on the samples.

    Attributes:
        value: what the policy made (its motion and whatever it needs to build a plan).
        excess: :func:`dense.excess` of its samples: ``{(kind, joint): relative excess}``.
        ratio: its largest jerk or torque rate ratio to the limit (0: not checked).
        fields: :class:`dpct.Attempt` fields for its step (grid, weight).
    """

    value: Any
    excess: dict
    ratio: float
    fields: dict = dataclasses.field(default_factory=dict)


class Policy(Protocol):
    """What a loop of rounds plans, and how it changes its settings after a round."""

    def propose(self) -> Proposal:
        """The next round's motion under the current settings, checked on its samples."""
        ...

    def adjust(self, proposal: Proposal) -> tuple[str, ...]:
        """Change the settings after a round that passed a limit; the notes that say how."""
        ...

    def exhausted(self, last: Proposal) -> DpctError:
        """The error when the rounds ran out with ``last`` still over a limit."""
        ...


def held(log: Log, stage: Stage, policy: Policy, rounds: int) -> Proposal:
    """The first proposal that holds every limit on its samples, within ``rounds``.

    Each round is a ``stage`` step of ``log``: FOUND for the one that holds, OVER (its
    notes the policy's adjustment) for each before it; an error in ``propose`` ends it
    FAILED and goes on.

    Raises:
        DpctError: ``policy.exhausted(last)`` when no round held.
    """
    last = None
    for _ in range(rounds):
        with log.step(stage) as step:
            last = policy.propose()
            if dense.holds(last.excess, last.ratio):
                step.end(Outcome.FOUND, **last.fields)
                return last
            step.end(Outcome.OVER, notes=policy.adjust(last), **last.fields)
    assert last is not None, "held() needs at least one round"
    raise policy.exhausted(last)
