"""The keyboard map: viser commands with hotkeys (also in its Ctrl+K palette), listed in the Help tab."""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

import viser

from .. import intents as it
from .wiring import Wiring

# (label, key, modifier, the words in Help, the intent); no W/A/S/D/Q/E or arrows: they move the camera
KEYS: tuple[tuple[str, str, str | None, str, Callable[[], Any]], ...] = (
    ("Play / pause", "space", None, "Space", it.TogglePlay),
    ("Undo", "Z", "cmd/ctrl", "Ctrl+Z (⌘Z)", it.Undo),
    ("Redo", "Z", "cmd/ctrl+shift", "Ctrl+Shift+Z (⌘⇧Z)", it.Redo),
)


def keys_markdown() -> str:
    """The keyboard map as a markdown list, for the Help tab."""
    return "#### Keyboard\n" + "\n".join(f"- **{words}**: {label.lower()}" for label, _, _, words, _ in KEYS) + \
        "\n- **Ctrl+K**: every command by name"


class KeyMap:
    """Handles: commands (one per KEYS entry)."""

    def __init__(self, gui: viser.GuiApi, wiring: Wiring):
        self.commands: list[Any] = []
        for label, key, modifier, _, make in KEYS:
            h = gui.add_command(label, hotkey=key, modifier=modifier)  # type: ignore[arg-type]
            h.on_trigger(wiring.callback(_ignoring_event(make)))
            self.commands.append(h)


def _ignoring_event(make: Callable[[], Any]) -> Callable[[Any], Any]:
    return lambda ev: make()
