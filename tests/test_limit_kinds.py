"""The limit kinds: the registry matches Limits, and every kind is checked where it says.

A plan's dense samples are held against limits loose on every kind but one, tightened on
one joint below the plan's own peak there (the peaks taken here, from the samples, not from
the kinds); the dense checks and verify must name that kind and that joint, and nothing else.
"""

from __future__ import annotations

import dataclasses
import re
from types import SimpleNamespace

import numpy as np
import pytest

import dpct
from dpct.limit_kinds import KINDS, NAMES, Form, named
from dpct.limits import Limits
from dpct.planning import dense

from conftest import EXAMPLES


def test_the_kinds_are_the_limits_fields_in_order():
    fields = [field.name for field in dataclasses.fields(Limits)]
    assert fields == [f"{kind}_{side}" for kind in NAMES for side in ("min", "max")]
    assert len(set(NAMES)) == len(NAMES)
    assert len({kind.letter for kind in KINDS}) == len(KINDS)


def test_the_units_are_those_of_the_limits_docstring():
    documented = dict(
        re.findall(r"(\w+)_min, \w+_max: [^\[]*\[([^\]]+)\]", Limits.__doc__ or "", re.S)
    )
    assert documented == {kind.name: kind.unit for kind in KINDS}
    # "Prismatic joints use m instead of rad", and a force in N for a torque in N m
    for kind in KINDS:
        assert kind.unit_on(True) == kind.unit.replace("N m", "N").replace("rad", "m")
        assert kind.unit_on(False) == kind.unit


def test_a_kind_is_found_by_its_name_and_an_unknown_one_is_refused():
    assert all(named(kind.name) is kind for kind in KINDS)
    for refuse in (lambda: named("torq"), lambda: Limits.unlimited(2).replace(torq=1.0)):
        with pytest.raises(ValueError, match="unknown limit kind 'torq'") as error:
            refuse()
        assert all(repr(name) in str(error.value) for name in NAMES)


def test_a_differenced_form_is_the_slope_between_samples():
    t = np.array([0.0, 0.1, 0.3, 0.35])
    samples = SimpleNamespace(t=t, qd=np.column_stack([t**2, 3.0 * t]))
    differenced = Form("qd", differenced=True)
    expected = np.column_stack([t[1:] + t[:-1], np.full(3, 3.0)])
    np.testing.assert_allclose(differenced.of(samples), expected)
    np.testing.assert_array_equal(differenced.at(t), t[:-1])
    assert Form("qd").of(samples) is samples.qd and Form("qd").at(t) is t


def _quantities(samples) -> dict[str, list[np.ndarray]]:
    """What each kind bounds on a plan's samples, from the samples themselves."""
    dt = np.diff(samples.t)[:, None]
    return {
        "torque": [samples.tau],
        "velocity": [samples.qd],
        "acceleration": [samples.qdd],
        "jerk": [samples.qddd, np.diff(samples.qdd, axis=0) / dt],
        "torque_rate": [np.diff(samples.tau, axis=0) / dt],
        "position": [samples.q],
    }


@pytest.fixture(scope="module")
def smoothed():
    """A plan held on its samples (check = "samples"), with a jerk limit."""
    return dpct.plan(dpct.Scenario.from_toml(EXAMPLES / "paper_case2_samples.toml"))


def _one_over(plan, name: str):
    """The plan's limits loose on every kind, and below its peak of ``name`` on one joint."""
    quantities = _quantities(plan.checked)
    assert set(quantities) == set(NAMES)  # a new kind: say here what it bounds
    loose = {}
    for kind, values in quantities.items():
        if kind == "position":
            q = values[0]
            loose[kind] = (q.min(axis=0) - 1.0, q.max(axis=0) + 1.0)
        else:
            peak = np.max([np.abs(v).max(axis=0) for v in values], axis=0)
            loose[kind] = 2.0 * peak + 1.0
    values = quantities[name]
    peaks = np.max([np.abs(v).max(axis=0) for v in values], axis=0)
    joint = int(np.argmax(peaks))
    if name == "position":
        q = values[0]
        lo, hi = loose[name]
        lo[joint] = q[:, joint].min()
        hi[joint] = 0.5 * (q[:, joint].min() + q[:, joint].max())
    else:
        hi = np.array(loose[name])
        hi[joint] = 0.5 * peaks[joint]
        loose[name] = hi
    robot = plan.scenario.robot.with_limits(**loose)
    return dataclasses.replace(plan, scenario=plan.scenario.replace(robot=robot)), joint


@pytest.mark.parametrize("name", NAMES)
def test_one_kind_over_its_limit_on_one_joint_is_reported_for_it_alone(smoothed, name):
    plan, joint = _one_over(smoothed, name)
    limits = plan.scenario.robot.limits
    joint_name = plan.scenario.robot.joint_names[joint]

    failures = dpct.verify(plan).failures
    assert failures
    for check in failures:
        assert check.name.startswith(f"{name} limits "), check
        assert check.detail.startswith(f"{joint_name} at t = "), check

    over = _dense_over(plan.checked, limits)
    # the positions are fixed by the path, which the planner checks on the line
    assert over == (set() if name == "position" else {(name, joint)})


def _dense_over(samples, limits) -> set:
    """The (kind, joint) over their limits in the dense checks of a smoothed motion."""
    over = set(dense.excess(samples, limits, acceleration=True))
    return over | {key for key, ratio in dense.rate_ratios(samples, limits).items() if ratio > 1}


#: Samples that exceed one kind on one form only: (kind, attribute, its values over t).
ONE_FORM = [
    ("torque", "tau", lambda t: np.full_like(t, 2.0)),
    ("torque_rate", "tau", lambda t: 2.0 * t),  # the torque itself stays at 0.2 at most
    ("velocity", "qd", lambda t: np.full_like(t, 2.0)),
    ("acceleration", "qdd", lambda t: np.full_like(t, 2.0)),
    ("jerk", "qdd", lambda t: 2.0 * t),  # d(qdd)/dt, with q⃛ = 0
    ("jerk", "qddd", lambda t: np.full_like(t, 2.0)),
    ("position", "q", lambda t: np.full_like(t, 2.0)),
]


@pytest.mark.parametrize(("name", "attribute", "values"), ONE_FORM)
def test_the_dense_checks_see_each_form_of_each_kind(name, attribute, values):
    assert {case[0] for case in ONE_FORM} == set(NAMES)
    t = np.linspace(0.0, 0.1, 101)
    samples = SimpleNamespace(
        t=t, **{field: np.zeros((len(t), 2)) for field in ("q", "qd", "qdd", "qddd", "tau")}
    )
    getattr(samples, attribute)[:, 1] = values(t)
    limits = Limits.unlimited(2).replace(**{kind: 1.0 for kind in NAMES})
    assert _dense_over(samples, limits) == (set() if name == "position" else {(name, 1)})
    # unsmoothed (check = "nodes"), the samples hold only the torque and the velocity
    unsmoothed = set(dense.excess(samples, limits))
    assert unsmoothed == ({(name, 1)} if name in ("torque", "velocity") else set())


def test_a_nodes_plan_holds_acceleration_jerk_and_torque_rate_on_its_nodes(paper_plans):
    """With check = "nodes", (24), (25) and the torque rate's discrete form replace those
    kinds' dense checks (docs/design.md §2.4)."""
    report = dpct.verify(paper_plans["case2"])
    assert {check.name for check in report.checks if " limits " in check.name} == {
        "torque limits dense",
        "velocity limits dense",
        "position limits dense",
        "acceleration limits (24)",
        "jerk limits (25)",
        "torque_rate limits nodes, d(tau)/dt",
    }
