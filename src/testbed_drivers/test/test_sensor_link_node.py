"""The real sensor_link_driver node (separate process) reading a pty fed by the virtual MCU.

The driver runs as ``python -m testbed_drivers.nodes.sensor_link_driver`` (the console script
``sensor_link_driver`` is the same entry point) in a child process that inherits the isolated
ROS domain of conftest.py. The virtual MCU streams 200 Hz samples from a thread of this
process; a subscriber node here checks imu/data_raw, imu/mag, wheels/state and /diagnostics.
Every published value is checked against the set of values the emulator was given (within
quantisation), so a corrupted frame or an encoder spike that got through would fail the test.
All waits poll with generous deadlines for something to happen; what the tests assert is read
from the messages themselves (values, MCU-derived stamps, the driver's counters) and from the
emulator's sample count, never from the test's wall clock, so a slow machine cannot fail them.
"""
import ast
import math
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from testbed_common.testing.ros_helpers import PeerNode, wait_for
from testbed_drivers.emulators.virtual_mcu import VirtualMcu, VirtualMcuConfig
from testbed_drivers.sensor_link.gy80 import Gy80Config, rotation_matrix
from testbed_common.testing.paths import CONFIG  # noqa: I100

pytestmark = pytest.mark.ros

PARAMS = CONFIG / 'sensor_link.yaml'
STARTUP_S = 30.0  # rclpy import + bootstrap re-exec on a loaded machine
# A private namespace as well as the private domain: other test runs on the same host may publish
# the same relative topic names (e.g. a simulated plant's wheels/state).
NS = f'/sensor_link_test_{os.getpid()}'
CPR = 4096
# Mounting used on both sides: gyro turned 90 deg about z, accelerometer upside down (180 deg
# about x), magnetometer as the board.
GYRO_AXES = [0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0]
ACCEL_AXES = [1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0]
CHIP_BIAS = (0.01, -0.02, 0.015)  # rad/s zero-rate offset in chip axes
WHEEL_SPEEDS = (5.0, -3.0, 0.5)  # rad/s
GYRO_TOL = Gy80Config().gyro_rad_s_per_lsb * 3  # quantisation of sample and bias
ACCEL_TOL = Gy80Config().accel_m_s2_per_lsb * 0.51
MAG_TOL = Gy80Config().mag_t_per_lsb * 0.51


def driver_cmd(*params):
    cmd = [sys.executable, '-m', 'testbed_drivers.nodes.sensor_link_driver', '--ros-args',
           '--params-file', str(PARAMS), '-r', f'__ns:={NS}']
    for prm in params:
        cmd += ['-p', prm]
    return cmd


class Stream(threading.Thread):
    """Feeds the virtual MCU at 200 Hz of MCU time; records every true value it was given."""

    def __init__(self, mcu):
        super().__init__(daemon=True)
        self.mcu = mcu
        self.lock = threading.Lock()
        self.gyro = (0.0, 0.0, 0.0)
        self.accel = (0.0, 0.0, 9.80665)
        self.mag = (2e-5, 0.0, -4e-5)
        self.sent_gyro = {self.gyro}
        self.sent_accel = {self.accel}
        self.sent_mag = {self.mag}
        self.sent_counts = set()
        self.spiked_counts = set()
        self.running = True
        self.samples = 0
        self.wobble = 0.0    # > 0: gyro x alternates +-wobble from sample to sample

    def set(self, **kw):
        with self.lock:
            for k, v in kw.items():
                setattr(self, k, v)
                getattr(self, 'sent_' + k).add(v)

    def set_wobble(self, amplitude):
        """Shake the platform (gyro x = +-amplitude on alternate samples; 0 stops)."""
        with self.lock:
            self.wobble = amplitude
            self.sent_gyro.update({(amplitude, 0.0, 0.0), (-amplitude, 0.0, 0.0)})

    def spike(self):
        """Spike the next encoder frame; return the sample count it goes out after."""
        with self.lock:
            self.mcu.spike_next_encoder(100.0)
            self._spike_pending = True
            return self.samples

    def wait_samples(self, n, timeout_s=10.0):
        """Wait until the emulator has sent ``n`` samples in all."""
        return wait_for(lambda: self.samples >= n, timeout_s)

    def run(self):
        t0 = time.monotonic()
        i = 0
        self._spike_pending = False
        while self.running:
            t = i * 0.005
            with self.lock:
                angles = [w * t for w in WHEEL_SPEEDS]
                counts = self.mcu.wheel_counts(angles)
                self.sent_counts.add(counts)
                if self._spike_pending:
                    self.spiked_counts.add(tuple(c * 100 for c in counts))
                    self._spike_pending = False
                gyro = (self.wobble * (-1) ** i, 0.0, 0.0) if self.wobble else self.gyro
                self.mcu.send_sample(t, gyro, self.accel, self.mag, angles)
                self.samples += 1
            i += 1
            delay = t0 + i * 0.005 - time.monotonic()
            if delay > 0:
                time.sleep(delay)


class Listener(PeerNode):
    """In-process subscriber node on its own context and executor thread."""

    def __init__(self, port):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import Imu, JointState, MagneticField
        super().__init__('sensor_link_test_listener')
        self.status_name = f'sensor_link_driver: {port}'
        self.imu, self.mag, self.wheels, self.diag = [], [], [], []
        self.lock = threading.Lock()

        def keep(store):
            def cb(msg):
                with self.lock:
                    store.append((time.monotonic(), msg))
            return cb

        self.node.create_subscription(Imu, f'{NS}/imu/data_raw', keep(self.imu),
                                      qos_profile_sensor_data)
        self.node.create_subscription(MagneticField, f'{NS}/imu/mag', keep(self.mag),
                                      qos_profile_sensor_data)
        self.node.create_subscription(JointState, f'{NS}/wheels/state', keep(self.wheels),
                                      qos_profile_sensor_data)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', keep(self.diag), 10)
        self.start()

    def since(self, store, t):
        with self.lock:
            return [msg for (rx, msg) in store if rx >= t]

    def after(self, store, n):
        """Messages of ``store`` received after the first ``n``."""
        with self.lock:
            return [msg for (_rx, msg) in store[n:]]

    def count(self, store):
        with self.lock:
            return len(store)

    def last_diag(self, after=0.0):
        """Return (level, message, values) of the newest sensor_link status after ``after``."""
        with self.lock:
            items = [(rx, msg) for rx, msg in self.diag if rx >= after]
        for rx, arr in reversed(items):
            for st in arr.status:
                if st.name == self.status_name:
                    return st.level[0], st.message, {kv.key: kv.value for kv in st.values}
        return None


@pytest.fixture(scope='module')
def rig(tmp_path_factory):
    link = str(tmp_path_factory.mktemp('sensor_link') / 'testbed_sensors')
    listener = Listener(link)
    # The driver starts BEFORE the device exists: it must report that and keep retrying.
    proc = subprocess.Popen(driver_cmd(
        f'port:={link}', 'gyro_bias_window_s:=0.5', 'diagnostics_period_s:=0.25',
        'reconnect_backoff_max_s:=0.4', f'gyro_axes:={GYRO_AXES}', f'accel_axes:={ACCEL_AXES}'),
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True).start()
    mcu = stream = None
    try:
        assert wait_for(lambda: listener.last_diag() is not None, STARTUP_S), ''.join(lines)
        level, message, values = listener.last_diag()
        assert level == 2 and 'not found' in message, message
        mcu = VirtualMcu(VirtualMcuConfig(gyro_axes=GYRO_AXES, accel_axes=ACCEL_AXES,
                                          gyro_chip_bias_rad_s=CHIP_BIAS), link_path=link)
        mcu.boot()
        stream = Stream(mcu)
        stream.start()
        yield listener, stream, mcu, proc, lines
    finally:
        if stream is not None:
            stream.running = False
            stream.join(2.0)
        if proc.poll() is None:
            proc.send_signal(2)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
        if mcu is not None:
            mcu.close()
        listener.close()


def _close_to_any(vec, candidates, tol):
    return any(np.all(np.abs(np.subtract(vec, c)) <= tol) for c in candidates)


def check_all_published_values_were_sent(listener, stream):
    """No message may carry a value the emulator was not given (within quantisation)."""
    k = CPR / (2 * math.pi)
    # Messages first, then the emulator's record (which can only have grown since).
    imus = listener.since(listener.imu, 0)
    mags = listener.since(listener.mag, 0)
    wheels = listener.since(listener.wheels, 0)
    with stream.lock:
        sent_gyro, sent_accel = list(stream.sent_gyro), list(stream.sent_accel)
        sent_mag, sent_counts = list(stream.sent_mag), set(stream.sent_counts)
    for msg in imus:
        av, la = msg.angular_velocity, msg.linear_acceleration
        assert _close_to_any((av.x, av.y, av.z), sent_gyro, GYRO_TOL), av
        assert _close_to_any((la.x, la.y, la.z), sent_accel, ACCEL_TOL), la
    for msg in mags:
        f = msg.magnetic_field
        assert _close_to_any((f.x, f.y, f.z), sent_mag, MAG_TOL), f
    for msg in wheels:
        counts = tuple(int(round(p * k)) for p in msg.position)
        assert counts in sent_counts, counts


def test_values_match_emulator_input(rig):
    listener, stream, mcu, proc, lines = rig
    # Start-up: hello, 0.5 s of gyro bias estimation at rest, then imu/data_raw flows.
    assert wait_for(lambda: len(listener.imu) > 20, STARTUP_S), ''.join(lines)
    t_imu = time.monotonic()
    assert wait_for(lambda: listener.last_diag(after=t_imu) is not None, 10.0)
    level, message, values = listener.last_diag(after=t_imu)
    assert values['gyro_bias_status'] == 'estimated', values
    bias = np.array(ast.literal_eval(values['gyro_bias_rad_s']))
    expected_bias = rotation_matrix(GYRO_AXES, 'g') @ np.array(CHIP_BIAS)
    assert bias == pytest.approx(expected_bias, abs=GYRO_TOL)

    n_imu, n_mag, n_wheels = (listener.count(s) for s in (listener.imu, listener.mag,
                                                          listener.wheels))
    gyro, accel, mag_t = (0.1, -0.05, 0.02), (0.5, -0.3, 9.7), (1.5e-5, -2.5e-5, 3e-5)
    stream.set(gyro=gyro, accel=accel, mag=mag_t)

    def new_values_arrived():
        # the newest message of each topic, however long the way through the driver took
        imus, mags = listener.after(listener.imu, n_imu), listener.after(listener.mag, n_mag)
        if not imus or not mags or len(listener.after(listener.wheels, n_wheels)) < 5:
            return False
        av, f = imus[-1].angular_velocity, mags[-1].magnetic_field
        return (_close_to_any((av.x, av.y, av.z), [gyro], GYRO_TOL)
                and _close_to_any((f.x, f.y, f.z), [mag_t], MAG_TOL))
    assert wait_for(new_values_arrived, 10.0), listener.after(listener.imu, n_imu)[-1:]
    imu = listener.after(listener.imu, n_imu)[-1]
    av, la = imu.angular_velocity, imu.linear_acceleration
    assert (av.x, av.y, av.z) == pytest.approx(gyro, abs=GYRO_TOL)
    assert (la.x, la.y, la.z) == pytest.approx(accel, abs=ACCEL_TOL)
    assert imu.header.frame_id == 'imu_link'
    assert imu.orientation_covariance[0] == -1.0
    gyro_var = Gy80Config().gyro_variance_rad2_s2()[0]
    assert imu.angular_velocity_covariance[0] == pytest.approx(gyro_var)
    assert imu.angular_velocity_covariance[4] == pytest.approx(gyro_var)
    assert imu.linear_acceleration_covariance[8] == pytest.approx(
        Gy80Config().accel_variance_m2_s4()[2])
    mag = listener.after(listener.mag, n_mag)[-1]
    f = mag.magnetic_field
    assert (f.x, f.y, f.z) == pytest.approx(mag_t, abs=MAG_TOL)
    js = listener.after(listener.wheels, n_wheels)[-1]
    assert list(js.name) == ['wheel_x', 'wheel_y', 'wheel_z']
    assert list(js.velocity) == pytest.approx(WHEEL_SPEEDS, abs=2 * 2 * math.pi / CPR / 0.02)
    # Stamps follow the MCU sample times, 5 ms apart, not the host's read times (jitter, and
    # one time for all the frames of a read): each step is a whole number >= 1 of MCU periods
    # (best-effort delivery to this listener may skip messages on a loaded machine). Median:
    # the clock sync may legitimately move its offset at a rare new minimum latency.
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
              for m in listener.since(listener.imu, 0)[-200:]]
    steps = np.diff(stamps)
    periods = np.maximum(1, np.round(steps / 0.005))
    assert float(np.median(np.abs(steps - 0.005 * periods))) <= 2e-4, steps
    check_all_published_values_were_sent(listener, stream)


def test_corrupted_frames_counted_and_dropped(rig):
    listener, stream, mcu, proc, lines = rig
    assert wait_for(lambda: listener.last_diag() is not None, 10.0)
    before = listener.last_diag()[2]
    errors_before = sum(int(before[k]) for k in ('crc_errors', 'cobs_errors', 'length_errors',
                                                 'version_errors', 'unknown_type_errors'))
    t0 = time.monotonic()
    for _ in range(5):
        with stream.lock:
            mcu.corrupt_next(6)
            n = stream.samples
        # 6 corrupted frames, then good ones: at 2 frames per sample, wait 5 samples (in the
        # emulator's sample count, not in seconds) so each burst ends in its own resync
        assert stream.wait_samples(n + 5)
    n_imu = listener.count(listener.imu)
    stream.set(gyro=(-0.2, 0.1, 0.0))

    def counted():
        d = listener.last_diag(after=t0)
        if d is None:
            return False
        errors = sum(int(d[2][k]) for k in ('crc_errors', 'cobs_errors', 'length_errors',
                                            'version_errors', 'unknown_type_errors'))
        return errors - errors_before >= 25 and int(d[2]['resyncs']) > int(before['resyncs'])

    assert wait_for(counted, 10.0), listener.last_diag()

    def streaming_again():
        # imu/data_raw carries the value set after the corruption: the stream resumed
        return sum(_close_to_any((m.angular_velocity.x, m.angular_velocity.y,
                                  m.angular_velocity.z), [(-0.2, 0.1, 0.0)], GYRO_TOL)
                   for m in listener.after(listener.imu, n_imu)) >= 20
    assert wait_for(streaming_again, 10.0)
    check_all_published_values_were_sent(listener, stream)


def test_encoder_spike_never_reaches_wheels_state(rig):
    listener, stream, mcu, proc, lines = rig
    before = int(listener.last_diag()[2]['encoder_spikes_rejected'])
    t0 = time.monotonic()
    for _ in range(5):
        n = stream.spike()
        # one spiked sample, then two true ones before the next spike (emulator samples)
        assert stream.wait_samples(n + 3)
    assert wait_for(lambda: int(listener.last_diag(after=t0)[2]['encoder_spikes_rejected'])
                    >= before + 5 if listener.last_diag(after=t0) else False, 10.0)
    k = CPR / (2 * math.pi)
    received = {tuple(int(round(p * k)) for p in msg.position)
                for msg in listener.since(listener.wheels, 0)}
    assert stream.spiked_counts and not (received & stream.spiked_counts)
    check_all_published_values_were_sent(listener, stream)


def test_pulled_cable_reports_error_and_reconnects(rig):
    listener, stream, mcu, proc, lines = rig
    with stream.lock:
        mcu.pull_cable()
    t_pull = time.monotonic()

    def disconnected():
        d = listener.last_diag(after=t_pull)
        return d is not None and d[2]['link_state'] == 'disconnected' and d
    # (a report can also say 'no valid frame' before the driver notices the pull: wait for
    # the disconnected state, which must be an ERROR)
    assert wait_for(disconnected, 10.0), listener.last_diag()
    level, message, values = disconnected()
    assert level == 2 and 'disconnected' in message, (message, values)
    with stream.lock:
        mcu.plug_cable(reboot=True)
    t_plug = time.monotonic()
    assert wait_for(lambda: len(listener.since(listener.imu, t_plug)) > 20
                    and len(listener.since(listener.wheels, t_plug)) > 20, 15.0), ''.join(lines)

    def recovered():
        d = listener.last_diag(after=t_plug)
        # OK, or WARN only for 'sensor output stuck': the emulator is noise-free, so its
        # registers repeat exactly while the inputs are constant (a real GY-80 never does).
        return (d is not None and d[2]['link_state'] == 'streaming' and int(d[2]['reconnects'])
                >= 1 and (d[0] == 0 or d[0] == 1 and d[1].startswith('sensor output stuck')))

    assert wait_for(recovered, 10.0), listener.last_diag()
    assert proc.poll() is None
    check_all_published_values_were_sent(listener, stream)


def test_calibrate_gyro_service(rig):
    listener, stream, mcu, proc, lines = rig
    from std_srvs.srv import Trigger
    client = listener.node.create_client(Trigger, f'{NS}/imu/calibrate_gyro')
    assert client.wait_for_service(timeout_sec=10.0)

    def newest_gyro_x_is(values, n):
        imus = listener.after(listener.imu, n)
        return len(imus) >= 2 and all(
            any(abs(m.angular_velocity.x - v) <= GYRO_TOL for v in values) for m in imus[-2:])

    # Moving platform: refused, bias kept. The shaking is in the emulator's samples (every
    # sample alternates), and the request goes out only once the driver publishes it, so the
    # whole calibration window (samples after the request) is shaken, however slow the host.
    n = listener.count(listener.imu)
    stream.set_wobble(0.05)
    assert wait_for(lambda: newest_gyro_x_is((0.05, -0.05), n), 10.0)
    future = client.call_async(Trigger.Request())
    assert wait_for(future.done, 10.0)
    assert not future.result().success and 'moving' in future.result().message
    # At rest again: requested once the driver publishes rest samples, so the window is at rest.
    n = listener.count(listener.imu)
    stream.set_wobble(0.0)
    stream.set(gyro=(0.0, 0.0, 0.0))
    assert wait_for(lambda: newest_gyro_x_is((0.0,), n), 10.0)
    future = client.call_async(Trigger.Request())
    assert wait_for(future.done, 10.0)
    assert future.result().success, future.result().message


@pytest.mark.parametrize('param,name', [
    ('gyro_full_scale_dps:=300', 'gyro_full_scale_dps'),
    ('accel_range_g:=3', 'accel_range_g'),
    ('mag_gain_lsb_per_gauss:=1000', 'mag_gain_lsb_per_gauss'),
    ('baud:=12345', 'baud'),
    ('mag_axes:=[1.0,0.0,0.0,0.0,1.0,0.0,0.0,0.0,-1.0]', 'mag_axes'),
])
def test_bad_configuration_stops_with_parameter_name(param, name):
    proc = subprocess.run(driver_cmd('port:=/nonexistent/sensors', param), capture_output=True,
                          text=True, timeout=STARTUP_S)
    out = proc.stdout + proc.stderr
    # one fatal line naming the source, the parameter and its rule (the exit code is main's)
    assert proc.returncode != 0 and 'Traceback' not in out, out
    assert f'command line: {name}: ' in out and '(rule: ' in out, out
