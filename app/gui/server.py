"""The designer's server: one viser server, one Session per connected tab (``serve`` in app.gui.launch)."""
from __future__ import annotations

import logging
import threading
import warnings
from collections.abc import Callable
from pathlib import Path

import viser

import core
from app.lessons.progress_store import ProgressStore
from core import Preset, PresetError, Scenario

from . import design_edits as de
from . import student
from .class_view import ClassSetup, ClassView
from .lecture import Lecture, ws_path
from .predictor import PredictionPool
from .session import Session

log = logging.getLogger(__name__)

# A tab closed while its worker was drawing a frame: viser warns about each message still queued for the
# gone client. Expected and harmless (the session stops right after, Designer._on_disconnect).
warnings.filterwarnings("ignore", message=r"Queued a \w+ on a closed connection", category=UserWarning)


class Designer:
    """The viser server and the sessions of the tabs connected to it (``sessions``, by client id)."""

    def __init__(self, preset: Preset, host: str = "127.0.0.1", port: int = 8080,
                 prediction_workers: int | None = None, lecture: bool = False,
                 start_from: Callable[[], Preset] | None = None, pool: PredictionPool | None = None,
                 classroom: ClassSetup | None = None):
        """prediction_workers: processes the sessions' predicted runs are computed in (None: what the cores
        allow, PredictionPool; 0: each session's own thread), or pool: a pool to share; lecture: one shared
        session for every tab, its forks on the next port (app.gui.lecture); start_from: the design a new
        tab starts from (default: preset); classroom: where the students' lesson progress is kept and the
        Class view's token (app.gui.class_view; None: progress not kept, no Class view)."""
        self.preset = preset
        self.classroom = classroom
        self.progress = None if classroom is None else ProgressStore(classroom.db)
        self.class_views: dict[int, ClassView] = {}
        self._start_from = start_from
        self.predictions = pool if pool is not None else (
            None if prediction_workers == 0 else PredictionPool(prediction_workers))
        self._own_pool = pool is None
        self.server = viser.ViserServer(host=host, port=port, label="Formation Designer")
        self.port = int(self.server.get_port())
        self.host = host
        self.sessions: dict[int, Session] = {}
        self._lock = threading.Lock()
        self.server.scene.configure_environment_map(None)
        self.server.gui.configure_theme(show_share_button=False, control_width="large")
        self.lecture: Lecture | None = None
        if lecture:
            self.lecture = Lecture(self, preset, fork_port=0 if port == 0 else self.port + 1)
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        # The compiled kernels load (or, on a fresh machine, compile: ~10 s) on first use; do it now,
        # not when the first student presses Play.
        threading.Thread(target=_warm_up, args=(preset, self.predictions), daemon=True,
                         name="kernel-warm-up").start()

    @property
    def url(self) -> str:
        """The address to open in a browser."""
        h = self.host
        if h in ("0.0.0.0", "::", ""):
            h = "localhost"
        if ":" in h:
            h = f"[{h}]"
        return f"http://{h}:{self.port}/"

    def tabs(self) -> int:
        """The tabs this process draws for (sessions, and a lecture's watchers)."""
        return len(self.sessions) + (len(self.lecture.tabs()) if self.lecture is not None else 0)

    def _on_connect(self, client: viser.ClientHandle) -> None:
        if self.classroom is not None and self.progress is not None \
                and ws_path(self.server, client.client_id) == self.classroom.path:
            self.class_views[client.client_id] = ClassView(client, self.progress)
            return
        if self.lecture is not None:
            self.lecture.connect(client)
            return
        try:
            s = Session(self, client, self._start_from() if self._start_from is not None else self.preset)
        except Exception:
            log.exception("tab %s: the session could not be built", client.client_id)
            return
        with self._lock:
            self.sessions[client.client_id] = s
        if client.client_id not in self.server.get_clients():   # the tab closed while we were building
            self._on_disconnect(client)
        else:
            self.log_memory(f"tab {client.client_id} opened")
            student.identify(s)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        view = self.class_views.pop(client.client_id, None)
        if view is not None:
            view.close()
            return
        if self.lecture is not None:
            self.lecture.disconnect(client)
            return
        with self._lock:
            s = self.sessions.pop(client.client_id, None)
        if s is not None:
            s.close()
            self.log_memory(f"tab {client.client_id} closed")

    def memory(self) -> tuple[int, int]:
        """(bytes all sessions' runs hold, the largest one's)."""
        with self._lock:
            sizes = [s.live.nbytes() for s in self.sessions.values()]
        return sum(sizes), max(sizes, default=0)

    def log_memory(self, why: str) -> None:
        """One line in the server's log: the tabs and what their runs hold."""
        total, largest = self.memory()
        log.info("%s: %d tab(s), runs hold %.1f MB (largest %.1f MB)", why, len(self.sessions), total / 1e6,
                 largest / 1e6)

    def stop(self) -> None:
        """Close every session and stop the server."""
        with self._lock:
            ss = list(self.sessions.values())
            self.sessions.clear()
        for s in ss:
            s.close()
        if self.lecture is not None:
            self.lecture.close()
        if self.predictions is not None and self._own_pool:
            self.predictions.close()
        self.server.stop()


def _warm_up(preset: Preset, pool: PredictionPool | None) -> None:
    try:
        sc = Scenario.from_preset(preset)
        core.simulate(sc, duration=3 * sc.T)
        if pool is not None:
            pool.warm(sc)
    except Exception:
        if pool is not None and pool.closed:      # the designer stopped while warming up: nothing was lost
            log.debug("warm-up of %s ended: the prediction pool was closed", preset.name)
            return
        log.exception("warming up the engine on %s failed", preset.name)


def is_local(host: str) -> bool:
    """Whether host is a loopback address (no warning needed)."""
    return host in ("127.0.0.1", "localhost", "::1")


def load_preset(preset_path: str | None) -> Preset:
    """The preset at preset_path (default: the paper's Section VI case), within the browser's limits
    (PresetError otherwise)."""
    path = Path(preset_path) if preset_path is not None else de.DEFAULT_PRESET
    p = core.read_preset(path)
    errs = de.gui_limit_errors(p)
    if errs:
        raise PresetError(errs)
    return p
