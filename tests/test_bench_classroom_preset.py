"""`bench --classroom N --preset FILE`: a classroom playing another design than the paper's (issue 25: what a
60-follower design costs a session), and a bad --preset refused with the field named."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from app.bench.classroom import classroom_tables
from app.classroom import load as cr

ROOT = Path(__file__).resolve().parents[1]


def test_the_classroom_plays_the_given_design_for_the_given_time(tmp_path):
    src = ROOT / "presets" / "large-16.json"
    out = json.loads(Path(cr.classroom_preset(321.0, str(tmp_path), str(src))).read_text())
    want = json.loads(src.read_text())
    assert out["duration"] == 321.0
    assert {k: v for k, v in out.items() if k != "duration"} == {k: v for k, v in want.items() if k != "duration"}
    paper = json.loads(Path(cr.classroom_preset(12.0, str(tmp_path))).read_text())
    assert len(paper["followers"]) == 5 and paper["duration"] == 12.0


def test_the_table_names_the_design_and_its_size():
    row = {"processes": 1, "sessions": 1, "duration": 75.0, "warm_t": 10.0, "seconds": 20.0, "design": "tree-60.json",
           "followers": 60, "samples": {}, "drags": 0, "load_1min": [1.0, 1.0], "timeouts": {},
           **{k: 0.1 for k in ("click_status_p50_s", "click_status_p95_s", "edit_title_p50_s", "edit_title_p95_s",
                               "edit_prediction_p50_s", "edit_prediction_p95_s", "drag_prediction_p95_s",
                               "kB_s_per_client", "messages_s_per_client", "server_cores", "cores_per_session",
                               "run_speed_min", "run_speed_p50")}}
    text = classroom_tables([row])
    assert "Classroom: tree-60.json (60 followers, 75 s runs)" in text


def test_a_bad_preset_exits_2_and_names_the_option(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema_version": 1, "name": "x"}')
    for path in (str(tmp_path / "none.json"), str(bad)):
        p = subprocess.run([sys.executable, "-m", "app.cli", "bench", "--classroom", "1", "--preset", path],
                           cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert p.returncode == 2, (p.stdout, p.stderr)
        assert "--preset:" in p.stderr and "Traceback" not in p.stderr, p.stderr
