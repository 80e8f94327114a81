"""The engine's formulas with alpha != 1 (issue 12): the paper's case has alpha = 1, where alpha, alpha^2
and alpha^3 coincide and a wrong power passes every check. The u2 bounds of NOTES item 6 again, at
alpha = 1.7, on both backends."""
from __future__ import annotations

import pytest
from test_engine_checks import test_u2_bounds_map_the_speed_limits_exactly as u2_bounds_check


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_u2_bounds_map_the_speed_limits_exactly_with_alpha_1_7(paper, backend):
    u2_bounds_check(paper.with_preset_changes(mpc={"alpha": 1.7}), backend)
