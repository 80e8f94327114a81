"""The command line's outputs are the same as when tests/golden/ was recorded (issue 24: moving code about
must not change what `run` and `check` write).

For three bundled presets (the paper's case, a lossy network, a changing scenario), each run for 1 s, the
test runs `formation-designer run` and `check` (app.cli.main, in this process) and compares with
tests/golden/<preset>/: run's stdout, check's stdout, summary.json, trajectory.csv and, with a network,
links.csv and messages.csv, plus the list of files written.

Comparison: every non-numeric byte must be equal; the numbers in the text are compared to 1e-12 relative,
so that a machine whose BLAS/LAPACK rounds differently (last bits of a float) does not fail it. The compute
time (summary.json's ``wall_time_s``, stdout's "... s of compute") is not compared. The PNG figures are
compared by SHA-256 only when the installed matplotlib is the one that recorded them (fonts and
antialiasing differ between versions).

Regenerate the golden files (only when an output change is intended, and say so in the commit):

    .venv/bin/python tests/test_cli_outputs_unchanged.py --write

Write the raw outputs (unmasked, for `cmp -r` of two checkouts on one machine):

    .venv/bin/python tests/test_cli_outputs_unchanged.py --raw DIR
"""
from __future__ import annotations

import contextlib
import hashlib
import io
import json
import math
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = ROOT / "tests" / "golden"
PRESETS = ("paper-section-vi", "paper-lossy", "lost-pin")
DURATION = "1"
TEXT_FILES = ("summary.json", "trajectory.csv", "links.csv", "messages.csv")
NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
REL = 1e-12


def _cli(*args: str) -> tuple[int, str]:
    """app.cli.main(args) in this process: (exit code, stdout)."""
    from app.cli import main
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(list(args))
    return rc, buf.getvalue()


def _mask(name: str, text: str, out: Path | None = None) -> str:
    """The text with what is not reproducible replaced: the compute time and the output folder's path."""
    if out is not None:
        text = text.replace(str(out), "<OUT>")
    text = text.replace(str(ROOT), "<ROOT>")
    if name == "summary.json":
        text = re.sub(r'"wall_time_s": [^,\n}]+', '"wall_time_s": "<wall>"', text)
    if name.endswith(".stdout"):
        text = re.sub(r"[\d.]+ s of compute", "<wall> s of compute", text)
    return text


def produce(preset: str, out: Path) -> dict[str, str]:
    """Run and check one preset, writing the run's files into out; {golden file name: masked text}, with
    "files" (the names written, the PNGs' SHA-256) and "matplotlib" (its version)."""
    import matplotlib
    path = ROOT / "presets" / f"{preset}.json"
    rc, run_out = _cli("run", str(path), "--duration", DURATION, "--out", str(out), "--force")
    assert rc == 0, run_out
    rc, check_out = _cli("check", str(path))
    assert rc == 0, check_out
    got = {"run.stdout": _mask("run.stdout", run_out, out), "check.stdout": _mask("check.stdout", check_out)}
    for name in TEXT_FILES:
        if (out / name).exists():
            got[name] = _mask(name, (out / name).read_text(encoding="utf-8"))
    files = {p.name: (hashlib.sha256(p.read_bytes()).hexdigest() if p.suffix == ".png" else "")
             for p in sorted(out.iterdir())}
    got["files.json"] = json.dumps({"matplotlib": matplotlib.__version__, "files": files}, indent=1) + "\n"
    return got


def _split(text: str) -> tuple[list[str], list[str]]:
    """(the non-numeric pieces, the numbers) of a text."""
    return NUMBER.split(text), NUMBER.findall(text)


def differences(expected: str, got: str) -> list[str]:
    """What differs, line by line: a non-numeric byte, or a number by more than REL relative."""
    el, gl = expected.splitlines(), got.splitlines()
    if len(el) != len(gl):
        return [f"{len(gl)} lines, expected {len(el)}"]
    out = []
    for i, (e, g) in enumerate(zip(el, gl, strict=True)):
        if e == g:
            continue
        (et, en), (gt, gn) = _split(e), _split(g)
        if et != gt or len(en) != len(gn) or not all(
                a == b or math.isclose(float(a), float(b), rel_tol=REL, abs_tol=0.0)
                for a, b in zip(en, gn, strict=True)):
            out.append(f"line {i + 1}: expected {e!r}, got {g!r}")
    return out


def test_differences_sees_text_and_numbers():
    assert differences("a 1.0 b", "a 1.0000000000000002 b") == []      # 2e-16 relative: the same
    assert differences("a 1.0 b", "a 1.00001 b") != []
    assert differences("a 1.0 b", "a 1.0 c") != []
    assert differences("x\ny", "x") != []


@pytest.mark.slow
@pytest.mark.parametrize("preset", PRESETS)
def test_cli_outputs_are_the_recorded_ones(preset, tmp_path):
    """run and check print and write what they did when tests/golden/ was recorded."""
    import matplotlib
    got = produce(preset, tmp_path / "out")
    folder = GOLDEN / preset
    expected_names = sorted(p.name for p in folder.iterdir())
    assert sorted(got) == expected_names
    for name in expected_names:
        expected = (folder / name).read_text(encoding="utf-8")
        if name == "files.json":
            e, g = json.loads(expected), json.loads(got[name])
            assert sorted(e["files"]) == sorted(g["files"]), "the files written differ"
            if e["matplotlib"] == matplotlib.__version__:
                assert e["files"] == g["files"], "a figure's PNG differs (same matplotlib)"
            continue
        diff = differences(expected, got[name])
        assert not diff, f"{preset}/{name}:\n" + "\n".join(diff[:10])


def _main(argv: list[str]) -> int:
    import shutil
    import tempfile
    if argv[:1] == ["--write"]:
        for preset in PRESETS:
            with tempfile.TemporaryDirectory() as tmp:
                got = produce(preset, Path(tmp) / "out")
            folder = GOLDEN / preset
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir(parents=True)
            for name, text in got.items():
                (folder / name).write_text(text, encoding="utf-8")
            print(f"wrote {folder}")
        return 0
    if argv[:1] == ["--raw"] and len(argv) == 2:
        for preset in PRESETS:
            out = Path(argv[1]) / preset
            path = ROOT / "presets" / f"{preset}.json"
            rc, text = _cli("run", str(path), "--duration", DURATION, "--out", str(out), "--force")
            (Path(argv[1]) / f"{preset}.run.stdout").write_text(text, encoding="utf-8")
            rc2, text = _cli("check", str(path))
            (Path(argv[1]) / f"{preset}.check.stdout").write_text(text, encoding="utf-8")
            print(f"{preset}: run {rc}, check {rc2}")
        return 0
    print(__doc__)
    return 2


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(_main(sys.argv[1:]))
