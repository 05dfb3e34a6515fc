"""ROS 2 node for the sensor microcontroller (GY-80 IMU + three wheel encoders), one per port.

Thin wrapper around the pure core in :mod:`testbed_drivers.sensor_link`: a reader thread waits
on the serial port (select, so a frame is handled as soon as its last byte arrives), parses COBS
frames, converts and publishes; the executor thread serves the diagnostics timer and the
``imu/calibrate_gyro`` service. Publishing from the reader thread is what keeps the latency of a
sample well under a millisecond.

Topics (relative names, remap with ``imu:=...`` etc.):

* ``imu/data_raw`` sensor_msgs/Imu: body rates (rad/s, bias removed) and specific force
  (m/s^2), frame ``frame_id``; orientation_covariance[0] = -1; datasheet noise covariances.
* ``imu/mag`` sensor_msgs/MagneticField (T), hard/soft-iron calibrated.
* ``wheels/state`` sensor_msgs/JointState: ``wheel_names``, angle (rad) and speed (rad/s) of each
  wheel relative to the body.
* ``/diagnostics`` diagnostic_msgs/DiagnosticArray at ``diagnostics_period_s``.

All sensor topics use the sensor-data QoS (best effort): subscribe best effort.

Stamps: every frame's MCU time (u32 us, unwrapped) is mapped to ROS time with
:class:`testbed_drivers.sensor_link.clock_sync.ClockSync` (minimum-latency offset tracking), so
stamps are spaced like the MCU sample times.

Link handling: a missing device is reported on /diagnostics and retried with back-off; after
every open the node waits for a hello frame (Arduino auto-reset) and checks that the firmware's
full-scale ranges and counts per revolution match the parameters before publishing anything;
corrupted frames are counted and dropped; a pulled cable gives ERROR diagnostics and a
reconnect when the device returns.

Parameters: :data:`testbed_drivers.sensor_link.parameters.SCHEMA` (``ros2 param describe``
shows descriptions and rules). The parameter files and ``-p`` overrides are checked before the
node runs (testbed_common.nodes.parameters): an unknown key, a missing required one (``port``,
``wheel_directions``), a broken rule or a section that matches no node stops the node at start
with an error naming the file, the key and the rule; the effective values are logged. Settable
at run time (``ros2 param set``, checked against the rule): ``hello_timeout_s``,
``link_timeout_s`` and ``stuck_samples`` (diagnostics thresholds, used from the next
diagnostics period); every other parameter is read-only.

/diagnostics: one status per port with a fixed key set (values of the MCU status and hello
frames read 'unknown' until the first one arrives).
"""
import select
import sys
import threading
import time

import numpy as np
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.exceptions import ParameterException
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.time import Time
from sensor_msgs.msg import Imu, JointState, MagneticField
from std_srvs.srv import Trigger

from testbed_common.nodes.parameters import NodeParameters
from testbed_common.parameters.schema import ParamError
from testbed_drivers import diagnostics as diag
from testbed_drivers.nodes.spin import run_driver
from testbed_drivers.sensor_link import messages as m
from testbed_drivers.sensor_link.clock_sync import ClockSync
from testbed_drivers.sensor_link.encoders import WheelEncoders, wrap_u32_delta
from testbed_drivers.sensor_link.gy80 import (ADXL_DEVID, CalibrationError, ConfigError,
                                              covariance_in_body, DEG_TO_RAD,
                                              estimate_gyro_bias, GYRO_ZERO_RATE_LEVEL_DPS,
                                              Gy80Config, Gy80Converter, HMC_ID, L3G_WHO_AM_I,
                                              rotation_matrix)
from testbed_drivers.sensor_link.parameters import (BadParameter, cross_check, NODE_NAME,
                                                    SCHEMA, SUPPORTED_BAUDS)
from testbed_drivers.sensor_link.parser import FrameParser
from testbed_drivers.serial_port import SerialPort

__all__ = ['NODE_NAME', 'SensorLinkDriver', 'SUPPORTED_BAUDS', 'main']

# Link states reported on /diagnostics
DISCONNECTED = 'disconnected'
WAIT_HELLO = 'waiting for hello'
STREAMING = 'streaming'
CONFIG_MISMATCH = 'configuration mismatch'


class SensorLinkDriver(Node):
    """Reads one sensor MCU and publishes IMU, magnetometer, wheel states and diagnostics."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        # run-time changes (the diagnostics thresholds) need no staging: the diagnostics
        # timer reads them through p() from the next period on
        try:
            self.params = NodeParameters(self, SCHEMA, lambda changes: '')
        except ParamError as exc:
            raise BadParameter(exc) from None
        try:
            self._configure()
        except ConfigError as exc:     # a cross-parameter rule: name the file too
            raise BadParameter(self.params.error(exc), exc.parameter) from None
        self.params.log_effective()
        self._lock = threading.Lock()
        self.pub_imu = self.create_publisher(Imu, 'imu/data_raw', qos_profile_sensor_data)
        self.pub_mag = self.create_publisher(MagneticField, 'imu/mag', qos_profile_sensor_data)
        self.pub_wheels = self.create_publisher(JointState, 'wheels/state',
                                                qos_profile_sensor_data)
        self.pub_diag = self.create_publisher(diag.DiagnosticArray, diag.TOPIC, 10)
        self.create_service(Trigger, 'imu/calibrate_gyro', self._on_calibrate,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self.create_timer(self.p('diagnostics_period_s'), self._publish_diagnostics,
                          callback_group=MutuallyExclusiveCallbackGroup())
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._reader, name='sensor_link_reader',
                                        daemon=True)
        self._thread.start()

    def p(self, name):
        """Return the value of parameter ``name`` in effect (checked against its rule)."""
        return self.params.values[name]

    # ---------------------------------------------------------------- configuration
    def _configure(self):
        """Build the cores from the parameters (each already within its rule: the schema);
        raise ConfigError naming the first parameter that breaks a rule across parameters."""
        cross_check(self.params.values)
        baud = self.p('baud')
        self.gy80 = Gy80Config(gyro_full_scale_dps=self.p('gyro_full_scale_dps'),
                               accel_range_g=self.p('accel_range_g'),
                               accel_full_resolution=self.p('accel_full_resolution'),
                               mag_gain_lsb_per_gauss=self.p('mag_gain_lsb_per_gauss'))
        axes = {n: rotation_matrix(self.p(n), n)
                for n in ('gyro_axes', 'accel_axes', 'mag_axes')}
        hard = self.p('mag_hard_iron_t')
        soft = self.p('mag_soft_iron')
        self.converter = Gy80Converter(self.gy80, axes['gyro_axes'], axes['accel_axes'],
                                       axes['mag_axes'], hard, np.reshape(soft, (3, 3)))
        self.wheel_names = list(self.p('wheel_names'))
        directions = list(self.p('wheel_directions'))
        self.encoders = WheelEncoders(
            self.p('counts_per_revolution'), self.p('max_wheel_speed_rad_s'),
            self.p('max_wheel_accel_rad_s2'), self.p('encoder_margin_counts'),
            self.p('velocity_window_s'), directions)
        self.port = SerialPort(self.p('port'), baud, self.p('reconnect_backoff_initial_s'),
                               self.p('reconnect_backoff_max_s'))
        self.parser = FrameParser()
        self.clock_sync = ClockSync()
        self.frame_id = self.p('frame_id')
        self._bias_max_std = self.p('gyro_bias_max_std_rad_s')
        self._bias_max = GYRO_ZERO_RATE_LEVEL_DPS[self.gy80.gyro_full_scale_dps] * DEG_TO_RAD
        # link state (reader thread writes, timer reads under the lock)
        self.state = DISCONNECTED
        self.state_detail = ''
        self.hello = None
        self.status = None
        self._opened_at = 0.0
        self._last_frame_at = 0.0
        self._last_open_count = 0
        self._last_seq = None
        self._t_raw = None
        self._t_unwrapped = 0
        self.counts = dict(frames=0, imu=0, encoders=0, hello=0, status=0, seq_gaps=0,
                           frames_lost=0, frames_before_hello=0, imu_i2c_error_samples=0,
                           mag_overflows=0, disconnects=0, reconnects=0, mcu_reboots=0,
                           published_imu=0, published_mag=0, published_wheels=0,
                           internal_errors=0)
        self._stuck = {'gyro': [None, 0], 'accel': [None, 0], 'mag': [None, 0]}
        self._prev_diag = None
        self._bias_collect = None  # [samples, t_end_us, event, result]
        self._bias_status = 'not estimated'
        self._bias_std = None
        self._startup_bias_pending = False
        self._cov_gyro = self._cov_accel = self._cov_mag = [0.0] * 9

    # ---------------------------------------------------------------- reader thread
    def _reader(self):
        while not self._stop.is_set():
            try:
                self._reader_step()
            except Exception as exc:  # noqa: B902 - the reader must survive any bad frame
                if self._stop.is_set() or not self.context.ok():
                    return  # shutting down: publishers are gone
                self.counts['internal_errors'] += 1
                self.get_logger().error(f'sensor link reader: {exc!r}')
                self._stop.wait(0.01)

    def _reader_step(self):
        """One wait/read/parse cycle of the reader thread."""
        if not self.port.ensure_open():
            with self._lock:
                if self.state != DISCONNECTED:
                    self._set_disconnected()
                self.state_detail = self.port.last_error
            self._stop.wait(0.02)
            return
        if self.port.open_count != self._last_open_count:
            self._on_open()
        if not self._wait_readable(0.05):
            return
        data = self.port.read()
        if not self.port.is_open:
            with self._lock:
                self._set_disconnected()
                self.state_detail = self.port.last_error
            return
        if data:
            now_ns = self.get_clock().now().nanoseconds
            with self._lock:
                for frame in self.parser.feed(data):
                    self._handle(frame, now_ns)

    def _wait_readable(self, timeout_s):
        waiter = getattr(self.port, 'wait_readable', None)
        if waiter is not None:
            return waiter(timeout_s)
        ser = getattr(self.port, '_ser', None)  # SerialPort has no public fileno (yet)
        if ser is None:
            return False
        try:
            r, _, _ = select.select([ser.fileno()], [], [], timeout_s)
        except (OSError, ValueError, TypeError):
            return True  # let read() report the failure
        return bool(r)

    def _on_open(self):
        with self._lock:
            if self._last_open_count:
                self.counts['reconnects'] += 1
            self._last_open_count = self.port.open_count
            self.parser.reset()
            self._reset_stream()
            self.state = WAIT_HELLO
            self.state_detail = f'opened {self.port.port}, waiting for the hello frame'
            self._opened_at = time.monotonic()
            self.hello = None
        self.get_logger().info(f'opened {self.port.port} at {self.port.baud} baud')

    def _set_disconnected(self):
        if self.state != DISCONNECTED:
            self.counts['disconnects'] += 1
            self.get_logger().error(f'sensor link lost: {self.port.last_error}')
        self.state = DISCONNECTED
        self.hello = None

    def _reset_stream(self):
        self.encoders.reset()
        self.clock_sync.reset()
        self._last_seq = None
        self._t_raw = None

    # ---------------------------------------------------------------- frame handling
    def _handle(self, frame, now_ns):
        self.counts['frames'] += 1
        self._last_frame_at = time.monotonic()
        msg_type = frame.msg_type
        if msg_type == m.HELLO and frame.msg.flags & m.HELLO_FLAG_BOOT:
            if self.hello is not None:
                self.counts['mcu_reboots'] += 1
            self._reset_stream()
        if self._last_seq is not None:
            gap = (frame.seq - self._last_seq - 1) & 0xFFFF
            if gap:
                self.counts['seq_gaps'] += 1
                self.counts['frames_lost'] += gap
        self._last_seq = frame.seq
        if self._t_raw is None:
            self._t_unwrapped = frame.t_us
        else:
            dt = wrap_u32_delta(frame.t_us, self._t_raw)
            if dt < 1 << 31:
                self._t_unwrapped += dt
        self._t_raw = frame.t_us
        if msg_type == m.HELLO:
            self.counts['hello'] += 1
            self._on_hello(frame.msg)
            return
        if msg_type == m.STATUS:
            self.counts['status'] += 1
            self.status = frame.msg
            return
        if self.state != STREAMING:
            self.counts['frames_before_hello'] += 1
            return
        stamp = Time(nanoseconds=self.clock_sync.update(self._t_unwrapped, now_ns)).to_msg()
        if msg_type == m.IMU:
            self.counts['imu'] += 1
            self._on_imu(frame.msg, stamp)
        elif msg_type == m.ENCODERS:
            self.counts['encoders'] += 1
            state = self.encoders.update(frame.msg.counts, frame.t_us)
            if state is not None:
                js = JointState()
                js.header.stamp = stamp
                js.name = self.wheel_names
                js.position = list(state.positions_rad)
                js.velocity = list(state.velocities_rad_s)
                self.pub_wheels.publish(js)
                self.counts['published_wheels'] += 1

    def _on_hello(self, hello):
        problems = []
        if hello.l3g_who_am_i != L3G_WHO_AM_I:
            problems.append(f'L3G4200D WHO_AM_I 0x{hello.l3g_who_am_i:02X} (expect 0xD3)')
        if hello.adxl_devid != ADXL_DEVID:
            problems.append(f'ADXL345 DEVID 0x{hello.adxl_devid:02X} (expect 0xE5)')
        if hello.hmc_id != HMC_ID:
            problems.append(f"HMC5883L ID {hello.hmc_id!r} (expect b'H43'; QMC5883L clone?)")
        try:
            fw = Gy80Config.from_registers(**hello._asdict())
        except ConfigError as exc:
            problems.append(f'firmware register {exc}')
            fw = None
        if fw is not None:
            for name in self.gy80.range_mismatches(fw):
                problems.append(f'parameter {name} = {getattr(self.gy80, name)} but the '
                                f'firmware uses {getattr(fw, name)}')
        if hello.counts_per_rev != self.encoders.counts_per_rev:
            problems.append(f'parameter counts_per_revolution = {self.encoders.counts_per_rev} '
                            f'but the firmware reports {hello.counts_per_rev}')
        first = self.hello is None
        self.hello = hello
        if problems:
            if self.state != CONFIG_MISMATCH:
                self.get_logger().error('sensor MCU hello rejected: ' + '; '.join(problems))
            self.state = CONFIG_MISMATCH
            self.state_detail = '; '.join(problems)
            return
        if self.state != STREAMING:
            self.state = STREAMING
            self.state_detail = (f'firmware {hello.fw_major}.{hello.fw_minor}.{hello.fw_patch}, '
                                 f'IMU {1e6 / max(1, hello.imu_period_us):.0f} Hz')
            self._set_covariances(fw)
            if first and self.p('gyro_bias_at_startup') and self._bias_status == 'not estimated':
                self._startup_bias_pending = True
                self._start_bias_collection(None)
            self.get_logger().info(f'sensor MCU streaming: {self.state_detail}')

    def _set_covariances(self, fw):
        conv = self.converter

        def cov(stddev, variance_chip, axes):
            if stddev > 0:
                return list(np.diag([stddev ** 2] * 3).ravel())
            return list(covariance_in_body(variance_chip, axes).ravel())

        self._cov_gyro = cov(self.p('angular_velocity_stddev_rad_s'),
                             fw.gyro_variance_rad2_s2(), conv.gyro_axes)
        self._cov_accel = cov(self.p('linear_acceleration_stddev_m_s2'),
                              fw.accel_variance_m2_s4(), conv.accel_axes)
        self._cov_mag = cov(self.p('magnetic_field_stddev_t'), fw.mag_variance_t2(),
                            conv.mag_axes)

    def _check_stuck(self, name, value):
        entry = self._stuck[name]
        if value == entry[0]:
            entry[1] += 1
        else:
            entry[0], entry[1] = value, 0

    def _on_imu(self, sample, stamp):
        flags = sample.flags
        if flags & (m.IMU_FLAG_GYRO_I2C_ERROR | m.IMU_FLAG_ACCEL_I2C_ERROR):
            self.counts['imu_i2c_error_samples'] += 1
        else:
            self._check_stuck('gyro', sample.gyro_counts)
            self._check_stuck('accel', sample.accel_counts)
            conv = self.converter
            gyro_raw = conv.gyro_rad_s_uncorrected(sample.gyro_counts)
            if self._bias_collect is not None:
                self._collect_bias(gyro_raw)
            if not self._startup_bias_pending:
                gyro = gyro_raw - conv.gyro_bias_rad_s
                accel = conv.accel_m_s2(sample.accel_counts)
                msg = Imu()
                msg.header.stamp = stamp
                msg.header.frame_id = self.frame_id
                msg.orientation_covariance[0] = -1.0
                av, la = msg.angular_velocity, msg.linear_acceleration
                av.x, av.y, av.z = float(gyro[0]), float(gyro[1]), float(gyro[2])
                la.x, la.y, la.z = float(accel[0]), float(accel[1]), float(accel[2])
                msg.angular_velocity_covariance = self._cov_gyro
                msg.linear_acceleration_covariance = self._cov_accel
                self.pub_imu.publish(msg)
                self.counts['published_imu'] += 1
        if flags & m.IMU_FLAG_MAG_FRESH and not flags & m.IMU_FLAG_MAG_I2C_ERROR:
            self._check_stuck('mag', sample.mag_counts)
            field = self.converter.mag_t(sample.mag_counts)
            if field is None:
                self.counts['mag_overflows'] += 1
                return
            msg = MagneticField()
            msg.header.stamp = stamp
            msg.header.frame_id = self.frame_id
            f = msg.magnetic_field
            f.x, f.y, f.z = float(field[0]), float(field[1]), float(field[2])
            msg.magnetic_field_covariance = self._cov_mag
            self.pub_mag.publish(msg)
            self.counts['published_mag'] += 1

    # ---------------------------------------------------------------- gyro bias
    def _start_bias_collection(self, event):
        window_us = int(self.p('gyro_bias_window_s') * 1e6)
        self._bias_collect = [[], self._t_unwrapped + window_us, event, None]
        self._bias_status = 'estimating'

    def _collect_bias(self, gyro_raw):
        samples, t_end, event, _ = self._bias_collect
        samples.append(gyro_raw)
        if self._t_unwrapped < t_end:
            return
        self._bias_collect = None
        try:
            bias, std = estimate_gyro_bias(samples, self._bias_max_std, self._bias_max)
        except CalibrationError as exc:
            result = (False, f'gyro bias not updated: {exc}')
            self._bias_status = f'failed: {exc}'
            self.get_logger().warning(result[1])
        else:
            self.converter.gyro_bias_rad_s = bias
            self._bias_std = std
            self._bias_status = 'estimated'
            result = (True, f'gyro bias {np.round(bias, 6).tolist()} rad/s from {len(samples)} '
                            f'samples (std {np.round(std, 6).tolist()} rad/s)')
            self.get_logger().info(result[1])
        self._startup_bias_pending = False
        if event is not None:
            event.result = result
            event.set()

    def _on_calibrate(self, request, response):
        event = threading.Event()
        with self._lock:
            if self.state != STREAMING:
                response.success = False
                response.message = f'sensor link is {self.state}: {self.state_detail}'
                return response
            if self._bias_collect is not None:
                response.success = False
                response.message = 'a gyro bias estimate is already running'
                return response
            self._start_bias_collection(event)
        window = self.p('gyro_bias_window_s')
        if not event.wait(window + 2.0):
            with self._lock:
                self._bias_collect = None
                self._bias_status = 'failed: no IMU samples during the window'
            response.success = False
            response.message = 'no IMU samples arrived during the calibration window'
            return response
        response.success, response.message = event.result
        return response

    # ---------------------------------------------------------------- diagnostics
    def _publish_diagnostics(self):
        now = time.monotonic()
        with self._lock:
            c = dict(self.counts)
            errors = dict(self.parser.stats.errors)
            resyncs = self.parser.stats.resyncs
            state, detail = self.state, self.state_detail
            opened_at, last_frame = self._opened_at, self._last_frame_at
            status, hello = self.status, self.hello
            bias = self.converter.gyro_bias_rad_s.copy()
            spikes = list(self.encoders.spikes_rejected)
            stuck = {k: v[1] for k, v in self._stuck.items()}
            latency_ns = self.clock_sync.last_latency_ns
            clock_resets, stalled = self.clock_sync.resets, self.clock_sync.stalled_frames
        prev = self._prev_diag or (now, c, errors)
        dt = max(1e-6, now - prev[0])
        rate = (c['frames'] - prev[1]['frames']) / dt
        new_errors = sum(errors.values()) - sum(prev[2].values())
        self._prev_diag = (now, c, errors)

        level, message = diag.OK, state
        if state == DISCONNECTED:
            level, message = diag.ERROR, f'disconnected: {detail or "opening"}'
        elif state == CONFIG_MISMATCH:
            level, message = diag.ERROR, f'configuration mismatch: {detail}'
        elif state == WAIT_HELLO:
            waited = now - opened_at
            if waited > self.p('hello_timeout_s'):
                level = diag.ERROR
                message = (f'no hello frame {waited:.1f} s after opening {self.port.port} '
                           '(wrong port, baud or firmware?)')
            else:
                level, message = diag.WARN, 'waiting for the hello frame'
        elif now - last_frame > self.p('link_timeout_s'):
            level = diag.ERROR
            message = f'no valid frame for {now - last_frame:.2f} s'
        else:
            warnings = []
            if new_errors:
                warnings.append(f'{new_errors} corrupted frames dropped')
            limit = self.p('stuck_samples')          # settable: read at every period
            if any(v >= limit for v in stuck.values()):
                warnings.append('sensor output stuck: ' + ', '.join(
                    k for k, v in stuck.items() if v >= limit))
            if self._bias_status.startswith('failed'):
                warnings.append('gyro bias ' + self._bias_status)
            if warnings:
                level, message = diag.WARN, '; '.join(warnings)
            else:
                message = f'streaming {rate:.0f} frames/s'
        values = {
            'link_state': state,
            'link_detail': detail,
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
            'encoder_rebases': sum(self.encoders.rebases),
            'encoder_timestamp_errors': self.encoders.timestamp_errors,
            'frames_before_hello': c['frames_before_hello'],
            'imu_i2c_error_samples': c['imu_i2c_error_samples'],
            'mag_overflows': c['mag_overflows'],
            'disconnects': c['disconnects'],
            'reconnects': c['reconnects'],
            'mcu_reboots': c['mcu_reboots'],
            'gyro_bias_rad_s': [round(float(b), 7) for b in bias],
            'gyro_bias_status': self._bias_status,
            'clock_latency_above_min_ms': latency_ns * 1e-6,
            'clock_resets': clock_resets,
            'frames_read_stalled': stalled,
            'published_imu': c['published_imu'],
            'published_mag': c['published_mag'],
            'published_wheels': c['published_wheels'],
            'stuck_samples': stuck,
            'port_last_error': self.port.last_error,
            'internal_errors': c['internal_errors'],
        }
        # fixed key set: the MCU's status and hello values read 'unknown' until they arrive
        unknown = 'unknown'
        values.update({
            'mcu_i2c_errors': unknown if status is None else status.i2c_errors,
            'mcu_loop_overruns': unknown if status is None else status.loop_overruns,
            'mcu_missed_quadrature': (unknown if status is None
                                      else list(status.missed_quadrature)),
            'mcu_tx_dropped': unknown if status is None else status.tx_dropped,
            'mcu_loop_time_mean_us': unknown if status is None else status.loop_time_mean_us,
            'mcu_loop_time_max_us': unknown if status is None else status.loop_time_max_us,
            'firmware_version': (unknown if hello is None
                                 else f'{hello.fw_major}.{hello.fw_minor}.{hello.fw_patch}'),
            'hw_quadrature': (unknown if hello is None
                              else bool(hello.flags & m.HELLO_FLAG_HW_QUADRATURE)),
        })
        for key in ('link_detail', 'port_last_error'):
            if len(str(values[key])) > 200:
                values[key] = str(values[key])[:197] + '...'
        st = diag.status(f'{NODE_NAME}: {self.port.port}', level, message, self.port.port,
                         values)
        self.pub_diag.publish(diag.array([st], stamp=self.get_clock().now().to_msg()))

    def destroy_node(self):
        """Stop the reader thread and close the port."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)
        self.port.close()
        return super().destroy_node()


def main(args=None):
    """Run the node until SIGINT or SIGTERM (nodes/spin.py: no traceback and exit code 0 at
    any moment, further signals ignored during the clean-up); exit 2 with an error naming a
    bad parameter (its file, key and rule), as every node of the suite."""
    code = run_driver(SensorLinkDriver, args, name=NODE_NAME,
                      config_errors=(ConfigError, ParamError, ParameterException),
                      config_code=2,
                      config_prefix='bad parameter ',
                      executor=lambda: MultiThreadedExecutor(num_threads=2))
    if code:
        sys.exit(code)          # (``python -m`` ignores a return value)


if __name__ == '__main__':
    main()
