"""Where a class's progress is kept and the secret token of the lecturer's Class view (app.gui.class_view),
as `serve` hands them to each of its processes."""
from __future__ import annotations

import secrets
from dataclasses import dataclass, field
from pathlib import Path

PATH = "/class-"          # the Class view's websocket path starts so; the token follows


@dataclass(frozen=True)
class ClassSetup:
    """Where the class's progress is kept (db: the SQLite file) and the Class view's secret token; one for
    every process of a `serve` (picklable: it is handed to `--processes` children)."""
    db: Path
    token: str = field(default_factory=lambda: secrets.token_urlsafe(12))

    @property
    def path(self) -> str:
        """The Class view's websocket path."""
        return PATH + self.token

    def url(self, url: str) -> str:
        """The Class view's address for the designer at url ('http://host:port/')."""
        ws = url.replace("http://", "ws://", 1).rstrip("/")
        return f"{url}?websocket={ws}{self.path}"

    def announce(self, url: str) -> None:
        """Print the Class view's address for the designer at url (after the designer's own line)."""
        print(f"  the class's progress is kept in {self.db}; your Class view (keep it to yourself):\n"
              f"    {self.url(url)}")
