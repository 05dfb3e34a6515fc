"""Bounded time-history recorder for plots.

Keeps at most ``capacity`` samples: when full it drops every other stored sample and doubles
its stride, so memory is flat however long the run (the plots need a few thousand points, not
every period). Metrics are exact regardless (:mod:`.metrics`).
"""
import numpy as np


class DecimatingRecorder:
    """Record named fixed-size channels at a stride that doubles when the buffer fills."""

    def __init__(self, channels, capacity=4096):
        self.capacity = int(capacity)
        self.sizes = dict(channels)
        self.data = {k: np.empty((self.capacity, n)) for k, n in self.sizes.items()}
        self.count = 0
        self.stride = 1
        self._seen = 0

    def add(self, **values):
        """Offer one sample (every period); it is kept when it falls on the stride."""
        keep = self._seen % self.stride == 0
        self._seen += 1
        if not keep:
            return
        if self.count == self.capacity:
            for arr in self.data.values():
                half = arr[0:self.capacity:2].copy()
                arr[:len(half)] = half
            self.count = (self.capacity + 1) // 2
            self.stride *= 2
            if (self._seen - 1) % self.stride != 0:
                return
        for k, v in values.items():
            self.data[k][self.count] = v
        self.count += 1

    def arrays(self):
        """The kept samples: dict of arrays of shape (count, n)."""
        return {k: v[:self.count] for k, v in self.data.items()}
