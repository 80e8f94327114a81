"""A designer page without a browser: one protocol client drives one designer session.

``Student`` speaks viser 1.1.1's websocket protocol (``viser/infra/_infra.py``: ``_message_producer``
writes the frames, ``_message_consumer`` reads plain msgpack maps from the page): it connects
with the subprotocol ``viser-v<viser version>``, sends the camera message a page sends on load (the
session is built once the server knows the camera), decodes every server frame (8 bytes inner length,
8 bytes compressed length, zstd-compressed msgpack ``{"messages": [...]}``, raw binary buffers after)
and keeps what a student sees: the GUI handles by label, the title and status markdown, the slot gizmos
and how often the predicted run was drawn. It clicks and edits with ``GuiUpdateMessage`` and drags a
slot with ``TransformControls*Message``, like the page does.

No viser import here (app.gui alone knows viser): the wire format is read with msgspec and zstandard.
"""
from __future__ import annotations

import asyncio
import re
import time
from dataclasses import dataclass, field
from importlib.metadata import version
from typing import Any

import msgspec
import zstandard
from websockets.asyncio.client import ClientConnection, connect

PROTOCOL = f"viser-v{version('viser')}"
PREDICTION_NODE = "/prediction"          # app.gui.scene: the predicted run's line segments
EMPTY_LINE_BYTES = 24                    # one (1, 2, 3) float32 segment: no line drawn
SLOT_PREFIX = "/slots/"                  # app.gui.scene: one slot gizmo per follower
RUN_LABEL, SCHEME_LABEL, SPEED_LABEL = "Run", "Scheme", "Speed"
STATUS_RE = re.compile(r"\*\*t = (-?[0-9.]+) s\*\* / [^·\n]* · ([^·\n]+)")
CAMERA = {"type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0], "position": [0.0, -5.0, 7.5], "fov": 0.9,
          "near": 0.01, "far": 1000.0, "image_height": 800, "image_width": 1280, "look_at": [0.0, 0.0, 0.0],
          "up_direction": [0.0, 0.0, 1.0]}

_zstd = zstandard.ZstdDecompressor()


def decode_frame(data: bytes) -> tuple[list[dict[str, Any]], list[int]]:
    """The messages of one server frame (each a dict with its "type") and the byte lengths of its binary
    buffers; an array in a message is a placeholder {"__binary_index": i, "dtype": ...} into them."""
    n_inner = int.from_bytes(data[:8], "little")
    n_comp = int.from_bytes(data[8:16], "little")
    inner = msgspec.msgpack.decode(_zstd.decompress(data[16:16 + n_comp], max_output_size=n_inner))
    return list(inner["messages"]), list(inner.get("binaryBufferLengths", ()))


def encode(kind: str, **fields: Any) -> bytes:
    """A client -> server message of type kind (e.g. "GuiUpdateMessage"), as the page sends it."""
    return msgspec.msgpack.encode({"type": kind, **fields})


@dataclass
class Status:
    """The status line as last read: run time t (s), state in words ("running", "paused", ...)."""
    t: float
    state: str
    at: float                            # perf_counter s when the frame arrived


@dataclass
class Student:
    """One protocol client = one session. Everything it saw is kept for the measures."""
    url: str
    index: int = 0
    ws: ClientConnection | None = None
    handles: dict[tuple[str, str], dict[str, Any]] = field(default_factory=dict)   # (type, label) -> message
    markdown: dict[str, str] = field(default_factory=dict)                          # uuid -> content
    title: str = ""
    status: Status | None = None
    statuses: list[Status] = field(default_factory=list)
    gizmos: dict[str, tuple[str, list[float]]] = field(default_factory=dict)       # name -> (owner, position)
    predictions: int = 0                 # predicted runs drawn (updates of the prediction's points)
    bytes_in: int = 0
    messages_in: int = 0
    frames_in: int = 0
    closed: str | None = None
    storage: dict[str, str] = field(default_factory=dict)   # the page's localStorage (kept across reconnects)
    _replies: list[bytes] = field(default_factory=list)
    _changed: asyncio.Event = field(default_factory=asyncio.Event)
    _reader: asyncio.Task | None = None

    async def connect(self, timeout: float = 120.0, panel: bool = True) -> None:
        """Open the websocket, say where the camera is, and wait until the session drew its panel (panel False:
        do not wait, e.g. for the lecturer's Class view, which has none)."""
        self.ws = await connect(self.url, subprotocols=[PROTOCOL], max_size=None, compression=None,  # type: ignore[list-item]
                                open_timeout=timeout, ping_interval=None)
        await self.ws.send(msgspec.msgpack.encode(CAMERA))
        self._reader = asyncio.create_task(self._read())
        if not panel:
            return
        await self.wait_for(lambda: self.status is not None and (("GuiButtonGroupMessage", RUN_LABEL) in self.handles)
                            and bool(self.title), timeout, "the session's panel")

    async def close(self) -> None:
        """Close the websocket (the server ends the session)."""
        if self.ws is not None:
            await self.ws.close()
        if self._reader is not None:
            self._reader.cancel()
            try:
                await self._reader
            except (asyncio.CancelledError, Exception):
                pass

    async def _read(self) -> None:
        assert self.ws is not None
        try:
            async for data in self.ws:
                now = time.perf_counter()
                assert isinstance(data, bytes)
                msgs, lengths = decode_frame(data)
                self.bytes_in += len(data)
                self.messages_in += len(msgs)
                self.frames_in += 1
                for m in msgs:
                    self._apply(m, now, lengths)
                while self._replies:                 # what a page answers at once (localStorage reads)
                    await self.ws.send(self._replies.pop(0))
                self._changed.set()
                self._changed = asyncio.Event()
        except Exception as e:       # the connection closed (the server stopped): the waits fail with why
            self.closed = f"{type(e).__name__}: {e}"
        else:
            self.closed = "closed"
        self._changed.set()

    def _apply(self, m: dict[str, Any], now: float, lengths: list[int]) -> None:
        kind = m.get("type", "")
        props = m.get("props")
        if isinstance(props, dict):
            if "label" in props and "uuid" in m:
                self.handles.setdefault((kind, props["label"]), m)
            if kind == "GuiMarkdownMessage":
                self._markdown(m["uuid"], props.get("_markdown", ""), now)
        if kind == "GuiUpdateMessage":
            up = m.get("updates", {})
            if "_markdown" in up and isinstance(up["_markdown"], str):
                self._markdown(m["uuid"], up["_markdown"], now)
            if "value" in up:
                for h in self.handles.values():
                    if h.get("uuid") == m["uuid"]:
                        h["value"] = up["value"]
        elif kind.startswith("LocalStorage"):
            self._storage(kind, m)
        elif kind == "TransformControlsMessage" and str(m.get("name", "")).startswith(SLOT_PREFIX):
            pos = m.get("position") or m["props"].get("position") if isinstance(props, dict) else m.get("position")
            self.gizmos[m["name"]] = (str(m.get("owner", "")), [float(x) for x in (pos or (0.0, 0.0, 0.0))])
        elif kind == "SetPositionMessage" and m.get("name") in self.gizmos:
            self.gizmos[m["name"]] = (self.gizmos[m["name"]][0], [float(x) for x in m["position"]])
        elif kind == "SceneNodeUpdateMessage" and m.get("name") == PREDICTION_NODE:
            pts = m.get("updates", {}).get("points")
            if isinstance(pts, dict) and "__binary_index" in pts and lengths[pts["__binary_index"]] > EMPTY_LINE_BYTES:
                self.predictions += 1

    def _storage(self, kind: str, m: dict[str, Any]) -> None:
        """The page's localStorage, as viser's client keeps it (set, remove, clear, and a read answered)."""
        if kind == "LocalStorageSetItemMessage":
            self.storage[m["key"]] = m["value"]
        elif kind == "LocalStorageRemoveItemMessage":
            self.storage.pop(m["key"], None)
        elif kind == "LocalStorageClearMessage":
            self.storage.clear()
        elif kind == "LocalStorageGetItemRequestMessage":
            self._replies.append(encode("LocalStorageGetItemResponseMessage", value=self.storage.get(m["key"]),
                                        error=None, request_uuid=m["request_uuid"]))

    def _markdown(self, uuid: str, text: str, now: float) -> None:
        self.markdown[uuid] = text
        st = STATUS_RE.search(text)
        if st:
            self.status = Status(float(st.group(1)), st.group(2).strip(), now)
            self.statuses.append(self.status)
        elif text.startswith("### "):
            self.title = text

    async def wait_for(self, pred, timeout: float, what: str) -> float:
        """Wait until pred() holds (checked after each frame); the perf_counter s of the frame that made it."""
        end = time.perf_counter() + timeout
        while True:
            if pred():
                return time.perf_counter()
            if self.closed is not None:
                raise ConnectionError(f"student {self.index}: the connection closed ({self.closed}) waiting for {what}")
            left = end - time.perf_counter()
            if left <= 0:
                raise TimeoutError(f"student {self.index}: no {what} within {timeout:g} s")
            try:
                await asyncio.wait_for(self._changed.wait(), left)
            except asyncio.TimeoutError:
                pass

    def handle(self, kind: str, label: str) -> dict[str, Any]:
        """The creation message of the GUI handle of that type and label (KeyError: not on the page)."""
        return self.handles[(kind, label)]

    async def set_value(self, kind: str, label: str, value: Any) -> None:
        """What the page sends when the user clicks a button of a group or picks a value."""
        assert self.ws is not None
        await self.ws.send(encode("GuiUpdateMessage", uuid=self.handle(kind, label)["uuid"], updates={"value": value}))

    async def click(self, button: str) -> None:
        """Click a button of the Run group (Play, Pause, Step, Reset)."""
        await self.set_value("GuiButtonGroupMessage", RUN_LABEL, button)

    async def drag(self, name: str, path: list[tuple[float, float]], every: float = 0.05) -> None:
        """Drag the gizmo name along path (x, y, m) at the page's rate (an update every 50 ms)."""
        assert self.ws is not None
        owner, pos = self.gizmos[name]
        await self.ws.send(encode("TransformControlsDragStartMessage", name=name, owner=owner))
        for x, y in path:
            await self.ws.send(encode("TransformControlsUpdateMessage", name=name, owner=owner,
                                      wxyz=[1.0, 0.0, 0.0, 0.0], position=[x, y, pos[2]]))
            await asyncio.sleep(every)
        await self.ws.send(encode("TransformControlsDragEndMessage", name=name, owner=owner))

    @property
    def status_text(self) -> str:
        """The status markdown as last drawn."""
        return next((v for v in self.markdown.values() if STATUS_RE.search(v)), "")

    def playing(self) -> bool:
        """Whether the status line says the run is running."""
        return self.status is not None and self.status.state.startswith("running")
