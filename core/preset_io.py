"""Presets as text and files: parse and validate (JSON text, bytes or a dict against core.preset's schema),
read a file, write one atomically. Every problem is a PresetError naming the field.
"""
from __future__ import annotations

import json
import os
import re
import stat
import tempfile
from pathlib import Path

from pydantic import BaseModel, ValidationError

from .limits import MAX_FOLLOWERS, MAX_PRESET_BYTES
from .preset import (
    MAX_ERRORS,
    Coordination,
    Follower,
    Graph,
    Leader,
    Limits,
    Mpc,
    Network,
    Preset,
    PresetError,
    Safety,
    Solver,
    _not_a_number,
)

_BOUND_WORDS = {"greater_than_equal": "greater than or equal to", "greater_than": "greater than",
                "less_than_equal": "less than or equal to", "less_than": "less than"}


def _number(x: float) -> str:
    """A bound as a person writes it: 1e-9, 1e12, 0.5, 100."""
    return re.sub(r"e\+?(-?)0*(\d)", r"e\1\2", f"{x:.12g}")


def _format_validation_error(err: ValidationError) -> list[str]:
    out = []
    n = err.error_count()
    for e in err.errors(include_url=False)[:MAX_ERRORS]:
        loc = ".".join(str(p) for p in e["loc"])
        msg = e["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        if e["type"] == "extra_forbidden":
            msg = "unknown key (not part of the preset format)"
        elif e["type"] == "float_type" and _not_a_number(e.get("input")):
            msg = _not_a_number(e.get("input")) or msg
        elif e["type"] == "float_type" and type(e.get("input")) is int:
            msg = "the number is too large (a float reaches about 1.8e308)"
        elif e["type"] in _BOUND_WORDS and isinstance(e.get("ctx"), dict) and len(e["ctx"]) == 1:
            # pydantic prints the bound in full decimals (1e-9 as 0.000000001)
            bound = next(iter(e["ctx"].values()))
            if isinstance(bound, (int, float)):
                msg = f"Input should be {_BOUND_WORDS[e['type']]} {_number(bound)}"
        elif e["type"] == "finite_number":
            x = e.get("input")
            word = "NaN" if x != x else ("Infinity" if x > 0 else "-Infinity")
            msg = (f"{word} is not allowed: give a finite number (NaN, Infinity and numbers too large for a "
                   "float, such as 1e400, are rejected)")
        for line in msg.split("\n"):
            out.append(f"{loc}: {line}" if loc else line)
    if n > MAX_ERRORS:
        out.append(f"... and {n - MAX_ERRORS} more problems (only the first {MAX_ERRORS} are listed)")
    return out


def _precheck(data: dict) -> list[str]:
    """Cheap checks before validation, so that a huge or junk-filled file is refused at once."""
    errs = []
    fol = data.get("followers")
    if isinstance(fol, list) and len(fol) > MAX_FOLLOWERS:
        errs.append(f"followers: {len(fol)} followers is more than the limit of {MAX_FOLLOWERS}")
    # Thousands of unknown keys would each give an error (pydantic has no fail-fast for objects).
    objs: list[tuple[str, object, type[BaseModel]]] = [("", data, Preset)]
    for key, part in (("leader", Leader), ("graph", Graph), ("mpc", Mpc), ("limits", Limits),
                      ("coordination", Coordination), ("solver", Solver), ("safety", Safety),
                      ("network", Network)):
        objs.append((key, data.get(key), part))
    if isinstance(fol, list):
        objs += [(f"followers.{i}", f, Follower) for i, f in enumerate(fol[:MAX_FOLLOWERS])]
    for where, obj, model in objs:
        if isinstance(obj, dict) and len(obj) > len(model.model_fields):
            unknown = [k for k in obj if k not in model.model_fields]
            if len(unknown) > MAX_ERRORS:
                shown = ", ".join(repr(k)[:40] for k in unknown[:5])
                errs.append(f"{where or 'file'}: {len(unknown)} unknown keys ({shown}, ...); "
                            "they are not part of the preset format")
        if len(errs) >= MAX_ERRORS:
            break
    return errs


def parse_preset(data) -> Preset:
    """Validate a preset given as dict, JSON text or bytes; raise PresetError naming each bad field."""
    if isinstance(data, (bytes, bytearray)):
        if len(data) > MAX_PRESET_BYTES:
            raise PresetError([f"file: {len(data)} bytes is larger than the limit of {MAX_PRESET_BYTES} bytes"])
        try:
            data = bytes(data).decode("utf-8")
        except UnicodeDecodeError as e:
            raise PresetError([f"file: not UTF-8 text (byte {e.start})"]) from None
    if isinstance(data, str):
        if len(data) > MAX_PRESET_BYTES:
            raise PresetError([f"file: {len(data)} characters is larger than the limit of {MAX_PRESET_BYTES}"])
        try:
            # NaN/Infinity become floats here so that validation names the field that holds them.
            data = json.loads(data, parse_constant=float)
        except RecursionError:
            raise PresetError(["file: JSON nested too deeply"]) from None
        except json.JSONDecodeError as e:
            raise PresetError([f"file: invalid JSON at line {e.lineno} column {e.colno}: {e.msg}"]) from None
    if not isinstance(data, dict):
        raise PresetError([f"file: the top level must be a JSON object, got {type(data).__name__}"])
    errs = _precheck(data)
    if errs:
        raise PresetError(errs)
    try:
        return Preset.model_validate(data)
    except ValidationError as e:
        raise PresetError(_format_validation_error(e)) from None
    except RecursionError:
        raise PresetError(["file: JSON nested too deeply"]) from None


def read_preset(path) -> Preset:
    """Read and validate a preset file."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_PRESET_BYTES:
            raise PresetError([f"file: {p} is {size} bytes, larger than the limit of {MAX_PRESET_BYTES} bytes"])
        with p.open("rb") as f:             # bounded: /dev/zero or a growing file must not fill the memory
            raw = f.read(MAX_PRESET_BYTES + 1)
    except FileNotFoundError:
        raise PresetError([f"file: {p} does not exist"]) from None
    except IsADirectoryError:
        raise PresetError([f"file: {p} is a folder, not a preset file"]) from None
    except PermissionError:
        raise PresetError([f"file: {p} cannot be read (permission denied)"]) from None
    except ValueError as e:                 # e.g. a NUL byte in the path
        raise PresetError([f"file: {str(p)!r} is not a usable path ({e})"]) from None
    return parse_preset(raw)


def atomic_write(path, data: bytes | str) -> None:
    """Write a file atomically: a temporary file in the same folder, then a rename."""
    p = Path(path)
    if isinstance(data, str):
        data = data.encode("utf-8")
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, _file_mode(p))     # mkstemp's files are private (0600); saved presets should not be
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _file_mode(p: Path) -> int:
    """The mode of the file being replaced, or the usual mode of a new file (0666 less the umask)."""
    try:
        st = os.lstat(p)
        if stat.S_ISREG(st.st_mode):
            return stat.S_IMODE(st.st_mode)
    except OSError:
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def save_preset(preset: Preset, path) -> None:
    """Write a preset's canonical JSON atomically."""
    atomic_write(path, preset.to_json())
