"""dqaf-tui: episode-level data quality assessment and feedback at the teleoperation station."""

import logging

__version__ = "0.1.0"

# A library's records go nowhere until a command opens its log (``dqaf_tui.logs``):
# without this, logging's last-resort handler would print them on the terminal.
logging.getLogger(__name__).addHandler(logging.NullHandler())
