"""nscli: benchmark null space projection methods for torque-controlled, redundant robots."""

__version__ = "0.1.0"

__all__ = ["__version__"]
