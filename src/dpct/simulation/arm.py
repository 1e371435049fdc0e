"""The simulated arm: a payload at the tip, its mass, and its open-loop dynamics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from dpct.model.batched_dynamics import THREADS, BatchedDynamics
from dpct.model.robot import frame_id
from dpct.simulation.integrators import RightHandSide

# ------------------------------------------------------------------------------------ dynamics


def with_payload(model: pin.Model, frame: str, mass: float) -> pin.Model:
    """A copy of ``model`` with a point mass rigidly attached at a frame's origin.

    Args:
        model: the arm.
        frame: the frame that carries the mass, e.g. the tip.
        mass: the payload [kg], >= 0.

    Returns:
        A new model; ``model`` is unchanged.
    """
    copy = pin.Model(model)
    placement = copy.frames[frame_id(copy, frame)].placement
    joint = copy.frames[frame_id(copy, frame)].parentJoint
    point = pin.Inertia(float(mass), placement.translation.copy(), np.zeros((3, 3)))
    copy.inertias[joint] = copy.inertias[joint] + point
    return copy


def arm_mass(model: pin.Model) -> float:
    """Total mass of the model's bodies [kg]."""
    return float(sum(inertia.mass for inertia in model.inertias))


def open_loop(model: pin.Model, torque: np.ndarray, threads: int = THREADS) -> RightHandSide:
    """The batched right-hand side of the arm's open-loop dynamics under constant torque.

    Args:
        model: the arm.
        torque: the joint torques, shape (n,) [N m].
        threads: threads of the batched ABA.

    Returns:
        ``f(t (B,), y (B, 2n)) -> (B, 2n)``: y = [q, q̇], ẏ = [q̇, ABA(q, q̇, τ)].
    """
    dynamics = BatchedDynamics(model, threads)
    n = model.nv
    torque = np.asarray(torque, dtype=float)
    if torque.shape != (n,):
        raise ValueError(f"torque has shape {torque.shape}, expected ({n},)")

    def f(t: np.ndarray, y: np.ndarray) -> np.ndarray:
        q, v = np.ascontiguousarray(y[:, :n]), np.ascontiguousarray(y[:, n:])
        qdd = np.empty_like(q)
        dynamics.forward(q, v, np.tile(torque, (len(y), 1)), qdd)
        return np.concatenate((v, qdd), axis=1)

    return f
