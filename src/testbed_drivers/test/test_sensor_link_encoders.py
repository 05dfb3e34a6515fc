"""Wheel encoders: int32 count and u32 timestamp wrap, speed, spike rejection."""
import math

from hypothesis import assume, given, settings, strategies as st
import pytest

from testbed_drivers.sensor_link.encoders import (WheelEncoders, wrap_int32_delta,
                                                  wrap_u32_delta)

CPR = 4096
K = CPR / (2 * math.pi)


def make(**kw):
    args = dict(counts_per_rev=CPR, max_speed_rad_s=700.0, max_accel_rad_s2=2000.0,
                margin_counts=4, velocity_window_s=0.02)
    args.update(kw)
    return WheelEncoders(**args)


def int32(v):
    return ((v + 2 ** 31) % 2 ** 32) - 2 ** 31


def test_wrap_helpers():
    assert wrap_int32_delta(-2 ** 31, 2 ** 31 - 1) == 1
    assert wrap_int32_delta(2 ** 31 - 1, -2 ** 31) == -1
    assert wrap_u32_delta(5, 0xFFFFFFFB) == 10


def feed(enc, speeds, n, t0_us=0, c0=(0, 0, 0), dt_us=5000):
    out = []
    for i in range(n):
        t = i * dt_us
        counts = [int32(c0[j] + round(speeds[j] * t * 1e-6 * K)) for j in range(3)]
        out.append(enc.update(counts, (t0_us + t) & 0xFFFFFFFF))
    return out


def test_speed_from_counts_and_mcu_time():
    enc = make()
    states = feed(enc, (10.0, -50.0, 0.0), 50)
    assert states[0] is None  # baseline
    last = states[-1]
    assert last.velocities_rad_s == pytest.approx((10.0, -50.0, 0.0), abs=2 / K / 0.02)
    assert last.positions_rad == pytest.approx((10 * 0.245, -50 * 0.245, 0), abs=1 / K)


def test_int32_count_wrap_and_u32_time_wrap():
    enc = make()
    c0 = (2 ** 31 - 500, -2 ** 31 + 500, 0)  # wheel 0 wraps up, wheel 1 wraps down
    states = feed(enc, (100.0, -100.0, 1.0), 40, t0_us=2 ** 32 - 60000, c0=c0)
    assert all(s is not None for s in states[1:])
    assert enc.spikes_rejected == [0, 0, 0] and enc.timestamp_errors == 0
    last = states[-1]
    assert last.velocities_rad_s == pytest.approx((100.0, -100.0, 1.0), abs=0.2)
    # Position keeps counting through the wrap (unwrapped, starts at the first raw count).
    assert last.positions_rad[0] == pytest.approx((c0[0] + 100 * 0.195 * K) / K, abs=2 / K)
    assert last.t_us == 2 ** 32 - 60000 + 39 * 5000


def test_spike_of_100x_is_rejected_and_counted():
    enc = make()
    feed(enc, (20.0, 0, 0), 20)
    t = 20 * 5000
    true = [round(20.0 * t * 1e-6 * K), 0, 0]
    assert enc.update([true[0] * 100, 0, 0], t) is None
    assert enc.spikes_rejected == [1, 0, 0]
    t += 5000
    good = enc.update([round(20.0 * t * 1e-6 * K), 0, 0], t)
    assert good.positions_rad[0] == pytest.approx(20.0 * t * 1e-6, abs=1 / K)
    assert good.velocities_rad_s[0] == pytest.approx(20.0, abs=0.5)


def test_small_count_spike_caught_by_acceleration_bound():
    enc = make()
    feed(enc, (0.0, 0.0, 0.0), 10, c0=(3, 3, 3))
    # 3 -> 300 is within max speed x dt (700 rad/s x 5 ms = 2282 counts) but impossible as a
    # speed change of 373 rad/s within 5 ms.
    assert enc.update([300, 3, 3], 50000) is None
    assert enc.spikes_rejected == [1, 0, 0]
    speed_only = make(max_accel_rad_s2=0.0)
    feed(speed_only, (0.0, 0.0, 0.0), 10, c0=(3, 3, 3))
    assert speed_only.update([300, 3, 3], 50000) is not None  # documented limitation


def test_persistent_counter_jump_is_rebased():
    enc = make()
    feed(enc, (0.0, 0.0, 0.0), 10, c0=(1000, 0, 0))
    last = None
    for i in range(5):
        last = enc.update([-50000, 0, 0], 50000 + i * 5000)
    assert enc.rebases[0] == 1 and enc.spikes_rejected[0] == 3
    assert last.positions_rad[0] == pytest.approx(1000 / K, abs=2 / K)  # angle continuous


def test_timestamp_glitch_and_directions():
    enc = make(directions=(1, -1, 1))
    feed(enc, (10.0, 10.0, 10.0), 5)
    assert enc.update([0, 0, 0], 20000) is None  # repeated timestamp
    assert enc.timestamp_errors == 1
    s = enc.update([round(10 * 0.025 * K)] * 3, 25000)
    assert s.velocities_rad_s[1] == pytest.approx(-10.0, abs=0.5)
    with pytest.raises(ValueError, match='directions'):
        make(directions=(1, 2, 1))


@settings(max_examples=150, deadline=None)
@given(st.floats(-600, 600), st.integers(-2 ** 31, 2 ** 31 - 1), st.integers(0, 2 ** 32 - 1),
       st.integers(3, 30), st.sampled_from([100, -100]))
def test_100x_spike_never_reaches_output(speed, c0, t0, spike_at, factor):
    enc = make()
    outputs = []
    for i in range(40):
        t = i * 5000
        count = int32(c0 + round(speed * t * 1e-6 * K))
        sent = int32(count * factor) if i == spike_at else count
        if i == spike_at:
            # a spike is a jump no wheel can make: beyond the documented speed bound
            # (max_speed * dt + margin counts); 100 x a count near 0 is a plausible step
            assume(abs(sent - count) > 700.0 * 5000e-6 * K + 4)
        s = enc.update([sent, count, count], (t0 + t) & 0xFFFFFFFF)
        if i == spike_at:
            if sent == count:  # 100 x 0 = 0: no spike to see
                return
            assert s is None
        elif s is not None:
            outputs.append(s)
            # wheel 0 must track the true angle of the other wheels exactly
            assert s.positions_rad[0] == s.positions_rad[1]
    assert enc.spikes_rejected[0] == 1 and enc.spikes_rejected[1] == 0
    assert len(outputs) == 38
