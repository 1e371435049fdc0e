"""A plan as a ROS ``trajectory_msgs/JointTrajectory``, written as YAML without ROS.

The message holds the planned joints' names and one point per output sample, with the
positions [rad], velocities [rad/s], accelerations [rad/s²] and ``time_from_start`` as
``{sec, nanosec}`` from the plan's start. ros2_control's joint_trajectory_controller
interpolates such points quintically (C²) when each has positions, velocities and
accelerations. Floats are written with ``repr``, which reads back to the same float.
"""

from __future__ import annotations

import numpy as np


def joint_trajectory_yaml(joint_names, t, q, qd, qdd) -> str:
    """The YAML text of a JointTrajectory message.

    Args:
        joint_names: the joints, length n.
        t: times from the start, shape (K,) [s], increasing from 0.
        q: positions, shape (K, n) [rad].
        qd: velocities, shape (K, n) [rad/s].
        qdd: accelerations, shape (K, n) [rad/s²].

    Returns:
        The document, one ``points`` entry per time.
    """

    def row(values) -> str:
        return "[" + ", ".join(repr(float(v)) for v in values) + "]"

    lines = ["joint_names: [" + ", ".join(joint_names) + "]", "points:"]
    for k, time in enumerate(np.asarray(t, dtype=float)):
        nanoseconds = round(time * 1e9)
        sec, nanosec = divmod(nanoseconds, 1_000_000_000)
        lines += [
            f"  - positions: {row(q[k])}",
            f"    velocities: {row(qd[k])}",
            f"    accelerations: {row(qdd[k])}",
            f"    time_from_start: {{sec: {sec}, nanosec: {nanosec}}}",
        ]
    return "\n".join(lines) + "\n"
