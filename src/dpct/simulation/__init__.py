"""The arm in closed loop: the integrators, the closed-loop simulation and online tracking."""
