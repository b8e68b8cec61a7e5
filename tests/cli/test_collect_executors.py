"""The refresh before ``report``/``validate``/``export`` (``analytics.collect``) stores the
same assessments whoever assesses: this process one episode at a time (the default
assessor) or the local executor's forked workers (chunks through ``assess_many``)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import orjson

from dqaf_tui.analytics.collect import collect, plan, store_results
from dqaf_tui.batch import Executor
from dqaf_tui.session import Session
from dqaf_tui.store import Store

SAMPLE = Path(__file__).resolve().parents[2] / "sample_episodes" / "pick_can"


def _stored(store: Store, tree: Path) -> dict[str, bytes]:
    out = {}
    for row in store.episodes():
        latest = store.latest_assessment(row.key)
        assert latest is not None
        doc = dict(latest.report)
        doc["provenance"] = {k: v for k, v in doc["provenance"].items() if k != "timings_ms"}
        out[row.key] = orjson.dumps(doc).replace(str(tree).encode(), b"TREE")
    return out


def test_forked_workers_store_what_one_by_one_stores(tmp_path: Path) -> None:
    trees = {}
    for kind in ("one_by_one", "forked"):
        trees[kind] = tmp_path / kind / "pick_can"
        shutil.copytree(SAMPLE, trees[kind], copy_function=os.link)
    with Store.open(tmp_path / "s1") as store:
        first = collect(trees["one_by_one"], Session(), store)
        by_one = _stored(store, trees["one_by_one"])
    with Store.open(tmp_path / "s2") as store:
        session = Session()
        refresh = plan(trees["forked"], session, store)
        assert len(refresh.handles) == 13
        results = Executor(jobs=2).assess(session, refresh.handles)
        second = store_results(refresh, results, session, store)
        forked = _stored(store, trees["forked"])
        again = plan(trees["forked"], Session(), store)  # now current: nothing to assess
    assert first.keys == second.keys and len(first.keys) == 13
    assert first.assessed == second.assessed == first.keys
    assert forked == by_one
    assert again.pending == [] and again.current == set(first.keys)
