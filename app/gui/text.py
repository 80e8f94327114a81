"""Text shown in the page and names of downloads: escaped, short, safe."""
from __future__ import annotations

import re

_MD_SPECIAL = re.compile(r"([\\`*_{}\[\]()#+\-.!|~>])")


def md_escape(text: str) -> str:
    """Plain text shown inside markdown: no HTML, no markdown syntax."""
    text = str(text).replace("&", "&amp;").replace("<", "&lt;")
    lines = [_MD_SPECIAL.sub(r"\\\1", ln) for ln in text.splitlines()]
    return "  \n".join(lines)


def safe_filename(name: str, suffix: str = ".json") -> str:
    """A download name from a design's name: letters, digits, '_' and '-' only, at most 60 of them."""
    stem = re.sub(r"[^A-Za-z0-9_-]+", "-", name).strip("-")[:60] or "formation"
    return stem + suffix


def robot_name(i: int | None) -> str:
    """'Leader' for -1 (or None), else 'R1'..'RM' for follower i (0-based)."""
    return "Leader" if i is None or i < 0 else f"R{i + 1}"


def fmt_number(v: object) -> str:
    """A value as a text box shows it ('' for None, floats in %g)."""
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)
