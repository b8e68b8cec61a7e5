"""The durable store: one SQLite file per recordings tree (default ``<recordings>/.dqaf``).

It holds every episode seen and its state, every assessment (the full JSON report,
versioned: re-assessing keeps the history) and the append-only log of the operators'
accept/redo/undo decisions, from which each episode's current decision is derived.

    with Store.open(default_state_dir(recordings)) as store:
        store.upsert_episode(key, path, fingerprint(path), "unitree_json")
        if store.needs_analysis(key, fp):
            ...
            store.add_assessment(key, report, fp)
        store.record_decision(key, "accept", operator="ana", feedback_shown=True)

Modules: :mod:`.connection` (opening, durability, threads), :mod:`.schema` (layout and
migrations), :mod:`.db` (the Store's operations), :mod:`.decisions` (folding the log),
:mod:`.rows` (rows, states, errors).
"""

from dqaf_tui.episode import EpisodeState
from dqaf_tui.store.connection import DB_NAME, STATE_DIR_NAME, default_state_dir
from dqaf_tui.store.db import Store, episode_key
from dqaf_tui.store.rows import (
    AssessmentRow,
    DecisionAction,
    DecisionRow,
    EpisodeRow,
    NothingToUndo,
    StoreError,
    UnknownEpisode,
)
from dqaf_tui.store.schema import STORE_VERSION

__all__ = [
    "DB_NAME",
    "STATE_DIR_NAME",
    "STORE_VERSION",
    "AssessmentRow",
    "DecisionAction",
    "DecisionRow",
    "EpisodeRow",
    "EpisodeState",
    "NothingToUndo",
    "Store",
    "StoreError",
    "UnknownEpisode",
    "default_state_dir",
    "episode_key",
]
