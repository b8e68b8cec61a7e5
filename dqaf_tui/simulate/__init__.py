"""Synthetic G1 teleoperation episodes of the task "pick up the can" (demo and tests).

The public entry points:

- :func:`simulate`: a whole task folder (``task.toml``, expert demos, operator
  episodes good and flawed, ``labels.csv``), optionally recorded at real-time pace;
- :func:`write_episode`: one episode folder from an :class:`EpisodeSpec`;
- :func:`simulate_episode`: the arrays of one episode, without writing anything;
- :func:`add_arguments` and :func:`run`: the ``dqaf-tui simulate`` command.

Episodes are written through :mod:`dqaf_tui.simulate.recorder`, byte for byte the way
xr_teleoperate's recorder writes them, so every reader of real recordings reads them.
"""

from dqaf_tui.simulate.batch import SimulationResult, simulate
from dqaf_tui.simulate.command import add_arguments, main, run
from dqaf_tui.simulate.defects import Cause, Defect, DefectKind, parse_defect
from dqaf_tui.simulate.scenario import EpisodeSpec, SimulatedEpisode, SpecError, simulate_episode
from dqaf_tui.simulate.taskfile import read_labels
from dqaf_tui.simulate.write import write_episode

__all__ = [
    "Cause",
    "Defect",
    "DefectKind",
    "EpisodeSpec",
    "SimulatedEpisode",
    "SimulationResult",
    "SpecError",
    "add_arguments",
    "main",
    "parse_defect",
    "read_labels",
    "run",
    "simulate",
    "simulate_episode",
    "write_episode",
]
