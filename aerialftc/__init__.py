"""aerialftc: fault-tolerant sliding-mode control of quadrotor aerial manipulators on Drake."""

__version__ = "0.1.0"
