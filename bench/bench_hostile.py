"""Figures of the fault probe's file and process scenarios, measured on real processes.

    python bench/bench_hostile.py [--code DIR] [--skip-slow]

``--code DIR`` runs another checkout of the package (e.g. an older commit exported with
``git archive``) to compare. Prints, one line each:

- ``analyze`` of a folder whose data.json is 2 GB (a sparse file): seconds and peak
  memory (max RSS of the process);
- ``watch --headless --exit-when-idle 1`` of three sample episodes beside that folder:
  seconds until it exits, its peak memory, and what it said of the big one;
- the live reader following an unterminated string that grows by 10 MB every 0.1 s to
  200 MB: peak memory and the problem it reports;
- ``export --accepted`` after ``mv D/task "D/task renamed"``: episodes listed (of 3
  accepted) and assessments made by that export;
- two ``watch`` on one state folder: the second's exit status and the assessments both
  made of 3 episodes.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SAMPLE = ROOT / "sample_episodes" / "pick_can"
HEADER = '{"info": {"image": {"fps": 30}}, "text": {}, "data": [\n'


def run(code: Path, argv: list[str], timeout: float = 600.0) -> tuple[int, str, str, float, float]:
    """(status, stdout, stderr, seconds, peak MB) of ``python -m dqaf_tui argv``."""
    env = {**os.environ, "PYTHONPATH": str(code)}
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "dqaf_tui", *argv], env=env, cwd=code,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            errors="backslashreplace")
    out, err = proc.communicate(timeout=timeout)
    seconds = time.monotonic() - t0
    peak = _peak_mb(proc.pid)
    return proc.returncode, out, err, seconds, peak


_PEAKS: dict[int, float] = {}


def _peak_mb(pid: int) -> float:
    return _PEAKS.get(pid, float("nan"))


def _reaping_popen() -> None:
    """Make Popen reap its children with wait4, keeping their max RSS."""
    original = subprocess.Popen._try_wait  # type: ignore[attr-defined]

    def try_wait(self: subprocess.Popen[str], wait_flags: int) -> tuple[int, int]:
        try:
            pid, status, usage = os.wait4(self.pid, wait_flags)
        except ChildProcessError:
            return original(self, wait_flags)
        if pid:
            _PEAKS[pid] = usage.ru_maxrss / 1024
        return pid, status

    subprocess.Popen._try_wait = try_wait  # type: ignore[attr-defined]


def tree(base: Path, n: int = 3) -> Path:
    root = base / "D" / "task"
    root.mkdir(parents=True)
    for i in range(1, n + 1):
        shutil.copytree(SAMPLE / f"episode_000{i}", root / f"episode_000{i}")
    shutil.copy2(SAMPLE / "task.toml", root / "task.toml")
    return root.parent


def big(folder: Path) -> None:
    folder.mkdir(parents=True)
    (folder / "data.json").write_text(HEADER)
    os.truncate(folder / "data.json", 2 * 10**9)


def probe_2gb(code: Path, base: Path) -> None:
    big(base / "big" / "episode_0001")
    status, out, err, s, mb = run(code, ["analyze", str(base / "big"), "--json", "--no-vlm"])
    said = (json.loads(out.splitlines()[0]).get("error", "") if out.strip() else err.strip())
    print(f"analyze, 2 GB data.json: {s:.1f} s, peak {mb:.0f} MB, exit {status}: {said[:110]}")
    d = tree(base / "w")
    big(d / "task" / "episode_0009")
    status, out, err, s, mb = run(code, ["watch", str(d), "--headless", "--no-vlm",
                                         "--exit-when-idle", "1", "--quiet-seconds", "1"])
    events = [json.loads(line) for line in out.splitlines() if line.strip()]
    assessed = sum(e["event"] == "assessed" for e in events)
    failed = [e.get("reason", "") for e in events
              if e["event"] == "state" and e.get("state") == "failed"]
    print(f"watch, 3 episodes + a 2 GB data.json: {s:.1f} s to idle, peak {mb:.0f} MB, "
          f"{assessed} assessed, big one: {(failed or ['?'])[0][-90:]}")


GROW = r"""
import resource, sys, time
from pathlib import Path
from dqaf_tui.sources.unitree_json import UnitreeLiveReader
folder = Path(sys.argv[1])
reader = UnitreeLiveReader(folder)
reader.poll()
with open(folder / "data.json", "a") as f:
    f.write('{"idx": 0, "note": "')
    for _ in range(20):
        f.write("x" * 10_000_000)
        f.flush()
        reader.poll()
        time.sleep(0.1)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
print("; ".join(reader.tail.problems)[:120])
"""


def probe_growing(code: Path, base: Path) -> None:
    folder = base / "grow" / "episode_0001"
    folder.mkdir(parents=True)
    (folder / "data.json").write_text(HEADER)
    env = {**os.environ, "PYTHONPATH": str(code)}
    out = subprocess.run([sys.executable, "-c", GROW, str(folder)], env=env, cwd=code,
                         capture_output=True, text=True, timeout=600)
    lines = out.stdout.splitlines()
    if out.returncode or len(lines) < 2:
        print(f"growing string: failed ({out.stderr.strip()[-200:]})")
        return
    print(f"live reader, an unterminated string growing to 200 MB: peak "
          f"{float(lines[0]):.0f} MB; {lines[1] or 'no problem reported'}")


def _assessments(state: Path) -> int:
    with sqlite3.connect(state / "state.db") as conn:
        return int(conn.execute("SELECT count(*) FROM assessments").fetchone()[0])


def probe_rename(code: Path, base: Path) -> None:
    d = tree(base / "r")
    run(code, ["export", str(d), "--no-vlm"])
    with sqlite3.connect(d / ".dqaf" / "state.db") as conn:
        ids = [row[0] for row in conn.execute("SELECT id FROM episodes")]
        for i in ids:
            conn.execute("INSERT INTO decisions (episode_id, action, operator, time, "
                         "feedback_shown) VALUES (?, 'accept', 'ana', "
                         "'2026-01-01T00:00:00.000000+00:00', 0)", (i,))
    before = _assessments(d / ".dqaf")
    (d / "task").rename(d / "task renamed")
    _, out, _, s, _ = run(code, ["export", str(d), "--accepted", "--no-vlm"])
    listed = len([line for line in out.splitlines() if line.strip()])
    print(f"export --accepted after renaming the task folder: {listed} of {len(ids)} "
          f"accepted listed, {_assessments(d / '.dqaf') - before} assessments made, {s:.1f} s")


def probe_two_watchers(code: Path, base: Path) -> None:
    d = tree(base / "two")
    state = base / "two-state"
    argv = ["watch", str(d), "--headless", "--no-vlm", "--exit-when-idle", "2",
            "--state-dir", str(state)]
    env = {**os.environ, "PYTHONPATH": str(code)}
    first = subprocess.Popen([sys.executable, "-m", "dqaf_tui", *argv], env=env, cwd=code,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    status, _, err, _, _ = run(code, argv)
    first.communicate(timeout=600)
    print(f"two watchers on one state folder: second exits {status} "
          f"({err.strip().splitlines()[-1][:100] if err.strip() else 'no message'}); "
          f"{_assessments(state)} assessments of 3 episodes")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--code", type=Path, default=ROOT, help="checkout to run")
    parser.add_argument("--skip-slow", action="store_true",
                        help="leave out the 2 GB probes (a minute on older code)")
    args = parser.parse_args()
    _reaping_popen()
    print(f"code: {args.code}")
    with tempfile.TemporaryDirectory(prefix="dqaf-hostile-") as tmp:
        base = Path(tmp)
        if not args.skip_slow:
            probe_2gb(args.code.resolve(), base)
        probe_growing(args.code.resolve(), base)
        probe_rename(args.code.resolve(), base)
        probe_two_watchers(args.code.resolve(), base)


if __name__ == "__main__":
    main()
