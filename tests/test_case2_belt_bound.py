"""Paper case 2 under its ±10 % belt (examples/paper_case2_belt_sine.toml): how closely any
motion can follow the part once it has caught it, bounded on its own.

The bound relaxes every limit but the joint velocities, and gives the hand perfect knowledge
of the belt. Along the line the hand's speed is capped by ṡ ≤ min_i v_i / |dq_i/ds| (the
closed-form two-link Jacobian at the closed-form IK), and the belt's speed comes from the
example's own profile. A hand within 2 mm of the part at a catch instant follows best by
starting 2 mm ahead and running at the cap whenever it is not already 2 mm ahead: by the
comparison principle no motion is ever further along. Its largest lag behind the part is
then a lower bound on the tracking error after that catch.
"""

from __future__ import annotations

import tomllib

import numpy as np

from conftest import EXAMPLES, two_link_ik, two_link_jacobian

TOL = 2e-3  # the target [m]


def _setup():
    data = tomllib.loads((EXAMPLES / "paper_case2_belt_sine.toml").read_text())
    start, end = np.array(data["hand"]["start"]), np.array(data["hand"]["end"])
    length = float(np.linalg.norm(end - start))
    direction = (end - start) / length
    along = np.linspace(0.0, length, 601)
    caps = []
    for s in along:
        q = two_link_ik(start + s * direction)
        dq = np.linalg.solve(two_link_jacobian(q), direction[:2])  # dq/ds [rad/m]
        caps.append(np.min(np.array(data["limits"]["velocity"]) / np.abs(dq)))
    profile = np.array(data["conveyor"]["profile"])
    part0 = float((np.array(data["conveyor"]["part_start"]) - start) @ direction)
    return along, np.array(caps), profile, part0, length


def _worst_lag(catch, along, caps, profile, part0, length, dt=1e-4):
    t = np.arange(0.0, profile[-1, 0] + dt / 2, dt)
    speed = np.interp(t, profile[:, 0], profile[:, 1])
    part = part0 + np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * dt)])
    k = round(catch / dt)
    hand, worst = part[k] + TOL, 0.0
    while k + 1 < len(t) and part[k + 1] < length:
        hand = min(hand + np.interp(hand, along, caps) * dt, part[k + 1] + TOL)
        k += 1
        worst = max(worst, part[k] - hand)
    return worst


def test_no_motion_caught_early_follows_the_part_within_2_mm():
    setup = _setup()
    along, caps = setup[0], setup[1]
    assert caps[0] < 0.16 and caps[-1] > 0.23  # 0.15 m/s at hand.start, 0.23 at hand.end
    assert along[np.argmax(caps >= 0.22)] > 0.2  # 0.22 m/s only past 0.2 m of the 0.3 m line
    assert _worst_lag(0.6, *setup) > TOL  # caught by 0.6 s: more than 2 mm behind later on
    lags = [_worst_lag(c, *setup) for c in (0.7, 0.8, 0.9)]
    assert min(lags) > 0.9 * TOL  # caught by 0.9 s: at least 1.8 mm behind, even with foresight
    assert _worst_lag(1.2, *setup) < 0.1 * TOL  # from 1.2 s on the cap no longer binds
