"""Malformed presets (tests/malformed.py): each gives a clean error naming the field, quickly, and the
command line exits 2 with the message on stderr, no traceback, and writes nothing. Also the limits that
protect the machine, and that they leave room for the benchmark's 1000-follower presets."""
from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

import malformed
from core import PresetError, parse_preset, read_preset
from core.limits import MAX_FOLLOWERS, MAX_PRESET_BYTES, MAX_STEPS
from core.preset import MAX_ERRORS

ROOT = Path(__file__).resolve().parents[1]
CASES = malformed.corpus()
IDS = [c[0] for c in CASES]
BIG = 1024 * 1024


def budget(raw: bytes) -> float:
    """Seconds a case may take: generous, to catch hangs, not to benchmark (a few MB get more). A case takes
    about 0.1 s; on the loaded 2-core CI machine one took over 3 s, so the bound is far above that."""
    return 30.0 if len(raw) > BIG else 15.0


def env():
    e = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    e.pop("FORMATION_DESIGNER_DEBUG", None)
    return e


@pytest.fixture(scope="module")
def case_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("malformed")
    files = {}
    for cid, raw, _ in CASES:
        f = d / f"{cid}.json"
        f.write_bytes(raw)
        files[cid] = f
    return files


# ---------------------------------------------------------------- the corpus itself

def test_corpus_size_and_reproducible():
    hand, gen = malformed.hand_written(), malformed.generated()
    assert len(hand) >= 60 and len(hand) + len(gen) >= 200, (len(hand), len(gen))
    assert len(set(IDS)) == len(IDS)
    assert len({raw for _, raw, _ in CASES}) == len(CASES), "duplicate files"
    malformed._generated.cache_clear()
    again = malformed.generated()
    assert [c[1] for c in again] == [c[1] for c in gen], "the generated corpus is not reproducible"
    kinds = {cid.split("-", 2)[2] for cid, _, _ in gen}
    assert len(kinds) >= 15, kinds


def test_corpus_covers_the_issue_categories():
    ids = set(IDS)
    for needed in ("json-empty-file", "top-list", "json-bom", "bytes-latin1", "nan-leader-v",
                   "overflow-1e400-duration", "bool-as-N", "string-number-T", "followers-empty", "pose-2-numbers",
                   "offset-strings", "A-not-square", "A-diagonal-nonzero", "B-wrong-length", "edges-out-of-range",
                   "edges-self-loop", "edges-non-integer", "edges-weight-0", "edges-and-A", "neither-edges-nor-A",
                   "Nu-0", "N-0", "Nu-greater-than-N", "T-0", "T-negative", "v-min-equals-v-max",
                   "unknown-key-top", "unknown-key-nested", "schema-version-2", "schema-version-string",
                   "name-too-long", "file-10MB", "nest-100k-lists", "followers-over-limit", "steps-over-limit",
                   "file-several-MB-A-of-text"):
        assert needed in ids, needed
    assert any(len(raw) > 3 * BIG for _, raw, _ in CASES), "no file of several megabytes"


def test_browser_subset_is_refused_by_the_upload_path():
    """The browser tests upload these: the upload parser refuses each with the expected text."""
    from app.gui.design_edits import parse_upload
    subset = malformed.browser_subset()
    assert len(subset) >= 30 and any(malformed.over_gui_upload(c) for c in subset)
    for cid, raw, expected in subset:
        with pytest.raises(PresetError) as ei:
            parse_upload(raw)
        assert expected in str(ei.value), (cid, expected, str(ei.value)[:300])


def test_the_base_preset_is_valid():
    """The mutations are made of the paper's preset: without a mutation it is accepted."""
    parse_preset(malformed.dump(malformed.paper()))
    parse_preset(malformed.dump(malformed._with_followers(MAX_FOLLOWERS)))


# ---------------------------------------------------------------- the engine's parser

@pytest.mark.parametrize("cid,raw,expected", CASES, ids=IDS)
def test_parse_preset_rejects(cid, raw, expected):
    t0 = time.perf_counter()
    with pytest.raises(PresetError) as ei:
        parse_preset(raw)
    dt = time.perf_counter() - t0
    msg = str(ei.value)
    assert expected in msg, f"{cid}: {expected!r} not in {msg[:500]!r}"
    assert ei.value.errors and all(isinstance(e, str) and e for e in ei.value.errors)
    # one line per problem, and a bounded number of them (a junk matrix must not give a million lines)
    assert len(ei.value.errors) <= MAX_ERRORS + 1 and len(msg) < 20_000, (len(ei.value.errors), len(msg))
    assert dt < budget(raw), f"{cid}: {dt:.2f} s"


@pytest.mark.parametrize("cid", ["json-bom", "bytes-latin1", "file-10MB", "nest-100k-lists", "nan-leader-v",
                                 "followers-over-limit", "gen-000-wrong-type-text"])
def test_read_preset_rejects(cid, case_files):
    expected = {c[0]: c[2] for c in CASES}[cid]
    with pytest.raises(PresetError) as ei:
        read_preset(case_files[cid])
    assert expected in str(ei.value)


# ---------------------------------------------------------------- the command line, in process

def run_main(argv) -> tuple[int, str, str]:
    from app.cli import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main([str(a) for a in argv])
        except SystemExit as e:          # argparse's own errors exit (code 2) from inside main
            rc = e.code
    return rc, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("cid,raw,expected", CASES, ids=IDS)
def test_cli_rejects(cid, raw, expected, case_files, tmp_path, monkeypatch):
    monkeypatch.delenv("FORMATION_DESIGNER_DEBUG", raising=False)
    f = case_files[cid]
    out = tmp_path / "out"
    for argv in (["check", f], ["run", f, "--out", out]):
        t0 = time.perf_counter()
        rc, so, se = run_main(argv)
        assert rc == 2, (argv[0], rc, se[-2000:])
        assert expected in se, f"{argv[0]}: {expected!r} not in {se[:1000]!r}"
        assert str(f) in se and "invalid preset" in se
        assert "Traceback" not in se and "internal error" not in se
        assert so == ""
        assert time.perf_counter() - t0 < budget(raw) + 1
    assert not out.exists(), "run wrote an output folder for a malformed preset"


# ---------------------------------------------------------------- the command line, real processes

DRIVER = r"""
import contextlib, io, json, sys, time
from app.cli import main
files, out_root = json.loads(sys.argv[1]), sys.argv[2]
res = []
for i, f in enumerate(files):
    for argv in (["check", f], ["run", f, "--out", f"{out_root}/o{i}"]):
        so, se = io.StringIO(), io.StringIO()
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
            rc = main(argv)
        res.append([f, argv[0], rc, so.getvalue(), se.getvalue(), time.perf_counter() - t0])
print(json.dumps(res))
"""


def test_cli_batch_in_a_fresh_interpreter(case_files, tmp_path):
    """All cases through app.cli.main in one new process (as installed, no pytest around it)."""
    small = [c for c in CASES if len(c[1]) <= BIG]
    files = [str(case_files[c[0]]) for c in small]
    p = subprocess.run([sys.executable, "-c", DRIVER, json.dumps(files), str(tmp_path)], cwd=tmp_path, env=env(),
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "Traceback" not in p.stderr
    res = json.loads(p.stdout)
    assert len(res) == 2 * len(small)
    expected = {str(case_files[c[0]]): c[2] for c in small}
    bad = [(Path(f).stem, cmd, rc, se[:300]) for f, cmd, rc, so, se, dt in res
           if rc != 2 or expected[f] not in se or "Traceback" in se or so or dt > 3]
    assert not bad, bad[:10]
    assert not list(tmp_path.glob("o*")), "run wrote an output folder for a malformed preset"


SUBPROCESS_IDS = ["json-truncated", "bytes-utf16", "nan-in-A", "bool-as-N", "file-10MB", "nest-100k-objects",
                  "followers-100k", "steps-over-limit", "file-several-MB-A-of-text"]


@pytest.mark.parametrize("cid", SUBPROCESS_IDS)
def test_cli_subprocess(cid, case_files, tmp_path):
    """What a user types: python -m app.cli check|run FILE."""
    expected = {c[0]: c[2] for c in CASES}[cid]
    f = case_files[cid]
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "app.cli", "run", str(f), "--out", str(out)], cwd=tmp_path, env=env(),
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, p.stderr[-2000:]
    assert expected in p.stderr and "Traceback" not in p.stderr and p.stdout == ""
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_cli_check_subprocess_nonfinite_names_the_field(case_files, tmp_path):
    p = subprocess.run([sys.executable, "-m", "app.cli", "check", str(case_files["inf-mpc-Q"])], cwd=tmp_path,
                       env=env(), capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "mpc.Q: Infinity" in p.stderr and "Traceback" not in p.stderr


# ---------------------------------------------------------------- limits

def test_bool_and_text_are_not_numbers():
    """pydantic's lax mode reads true as 1 and "3" as 3: the schema refuses both where a number is expected."""
    d = malformed.paper()
    for path, bad in [("mpc.N", True), ("mpc.N", "3"), ("mpc.T", False), ("leader.v", "0.4"),
                      ("duration", True), ("graph.A.1.0", True), ("followers.0.pose.0", "3.5"),
                      ("solver.warm_start", 1), ("schema_version", "1"), ("coordination.max_rounds", True)]:
        with pytest.raises(PresetError, match=path.replace(".", r"\.")):
            parse_preset(malformed._set(d, path, bad))
    # integers still take a float that is a whole number, and floats take integers
    p = parse_preset(malformed._set(malformed._set(d, "mpc.N", 3.0), "mpc.T", 1))
    assert p.mpc.N == 3 and isinstance(p.mpc.N, int) and p.mpc.T == 1.0


def test_follower_limit_is_exact():
    parse_preset(malformed.dump(malformed._with_followers(MAX_FOLLOWERS)))
    with pytest.raises(PresetError, match=f"more than the limit of {MAX_FOLLOWERS}"):
        parse_preset(malformed.dump(malformed._with_followers(MAX_FOLLOWERS + 1)))


def test_step_limit_is_exact():
    d = malformed._set(malformed._set(malformed.paper(), "mpc.T", 0.5), "duration", 0.5 * MAX_STEPS)
    from core.scenario import Scenario
    assert Scenario.from_preset(parse_preset(d)).steps == MAX_STEPS
    with pytest.raises(PresetError, match=f"the limit is {MAX_STEPS} steps"):
        parse_preset(malformed._set(d, "duration", 0.5 * (MAX_STEPS + 1)))


def test_size_limit_is_exact(tmp_path):
    text = malformed.dump(malformed.paper())
    at = b" " * (MAX_PRESET_BYTES - len(text)) + text
    assert len(at) == MAX_PRESET_BYTES
    parse_preset(at)
    f = tmp_path / "at.json"
    f.write_bytes(at)
    read_preset(f)
    f.write_bytes(at + b" ")
    with pytest.raises(PresetError, match=f"larger than the limit of {MAX_PRESET_BYTES}"):
        read_preset(f)


@pytest.mark.skipif(not Path("/dev/zero").exists() or sys.platform == "win32", reason="no /dev/zero")
def test_endless_file_is_read_boundedly(tmp_path):
    """/dev/zero reports size 0: reading it whole would fill the memory; the read stops at the limit.
    In a child process with 2 GB of address space, so that a regression fails here instead of killing pytest."""
    code = ("import resource; resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))\n"
            "from core import read_preset, PresetError\n"
            "try:\n    read_preset('/dev/zero')\nexcept PresetError as e:\n    print(e)\n")
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env(), capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 0 and "larger than the limit" in p.stdout, (p.stdout, p.stderr[-2000:])
    rc, so, se = run_main(["check", "/dev/zero"])
    assert rc == 2 and "/dev/zero" in se and "internal error" not in se


def test_cli_bad_paths(tmp_path):
    for path, msg in [(tmp_path / "missing.json", "does not exist"), (tmp_path, "is a folder"),
                      ("bad\x00name.json", "not a usable path")]:
        rc, so, se = run_main(["check", path])
        assert rc == 2 and msg in se and "internal error" not in se, se


def test_cli_runs_the_1000_follower_benchmark_preset(tmp_path):
    """The limits leave room for real work: the speed benchmark's 1000-follower preset runs."""
    out = tmp_path / "out"
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "app.cli", "run", str(ROOT / "presets" / "swarm-tree-1000.json"),
                        "--duration", "0.5", "--out", str(out)], cwd=tmp_path, env=env(), capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    s = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert s["followers"] == 1000 and s["steps"] == 5 and s["diverged"] is False
    assert time.perf_counter() - t0 < 120
    # and the whole preset (30 s) is within the command line's limits
    from app.cli.run import MAX_ROBOT_STEPS
    from core import load_preset
    for name in ("swarm-tree-1000.json", "swarm-chain-1000.json"):
        sc = load_preset(ROOT / "presets" / name)
        assert sc.M <= MAX_FOLLOWERS and sc.steps <= MAX_STEPS and sc.M * sc.steps <= MAX_ROBOT_STEPS


@pytest.mark.parametrize("duration,expected", [("0.01", "shorter than one sampling period"),
                                               ("2e6", "less than or equal to 1000000"),
                                               ("nan", "finite number"), ("-1", "> 0"), ("abc", "not a number")])
def test_cli_duration_option_is_checked(duration, expected, tmp_path):
    out = tmp_path / "out"
    rc, so, se = run_main(["run", malformed.PAPER_PATH, "--duration", duration, "--out", out])
    assert rc == 2 and "--duration" in se and expected in se and "Traceback" not in se, se
    assert not out.exists()


def test_cli_step_limit_on_the_duration_option(tmp_path):
    d = malformed._set(malformed.paper(), "mpc.T", 0.02)
    f = tmp_path / "p.json"
    f.write_bytes(malformed.dump(d))
    rc, so, se = run_main(["run", f, "--duration", "900000", "--out", tmp_path / "out"])
    assert rc == 2 and "--duration" in se and f"the limit is {MAX_STEPS} steps" in se, se
    # within MAX_STEPS but beyond the command line's robot-steps limit: refused before simulating
    from app.cli.run import MAX_ROBOT_STEPS
    f.write_bytes(malformed.dump(malformed._with_followers(50)))
    duration = 0.1 * (MAX_ROBOT_STEPS // 50 + 1000)
    assert duration / 0.1 < MAX_STEPS
    t0 = time.perf_counter()
    rc, so, se = run_main(["run", f, "--duration", duration, "--out", tmp_path / "out"])
    assert time.perf_counter() - t0 < 10
    assert rc == 2 and "robot-steps" in se, se
    assert not (tmp_path / "out").exists()
