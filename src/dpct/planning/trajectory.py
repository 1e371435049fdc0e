"""A dense, time-sampled motion of the arm: joints, torques, hand and part."""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass

import numpy as np

from dpct.arrays import frozen


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Samples of a motion at times t from t0.

    Attributes:
        t: sample times from t0, shape (K,) [s].
        r: path parameter, shape (K,).
        rd: path speed ṙ, shape (K,) [1/s].
        rdd: path acceleration r̈, shape (K,) [1/s^2].
        rddd: path jerk r⃛, shape (K,) [1/s^3].
        q: joint positions, shape (K, n) [rad].
        qd: joint velocities, shape (K, n) [rad/s].
        qdd: joint accelerations, shape (K, n) [rad/s^2].
        qddd: joint jerks f' r⃛ + 3 f'' ṙ r̈ + f‴ ṙ³, shape (K, n) [rad/s^3].
        tau: joint torques, RNEA(q, qd, qdd), shape (K, n) [N m].
        hand: tip position in the world, shape (K, 3) [m].
        hand_velocity: tip linear velocity in the world, shape (K, 3) [m/s].
        part: part position in the world, shape (K, 3) [m], or None without a part.
        joint_names: the joints' names, length n.
    """

    t: np.ndarray
    r: np.ndarray
    rd: np.ndarray
    rdd: np.ndarray
    rddd: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    qddd: np.ndarray
    tau: np.ndarray
    hand: np.ndarray
    hand_velocity: np.ndarray
    part: np.ndarray | None
    joint_names: tuple[str, ...]

    def __post_init__(self) -> None:
        size, n = len(self.t), len(self.joint_names)
        shapes: dict[str, tuple[int, ...]] = {k: (size,) for k in ("t", "r", "rd", "rdd", "rddd")}
        shapes |= {k: (size, n) for k in ("q", "qd", "qdd", "qddd", "tau")}
        shapes |= {"hand": (size, 3), "hand_velocity": (size, 3), "part": (size, 3)}
        for name, shape in shapes.items():
            value = getattr(self, name)
            if value is None and name == "part":
                continue
            value = frozen(value)
            if value.shape != shape:
                raise ValueError(f"Trajectory.{name} has shape {value.shape}, expected {shape}")
            object.__setattr__(self, name, value)

    @property
    def part_velocity(self) -> np.ndarray | None:
        """Part velocity, shape (K, 3) [m/s], from the part positions' constant slope."""
        if self.part is None:
            return None
        if len(self.t) < 2:
            return np.zeros_like(self.part)
        slope = (self.part[-1] - self.part[0]) / (self.t[-1] - self.t[0])
        return np.broadcast_to(slope, self.part.shape)

    def columns(self) -> tuple[list[str], np.ndarray]:
        """CSV header and rows: t, q_*, qd_*, qdd_*, qddd_*, tau_*, hand_xyz, part_xyz."""
        names = ["t"]
        blocks = [self.t[:, None]]
        for prefix, values in (
            ("q", self.q),
            ("qd", self.qd),
            ("qdd", self.qdd),
            ("qddd", self.qddd),
            ("tau", self.tau),
        ):
            names += [f"{prefix}_{joint}" for joint in self.joint_names]
            blocks.append(values)
        names += ["hand_x", "hand_y", "hand_z"]
        blocks.append(self.hand)
        if self.part is not None:
            names += ["part_x", "part_y", "part_z"]
            blocks.append(self.part)
        return names, np.hstack(blocks)

    def write_csv(self, path: str | os.PathLike) -> None:
        """Write the samples as one CSV table with a header row (SI units)."""
        names, rows = self.columns()
        with open(path, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(names)
            writer.writerows(rows.tolist())
