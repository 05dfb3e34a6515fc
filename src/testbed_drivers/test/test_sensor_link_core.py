"""SensorLinkCore without ROS: frames built here with the codec (messages.encode_wire: COBS,
CRC-16, the v1 layouts) fed through a real SerialPort whose pyserial object is a stand-in
(``serial_factory``), on an injected monotonic clock.

The expected values are worked by hand from the datasheet figures (L3G4200D 8.75 mdps/LSB at
250 dps, ADXL345 3.9 mg/LSB full resolution, HMC5883L 1090 LSB/G) and from the register
layouts of the chips (CTRL_REG4 FS bits 5:4, ...), not taken from the code under test:
the link states and their diagnostics, the hello checks, a stuck sensor at its threshold,
the gyro bias against the mean of the samples, a refused estimate on a moving platform, the
covariances, a lost link and its reconnect. One test runs the reader thread on a real
pseudo-terminal.
"""
import errno
import math

import numpy as np
import pytest

from testbed_common.testing.ros_helpers import wait_for
from testbed_common.validation import ConfigError
from testbed_drivers.emulators.pty_port import PtyPort
from testbed_drivers.sensor_link import messages as m
from testbed_drivers.sensor_link.core import (CONFIG_MISMATCH, DISCONNECTED, ImuOutput,
                                              MagOutput, SensorLinkCore, STREAMING,
                                              WAIT_HELLO, WheelsOutput)
from testbed_drivers.sensor_link.parameters import SCHEMA
from testbed_drivers.serial_port import SerialPort

PORT = '/dev/test_sensors'
DEG = math.pi / 180.0
GYRO_RAD_S_PER_LSB = 8.75e-3 * DEG             # L3G4200D at +-250 dps
ACCEL_M_S2_PER_LSB = 3.9e-3 * 9.80665          # ADXL345 full resolution
MAG_T_PER_LSB = 1e-4 / 1090                    # HMC5883L gain 1090 LSB/G, 1 G = 1e-4 T
IMU_PERIOD_US = 5000
# Hello registers of the stock firmware, by hand from the datasheets:
#   L3G4200D CTRL_REG1 0x1F: DR 00 (100 Hz), BW 01 (25 Hz), PD and X/Y/Z on;
#   CTRL_REG4 0x80: BDU, little-endian, FS 00 (250 dps); 0x90 would be FS 01 (500 dps);
#   ADXL345 BW_RATE 0x0A (100 Hz), DATA_FORMAT 0x08 (FULL_RES, +-2 g);
#   HMC5883L CRA 0x70 (8 averages, 15 Hz), CRB 0x20 (gain 1090), MODE 0 (continuous).
REGISTERS = dict(l3g_ctrl_reg1=0x1F, l3g_ctrl_reg4=0x80, adxl_bw_rate=0x0A,
                 adxl_data_format=0x08, hmc_cra=0x70, hmc_crb=0x20, hmc_mode=0x00)


def hello(boot=True, **changes):
    fields = dict(fw_major=1, fw_minor=2, fw_patch=3,
                  flags=m.HELLO_FLAG_BOOT if boot else 0, l3g_who_am_i=0xD3,
                  adxl_devid=0xE5, hmc_id=b'H43', counts_per_rev=4096,
                  imu_period_us=IMU_PERIOD_US, encoder_period_us=IMU_PERIOD_US, **REGISTERS)
    fields.update(changes)
    return m.Hello(**fields)


def imu(gyro=(0, 0, 0), accel=(0, 0, 256), mag=(100, 0, -200), flags=m.IMU_FLAG_MAG_FRESH):
    return m.ImuSample(tuple(gyro), tuple(accel), tuple(mag), 0x0F, flags)


class Clock:
    """Monotonic seconds that move only when the test says so."""

    def __init__(self, t=100.0):
        self.t = t

    def __call__(self):
        return self.t


class Line:
    """The device side of a stand-in serial line: bytes queued for the driver, a cable."""

    def __init__(self):
        self.rx = bytearray()
        self.present = True          # the device node exists
        self.broken = False          # reads fail (cable pulled while open)
        self.opens = 0
        self.seq = 0

    def factory(self, port, **_kw):
        if not self.present:
            raise FileNotFoundError(errno.ENOENT, f'No such file or directory: {port!r}')
        self.opens += 1
        self.broken = False
        return _FakeSerial(self)

    def send(self, msg, t_us, seq=None):
        """Queue ``msg`` framed as the firmware frames it (next sequence number; a BOOT hello
        after the one 0x00 the firmware sends at reset, which ends a frame cut by the open).
        """
        self.seq = self.seq if seq is None else seq
        if isinstance(msg, m.Hello) and msg.flags & m.HELLO_FLAG_BOOT:
            self.rx += b'\x00'
        self.rx += m.encode_wire(msg, self.seq, t_us)
        self.seq = (self.seq + 1) & 0xFFFF


class _FakeSerial:
    """pyserial's surface that SerialPort uses; no descriptor (wait_readable says True)."""

    def __init__(self, line):
        self.line = line

    def read(self, n):
        if self.line.broken:
            raise OSError(errno.EIO, 'Input/output error')
        data = bytes(self.line.rx[:n])
        del self.line.rx[:n]
        return data

    def reset_input_buffer(self):
        pass

    def close(self):
        pass


def values(**overrides):
    given = {'port': PORT, 'wheel_directions': [1, 1, 1], 'gyro_bias_at_startup': False,
             **overrides}
    return SCHEMA.resolve(given, {})[0]


def make(**overrides):
    clock, line = Clock(), Line()
    v = values(**overrides)
    port = SerialPort(PORT, v['baud'], 0.01, 0.04, clock=clock, serial_factory=line.factory)
    logs = []
    core = SensorLinkCore(v, port=port, clock=clock, host_ns=lambda: int(clock.t * 1e9),
                          log=lambda severity, text: logs.append((severity, text)))
    return core, line, clock, logs


def poll(core, clock, dt=0.001):
    """One reader cycle, ``dt`` seconds later."""
    clock.t += dt
    return core.poll(0.0)


def streaming(**overrides):
    """A core that has opened the port and accepted a hello at MCU time 0."""
    core, line, clock, logs = make(**overrides)
    poll(core, clock)
    line.send(hello(), 0)
    assert poll(core, clock) == [] and core.state == STREAMING
    return core, line, clock, logs


def feed_imu(core, line, clock, samples, t0_us=IMU_PERIOD_US):
    """Queue one IMU frame per sample, 5 ms apart in MCU time from ``t0_us``; the outputs."""
    for i, sample in enumerate(samples):
        line.send(sample, t0_us + i * IMU_PERIOD_US)
    return poll(core, clock)


# ------------------------------------------------------------------ link states
def test_link_states_and_their_diagnostics():
    core, line, clock, logs = make(hello_timeout_s=3.0)
    line.present = False
    assert poll(core, clock) == []
    level, message, v = core.status()
    assert (core.state, level) == (DISCONNECTED, 2)
    assert 'not found' in message and PORT in message and v['link_state'] == 'disconnected'
    assert v['firmware_version'] == 'unknown' and v['mcu_i2c_errors'] == 'unknown'
    line.present = True
    poll(core, clock, 0.05)                 # past the 0.01 s back-off: opened
    assert core.state == WAIT_HELLO and line.opens == 1
    assert core.status()[:2] == (1, 'waiting for the hello frame')
    # frames before the hello are counted, never output (the 0x00 ends the frame the open
    # cut; the parser drops what comes before it)
    line.rx += b'\x00'
    line.send(imu(gyro=(100, 0, 0)), 1000)
    assert poll(core, clock) == [] and core.counts['frames_before_hello'] == 1
    clock.t += 3.5
    level, message, _ = core.status()
    assert level == 2 and 'no hello frame' in message
    line.send(hello(), 2000)
    poll(core, clock)
    level, message, v = core.status()
    assert core.state == STREAMING and level == 0 and message.startswith('streaming')
    assert v['firmware_version'] == '1.2.3' and v['hw_quadrature'] is False
    # 0.5 s (link_timeout_s' default) without a valid frame while streaming: ERROR
    clock.t += 0.6
    level, message, _ = core.status()
    assert level == 2 and 'no valid frame for 0.60 s' in message
    assert ('info', 'sensor MCU streaming: firmware 1.2.3, IMU 200 Hz') in logs


def test_outputs_in_si_units():
    core, line, clock, _ = streaming(accel_axes=[1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
                                                 0.0, 0.0, -1.0])   # upside down about x
    out = feed_imu(core, line, clock, [imu(gyro=(1000, -2000, 40), accel=(10, -20, 256),
                                           mag=(1090, 0, -545))])
    [i, mg] = out
    assert isinstance(i, ImuOutput) and isinstance(mg, MagOutput)
    assert i.angular_velocity_rad_s == pytest.approx(
        [1000 * GYRO_RAD_S_PER_LSB, -2000 * GYRO_RAD_S_PER_LSB, 40 * GYRO_RAD_S_PER_LSB])
    assert i.linear_acceleration_m_s2 == pytest.approx(
        [10 * ACCEL_M_S2_PER_LSB, 20 * ACCEL_M_S2_PER_LSB, -256 * ACCEL_M_S2_PER_LSB])
    assert mg.magnetic_field_t == pytest.approx([1e-4, 0.0, -0.5e-4])   # 1 G, -0.5 G
    # wheels: the first encoder frame is the baseline; the next moves 1024 counts in 10 ms
    line.send(m.EncoderCounts((0, 0, 0)), 2 * IMU_PERIOD_US)
    assert poll(core, clock) == []
    line.send(m.EncoderCounts((1024, -1024, 0)), 4 * IMU_PERIOD_US)
    [w] = poll(core, clock)
    assert isinstance(w, WheelsOutput)
    assert w.positions_rad == pytest.approx([math.pi / 2, -math.pi / 2, 0.0])  # 1/4 turn
    assert w.velocities_rad_s == pytest.approx([math.pi / 2 / 0.01, -math.pi / 2 / 0.01, 0])


def test_stamps_follow_the_mcu_clock_not_the_read_times():
    core, line, clock, _ = streaming()
    line.send(imu(), IMU_PERIOD_US)
    [a, _mag] = poll(core, clock, 0.001)
    line.send(imu(), 2 * IMU_PERIOD_US)
    [b, _mag] = poll(core, clock, 0.0073)            # read 7.3 ms later: 2.3 ms more latency
    # 5 ms apart as sampled; the offset may only creep up at the 500 ppm drift bound
    assert b.stamp_ns - a.stamp_ns == pytest.approx(5_000_000, abs=5_000)


def test_sequence_gaps_and_corrupted_frames_are_counted():
    core, line, clock, _ = streaming()
    core.status()
    line.send(imu(), 5000, seq=1)
    line.send(imu(), 10000, seq=4)                   # 2 and 3 lost on the way
    wire = bytearray(m.encode_wire(imu(), 5, 15000))
    wire[3] ^= 0x55                                  # a flipped byte: the CRC fails
    line.rx += wire
    line.send(imu(), 20000, seq=6)
    assert len([o for o in poll(core, clock) if isinstance(o, ImuOutput)]) == 3
    level, message, v = core.status()
    assert (v['sequence_gaps'], v['frames_lost'], v['crc_errors']) == (2, 3, 1)
    assert level == 1 and message == '1 corrupted frames dropped'


# ------------------------------------------------------------------ hello checks
@pytest.mark.parametrize('changes,names', [
    ({'l3g_ctrl_reg4': 0x90}, ['parameter gyro_full_scale_dps = 250 but the firmware uses 500']),
    ({'counts_per_rev': 2048}, ['counts_per_revolution = 4096 but the firmware reports 2048']),
    ({'hmc_id': b'QMC'}, ['HMC5883L ID']),
    ({'l3g_who_am_i': 0xD4, 'adxl_data_format': 0x09},      # 0x09: FULL_RES, +-4 g
     ['WHO_AM_I 0xD4', 'parameter accel_range_g = 2 but the firmware uses 4']),
])
def test_a_hello_that_contradicts_the_parameters_stops_the_outputs(changes, names):
    core, line, clock, logs = make()
    poll(core, clock)
    line.send(hello(**changes), 0)
    line.send(imu(gyro=(100, 0, 0)), IMU_PERIOD_US)
    assert poll(core, clock) == []
    level, message, v = core.status()
    assert core.state == CONFIG_MISMATCH and level == 2
    for name in names:
        assert name in message, message
    assert [s for s, text in logs if 'hello rejected' in text] == ['error']
    # the firmware fixed and rebooted: streaming
    line.send(hello(), 0, seq=0)
    line.send(imu(gyro=(100, 0, 0)), IMU_PERIOD_US)
    assert [type(o) for o in poll(core, clock)] == [ImuOutput, MagOutput]


# ------------------------------------------------------------------ stuck sensors
def test_stuck_gyro_is_warned_at_the_threshold():
    core, line, clock, _ = streaming(stuck_samples=5)
    # 5 identical gyro readings are 4 repeats; the accelerometer changes every sample
    feed_imu(core, line, clock, [imu(gyro=(7, 8, 9), accel=(0, 0, 250 + k)) for k in range(5)])
    level, message, v = core.status()
    assert level == 0 and v['stuck_samples'] == {'gyro': 4, 'accel': 0, 'mag': 4}
    feed_imu(core, line, clock, [imu(gyro=(7, 8, 9), accel=(0, 0, 300), mag=(1, 2, 3))],
             t0_us=6 * IMU_PERIOD_US)
    level, message, v = core.status()
    assert level == 1 and message == 'sensor output stuck: gyro', message
    # moving again: the warning goes
    feed_imu(core, line, clock, [imu(gyro=(7, 8, 10), accel=(0, 0, 301), mag=(1, 2, 4))],
             t0_us=7 * IMU_PERIOD_US)
    assert core.status()[0] == 0
    # the threshold is a run-time parameter: used from the next report
    assert core.stage({'stuck_samples': 1}) == ''
    assert core.stage({'baud': 9600}) == 'baud: cannot change while the driver runs'


# ------------------------------------------------------------------ gyro bias
def test_start_up_bias_is_the_mean_of_the_window():
    core, line, clock, logs = make(gyro_bias_at_startup=True, gyro_bias_window_s=0.05)
    poll(core, clock)
    line.send(hello(), 0)
    poll(core, clock)
    assert core.status()[2]['gyro_bias_status'] == 'estimating'
    # 10 samples at 5 ms from 5 ms to 50 ms: the 50 ms window after the hello
    x = [10, 12] * 5
    y = [-20] * 10
    z = list(range(10))
    out = feed_imu(core, line, clock, [imu(gyro=(x[k], y[k], z[k])) for k in range(10)])
    mean_counts = np.array([11.0, -20.0, 4.5])                   # by hand
    expected = mean_counts * GYRO_RAD_S_PER_LSB
    # held back during the window; the sample that completes it goes out, bias removed
    [last] = [o for o in out if isinstance(o, ImuOutput)]
    assert last.angular_velocity_rad_s == pytest.approx(
        [1 * GYRO_RAD_S_PER_LSB, 0.0, 4.5 * GYRO_RAD_S_PER_LSB], abs=1e-12)   # (12, -20, 9)
    v = core.status()[2]
    assert v['gyro_bias_status'] == 'estimated'
    assert core.converter.gyro_bias_rad_s == pytest.approx(expected, rel=1e-12)
    assert v['gyro_bias_rad_s'] == pytest.approx(expected, abs=1e-7)
    # from now on the bias is removed: 21 counts - 11 counts on x
    [i, _mag] = feed_imu(core, line, clock, [imu(gyro=(21, -20, 4))], t0_us=11 * IMU_PERIOD_US)
    assert i.angular_velocity_rad_s == pytest.approx(
        [10 * GYRO_RAD_S_PER_LSB, 0.0, -0.5 * GYRO_RAD_S_PER_LSB], abs=1e-12)
    assert any(s == 'info' and text.startswith('gyro bias [') for s, text in logs)


def test_bias_request_on_a_moving_platform_is_refused_and_the_bias_kept():
    core, line, clock, _ = streaming(gyro_bias_window_s=0.05)
    before = core.converter.gyro_bias_rad_s.copy()
    request, why = core.begin_bias_estimate()
    assert why == '' and not request.done.is_set()
    again, why = core.begin_bias_estimate()
    assert again is None and why == 'a gyro bias estimate is already running'
    # +-200 counts = +-0.0305 rad/s from sample to sample: std above 0.015 rad/s
    out = feed_imu(core, line, clock, [imu(gyro=(200 * (-1) ** k, 0, 0)) for k in range(10)])
    assert len([o for o in out if isinstance(o, ImuOutput)]) == 10    # not held back
    assert request.done.is_set()
    success, message = request.result
    assert not success and 'platform moving' in message
    assert np.array_equal(core.converter.gyro_bias_rad_s, before)
    level, message, v = core.status()
    assert level == 1 and 'gyro bias failed: platform moving' in message


def test_bias_request_refused_unless_streaming_and_abandoned_without_samples():
    core, line, clock, _ = make()
    request, why = core.begin_bias_estimate()
    assert request is None and why.startswith('sensor link is disconnected')
    core, line, clock, _ = streaming()
    request, _ = core.begin_bias_estimate()
    core.abandon_bias_estimate(request, 'no IMU samples arrived during the calibration window')
    assert request.result == (False, 'no IMU samples arrived during the calibration window')
    assert core.status()[2]['gyro_bias_status'].startswith('failed: no IMU samples')
    assert core.begin_bias_estimate()[0] is not None      # a new one may start


# ------------------------------------------------------------------ covariances
def test_covariances_stddev_or_datasheet_in_the_body_frame():
    # gyro: a given sigma squared on the diagonal
    core, line, clock, _ = streaming(angular_velocity_stddev_rad_s=0.01,
                                     accel_axes=[1.0, 0.0, 0.0, 0.0, 0.0, -1.0,
                                                 0.0, 1.0, 0.0])    # 90 deg about x
    [i, mg] = feed_imu(core, line, clock, [imu()])
    assert i.angular_velocity_covariance == pytest.approx(
        [1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-4], abs=1e-15)
    # accelerometer: datasheet 0.75 / 0.75 / 1.1 LSB rms (x, y, z of the chip, 100 Hz);
    # body y is chip z and body z is chip -y
    lsb2 = ACCEL_M_S2_PER_LSB ** 2
    assert i.linear_acceleration_covariance == pytest.approx(
        [0.75 ** 2 * lsb2, 0, 0, 0, 1.1 ** 2 * lsb2, 0, 0, 0, 0.75 ** 2 * lsb2], rel=1e-9)
    # magnetometer: 2 mG noise floor plus the quantisation of 1 LSB (1/12 LSB^2)
    var = (2e-3 * 1e-4) ** 2 + MAG_T_PER_LSB ** 2 / 12
    assert mg.magnetic_field_covariance == pytest.approx([var, 0, 0, 0, var, 0, 0, 0, var],
                                                         rel=1e-9)


# ------------------------------------------------------------------ lost link
def test_lost_link_reported_and_reconnected():
    core, line, clock, logs = streaming()
    feed_imu(core, line, clock, [imu()])
    line.broken = True                               # the cable pulled: reads fail
    assert poll(core, clock) == []
    level, message, v = core.status()
    assert core.state == DISCONNECTED and level == 2
    assert message.startswith(f'disconnected: read failed on {PORT}')
    assert v['disconnects'] == 1 and v['port_last_error'].startswith('read failed')
    assert ('error', f'sensor link lost: {v["port_last_error"]}') in logs
    line.present = False                             # unplugged
    for _ in range(5):
        poll(core, clock, 0.05)
    level, message, v = core.status()
    assert level == 2 and 'not found' in message and v['disconnects'] == 1
    line.present = True                              # plugged back: reopened, hello again
    poll(core, clock, 0.05)
    assert core.state == WAIT_HELLO and line.opens == 2
    line.send(hello(), 0, seq=0)                     # the board rebooted (auto-reset)
    poll(core, clock)
    out = feed_imu(core, line, clock, [imu(gyro=(3, 0, 0))])
    assert [type(o) for o in out] == [ImuOutput, MagOutput]
    v = core.status()[2]
    assert (v['link_state'], v['reconnects'], v['disconnects']) == ('streaming', 1, 1)


def test_a_rule_across_parameters_is_refused_naming_it():
    with pytest.raises(ConfigError, match='reconnect_backoff_max_s: 0.1 s is below '
                                          'reconnect_backoff_initial_s = 0.5 s'):
        SensorLinkCore(values(reconnect_backoff_initial_s=0.5, reconnect_backoff_max_s=0.1))


# ------------------------------------------------------------------ the reader thread
def test_reader_thread_on_a_pseudo_terminal(tmp_path):
    link = str(tmp_path / 'ttySENSORS')
    pty = PtyPort(link)
    got = []
    core = SensorLinkCore(values(port=link))
    try:
        core.start(got.append)
        assert wait_for(lambda: core.state == WAIT_HELLO, 10.0)
        pty.write(b'\x00' + m.encode_wire(hello(), 0, 0))
        assert wait_for(lambda: core.state == STREAMING, 10.0), core.status()
        pty.write(m.encode_wire(imu(gyro=(1000, 0, 0)), 1, IMU_PERIOD_US))
        assert wait_for(lambda: len(got) >= 2, 10.0), got
        assert got[0].angular_velocity_rad_s[0] == pytest.approx(1000 * GYRO_RAD_S_PER_LSB)
        with pytest.raises(RuntimeError):      # a second reader is a bug: refused
            core.start(got.append)
    finally:
        core.close()
        pty.close()
    assert not core.port.is_open and core._thread is None
