"""The arm and its task.

The robot, kinematics and IK, the line, the joint path, the path dynamics, and the scenario
(with the belt and the IK seeds).
"""
