"""dqaf-tui: episode-level data quality assessment and feedback at the teleoperation station."""

__version__ = "0.1.0"
