"""Imported only in the prediction pool's forkserver (``set_forkserver_preload``, app.gui.predictor): when its
owner is gone the forkserver ends (multiprocessing raises SystemExit there), and this makes that end
immediate instead of a full interpreter shutdown with the engine loaded (1.9 s measured on a loaded
2-core machine, against the 2 s that every process of a killed server has to end in, app.gui.orphans).

Not imported anywhere else: the forkserver's children (the pool workers) leave with ``os._exit`` and never
run atexit handlers, so the handler below only ever ends the forkserver itself.
"""
import atexit
import os

atexit.register(os._exit, 0)
