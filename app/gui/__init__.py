"""The browser designer (viser 1.1.1): one Session per tab, served by a Designer.

Layout: ``launch`` (``serve``: one process, a lecture or several), ``server`` (the viser server and the
tabs' lifecycle), ``session`` (queue, worker, dispatch)
with ``designing`` (its design and view handlers), ``intents`` (what the page asks), ``state`` (view
state, typing buffer), ``editing`` / ``design_edits`` (intents to preset edits), ``live`` (the live run,
no viser), ``player`` (pacing), ``predictor`` (the predicted run, no viser), ``views`` with ``scene``,
``camera``, ``look``, ``text`` and one module per panel in ``panels``.
"""
from .launch import serve
from .live import HISTORY_CAP, TRAIL_CAP
from .panels.graph import MATRIX_MAX
from .player import SPEEDS
from .server import Designer
from .session import Session
from .text import md_escape, safe_filename

__all__ = ["Designer", "serve", "Session", "HISTORY_CAP", "TRAIL_CAP", "MATRIX_MAX", "SPEEDS", "md_escape",
           "safe_filename"]
