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
docs/sensor-link-protocol.md).

Jumps: an observation more than ``reset_threshold_s`` below the estimate cannot be latency
(host clock stepped back): the estimate drops to it at once and a reset is counted. One more
than ``reset_threshold_s`` above it is either a stall (the host read a backlog late: a starved
process, a busy USB host) or a forward step of the host clock. A stall drains and the
observations come back down; a clock step stays. So the estimate is kept (the stamps stay on
the MCU's clock, as they must for a backlog) and the frame is counted as ``stalled_frames``;
only when every observation stays that far above for ``step_confirm_s`` of MCU time is it a
clock step: the estimate restarts there (a reset). An MCU reboot or a reconnect resets it from
outside (:meth:`reset`).
"""
from typing import Optional


class ClockSync:
    """Map unwrapped MCU microseconds to host nanoseconds."""

    def __init__(self, max_drift_ppm: float = 500.0, reset_threshold_s: float = 0.5,
                 step_confirm_s: float = 2.0):
        if not (max_drift_ppm >= 0 and reset_threshold_s > 0 and step_confirm_s >= 0):
            raise ValueError('ClockSync: max_drift_ppm >= 0, reset_threshold_s > 0 and '
                             f'step_confirm_s >= 0 (got {max_drift_ppm}, {reset_threshold_s}, '
                             f'{step_confirm_s})')
        self.max_drift = max_drift_ppm * 1e-6
        self.reset_threshold_ns = int(reset_threshold_s * 1e9)
        self.step_confirm_us = int(step_confirm_s * 1e6)
        self.offset_ns: Optional[int] = None
        self.last_latency_ns = 0
        self.resets = 0
        self.stalled_frames = 0         # read more than reset_threshold_s late, estimate kept
        self._t_mcu_us = 0
        self._high_since_us: Optional[int] = None

    def reset(self) -> None:
        """Forget the offset (reconnect or MCU reboot)."""
        self.offset_ns = None
        self._high_since_us = None

    def update(self, t_mcu_us: int, t_host_ns: int) -> int:
        """Feed one observation; return the host-time stamp (ns) of the MCU sample."""
        observed = t_host_ns - t_mcu_us * 1000
        if self.offset_ns is None:
            self.offset_ns = observed
            self._high_since_us = None
        elif observed < self.offset_ns:
            if self.offset_ns - observed > self.reset_threshold_ns:
                self.resets += 1           # the host clock stepped back
            self.offset_ns = observed
            self._high_since_us = None
        elif observed - self.offset_ns > self.reset_threshold_ns:
            if self._high_since_us is None:
                self._high_since_us = t_mcu_us
            if t_mcu_us - self._high_since_us >= self.step_confirm_us:
                self.resets += 1           # late for step_confirm_s on end: a clock step
                self.offset_ns = observed
                self._high_since_us = None
            else:
                self.stalled_frames += 1   # a stall: the stamp stays on the MCU's clock
        else:
            self._high_since_us = None
            elapsed_ns = max(0, t_mcu_us - self._t_mcu_us) * 1000
            self.offset_ns = min(observed, self.offset_ns + int(self.max_drift * elapsed_ns))
        self._t_mcu_us = t_mcu_us
        self.last_latency_ns = observed - self.offset_ns
        return t_mcu_us * 1000 + self.offset_ns
