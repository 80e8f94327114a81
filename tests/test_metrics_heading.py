"""Two metrics on hand-built data where the paper's case cannot tell a wrong sign (issue 12): the heading
error against a leader whose heading is not 0, and the u2 overrides of the safety filter counted per step."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from core import metrics


def test_heading_error_is_relative_to_the_leaders_heading():
    leader = np.array([0.0, 0.0, 1.0])
    poses = np.array([[0.0, 0.0, 1.1], [0.0, 0.0, 0.7]])
    assert abs(metrics.heading_error(poses, leader) - 0.3) < 1e-12
    wrapped = np.array([[0.0, 0.0, -np.pi + 0.05]])                     # 0.1 rad from pi - 0.05, across the cut
    assert abs(metrics.heading_error(wrapped, np.array([0.0, 0.0, np.pi - 0.05])) - 0.1) < 1e-12


def test_u2_overrides_by_the_safety_filter_are_counted_per_step():
    K, M = 4, 2
    sc = SimpleNamespace(M=M, alpha=1.0, v_min=-5.0, v_max=5.0, omega_max=1.0, dv_max=0.5, domega_max=0.3)
    v = np.array([[0.0, 0.0], [1.0, 1.0], [0.0, 2.0], [0.0, 2.0]])     # jumps of 1 at steps 1 and 2 (and 2 at 2)
    avoided = np.array([[False, False], [True, True], [True, True], [False, False]])
    r = SimpleNamespace(scenario=sc, v=v, omega=np.zeros((K, M)), z=np.zeros((K + 1, M, 3)), avoided=avoided)
    out = metrics.limit_violations(r)
    assert out["du2_by_avoidance"] == 2 and out["du2"] == 0            # both steps the filter's, none a violation
