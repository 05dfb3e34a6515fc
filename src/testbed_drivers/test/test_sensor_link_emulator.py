"""Virtual MCU (no ROS): its frames decode to the given body-frame values; fault injection;
MCU -> host clock mapping.
"""
import math

import numpy as np
import pytest

from testbed_drivers.emulators.virtual_mcu import VirtualMcu, VirtualMcuConfig
from testbed_drivers.sensor_link import messages as m
from testbed_drivers.sensor_link.clock_sync import ClockSync
from testbed_drivers.sensor_link.gy80 import Gy80Config, Gy80Converter, rotation_matrix
from testbed_drivers.sensor_link.parser import FrameParser

AXES = [0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]  # a cyclic signed permutation


class Sink:
    def __init__(self):
        self.buf = bytearray()

    def write(self, data):
        self.buf += data
        return len(data)

    def close(self):
        pass

    def open(self):
        pass

    def take(self):
        data, self.buf = bytes(self.buf), bytearray()
        return data


def rig(**cfg):
    sink = Sink()
    config = VirtualMcuConfig(gyro_axes=AXES, accel_axes=AXES, mag_axes=AXES, **cfg)
    mcu = VirtualMcu(config, port=sink)
    conv = Gy80Converter(config.gy80, *(rotation_matrix(AXES, 'axes'),) * 3)
    return mcu, sink, FrameParser(), conv


def test_frames_decode_to_given_body_values():
    mcu, sink, parser, conv = rig()
    mcu.boot()
    gyro, accel, mag = (0.3, -0.2, 0.05), (1.0, -2.0, 9.5), (2.2e-5, -1.1e-5, -4.0e-5)
    wheels = (1.0, -2.5, 100.0)
    mcu.send_sample(0.005, gyro, accel, mag, wheels)
    frames = parser.feed(sink.take())
    assert [f.msg_type for f in frames] == [m.HELLO, m.IMU, m.ENCODERS]
    hello, imu, enc = (f.msg for f in frames)
    assert hello.flags & m.HELLO_FLAG_BOOT and frames[0].seq == 0
    assert Gy80Config.from_registers(**hello._asdict()) == mcu.config.gy80
    c = conv.config
    assert conv.gyro_rad_s(imu.gyro_counts) == pytest.approx(gyro, abs=c.gyro_rad_s_per_lsb)
    assert conv.accel_m_s2(imu.accel_counts) == pytest.approx(accel, abs=c.accel_m_s2_per_lsb)
    assert conv.mag_t(imu.mag_counts) == pytest.approx(mag, abs=c.mag_t_per_lsb)
    k = mcu.config.counts_per_rev / (2 * math.pi)
    assert enc.counts == tuple(round(w * k) for w in wheels)
    assert frames[1].t_us == frames[2].t_us == 5000


def test_periodic_hello_status_and_timestamp_wrap():
    mcu, sink, parser, _ = rig(t0_us=2 ** 32 - 2000)
    mcu.boot()
    frames = []
    for i in range(1, 202):
        mcu.send_sample(i * 0.005)
        frames += parser.feed(sink.take())
    types = [f.msg_type for f in frames]
    assert types.count(m.HELLO) == 2 and types.count(m.STATUS) == 1
    assert frames[1].t_us == 2 ** 32 - 2000 + 5000 - 2 ** 32  # micros() wrapped
    assert [f.seq for f in frames] == list(range(len(frames)))


def test_fault_injection():
    mcu, sink, parser, _ = rig()
    mcu.boot()
    parser.feed(sink.take())
    mcu.drop_next(2)
    mcu.send_sample(0.005)  # IMU and encoder frames both dropped: seq 1, 2 missing
    mcu.send_sample(0.010)
    assert [f.seq for f in parser.feed(sink.take())] == [3, 4]
    mcu.corrupt_next(1)
    mcu.send_sample(0.015)
    frames = parser.feed(sink.take())
    assert [f.seq for f in frames] == [6] and parser.stats.error_total == 1
    mcu.spike_next_encoder(100.0, wheel=1)
    mcu.send_sample(0.020, wheel_angles_rad=(1.0, 1.0, 1.0))
    enc = parser.feed(sink.take())[1].msg
    assert enc.counts[1] == 100 * enc.counts[0] and enc.counts[2] == enc.counts[0]
    mcu.set_stuck('gyro')
    mcu.send_sample(0.025, gyro_rad_s=(0.1, 0, 0))
    mcu.send_sample(0.030, gyro_rad_s=(0.5, 0, 0))
    imus = [f.msg for f in parser.feed(sink.take()) if f.msg_type == m.IMU]
    assert imus[0].gyro_counts == imus[1].gyro_counts and imus[1].gyro_status == 0
    mcu.set_stuck('gyro', False)
    mcu.pull_cable()
    mcu.plug_cable(0.1, reboot=True)
    frames = parser.feed(sink.take())
    assert frames[0].msg_type == m.HELLO and frames[0].seq == 0


def test_clock_sync_min_latency_and_drift():
    rng = np.random.default_rng(3)
    sync = ClockSync(max_drift_ppm=500)
    offset_ns = 1_000_000_000_000
    drift = 100e-6  # MCU clock 100 ppm slow relative to the host
    errors = []
    for i in range(4000):
        t_mcu_us = i * 5000
        true_host_ns = offset_ns + int(t_mcu_us * 1000 * (1 + drift))
        latency_ns = int(200_000 + rng.exponential(300_000))  # >= 0.2 ms, long tail
        stamp = sync.update(t_mcu_us, true_host_ns + latency_ns)
        assert stamp <= true_host_ns + latency_ns  # never in the future
        if i > 400:
            errors.append(stamp - true_host_ns)
    errors = np.array(errors) / 1e6
    # Stamps sit just above the minimum latency (0.2 ms), unaffected by the 0.3 ms mean tail.
    assert np.median(errors) == pytest.approx(0.2, abs=0.1)
    assert errors.max() < 0.5


def host_ns(offset_ns, t_mcu_us):
    return offset_ns + t_mcu_us * 1000


def test_clock_sync_a_stall_keeps_the_stamps_on_the_mcu_clock():
    """A backlog read 1.5 s late (a starved host process) and draining at 10x the frame rate:
    the stamps stay t_mcu + offset (the true sample instants + the 0.2 ms minimum latency; the
    estimate may rise at max_drift_ppm while the late frames are within 0.5 s), every frame
    more than 0.5 s late is counted, no reset.
    """
    sync = ClockSync()
    offset_ns = 7_000_000_000
    for i in range(400):                                     # 2 s at 200 Hz, 0.2 ms latency
        sync.update(i * 5000, host_ns(offset_ns, i * 5000) + 200_000)
    stall_end_ns = host_ns(offset_ns, 400 * 5000) + 1_500_000_000
    late = 0
    for k, i in enumerate(range(400, 700)):                   # 1.5 s of frames, read late
        t_mcu = i * 5000
        t_read = max(host_ns(offset_ns, t_mcu) + 200_000, stall_end_ns + k * 500_000)
        late += t_read - host_ns(offset_ns, t_mcu) > 500_000_000
        stamp = sync.update(t_mcu, t_read)
        drift_ns = 500e-6 * (t_mcu - 400 * 5000) * 1000
        assert 0 <= stamp - (host_ns(offset_ns, t_mcu) + 200_000) <= drift_ns, (i, stamp)
    assert late > 100 and sync.stalled_frames == late and sync.resets == 0


def test_clock_sync_a_host_clock_step_is_taken_once_it_persists():
    sync = ClockSync(step_confirm_s=2.0)
    offset_ns = 1_000_000_000_000
    for i in range(200):
        sync.update(i * 5000, host_ns(offset_ns, i * 5000))
    # the host clock steps 5 s forward: kept as a stall for 2 s of MCU time, then taken
    stamps = [sync.update(i * 5000, host_ns(offset_ns, i * 5000) + 5_000_000_000)
              for i in range(200, 700)]
    before = [s - host_ns(offset_ns, i * 5000) for s, i in zip(stamps, range(200, 700))]
    assert before[:400] == [0] * 400 and sync.stalled_frames == 400
    assert sync.resets == 1 and set(before[400:]) == {5_000_000_000}
    # and 5 s back: below the estimate, taken at once
    stamp = sync.update(700 * 5000, host_ns(offset_ns, 700 * 5000))
    assert stamp == host_ns(offset_ns, 700 * 5000) and sync.resets == 2


def test_clock_sync_refuses_nonsense_settings():
    with pytest.raises(ValueError, match='reset_threshold_s'):
        ClockSync(reset_threshold_s=0.0)
