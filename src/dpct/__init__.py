"""dpct: plan how a robot arm catches and tracks a part on a conveyor belt.

The flat public API::

    import dpct

    scenario = dpct.Scenario.from_toml("examples/paper_case1.toml")
    plan = dpct.plan(scenario)
    print(dpct.verify(plan).ok, plan.settling_time)
"""

from dpct._version import __version__
from dpct.errors import (
    BranchJump,
    DpctError,
    FrameNotFound,
    IKFailed,
    Infeasible,
    InvalidInput,
    InvalidScenario,
    JointLimitCrossed,
    RobotLoadError,
    SingularLine,
    TaskMismatch,
    Unreachable,
    UnsupportedRobot,
    WindowTooShort,
)
from dpct.grid import Grid
from dpct.joint_path import JointPath, build_joint_path
from dpct.limits import Limits
from dpct.line import Line
from dpct.max_velocity import max_velocity_curve
from dpct.path_dynamics import PathDynamics, build_path_dynamics
from dpct.plan import Plan
from dpct.planner import plan
from dpct.replanning import replan, stop
from dpct.replay import ReplayInfo, replay
from dpct.robot import Robot
from dpct.scenario import Scenario, SimulationSettings
from dpct.simulation import Simulation, simulate
from dpct.sweep import SweepResult, sweep
from dpct.sweep_spec import SweepSpec
from dpct.tracking import TrackingRun, track
from dpct.trajectory import Trajectory
from dpct.verify import Check, VerificationReport, verify

__all__ = [
    "BranchJump",
    "Check",
    "DpctError",
    "FrameNotFound",
    "Grid",
    "IKFailed",
    "Infeasible",
    "InvalidInput",
    "InvalidScenario",
    "JointLimitCrossed",
    "JointPath",
    "Limits",
    "Line",
    "PathDynamics",
    "Plan",
    "ReplayInfo",
    "Robot",
    "RobotLoadError",
    "Scenario",
    "Simulation",
    "SimulationSettings",
    "SingularLine",
    "SweepResult",
    "SweepSpec",
    "TaskMismatch",
    "TrackingRun",
    "Trajectory",
    "Unreachable",
    "UnsupportedRobot",
    "VerificationReport",
    "WindowTooShort",
    "__version__",
    "build_joint_path",
    "build_path_dynamics",
    "max_velocity_curve",
    "plan",
    "replan",
    "replay",
    "simulate",
    "stop",
    "sweep",
    "track",
    "verify",
]
