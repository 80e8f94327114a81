"""Pins for core/network.py's survivors of mutation testing (issue 22; README "Mutation testing")."""
from __future__ import annotations

import numpy as np

from core.network import run_lengths


def test_run_lengths_counts_any_nonzero_entry_as_lost():
    # lost given as counts per period (0: delivered, any other: lost) is read as its truth value
    counts = np.array([[0, 3, 3, 0, 1], [2, 0, 0, 5, 7]])
    np.testing.assert_array_equal(run_lengths(counts), [2, 1, 1, 2])
    np.testing.assert_array_equal(run_lengths(counts), run_lengths(counts != 0))
