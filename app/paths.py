"""Where the bundled presets are, for an installed copy (wheel or editable) and for a bare checkout.

The presets live in the repository's ``presets/`` folder, which the package installs as
``formation_presets`` (see ``[tool.setuptools.package-dir]`` in pyproject.toml).
"""
from __future__ import annotations

import importlib.resources
from pathlib import Path

PRESETS_PACKAGE = "formation_presets"
DEFAULT_PRESET_NAME = "paper-section-vi.json"


def bundled_dir(package: str, checkout_folder: str) -> Path:
    """A folder of bundled files: the installed package ``package`` if importable from the file system;
    otherwise (running from a checkout without installing) the repository's ``checkout_folder`` next to
    ``app/``."""
    try:
        folder = importlib.resources.files(package)
    except ModuleNotFoundError:
        folder = None
    if isinstance(folder, Path) and folder.is_dir():
        return folder
    return Path(__file__).resolve().parent.parent / checkout_folder


def presets_dir() -> Path:
    """The folder holding the bundled preset JSON files (``formation_presets``, or the checkout's presets/)."""
    return bundled_dir(PRESETS_PACKAGE, "presets")


def default_preset() -> Path:
    """The preset opened by default: the paper's case, ``paper-section-vi.json`` in :func:`presets_dir`."""
    return presets_dir() / DEFAULT_PRESET_NAME
