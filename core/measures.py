"""Error measures of poses and consensus errors, arrays in and out: the shape, centroid and heading errors,
the largest consensus error and the settling time. core.metrics (the summary of a run) and core.timeline
(the phase summary) both use them; core.metrics is their documented home and has them too.
"""
from __future__ import annotations

import numpy as np


def shape_error(poses: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """max_ij ||(p_i - p_j) - (P_i - P_j)||_inf, m; poses (..., M, 3), offsets (M, 2) -> (...)."""
    d = poses[..., :2] - offsets
    return (d.max(axis=-2) - d.min(axis=-2)).max(axis=-1)


def centroid_error(poses: np.ndarray, leader: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Distance of the followers' centroid from leader + mean offset, m; -> (...)."""
    c = poses[..., :2].mean(axis=-2) - leader[..., :2] - offsets.mean(axis=0)
    return np.hypot(c[..., 0], c[..., 1])


def heading_error(poses: np.ndarray, leader: np.ndarray) -> np.ndarray:
    """max_i |theta_i - theta_L| wrapped to [-pi, pi], rad."""
    d = poses[..., 2] - leader[..., None, 2]
    return np.abs((d + np.pi) % (2 * np.pi) - np.pi).max(axis=-1)


def largest_error(e1: np.ndarray, e2: np.ndarray) -> np.ndarray:
    """Largest |e1| (rad) or |e2| component (m) over the followers: e1 (..., M), e2 (..., M, 2) -> (...)."""
    return np.maximum(np.abs(e1).max(axis=-1, initial=0.0), np.abs(e2).max(axis=(-2, -1), initial=0.0))



def settling_time(t: np.ndarray, err: np.ndarray, tol: float) -> float | None:
    """First time after which err stays below tol for the rest of the run, or None."""
    bad = np.flatnonzero(~(err < tol))
    if not len(bad):
        return float(t[0])
    if bad[-1] + 1 >= len(t):
        return None
    return float(t[bad[-1] + 1])
