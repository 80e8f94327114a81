"""How a panel's widgets reach the session: a callback posts an intent, and never raises."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..intents import Intent, ShowAgain


def _anyone(client: Any) -> bool:
    return True


@dataclass(frozen=True)
class Wiring:
    """post: hand an intent to the session's worker; report: log a failure in a callback; allowed: whether a
    client (tab) may change the session (in a lecture only the lecturer's tabs may: another tab's change of a
    shared widget is refused and the design shown again)."""
    post: Callable[[Intent], None]
    report: Callable[[str, BaseException], None]
    allowed: Callable[[Any], bool] = _anyone

    def callback(self, make: Callable[[Any], Intent | None]) -> Callable[[Any], Any]:
        """A viser callback that posts make(event) for the user's events (None: nothing to post)."""
        async def cb(ev: Any) -> None:
            if ev.client is None:        # a change the server made itself
                return
            if not self.allowed(ev.client):
                self.post(ShowAgain())
                return
            try:
                intent = make(ev)
            except Exception as e:
                self.report("handling a GUI event", e)
                return
            if intent is not None:
                self.post(intent)
        return cb

    def on_click(self, handle: Any, make: Callable[[Any], Intent | None]) -> None:
        """Post make(event) when the handle is clicked."""
        handle.on_click(self.callback(make))

    def on_update(self, handle: Any, make: Callable[[Any], Intent | None]) -> None:
        """Post make(event) when the user changes the handle's value."""
        handle.on_update(self.callback(make))


def set_if_changed(handle: Any, attr: str, value: Any) -> None:
    """Assign a handle's property only when it differs (each assignment is a message to the page)."""
    if getattr(handle, attr) != value:
        setattr(handle, attr, value)
