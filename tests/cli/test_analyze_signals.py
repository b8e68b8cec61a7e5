"""``dqaf-tui analyze --out`` stopped from outside: SIGKILL leaves no worker process
alive, SIGTERM stops it as SIGINT does (exit status 130: the chunks not started are
cancelled, the workers end), and no ``.json`` in the output folder is ever torn.

Each test runs the real program in a subprocess, with two forked workers, on the
sample task folder linked several times into tmp_path (hard links: the recordings are
never written), and reads /proc for the processes it left.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from waiting import wait_for

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sample_episodes" / "pick_can"
COPIES = 8  # 8 x 13 episodes: a few seconds of work for two workers

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="reads /proc; forked workers are Linux-only")


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``COPIES`` task folders, each the sample's (its task.toml and experts too)."""
    root = tmp_path_factory.mktemp("signals")
    for i in range(COPIES):
        shutil.copytree(SAMPLE, root / f"pick_{i}", copy_function=os.link)
    return root


def _stat(pid: int) -> tuple[str, int, int] | None:
    """(state, parent pid, start time) of a process from /proc, None when gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()
    return fields[0], int(fields[1]), int(fields[19])


def children(pid: int) -> dict[int, int]:
    """The live child processes of ``pid``: pid -> start time (which tells a reused pid)."""
    out = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            st = _stat(int(entry.name))
            if st is not None and st[1] == pid and st[0] != "Z":
                out[int(entry.name)] = st[2]
    return out


def alive(procs: dict[int, int]) -> list[int]:
    """Those of ``procs`` still running (not gone, not a zombie, not a reused pid)."""
    left = []
    for pid, start in procs.items():
        st = _stat(pid)
        if st is not None and st[0] != "Z" and st[2] == start:
            left.append(pid)
    return left


def start(tree: Path, out: Path, *prefix: str) -> subprocess.Popen[bytes]:
    """The program on every task folder of ``tree``; its stderr goes to ``out``'s
    sibling ``stderr.txt`` (a file, not a pipe: a worker left alive would hold a pipe
    open, and reading it would wait for that worker)."""
    argv = [*prefix, "analyze", *sorted(map(str, tree.iterdir())), "--no-vlm", "--jobs", "2",
            "--json", "--out", str(out)]
    with (out.parent / "stderr.txt").open("wb") as err:
        return subprocess.Popen([sys.executable, *argv], stdout=subprocess.DEVNULL,
                                stderr=err, cwd=ROOT)


def stderr_of(out: Path) -> str:
    return (out.parent / "stderr.txt").read_text(errors="replace")


def program() -> tuple[str, ...]:
    return ("-c", "import sys; from dqaf_tui.cli import program; sys.argv[0] = 'dqaf-tui'; "
                  "program()")


def running_with_workers(proc: subprocess.Popen[bytes], out: Path) -> dict[int, int]:
    """Wait until ``proc`` has its two workers and has written a first report; its
    workers. The run must still be going then (else the test would prove nothing)."""
    assert wait_for(lambda: len(children(proc.pid)) >= 2 and any(out.glob("*.json")),
                    timeout=60), "analyze never started its workers and wrote a report"
    workers = children(proc.pid)
    assert proc.poll() is None, "analyze finished before it could be stopped"
    return workers


def reap(procs: dict[int, int]) -> None:
    """Kill what is left of ``procs`` (a failing test must not leave workers behind)."""
    for pid in alive(procs):
        os.kill(pid, signal.SIGKILL)


def assert_whole(out: Path) -> int:
    """Every ``*.json`` in ``out`` is a whole report; how many there are."""
    files = sorted(out.glob("*.json"))
    for f in files:
        doc = json.loads(f.read_bytes())  # a torn file raises here
        assert doc["episode"]["id"], f
    return len(files)


def test_sigkill_leaves_no_worker_alive(tree: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = start(tree, out, *program())
    workers = running_with_workers(proc, out)
    proc.kill()
    proc.wait(10)
    try:
        assert wait_for(lambda: not alive(workers), timeout=10), \
            f"workers {alive(workers)} outlived their killed parent"
    finally:
        reap(workers)
    assert_whole(out)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_sigterm_stops_like_sigint(tree: Path, tmp_path: Path, sig: signal.Signals) -> None:
    out = tmp_path / "out"
    proc = start(tree, out, *program())
    workers = running_with_workers(proc, out)
    proc.send_signal(sig)
    proc.wait(120)  # the workers end their chunks (a few seconds on an idle machine)
    left = alive(workers)
    reap(workers)
    err = stderr_of(out)
    assert proc.returncode == 130, (proc.returncode, err)
    assert err.strip().splitlines()[-1] == "dqaf-tui: interrupted"
    assert "Traceback" not in err
    assert not left, "workers outlived the interrupted run"
    n = assert_whole(out)
    assert 0 < n < COPIES * 13, "the run was not stopped part-way"
    assert not [p for p in out.iterdir() if p.suffix == ".tmp"], "a temporary file was left"


#: Run as the program, but killed in the middle of writing its 3rd file in the output
#: folder: as it opens it, the largest file it may write becomes 4 KiB (a report is
#: 9-12 KiB) and exceeding it kills the process (SIGXFSZ, which Python ignores unless
#: told otherwise): the kernel writes the first 4 KiB, then kills it at the next write.
KILL_MID_WRITE = """
import os, resource, signal, sys
out = os.path.realpath(sys.argv[1]); del sys.argv[1]
signal.signal(signal.SIGXFSZ, signal.SIG_DFL)
seen = []
def hook(event, args):
    if event != "open" or not isinstance(args[0], (str, bytes, os.PathLike)):
        return
    mode, flags = args[1], args[2]
    writing = (mode is not None and any(c in mode for c in "wax+")) or \\
        (mode is None and flags & (os.O_WRONLY | os.O_RDWR))
    if writing and os.path.dirname(os.path.realpath(os.fsdecode(args[0]))) == out:
        seen.append(args[0])
        if len(seen) == 3:
            resource.setrlimit(resource.RLIMIT_FSIZE,
                               (4096, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
sys.addaudithook(hook)
from dqaf_tui.cli import program
sys.argv[0] = "dqaf-tui"
program()
"""


def test_killed_while_writing_leaves_no_torn_json(tree: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    proc = start(tree, out, "-c", KILL_MID_WRITE, str(out))
    assert wait_for(lambda: len(children(proc.pid)) >= 2, timeout=60)
    workers = children(proc.pid)
    proc.wait(120)
    try:
        assert proc.returncode == -signal.SIGXFSZ, ("the run was not killed writing",
                                                    stderr_of(out))
        assert assert_whole(out) == 2  # the first two, whole; the third never appears
        assert wait_for(lambda: not alive(workers), timeout=10)  # they died with it
    finally:
        reap(workers)
