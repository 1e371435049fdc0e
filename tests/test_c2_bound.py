"""Paper case 2 on its own setup has no C² plan: a bound computed here on its own.

Held on the samples of a C² motion (q̈ continuous, zero at rest and at the part's speed),
the 0.96 rad/s³ jerk limit costs the ramps of r̈ at both ends of the traverse. The bound
below relaxes everything else in the motion's favour, and still needs more than the 2 s
window (plus the settling tolerance) to reach the end of the line at the part's speed:

- the two-link arm's closed-form IK and its derivatives f′, f″ (f‴ by central differences
  of f″), and Pinocchio's RNEA for the torque coefficients;
- forward in time from rest, r̈ rises no faster than the jerk limit allows (q⃛ = f′ r⃛ +
  3 f″ ṙ r̈ + f‴ ṙ³ within ±j for every joint) up to the torque and acceleration ceiling,
  and may drop at once (no jerk limit downwards, a relaxation); ṙ is capped by the
  velocity limits;
- backward in time from the final state (r = 1 at the part's speed, r̈ = 0), the same for
  the deceleration;
- the hand then runs at the lower of the two speed curves and the cap, which is faster than
  any motion that meets every limit.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import dpct
from dpct.errors import WindowTooShort
from test_joint_path import closed_form_derivatives

from conftest import EXAMPLES, PAPER_END, PAPER_START, PLANAR2, two_link_ik

STEP = 2e-4  # time step of the relaxed motions [s]


class Coefficients:
    """f′, f″, f‴, the torque rows and the speed cap on a fine grid of r, interpolated."""

    def __init__(self, scenario: dpct.Scenario, points: int = 2001):
        model = pin.buildModelFromUrdf(str(PLANAR2))
        data, zero = model.createData(), np.zeros(2)
        start, end = np.array(PAPER_START, float), np.array(PAPER_END, float)
        self.r = np.linspace(0.0, 1.0, points)
        f1, f2, a, b, c = (np.empty((points, 2)) for _ in range(5))
        for k, r in enumerate(self.r):
            q = two_link_ik(start + r * (end - start))
            f1[k], f2[k] = closed_form_derivatives(q, (end - start)[:2])
            c[k] = pin.rnea(model, data, q, zero, zero)
            a[k] = pin.rnea(model, data, q, zero, f1[k]) - c[k]
            b[k] = pin.rnea(model, data, q, f1[k], f2[k]) - c[k]
        self.f1, self.f2, self.f3 = f1, f2, np.gradient(f2, self.r, axis=0)
        self.table = np.stack([f1, f2, self.f3, a, b, c])  # (6, points, 2)
        self.limits = scenario.robot.limits
        low, high = self.limits.bounds("velocity")
        self.cap = np.min(np.where(f1 > 0, high / f1, low / f1), axis=1)  # largest ṙ

    def at(self, r: float) -> np.ndarray:
        """f′, f″, f‴, a, b, c at r, linearly interpolated: (6, 2)."""
        x = min(max(r, 0.0), 1.0) * (len(self.r) - 1)
        k = min(int(x), len(self.r) - 2)
        return self.table[:, k] + (x - k) * (self.table[:, k + 1] - self.table[:, k])

    def rates(self, r: float, speed: float, accel: float, sign: float):
        """The largest r⃛ the jerk allows at (r, ṙ, r̈ = ``accel``), and the ceiling of
        ``sign`` · r̈ that torque and acceleration allow (the deceleration for sign = -1)."""
        f1, f2, f3, a, b, c = self.at(r)
        extra = 3.0 * f2 * speed * accel + f3 * speed**3
        jerk = self.limits.jerk_max
        rate = np.min((jerk - np.sign(f1) * extra) / np.abs(f1))
        ceiling = np.inf
        rows = ((a, b, c, "torque"), (f1, f2, 0.0, "acceleration"))
        for ka, kb, kc, kind in rows:
            (lo, hi), ka = self.limits.bounds(kind), sign * ka
            room = np.where(ka > 0, hi - kb * speed**2 - kc, lo - kb * speed**2 - kc) / ka
            ceiling = min(ceiling, np.min(room))
        return rate, ceiling


def relaxed_motion(co: Coefficients, start: float, speed: float, sign: float):
    """The relaxed jerk-limited motion from ``start``, sign +1 forward in time from rest, -1
    backward in time from the final state (there r̈ = -``accel`` and d(accel)/dτ = r⃛).

    Returns:
        Its speed at ``co.r`` (inf where it does not pass), and its time [s] at ``co.r``.
    """
    r, accel, time, rs, speeds, times = start, 0.0, 0.0, [start], [speed], [0.0]
    while 0.0 <= r <= 1.0:
        rate, ceiling = co.rates(r, speed, sign * accel, sign)
        accel = min(accel + rate * STEP, ceiling)
        speed = min(speed + accel * STEP, np.interp(r, co.r, co.cap))
        r, time = r + sign * speed * STEP, time + STEP
        rs.append(r), speeds.append(speed), times.append(time)
    order = np.argsort(rs)
    rs = np.array(rs)[order]
    return (np.interp(co.r, rs, np.array(speeds)[order], left=np.inf, right=np.inf),
            np.interp(co.r, rs, np.array(times)[order]))  # fmt: skip


def fastest_c2_traverse(scenario: dpct.Scenario, early: float = 0.05) -> float:
    """A lower bound on the time [s] a C² motion from rest needs to reach r = 1 at the part's
    speed with r̈ = 0, under every limit of the scenario: the forward motion's own time to
    r = ``early``, then ∫ dr / ṙ at the lowest of the three speed curves."""
    co = Coefficients(scenario)
    up, up_time = relaxed_motion(co, 0.0, 0.0, 1.0)
    down, _ = relaxed_motion(co, 1.0, scenario.part_speed, -1.0)
    speed = np.minimum(np.minimum(up, down), co.cap)
    k = np.searchsorted(co.r, early)
    assert np.all(up[: k + 1] < down[: k + 1])  # the start is the forward motion's alone
    inverse = 1.0 / speed[k:]
    return float(up_time[k] + np.sum(np.diff(co.r[k:]) * 0.5 * (inverse[1:] + inverse[:-1])))


def test_paper_case2_has_no_c2_plan_in_its_window():
    """The paper's own case 2, held on the samples: the bound exceeds the 2 s window by more
    than the settling tolerance, so dpct's WindowTooShort is right, and its figure is at
    least the bound. Without the jerk limit the same bound fits (the relaxation is not
    what excludes it)."""
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case2.toml").replace(check="samples")
    bound = fastest_c2_traverse(scenario)
    tolerance = scenario.settle_position_tol / scenario.line.length / scenario.part_speed
    assert bound > scenario.window + tolerance
    free = fastest_c2_traverse(scenario.replace(robot=scenario.robot.with_limits(jerk=np.inf)))
    assert free < scenario.window - 0.1
    with pytest.raises(WindowTooShort) as info:
        dpct.plan(scenario)
    assert info.value.window == pytest.approx(scenario.window)
    assert info.value.needed >= bound


def test_the_bound_admits_dpcts_own_c2_plan_upstream():
    """5 cm further upstream (examples/paper_case2_samples.toml) the window is 2.25 s: the
    bound fits, and dpct's plan, which meets every limit on its samples, is no faster."""
    scenario = dpct.Scenario.from_toml(EXAMPLES / "paper_case2_samples.toml")
    bound = fastest_c2_traverse(scenario)
    plan = dpct.plan(scenario)
    assert dpct.verify(plan).ok
    moving = plan.trajectory.t[np.argmax(np.abs(plan.trajectory.rd) > 0)]
    assert bound <= scenario.window - moving + 1.0 / scenario.rate
