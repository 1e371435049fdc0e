"""The plan.

The grid, the DP recursions, the motion and its dense checks, the planner, verification and
re-planning.
"""
