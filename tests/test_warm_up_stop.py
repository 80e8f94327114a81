"""A designer stopped while its engine warms up says nothing is wrong (found in CI: a test that stopped its
designer early printed "warming up the engine ... failed" with a BrokenProcessPool traceback), while a warm-up
that really fails is still logged."""
from __future__ import annotations

import logging

import core
from app.gui import design_edits as gd
from app.gui.predictor import PredictionPool
from app.gui.server import _warm_up


def test_a_warm_up_cut_short_by_a_closed_pool_logs_no_error(caplog):
    preset = core.read_preset(gd.DEFAULT_PRESET)
    pool = PredictionPool(1)
    pool.close()
    with caplog.at_level(logging.DEBUG, logger="app.gui.server"):
        _warm_up(preset, pool)
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING], caplog.text
    assert "pool was closed" in caplog.text


def test_a_warm_up_that_fails_is_still_logged(caplog, monkeypatch):
    preset = core.read_preset(gd.DEFAULT_PRESET)
    pool = PredictionPool(1)
    try:
        def broken(sc):
            raise RuntimeError("no worker")
        monkeypatch.setattr(pool, "warm", broken)
        with caplog.at_level(logging.INFO, logger="app.gui.server"):
            _warm_up(preset, pool)
        assert any(r.levelno == logging.ERROR and "failed" in r.getMessage() for r in caplog.records), caplog.text
    finally:
        pool.close()
