"""What the scene and the status line show of an imperfect network (docs/NETWORK.md), as arrays and text
(no viser): links down this period faded, the range circle around the selected robot, the live tree."""
from __future__ import annotations

import numpy as np

FADE = 0.8                  # a link down this period: its arrow's colour this far towards the background
BACKGROUND = np.array([235, 235, 235], float)
RANGE_COLOR = (120, 120, 120)
CIRCLE_SEGMENTS = 96


def faded_colours(cols: np.ndarray, up: np.ndarray) -> np.ndarray:
    """The arrows' colours (E, 3) uint8 with the links down (up (E,) False) faded towards the background;
    the order is the links' (core.network.links), which is the arrows' (look.edge_arrows)."""
    out = np.asarray(cols, float).copy()
    down = ~np.asarray(up, bool)
    out[down] = (1 - FADE) * out[down] + FADE * BACKGROUND
    return np.round(out).astype(np.uint8)


def circle(center: np.ndarray, r: float, z: float, n: int = CIRCLE_SEGMENTS) -> np.ndarray:
    """A circle of radius r m around center (2,) m at height z as line segments (n, 2, 3) float32."""
    a = np.linspace(0.0, 2 * np.pi, n + 1)
    p = np.c_[center[0] + r * np.cos(a), center[1] + r * np.sin(a), np.full(n + 1, z)]
    return np.stack([p[:-1], p[1:]], axis=1).astype(np.float32)


def network_status(net) -> str:
    """The status line's words on the network now (net: core.network.Network, or None: '')."""
    if net is None:
        return ""
    up = net.last_delivered
    tree = "yes" if net.spanning_tree else "**NO**"
    return (f" Network now: {int(up.sum())} of {len(up)} links carried this period's message; spanning tree of "
            f"those links: {tree}.")
