"""Shared fixtures: the paper's arm, a UR5, and the shipped scenarios."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dpct.model.robot import Robot

ROOT = Path(__file__).resolve().parents[1]
PLANAR2 = ROOT / "robots" / "planar2.urdf"
EXAMPLES = ROOT / "examples"
#: The paper's hand start and the elbow-up (q2 > 0) seed of the shipped examples.
PAPER_START = np.array([-0.8, 1.732, 0.0])
PAPER_END = np.array([-0.5, 1.732, 0.0])
PAPER_Q0 = np.array([1.699, 0.609])


@pytest.fixture(scope="session")
def planar2() -> Robot:
    return Robot.from_urdf(PLANAR2, "hand", "xy")


@pytest.fixture(scope="session")
def ur5() -> Robot:
    return Robot.from_example("ur5", "tool0", "pose")


def two_link_ik(points: np.ndarray, elbow: float = 1.0) -> np.ndarray:
    """Closed-form IK of the paper's arm (l1 = l2 = 1 m) for points (K, 2+) [m]."""
    x, y = points[..., 0], points[..., 1]
    q2 = elbow * np.arccos((x * x + y * y - 2.0) / 2.0)
    q1 = np.arctan2(y, x) - np.arctan2(np.sin(q2), 1.0 + np.cos(q2))
    return np.stack([q1, q2], axis=-1)


def two_link_jacobian(q: np.ndarray) -> np.ndarray:
    """Closed-form hand Jacobian (2, 2) of the paper's arm."""
    s1, c1 = np.sin(q[0]), np.cos(q[0])
    s12, c12 = np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
    return np.array([[-s1 - s12, -s12], [c1 + c12, c12]])


def two_link_mass_matrix(q: np.ndarray) -> np.ndarray:
    """Closed-form M(q) of the paper's arm: 1 kg point masses at the link middles."""
    c2 = np.cos(q[1])
    return np.array([[1.5 + c2, 0.25 + 0.5 * c2], [0.25 + 0.5 * c2, 0.25]])


def slider_urdf(path, mass: float = 2.0, force: float = 3.0, speed: float = 10.0) -> str:
    """A 1-DoF prismatic slider along x: one body of ``mass`` [kg], force limit [N]."""
    path.write_text(
        f"""<robot name="slider">
  <link name="base"/>
  <joint name="slide" type="prismatic"><parent link="base"/><child link="cart"/>
    <axis xyz="1 0 0"/><limit lower="-5" upper="5" effort="{force}" velocity="{speed}"/>
  </joint>
  <link name="cart"><inertial><mass value="{mass}"/>
    <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
</robot>"""
    )
    return str(path)


@pytest.fixture(scope="session")
def paper_plans():
    """The paper's two cases, planned once for the session."""
    import dpct

    return {
        case: dpct.plan(dpct.Scenario.from_toml(EXAMPLES / f"paper_{case}.toml"))
        for case in ("case1", "case2")
    }


@pytest.fixture(autouse=True)
def verify_every_plan(monkeypatch):
    """Every plan a test makes, through the API or the CLI, must pass ``verify``."""
    import dpct
    import dpct.planning.planner

    original = dpct.planning.planner.plan

    def checked(scenario, **options):
        result = original(scenario, **options)
        report = dpct.verify(result)
        assert report.ok, f"plan fails verify:\n{report}"
        return result

    monkeypatch.setattr(dpct.planning.planner, "plan", checked)
    monkeypatch.setattr(dpct, "plan", checked)


def helix_segments(rotation: np.ndarray) -> tuple[dict, ...]:
    """A UR5 hand path from ur5_tool_down.toml's hand.start: a spline through six points of
    a helix (radius 0.1 m, half a turn, 8 cm up), the tool turning by half its angle about
    z, so that both the position and the orientation curve."""
    import pinocchio as pin

    center, radius = np.array([0.5, -0.1, 0.3]), 0.1
    angles = np.linspace(-np.pi / 2, np.pi / 2, 7)[1:]
    points = [
        center + radius * np.array([np.cos(a), np.sin(a), 0.0]) + [0, 0, 0.08 * (a / np.pi + 0.5)]
        for a in angles
    ]
    turns = [
        pin.Quaternion(pin.rpy.rpyToMatrix(0, 0, 0.5 * (a + np.pi / 2)) @ rotation) for a in angles
    ]
    orientations = [[q.x, q.y, q.z, q.w] for q in turns]
    return ({"kind": "spline", "points": points, "orientations": orientations},)
