"""A tracking catch on every arm of example-robot-data that dpct makes usable (tests/arms.py).

Each arm that plans must pass ``verify``, settle on the part before tf and give one angle per
planned joint (a continuous joint included, a locked one left out); each arm that cannot
must raise exactly its ``DpctError`` subclass, with a one-line message that names the reason.
"""

from __future__ import annotations

import numpy as np
import pytest

import dpct
from arms import ARMS, BASE


@pytest.mark.parametrize(
    ("name", "scenario", "expected"),
    ARMS,
    ids=[name.replace(" (URDF)", "-urdf") for name, _, _ in ARMS],
)
def test_arm_catches_and_tracks_the_part(name, scenario, expected):
    if "error" in expected:
        with pytest.raises(dpct.DpctError) as caught:
            dpct.plan(dpct.Scenario.from_dict(scenario, base=BASE, source=name))
        error = caught.value
        assert type(error) is expected["error"], f"{name}: {type(error).__name__}: {error}"
        message = str(error)
        assert expected["match"] in message
        assert "\n" not in message and "Traceback" not in message
        return

    loaded = dpct.Scenario.from_dict(scenario, base=BASE, source=name)
    robot, n = loaded.robot, expected["joints"]
    plan = dpct.plan(loaded)

    report = dpct.verify(plan)
    assert report.ok, f"{name}:\n{report}"
    assert plan.settling_time is not None, f"{name}: the hand never settles on the part"
    assert 0.0 < plan.settling_time < plan.tf

    # One angle per planned joint; locked joints are out of the model.
    locked = set(scenario["robot"].get("lock", {}))
    assert robot.n == len(robot.joint_names) == n
    assert locked.isdisjoint(robot.joint_names)
    assert {joint for joint, _ in robot.locks} == locked
    trajectory = plan.trajectory
    for values in (trajectory.q, trajectory.qd, trajectory.qdd, trajectory.tau):
        assert values.shape == (trajectory.t.size, n)
    assert plan.node_q.shape == (plan.node_times.size, n)
    assert np.shape(plan.scenario.q0) == (n,)
    q, qd, qdd = plan.at_time(plan.tf)
    assert q.shape == qd.shape == qdd.shape == (n,)
    assert np.all(np.isfinite(trajectory.q))
