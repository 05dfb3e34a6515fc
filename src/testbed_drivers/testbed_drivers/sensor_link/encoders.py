"""Wheel angle and speed from the MCU's int32 quadrature counts and u32 microsecond stamps.

* Counter wrap-around: count differences are taken modulo 2^32 and mapped to -2^31 .. 2^31-1,
  so an int32 counter that wraps from +2147483647 to -2147483648 moves the wheel by one count.
  Timestamps (``micros()``, u32, wrap after 2^32 us = 71.6 min) are unwrapped the same way.
* Speed: counts over MCU time (never host receive time) across a sliding window of at least
  ``velocity_window_s`` (quantisation: 1 count per window).
* Spike rejection: a sample is physically impossible, and dropped, when its count step exceeds
  ``max_speed * dt + margin`` (speed bound) or, with ``max_accel_rad_s2 > 0``, deviates from the
  step predicted by the current speed by more than the acceleration bound allows
  (``a_max * dt * (1.5 dt + window) + margin``). The second test also catches a 100x spike of a
  small count that the speed bound alone would accept. A dropped sample does not move the
  reference; ``rebase_after`` consecutive rejected samples that agree with each other are
  accepted as a real counter discontinuity (the wheel angle stays continuous).
"""
import collections
import math
from typing import List, NamedTuple, Optional, Sequence, Tuple

U32 = 1 << 32


def wrap_int32_delta(new: int, old: int) -> int:
    """Return ``new - old`` for int32 counters, modulo 2^32, in -2^31 .. 2^31 - 1."""
    return ((new - old + (1 << 31)) & 0xFFFFFFFF) - (1 << 31)


def wrap_u32_delta(new: int, old: int) -> int:
    """Return the forward difference ``new - old`` of u32 timestamps, modulo 2^32."""
    return (new - old) & 0xFFFFFFFF


class WheelState(NamedTuple):
    """Accepted encoder sample, relative to the body."""

    t_us: int  # unwrapped MCU time of the sample
    positions_rad: Tuple[float, ...]
    velocities_rad_s: Tuple[float, ...]


class _Wheel:
    __slots__ = ('last_count', 'position', 'history', 'speed', 'pending')

    def __init__(self, count: int, t_us: int):
        self.last_count = count
        self.position = count  # unwrapped counts
        self.history = collections.deque([(t_us, count)])
        self.speed = None  # counts per microsecond; None until two samples
        self.pending: List[Tuple[int, int]] = []  # rejected (t_us, raw count) samples


class WheelEncoders:
    """Tracks N wheels; :meth:`update` returns a :class:`WheelState` or None (dropped)."""

    def __init__(self, counts_per_rev: int, max_speed_rad_s: float,
                 max_accel_rad_s2: float = 0.0, margin_counts: int = 4,
                 velocity_window_s: float = 0.02, directions: Sequence[int] = (1, 1, 1),
                 rebase_after: int = 3):
        if counts_per_rev <= 0:
            raise ValueError(f'counts_per_rev must be positive, got {counts_per_rev}')
        if max_speed_rad_s <= 0:
            raise ValueError(f'max_speed_rad_s must be positive, got {max_speed_rad_s}')
        self.counts_per_rev = int(counts_per_rev)
        self.rad_per_count = 2 * math.pi / counts_per_rev
        self.max_counts_per_us = max_speed_rad_s / self.rad_per_count * 1e-6
        self.max_accel_counts_per_us2 = max(0.0, max_accel_rad_s2) / self.rad_per_count * 1e-12
        self.margin_counts = margin_counts
        self.window_us = max(0.0, velocity_window_s) * 1e6
        self.directions = tuple(int(d) for d in directions)
        if any(d not in (-1, 1) for d in self.directions):
            raise ValueError(f'directions must be +1 or -1, got {list(directions)}')
        self.rebase_after = rebase_after
        self.n = len(self.directions)
        self.spikes_rejected = [0] * self.n
        self.rebases = [0] * self.n
        self.timestamp_errors = 0
        self.resets = 0
        self.reset()

    def reset(self) -> None:
        """Forget the reference (port reopened, MCU rebooted); the next sample is a baseline."""
        self._wheels: Optional[List[_Wheel]] = None
        self._t_raw = None
        self._t = 0
        self.resets += 1

    def _limits(self, wheel: _Wheel, dt: int) -> Tuple[float, float]:
        speed_limit = self.max_counts_per_us * dt + self.margin_counts
        if self.max_accel_counts_per_us2 <= 0 or wheel.speed is None:
            return speed_limit, -1.0
        accel_limit = (self.max_accel_counts_per_us2 * dt * (1.5 * dt + self.window_us)
                       + self.margin_counts + 1)
        return speed_limit, accel_limit

    def update(self, counts: Sequence[int], t_us: int) -> Optional[WheelState]:
        """Feed one encoder frame (raw int32 counts, u32 MCU time in microseconds)."""
        if len(counts) != self.n:
            raise ValueError(f'expected {self.n} counts, got {len(counts)}')
        if self._wheels is None:
            self._t_raw = t_us
            self._t = t_us
            self._wheels = [_Wheel(c, t_us) for c in counts]
            return None
        dt = wrap_u32_delta(t_us, self._t_raw)
        if dt == 0 or dt >= 1 << 31:
            # Repeated or backwards timestamp: cannot compute a rate; treat as a glitch.
            self.timestamp_errors += 1
            return None
        self._t_raw = t_us
        self._t += dt
        t = self._t
        ok = True
        for i, (wheel, count) in enumerate(zip(self._wheels, counts)):
            delta = wrap_int32_delta(count, wheel.last_count)
            dt_w = t - wheel.history[-1][0]  # since this wheel's last accepted sample
            speed_limit, accel_limit = self._limits(wheel, dt_w)
            bad = abs(delta) > speed_limit
            if not bad and accel_limit >= 0:
                bad = abs(delta - wheel.speed * dt_w) > accel_limit
            if bad:
                ok = False
                self.spikes_rejected[i] += 1
                self._maybe_rebase(i, wheel, count, t)
                continue
            wheel.pending.clear()
            wheel.last_count = count
            wheel.position += delta
            hist = wheel.history
            hist.append((t, wheel.position))
            while len(hist) > 2 and t - hist[1][0] >= self.window_us:
                hist.popleft()
            t0, p0 = hist[0]
            wheel.speed = (wheel.position - p0) / (t - t0)
        if not ok:
            return None
        k = self.rad_per_count
        d = self.directions
        return WheelState(
            t,
            tuple(d[i] * w.position * k for i, w in enumerate(self._wheels)),
            tuple(d[i] * w.speed * 1e6 * k for i, w in enumerate(self._wheels)))

    def _maybe_rebase(self, i: int, wheel: _Wheel, count: int, t: int) -> None:
        pending = wheel.pending
        if pending:
            t_prev, c_prev = pending[-1]
            if abs(wrap_int32_delta(count, c_prev)) > (self.max_counts_per_us * (t - t_prev)
                                                       + self.margin_counts):
                pending.clear()
        pending.append((t, count))
        if len(pending) < self.rebase_after:
            return
        # A consistent new counter level: accept it as a discontinuity of the counter (not of
        # the wheel). Keep the angle continuous: extrapolate with the last speed estimate.
        t_first = pending[0][0]
        t_last_ok = wheel.history[-1][0]
        speed = wheel.speed or 0.0
        bridge = round(speed * (t_first - t_last_ok))
        new_speed = (wrap_int32_delta(pending[-1][1], pending[0][1])
                     / (pending[-1][0] - pending[0][0]))
        wheel.position += bridge + wrap_int32_delta(count, pending[0][1])
        wheel.last_count = count
        wheel.history = collections.deque([(t, wheel.position)])
        wheel.speed = new_speed
        pending.clear()
        self.rebases[i] += 1
