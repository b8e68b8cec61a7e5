"""The model server's address: a bad one is a one-line usage error, a remote one is said.

"Remote" here is the loopback Ollama server bound to another address of this machine
(no packet leaves it): the program cannot tell it from a server on another machine,
and must warn that camera frames would leave the station.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from ollama_server import FakeOllama, other_local_address

from dqaf_tui.analysis.pipeline import Backends
from dqaf_tui.cli import main
from dqaf_tui.doctor import run_doctor
from dqaf_tui.errors import UsageError
from dqaf_tui.llm.config import OllamaSettings, is_local
from dqaf_tui.llm.health import check_health
from dqaf_tui.llm.selection import select_model_backends
from dqaf_tui.session import ModelOptions, describe_backends
from dqaf_tui.task import Task

SAMPLES = Path(__file__).resolve().parents[2] / "sample_episodes" / "pick_can"
BAD = ["127.0.0.1:180912", "http://[::1", "ftp://station:11434", "10.0.0.5:0"]


@pytest.mark.parametrize("host", BAD)
@pytest.mark.parametrize("command", [["analyze", str(SAMPLES / "episode_0001")],
                                     ["watch", str(SAMPLES), "--headless"], ["doctor"]])
def test_a_bad_ollama_host_is_a_one_line_usage_error(
        command: list[str], host: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*command, "--ollama-host", host]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("dqaf-tui: error: --ollama-host: model server address")


def test_a_bad_ollama_host_environment_variable_is_named(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("OLLAMA_HOST", "http://[::1")
    assert main(["analyze", str(SAMPLES / "episode_0001")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "$OLLAMA_HOST" in err and "IPv6" in err
    # without models it is never read
    assert main(["analyze", str(SAMPLES / "episode_0001"), "--no-vlm"]) in (0, 1)
    assert "OLLAMA_HOST" not in capsys.readouterr().err
    with pytest.raises(UsageError):
        ModelOptions(enabled=True)


@pytest.mark.parametrize(("url", "local"), [
    ("http://127.0.0.1:11434", True), ("http://127.8.9.1:1", True), ("http://[::1]:1", True),
    ("http://localhost:11434", True), ("http://0.0.0.0:11434", True),
    ("http://10.0.0.5:11434", False), ("http://gpu-box:11434", False),
    ("https://models.example.org:443", False), ("http://[fd00::5]:11434", False)])
def test_what_counts_as_this_machine(url: str, local: bool) -> None:
    assert is_local(url) is local


def test_the_status_line_warns_of_a_remote_server_and_not_of_a_local_one() -> None:
    remote = describe_backends(Backends(), True, "http://10.0.0.5:11434")
    assert "REMOTE model server http://10.0.0.5:11434: frames leave the station" in remote
    assert "REMOTE" not in describe_backends(Backends(), True, "http://127.0.0.1:11434")
    assert "REMOTE" not in describe_backends(Backends(), False, "http://10.0.0.5:11434")


@pytest.fixture
def remote_server() -> FakeOllama:
    addr = other_local_address()
    if addr is None:
        pytest.skip("this machine has no address but loopback")
    with FakeOllama(bind=addr) as server:
        yield server


def test_doctor_and_provenance_warn_of_a_remote_server(remote_server: FakeOllama) -> None:
    report = run_doctor(remote_server.host, "vlm-test", "llm-test")
    (where,) = [c for c in report.checks if c.name == "server location"]
    assert where.warn and where.ok and "not on this machine" in where.detail
    assert report.models_ok  # usable: a warning, not a failure
    settings = OllamaSettings(host=remote_server.host, vlm_model="vlm-test",
                              llm_model="llm-test")
    task = Task(name="pick", plan=["reach", "grasp"])
    chosen = select_model_backends(Backends(), task, ModelOptions(), settings,
                                   check_health(settings))
    assert any("is not on this machine: camera frames" in n for n in chosen.notes)


def test_a_local_server_gets_no_warning() -> None:
    with FakeOllama() as server:
        report = run_doctor(server.host, "vlm-test", "llm-test")
        assert not any(c.warn for c in report.checks)
        settings = OllamaSettings(host=server.host, vlm_model="vlm-test", llm_model="llm-test")
        chosen = select_model_backends(Backends(), Task(name="p", plan=["a"]), ModelOptions(),
                                       settings, check_health(settings))
        assert not any("not on this machine" in n for n in chosen.notes)


def test_the_watcher_says_at_start_that_the_server_is_remote(
        remote_server: FakeOllama, tmp_path: Path) -> None:
    from dqaf_tui.events import BackendsChanged, Event
    from dqaf_tui.session import Session
    from dqaf_tui.watch.engine import Engine

    (tmp_path / "rec").mkdir()
    seen: list[Event] = []
    models = ModelOptions(enabled=True, host=remote_server.host, vlm_model="vlm-test")
    engine = Engine(tmp_path / "rec", Session(models=models), state_dir=tmp_path / "state",
                    on_event=seen.append)
    engine.start()
    engine.stop()
    # at once, before any backend is known; then with the backends named (the folder
    # is empty: they are named at start-up instead of at a first take), still saying it
    statuses = [e.detail for e in seen if isinstance(e, BackendsChanged)]
    assert statuses[0].startswith("starting · ") and len(statuses) == 2
    for status in statuses:
        assert f"REMOTE model server http://{remote_server.host}: frames leave" in status
    assert engine.backends_status == statuses[-1]
