"""The soak's no-steady-climb figure (tests/test_soak.py), apart to be tested on its own (test_soak_climb.py)."""
from __future__ import annotations

import numpy as np

STEP_SIGMAS = 5.0


def climb_mb_per_min(t_s, rss_mb) -> float:
    """Steady RSS climb, MB/min: the least-squares slope of rss_mb (MB) over t_s (s), both shape (n,), after the
    single largest rise between two consecutive samples is taken out (the later samples lowered by it) if it
    stands out: more than STEP_SIGMAS robust standard deviations (1.4826 MAD) above the median rise.

    A leak grows the memory in every part of the window: an even one has no rise that stands out, so its
    slope is kept whole; a lumpy one loses one lump of many. A one-off step (an allocator's arena, a cache
    filled once) is one rise that stands out, removed whole. Two or more steps still count. 0.0 with fewer
    than 3 samples.
    """
    t = np.asarray(t_s, float)
    y = np.asarray(rss_mb, float)
    if t.size < 3:
        return 0.0
    d = np.diff(y)
    i = int(np.argmax(d))
    med = float(np.median(d))
    if d[i] > 0 and d[i] > med + STEP_SIGMAS * 1.4826 * float(np.median(np.abs(d - med))):
        y = y.copy()
        y[i + 1:] -= d[i]
    return float(np.polyfit(t, y, 1)[0]) * 60.0
