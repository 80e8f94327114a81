"""The soak's no-steady-climb figure (tests/soak_util.py): a one-off step of the server's RSS is no climb, a leak is.

The series are shaped like the soak's: a sample every 10 s over the last 70 % of 600 s (43 samples), RSS in MB
with the allocator's jitter; the soak fails at a climb of 1.5 MB/min.
"""
from __future__ import annotations

import numpy as np
import pytest

from soak_util import climb_mb_per_min

LIMIT = 1.5                                    # MB/min, tests/test_soak.py
T = np.arange(180.0, 601.0, 10.0)             # s


def _jitter(seed=0):
    return np.random.default_rng(seed).normal(0.0, 0.3, T.size)


def _step(at_s, mb):
    return np.where(T >= at_s, mb, 0.0)


def _plain_slope(y):
    return float(np.polyfit(T, y, 1)[0]) * 60.0


def test_hand_computed_cases():
    assert climb_mb_per_min([0, 10, 20, 30, 40], [100, 100, 100, 115, 115]) == pytest.approx(0.0, abs=1e-9)
    # rises 0, 10, 1: median 1, MAD 1, so 10 > 1 + 5 * 1.4826 stands out; (0, 0), (60, 0), (120, 0), (180, 1)
    # remain: slope 90 / 18000 MB/s = 0.3 MB/min
    assert climb_mb_per_min([0, 60, 120, 180], [0, 0, 10, 11]) == pytest.approx(0.3)
    assert climb_mb_per_min([0, 60, 120], [0, 1, 2]) == pytest.approx(1.0)        # even rises: none stands out
    assert climb_mb_per_min([0, 10, 20], [5, 4, 3]) == pytest.approx(-6.0)       # no rise: the plain slope
    assert climb_mb_per_min([0, 10], [0, 50]) == 0.0


@pytest.mark.parametrize("at_s", [200.0, 390.0, 590.0])
def test_a_one_off_step_is_no_climb(at_s):
    """issue 25's run beside the other tests: a one-off 15 MB step that the plain slope read as > 1.5 MB/min."""
    y = 150.0 + _jitter() + _step(at_s, 15.0)
    assert climb_mb_per_min(T, y) < LIMIT
    if at_s == 390.0:
        assert _plain_slope(y) > LIMIT          # what the soak's former check read


@pytest.mark.parametrize("rate", [1.6, 2.0, 6.0])         # just above the limit, too
def test_an_even_leak_is_caught_at_nearly_its_rate(rate):
    for seed in range(5):
        y = 150.0 + rate / 60.0 * T + _jitter(seed)
        c = climb_mb_per_min(T, y)
        assert c > LIMIT
        assert c == pytest.approx(rate, rel=0.05)


def test_a_lumpy_leak_is_caught():
    """A leak that shows as 1 MB arenas mapped every 30 s (2 MB/min)."""
    y = 150.0 + np.floor((T - T[0]) / 30.0) + _jitter()
    assert climb_mb_per_min(T, y) > LIMIT


def test_a_leak_with_a_one_off_step_is_still_caught():
    y = 150.0 + 2.0 / 60.0 * T + _step(400.0, 15.0) + _jitter()
    assert climb_mb_per_min(T, y) > LIMIT


def test_two_steps_count():
    y = 150.0 + _step(300.0, 15.0) + _step(480.0, 15.0) + _jitter()
    assert climb_mb_per_min(T, y) > LIMIT
