"""K designer processes behind one port (``serve --processes K``).

Each process is a whole designer (its own viser server, sessions and interpreter lock); all listen on
the same host:port with SO_REUSEPORT, so the kernel hands each new tab's connection to one of them
(viser-notes S5). A session lives and dies with its websocket, so no affinity is needed: the page and
its websocket may even land in different processes, and every process serves the same page.

viser 1.1.1 opens its listening socket with ``websockets.asyncio.server.serve(handler, host, port, ...)``
(``viser/infra/_infra.py``); ``reuse_port`` wraps that call with ``reuse_port=True`` (a keyword asyncio's
``create_server`` takes) while a server is being built.
"""
from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Iterator
from typing import TYPE_CHECKING

from . import orphans

if TYPE_CHECKING:
    from app.lessons.class_access import ClassSetup

log = logging.getLogger(__name__)

START_TIMEOUT = 180.0     # s for one process to listen (a fresh machine compiles the kernels: ~10 s)
STOP_TIMEOUT = 1.2        # s for a process to close its sessions after Ctrl-C, then it is killed (issue 25: all
                          # gone within 2 s of Ctrl-C or SIGTERM)

_patch_lock = threading.Lock()


@contextlib.contextmanager
def reuse_port() -> Iterator[None]:
    """While inside, websockets servers (viser's) listen with SO_REUSEPORT."""
    import websockets.asyncio.server as wss
    with _patch_lock:
        orig = wss.serve

        def serve(*args, **kwargs):
            kwargs.setdefault("reuse_port", True)
            return orig(*args, **kwargs)
        wss.serve = serve     # type: ignore[assignment,misc]
        try:
            yield
        finally:
            wss.serve = orig  # type: ignore[misc]


def free_port(host: str, port: int, tries: int = 100) -> int:
    """The first port from port on (port 0: one the system picks) that nothing listens on at host.
    Probed without SO_REUSEPORT, so a port another designer (or anything) listens on counts as taken."""
    for p in ([0] if port == 0 else range(port, min(port + tries, 65536))):
        try:
            with socket.create_server((host, p)) as s:     # SO_REUSEADDR as asyncio's, not SO_REUSEPORT
                return int(s.getsockname()[1])
        except OSError:
            continue
    raise OSError(f"no free port at {host} from {port} to {port + tries - 1}")


def _child(preset_path: str | None, host: str, port: int, k: int, ready, parent: int, parent_started: float | None,
           from_main_thread: bool, classroom: ClassSetup | None = None) -> None:
    """One designer process on host:port (SO_REUSEPORT); reports (k, port or None, error) on ready; ends with
    its parent (pid parent, started at parent_started) however that one ends: PDEATHSIG when the parent
    started us from its main thread, else (and also) a thread that watches it (app.gui.orphans). Not a daemon
    process: it has prediction workers of its own."""
    from app.logs import setup_like_parent

    from . import server
    setup_like_parent()
    if from_main_thread:
        orphans.die_with_parent(signal.SIGKILL)
    orphans.watch_owner(parent, parent_started)    # also covers a parent gone before PDEATHSIG was set
    sys.stdout = open(os.devnull, "w")     # noqa: SIM115 - viser's banner and logs: the parent prints the URL
    try:
        p = server.load_preset(preset_path)
        with reuse_port():
            d = server.Designer(p, host=host, port=port, classroom=classroom)
    except Exception as e:        # reported by the parent
        ready.put((k, None, f"{type(e).__name__}: {e}"))
        return
    if d.port != port:            # viser moved to another port: the shared one was taken meanwhile
        ready.put((k, None, f"port {port} was taken"))
        d.stop()
        return
    ready.put((k, port, None))
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        signal.signal(signal.SIGINT, signal.SIG_IGN)      # a second Ctrl-C does not cut the cleanup short
        d.stop()
        sys.stderr.flush()
        os._exit(0)        # stopped: no interpreter shutdown of the loaded engine (1-2 s on a loaded machine)


class Processes:
    """K designer processes on host:port; ``stop`` ends them all (Ctrl-C to each, then terminate)."""

    def __init__(self, preset_path: str | None, host: str, port: int, k: int, classroom: ClassSetup | None = None):
        """classroom: one progress database and Class view token for all k (app.gui.class_view)."""
        self.host = host
        self.port = free_port(host, port)
        ctx = mp.get_context("spawn")
        self._ready = ctx.Queue()
        self.procs: list = []
        try:
            for i in range(k):       # the first one alone, then the rest (each checks it got the port)
                me = (os.getpid(), orphans.started_at(os.getpid()),
                      threading.current_thread() is threading.main_thread())
                pr = ctx.Process(target=_child, args=(preset_path, host, self.port, i, self._ready, *me, classroom),
                                 name=f"designer-{i}")
                pr.start()
                self.procs.append(pr)
                if i == 0:
                    self._wait_ready(1)
            self._wait_ready(k - 1)
        except BaseException:
            self.stop()
            raise

    def _wait_ready(self, n: int) -> None:
        import queue
        for _ in range(n):
            try:
                i, port, err = self._ready.get(timeout=START_TIMEOUT)
            except queue.Empty:
                raise OSError(f"a designer process did not start within {START_TIMEOUT:g} s") from None
            if err is not None:
                raise OSError(f"designer process {i}: {err}")

    @property
    def url(self) -> str:
        """The address to open in a browser."""
        h = "localhost" if self.host in ("0.0.0.0", "::", "") else self.host
        return f"http://{f'[{h}]' if ':' in h else h}:{self.port}/"

    @property
    def pids(self) -> list[int]:
        """The designer processes' ids."""
        return [p.pid for p in self.procs if p.pid is not None]

    def alive(self) -> bool:
        """Whether every process still runs."""
        return all(p.is_alive() for p in self.procs)

    def stop(self) -> None:
        """Ctrl-C to every process (each closes its sessions), wait STOP_TIMEOUT s, kill the ones still there
        (their prediction workers end with them, app.gui.orphans)."""
        for p in self.procs:
            if p.is_alive() and p.pid is not None:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(p.pid, signal.SIGINT)
        end = time.monotonic() + STOP_TIMEOUT
        for p in self.procs:
            p.join(max(0.0, end - time.monotonic()))
        for p in self.procs:
            if p.is_alive():
                p.kill()
        for p in self.procs:
            p.join(5)


def serve_processes(preset_path: str | None, host: str, port: int, k: int, name: str, open_browser: bool = False,
                    block: bool = True, classroom: ClassSetup | None = None) -> Processes:
    """``serve`` with k processes: print the URL once; block until Ctrl-C (or a process ends), then stop all."""
    from .server import is_local
    ps = Processes(preset_path, host, port, k, classroom)
    if port not in (0, ps.port):
        log.warning("port %d is busy; the designer uses port %d instead.", port, ps.port)
    if not is_local(host):
        print(f"WARNING: the designer listens on {host}: it is open to the network. Anyone who can reach "
              f"this machine can use it. Use --host 127.0.0.1 to keep it local.")
    print(f"Formation Designer: open {ps.url} in a browser (preset: {name}; {k} processes)")
    if classroom is not None:
        classroom.announce(ps.url)
    sys.stdout.flush()
    if open_browser:
        import webbrowser
        threading.Thread(target=webbrowser.open, args=(ps.url,), daemon=True).start()
    if block:
        if threading.current_thread() is threading.main_thread():      # `kill PID` stops the children too
            signal.signal(signal.SIGTERM, signal.default_int_handler)
        try:
            while ps.alive():
                time.sleep(0.5)
            log.error("A designer process ended; stopping the others.")
        except KeyboardInterrupt:
            log.info("Stopping.")
        finally:
            ps.stop()
    return ps
