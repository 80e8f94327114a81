"""Preallocated time series: the record a Simulation keeps and views read without copying."""
from __future__ import annotations

import numpy as np


class Ring:
    """The last ``cap`` samples of one fixed shape, oldest first.

    Samples live in one preallocated array; ``view()`` is a slice of it (no copy) until the ring has
    wrapped, a copy after. With ``grow=True`` nothing is dropped: the array doubles when full (a whole
    run whose length may change while it runs).
    """

    def __init__(self, cap: int, grow: bool = False):
        """cap: samples kept; the sample shape and dtype are those of the first sample appended."""
        self.cap = max(int(cap), 1)
        self.grow = grow
        self._a: np.ndarray | None = None
        self._n = 0          # samples held (<= cap)
        self._i = 0          # where the next sample goes, in [0, cap)

    def __len__(self) -> int:
        return self._n

    @property
    def nbytes(self) -> int:
        """Bytes the ring holds (its preallocated array; 0 before the first sample)."""
        return 0 if self._a is None else int(self._a.nbytes)

    def append(self, x) -> None:
        """Add one sample (same shape as the first); the oldest is dropped when full (unless growable)."""
        a = self._a
        if a is None:
            x = np.asarray(x)
            a = self._a = np.zeros((self.cap, *x.shape), x.dtype)
        elif self._n == self.cap and self.grow:
            a = self._a = np.concatenate([a, np.zeros_like(a)])
            self._i, self.cap = self.cap, 2 * self.cap
        a[self._i] = x
        self._i = (self._i + 1) % self.cap
        if self._n < self.cap:
            self._n += 1

    def view(self, empty_shape: tuple[int, ...] = ()) -> np.ndarray:
        """The samples held, oldest first, (n, *shape), read-only; a view valid until the next append
        (a copy once the ring has wrapped). Before the first sample: an empty (0, *empty_shape) array."""
        a = self._a
        if a is None:
            return np.zeros((0, *empty_shape))
        if self._n < self.cap or self._i == 0:
            v = a[: self._n]
        else:
            v = np.concatenate([a[self._i:], a[: self._i]])
        v.flags.writeable = False
        return v
