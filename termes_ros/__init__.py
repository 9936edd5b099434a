"""termes_ros: plan and run TERMES-style block construction with teams of robots."""

__version__ = '0.1.0'
