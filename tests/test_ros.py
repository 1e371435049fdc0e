"""The ROS export read back as ros2_control reads it: quintic between the points."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import yaml
from scipy.interpolate import BPoly

import dpct
from dpct.cli import main
from dpct.planning.plan_result import peak_ratios

from conftest import EXAMPLES


@pytest.mark.parametrize("rate", [500.0, 125.0])
def test_ros_export_round_trip(tmp_path, rate):
    """Written at `rate` by `dpct plan --rate --ros`, read back, interpolated quintically from
    each point's position, velocity and acceleration (scipy's BPoly) at 1 kHz: the positions
    are within 1e-6 rad of Plan.at_time and every limit holds within 1 %."""
    toml = EXAMPLES / "ur10_tool_down.toml"
    out = tmp_path / "ur10.yaml"
    assert main(["plan", str(toml), "--rate", str(rate), "--ros", str(out)]) == 0
    message = yaml.safe_load(out.read_text())
    plan = dpct.plan(dpct.Scenario.from_toml(toml).replace(rate=rate))
    robot = plan.scenario.robot
    assert message["joint_names"] == list(robot.joint_names)
    points = message["points"]
    t = np.array([p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"]
                  for p in points])  # fmt: skip
    assert len(points) == len(plan.trajectory.t)
    np.testing.assert_allclose(t, plan.trajectory.t, atol=1e-9)
    assert np.all(np.diff(t) > 0)
    data = np.stack(
        [
            np.array([p[key] for p in points])
            for key in ("positions", "velocities", "accelerations")
        ],
        axis=1,
    )  # (K, 3, n)
    curve = BPoly.from_derivatives(t, data)
    fine = np.arange(0.0, t[-1], 1e-3)
    q, qd, qdd, qddd = (curve.derivative(k)(fine) if k else curve(fine) for k in range(4))
    expected = plan.at_time(fine)[0]
    assert np.abs(q - expected).max() < 1e-6
    limits = robot.limits
    tau = np.array(
        [pin.rnea(robot.model, robot.model.createData(), *x) for x in zip(q, qd, qdd, strict=True)]
    )
    for kind, values in (("velocity", qd), ("acceleration", qdd), ("jerk", qddd), ("torque", tau)):
        ratio = peak_ratios(values, *limits.bounds(kind)).max()
        assert ratio <= 1.01, (kind, ratio)


def test_bad_rate_is_a_clear_error(capsys):
    assert main(["plan", str(EXAMPLES / "paper_case1.toml"), "--rate", "0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("dpct: error: --rate must be a positive number")
