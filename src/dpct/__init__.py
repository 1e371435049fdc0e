"""dpct: plan how a robot arm catches and tracks a part on a conveyor belt.

The flat public API::

    import dpct

    scenario = dpct.Scenario.from_toml("examples/paper_case1.toml")
    plan = dpct.plan(scenario)
    print(dpct.verify(plan).ok, plan.settling_time)
"""

import importlib
from typing import TYPE_CHECKING, Any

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

#: Where each public name lives. They are imported on first use (PEP 562), so that
#: ``import dpct`` does not load numba, Pinocchio and the compiled kernels until a name
#: needs them.
_LAZY = {
    "Grid": "dpct.grid",
    "JointPath": "dpct.joint_path",
    "build_joint_path": "dpct.joint_path",
    "Limits": "dpct.limits",
    "Line": "dpct.line",
    "max_velocity_curve": "dpct.max_velocity",
    "PathDynamics": "dpct.path_dynamics",
    "build_path_dynamics": "dpct.path_dynamics",
    "Plan": "dpct.plan_result",
    "plan": "dpct.planner",
    "replan": "dpct.replanning",
    "stop": "dpct.replanning",
    "ReplayInfo": "dpct.replay_page",
    "replay": "dpct.replay_page",
    "Robot": "dpct.robot",
    "Scenario": "dpct.scenario",
    "SimulationSettings": "dpct.scenario",
    "Simulation": "dpct.simulation",
    "simulate": "dpct.simulation",
    "SweepResult": "dpct.sweep_run",
    "sweep": "dpct.sweep_run",
    "SweepSpec": "dpct.sweep_spec",
    "TrackingRun": "dpct.tracking",
    "track": "dpct.tracking",
    "Trajectory": "dpct.trajectory",
    "Check": "dpct.verification",
    "VerificationReport": "dpct.verification",
    "verify": "dpct.verification",
}

if TYPE_CHECKING:
    from dpct.grid import Grid
    from dpct.joint_path import JointPath, build_joint_path
    from dpct.limits import Limits
    from dpct.line import Line
    from dpct.max_velocity import max_velocity_curve
    from dpct.path_dynamics import PathDynamics, build_path_dynamics
    from dpct.plan_result import Plan
    from dpct.planner import plan
    from dpct.replanning import replan, stop
    from dpct.replay_page import ReplayInfo, replay
    from dpct.robot import Robot
    from dpct.scenario import Scenario, SimulationSettings
    from dpct.simulation import Simulation, simulate
    from dpct.sweep_run import SweepResult, sweep
    from dpct.sweep_spec import SweepSpec
    from dpct.tracking import TrackingRun, track
    from dpct.trajectory import Trajectory
    from dpct.verification import Check, VerificationReport, verify


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module 'dpct' has no attribute {name!r}")
    value = getattr(importlib.import_module(_LAZY[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(__all__) | {name for name in globals() if name.startswith("__")})
