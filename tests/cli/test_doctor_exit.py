"""``dqaf-tui doctor``'s exit status through the CLI: the documented offline mode (no
model server, or ``--no-vlm``) is a usable station (0, the embedded backends named);
only real problems are not (an unreadable folder, a server that answers without the
models)."""

from __future__ import annotations

from pathlib import Path

import pytest
from ollama_server import FakeOllama, closed_port

from dqaf_tui.cli import main


def test_offline_station_exits_0_naming_the_embedded_backends(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    host = f"127.0.0.1:{closed_port()}"
    assert main(["doctor", str(tmp_path), "--ollama-host", host]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "kinematic progress, template feedback" in out and "FAIL" in out
    assert main(["doctor", str(tmp_path), "--ollama-host", host, "--no-vlm"]) == 0


def test_real_problems_exit_1(tmp_path: Path) -> None:
    host = f"127.0.0.1:{closed_port()}"
    assert main(["doctor", str(tmp_path / "missing"), "--ollama-host", host]) == 1
    with FakeOllama() as server:  # it answers, but holds no model
        server.models = {}
        assert main(["doctor", str(tmp_path), "--ollama-host", server.host]) == 1
        assert main(["doctor", str(tmp_path), "--ollama-host", server.host,
                     "--no-vlm"]) == 0
