"""The backends' protocol tests that the pipeline makes per episode."""

from __future__ import annotations

from dqaf_tui.analysis.backends import Attributed, is_attributed, log_of, served_by
from dqaf_tui.analysis.feedback import TemplateFeedback


class _Log:
    def notes(self, key: str) -> list[str]:
        return [f"note of {key}"]


class _Wrapper:
    name = "wrapped"

    def __init__(self) -> None:
        self._log = _Log()

    @property
    def log(self) -> _Log:
        return self._log

    def name_for(self, key: object) -> str:
        return f"served {key}"


class _LogOnly:
    log = _Log()


def test_is_attributed_agrees_with_the_runtime_protocol_check() -> None:
    for backend in (_Wrapper(), _LogOnly(), TemplateFeedback(), object(), None):
        assert is_attributed(backend) == isinstance(backend, Attributed), backend


def test_log_and_attribution_of_a_wrapper_and_of_a_plain_backend() -> None:
    w = _Wrapper()
    log = log_of(w)
    assert log is not None and log.notes("e1") == ["note of e1"]
    assert served_by(w, "e1", "default") == "served e1"
    assert log_of(TemplateFeedback()) is None
    assert served_by(TemplateFeedback(), "e1", "template") == "template"
    assert served_by(_LogOnly(), "e1", "plain") == "plain"  # no name_for: not attributed
