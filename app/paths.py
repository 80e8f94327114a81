"""Where the bundled presets are, for an installed copy (wheel or editable) and for a bare checkout.

The presets live in the repository's ``presets/`` folder, which the package installs as
``formation_presets`` (see ``[tool.setuptools.package-dir]`` in pyproject.toml).
"""
from __future__ import annotations

import importlib.resources
from pathlib import Path

PRESETS_PACKAGE = "formation_presets"
DEFAULT_PRESET_NAME = "paper-section-vi.json"


def presets_dir() -> Path:
    """The folder holding the bundled preset JSON files.

    The installed package ``formation_presets`` if importable from the file system; otherwise (running
    from a checkout without installing) the repository's ``presets/`` next to ``app/``.
    """
    try:
        folder = importlib.resources.files(PRESETS_PACKAGE)
    except ModuleNotFoundError:
        folder = None
    if isinstance(folder, Path) and folder.is_dir():
        return folder
    return Path(__file__).resolve().parent.parent / "presets"


def default_preset() -> Path:
    """The preset opened by default: the paper's case, ``paper-section-vi.json`` in :func:`presets_dir`."""
    return presets_dir() / DEFAULT_PRESET_NAME
