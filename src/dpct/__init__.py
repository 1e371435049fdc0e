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
    Blocking,
    BranchJump,
    ClusterLost,
    DpctError,
    FrameNotFound,
    IKFailed,
    Infeasible,
    InvalidArgument,
    InvalidInput,
    InvalidScenario,
    JointLimitCrossed,
    OutOfBudget,
    RobotLoadError,
    SingularLine,
    TaskMismatch,
    Unreachable,
    UnsupportedRobot,
    WindowTooShort,
)

__all__ = [
    "Attempt",
    "Blocking",
    "BranchJump",
    "Budget",
    "Check",
    "ClusterLost",
    "DpctError",
    "FrameNotFound",
    "Grid",
    "IKFailed",
    "Infeasible",
    "InvalidArgument",
    "InvalidInput",
    "InvalidScenario",
    "JointLimitCrossed",
    "JointPath",
    "Limits",
    "Line",
    "OutOfBudget",
    "Outcome",
    "PathDynamics",
    "Plan",
    "ReplayInfo",
    "Robot",
    "RobotLoadError",
    "Scenario",
    "Simulation",
    "SimulationSettings",
    "SingularLine",
    "Stage",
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
    "Attempt": "dpct.planning.attempts",
    "Budget": "dpct.planning.attempts",
    "Outcome": "dpct.planning.attempts",
    "Stage": "dpct.planning.attempts",
    "Grid": "dpct.planning.grid",
    "JointPath": "dpct.model.joint_path",
    "build_joint_path": "dpct.model.joint_path",
    "Limits": "dpct.limits",
    "Line": "dpct.model.line",
    "max_velocity_curve": "dpct.planning.max_velocity",
    "PathDynamics": "dpct.model.path_dynamics",
    "build_path_dynamics": "dpct.model.path_dynamics",
    "Plan": "dpct.planning.plan_result",
    "plan": "dpct.planning.planner",
    "replan": "dpct.planning.replanning",
    "stop": "dpct.planning.replanning",
    "ReplayInfo": "dpct.output.replay",
    "replay": "dpct.output.replay",
    "Robot": "dpct.model.robot",
    "Scenario": "dpct.model.scenario",
    "SimulationSettings": "dpct.model.scenario",
    "Simulation": "dpct.simulation.result",
    "simulate": "dpct.simulation.run",
    "SweepResult": "dpct.sweeps.run",
    "sweep": "dpct.sweeps.run",
    "SweepSpec": "dpct.sweeps.spec",
    "TrackingRun": "dpct.simulation.tracking",
    "track": "dpct.simulation.tracking",
    "Trajectory": "dpct.planning.trajectory",
    "Check": "dpct.planning.verification",
    "VerificationReport": "dpct.planning.verification",
    "verify": "dpct.planning.verification",
}

if TYPE_CHECKING:
    from dpct.limits import Limits
    from dpct.model.joint_path import JointPath, build_joint_path
    from dpct.model.line import Line
    from dpct.model.path_dynamics import PathDynamics, build_path_dynamics
    from dpct.model.robot import Robot
    from dpct.model.scenario import Scenario, SimulationSettings
    from dpct.output.replay import ReplayInfo, replay
    from dpct.planning.attempts import Attempt, Budget, Outcome, Stage
    from dpct.planning.grid import Grid
    from dpct.planning.max_velocity import max_velocity_curve
    from dpct.planning.plan_result import Plan
    from dpct.planning.planner import plan
    from dpct.planning.replanning import replan, stop
    from dpct.planning.trajectory import Trajectory
    from dpct.planning.verification import Check, VerificationReport, verify
    from dpct.simulation.result import Simulation
    from dpct.simulation.run import simulate
    from dpct.simulation.tracking import TrackingRun, track
    from dpct.sweeps.run import SweepResult, sweep
    from dpct.sweeps.spec import SweepSpec


#: Public modules, also loaded on first use: ``from dpct import plots``.
_MODULES = {"plots": "dpct.output.plots"}


def __getattr__(name: str) -> Any:
    if name in _MODULES:
        value = importlib.import_module(_MODULES[name])
    elif name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
    else:
        raise AttributeError(f"module 'dpct' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(__all__) | set(_MODULES) | {n for n in globals() if n.startswith("__")})
