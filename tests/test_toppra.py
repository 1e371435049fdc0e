"""dpct's time-optimal traverse against toppra's TOPPRA (issue 4, deliverable 4).

toppra is a test extra, never a runtime dependency; the test extra installs it.

toppra gets the same joint path (a cubic spline through exact IK samples of dpct's path, s =
r: a line, or a curved ``[[hand.path]]``) and the same limits: torque (``pinocchio.rnea``, no
friction), velocity and acceleration, with its first-order interpolation discretization. Its
reference value is its duration on 2000 grid intervals; it converges like 1/N from above, so
|T(2000) - T(1000)| bounds its own discretization error.

dpct checks joint acceleration in the paper's discrete form (24), the mean of q̈ over a
segment, where toppra bounds the continuous q̈ = f' r̈ + f'' ṙ². The discrete bound is the
weaker, so on the acceleration cases dpct could in principle be slightly faster than toppra;
on these cases and grids it is not.

The time mode's grid top is the highest speed reachable from rest that can still stop at the
end, and the planner doubles the x2 rows until the traverse time changes by less than 0.5 %:
with the maximum-velocity curve as the top and 100 rows, dpct was +82.5 % (planar2, torque
only) and +22 % (UR5 with acceleration limits) slower than toppra, because the curve peaks far
above any speed the arm reaches and few rows were usable. ``benchmarks/toppra_comparison.py``
has the full table.
"""

from __future__ import annotations

import functools
import logging

import numpy as np
import pinocchio as pin
import pytest
import toppra
import toppra.algorithm as ta
import toppra.constraint as tc

import dpct
from dpct.planning.dp import EdgeTable

from conftest import EXAMPLES, helix_segments

logging.getLogger("toppra").setLevel(logging.WARNING)

#: The paper's hand on an arc about a point beside its line, and the UR5's on a helix.
_ARC = ({"kind": "arc", "center": [-1.2, 1.4, 0.0], "axis": [0.0, 0.0, 1.0], "angle": -0.6},)
#: Case -> (example, limit overrides, hand path or None for the example's line).
CASES = {
    "planar2 torque": ("paper_case1.toml", {"jerk": np.inf}, None),
    "planar2 torque+velocity": ("paper_case2.toml", {"jerk": np.inf, "acceleration": np.inf}, None),
    "planar2 torque+velocity+acceleration": ("paper_case2.toml", {"jerk": np.inf}, None),
    "ur5 torque+velocity": ("ur5_tool_down.toml", {"acceleration": np.inf}, None),
    "ur5 torque+velocity+acceleration": ("ur5_tool_down.toml", {}, None),
    "planar2 arc torque+velocity": (
        "paper_case2.toml",
        {"jerk": np.inf, "acceleration": np.inf},
        _ARC,
    ),
    "ur5 helix torque+velocity+acceleration": ("ur5_tool_down.toml", {}, "helix"),
}
REFINEMENT = ((50, 100), (50, 200), (50, 400))
TOLERANCE = 0.03
#: Dense trajectory rate [Hz]. Its exact IK is most of a plan's time; tf does not depend on
#: it unless the dense limit check tightens a limit, which none of these plans needs (the
#: benchmark, at the default 1000 Hz, reports no tightening and the same durations).
RATE = 200.0


@functools.cache
def scenario(case: str) -> dpct.Scenario:
    toml, overrides, path = CASES[case]
    base = dpct.Scenario.from_toml(EXAMPLES / toml)
    if path is not None:
        segments = helix_segments(base.rotation) if path == "helix" else path
        base = base.replace(objective="time", hand_end=None, hand_path=segments)
    # TOPP-RA's motions are second order, with steps in r̈: compared with dpct's, unsmoothed
    return base.replace(objective="time", check="nodes", robot=base.robot.with_limits(**overrides))


def _finite(values):
    return np.where(np.isfinite(values), values, np.sign(values) * 1e9)


@functools.cache
def reference(case: str) -> tuple[float, float, float]:
    """toppra's (duration on 2000 intervals, |T(2000) - T(1000)|, peak ṡ on 2000)."""
    sc = scenario(case)
    s = np.linspace(0.0, 1.0, 501)
    path = toppra.SplineInterpolator(s, dpct.build_joint_path(sc.robot, sc.line, s, sc.q0).q)
    model = sc.robot.model
    data = model.createData()
    limits = sc.robot.limits
    interpolation = tc.DiscretizationType.Interpolation

    def bounds(kind):
        return np.column_stack([_finite(b) for b in limits.bounds(kind)])

    constraints = [
        tc.JointTorqueConstraint(
            lambda q, qd, qdd: pin.rnea(model, data, q, qd, qdd),
            bounds("torque"),
            np.zeros(limits.n),
            discretization_scheme=interpolation,
        )
    ]
    if limits.has("velocity"):
        constraints.append(tc.JointVelocityConstraint(bounds("velocity")))
    if limits.has("acceleration"):
        constraints.append(
            tc.JointAccelerationConstraint(
                bounds("acceleration"), discretization_scheme=interpolation
            )
        )
    solved = []
    for n in (1000, 2000):
        grid = np.linspace(0.0, 1.0, n + 1)
        algorithm = ta.TOPPRA(constraints, path, gridpoints=grid, solver_wrapper="seidel")
        algorithm.compute_parameterization(0.0, 0.0)
        speed = np.asarray(algorithm.problem_data.sd_vec)
        duration = float(np.sum(2.0 * np.diff(grid) / (speed[1:] + speed[:-1])))
        solved.append((duration, float(speed.max())))
    (coarse, _), (fine, peak) = solved
    return fine, abs(fine - coarse), peak


@functools.cache
def planned(case: str, n1: int = 50, n2: int = 100) -> dpct.Plan:
    """dpct's traverse, as ``dpct.plan`` makes it (it refines the rows until converged)."""
    return dpct.plan(scenario(case).replace(n1=n1, n2=n2, rate=RATE))


@functools.cache
def on_grid(case: str, n1: int, n2: int) -> float:
    """The recursion's traverse time on one fixed grid, without row refinement [s]."""
    plan = planned(case, n1)  # its path dynamics and grid top, on n1 columns
    grid = dpct.Grid.traverse(n1, n2, plan.grid.x2_max)
    solution = EdgeTable(plan.dynamics, grid, plan.scenario.robot.limits).solve(None)
    return float(solution.times[-1])


def error(duration: float, case: str) -> float:
    return duration / reference(case)[0] - 1.0


@pytest.mark.parametrize("case", list(CASES))
def test_toppra_reference_has_converged(case):
    fine, change, _ = reference(case)
    assert change / fine < 3e-4


@pytest.mark.parametrize("case", list(CASES))
def test_within_3_percent_of_toppra_at_50x100(case):
    """The requirement: a 50 x 100 scenario plans within 3 % of toppra's converged time."""
    assert 0.0 < error(planned(case).tf, case) < TOLERANCE


@pytest.mark.parametrize("case", [case for case in CASES if CASES[case][2] is not None])
def test_a_curved_path_plans_within_1_percent_of_toppra(case):
    """Issue 33: on an arc and a turning helix the traverse is within 1 % of toppra's, on
    the joint path dpct's tracer follows along them (the line cases sit at 0.2–0.7 %)."""
    assert 0.0 < error(planned(case).tf, case) < 0.01


@pytest.mark.parametrize("case", list(CASES))
def test_closer_to_toppra_on_refinement(case):
    """On fixed grids, more rows bring the recursion's traverse closer to toppra's."""
    errors = [error(on_grid(case, *grid), case) for grid in REFINEMENT]
    assert errors[0] > errors[1] > errors[2] > 0.0


@pytest.mark.parametrize("case", list(CASES))
def test_never_faster_than_toppra(case):
    """A DP plan is feasible, so beyond toppra's own discretization error it cannot win.

    On the acceleration cases dpct's discrete acceleration form (24) is weaker than toppra's
    continuous one, so this is a fact about these cases and grids, not a theorem.
    """
    fine, change, _ = reference(case)
    for duration in [planned(case).tf] + [on_grid(case, *grid) for grid in REFINEMENT]:
        assert duration >= fine - 2.0 * change
