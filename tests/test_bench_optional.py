"""`formation-designer bench` without its optional solver (issue 23 item 20): the README's install
(`pip install -e .`) has no osqp; the bench then leaves out the OSQP rows of section 3 with a note,
instead of ending with "internal error (ModuleNotFoundError: No module named 'osqp')"."""
from __future__ import annotations

import sys

import pytest


def _names(rows):
    return [r["solver"] for r in rows]


def test_qp_batch_without_osqp_skips_its_rows_with_a_note(monkeypatch):
    from app import bench
    monkeypatch.setitem(sys.modules, "osqp", None)           # `import osqp` raises ImportError
    rows, meta = bench.qp_batch(1, 1)
    assert not [n for n in _names(rows) if "OSQP" in n]
    assert meta["note"] == bench.OSQP_MISSING and "osqp is not installed" in meta["note"]
    # the other solvers are all there, each against the exact enumeration
    assert {"GPNN batched, warm (closed loop)", "DAQP, once per QP",
            "exact batched (enumeration, all rounds in one batch)"} <= set(_names(rows))
    assert all(r["max_error"] < 1e-6 and r["us_per_qp"] > 0 for r in rows)


def test_qp_batch_with_osqp_has_its_rows_and_no_note():
    pytest.importorskip("osqp")
    from app import bench
    rows, meta = bench.qp_batch(1, 1)
    assert [n for n in _names(rows) if "OSQP" in n] == ["OSQP default (set up once, updated)",
                                                         "OSQP eps 1e-6 (set up once, updated)"]
    assert "note" not in meta


def test_bench_main_prints_the_note_where_the_osqp_rows_would_be(monkeypatch, capsys):
    # main's section 3 alone (the other sections are stubbed: they are measured by the bench itself)
    from app import bench
    monkeypatch.setitem(sys.modules, "osqp", None)
    monkeypatch.setattr(bench, "paper_runs", lambda repeats: [])
    monkeypatch.setattr(bench, "network_pairs", lambda repeats, run: [])
    monkeypatch.setattr(bench, "scaling", lambda steps, sizes: [])
    monkeypatch.setattr(bench, "sweep_speedup", lambda *a, **k: [{"load_before": 0.0, "load_after": 0.0}])
    monkeypatch.setattr(bench, "avoidance", lambda *a, **k: [])
    real = bench.table
    monkeypatch.setattr(bench, "table", lambda rows, cols, title: real(rows, cols, title) if rows and "solver" in rows[0]
                        else title)
    assert bench.main(["--quick", "--repeats", "1"]) == 0
    out = capsys.readouterr().out
    assert out.count(bench.OSQP_MISSING) == 2 and "DAQP, once per QP" in out and "OSQP default" not in out
