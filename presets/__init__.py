"""The bundled presets (JSON files), installed as the package ``formation_presets``.

Find the folder with ``app.paths.presets_dir()``; this file only makes the folder a package so that
the presets ship in the wheel.
"""
