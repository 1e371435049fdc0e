"""Motion analysis of a scenario without planning (``dpct check``): can the arm do it at all?

Along the line it reports the IK branch and its reach, the manipulability and the condition
number, the holding torque against the limits, the highest belt speed the velocity and
torque limits allow in steady state, and how fast the hand can match the belt speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dpct.errors import Blocking, Infeasible, WindowTooShort
from dpct.limit_kinds import named
from dpct.model.joint_path import JointPath, build_joint_path
from dpct.model.path_dynamics import PathDynamics, build_path_dynamics
from dpct.model.scenario import Scenario
from dpct.model.seeds import find_branches, resolve_seed
from dpct.planning.dp import EdgeTable
from dpct.planning.grid import Grid
from dpct.planning.max_velocity import forward_speed, steady_speeds


@dataclass(frozen=True, eq=False)
class SpeedLimit:
    """Where one joint's limit keeps the hand below the belt speed in steady state.

    Attributes:
        kind: ``"velocity"``, ``"torque"`` or ``"acceleration"``.
        joint: the joint's name.
        limit: the joint's limit [rad/s], [N m] or [rad/s²].
        speeds: ``(lowest, highest)`` hand speed it allows on the interval [m/s].
        end_speed: the hand speed it allows at the interval's end [m/s].
        interval: ``(r_start, r_end)`` where the belt is faster than it allows.
        prismatic: whether the joint is prismatic (its limit in N, m/s or m/s²).
    """

    kind: str
    joint: str
    limit: float
    speeds: tuple[float, float]
    end_speed: float
    interval: tuple[float, float]
    prismatic: bool = False

    @property
    def unit(self) -> str:
        """The limit's unit on this joint."""
        return named(self.kind).unit_on(self.prismatic)

    def describe(self, belt_speed: float) -> str:
        """A sentence such as "joint2 velocity limit 0.21 rad/s allows at most ..."."""
        low, high = self.speeds
        if self.kind == "torque" and high <= 0.0:  # not even at rest: gravity
            return (
                f"{self.joint} torque limit {self.limit:.4g} {self.unit} cannot hold the "
                f"arm against gravity for r in [{self.interval[0]:.2f}, {self.interval[1]:.2f}], "
                f"so the hand cannot ride with the part there"
            )
        allowed = f"{low:.3g} m/s" if high - low < 5e-3 * high else f"{low:.3g}–{high:.3g} m/s"
        return (
            f"{self.joint} {self.kind} limit {self.limit:.4g} {self.unit} allows at most "
            f"{allowed} for r in [{self.interval[0]:.2f}, {self.interval[1]:.2f}]"
            f"; the belt runs at {belt_speed:.3g} m/s"
        )


@dataclass(frozen=True, eq=False)
class Analysis:
    """The motion analysis of a scenario, on N samples of the line.

    Attributes:
        scenario: the scenario.
        path: the joint path (the IK branch followed from q0).
        dynamics: the path dynamics on the same samples.
        manipulability: sqrt(det(J Jᵀ)) of the task Jacobian, shape (N,).
        condition: condition number of the task Jacobian, shape (N,).
        holding: |g(q)| as a fraction of the torque limit, shape (N, n).
        steady: highest steady hand speed each limit allows, ``{(kind, joint): (N,)}`` [m/s].
        belt_speed: |v_b| [m/s], or None without a conveyor.
        blocking: the limits that keep the hand below the belt speed somewhere.
        time_to_speed: shortest time from rest to the belt speed, at full acceleration
            [s], or None if it is never reached on the line.
        shortest_window: the fastest catch on a 100 × 200 grid, from rest to the part's
            speed at the end of the line, without the jerk limit [s], or None if no motion
            reaches it.
        branches: with ``q0 = "auto"``, the IK branches that follow the whole line, best
            conditioned first (the first one is analysed); empty otherwise.
    """

    scenario: Scenario
    path: JointPath
    dynamics: PathDynamics
    manipulability: np.ndarray
    condition: np.ndarray
    holding: np.ndarray
    steady: dict
    belt_speed: float | None
    blocking: tuple[SpeedLimit, ...]
    time_to_speed: float | None
    shortest_window: float | None
    branches: tuple = ()

    @property
    def r(self) -> np.ndarray:
        """Path parameters of the samples, shape (N,)."""
        return self.path.r

    @property
    def max_steady_speed(self) -> np.ndarray:
        """Highest steady hand speed all limits allow, shape (N,) [m/s]."""
        if not self.steady:
            return np.full(len(self.r), np.inf)
        return np.min(np.array(list(self.steady.values())), axis=0)

    def gravity_blocks(self, limit: SpeedLimit) -> bool:
        """Whether gravity alone, at rest, breaks that torque limit somewhere on its interval."""
        if limit.kind != "torque":
            return False
        j = self.scenario.robot.joint_names.index(limit.joint)
        inside = (self.r >= limit.interval[0]) & (self.r <= limit.interval[1])
        return bool(np.any(self.holding[inside, j] > 1.0 + 1e-9))

    def problem(self) -> Infeasible | None:
        """Why no plan can exist, as the error ``dpct plan`` would raise, or None.

        Gravity beyond a torque limit, a limit that keeps the hand below the belt speed at
        the end of the line, no motion that reaches the part's speed, or a fastest catch
        longer than the window.
        """
        sc, names = self.scenario, self.scenario.robot.joint_names
        if np.any(self.holding > 1.0 + 1e-9):
            k, j = np.unravel_index(int(np.argmax(self.holding)), self.holding.shape)
            return Infeasible(
                f"gravity alone needs {self.holding[k, j]:.4g} times {names[j]}'s torque limit "
                f"to hold the arm at rest at r = {self.r[k]:.2f}",
                sc.source,
                "raise that torque limit or move the line where gravity loads the arm less",
                [Blocking("torque", names[j])],
            )
        if self.belt_speed is None:
            return None
        at_end = [s for s in self.blocking if s.interval[1] >= 1.0 - 1e-9]
        if at_end:
            return Infeasible(
                "; ".join(s.describe(self.belt_speed) for s in at_end),
                f"{sc.source}, the end of the line",
                f"slow the belt below {min(s.end_speed for s in at_end):.3g} m/s",
                [Blocking(s.kind, s.joint) for s in at_end],
                at_end,
            )
        if self.shortest_window is None:
            return Infeasible(
                "no motion along the line reaches the part's speed at the end",
                sc.source,
                "relax the limits, slow the belt, or lengthen the line",
            )
        if self.shortest_window > sc.window:
            return WindowTooShort(sc.window, self.shortest_window, sc.source)
        return None

    def summary(self) -> str:
        """A short text report."""
        sc, robot = self.scenario, self.scenario.robot
        q_start, q_end = self.path.q[0], self.path.q[-1]
        k = int(np.argmax(self.condition))
        j = int(np.argmin(self.manipulability))
        worst = np.unravel_index(int(np.argmax(self.holding)), self.holding.shape)
        units = "rad" if not any(robot.prismatic) else "rad, or m on a prismatic joint"
        lines = [
            robot.describe(),
            *(f"note: {note}" for note in robot.notes),
            *(
                f"IK branch {k + 1}     q0 = {_angles(b.q0)} {units}, condition at most "
                f"{b.max_condition:.3g}" + (" (chosen)" if k == 0 else "")
                for k, b in enumerate(self.branches)
            ),
            f"line            {sc.line.length:.3f} m, reachable on the IK branch of q0",
            f"  q at r = 0    {_angles(q_start)} {units}",
            f"  q at r = 1    {_angles(q_end)} {units}",
            f"condition       at most {self.condition[k]:.3g} (r = {self.r[k]:.2f})",
            f"manipulability  at least {self.manipulability[j]:.3g} (r = {self.r[j]:.2f})",
            f"holding torque  at most {self.holding[worst]:.3f} of the limit "
            f"({robot.joint_names[worst[1]]}, r = {self.r[worst[0]]:.2f})",
        ]
        steady = self.max_steady_speed
        k = int(np.argmin(steady))
        lines.append(
            f"steady speed    at most {steady[k]:.3g} m/s (r = {self.r[k]:.2f}) by the "
            "velocity, torque and acceleration limits"
        )
        if self.belt_speed is not None:
            along = "" if sc.is_straight else " along the path (rotation weighted 0.1 m/rad)"
            lines.append(f"belt speed      {self.belt_speed:.3g} m/s{along}")
            lines += [
                f"  gravity: {limit.joint}'s torque limit cannot even hold the arm for r in "
                f"[{limit.interval[0]:.2f}, {limit.interval[1]:.2f}]"
                if self.gravity_blocks(limit)
                else f"  too fast: {limit.describe(self.belt_speed)}"
                for limit in self.blocking
            ]
            speed = (
                f"{self.time_to_speed:.3f} s"
                if self.time_to_speed is not None
                else "never, on this line"
            )
            lines.append(f"to belt speed   {speed} from rest at full acceleration")
            window = (
                f"{self.shortest_window:.3f} s"
                if self.shortest_window is not None
                else "no motion reaches the part's speed at the end"
            )
            jerk = " (without the jerk limit)" if robot.limits.has("jerk") else ""
            lines.append(
                f"shortest window {window}{jerk}: the fastest traverse of the whole line that "
                f"ends at the part's speed, not a catch; the window is {sc.window:.3f} s"
            )
        return "\n".join(lines)


def _angles(q: np.ndarray) -> str:
    """Joint values to 3 decimals, with round-off near zero shown as 0 (not 1e-16)."""
    return np.array2string(np.where(np.abs(q) < 5e-4, 0.0, q), precision=3, suppress_small=True)


def _intervals(mask: np.ndarray, r: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges [a, b] where mask is True."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def path_belt_speed(scenario: Scenario) -> float:
    """The belt's speed as a speed along the hand's path, x̃2 L [m/s].

    The belt's own on a straight belt under a straight line; along a curved path, r's
    weighted arc length (rotation counted at 0.1 m/rad) per second, which the hand's
    speeds along the path are compared with.
    """
    if scenario.is_straight:
        return scenario.belt_speed
    return scenario.part_speed * scenario.line.length


def speed_limits(
    scenario: Scenario, dynamics: PathDynamics, steady: dict | None = None
) -> tuple[SpeedLimit, ...]:
    """The limits that keep the hand below the belt speed in steady state, and where."""
    if not scenario.tracks_part:
        return ()
    robot, length = scenario.robot, scenario.line.length
    steady = steady_speeds(dynamics, robot.limits) if steady is None else steady
    belt = path_belt_speed(scenario)
    found = []
    for (kind, i), speed in steady.items():
        hand = speed * length
        for a, b in _intervals(hand < belt * (1 - 1e-9), dynamics.r):
            lo, hi = robot.limits.bounds(kind)
            span = hand[a : b + 1]
            found.append(
                SpeedLimit(
                    kind,
                    robot.joint_names[i],
                    float(max(-lo[i], hi[i])),
                    (float(span.min()), float(span.max())),
                    float(hand[b]),
                    (float(dynamics.r[a]), float(dynamics.r[b])),
                    robot.prismatic[i],
                )
            )
    return tuple(found)


def analyze(scenario: Scenario, samples: int = 201) -> Analysis:
    """Analyse a scenario along its line, without planning.

    Args:
        scenario: the scenario.
        samples: samples along the line (odd, so the planner's columns fall on them).

    Raises:
        IKFailed: the line is unreachable or singular, or crosses a position limit.
    """
    branches = find_branches(scenario) if scenario.seed_is_auto else ()
    scenario, _ = resolve_seed(scenario, branches)
    robot = scenario.robot
    r = np.linspace(0.0, 1.0, samples)
    path = build_joint_path(robot, scenario.line, r, scenario.seed)
    dynamics = build_path_dynamics(path)
    manipulability, condition = np.empty(samples), np.asarray(path.condition)
    for k, q in enumerate(path.q):
        jacobian = robot.tip_jacobian(q)[robot.task_index]
        manipulability[k] = np.sqrt(max(np.linalg.det(jacobian @ jacobian.T), 0.0))
    lo, hi = robot.limits.bounds("torque")
    with np.errstate(divide="ignore", invalid="ignore"):
        holding = np.where(dynamics.c >= 0, dynamics.c / hi, dynamics.c / lo)
    holding = np.nan_to_num(holding, nan=0.0)
    steady = {
        key: value * scenario.line.length
        for key, value in steady_speeds(dynamics, robot.limits).items()
    }
    belt = time_to_speed = window = None
    if scenario.tracks_part:
        belt = path_belt_speed(scenario)
        forward = forward_speed(dynamics, robot.limits)
        reached = np.flatnonzero(forward >= scenario.part_speed)
        if reached.size:
            k = int(reached[0])
            rd = np.maximum(0.5 * (forward[1 : k + 1] + forward[:k]), 1e-12)
            time_to_speed = float(np.sum(np.diff(r[: k + 1]) / rd))
        n1 = (samples - 1) // 2  # the samples are the columns and the segment middles
        grid = Grid.tracking(n1, 2 * n1, 2.0 * scenario.part_speed, scenario.part_speed)
        # Without the jerk limit: a jerk limit needs rows that grow like N1² on the grid, so
        # the jerk-free catch is the honest lower bound.
        free = robot.limits.without("jerk")
        fastest = EdgeTable(dynamics, grid, free).solve(None, 0.0, "pointer")
        window = None if fastest is None else float(fastest.times[-1])
    blocking = speed_limits(scenario, dynamics) if belt is not None else ()
    return Analysis(
        scenario,
        path,
        dynamics,
        manipulability,
        condition,
        holding,
        steady,
        belt,
        blocking,
        time_to_speed,
        window,
        branches,
    )
