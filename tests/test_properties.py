"""Property-based tests of the planner and the scenario loader (issue 7, deliverable 4).

The properties:

- ``plan`` on random planar2 and UR5 scenarios (random lines, belt speeds, part offsets,
  limits, grids, objectives and IK seeds, some out of reach on purpose) either returns a plan
  that passes ``verify``, with finite arrays, a settling time in [0, tf], a finite cost and the
  very limits it was given, or raises a *subclass* of ``DpctError``. Anything else fails: another
  exception, a bare ``DpctError`` (the planner's own "this is a bug in dpct"), a NaN in an
  error's data, a plan slower than ``SOFT_LIMIT`` s, or a hang (``HARD_LIMIT`` s, SIGALRM).
- ``Scenario.from_toml`` on mutated copies of the shipped examples either loads or raises
  ``InvalidScenario`` (see :func:`test_mutated_toml_loads_or_raises_invalid_scenario`).

Every example records its outcome with ``hypothesis.event``; the counts are printed at the end
of the module, and ``--hypothesis-show-statistics`` shows them per test.

Profiles, chosen with the environment variable ``HYPOTHESIS_PROFILE``:

- ``ci`` (the default): few examples, derandomized, so that CI runs the same cases every time
  and a red CI is never a fluke of the seed (the whole file takes well under a minute). The
  cases a seed draws change with hypothesis's version, which the test extra therefore pins;
  the outcome shares asserted sit well below the shares of a thorough run, so that another
  version's draws pass too.
- ``thorough``: many random examples, a new seed every run, to explore::

      HYPOTHESIS_PROFILE=thorough pytest tests/test_properties.py --hypothesis-show-statistics

Neither profile writes an example database; a failure prints its ``@reproduce_failure`` blob.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import signal
import time
import tomllib
from collections import Counter

import numpy as np
import pytest
from hypothesis import HealthCheck, event, example, given, note, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import dpct
from dpct.errors import (
    Blocking,
    DpctError,
    FrameNotFound,
    IKFailed,
    Infeasible,
    InvalidScenario,
    RobotLoadError,
    TaskMismatch,
    UnsupportedRobot,
    WindowTooShort,
)
from dpct.planning.attempts import Outcome

from conftest import EXAMPLES, PAPER_END, PAPER_Q0, PAPER_START, PLANAR2, two_link_ik

_COMMON = {
    "deadline": None,
    "database": None,
    "print_blob": True,
    "suppress_health_check": [
        # The conftest's autouse fixture wraps dpct.plan with a verify; it is stateless.
        HealthCheck.function_scoped_fixture,
        HealthCheck.too_slow,
        HealthCheck.filter_too_much,
    ],
}
settings.register_profile("ci", max_examples=25, derandomize=True, **_COMMON)
settings.register_profile("thorough", max_examples=500, **_COMMON)
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci")
SETTINGS = settings.get_profile(PROFILE)
#: A UR5 plan costs about three planar2 ones: it gets 3/5 of the examples (15 in ci) ...
UR5_EXAMPLES = SETTINGS.max_examples * 3 // 5
#: ... and the TOML loader, cheap, four times as many (100 in ci).
TOML_EXAMPLES = SETTINGS.max_examples * 4

#: A plan must finish within this many seconds [s] ...
SOFT_LIMIT = 30.0
#: ... and is interrupted as a hang after this many [s].
HARD_LIMIT = 120.0
#: Relative round-off allowed on a limit (as in verify).
ROUND_OFF = 1e-9

#: Outcomes of every example run in this module, including shrinking: (test, outcome) -> count.
OUTCOMES: Counter = Counter()


@pytest.fixture(scope="module", autouse=True)
def outcome_report(request):
    """Print the outcome counts of this module's examples at its end."""
    yield
    plugins = request.config.pluginmanager
    reporter, capture = plugins.get_plugin("terminalreporter"), plugins.get_plugin("capturemanager")
    if reporter is None or not OUTCOMES:
        return
    lines = ["", f"property outcomes (profile {PROFILE!r}, shrinking included):"]
    for test in sorted({test for test, _ in OUTCOMES}):
        counts = {o: c for (t, o), c in OUTCOMES.items() if t == test}
        lines.append(f"  {test}: {sum(counts.values())} examples")
        for outcome, count in sorted(counts.items(), key=lambda item: -item[1]):
            lines.append(f"    {count:5d}  {outcome}")
    disabled = capture.global_and_fixture_disabled() if capture else contextlib.nullcontext()
    with disabled:
        for line in lines:
            reporter.write_line(line)


def record(test: str, outcome: str) -> None:
    OUTCOMES[(test, outcome)] += 1
    event(f"outcome: {outcome}")


def run_counted(test: str, examples, *args) -> Counter:
    """Run a property's examples; the outcomes they recorded, by outcome."""
    before = Counter({o: c for (t, o), c in OUTCOMES.items() if t == test})
    examples(*args)
    after = Counter({o: c for (t, o), c in OUTCOMES.items() if t == test})
    return after - before


def assert_share(counts: Counter, outcome: str, share: float) -> None:
    """At least ``share`` of the examples had an outcome starting with ``outcome``: a property
    whose strategy drifted into one outcome only would otherwise pass without testing."""
    total = sum(counts.values())
    hits = sum(c for o, c in counts.items() if o.startswith(outcome))
    assert total and hits >= share * total, f"{hits} of {total} examples were {outcome!r}: {counts}"


class Hang(Exception):
    """A plan ran past HARD_LIMIT."""


@contextlib.contextmanager
def hard_time_limit(seconds: float):
    """Raise :class:`Hang` in the main thread after ``seconds`` (POSIX; no-op elsewhere)."""
    if not hasattr(signal, "setitimer"):
        yield
        return

    def alarm(signum, frame):
        raise Hang(f"the planner ran past {seconds} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


# -------------------------------------------------------------------- the planner property


def check_error(error: DpctError) -> None:
    """A planner error is a DpctError subclass whose data hold no NaN."""
    assert type(error) is not DpctError, f"bare DpctError (the planner's bug report): {error}"
    echoed = isinstance(error, InvalidScenario) and "must be finite" in error.what  # the input
    assert echoed or not re.search(r"\bnan\b", str(error), re.IGNORECASE), f"NaN in: {error}"
    if isinstance(error, Infeasible):
        assert all(isinstance(b, Blocking) and b.kind for b in error.blocking), error.blocking
    if isinstance(error, WindowTooShort):
        assert math.isfinite(error.window) and math.isfinite(error.needed), error
        assert error.needed > error.window, error
    if isinstance(error, IKFailed):
        assert 0.0 <= error.r <= 1.0, error
        assert all(math.isfinite(v) for v in error.point), error


def check_plan(plan: dpct.Plan, scenario: dpct.Scenario, limits: dpct.Limits) -> None:
    """A plan passes verify, holds the limits it was given, and is finite throughout."""
    report = dpct.verify(plan)
    assert report.ok, f"plan fails verify:\n{report}"
    # The planner checks against the scenario's limits: they must be the ones given.
    assert plan.scenario is scenario
    for kind in ("torque", "velocity", "acceleration", "jerk", "position"):
        for got, given_ in zip(
            plan.scenario.robot.limits.bounds(kind), limits.bounds(kind), strict=True
        ):
            assert np.array_equal(got, given_), f"{kind} limits changed: {got} vs {given_}"
    traj = plan.trajectory
    arrays = {
        name: getattr(traj, name)
        for name in ("t", "r", "rd", "rdd", "q", "qd", "qdd", "tau", "hand", "hand_velocity")
    }
    if scenario.objective == "tracking":
        assert traj.part is not None
        arrays["part"] = traj.part
    arrays["node_times"] = plan.node_times
    for name, values in arrays.items():
        assert np.all(np.isfinite(values)), f"trajectory.{name} is not finite"
    assert math.isfinite(plan.tf) and plan.tf > 0, plan.tf
    assert math.isfinite(plan.cost) and plan.cost >= 0, plan.cost
    if plan.settling_time is not None:
        assert 0.0 <= plan.settling_time <= plan.tf, (plan.settling_time, plan.tf)
    # The timeline: from t0 to tf, the hand from r = 0 at rest to r = 1.
    assert traj.t[0] == 0.0 and np.all(np.diff(traj.t) > 0)
    assert traj.t[-1] == pytest.approx(plan.tf, rel=1e-12, abs=1e-12)
    assert np.all((traj.r >= 0.0) & (traj.r <= 1.0))
    assert traj.r[-1] == pytest.approx(1.0, abs=1e-9)
    assert np.all(np.diff(plan.node_times) > 0) and plan.dwell >= 0
    assert np.all((plan.rows >= 0) & (plan.rows < len(plan.grid.x2)))
    if scenario.objective == "tracking":
        assert plan.tf == pytest.approx(scenario.window, rel=1e-9)
    # The dense torque, velocity and position limits, against the values given, not verify's.
    for kind, values in (("torque", traj.tau), ("velocity", traj.qd), ("position", traj.q)):
        lo, hi = limits.bounds(kind)
        slack = ROUND_OFF * np.where(np.isfinite(hi), np.abs(hi), 0.0)
        assert np.all(values <= hi + slack) and np.all(values >= lo - slack), f"{kind} exceeded"


def plan_outcome(test: str, build) -> None:
    """Build a scenario and plan it; record and check the outcome."""
    try:
        scenario = build()
    except InvalidScenario as error:
        record(test, f"InvalidScenario at construction ({error.key})")
        return
    limits = scenario.robot.limits
    started = time.perf_counter()
    try:
        with hard_time_limit(HARD_LIMIT):
            plan = dpct.plan(scenario)
    except DpctError as error:
        check_error(error)
        record(test, type(error).__name__)
        return
    elapsed = time.perf_counter() - started
    assert elapsed < SOFT_LIMIT, f"the plan took {elapsed:.1f} s"
    check_plan(plan, scenario, limits)
    record(test, "plan" + (" (with notes)" if plan.notes else ""))


# -------------------------------------------------------------------- planar2 scenarios

#: A limit that is disabled or in [0.05, 5].
optional_limit = st.one_of(st.just(math.inf), st.floats(0.05, 5.0))


def per_joint(strategy, n: int):
    """A scalar (symmetric, same on every joint) or one value per joint."""
    return st.one_of(strategy, st.lists(strategy, min_size=n, max_size=n).map(np.array))


@st.composite
def planar2_specs(draw) -> dict:
    """A random planar2 scenario as plain data (so a failure prints readably).

    Half the lines lie near the paper's (most of them plannable), half anywhere in the
    annulus 0.3 m < |p| < 1.95 m, in any direction (many leave the 2 m reach on purpose).
    """
    near_paper = draw(st.booleans())
    if near_paper:  # near the paper's line y = 1.732, x from -0.8 to -0.5 (|p| = 1.9 m)
        start = PAPER_START + np.array(
            [draw(st.floats(-0.4, 0.4)), draw(st.floats(-0.6, 0.0)), 0.0]
        )
        heading = draw(st.floats(-0.3, 0.3)) + draw(st.sampled_from([0.0, math.pi]))
        length = draw(st.floats(0.1, 0.5))
    else:
        radius = draw(st.floats(0.3, 1.95))
        angle = draw(st.floats(-math.pi, math.pi))
        start = radius * np.array([math.cos(angle), math.sin(angle), 0.0])
        heading = draw(st.floats(-math.pi, math.pi))
        length = draw(st.floats(0.02, 0.8))
    direction = np.array([math.cos(heading), math.sin(heading), 0.0])
    seed = draw(st.sampled_from(["elbow up", "elbow up", "elbow down", "random", "none"]))
    if seed == "random":
        q0 = draw(st.lists(st.floats(-math.pi, math.pi), min_size=2, max_size=2))
    elif seed == "none":
        q0 = None
    else:
        elbow = 1.0 if seed == "elbow up" else -1.0
        with np.errstate(invalid="ignore"):  # NaN beyond the reach: Scenario must reject it
            q0 = two_link_ik(start, elbow)
        q0 = q0 + draw(st.lists(st.floats(-0.2, 0.2), min_size=2, max_size=2).map(np.array))
    spec = {
        "hand_start": start,
        "hand_end": start + length * direction,
        "belt_speed": draw(st.floats(0.01, 2.0)),
        "part_offset": draw(st.floats(-0.5, 0.3)),  # [m] along the line; > 0 is ahead
        "q0": q0,
        "objective": draw(st.sampled_from(["tracking", "tracking", "catch", "time"])),
        "no_conveyor": draw(st.booleans()),  # only used for objective "time"
        "torque": draw(per_joint(st.floats(0.01, 5.0), 2)),
        "velocity": draw(per_joint(optional_limit, 2)),
        "acceleration": draw(per_joint(optional_limit, 2)),
        "jerk": draw(per_joint(optional_limit, 2)),
        "n1": draw(st.integers(8, 40)),
        "n2": draw(st.integers(10, 80)),
        "x2_max": draw(st.one_of(st.none(), st.none(), st.floats(0.01, 20.0))),
        "jerk_method": draw(st.sampled_from(["auto", "auto", "pointer", "exact"])),
        "timing": draw(st.sampled_from(["node", "node", "state"])),
        "rate": draw(st.sampled_from([100.0, 150.0, 200.0])),
    }
    if near_paper:  # a slower belt and looser limits: mostly plannable
        spec["belt_speed"] = draw(st.floats(0.05, 0.5))
        spec["part_offset"] = draw(st.floats(-0.3, 0.1))
        spec["torque"] = draw(per_joint(st.floats(0.2, 5.0), 2))
        for kind in ("velocity", "acceleration", "jerk"):
            spec[kind] = draw(per_joint(st.one_of(st.just(math.inf), st.floats(0.2, 5.0)), 2))
    return spec


def build_scenario(robot: dpct.Robot, spec: dict) -> dpct.Scenario:
    """The scenario of a spec: the belt runs along the line, the part on it."""
    start = np.asarray(spec["hand_start"], float)
    end = np.asarray(spec["hand_end"], float)
    direction = (end - start) / np.linalg.norm(end - start)
    conveyor = {
        "belt_velocity": spec["belt_speed"] * direction,
        "part_start": start + spec["part_offset"] * direction,
    }
    if spec["objective"] == "time" and spec.get("no_conveyor"):
        conveyor = {}
    robot = robot.with_limits(
        **{k: spec[k] for k in ("torque", "velocity", "acceleration", "jerk") if k in spec}
    )
    return dpct.Scenario(
        robot,
        start,
        end,
        q0=spec["q0"],
        orientation=spec.get("orientation"),
        objective=spec["objective"],
        n1=spec["n1"],
        n2=spec["n2"],
        x2_max=spec["x2_max"],
        jerk_method=spec["jerk_method"],
        timing=spec["timing"],
        rate=spec["rate"],
        source="<hypothesis>",
        **conveyor,
    )


PAPER_CASE2 = {
    "hand_start": PAPER_START,
    "hand_end": PAPER_END,
    "belt_speed": 0.2,
    "part_offset": -0.1,
    "q0": PAPER_Q0,
    "objective": "tracking",
    "no_conveyor": False,
    "torque": np.array([0.5, 0.2]),
    "velocity": np.array([0.2, 0.21]),
    "acceleration": np.array([0.29, 0.32]),
    "jerk": np.array([0.96, 0.96]),
    "n1": 20,
    "n2": 40,
    "x2_max": None,
    "jerk_method": "auto",
    "timing": "node",
    "rate": 100.0,
}


#: Found by the thorough profile: the hand rides 10 % faster than a 0.01 m/s belt, so its velocity
#: error is the 1 mm/s tolerance itself, and the re-check by forward kinematics put it 9e-15
#: above: verify now allows round-off on the settling tolerances, as on the limits.
AT_THE_SETTLING_TOLERANCE = PAPER_CASE2 | {
    "hand_start": np.array([0.375, 0.0, 0.0]),
    "hand_end": np.array([0.39484395334458655, 0.00249349466770455, 0.0]),
    "belt_speed": 0.01,
    "part_offset": 0.0,
    "q0": np.array([-1.3821799406194926, 2.764359881238985]),
    "torque": 0.01,
    "velocity": np.inf,
    "acceleration": np.inf,
    "jerk": np.inf,
    "n1": 8,
    "n2": 10,
}


@SETTINGS
@given(spec=planar2_specs())
@example(spec=PAPER_CASE2)
@example(spec=AT_THE_SETTLING_TOLERANCE)
@example(spec=PAPER_CASE2 | {"objective": "time", "no_conveyor": True})
def planar2_examples(planar2, spec):
    plan_outcome("planar2", lambda: build_scenario(planar2, spec))


def test_planar2_plans_verify_or_raise_dpct_error(planar2):
    counts = run_counted("planar2", planar2_examples, planar2)
    # plans that verify, not only errors: about a quarter of random examples plan (27 of
    # 103 in a thorough run), so a tenth leaves room for the draws of another hypothesis
    assert_share(counts, "plan", 0.1)
    assert counts.total() > sum(c for o, c in counts.items() if o.startswith("plan"))


#: Paper case 1's limits (torque only) on case 2's setup: both objectives plan.
PAPER_CASE1_LIMITS = PAPER_CASE2 | {"velocity": np.inf, "acceleration": np.inf, "jerk": np.inf}


@settings(SETTINGS, max_examples=max(4, SETTINGS.max_examples // 3))
@given(spec=planar2_specs())
@example(spec=PAPER_CASE2)
@example(spec=PAPER_CASE1_LIMITS)
@example(spec=AT_THE_SETTLING_TOLERANCE)
def catch_examples(planar2, spec):
    try:
        tracking = dpct.plan(build_scenario(planar2, spec | {"objective": "tracking"}))
    except DpctError as error:
        check_error(error)
        record("catch vs tracking", f"no tracking plan: {type(error).__name__}")
        return
    catch = dpct.plan(tracking.scenario.replace(objective="catch"))
    assert catch.settling_time <= tracking.settling_time + 1.0 / spec["rate"]
    won = (
        "the tracking plan's catch"
        if any(a.method == "tracking plan" and a.outcome is Outcome.KEPT for a in catch.attempts)
        else "the longest ride"
    )
    record("catch vs tracking", f"both planned, {won}")


def test_planar2_catch_never_settles_later_than_tracking(planar2):
    """Where a tracking plan exists, the catch of the same scenario exists too and
    settles no later, to one output sample (the settling time's resolution)."""
    assert_share(run_counted("catch vs tracking", catch_examples, planar2), "both planned", 0.15)


# -------------------------------------------------------------------- UR5 scenarios

UR5_EXAMPLE = tomllib.loads((EXAMPLES / "ur5_tool_down.toml").read_text())
UR5_Q0 = np.array(UR5_EXAMPLE["robot"]["q0"])
UR5_DOWN = Rotation.from_quat(UR5_EXAMPLE["hand"]["orientation"])  # scipy: [x, y, z, w]
UR5_TORQUE = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])


@st.composite
def ur5_specs(draw) -> dict:
    """A random tool-down UR5 scenario near the shipped example's."""
    start = np.array(
        [draw(st.floats(0.3, 0.65)), draw(st.floats(-0.35, 0.15)), draw(st.floats(0.15, 0.5))]
    )
    heading = math.pi / 2 + draw(st.one_of(st.just(0.0), st.floats(-math.pi, math.pi)))
    climb = draw(st.one_of(st.just(0.0), st.floats(-0.3, 0.3)))  # z slope of the line
    direction = np.array([math.cos(heading), math.sin(heading), climb])
    direction /= np.linalg.norm(direction)
    length = draw(st.floats(0.05, 0.5))
    yaw = draw(st.one_of(st.just(0.0), st.floats(-math.pi / 4, math.pi / 4)))
    orientation = (Rotation.from_euler("z", yaw) * UR5_DOWN).as_quat()
    seed = draw(st.sampled_from(["example", "perturbed", "none"]))
    if seed == "perturbed":
        q0 = UR5_Q0 + np.array(draw(st.lists(st.floats(-0.3, 0.3), min_size=6, max_size=6)))
    else:
        q0 = UR5_Q0 if seed == "example" else None
    spec = {
        "hand_start": start,
        "hand_end": start + length * direction,
        "belt_speed": draw(st.floats(0.01, 1.0)),
        "part_offset": draw(st.floats(-0.3, 0.2)),
        "q0": q0,
        "orientation": draw(st.sampled_from([orientation, orientation, None])),
        "objective": draw(st.sampled_from(["tracking", "tracking", "time"])),
        "no_conveyor": draw(st.booleans()),
        "acceleration": draw(per_joint(st.one_of(st.just(math.inf), st.floats(0.05, 5.0)), 6)),
        # A jerk limit makes the planner refine its rows (seconds on a UR5): half have none.
        "jerk": draw(
            st.one_of(
                st.just(math.inf), per_joint(st.one_of(st.just(math.inf), st.floats(0.5, 50.0)), 6)
            )
        ),
        "n1": draw(st.integers(8, 30)),
        "n2": draw(st.integers(10, 60)),
        "x2_max": draw(st.one_of(st.none(), st.none(), st.floats(0.01, 20.0))),
        "jerk_method": draw(st.sampled_from(["auto", "auto", "pointer", "exact"])),
        "timing": draw(st.sampled_from(["node", "node", "state"])),
        "rate": 100.0,
    }
    # Torque and velocity: the URDF's (omitted), scaled down, or for velocity disabled.
    if draw(st.booleans()):
        spec["torque"] = UR5_TORQUE * draw(st.floats(0.02, 1.0))
    velocity = draw(st.one_of(st.none(), per_joint(optional_limit, 6)))
    if velocity is not None:
        spec["velocity"] = velocity
    return spec


UR5_CASE = {
    "hand_start": np.array(UR5_EXAMPLE["hand"]["start"]),
    "hand_end": np.array(UR5_EXAMPLE["hand"]["end"]),
    "belt_speed": 0.2,
    "part_offset": -0.15,
    "q0": UR5_Q0,
    "orientation": np.array(UR5_EXAMPLE["hand"]["orientation"]),
    "objective": "tracking",
    "no_conveyor": False,
    "acceleration": np.array(UR5_EXAMPLE["limits"]["acceleration"]),
    "jerk": math.inf,
    "n1": 20,
    "n2": 40,
    "x2_max": None,
    "jerk_method": "auto",
    "timing": "node",
    "rate": 100.0,
}


@settings(SETTINGS, max_examples=UR5_EXAMPLES)
@given(spec=ur5_specs())
@example(spec=UR5_CASE)
def ur5_examples(ur5, spec):
    plan_outcome("ur5", lambda: build_scenario(ur5, spec))


def test_ur5_plans_verify_or_raise_dpct_error(ur5):
    # a third of random examples plan (21 of 61 in a thorough run)
    assert_share(run_counted("ur5", ur5_examples, ur5), "plan", 0.1)


# -------------------------------------------------------------------- malformed TOML

TOML_NAMES = ("paper_case1.toml", "paper_case2.toml", "ur5_tool_down.toml")
TOML_TEXTS = {name: (EXAMPLES / name).read_text() for name in TOML_NAMES}
#: Values of [robot] that select and load the arm: changing them may fail the robot's load.
ROBOT_KEYS = ("urdf", "example", "tip", "task", "package_dirs")
#: The robot-loading errors, allowed only when a ROBOT_KEYS value was changed.
ROBOT_ERRORS = (RobotLoadError, FrameNotFound, TaskMismatch, UnsupportedRobot)
#: The scenario's sections, and "<file>" for a file that is not TOML.
SECTIONS = ("<file>", "robot", "conveyor", "hand", "limits", "grid", "objective", "output")
_ASSIGNMENT = re.compile(r"^(\s*[A-Za-z0-9_\-]+\s*=\s*)(.*)$")

_ints = st.one_of(
    st.integers(-5, 5),
    st.integers(),
).map(str) | st.integers(308, 320).map(lambda digits: "1" + "0" * digits)  # beyond a float
_floats = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.sampled_from(["nan", "+nan", "-nan", "inf", "+inf", "-inf", "-0.0", "1e400", "5e-324"]),
)
_strings = st.one_of(
    st.sampled_from(['"hand"', '"xy"', '"pose"', '"ur5"', '""', "'x'", '"time"', '"exact"']),
    st.text(max_size=8).map(lambda s: '"' + s.replace("\\", "/").replace('"', "'") + '"'),
)
_scalars = st.one_of(
    _ints,
    _floats,
    _strings,
    st.sampled_from(["true", "false", "1979-05-27", "07:32:00", "1979-05-27T07:32:00Z"]),
)
_keys = st.one_of(
    st.sampled_from(["urdf", "tip", "task", "q0", "velocity", "start", "torque", "min", "n1"]),
    st.from_regex(r"[a-z_]{1,8}", fullmatch=True),
)
toml_values = st.recursive(
    _scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=7).map(lambda v: "[" + ", ".join(v) + "]"),
        st.lists(st.tuples(_keys, inner), max_size=3, unique_by=lambda kv: kv[0]).map(
            lambda kv: "{" + ", ".join(f"{k} = {v}" for k, v in kv) + "}"
        ),
    ),
    max_leaves=8,
)


@st.composite
def mutations(draw, text: str):
    """One mutation of a TOML text: (new text or bytes, description)."""
    lines = text.split("\n")
    kind = draw(
        st.sampled_from(
            [
                "delete",
                "duplicate",
                "replace char",
                "truncate",
                "bytes",
                "value",
                "value",
                "value",
                "unknown key",
                "unknown section",
                "delete line",
                "duplicate line",
                "swap lines",
            ]
        )
    )
    size = len(text)
    at = draw(st.integers(0, max(size - 1, 0)))
    if kind == "delete":
        span = draw(st.integers(1, 20))
        return text[:at] + text[at + span :], f"delete {span} at {at}"
    if kind == "duplicate":
        span = draw(st.integers(1, 40))
        return text[:at] + text[at : at + span] + text[at:], f"duplicate {span} at {at}"
    if kind == "replace char":
        char = draw(
            st.one_of(st.sampled_from(list("[]{}=\"',.#\n-+e0123456789 \\")), st.characters())
        )
        return text[:at] + char + text[at + 1 :], f"replace char at {at} by {char!r}"
    if kind == "truncate":
        return text[:at], f"truncate at {at}"
    if kind == "bytes":
        junk = draw(st.binary(min_size=1, max_size=16))
        data = text.encode()
        return data[:at] + junk + data[at:], f"insert bytes {junk!r} at {at}"
    assigned = [i for i, line in enumerate(lines) if _ASSIGNMENT.match(line)]
    if kind == "value" and assigned:
        i = draw(st.sampled_from(assigned))
        value = draw(toml_values)
        lines[i] = _ASSIGNMENT.match(lines[i]).group(1) + value
        return "\n".join(lines), f"line {i}: value -> {value}"
    i = draw(st.integers(0, len(lines)))
    if kind in ("unknown key", "value"):
        line = f"{draw(_keys)} = {draw(toml_values)}"
        lines.insert(i, line)
        return "\n".join(lines), f"insert {line!r} at line {i}"
    if kind == "unknown section":
        name = draw(st.one_of(st.sampled_from(["robot", "limits", "grid"]), _keys))
        block = f"[{name}]\n{draw(_keys)} = {draw(toml_values)}"
        lines.insert(i, block)
        return "\n".join(lines), f"insert {block!r} at line {i}"
    i = min(i, len(lines) - 1)
    if kind == "delete line":
        del lines[i]
        return "\n".join(lines), f"delete line {i}"
    if kind == "duplicate line":
        lines.insert(i, lines[i])
        return "\n".join(lines), f"duplicate line {i}"
    j = draw(st.integers(0, len(lines) - 1))
    lines[i], lines[j] = lines[j], lines[i]
    return "\n".join(lines), f"swap lines {i} and {j}"


@st.composite
def mutated_tomls(draw) -> tuple[str, bytes, list[str]]:
    """A shipped example's name, its text after 1-3 mutations, and what they were."""
    name = draw(st.sampled_from(TOML_NAMES))
    text: str | bytes = TOML_TEXTS[name]
    done = []
    for _ in range(draw(st.integers(1, 3))):
        if isinstance(text, bytes):  # after random bytes, mutate no more
            break
        text, what = draw(mutations(text))
        done.append(what)
    return name, text if isinstance(text, bytes) else text.encode(), done


@pytest.fixture(scope="module")
def toml_dir(tmp_path_factory):
    """A directory laid out like the repository, so '../robots/planar2.urdf' resolves."""
    root = tmp_path_factory.mktemp("toml_fuzz")
    (root / "robots").mkdir()
    (root / "robots" / "planar2.urdf").write_bytes(PLANAR2.read_bytes())
    (root / "examples").mkdir()
    return root / "examples"


def _robot_values_changed(name: str, data: bytes) -> bool:
    """Whether the mutated file parses and one of its ROBOT_KEYS values differs."""
    try:
        mutated = tomllib.loads(data.decode())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError):
        return False
    original = tomllib.loads(TOML_TEXTS[name])["robot"]
    robot = mutated.get("robot")
    if not isinstance(robot, dict):
        return False
    return any(robot.get(key) != original.get(key) for key in ROBOT_KEYS)


@settings(SETTINGS, max_examples=TOML_EXAMPLES)
@given(case=mutated_tomls())
@example(case=("paper_case1.toml", b"[robot\n", ["truncate"]))
@example(case=("paper_case2.toml", TOML_TEXTS["paper_case2.toml"].encode() + b"\xff", ["bytes"]))
def toml_examples(toml_dir, case):
    name, data, done = case
    note(f"{name}: {done}")
    path = toml_dir / name
    path.write_bytes(data)
    robot_changed = _robot_values_changed(name, data)
    try:
        dpct.Scenario.from_toml(path)
    except InvalidScenario as error:
        section = error.key.split(".")[0]
        record("toml", f"InvalidScenario ({section if section in SECTIONS else 'other key'})")
        return
    except ROBOT_ERRORS as error:
        assert robot_changed, f"{type(error).__name__} though no robot value changed: {error}"
        record("toml", f"{type(error).__name__} (robot value changed)")
        return
    record("toml", "loads")


def test_mutated_toml_loads_or_raises_invalid_scenario(toml_dir):
    """Mutated example files load, or raise InvalidScenario; never anything else.

    "Malformed TOML must produce InvalidScenario only" is read as: a file whose *syntax*
    (characters, lines, truncation, random bytes) or *schema* (unknown sections and keys,
    missing keys, values of the wrong type, shape or range) is broken raises InvalidScenario,
    never another DpctError and never another exception. The one exception to "only": when
    the mutation changed a value that selects the arm ([robot] urdf, example, tip, task,
    package_dirs) into another well-typed value, loading that arm may fail as the loader
    documents: RobotLoadError (no such file or example), FrameNotFound (tip), TaskMismatch
    (task size) or UnsupportedRobot. Those are counted apart. Loading is all that is asked;
    a file that loads is not planned.
    """
    counts = run_counted("toml", toml_examples, toml_dir)
    assert_share(counts, "InvalidScenario", 0.5)
    assert_share(counts, "loads", 0.02)  # the mutations do not always break the file


# ---------------------------------------------------- regressions found by the properties


def _paper_with(tmp_path, old: str, new: str):
    text = TOML_TEXTS["paper_case1.toml"]
    assert old in text
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "planar2.urdf").write_bytes(PLANAR2.read_bytes())
    (tmp_path / "examples").mkdir()
    path = tmp_path / "examples" / "case.toml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize(
    ("old", "new"),
    [
        ("start = [-0.8,", "start = [-8" + "0" * 400 + ","),
        ("torque = [0.5,", "torque = [5" + "0" * 400 + ","),
        ("[grid]", "[output]\nrate = 1" + "0" * 400 + "\n[grid]"),
    ],
    ids=["hand.start", "limits.torque", "output.rate"],
)
def test_huge_integer_is_invalid_scenario(tmp_path, old, new):
    """tomllib reads integers of any size; float() of one past 1.8e308 overflows."""
    with pytest.raises(InvalidScenario):
        dpct.Scenario.from_toml(_paper_with(tmp_path, old, new))


def test_bad_task_string_is_invalid_scenario(tmp_path):
    with pytest.raises(InvalidScenario) as info:
        dpct.Scenario.from_toml(_paper_with(tmp_path, 'task = "xy"', 'task = "q"'))
    assert info.value.key == "robot.task"


class ExactOnRefinedGrid(Exception):
    """The exact jerk recursion ran on a grid with more rows than the scenario's."""


def test_time_optimal_exact_jerk_stays_on_its_grid(monkeypatch):
    """The exact jerk recursion costs N1 R^3: the planner must not refine its rows with it.

    A scenario that asks for the exact recursion gets it on its own grid only. Found by the
    properties: the time-optimal traverse used to double its rows with the exact recursion
    (paper case 2 as a traverse, ``jerk_method = "exact"``, 50 x 100, took 218 s).
    """
    from dpct.planning.dp import EdgeTable

    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case2.toml").replace(
        objective="time", jerk_method="exact", n1=10, n2=20, rate=50.0
    )
    solve, rows = EdgeTable.solve, []

    def spy(self, tracking, weight=0.0, jerk_method="pointer"):
        if jerk_method == "exact" and self.limits.has("jerk"):
            rows.append(len(self.grid.x2))
            if rows[-1] > rows[0]:  # stop at once: the next grids take minutes
                raise ExactOnRefinedGrid(f"exact recursion on {rows} rows")
        return solve(self, tracking, weight, jerk_method)

    monkeypatch.setattr(EdgeTable, "solve", spy)
    dpct.plan(scenario)
    assert rows and set(rows) == {rows[0]}  # it ran, and only on the scenario's own rows
