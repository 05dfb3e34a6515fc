"""The sensor-link driver's core: one sensor microcontroller (GY-80 IMU + three wheel encoders)
on one serial port, from bytes to SI outputs and a diagnostics report (pure Python, no rclpy).

:class:`SensorLinkCore` does everything the ``sensor_link_driver`` node does except talk ROS:

* link state (:data:`DISCONNECTED` -> :data:`WAIT_HELLO` -> :data:`STREAMING` or
  :data:`CONFIG_MISMATCH`): every (re)open of the :class:`~testbed_drivers.serial_port.SerialPort`
  waits for a hello frame (Arduino auto-reset); its chip IDs, full-scale ranges and counts per
  revolution are checked against the parameters, and nothing is output on a mismatch; a failed
  read or a closed port is :data:`DISCONNECTED` (the port reopens with back-off);
* frames: sequence gaps counted, MCU time (u32 us) unwrapped and mapped to host time by
  :class:`~testbed_drivers.sensor_link.clock_sync.ClockSync`, so output stamps are spaced like
  the MCU sample times; an MCU reboot (a BOOT hello) or a reopen restarts encoders and clock;
* stuck sensors: per sensor (gyro, accel, mag) the number of consecutive samples with exactly
  the same registers (a real GY-80 always has noise);
* gyro bias: the mean of the uncorrected gyro rate over ``gyro_bias_window_s`` of MCU time,
  refused when the platform moves (:func:`~testbed_drivers.sensor_link.gy80.estimate_gyro_bias`),
  once after the first hello (``gyro_bias_at_startup``: imu outputs are held back meanwhile)
  and on request (:meth:`SensorLinkCore.begin_bias_estimate`);
* covariances: ``*_stddev_*`` squared on the diagonal, or (0) the datasheet noise of the
  firmware's configuration rotated into the imu_link frame;
* :meth:`SensorLinkCore.status`: ``(level, message, values)`` for /diagnostics, level 0 OK,
  1 WARN, 2 ERROR, a fixed key set.

Two ways to run it: :meth:`SensorLinkCore.poll` (one wait/read/parse cycle, returns the outputs:
tests, benches) or :meth:`SensorLinkCore.start`, a reader thread that polls and hands every
output to a callback as soon as its frame is complete (the node: a sample's latency stays well
under a millisecond). State is shared under one lock with :meth:`~SensorLinkCore.status` and the
bias requests, which other threads call.

Times: ``clock`` (monotonic seconds) for the link timeouts; ``host_ns`` (the node's ROS clock,
nanoseconds) for output stamps.
"""
import threading
import time
from typing import NamedTuple, Tuple

import numpy as np

from testbed_drivers.sensor_link import messages as m
from testbed_drivers.sensor_link.clock_sync import ClockSync
from testbed_drivers.sensor_link.encoders import WheelEncoders, wrap_u32_delta
from testbed_drivers.sensor_link.gy80 import (ADXL_DEVID, CalibrationError, covariance_in_body,
                                              DEG_TO_RAD, estimate_gyro_bias,
                                              GYRO_ZERO_RATE_LEVEL_DPS, Gy80Config,
                                              Gy80Converter, HardwareConfigError, HMC_ID,
                                              L3G_WHO_AM_I, rotation_matrix)
from testbed_drivers.sensor_link.parameters import cross_check
from testbed_drivers.sensor_link.parser import FrameParser
from testbed_drivers.serial_port import SerialPort

# Link states (the ``link_state`` value of the status)
DISCONNECTED = 'disconnected'
WAIT_HELLO = 'waiting for hello'
STREAMING = 'streaming'
CONFIG_MISMATCH = 'configuration mismatch'

#: What :meth:`SensorLinkCore.stage` can change while the core runs (diagnostics thresholds).
RUNTIME = ('hello_timeout_s', 'link_timeout_s', 'stuck_samples')
#: Longest free text of a status value (errors quote device paths).
TEXT_LIMIT = 200
#: Sensors watched for stuck registers.
SENSORS = ('gyro', 'accel', 'mag')
#: How long the reader thread waits for bytes in one cycle, and pauses while the port is
#: closed (the port's back-off decides when it really reopens), s.
READ_WAIT_S = 0.05
CLOSED_PAUSE_S = 0.02


class ImuOutput(NamedTuple):
    """One IMU sample in the imu_link frame, bias removed; covariances row-major 3x3."""

    stamp_ns: int
    angular_velocity_rad_s: Tuple[float, float, float]
    linear_acceleration_m_s2: Tuple[float, float, float]     # specific force
    angular_velocity_covariance: list
    linear_acceleration_covariance: list


class MagOutput(NamedTuple):
    """One calibrated magnetometer sample in the imu_link frame (T); covariance T^2."""

    stamp_ns: int
    magnetic_field_t: Tuple[float, float, float]
    magnetic_field_covariance: list


class WheelsOutput(NamedTuple):
    """Wheel angles (rad) and speeds (rad/s) relative to the body, wheels 0, 1, 2."""

    stamp_ns: int
    positions_rad: Tuple[float, ...]
    velocities_rad_s: Tuple[float, ...]


class BiasRequest:
    """A gyro-bias estimate asked for by a caller: :attr:`done` is set when the window is over
    (or the request was abandoned); :attr:`result` is then ``(success, message)``.
    """

    def __init__(self):
        self.done = threading.Event()
        self.result = None

    def finish(self, success, message):
        self.result = (success, message)
        self.done.set()


def clip(text, limit=TEXT_LIMIT):
    """``text`` cut to ``limit`` characters (with '...')."""
    text = str(text)
    return text if len(text) <= limit else text[:limit - 3] + '...'


def _no_log(severity, text):
    pass


class SensorLinkCore:
    """The sensor microcontroller behind one port.

    Args:
        values: the node's parameter values ``{name: value}``
            (:data:`~testbed_drivers.sensor_link.parameters.SCHEMA`'s names, each within its
            rule); a rule across parameters that is broken raises
            :class:`~testbed_common.validation.ConfigError` naming the parameter.
        port: a :class:`~testbed_drivers.serial_port.SerialPort` (built from ``values`` if
            None).
        clock: monotonic time in seconds (link and hello timeouts, frame rate).
        host_ns: host time in nanoseconds for the output stamps (the node's ROS clock).
        log: ``log(severity, text)`` with severity 'info', 'warning' or 'error': state changes
            and bias results, once each (not per frame).
    """

    def __init__(self, values, port=None, clock=time.monotonic, host_ns=time.time_ns,
                 log=None):
        values = dict(values)
        cross_check(values)
        self.clock = clock
        self.host_ns = host_ns
        self.log = log or _no_log
        self.gy80 = Gy80Config(gyro_full_scale_dps=values['gyro_full_scale_dps'],
                               accel_range_g=values['accel_range_g'],
                               accel_full_resolution=values['accel_full_resolution'],
                               mag_gain_lsb_per_gauss=values['mag_gain_lsb_per_gauss'])
        axes = {n: rotation_matrix(values[n], n) for n in ('gyro_axes', 'accel_axes', 'mag_axes')}
        self.converter = Gy80Converter(self.gy80, axes['gyro_axes'], axes['accel_axes'],
                                       axes['mag_axes'], values['mag_hard_iron_t'],
                                       np.reshape(values['mag_soft_iron'], (3, 3)))
        self.encoders = WheelEncoders(
            values['counts_per_revolution'], values['max_wheel_speed_rad_s'],
            values['max_wheel_accel_rad_s2'], values['encoder_margin_counts'],
            values['velocity_window_s'], list(values['wheel_directions']))
        self.port = port if port is not None else SerialPort(
            values['port'], values['baud'], values['reconnect_backoff_initial_s'],
            values['reconnect_backoff_max_s'])
        self.parser = FrameParser()
        self.clock_sync = ClockSync()
        self.stddev = (values['angular_velocity_stddev_rad_s'],
                       values['linear_acceleration_stddev_m_s2'],
                       values['magnetic_field_stddev_t'])
        self.bias_at_startup = bool(values['gyro_bias_at_startup'])
        self.bias_window_s = values['gyro_bias_window_s']
        self.bias_max_std_rad_s = values['gyro_bias_max_std_rad_s']
        self.bias_max_rad_s = GYRO_ZERO_RATE_LEVEL_DPS[self.gy80.gyro_full_scale_dps] * DEG_TO_RAD
        self.hello_timeout_s = values['hello_timeout_s']
        self.link_timeout_s = values['link_timeout_s']
        self.stuck_samples = values['stuck_samples']
        self.lock = threading.Lock()
        # link state (the reader writes, status() reads; both under the lock)
        self.state = DISCONNECTED
        self.state_detail = ''
        self.hello = None
        self.mcu_status = None
        self.opened_at = 0.0
        self.last_frame_at = 0.0
        self._last_open_count = 0
        self._last_seq = None
        self._t_raw = None
        self.t_unwrapped_us = 0
        self.counts = dict(frames=0, imu=0, encoders=0, hello=0, status=0, seq_gaps=0,
                           frames_lost=0, frames_before_hello=0, imu_i2c_error_samples=0,
                           mag_overflows=0, disconnects=0, reconnects=0, mcu_reboots=0,
                           output_imu=0, output_mag=0, output_wheels=0, internal_errors=0)
        #: sensor -> [last registers, consecutive repeats]
        self.stuck = {name: [None, 0] for name in SENSORS}
        self._prev_status = None
        self._bias = None           # [samples, t_end_us, BiasRequest or None] while collecting
        self.bias_status = 'not estimated'
        self.bias_std_rad_s = None
        self.bias_holds_imu = False     # the start-up estimate runs: no imu outputs
        self.cov_gyro = self.cov_accel = self.cov_mag = [0.0] * 9
        self._stop = threading.Event()
        self._thread = None

    # ---------------------------------------------------------------- run-time parameters
    def stage(self, changes):
        """Apply run-time changes of the diagnostics thresholds (``{name: value}``, each within
        its own rule; used from the next :meth:`status`): '' or why a change is refused.
        """
        bad = sorted(set(changes) - set(RUNTIME))
        if bad:
            return f'{bad[0]}: cannot change while the driver runs'
        with self.lock:
            for name, value in changes.items():
                setattr(self, name, value)
        return ''

    # ---------------------------------------------------------------- reading
    def poll(self, timeout_s=READ_WAIT_S):
        """One cycle: (re)open the port if it is closed and its back-off has passed, wait up to
        ``timeout_s`` for bytes, read and parse them; returns the outputs of the frames that
        completed (:class:`ImuOutput`, :class:`MagOutput`, :class:`WheelsOutput`), in order.
        """
        port = self.port
        if not port.ensure_open():
            with self.lock:
                self._link_down()
            return []
        if port.open_count != self._last_open_count:
            self._on_open()
        if not port.wait_readable(timeout_s):
            return []
        data = port.read()
        if not port.is_open:
            with self.lock:
                self._link_down()
            return []
        if not data:
            return []
        return self.feed(data, self.host_ns())

    def feed(self, data, host_ns, now=None):
        """Parse ``data`` (bytes read at host time ``host_ns``, ns; monotonic ``now``, s);
        returns the outputs of the frames it completed.
        """
        now = self.clock() if now is None else now
        out = []
        with self.lock:
            for frame in self.parser.feed(data):
                self._handle(frame, host_ns, now, out)
        return out

    def _on_open(self):
        with self.lock:
            if self._last_open_count:
                self.counts['reconnects'] += 1
            self._last_open_count = self.port.open_count
            self.parser.reset()
            self._reset_stream()
            self.state = WAIT_HELLO
            self.state_detail = f'opened {self.port.port}, waiting for the hello frame'
            self.opened_at = self.clock()
            self.hello = None
        self.log('info', f'opened {self.port.port} at {self.port.baud} baud')

    def _link_down(self):
        """The port is closed (never opened, or a read failed): DISCONNECTED (lock held)."""
        if self.state != DISCONNECTED:
            self.counts['disconnects'] += 1
            self.log('error', f'sensor link lost: {self.port.last_error}')
        self.state = DISCONNECTED
        self.state_detail = self.port.last_error
        self.hello = None

    def _reset_stream(self):
        self.encoders.reset()
        self.clock_sync.reset()
        self._last_seq = None
        self._t_raw = None

    # ---------------------------------------------------------------- frames
    def _handle(self, frame, host_ns, now, out):
        counts = self.counts
        counts['frames'] += 1
        self.last_frame_at = now
        msg_type = frame.msg_type
        if msg_type == m.HELLO and frame.msg.flags & m.HELLO_FLAG_BOOT:
            if self.hello is not None:
                counts['mcu_reboots'] += 1
            self._reset_stream()
        if self._last_seq is not None:
            gap = (frame.seq - self._last_seq - 1) & 0xFFFF
            if gap:
                counts['seq_gaps'] += 1
                counts['frames_lost'] += gap
        self._last_seq = frame.seq
        if self._t_raw is None:
            self.t_unwrapped_us = frame.t_us
        else:
            dt = wrap_u32_delta(frame.t_us, self._t_raw)
            if dt < 1 << 31:
                self.t_unwrapped_us += dt
        self._t_raw = frame.t_us
        if msg_type == m.HELLO:
            counts['hello'] += 1
            self._on_hello(frame.msg)
            return
        if msg_type == m.STATUS:
            counts['status'] += 1
            self.mcu_status = frame.msg
            return
        if self.state != STREAMING:
            counts['frames_before_hello'] += 1
            return
        stamp_ns = self.clock_sync.update(self.t_unwrapped_us, host_ns)
        if msg_type == m.IMU:
            counts['imu'] += 1
            self._on_imu(frame.msg, stamp_ns, out)
        elif msg_type == m.ENCODERS:
            counts['encoders'] += 1
            state = self.encoders.update(frame.msg.counts, frame.t_us)
            if state is not None:
                out.append(WheelsOutput(stamp_ns, state.positions_rad, state.velocities_rad_s))
                counts['output_wheels'] += 1

    def hello_problems(self, hello):
        """``(problems, firmware Gy80Config or None)``: what in ``hello`` contradicts the
        parameters (texts naming the parameter or register), [] if nothing.
        """
        problems = []
        if hello.l3g_who_am_i != L3G_WHO_AM_I:
            problems.append(f'L3G4200D WHO_AM_I 0x{hello.l3g_who_am_i:02X} (expect 0xD3)')
        if hello.adxl_devid != ADXL_DEVID:
            problems.append(f'ADXL345 DEVID 0x{hello.adxl_devid:02X} (expect 0xE5)')
        if hello.hmc_id != HMC_ID:
            problems.append(f"HMC5883L ID {hello.hmc_id!r} (expect b'H43'; QMC5883L clone?)")
        try:
            fw = Gy80Config.from_registers(**hello._asdict())
        except HardwareConfigError as exc:
            problems.append(f'firmware register {exc}')
            fw = None
        if fw is not None:
            for name in self.gy80.range_mismatches(fw):
                problems.append(f'parameter {name} = {getattr(self.gy80, name)} but the '
                                f'firmware uses {getattr(fw, name)}')
        if hello.counts_per_rev != self.encoders.counts_per_rev:
            problems.append(f'parameter counts_per_revolution = {self.encoders.counts_per_rev} '
                            f'but the firmware reports {hello.counts_per_rev}')
        return problems, fw

    def _on_hello(self, hello):
        problems, fw = self.hello_problems(hello)
        first = self.hello is None
        self.hello = hello
        if problems:
            if self.state != CONFIG_MISMATCH:
                self.log('error', 'sensor MCU hello rejected: ' + '; '.join(problems))
            self.state = CONFIG_MISMATCH
            self.state_detail = '; '.join(problems)
            return
        if self.state != STREAMING:
            self.state = STREAMING
            self.state_detail = (f'firmware {hello.fw_major}.{hello.fw_minor}.{hello.fw_patch}, '
                                 f'IMU {1e6 / max(1, hello.imu_period_us):.0f} Hz')
            self._set_covariances(fw)
            if first and self.bias_at_startup and self.bias_status == 'not estimated':
                self.bias_holds_imu = True
                self._start_bias(None)
            self.log('info', f'sensor MCU streaming: {self.state_detail}')

    def _set_covariances(self, fw):
        conv = self.converter
        gyro_s, accel_s, mag_s = self.stddev

        def cov(stddev, variance_chip, axes):
            if stddev > 0:
                return [float(v) for v in np.diag([stddev ** 2] * 3).ravel()]
            return [float(v) for v in covariance_in_body(variance_chip, axes).ravel()]

        self.cov_gyro = cov(gyro_s, fw.gyro_variance_rad2_s2(), conv.gyro_axes)
        self.cov_accel = cov(accel_s, fw.accel_variance_m2_s4(), conv.accel_axes)
        self.cov_mag = cov(mag_s, fw.mag_variance_t2(), conv.mag_axes)

    def _count_repeats(self, name, registers):
        entry = self.stuck[name]
        if registers == entry[0]:
            entry[1] += 1
        else:
            entry[0], entry[1] = registers, 0

    def _on_imu(self, sample, stamp_ns, out):
        flags = sample.flags
        conv = self.converter
        if flags & (m.IMU_FLAG_GYRO_I2C_ERROR | m.IMU_FLAG_ACCEL_I2C_ERROR):
            self.counts['imu_i2c_error_samples'] += 1
        else:
            self._count_repeats('gyro', sample.gyro_counts)
            self._count_repeats('accel', sample.accel_counts)
            gyro_raw = conv.gyro_rad_s_uncorrected(sample.gyro_counts)
            if self._bias is not None:
                self._collect_bias(gyro_raw)
            if not self.bias_holds_imu:
                gyro = gyro_raw - conv.gyro_bias_rad_s
                accel = conv.accel_m_s2(sample.accel_counts)
                out.append(ImuOutput(stamp_ns, (float(gyro[0]), float(gyro[1]), float(gyro[2])),
                                     (float(accel[0]), float(accel[1]), float(accel[2])),
                                     self.cov_gyro, self.cov_accel))
                self.counts['output_imu'] += 1
        if flags & m.IMU_FLAG_MAG_FRESH and not flags & m.IMU_FLAG_MAG_I2C_ERROR:
            self._count_repeats('mag', sample.mag_counts)
            field = conv.mag_t(sample.mag_counts)
            if field is None:
                self.counts['mag_overflows'] += 1
                return
            out.append(MagOutput(stamp_ns, (float(field[0]), float(field[1]), float(field[2])),
                                 self.cov_mag))
            self.counts['output_mag'] += 1

    # ---------------------------------------------------------------- gyro bias
    def begin_bias_estimate(self):
        """Start a gyro-bias estimate over the next ``gyro_bias_window_s`` of MCU time;
        ``(BiasRequest, '')``, or ``(None, why not)`` when the link is not streaming or an
        estimate already runs.
        """
        with self.lock:
            if self.state != STREAMING:
                return None, f'sensor link is {self.state}: {self.state_detail}'
            if self._bias is not None:
                return None, 'a gyro bias estimate is already running'
            request = BiasRequest()
            self._start_bias(request)
            return request, ''

    def abandon_bias_estimate(self, request, reason):
        """Give ``request`` up (e.g. no samples arrived in time): it finishes unsuccessful with
        ``reason``, the bias is kept.
        """
        with self.lock:
            if self._bias is not None and self._bias[2] is request:
                self._bias = None
                self.bias_status = f'failed: {reason}'
        if not request.done.is_set():
            request.finish(False, reason)

    def _start_bias(self, request):
        window_us = int(self.bias_window_s * 1e6)
        self._bias = [[], self.t_unwrapped_us + window_us, request]
        self.bias_status = 'estimating'

    def _collect_bias(self, gyro_raw):
        samples, t_end_us, request = self._bias
        samples.append(gyro_raw)
        if self.t_unwrapped_us < t_end_us:
            return
        self._bias = None
        try:
            bias, std = estimate_gyro_bias(samples, self.bias_max_std_rad_s, self.bias_max_rad_s)
        except CalibrationError as exc:
            result = (False, f'gyro bias not updated: {exc}')
            self.bias_status = f'failed: {exc}'
            self.log('warning', result[1])
        else:
            self.converter.gyro_bias_rad_s = bias
            self.bias_std_rad_s = std
            self.bias_status = 'estimated'
            result = (True, f'gyro bias {np.round(bias, 6).tolist()} rad/s from {len(samples)} '
                            f'samples (std {np.round(std, 6).tolist()} rad/s)')
            self.log('info', result[1])
        self.bias_holds_imu = False
        if request is not None:
            request.finish(*result)

    # ---------------------------------------------------------------- diagnostics
    def status(self, now=None):
        """``(level, message, values)``: level 0 OK, 1 WARN, 2 ERROR; ``values`` a dict with a
        fixed key set (the MCU's status and hello values read 'unknown' until they arrive).

        The frame rate and the count of newly corrupted frames are over the time since the
        previous call (the node calls it every ``diagnostics_period_s``).
        """
        now = self.clock() if now is None else now
        with self.lock:
            c = dict(self.counts)
            errors = dict(self.parser.stats.errors)
            resyncs = self.parser.stats.resyncs
            state, detail = self.state, self.state_detail
            opened_at, last_frame = self.opened_at, self.last_frame_at
            mcu, hello = self.mcu_status, self.hello
            bias = self.converter.gyro_bias_rad_s.copy()
            bias_status = self.bias_status
            spikes = list(self.encoders.spikes_rejected)
            rebases = sum(self.encoders.rebases)
            timestamp_errors = self.encoders.timestamp_errors
            stuck = {k: v[1] for k, v in self.stuck.items()}
            latency_ns = self.clock_sync.last_latency_ns
            clock_resets, stalled = self.clock_sync.resets, self.clock_sync.stalled_frames
            hello_timeout_s, link_timeout_s = self.hello_timeout_s, self.link_timeout_s
            stuck_limit = self.stuck_samples
        prev = self._prev_status or (now, c, errors)
        dt = max(1e-6, now - prev[0])
        rate = (c['frames'] - prev[1]['frames']) / dt
        new_errors = sum(errors.values()) - sum(prev[2].values())
        self._prev_status = (now, c, errors)

        level, message = 0, state
        if state == DISCONNECTED:
            level, message = 2, f'disconnected: {clip(detail or "opening")}'
        elif state == CONFIG_MISMATCH:
            level, message = 2, f'configuration mismatch: {detail}'
        elif state == WAIT_HELLO:
            waited = now - opened_at
            if waited > hello_timeout_s:
                level = 2
                message = (f'no hello frame {waited:.1f} s after opening {self.port.port} '
                           '(wrong port, baud or firmware?)')
            else:
                level, message = 1, 'waiting for the hello frame'
        elif now - last_frame > link_timeout_s:
            level = 2
            message = f'no valid frame for {now - last_frame:.2f} s'
        else:
            warnings = []
            if new_errors:
                warnings.append(f'{new_errors} corrupted frames dropped')
            if any(v >= stuck_limit for v in stuck.values()):
                warnings.append('sensor output stuck: ' + ', '.join(
                    k for k, v in stuck.items() if v >= stuck_limit))
            if bias_status.startswith('failed'):
                warnings.append('gyro bias ' + bias_status)
            if warnings:
                level, message = 1, '; '.join(warnings)
            else:
                message = f'streaming {rate:.0f} frames/s'
        unknown = 'unknown'
        values = {
            'link_state': state,
            'link_detail': clip(detail),
            'frame_rate_hz': rate,
            'frames_ok': c['frames'],
            'crc_errors': errors['crc'],
            'cobs_errors': errors['cobs'],
            'length_errors': errors['length'],
            'version_errors': errors['version'],
            'unknown_type_errors': errors['type'],
            'overflow_errors': errors['overflow'],
            'resyncs': resyncs,
            'sequence_gaps': c['seq_gaps'],
            'frames_lost': c['frames_lost'],
            'encoder_spikes_rejected': sum(spikes),
            'encoder_spikes_rejected_per_wheel': spikes,
            'encoder_rebases': rebases,
            'encoder_timestamp_errors': timestamp_errors,
            'frames_before_hello': c['frames_before_hello'],
            'imu_i2c_error_samples': c['imu_i2c_error_samples'],
            'mag_overflows': c['mag_overflows'],
            'disconnects': c['disconnects'],
            'reconnects': c['reconnects'],
            'mcu_reboots': c['mcu_reboots'],
            'gyro_bias_rad_s': [round(float(b), 7) for b in bias],
            'gyro_bias_status': bias_status,
            'clock_latency_above_min_ms': latency_ns * 1e-6,
            'clock_resets': clock_resets,
            'frames_read_stalled': stalled,
            'published_imu': c['output_imu'],
            'published_mag': c['output_mag'],
            'published_wheels': c['output_wheels'],
            'stuck_samples': stuck,
            'port_last_error': clip(self.port.last_error),
            'internal_errors': c['internal_errors'],
            'mcu_i2c_errors': unknown if mcu is None else mcu.i2c_errors,
            'mcu_loop_overruns': unknown if mcu is None else mcu.loop_overruns,
            'mcu_missed_quadrature': unknown if mcu is None else list(mcu.missed_quadrature),
            'mcu_tx_dropped': unknown if mcu is None else mcu.tx_dropped,
            'mcu_loop_time_mean_us': unknown if mcu is None else mcu.loop_time_mean_us,
            'mcu_loop_time_max_us': unknown if mcu is None else mcu.loop_time_max_us,
            'firmware_version': (unknown if hello is None
                                 else f'{hello.fw_major}.{hello.fw_minor}.{hello.fw_patch}'),
            'hw_quadrature': (unknown if hello is None
                              else bool(hello.flags & m.HELLO_FLAG_HW_QUADRATURE)),
        }
        return level, message, values

    # ---------------------------------------------------------------- reader thread
    def start(self, emit, alive=None):
        """Start the reader thread: :meth:`poll` in a loop, ``emit(output)`` for each output,
        until :meth:`stop` (or until ``alive()`` turns False: the node's context is gone).
        An exception in a cycle (a bug, or ``emit`` failing) is counted as
        ``internal_errors`` and logged, and the reader goes on.
        """
        if self._thread is not None:
            raise RuntimeError('the sensor link reader already runs')
        self._stop.clear()
        self._thread = threading.Thread(target=self._read_loop, args=(emit, alive),
                                        name='sensor_link_reader', daemon=True)
        self._thread.start()

    def _read_loop(self, emit, alive):
        stop = self._stop
        while not stop.is_set():
            try:
                for output in self.poll(READ_WAIT_S):
                    emit(output)
                if not self.port.is_open:
                    stop.wait(CLOSED_PAUSE_S)
            except Exception as exc:  # noqa: B902 - the reader must survive any bad frame
                if stop.is_set() or (alive is not None and not alive()):
                    return
                with self.lock:
                    self.counts['internal_errors'] += 1
                self.log('error', f'sensor link reader: {exc!r}')
                stop.wait(0.01)

    def stop(self, timeout_s=1.0):
        """Stop the reader thread (if it runs) and wait up to ``timeout_s`` for it."""
        self._stop.set()
        thread, self._thread = self._thread, None
        if thread is not None and thread.is_alive() and thread is not threading.current_thread():
            thread.join(timeout_s)

    def close(self):
        """Stop the reader and close the port (idempotent)."""
        self.stop()
        self.port.close()


__all__ = ['BiasRequest', 'CONFIG_MISMATCH', 'DISCONNECTED', 'ImuOutput', 'MagOutput',
           'RUNTIME', 'SensorLinkCore', 'STREAMING', 'WAIT_HELLO', 'WheelsOutput']
