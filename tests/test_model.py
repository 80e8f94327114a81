"""Kinematics and the transform (7)-(8) against finite differences and fine integration."""
import numpy as np
import pytest

from core.model import propagate_xi_physical, transform, u2_from_v, unicycle_rhs, unicycle_step, v_from_u2, xi_rhs

rng = np.random.default_rng(7)


@pytest.mark.parametrize("s", [1.0, -1.0])
def test_transform_dynamics_match_finite_differences(s):
    """dz/dt along the exact unicycle equals (8) with |u1| replaced by s*u1, for either fixed sign s
    (NOTES item 8)."""
    alpha = 1.3
    for _ in range(200):
        pose = rng.uniform([-5, -5, -4], [5, 5, 4])
        off = rng.uniform(-1, 1, 2)
        v, w = rng.uniform(-3, 3), rng.uniform(-2, 2)
        h = 1e-5
        zp = transform(unicycle_step(pose, v, w, h), off, alpha, s)
        zm = transform(unicycle_step(pose, v, w, -h), off, alpha, s)
        fd = (zp - zm) / (2 * h)
        z = transform(pose, off, alpha, s)
        u2 = u2_from_v(v, w, z[2], alpha)
        model = np.concatenate([[w], xi_rhs(z[1:], w, u2, alpha, s)])
        assert np.allclose(fd, model, atol=1e-6, rtol=1e-6)


def test_unicycle_step_is_exact_arc():
    """Exact step against RK4 with 2000 substeps of (3), including omega = 0."""
    for w in [0.0, 0.2, -1.7, 4.9]:
        pose = np.array([1.0, -2.0, 0.7])
        v, T = 1.4, 0.1
        x = pose.copy()
        n = 2000
        dt = T / n
        for _ in range(n):
            k1 = unicycle_rhs(x, v, w)
            k2 = unicycle_rhs(x + dt / 2 * k1, v, w)
            k3 = unicycle_rhs(x + dt / 2 * k2, v, w)
            k4 = unicycle_rhs(x + dt * k3, v, w)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        assert np.allclose(unicycle_step(pose, v, w, T), x, atol=1e-12)


def test_input_transform_round_trip():
    v, w, z3 = rng.normal(size=3)
    assert np.isclose(v_from_u2(u2_from_v(v, w, z3, 0.7), w, z3, 0.7), v)


def test_physical_hold_prediction_is_euler_of_11():
    """propagate_xi_physical = Euler steps of (11) with u2 recomputed from the held v at each step."""
    xi0 = np.array([0.3, -0.8])
    v, w, T, a, s = 0.4, 0.2, 0.1, 1.0, 1.0
    out = propagate_xi_physical(xi0, v, w, 4, T, a, s)
    x = xi0.copy()
    for p in range(4):
        x = x + T * xi_rhs(x, w, u2_from_v(v, w, x[1], a), a, s)
        assert np.allclose(out[p], x, atol=1e-15)
