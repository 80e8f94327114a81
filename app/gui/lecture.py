"""Lecture mode (``serve --lecture``): one design and one run, drawn once for every tab that watches.

The lecture is an ordinary Session whose "client" is the whole server: its scene and panel are viser's
shared ones (``server.scene``, ``server.gui``), so each change is one message for all the tabs, and its
camera moves every tab's camera. A tab is the lecturer's when it connected through the printed lecturer
URL, whose websocket path holds a secret token; only those tabs' clicks, edits and drags reach the
session (``Wiring.allowed``). A watching tab gets the shared page with its controls made inert, plus a
line of its own with a "Fork" link: that opens a designer of the student's own, on the next port,
starting from the lecturer's design at that moment.
"""
from __future__ import annotations

import secrets
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

from core import Preset

from . import intents as it
from .session import Session

if TYPE_CHECKING:
    from .server import Designer

PATH = "/lecture-"        # the lecturer's websocket path starts so; the token follows

# A watching tab's own line, with styles that make the shared panel's controls inert for it (its changes
# would be refused anyway, Wiring.allowed). The Fork link is built in the page: the host the student used
# and the forks' port.
_VIEWER_HTML = """<style>
.mantine-Input-input, .mantine-Button-root, .mantine-Slider-root, .mantine-Checkbox-root, .mantine-Switch-root,
.mantine-SegmentedControl-root, .mantine-NumberInput-controls, .mantine-ColorInput-root
{{ pointer-events: none !important; opacity: 0.75; }}
</style>
<div id="fd-lecture" style="padding: 6px 4px; font-size: 14px;">
<b>You are watching the lecture.</b> The lecturer controls this design and run.
<a id="fd-fork" href="#" style="display:inline-block; margin-top:6px; padding:4px 10px; border-radius:4px;
 background:#1e64be; color:white; text-decoration:none;"
 onclick="window.open(location.protocol + '//' + location.hostname + ':{port}/', '_blank'); return false;">
Fork: my own copy of this design</a>
</div>"""


def ws_path(server: viser.ViserServer, client_id: int) -> str:
    """The path a tab's websocket connected to ('/' when it cannot be told; viser 1.1.1 internals)."""
    try:
        request = server._websock_server._live_connections[client_id].request
        return "/" if request is None else str(request.path)
    except Exception:
        return "/"


class BroadcastCamera:
    """The camera of every tab of the lecture: each value set goes to all of them and is where a tab that
    connects later starts."""

    def __init__(self, lecture: Lecture):
        self._lecture = lecture
        cam = lecture.server.initial_camera
        self._state: dict[str, Any] = {"position": np.asarray(cam.position, float),
                                       "look_at": np.asarray(cam.look_at, float), "fov": float(cam.fov),
                                       "up_direction": (0.0, 0.0, 1.0)}

    @property
    def image_width(self) -> int:
        return 1280

    @property
    def image_height(self) -> int:
        return 800

    def _set(self, name: str, value: Any) -> None:
        self._state[name] = value
        init = self._lecture.server.initial_camera
        setattr(init, "up" if name == "up_direction" else name, value)
        for c in self._lecture.tabs():
            try:
                setattr(c.camera, name, value)
            except Exception:       # a tab that is closing
                pass

    def apply(self, client: viser.ClientHandle) -> None:
        """Put a newly connected tab's camera where the lecture's is."""
        for name in ("up_direction", "fov", "position", "look_at"):
            try:
                setattr(client.camera, name, self._state[name])
            except Exception:
                pass

    position = property(lambda self: self._state["position"], lambda self, v: self._set("position", v))
    look_at = property(lambda self: self._state["look_at"], lambda self, v: self._set("look_at", v))
    fov = property(lambda self: self._state["fov"], lambda self, v: self._set("fov", v))
    up_direction = property(lambda self: self._state["up_direction"], lambda self, v: self._set("up_direction", v))


class BroadcastClient:
    """Enough of a viser ClientHandle for a Session drawn for every tab: the server's scene and panel, the
    broadcast camera; notifications and downloads go to the lecturer's tabs."""
    client_id = -1
    shared = True             # drawn for many tabs: one tab going off screen does not stop the drawing

    def __init__(self, lecture: Lecture):
        self._lecture = lecture
        self.scene = lecture.server.scene
        self.gui = lecture.server.gui
        self.camera = BroadcastCamera(lecture)

    def atomic(self):
        return self._lecture.server.atomic()

    def add_notification(self, title: str, body: str, **kw: Any) -> None:
        for c in self._lecture.lecturers.values():
            c.add_notification(title, body, **kw)

    def send_file_download(self, name: str, content: bytes, **kw: Any) -> None:
        for c in self._lecture.lecturers.values():
            c.send_file_download(name, content, **kw)


class Lecture:
    """The shared session, the lecturer's token, the tabs (lecturers and viewers) and the forks' designer."""

    def __init__(self, designer: Designer, preset: Preset, fork_port: int):
        self.server = designer.server
        self.token = secrets.token_urlsafe(12)
        self.lecturers: dict[int, viser.ClientHandle] = {}
        self.viewers: dict[int, viser.ClientHandle] = {}
        self._banners: dict[int, Any] = {}
        self.client = BroadcastClient(self)
        self.session = Session(designer, self.client, preset, allowed=self.is_lecturer)   # type: ignore[arg-type]
        # the whole run in view, the camera still: following the leader would move every watcher's camera
        # every frame (two messages per tab per frame); the lecturer can still choose to follow
        self.session.post(it.SetView("run"))
        # the forks' designer is one more of the lecture's own kind (no import of app.gui.server: a circle)
        self.forks = type(designer)(preset, host=designer.host, port=fork_port, start_from=lambda: self.session.preset,
                               pool=designer.predictions, classroom=designer.classroom)

    def tabs(self) -> list[viser.ClientHandle]:
        """Every tab watching or controlling the lecture."""
        return [*self.lecturers.values(), *self.viewers.values()]

    def is_lecturer(self, client: Any) -> bool:
        """Whether a tab (a viser ClientHandle) controls the lecture."""
        return getattr(client, "client_id", None) in self.lecturers

    def lecturer_url(self, url: str) -> str:
        """The lecturer's address for the designer at url ('http://host:port/')."""
        ws = url.replace("http://", "ws://", 1).rstrip("/")
        return f"{url}?websocket={ws}{PATH}{self.token}"

    def connect(self, client: viser.ClientHandle) -> None:
        """A tab connected: the lecturer's if its websocket path holds the token, else a viewer."""
        if ws_path(self.server, client.client_id) == PATH + self.token:
            self.lecturers[client.client_id] = client
            self._banners[client.client_id] = client.gui.add_markdown("", order=-1)
        else:
            self.viewers[client.client_id] = client
            self._banners[client.client_id] = client.gui.add_html(_VIEWER_HTML.format(port=self.forks.port),
                                                                  order=-1)
        self.client.camera.apply(client)
        self._count()

    def disconnect(self, client: viser.ClientHandle) -> None:
        self.lecturers.pop(client.client_id, None)
        self.viewers.pop(client.client_id, None)
        self._banners.pop(client.client_id, None)
        self._count()

    def _count(self) -> None:
        n = len(self.viewers)
        text = (f"**You control the lecture.** {n} {'tab watches' if n == 1 else 'tabs watch'}; students fork "
                f"their own copy on port {self.forks.port}.")
        for cid in list(self.lecturers):
            banner = self._banners.get(cid)
            if banner is not None and banner.content != text:
                banner.content = text

    def close(self) -> None:
        self.session.close()
        self.forks.stop()
