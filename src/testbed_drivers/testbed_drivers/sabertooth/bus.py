"""Sabertooth driver core: volts -> command values, safety gate and command streaming.

Pure Python (no rclpy); the ROS node only forwards messages and a timer tick to
:class:`SabertoothDriverCore`. Times are seconds from a monotonic clock (hardware watchdogs
must not follow simulated ROS time).

Safety rules implemented here (the node adds nothing to them):

* every :meth:`SabertoothDriverCore.step` writes one command per wheel (fixed-rate stream);
* output is 0 V when there is no command, the command is older than ``command_timeout_s``,
  the e-stop is latched, more than one node publishes commands, the last message was
  rejected (wrong length, NaN/inf), the battery voltage needed for compensation is unknown,
  or the link has just been (re)opened, the e-stop reset or the second publisher gone and no
  new command has arrived since (a stale non-zero command is never resumed);
* e-stop (:class:`EstopLatch`): ``true`` latches at once (zero written in the same call) and
  stays; ``false`` is only counted; :meth:`SabertoothDriverCore.reset_estop` clears it, and is
  refused while a ``true`` arrived less than :data:`ESTOP_HOLD_S` ago (an e-stop source
  repeats ``true`` at >= 2 Hz while it is active);
* one writer: while the node reports more than one publisher on its command topic
  (:meth:`SabertoothDriverCore.set_command_publishers`), output is 0 V and the status ERROR;
* on every (re)open: set the driver's own serial timeout, then command zero;
* :meth:`SabertoothDriverCore.shutdown` writes zero to every channel before closing;
* run-time parameter changes (:meth:`SabertoothDriverCore.stage`) are validated with the
  whole configuration and take effect at the next :meth:`~SabertoothDriverCore.step`.

:meth:`SabertoothDriverCore.status` has a fixed key set (values change, keys never do) and
bounded texts, so a diagnostics message stays small whatever happens.
"""
from collections import deque
from dataclasses import dataclass
import math
import time

from testbed_drivers.sabertooth import protocol as p
from testbed_drivers.sabertooth.config import WHEEL_NAMES
from testbed_drivers.sabertooth.parameters import RUNTIME
from testbed_drivers.serial_port import SerialPort

#: An e-stop reset is refused while a ``true`` arrived less than this long ago, s (steady).
ESTOP_HOLD_S = 1.0
#: The cause of 0 V (and of the ERROR status) while more than one node publishes commands.
MULTIPLE_WRITERS = 'more than one publisher on wheels/voltage_cmd'
#: Longest free text of a status value or message (errors quote device paths, exceptions).
TEXT_LIMIT = 200
#: Causes of a rejected command, each counted under ``rejected_<cause>``.
REJECT_CAUSES = ('not_numbers', 'wrong_length', 'non_finite')


def clip(text, limit=TEXT_LIMIT):
    """``text`` cut to ``limit`` characters (with '...')."""
    text = str(text)
    return text if len(text) <= limit else text[:limit - 3] + '...'


def clamp(x, lo, hi):
    """Return ``x`` limited to ``[lo, hi]``."""
    return lo if x < lo else hi if x > hi else x


def volts_to_value(volts, v_ref, voltage_limit_v, full_scale=p.FULL_SCALE):
    """Map a motor voltage (V) to a signed duty command value.

    ``value = round(clamp(clamp(V, -limit, limit) / V_ref, -1, 1) * full_scale)`` with
    ``V_ref`` the battery (or fixed compensation) voltage in volts. Returns 0 for a
    non-finite voltage or a non-positive/unknown reference.
    """
    if v_ref is None or not math.isfinite(volts) or not (v_ref > 0):
        return 0
    v = clamp(volts, -voltage_limit_v, voltage_limit_v)
    return int(round(clamp(v / v_ref, -1.0, 1.0) * full_scale))


def value_to_volts(value, v_ref, full_scale=p.FULL_SCALE):
    """Inverse of :func:`volts_to_value` (mean motor voltage in volts for a duty value)."""
    return value / full_scale * v_ref


class EstopLatch:
    """The e-stop contract, the same in every node that drives the wheels (pure).

    * :meth:`message` ``True`` latches (and refreshes the time of the last ``true``);
      ``False`` does not clear it, it is only counted;
    * :meth:`reset` clears the latch, refused while the last ``true`` is younger than
      ``hold_s`` (steady clock: an e-stop source repeats ``true`` at >= 2 Hz while active, so
      a reset only succeeds once the source has stopped);
    * the node subscribes twice (transient local and volatile) with one callback: a message
      of a transient-local publisher arrives on both; ``key`` (publisher time stamp and
      sequence number) makes the second copy a no-op, so the counters count messages.

    Args:
        hold_s: see :meth:`reset`, seconds.
        memory: how many message keys are remembered for the duplicate check.
    """

    def __init__(self, hold_s=ESTOP_HOLD_S, memory=32):
        self.hold_s = hold_s
        self.latched = False
        self.last_true = None
        self.true_received = 0
        self.false_ignored = 0
        self.resets = 0
        self.resets_refused = 0
        self._seen = deque(maxlen=memory)

    def message(self, active, now, key=None):
        """Take one e-stop message; return 'latched' (it just latched), 'true' (already
        latched), 'false' (counted, nothing else) or 'duplicate' (seen on the other
        subscription).
        """
        if key is not None:
            if key in self._seen:
                return 'duplicate'
            self._seen.append(key)
        if active:
            self.true_received += 1
            self.last_true = now
            if self.latched:
                return 'true'
            self.latched = True
            return 'latched'
        self.false_ignored += 1
        return 'false'

    def reset(self, now):
        """``(success, message)`` of a reset request at ``now`` (seconds, steady)."""
        if not self.latched:
            return True, 'e-stop was not active'
        age = now - self.last_true
        if age < self.hold_s:
            self.resets_refused += 1
            return False, (f'refused: e-stop true received {age:.2f} s ago (less than '
                           f'{self.hold_s:g} s): the e-stop source is still active; stop it '
                           f'(it repeats true at >= 2 Hz while active), then reset')
        self.latched = False
        self.resets += 1
        return True, (f'e-stop cleared (last true {age:.1f} s ago); 0 V until a new command '
                      f'arrives')


class CommandGate:
    """Decides which wheel voltages may be sent (the host-side watchdog, the e-stop latch and
    the one-writer rule).

    Args:
        n_wheels: number of wheels (3).
        command_timeout_s: a command older than this is stale (output zero), seconds.

    """

    def __init__(self, n_wheels, command_timeout_s):
        self.n = n_wheels
        self.command_timeout_s = command_timeout_s
        self._volts = None
        self._stamp = None
        self.latch = EstopLatch()
        self.writers_conflict = False   # more than one publisher on the command topic
        self.await_fresh = True     # no command since start / reconnect / reset
        self.accepted = 0
        self.rejected = 0
        self.rejected_by = dict.fromkeys(REJECT_CAUSES, 0)
        self.last_reject_reason = ''

    @property
    def estop(self):
        """True while the e-stop is latched."""
        return self.latch.latched

    def accept(self, volts, now):
        """Take a new command (sequence of volts). Return ``(ok, reason)``.

        A malformed command is counted and rejected and also clears the previous command,
        so the output is zero until the next valid one.
        """
        try:
            values = [float(v) for v in volts]
        except (TypeError, ValueError):
            return self._reject('not_numbers', 'command is not a sequence of numbers')
        if len(values) != self.n:
            return self._reject('wrong_length', f'expected {self.n} voltages (wheels '
                                f'{", ".join(WHEEL_NAMES[:self.n])}), got {len(values)}')
        for i, v in enumerate(values):
            if not math.isfinite(v):
                return self._reject('non_finite', f'element {i} (wheel {WHEEL_NAMES[i]}) '
                                    f'is {v}')
        self._volts = tuple(values)
        self._stamp = now
        self.await_fresh = False
        self.accepted += 1
        return True, ''

    def _reject(self, cause, reason):
        self.rejected += 1
        self.rejected_by[cause] += 1
        self.last_reject_reason = clip(reason)
        self._volts = None
        self._stamp = None
        return False, reason

    def link_restored(self):
        """The port was (re)opened (or the e-stop reset, or a second writer gone): forget the
        old command, wait for a fresh one.
        """
        self._volts = None
        self._stamp = None
        self.await_fresh = True

    def age_s(self, now):
        """Age of the last accepted command in seconds (``inf`` if none)."""
        return math.inf if self._stamp is None else max(0.0, now - self._stamp)

    def output(self, now):
        """Return ``(volts tuple, reason)``; reason is 'ok' or why the output is zero."""
        zero = (0.0,) * self.n
        if self.estop:
            return zero, 'estop'
        if self.writers_conflict:
            return zero, MULTIPLE_WRITERS
        if self.await_fresh:
            return zero, 'waiting for a fresh command'
        if self._volts is None:
            return zero, 'last command rejected'
        if now - self._stamp > self.command_timeout_s:
            return zero, 'command stale'
        return self._volts, 'ok'


@dataclass
class ReadBack:
    """The latest value a Get request read back from the bus (battery V, current A or
    temperature degC) and its monotonic time stamp (seconds).
    """

    value: float = math.nan
    stamp: float = -math.inf


class SabertoothBus:
    """Encodes wheel commands for the configured wheel -> (address, channel) map."""

    def __init__(self, config):
        self.cfg = config
        self.crc = config.use_crc
        self.legacy = config.protocol == 'legacy'
        self.wheels = list(zip(config.wheel_addresses, config.wheel_channels,
                               config.wheel_signs))

    def v_ref(self, address, battery_v):
        """Reference voltage for ``address`` in volts (None when unknown / too low)."""
        if self.cfg.compensation_mode == 'fixed':
            return self.cfg.fixed_compensation_v
        v = battery_v.get(address)
        if v is None or not math.isfinite(v) or v < self.cfg.min_battery_v:
            return None
        return v

    def wheel_values(self, volts, battery_v):
        """Return the signed duty value per wheel for wheel voltages ``volts`` (V)."""
        full = p.LEGACY_MAX_DATA if self.legacy else p.FULL_SCALE
        out = []
        for (addr, _ch, sign), v in zip(self.wheels, volts):
            out.append(volts_to_value(sign * v, self.v_ref(addr, battery_v),
                                      self.cfg.voltage_limit_v, full))
        return out

    def motor_frames(self, values):
        """Bytes commanding each wheel's channel to its signed ``values`` entry."""
        out = bytearray()
        for (addr, ch, _sign), v in zip(self.wheels, values):
            if self.legacy:
                out += p.encode_legacy_motor(addr, ch, v)
            else:
                out += p.encode_motor(addr, ch, v, self.crc)
        return bytes(out)

    def zero_frames(self):
        """Bytes commanding zero on every mapped channel."""
        return self.motor_frames([0] * len(self.wheels))

    def timeout_frames(self, timeout_s):
        """Bytes setting the driver-side serial timeout (seconds) on every address."""
        out = bytearray()
        for addr in self.cfg.addresses:
            if self.legacy:
                out += p.encode_legacy_timeout(addr, timeout_s)
            else:
                out += p.encode_set_timeout(addr, timeout_s, self.crc)
        return bytes(out)

    def telemetry_requests(self):
        """List of ``(address, get_type, number)`` polled once per telemetry period."""
        if self.legacy:
            return []
        # Batteries first: they gate the battery-compensated output.
        req = [(addr, p.GET_BATTERY, 1) for addr in self.cfg.addresses]
        for addr in self.cfg.addresses:
            chans = sorted(ch for a, ch, _s in self.wheels if a == addr)
            for ch in chans:
                req.append((addr, p.GET_CURRENT, ch))
            for ch in chans:
                req.append((addr, p.GET_TEMPERATURE, ch))
        return req

    def get_frame(self, address, get_type, number):
        """Bytes of one Get request."""
        return p.encode_get(address, get_type, p.TYPE_MOTOR, number, self.crc)


# Scaled Get replies: battery in 0.1 V, current in 0.1 A, temperature in degC (the
# packet-serial scaling is unconfirmed and assumed equal to the plain-text protocol's).
BATTERY_SCALE_V = 0.1
CURRENT_SCALE_A = 0.1
TEMPERATURE_SCALE_C = 1.0


class SabertoothDriverCore:
    """Owns the port, the gate and the bus; call :meth:`step` at ``config.rate_hz``.

    Args:
        config: a validated :class:`~testbed_drivers.sabertooth.config.SabertoothConfig`.
        port: a :class:`~testbed_drivers.serial_port.SerialPort` (built from config if None).
        clock: monotonic clock in seconds.

    """

    GET_REPLY_TIMEOUT_S = 0.1

    def __init__(self, config, port=None, clock=time.monotonic):
        self.cfg = config.validate()
        self.clock = clock
        self.port = port or SerialPort(config.port, config.baud,
                                       backoff_initial_s=config.reconnect_initial_s,
                                       backoff_max_s=config.reconnect_max_s, clock=clock)
        self.bus = SabertoothBus(config)
        self.gate = CommandGate(len(config.wheel_addresses), config.command_timeout_s)
        self.decoder = p.PacketDecoder(kinds=('reply',))
        self.battery_v = {}
        self.telemetry = {}
        self._seen_open_count = 0
        self._was_open = False
        self._next_telemetry = -math.inf
        self._get_queue = []
        self._pending_get = None
        self._pending_since = 0.0
        self.packets_sent = 0
        self.gets_sent = 0
        self.replies = 0
        self.get_timeouts = 0
        self.link_losses = 0
        self.command_publishers = 0
        self.writer_conflicts = 0
        self._staged = None
        self.last_values = [0] * len(config.wheel_addresses)
        self.last_reason = 'not started'

    # -- inputs -----------------------------------------------------------------------
    def set_command(self, volts, now=None):
        """Accept a wheel-voltage command (V, order x, y, z); returns ``(ok, reason)``."""
        return self.gate.accept(volts, self.clock() if now is None else now)

    def on_estop(self, active, now=None, key=None):
        """One ``estop`` message (see :class:`EstopLatch`); when it latches, zero is written
        at once (not at the next period). Returns the latch's verdict ('latched', 'true',
        'false', 'duplicate').
        """
        now = self.clock() if now is None else now
        verdict = self.gate.latch.message(bool(active), now, key)
        if verdict == 'latched':
            self._zero_now('estop')
        return verdict

    def reset_estop(self, now=None):
        """``(success, message)``: clear the e-stop latch (refused while a ``true`` is younger
        than :data:`ESTOP_HOLD_S`); once cleared, 0 V until a new command arrives.
        """
        ok, message = self.gate.latch.reset(self.clock() if now is None else now)
        if ok and message.startswith('e-stop cleared'):
            self.gate.link_restored()
        return ok, message

    def set_command_publishers(self, count):
        """The number of publishers on the command topic (the node's 10 Hz check). Returns
        'conflict' when it has just gone above one (zero written at once), 'resolved' when
        it has just come back to one or none (0 V until a new command), else None.
        """
        self.command_publishers = int(count)
        conflict = self.command_publishers > 1
        if conflict == self.gate.writers_conflict:
            return None
        self.gate.writers_conflict = conflict
        if conflict:
            self.writer_conflicts += 1
            self._zero_now(MULTIPLE_WRITERS)
            return 'conflict'
        self.gate.link_restored()
        return 'resolved'

    def stage(self, changes):
        """Stage a run-time parameter change (``{name: value}``, each within its own rule):
        '' if the whole configuration stays valid (it takes effect at the next
        :meth:`step`), else the rule it breaks.
        """
        bad = sorted(set(changes) - set(RUNTIME))
        if bad:
            return f'{bad[0]}: cannot change while the driver runs'
        base = self._staged or self.cfg
        try:
            self._staged = base.changed({k: changes[k] for k in changes})
        except ValueError as exc:
            return str(exc)
        return ''

    def _apply_staged(self):
        new, self._staged = self._staged, None
        for name in RUNTIME:
            setattr(self.cfg, name, getattr(new, name))
        self.gate.command_timeout_s = self.cfg.command_timeout_s

    def _zero_now(self, reason):
        """Write zero to every wheel now (when the link is up) and record why."""
        self.last_values = [0] * len(self.bus.wheels)
        self.last_reason = reason
        if self.port.is_open:
            self._write(self.bus.zero_frames(), len(self.bus.wheels))

    # -- streaming --------------------------------------------------------------------
    def _write(self, data, packets):
        if self.port.write(data):
            self.packets_sent += packets
            return True
        return False

    def _on_open(self, now):
        self.decoder.reset()
        self.gate.link_restored()
        self._pending_get = None
        self._get_queue = []
        self._next_telemetry = now
        self._write(self.bus.timeout_frames(self.cfg.serial_timeout_s), len(self.cfg.addresses))
        self._write(self.bus.zero_frames(), len(self.bus.wheels))

    def step(self, now=None):
        """One command period: reconnect if needed, write the command, poll telemetry."""
        now = self.clock() if now is None else now
        if self._staged is not None:
            self._apply_staged()
        if not self.port.ensure_open(now):
            if self._was_open:
                self.link_losses += 1
                self._was_open = False
            self.last_values = [0] * len(self.bus.wheels)
            self.last_reason = 'link down'
            return
        if self.port.open_count != self._seen_open_count:
            self._seen_open_count = self.port.open_count
            self._was_open = True
            self._on_open(now)
        volts, reason = self.gate.output(now)
        values = self.bus.wheel_values(volts, self.battery_v)
        if reason == 'ok' and any(v != 0.0 for v in volts) and \
                any(self.bus.v_ref(a, self.battery_v) is None for a, _c, _s in self.bus.wheels):
            reason = 'no battery voltage for compensation'
            values = [0] * len(values)
        self.last_values, self.last_reason = values, reason
        if now >= self._next_telemetry:
            self._next_telemetry = now + self.cfg.telemetry_period_s
            self._get_queue = self.bus.telemetry_requests()
            # Periodically re-arm the driver-side timeout (lost on a driver power cycle).
            self._write(self.bus.timeout_frames(self.cfg.serial_timeout_s),
                        len(self.cfg.addresses))
        if not self._write(self.bus.motor_frames(values), len(values)):
            self._lost()
            return
        self._poll_get(now)
        self._read_replies(now)
        if not self.port.is_open:
            self._lost()

    def _lost(self):
        self.link_losses += 1
        self._was_open = False
        self.last_values = [0] * len(self.bus.wheels)
        self.last_reason = 'link down'

    def _poll_get(self, now):
        if self._pending_get is not None:
            if now - self._pending_since < self.GET_REPLY_TIMEOUT_S:
                return
            self.get_timeouts += 1
            self._pending_get = None
        if not self._get_queue:
            return
        req = self._get_queue.pop(0)
        if self._write(self.bus.get_frame(*req), 1):
            self.gets_sent += 1
            self._pending_get = req
            self._pending_since = now

    def _read_replies(self, now):
        data = self.port.read()
        if not data:
            return
        for pkt in self.decoder.feed(data):
            self.replies += 1
            key = (pkt.address, pkt.subtype, pkt.number)
            if self._pending_get == key:
                self._pending_get = None
            if pkt.subtype == p.GET_BATTERY:
                v = pkt.value * BATTERY_SCALE_V
                self.battery_v[pkt.address] = v
            elif pkt.subtype == p.GET_CURRENT:
                v = pkt.value * CURRENT_SCALE_A
            elif pkt.subtype == p.GET_TEMPERATURE:
                v = pkt.value * TEMPERATURE_SCALE_C
            else:
                v = float(pkt.value)
            self.telemetry[key] = ReadBack(v, now)

    def shutdown(self):
        """Write zero to every channel (best effort) and close the port."""
        ok = False
        if self.port.is_open:
            ok = self._write(self.bus.zero_frames(), len(self.bus.wheels))
            self.port.flush()
        self.last_values = [0] * len(self.bus.wheels)
        self.last_reason = 'shut down'
        self.port.close()
        return ok

    # -- reporting --------------------------------------------------------------------
    def status(self, now=None):
        """Return ``(level, message, values)``: level 0 OK, 1 WARN, 2 ERROR; values a dict.

        The keys of ``values`` are fixed for a configuration (:meth:`status_keys`): counters
        by a fixed set of causes, texts clipped to :data:`TEXT_LIMIT` characters.
        """
        now = self.clock() if now is None else now
        age = self.gate.age_s(now)
        latch = self.gate.latch
        values = {
            'link': 'up' if self.port.is_open else 'down',
            'protocol': self.cfg.protocol,
            'packets_sent': self.packets_sent,
            'gets_sent': self.gets_sent,
            'replies': self.replies,
            'get_timeouts': self.get_timeouts,
            'bad_replies': self.decoder.bad_check,
            'serial_errors': self.port.io_errors + self.port.open_failures,
            'link_losses': self.link_losses,
            'reconnects': max(0, self.port.open_count - 1),
            'rejected_commands': self.gate.rejected,
        }
        for cause in REJECT_CAUSES:
            values[f'rejected_{cause}'] = self.gate.rejected_by[cause]
        values.update({
            'accepted_commands': self.gate.accepted,
            'last_command_age_s': 'none' if math.isinf(age) else f'{age:.3f}',
            'command_timeout_s': self.cfg.command_timeout_s,
            'estop': 'latched' if latch.latched else 'clear',
            'estop_true_received': latch.true_received,
            'estop_false_ignored': latch.false_ignored,
            'estop_resets': latch.resets,
            'estop_resets_refused': latch.resets_refused,
            'command_publishers': self.command_publishers,
            'writer_conflicts': self.writer_conflicts,
            'output_state': clip(self.last_reason),
            'command_values': ' '.join(str(v) for v in self.last_values),
        })
        for addr in self.cfg.addresses:
            t = self.telemetry.get((addr, p.GET_BATTERY, 1))
            values[f'battery_v_{addr}'] = 'unknown' if t is None else f'{t.value:.1f}'
            for a, ch, _s in self.bus.wheels:
                if a != addr:
                    continue
                for kind, key, fmt in ((p.GET_CURRENT, 'current_a', '{:.1f}'),
                                       (p.GET_TEMPERATURE, 'temperature_c', '{:.0f}')):
                    t = self.telemetry.get((addr, kind, ch))
                    values[f'{key}_{addr}_m{ch}'] = 'unknown' if t is None \
                        else fmt.format(t.value)
        values['last_reject_reason'] = self.gate.last_reject_reason or 'none'
        values['last_error'] = clip(self.port.last_error) if self.port.last_error else 'none'
        link = f'serial link down: {clip(self.port.last_error or "not open")}'
        if self.gate.writers_conflict:
            return 2, (f'{MULTIPLE_WRITERS} ({self.command_publishers} publishers): output '
                       f'0 V until one is left' + ('' if self.port.is_open else f'; {link}')), \
                values
        if not self.port.is_open:
            return 2, link, values
        if self.last_reason == 'no battery voltage for compensation':
            return 1, 'no battery voltage read back (S2 wired? line sharing?); output 0 V', \
                values
        if self.gate.estop:
            return 1, 'e-stop latched; output 0 V until ~/reset_estop', values
        if self.last_reason != 'ok':
            return 0 if self.last_reason.startswith('waiting') else 1, \
                f'output 0 V: {clip(self.last_reason)}', values
        return 0, 'streaming commands', values

    def status_keys(self):
        """The keys of :meth:`status`'s values (the same at every call)."""
        return list(self.status(0.0)[2])
