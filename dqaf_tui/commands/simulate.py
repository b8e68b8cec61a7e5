"""``dqaf-tui simulate OUT``: synthetic G1 episodes in the recorder's byte layout.

The options and the work are the simulator's own (``dqaf_tui.simulate.command``);
this module only registers them as a subcommand.
"""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from dqaf_tui.simulate import add_arguments, run

    p = sub.add_parser("simulate", help="write synthetic G1 episodes (demo, tests)",
                       description="Write a simulated task folder or episodes, optionally at "
                                   "real-time pace, with injectable defects and labels.")
    add_arguments(p)
    p.set_defaults(run=run)
