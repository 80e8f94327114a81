"""The control panel, one module per part; each builds its handles once and refreshes them from data.

Panels never see the session: they post intents through a ``Wiring`` and are handed what to show.
"""
