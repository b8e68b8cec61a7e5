"""Key bindings of the operator TUI: their ids, default keys, and user remapping.

Every binding the screens declare is built by :func:`binding` from an id in
:data:`DEFAULT_KEYS`, so each has a stable id a user can remap. The remapping lives in
the ``[keys]`` table of the TOML config file in the user's config directory
(:func:`config_path`, e.g. ``~/.config/dqaf-tui/config.toml``)::

    [keys]
    accept = "A"          # one key ...
    redo = "R,ctrl+r"     # ... or several, comma-separated
    help = "f1"

:func:`load_keymap` reads it; the app applies it with ``App.set_keymap``. Unknown ids and
values that are not strings are reported back as problems (shown to the operator as a
notification) instead of being ignored silently or stopping the program. A remap
that puts a key on a binding while another binding keeps it (``accept = "r"`` with
Redo still on ``r``) is refused with a problem naming both: the key would silently
stop doing what it did. Swapping keys (``accept = "r"`` and ``redo = "a"``) is fine.
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from textual.binding import Binding

APP_NAME = "dqaf-tui"
CONFIG_ENV = "DQAF_TUI_CONFIG"

ACCEPT = "accept"
REDO = "redo"
UNDO = "undo"
NEXT = "next"
PREVIOUS = "previous"
OPEN = "open"
OPEN_LATEST = "open_latest"
BACK = "back"
HELP = "help"
FILTER = "filter"
SORT = "sort"
QUIT = "quit"
PALETTE = "palette"
OPERATOR_PROGRESS = "operator_progress"

DEFAULT_KEYS: dict[str, str] = {
    ACCEPT: "a",
    REDO: "r",
    UNDO: "u",
    NEXT: "n",
    PREVIOUS: "p",
    OPEN: "enter",
    OPEN_LATEST: "l",
    BACK: "escape",
    HELP: "f1,question_mark",
    FILTER: "slash",
    SORT: "s",
    QUIT: "q,ctrl+q",
    PALETTE: "ctrl+p",
    OPERATOR_PROGRESS: "o",
}
"""Binding id -> default key string (Textual key names, comma-separated)."""


def binding(binding_id: str, action: str, description: str, *, show: bool = True,
            priority: bool = False) -> Binding:
    """The Binding with id ``binding_id`` and its default key from :data:`DEFAULT_KEYS`."""
    return Binding(DEFAULT_KEYS[binding_id], action, description, show=show,
                   priority=priority, id=binding_id)


def config_path() -> Path:
    """The user's config file: ``$DQAF_TUI_CONFIG`` if set, else ``config.toml`` in the
    platform's user config directory for ``dqaf-tui``."""
    override = os.environ.get(CONFIG_ENV)
    if override:
        return Path(override)
    from platformdirs import user_config_path

    return user_config_path(APP_NAME) / "config.toml"


@dataclass
class LoadedKeymap:
    """The remapping read from a config file and what was wrong with it."""

    keys: dict[str, str] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)


def parse_keymap(table: object, source: str = "config") -> LoadedKeymap:
    """Validate a ``[keys]`` table: known ids mapped to non-empty key strings."""
    out = LoadedKeymap()
    if not isinstance(table, dict):
        out.problems.append(f"{source}: [keys] must be a table of id = \"key\"")
        return out
    for binding_id, keys in table.items():
        if binding_id not in DEFAULT_KEYS:
            known = ", ".join(sorted(DEFAULT_KEYS))
            out.problems.append(f"{source}: unknown key binding id {binding_id!r} "
                                f"(known: {known})")
        elif not isinstance(keys, str) or not keys.strip():
            out.problems.append(f"{source}: keys.{binding_id} must be a non-empty string")
        else:
            out.keys[binding_id] = ",".join(k.strip() for k in keys.split(",") if k.strip())
    _refuse_conflicts(out, source)
    return out


def _key_set(keys: str) -> set[str]:
    return {k.strip() for k in keys.split(",") if k.strip()}


def _refuse_conflicts(loaded: LoadedKeymap, source: str) -> None:
    """Drop each remap that gives a binding a key another binding has in the resulting
    keymap (defaults overridden by the remaps), with a problem naming both bindings.
    One at a time, in file order: dropping a remap restores its default keys, which
    may in turn collide with a later remap."""
    while True:
        final = {i: _key_set(loaded.keys.get(i, keys)) for i, keys in DEFAULT_KEYS.items()}
        clash = next(((i, k, other) for i in loaded.keys for k in sorted(final[i])
                      for other in DEFAULT_KEYS if other != i and k in final[other]), None)
        if clash is None:
            return
        binding_id, key, other = clash
        del loaded.keys[binding_id]
        loaded.problems.append(
            f"{source}: keys.{binding_id} = {key!r} refused: {key!r} is the key of "
            f"{other}, which would lose it; {binding_id} keeps "
            f"{DEFAULT_KEYS[binding_id]!r} (remap {other} too to swap them)")


def load_keymap(path: Path | None = None) -> LoadedKeymap:
    """Read the ``[keys]`` table of ``path`` (default :func:`config_path`). A missing
    file or a file without ``[keys]`` is no remapping; an unreadable file is a problem."""
    path = config_path() if path is None else path
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return LoadedKeymap()
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        return LoadedKeymap(problems=[f"{path}: cannot be read ({exc})"])
    if "keys" not in doc:
        return LoadedKeymap()
    return parse_keymap(doc["keys"], str(path))
