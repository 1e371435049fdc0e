"""dpct: plan how a robot arm catches and tracks a part on a conveyor belt."""

__version__ = "0.1.0"
