"""``dqaf-tui doctor`` and the health check, against a loopback Ollama-API server.

The server's answers are scripted: these tests prove what the station check asks,
how it judges the answers (version, models present, vision capability, a chat round
trip, paths) and its exit status, never that a model works.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest
from ollama_server import TEXT, VISION, FakeOllama, Fault, always, closed_port
from rich.console import Console

from dqaf_tui.doctor import EMBEDDED, DoctorPaths, doctor, print_report, run_doctor
from dqaf_tui.llm.config import OllamaSettings
from dqaf_tui.llm.health import check_health, find_tag

FAST = OllamaSettings(backoff_s=0.01, timeout_s=3.0, health_timeout_s=2.0)


@pytest.fixture
def server() -> Iterator[FakeOllama]:
    with FakeOllama() as s:
        yield s


def names(report: object) -> dict[str, bool]:
    return {c.name: c.ok for c in report.checks}  # type: ignore[attr-defined]


def test_everything_usable(server: FakeOllama, tmp_path: Path) -> None:
    paths = DoctorPaths([tmp_path], tmp_path / "state")
    report = run_doctor(server.url, "vlm-test", "llm-test", paths, settings=FAST)
    assert names(report) == {
        "server": True, "model vlm-test": True, "model llm-test": True,
        "chat vlm-test": True, "chat llm-test": True, f"recordings {tmp_path}": True,
        f"state {tmp_path / 'state'}": True}
    assert report.exit_code == 0 and EMBEDDED not in report.message
    assert "Ollama 0.12.6" in report.checks[0].detail
    assert "answered in" in next(c for c in report.checks if c.name == "chat llm-test").detail
    paths_asked = [(r.method, r.path) for r in server.requests]
    assert ("GET", "/api/version") in paths_asked and ("GET", "/api/tags") in paths_asked
    assert [r.body["model"] for r in server.requests if r.path == "/api/show"] == [
        "vlm-test:latest", "llm-test:latest"]
    chats = server.chat_requests()
    assert [c["options"]["num_ctx"] for c in chats] == [16384, 16384]  # no model reload
    assert not (tmp_path / "state").exists()  # the check changes nothing


def test_server_down() -> None:
    report = run_doctor(f"127.0.0.1:{closed_port()}", "vlm-test", "llm-test", [],
                        settings=FAST)
    assert report.exit_code == 1
    assert names(report) == {"server": False}
    assert EMBEDDED in report.message


def test_model_missing_and_no_vision(server: FakeOllama) -> None:
    server.models = {"vlm-test:latest": list(TEXT)}
    report = run_doctor(server.host, "vlm-test", "llm-test", [], settings=FAST)
    checks = names(report)
    assert checks["model vlm-test"] is False and checks["model llm-test"] is False
    assert "does not take images" in report.checks[1].detail
    assert "not on the server" in report.checks[2].detail
    assert report.exit_code == 1 and EMBEDDED in report.message


def test_failing_round_trip(server: FakeOllama) -> None:
    server.fault = always(Fault("status", 500))
    report = run_doctor(server.host, "vlm-test", None, [], settings=FAST)
    assert names(report) == {"server": True, "model vlm-test": True, "chat vlm-test": False}
    assert report.exit_code == 1
    assert len(server.chat_requests()) == 1  # the doctor does not retry


def test_one_model_for_both_stages(server: FakeOllama) -> None:
    report = run_doctor(server.host, "vlm-test", None, [], settings=FAST)
    assert names(report) == {"server": True, "model vlm-test": True, "chat vlm-test": True}
    assert report.exit_code == 0


def test_paths(server: FakeOllama, tmp_path: Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        paths = DoctorPaths([tmp_path / "absent", tmp_path], locked / "state")
        report = run_doctor(server.host, "vlm-test", None, paths, settings=FAST)
        checks = names(report)
        assert checks[f"recordings {tmp_path / 'absent'}"] is False
        assert checks[f"recordings {tmp_path}"] is True
        if os.geteuid() != 0:  # root writes anywhere
            assert checks[f"state {locked / 'state'}"] is False
            assert report.exit_code == 1 and "folders" in report.message
            assert report.models_ok
    finally:
        locked.chmod(0o700)
    (tmp_path / "afile").write_text("x")
    report = run_doctor(server.host, "vlm-test", None,
                        DoctorPaths([], tmp_path / "afile" / "state"), settings=FAST)
    assert report.checks[-1].ok is False and "not a folder" in report.checks[-1].detail
    assert report.exit_code == 1 and report.models_ok


def test_printed_report_and_exit_status(server: FakeOllama) -> None:
    console = Console(record=True, width=120)
    assert doctor(f"127.0.0.1:{closed_port()}", "vlm-test", None, [], FAST, console) == 1
    text = console.export_text()
    assert "dqaf-tui doctor" in text and "FAIL" in text and "embedded backends" in text
    console = Console(record=True, width=120)
    print_report(run_doctor(server.host, "vlm-test", None, [], settings=FAST), console)
    assert "usable" in console.export_text()


def test_health_report(server: FakeOllama) -> None:
    server.models = {"vlm-test:latest": list(VISION), "other:7b": list(TEXT)}
    s = FAST.model_copy(update={"host": server.host, "vlm_model": "vlm-test",
                                "llm_model": "other:7b"})
    h = check_health(s)
    assert h.reachable and h.version == "0.12.6"
    assert h.vlm_usable("vlm-test") and not h.vlm_usable("other:7b")
    assert h.llm_usable("other:7b") and h.models["vlm-test"].tag == "vlm-test:latest"
    assert h.why_not("vlm-test", vision=True) == ""
    assert "does not take images" in h.why_not("other:7b", vision=True)
    assert find_tag("other", ["other:7b"]) is None and find_tag("x", ["x:latest"]) == "x:latest"


def test_health_never_hangs() -> None:
    slow = FakeOllama(fault=always(Fault("sleep", seconds=5.0)))
    with slow:
        s = FAST.model_copy(update={"host": slow.host, "health_timeout_s": 0.3})
        h = check_health(s)
        assert h.reachable  # /api/version, /api/tags and /api/show do not sleep
        report = run_doctor(slow.host, "vlm-test", None, [],
                            settings=s.model_copy(update={"timeout_s": 0.3}))
        assert names(report)["chat vlm-test"] is False
        assert "timeout" in report.checks[-1].detail
