"""``--executor ray``: ``analyze``, ``report`` and ``validate`` on a local Ray give the
reports of the local executor, byte for byte but for the stage timings; without Ray
the option is one line that says how to install it; nothing imports Ray otherwise.

One local Ray (``ray.init(num_cpus=2)``) serves the whole module: the commands find it
initialised, use it and leave it running.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import orjson
import pytest

from dqaf_tui.cli import main
from dqaf_tui.store import Store, default_state_dir

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sample_episodes" / "pick_can"

pytestmark = pytest.mark.slow  # a local Ray starts in about 7 s, its workers import dqaf_tui


@pytest.fixture(scope="module")
def local_ray() -> Iterator[Any]:
    """A local Ray of 2 CPUs for the module (CI installs it with the test extra)."""
    try:
        import ray
    except ImportError:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("ray is part of the test extra: CI must have it")
        pytest.skip("ray is not installed (pip install -e '.[ray]')")
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False,
             logging_level=logging.WARNING)
    try:
        yield ray
    finally:
        ray.shutdown()


def untimed(line: bytes) -> bytes:
    """A report's JSON without its stage timings, the only part a run may change."""
    doc = orjson.loads(line)
    doc.get("provenance", {}).pop("timings_ms", None)
    return orjson.dumps(doc)


def analyze(capsys: pytest.CaptureFixture[str], *argv: str | Path) -> tuple[int, list[bytes]]:
    code = main(["analyze", *map(str, argv), "--json", "--no-vlm"])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, [untimed(x.encode()) for x in out.splitlines() if x.strip()]


def test_analyze_on_ray_is_the_local_run(local_ray: Any, capsys, tmp_path: Path) -> None:
    """13 episodes in 7 chunks of 2 across 2 workers, 4 chunks in flight: the same
    bytes, in input order, and the same --out files."""
    code_l, local = analyze(capsys, SAMPLE, "--jobs", "1", "--out", tmp_path / "local")
    code_r, on_ray = analyze(capsys, SAMPLE, "--executor", "ray", "--out", tmp_path / "ray")
    assert code_l == code_r == 0
    assert len(local) == 13
    assert on_ray == local
    names = sorted(p.name for p in (tmp_path / "local").iterdir())
    assert sorted(p.name for p in (tmp_path / "ray").iterdir()) == names
    for name in names:
        assert untimed((tmp_path / "ray" / name).read_bytes()) == \
            untimed((tmp_path / "local" / name).read_bytes())
    assert local_ray.is_initialized()  # the caller's Ray is left running


def test_analyze_on_ray_real_episodes(local_ray: Any, capsys, real_data_dir: Path) -> None:
    code_l, local = analyze(capsys, real_data_dir, "--episodes", "0-4")
    code_r, on_ray = analyze(capsys, real_data_dir, "--episodes", "0-4", "--executor", "ray")
    assert code_l == code_r == 0
    assert [orjson.loads(x)["episode"]["id"] for x in on_ray] == \
        [f"episode_{i:06d}" for i in range(5)]
    assert on_ray == local


def test_a_bad_episode_fails_alone_on_ray(local_ray: Any, capsys, tmp_path: Path) -> None:
    """One unreadable episode among good ones: its error line, the others' reports."""
    task = tmp_path / "pick"
    shutil.copytree(SAMPLE, task, copy_function=os.link)
    (task / "episode_0004" / "data.json").unlink()
    (task / "episode_0004" / "data.json").write_text("{not json")
    code_l, local = analyze(capsys, task)
    code_r, on_ray = analyze(capsys, task, "--executor", "ray")
    assert code_l == code_r == 1
    assert on_ray == local
    assert [("error" in orjson.loads(x)) for x in on_ray].count(True) == 1


def _stored(tree: Path) -> dict[str, bytes]:
    """The latest stored report of each episode under ``tree``, untimed, with the tree's
    path (where the two runs differ) replaced by ``TREE``."""
    with Store.open(default_state_dir(tree)) as store:
        return {row.key: untimed(orjson.dumps(store.latest_assessment(row.key).report))
                .replace(str(tree).encode(), b"TREE") for row in store.episodes()}


def test_report_and_validate_refresh_on_ray(local_ray: Any, capsys, tmp_path: Path) -> None:
    """The refresh before report/validate: assessed by Ray tasks, stored by the command;
    the same store contents and the same outputs as the local executor's."""
    trees = {}
    for kind in ("local", "ray"):
        trees[kind] = tmp_path / kind / "pick_can"
        shutil.copytree(SAMPLE, trees[kind], copy_function=os.link)
    outputs: dict[str, list[dict[str, Any]]] = {}
    for kind, tree in trees.items():
        docs = []
        for argv in (["validate", str(tree), "--labels", str(tree / "labels.csv")],
                     ["report", str(tree), "--include-experts"]):
            code = main([*argv, "--json", "--no-vlm", "--executor", kind])
            out, err = capsys.readouterr()
            assert code == 0, err
            doc = json.loads(out)
            doc.pop("dir")
            doc.pop("labels", None)
            docs.append(doc)
        outputs[kind] = docs
    assert outputs["ray"] == outputs["local"]
    validated, reported = outputs["ray"]
    assert validated["n_matched"] == 8 and reported["assessed_now"] == 0  # validate did it
    assert reported["episodes"] == 13
    stored = {k: _stored(t) for k, t in trees.items()}
    assert len(stored["ray"]) == 13
    assert stored["ray"] == stored["local"]


@pytest.mark.parametrize("command", ["analyze", "report", "validate"])
def test_without_ray_one_line_says_how_to_install(capsys, monkeypatch, tmp_path: Path,
                                                 command: str) -> None:
    """Before any work (report and validate: even with nothing left to assess)."""
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    tree = tmp_path / "pick_can"
    shutil.copytree(SAMPLE, tree, copy_function=os.link)
    extra = ["--labels", str(tree / "labels.csv")] if command == "validate" else []
    code = main([command, str(tree), *extra, "--no-vlm", "--executor", "ray"])
    out, err = capsys.readouterr()
    assert code == 1 and out == ""
    assert err == "dqaf-tui: error: --executor ray needs Ray, which is not installed: " \
        "pip install -e '.[ray]'\n"
    assert not default_state_dir(tree).exists() or not _stored(tree)


def test_ray_address_needs_the_ray_executor(capsys) -> None:
    code = main(["analyze", str(SAMPLE / "episode_0001"), "--no-vlm", "--ray-address", "auto"])
    assert code == 2
    assert "--ray-address needs --executor ray" in capsys.readouterr().err


def test_an_address_without_a_cluster_is_one_line() -> None:
    """Ray alone would retry such an address for many minutes: refused at once."""
    proc = subprocess.run(
        [sys.executable, "-m", "dqaf_tui", "analyze", str(SAMPLE / "episode_0001"), "--no-vlm",
         "--executor", "ray", "--ray-address", "127.0.0.1:1"],
        capture_output=True, text=True, timeout=120, check=False)
    if "not installed" in proc.stderr:
        pytest.skip("ray is not installed")
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == [
        "dqaf-tui: error: --ray-address 127.0.0.1:1: no Ray cluster answers there "
        "(Connection refused)"]


def test_the_station_never_imports_ray(tmp_path: Path) -> None:
    code = (
        "import sys\n"
        "from dqaf_tui.cli import main\n"
        f"main(['analyze', {str(SAMPLE)!r}, '--no-vlm', '--json'])\n"
        "main(['report', sys.argv[1], '--no-vlm', '--json'])\n"
        "assert 'ray' not in sys.modules, 'ray imported'\n"
        "print('ok', file=sys.stderr)\n")
    tree = tmp_path / "pick_can"
    shutil.copytree(SAMPLE, tree, copy_function=os.link)
    proc = subprocess.run([sys.executable, "-c", code, str(tree)], capture_output=True,
                          text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip().endswith("ok")
