"""MCU clock -> host clock mapping by offset tracking with minimum-latency filtering.

Every frame carries the MCU time ``t_mcu`` (unwrapped microseconds) of its sample; the host
notes its own time ``t_host`` when the bytes are read. ``t_host - t_mcu = offset + latency``,
with latency >= 0 (serial transmission, USB polling, scheduling). The smallest observed value is
the best estimate of ``offset + minimum latency``, so the estimate drops immediately to any lower
observation and otherwise may only rise at the maximum relative drift of the two clocks
(``max_drift_ppm``, crystal + host clock), which lets it follow a slower MCU clock without being
pulled up by latency outliers. Message stamps are ``t_mcu + offset``: they are spaced like the
MCU sample times (no host jitter) and lag the true sample instant by the minimum link latency
(for a frame at 250 kbaud about 1 ms of wire time plus the USB frame, documented in
docs/sensor-link-protocol.md). A jump of the observed offset by more than ``reset_threshold_s``
(host clock step, MCU reboot) restarts the estimate.
"""
from typing import Optional


class ClockSync:
    """Map unwrapped MCU microseconds to host nanoseconds."""

    def __init__(self, max_drift_ppm: float = 500.0, reset_threshold_s: float = 0.5):
        self.max_drift = max_drift_ppm * 1e-6
        self.reset_threshold_ns = int(reset_threshold_s * 1e9)
        self.offset_ns: Optional[int] = None
        self.last_latency_ns = 0
        self.resets = 0
        self._t_mcu_us = 0

    def reset(self) -> None:
        """Forget the offset (reconnect or MCU reboot)."""
        self.offset_ns = None

    def update(self, t_mcu_us: int, t_host_ns: int) -> int:
        """Feed one observation; return the host-time stamp (ns) of the MCU sample."""
        observed = t_host_ns - t_mcu_us * 1000
        if self.offset_ns is None or abs(observed - self.offset_ns) > self.reset_threshold_ns:
            if self.offset_ns is not None:
                self.resets += 1
            self.offset_ns = observed
        elif observed < self.offset_ns:
            self.offset_ns = observed
        else:
            elapsed_ns = max(0, t_mcu_us - self._t_mcu_us) * 1000
            self.offset_ns = min(observed, self.offset_ns + int(self.max_drift * elapsed_ns))
        self._t_mcu_us = t_mcu_us
        self.last_latency_ns = observed - self.offset_ns
        return t_mcu_us * 1000 + self.offset_ns
