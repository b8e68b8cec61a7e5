"""Study analytics and curation over a recordings tree and its store.

- :mod:`.records`: one :class:`~.records.EpisodeRecord` per episode, read from the store
  (current assessment, current decision, feedback condition, time order);
- :mod:`.collect`: make sure every episode under a folder has a current assessment;
- :mod:`.table`: the per operator x task x condition table (paper, Table I);
- :mod:`.curves`: learning curves with trailing rolling averages, and their plots;
- :mod:`.validation`: agreement of the flags and the evidence with labelled episodes;
- :mod:`.manifest`: filtered, deterministic manifests of episodes for curation;
- :mod:`.operator_progress`: one operator's progress per task, for the operator screen.
"""
