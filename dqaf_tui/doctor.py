"""``dqaf-tui doctor``: is this station ready? Model server, models, paths.

``run_doctor(host, vlm_model, llm_model, paths)`` checks, without changing anything:

1. the model server answers (``/api/version``) and its version;
2. the VLM and the feedback model are on the server (``/api/tags``), the VLM takes
   images (``/api/show`` capabilities);
3. a tiny chat round trip per model answers within the timeout (its time includes the
   model load when the model was not in memory yet);
4. every recordings folder is readable, the state folder is writable (or can be created).

A model server that is not on this machine gets a warning line (``WARN``: camera
frames and assessments would leave the station); it does not change the exit status.
A ``host`` that cannot be a server address is a :class:`~dqaf_tui.errors.UsageError`.

``DoctorReport.exit_code`` is 0 when everything is usable, 1 otherwise; its message
says that the embedded backends (kinematic progress, template feedback) will be used
when the model stages are not usable. ``print_report`` shows it with rich.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pydantic import BaseModel, ConfigDict

from dqaf_tui.errors import UsageError
from dqaf_tui.llm.client import LlmError, OllamaClient
from dqaf_tui.llm.config import DEFAULT_VLM, HostError, OllamaSettings, remote_warning
from dqaf_tui.llm.health import check_health

EMBEDDED = "the embedded backends (kinematic progress, template feedback) will be used"


class _Pong(BaseModel):
    model_config = ConfigDict(extra="forbid")
    ok: bool


@dataclass
class DoctorPaths:
    """Folders the station uses: recordings (read) and the state folder (write)."""

    recordings: list[Path] = field(default_factory=list)
    state: Path | None = None


@dataclass
class Check:
    """One line of the report; ``area`` is ``models`` or ``paths``; ``warn``: usable,
    but the operator should know (shown as WARN)."""

    name: str
    ok: bool
    detail: str
    area: str = "models"
    warn: bool = False


@dataclass
class DoctorReport:
    host: str
    checks: list[Check] = field(default_factory=list)

    @property
    def models_ok(self) -> bool:
        return all(c.ok for c in self.checks if c.area == "models")

    @property
    def paths_ok(self) -> bool:
        return all(c.ok for c in self.checks if c.area == "paths")

    @property
    def exit_code(self) -> int:
        return 0 if self.models_ok and self.paths_ok else 1

    @property
    def message(self) -> str:
        parts = []
        if self.models_ok:
            parts.append("Model server and models are usable.")
        else:
            parts.append(f"The model stages are not usable: {EMBEDDED}.")
        if not self.paths_ok:
            parts.append("Some folders are not usable (see above).")
        return " ".join(parts)


def _round_trip(client: OllamaClient, model: str) -> Check:
    msgs = [{"role": "user", "content": 'Reply with the JSON object {"ok": true}.'}]
    try:
        _, rec = client.chat_structured(model, msgs, _Pong, label="doctor")
    except LlmError as e:
        return Check(f"chat {model}", False, str(e))
    load = f", of which model load {rec.load_ms / 1000:.1f} s" if rec.load_ms >= 100 else ""
    return Check(f"chat {model}", True, f"answered in {rec.wall_ms / 1000:.2f} s{load}")


def _model_checks(settings: OllamaSettings, report: DoctorReport) -> None:
    remote = remote_warning(settings.base_url)
    if remote:
        report.checks.append(Check("server location", True, remote[0].upper() + remote[1:],
                                   warn=True))
    health = check_health(settings)
    if not health.reachable:
        report.checks.append(Check("server", False, f"{health.host}: {health.error}"))
        return
    report.checks.append(Check("server", True, f"{health.host}, Ollama {health.version}"))
    usable = []
    for name, vision in ((settings.vlm_model, True), (settings.feedback_model, False)):
        if any(c.name == f"model {name}" for c in report.checks):
            continue
        why = health.why_not(name, vision=vision)
        m = health.models.get(name)
        caps = ", ".join(m.capabilities) if m and m.capabilities else "none reported"
        report.checks.append(Check(f"model {name}", not why,
                                   why or f"present ({m.tag if m else name}; {caps})"))
        if health.llm_usable(name):
            usable.append(name)
    client = OllamaClient(settings.model_copy(update={"retries": 0, "answer_attempts": 1,
                                                      "num_predict": 32}))
    try:
        for name in usable:
            report.checks.append(_round_trip(client, name))
    finally:
        client.close()


def _readable(path: Path) -> Check:
    name = f"recordings {path}"
    if not path.is_dir():
        return Check(name, False, "no such folder", "paths")
    try:
        n = sum(1 for _ in os.scandir(path))
    except OSError as e:
        return Check(name, False, f"cannot be listed ({e.strerror or e})", "paths")
    return Check(name, True, f"readable, {n} entries", "paths")


def _writable(path: Path) -> Check:
    name = f"state {path}"
    target = path
    while not target.exists() and target != target.parent:
        target = target.parent
    if not target.is_dir():
        return Check(name, False, f"{target} is not a folder", "paths")
    try:
        with tempfile.NamedTemporaryFile(dir=target, prefix=".dqaf-doctor-"):
            pass
    except OSError as e:
        return Check(name, False, f"{target} is not writable ({e.strerror or e})", "paths")
    how = "writable" if target == path else f"will be created (in {target})"
    return Check(name, True, how, "paths")


def run_doctor(host: str | None, vlm_model: str | None, llm_model: str | None,
               paths: DoctorPaths | Sequence[Path] | None = None, *,
               settings: OllamaSettings | None = None) -> DoctorReport:
    """Check the station (module docstring); ``paths`` may be a list of recordings
    folders or a :class:`DoctorPaths`. Never raises for an unusable station."""
    base = settings or OllamaSettings()
    update: dict[str, object] = {"vlm_model": vlm_model or base.vlm_model or DEFAULT_VLM}
    if host:
        update["host"] = host
    if llm_model:
        update["llm_model"] = llm_model
    s = base.model_copy(update=update)
    try:
        host_url = s.base_url
    except HostError as e:
        raise UsageError(f"--ollama-host: {e}" if host else str(e)) from None
    report = DoctorReport(host=host_url)
    _model_checks(s, report)
    p = paths if isinstance(paths, DoctorPaths) else DoctorPaths(list(paths or []))
    report.checks += [_readable(Path(r)) for r in p.recordings]
    if p.state is not None:
        report.checks.append(_writable(Path(p.state)))
    return report


def print_report(report: DoctorReport, console: object | None = None) -> None:
    """The report as a rich table, then the message."""
    from rich.console import Console
    from rich.table import Table

    out = console if isinstance(console, Console) else Console()
    table = Table(title=f"dqaf-tui doctor ({report.host})")
    table.add_column("check")
    table.add_column("status")
    table.add_column("detail", overflow="fold")
    for c in report.checks:
        status = "[red]FAIL[/]" if not c.ok else "[yellow]WARN[/]" if c.warn else "[green]ok[/]"
        table.add_row(c.name, status, c.detail)
    out.print(table)
    out.print(("[green]" if report.exit_code == 0 else "[yellow]") + report.message + "[/]")


def doctor(host: str | None = None, vlm_model: str | None = None, llm_model: str | None = None,
           paths: DoctorPaths | Sequence[Path] | None = None,
           settings: OllamaSettings | None = None, console: object | None = None) -> int:
    """Run, print, and return the exit status (what the CLI's ``doctor`` calls)."""
    report = run_doctor(host, vlm_model, llm_model, paths, settings=settings)
    print_report(report, console)
    return report.exit_code
