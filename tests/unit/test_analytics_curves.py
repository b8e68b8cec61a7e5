"""Learning curves: time order, trailing 5-episode rolling averages, PNG and SVG files."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from analytics_fixtures import Clock, add, known_store, minimal_report

from dqaf_tui.analytics.curves import (
    DPI,
    FIG_SIZE,
    PALETTES,
    build_curves,
    rolling_mean,
    safe_name,
    write_plots,
)
from dqaf_tui.analytics.records import load_records
from dqaf_tui.store import Store


def test_rolling_mean_by_hand() -> None:
    assert rolling_mean([1, 2, 3, 4, 5, 6, 7]) == pytest.approx([1, 1.5, 2, 2.5, 3, 4, 5])
    assert rolling_mean([4, 0, 8], window=2) == pytest.approx([4, 2, 4])
    assert rolling_mean([None, 2, None, 4]) == [None, 2, 2, 3]
    assert rolling_mean([]) == []


@pytest.fixture
def curves(tmp_path: Path):
    with known_store(tmp_path / "state", Clock()) as store:
        return build_curves(load_records(store))


def by_group(curves):
    return {(s.operator, s.task, s.condition): s for s in curves}


def test_series_follow_time_order_not_key_order(curves) -> None:
    s = by_group(curves)[("ana", "pick", "feedback")]
    assert s.keys == ("pick/episode_0002", "pick/episode_0001", "pick/episode_0003")
    assert s.episode_numbers == [1, 2, 3]
    assert s.values["score"] == [9.0, 8.0, 7.0]
    assert s.rolling("score") == pytest.approx([9.0, 8.5, 8.0])
    assert s.rolling("major") == pytest.approx([0.0, 0.5, 5 / 3])
    assert s.rolling("duration_s") == pytest.approx([42.0, 41.0, 43.0])
    assert all("experts" not in k for c in curves for k in c.keys)


def test_window_of_five_and_natural_order_on_ties(tmp_path: Path) -> None:
    clock = Clock()
    with Store.open(tmp_path / "state", clock=clock) as store:
        numbers = [10, 9, 5, 4, 3, 2, 1]   # inserted in reverse, all first seen at once
        for rank, n in enumerate(reversed(numbers)):
            store.upsert_episode(f"c/episode_{n}", f"/rec/c/episode_{n}", "fp", "unitree_json",
                                 task="t", operator="cy")
            store.add_assessment(f"c/episode_{n}",
                                 minimal_report(10.0 - rank, rank, "pass", 10.0 * (rank + 1)),
                                 "fp")
        add(store, clock, "c/late", None)   # unassessed: no point
        (s,) = build_curves(load_records(store))
    assert s.keys == tuple(f"c/episode_{n}" for n in (1, 2, 3, 4, 5, 9, 10))
    assert s.values["major"] == [0, 1, 2, 3, 4, 5, 6]
    # trailing window of 5, min_periods 1
    assert s.rolling("major") == pytest.approx([0, 0.5, 1, 1.5, 2, 3, 4])
    assert s.rolling("duration_s") == pytest.approx([10, 15, 20, 25, 30, 40, 50])
    assert s.rolling("score") == pytest.approx([10, 9.5, 9, 8.5, 8, 7, 6])
    d = s.as_dict()
    assert d["window"] == 5 and d["episode"] == [1, 2, 3, 4, 5, 6, 7]
    assert d["major_rolling"] == pytest.approx([0, 0.5, 1, 1.5, 2, 3, 4])


def _has_colour(image: np.ndarray, hex_colour: str, tol: float = 0.03) -> bool:
    rgb = np.array([int(hex_colour[i:i + 2], 16) / 255 for i in (1, 3, 5)])
    return bool((np.abs(image[..., :3] - rgb).max(axis=-1) < tol).sum() > 50)


def test_png_and_svg_files(curves, tmp_path: Path) -> None:
    import matplotlib.image as mpimg

    out = tmp_path / "plots"
    paths = write_plots(curves, out)
    assert sorted(p.name for p in paths) == sorted(
        f"learning_{o}.{f}" for o in ("ana", "bob", "unknown") for f in ("png", "svg"))
    ana = mpimg.imread(out / "learning_ana.png")
    assert ana.shape == (round(FIG_SIZE[1] * DPI), round(FIG_SIZE[0] * DPI), 4)
    # ana has a feedback, a no-feedback and an unknown series: all three colours drawn
    for condition in ("feedback", "no_feedback", "unknown"):
        assert _has_colour(ana, PALETTES[condition][0]), condition
    bob = mpimg.imread(out / "learning_bob.png")
    assert not _has_colour(bob, PALETTES["feedback"][0])
    assert _has_colour(bob, PALETTES["unknown"][0])
    root = ET.parse(out / "learning_ana.svg").getroot()
    assert root.tag.endswith("svg")
    assert len(root.findall(".//{http://www.w3.org/2000/svg}path")) > 20
    first = (out / "learning_ana.svg").read_bytes()
    write_plots([s for s in curves if s.operator == "ana"], out)
    assert (out / "learning_ana.svg").read_bytes() == first   # no date: reruns are equal


def test_safe_file_names() -> None:
    assert safe_name("Op 1/left") == "Op_1_left"
    assert safe_name("../..") == "operator"
