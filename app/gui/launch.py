"""``serve``: start the designer (app.gui.server) in this process, as a lecture (app.gui.lecture), or as
k designer processes on one port (app.gui.processes), and block until Ctrl-C."""
from __future__ import annotations

import logging
import signal
import sys
import threading
import time
from typing import TYPE_CHECKING

from .server import Designer, is_local, load_preset

if TYPE_CHECKING:
    from app.lessons.class_access import ClassSetup

    from .processes import Processes

log = logging.getLogger(__name__)


def serve(preset_path: str | None = None, host: str = "127.0.0.1", port: int = 8080,
          open_browser: bool = False, block: bool = True, processes: int = 1,
          lecture: bool = False, classroom: ClassSetup | None = None) -> Designer | Processes:
    """Start the designer on host:port (127.0.0.1 unless asked) with the preset at preset_path (default:
    the paper's Section VI case); block until Ctrl-C unless block is False. processes > 1: that many
    designer processes on the one port (app.gui.processes); 1: this process alone. lecture: one shared run
    (app.gui.lecture), in this process. classroom: keep the students' lesson progress and serve the Class
    view (app.gui.class_view; its address is printed)."""
    p = load_preset(preset_path)
    if processes > 1 and not lecture:
        from .processes import serve_processes
        return serve_processes(preset_path, host, port, processes, p.name, open_browser, block, classroom)
    log.debug("starting the designer on %s:%d (preset %s, lecture %s)", host, port, p.name, lecture)
    d = Designer(p, host=host, port=port, lecture=lecture, classroom=classroom)
    if port not in (0, d.port):
        log.warning("port %d is busy; the designer uses port %d instead.", port, d.port)
    if not is_local(host):
        print(f"WARNING: the designer listens on {host}: it is open to the network. Anyone who can reach "
              f"this machine can use it. Use --host 127.0.0.1 to keep it local.")
    if block and threading.current_thread() is threading.main_thread():   # `kill PID` stops it as Ctrl-C does
        signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:              # from the URL's announcement on: a Ctrl-C right after it still stops the designer cleanly
        first = _announce(d, p.name)
        if open_browser:
            import webbrowser
            threading.Thread(target=webbrowser.open, args=(first,), daemon=True).start()
        while block:
            time.sleep(3600)
    except KeyboardInterrupt:
        if not block:
            raise
        log.info("Stopping.")
        signal.signal(signal.SIGINT, signal.SIG_IGN)     # a second Ctrl-C does not cut the cleanup short
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        d.stop()
    return d


def _announce(d: Designer, name: str) -> str:
    """Print the address(es) to open (stdout: the user must read them); returns the one to open first."""
    first = d.url
    if d.lecture is not None:
        first = d.lecture.lecturer_url(d.url)
        print(f"Formation Designer lecture (preset: {name})\n"
              f"  students open:  {d.url}\n"
              f"  you, the lecturer, open (keep it to yourself; it controls the run):\n    {first}\n"
              f"  a student's Fork opens their own designer on port {d.lecture.forks.port}")
    else:
        print(f"Formation Designer: open {d.url} in a browser (preset: {name})")
    if d.classroom is not None:
        d.classroom.announce(d.url)
    sys.stdout.flush()
    return first

