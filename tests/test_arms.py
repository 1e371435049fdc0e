"""A tracking catch on every arm of example-robot-data that dpct makes usable (examples/arms.toml).

Each arm that plans must pass ``verify``, settle on the part before tf and give one angle per
planned joint (a continuous joint included, a locked one left out); each arm that cannot
must raise exactly its ``DpctError`` subclass, with a one-line message that names the reason.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import example_robot_data
import numpy as np
import pytest

import dpct

from conftest import EXAMPLES

#: example-robot-data's robots directory: the base of the catalogue's URDF paths.
ROBOTS = Path(example_robot_data.getModelPath("so_arm_description/urdf/so101.urdf"))
ARMS = tomllib.loads((EXAMPLES / "arms.toml").read_text())["arm"]


@pytest.mark.parametrize("arm", ARMS, ids=[arm["name"].replace(" (URDF)", "-urdf") for arm in ARMS])
def test_arm_catches_and_tracks_the_part(arm):
    name, scenario = arm["name"], arm["scenario"]
    if "error" in arm:
        with pytest.raises(dpct.DpctError) as caught:
            dpct.plan(dpct.Scenario.from_dict(scenario, base=ROBOTS, source=name))
        error = caught.value
        expected = getattr(dpct.errors, arm["error"])
        assert type(error) is expected, f"{name}: {type(error).__name__}: {error}"
        message = str(error)
        assert arm["match"] in message
        assert "\n" not in message and "Traceback" not in message
        return

    loaded = dpct.Scenario.from_dict(scenario, base=ROBOTS, source=name)
    robot, n = loaded.robot, arm["joints"]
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
