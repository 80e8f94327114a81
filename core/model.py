"""Kinematics and the consensus transform (7)-(8), (11), (12).

Arrays are batched over robots on the first axis: a pose is (..., 3) = [x m, y m, theta rad].
"""
from __future__ import annotations

import numpy as np


def common_sign(omega_L: float) -> float:
    """s = sign(omega_L), +1 when omega_L = 0 (NOTES item 8: one sign for every robot)."""
    return -1.0 if omega_L < 0 else 1.0


def scenario_sign(sc) -> float:
    """The sign s of a scenario's transform: its phase's (core.timeline) if set, else common_sign(omega_L)."""
    s = getattr(sc, "sign", None)
    return common_sign(sc.omega_L) if s is None else float(s)


def with_leader(followers: np.ndarray, leader) -> np.ndarray:
    """Followers' rows (M, ...) with the leader's row appended (M + 1, ...): one batch for both."""
    out = np.empty((followers.shape[0] + 1,) + followers.shape[1:])
    out[:-1] = followers
    out[-1] = leader
    return out


def start_headings(poses: np.ndarray, theta_L: float) -> np.ndarray:
    """Start poses (M, 3) whose headings lie within pi of the leader's heading theta_L (rad).

    A heading is an angle: one more than pi away from the leader's is replaced by the same angle
    within [-pi, pi) of theta_L, so the robot turns the short way (NOTES item 11 keeps theta continuous
    from there on). Headings already within pi are returned unchanged, bit for bit."""
    d = poses[:, 2] - theta_L
    far = np.abs(d) > np.pi
    if not far.any():
        return poses.copy()
    out = poses.copy()
    out[far, 2] = theta_L + (np.remainder(d[far] + np.pi, 2 * np.pi) - np.pi)
    return out


def transform(pose: np.ndarray, offset: np.ndarray, alpha: float, s: float) -> np.ndarray:
    """z = [z1, z2, z3] of (7) with |u1| -> s*u1; pose (..., 3), offset (..., 2) -> (..., 3)."""
    x = pose[..., 0] - offset[..., 0]
    y = pose[..., 1] - offset[..., 1]
    th = pose[..., 2]
    c, sn = np.cos(th), np.sin(th)
    out = np.empty(np.shape(th) + (3,))
    out[..., 0] = th
    out[..., 2] = z3 = x * sn - y * c
    out[..., 1] = x * c + y * sn + alpha * s * z3
    return out


def unicycle_step(pose: np.ndarray, v, omega, T) -> np.ndarray:
    """Exact unicycle over one period T s (a float, or one per pose) with constant (v m/s, omega rad/s):
    a circular arc."""
    th = pose[..., 2]
    half = 0.5 * omega * T
    arc = v * T * np.sinc(half / np.pi)          # v T sin(half)/half, stable at omega = 0
    out = np.empty(np.broadcast_shapes(pose.shape, np.shape(arc) + (3,)))
    out[..., 0] = pose[..., 0] + arc * np.cos(th + half)
    out[..., 1] = pose[..., 1] + arc * np.sin(th + half)
    out[..., 2] = th + omega * T
    return out


def unicycle_rhs(pose: np.ndarray, v, omega) -> np.ndarray:
    """(3): d/dt [x, y, theta]."""
    return np.stack([v * np.cos(pose[..., 2]), v * np.sin(pose[..., 2]),
                     np.broadcast_to(omega, pose.shape[:-1])], axis=-1)


def xi_rhs(xi: np.ndarray, u1, u2, alpha: float, s: float) -> np.ndarray:
    """(11) with |u1| -> s*u1: d/dt [z2, z3] for transformed inputs (u1 = omega, u2); xi (..., 2)."""
    a = alpha * s * u1
    return np.stack([u2 + a * xi[..., 0], u1 * xi[..., 0] - a * xi[..., 1]], axis=-1)


def u2_from_v(v, omega, z3, alpha: float):
    """(7): u2 = v - (1 + alpha^2) omega z3."""
    return v - (1.0 + alpha * alpha) * omega * z3


def v_from_u2(u2, omega, z3, alpha: float):
    """(12): v = u2 + (1 + alpha^2) omega z3."""
    return u2 + (1.0 + alpha * alpha) * omega * z3


def propagate_xi_physical(xi0: np.ndarray, v, omega, N: int, T: float, alpha: float, s: float) -> np.ndarray:
    """Euler prediction of xi over N steps with physical (v, omega) held; xi0 (..., 2) -> (..., N, 2)."""
    out = np.empty(xi0.shape[:-1] + (N, 2))
    x2, x3 = xi0[..., 0], xi0[..., 1]
    Tv, Tw = T * v, T * omega
    Ta, k2 = alpha * s * Tw, (1.0 + alpha * alpha) * Tw
    for p in range(N):      # (11) with u2 = v - (1 + alpha^2) omega z3 substituted
        x2, x3 = x2 + Tv - k2 * x3 + Ta * x2, x3 + Tw * x2 - Ta * x3
        out[..., p, 0], out[..., p, 1] = x2, x3
    return out
