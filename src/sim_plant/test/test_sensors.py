"""Tests of the GY-80 and encoder sensor models against datasheet figures and scipy."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sim_plant.sensors import EncoderModel, GY80Model, GY80Params

DEG = math.pi / 180.0
G0 = 9.80665


def body_from_lab(q, v_lab):
    """Independent reference: the scipy rotation of the paper quaternion is body -> lab."""
    r = Rotation.from_quat([q[1], q[2], q[3], q[0]])
    return r.inv().apply(v_lab)


def random_q(rng):
    q = Rotation.random(random_state=rng.integers(1 << 31)).as_quat()  # x, y, z, w
    return np.array([q[3], q[0], q[1], q[2]])


def test_noise_free_values_are_quantised_truth():
    p = GY80Params(noise=False, mag_odr_Hz=0.0)
    model = GY80Model(p, seed=1)
    rng = np.random.default_rng(5)
    for k in range(50):
        q = random_q(rng)
        w = rng.uniform(-1.0, 1.0, 3)
        s = model.sample(0.01 * k, q, w)
        # gyro: whole multiples of 8.75 mdps, within half an LSB of the truth
        step_g = 8.75e-3 * DEG
        np.testing.assert_allclose(s.gyro_rad_s / step_g, np.round(s.gyro_rad_s / step_g),
                                   atol=1e-9)
        assert np.all(np.abs(s.gyro_rad_s - w) <= 0.5 * step_g + 1e-12)
        # accel: +g z_lab in body axes, 3.9 mg steps
        f = body_from_lab(q, [0.0, 0.0, G0])
        step_a = 3.9e-3 * G0
        assert np.all(np.abs(s.accel_m_s2 - f) <= 0.5 * step_a + 1e-12)
        np.testing.assert_allclose(s.accel_m_s2 / step_a, np.round(s.accel_m_s2 / step_a),
                                   atol=1e-9)
        # mag: lab field in body axes, 1/1090 G steps
        b = body_from_lab(q, p.b_lab_T)
        step_m = 1e-4 / 1090.0
        assert np.all(np.abs(s.mag_T - b) <= 0.5 * step_m + 1e-15)
        assert model.true_gyro_bias_rad_s.tolist() == [0.0, 0.0, 0.0]


def test_gyro_noise_bias_and_quantisation_match_datasheet():
    p = GY80Params(gyro_bias_rw_dps_per_sqrt_s=0.0)
    model = GY80Model(p, seed=3)
    bias = model.true_gyro_bias_rad_s
    assert np.all(np.abs(bias) <= 10.0 * DEG) and np.linalg.norm(bias) > 0.1 * DEG
    n = 20000
    g = np.array([model.sample(k / 400.0, [1, 0, 0, 0], np.zeros(3)).gyro_rad_s
                  for k in range(n)])
    expected_sigma = 0.03 * math.sqrt(50.0) * DEG          # noise density x sqrt(bandwidth)
    np.testing.assert_allclose(g.std(axis=0), expected_sigma, rtol=0.05)
    np.testing.assert_allclose(g.mean(axis=0), bias, atol=4 * expected_sigma / math.sqrt(n))
    lsb = g / (8.75e-3 * DEG)
    np.testing.assert_allclose(lsb, np.round(lsb), atol=1e-6)


def test_gyro_bias_random_walk_grows_like_sqrt_time():
    p = GY80Params(gyro_bias_rw_dps_per_sqrt_s=1e-3)
    d = []
    for seed in range(300):
        m = GY80Model(p, seed=seed)
        b0 = m.true_gyro_bias_rad_s
        m.sample(0.0, [1, 0, 0, 0], np.zeros(3))
        m.sample(100.0, [1, 0, 0, 0], np.zeros(3))
        d.append(m.true_gyro_bias_rad_s - b0)
    std_dps = np.std(np.array(d)) / DEG
    assert std_dps == pytest.approx(1e-3 * math.sqrt(100.0), rel=0.1)


def test_accel_noise_matches_datasheet_lsb():
    model = GY80Model(GY80Params(), seed=11)
    n = 20000
    a = np.array([model.sample(k / 100.0, [1, 0, 0, 0], np.zeros(3)).accel_lsb
                  for k in range(n)], dtype=float)
    np.testing.assert_allclose(a.std(axis=0), [0.75, 0.75, 1.1], rtol=0.06)
    assert a[:, 2].mean() == pytest.approx(1.0 / 3.9e-3, abs=0.1)


def test_mag_noise_overflow_and_wheel_disturbance():
    p = GY80Params(mag_odr_Hz=0.0)
    model = GY80Model(p, seed=12)
    n = 10000
    m = np.array([model.sample(k / 75.0, [1, 0, 0, 0], np.zeros(3)).mag_T for k in range(n)])
    np.testing.assert_allclose(m.std(axis=0), 2e-3 * 1e-4, rtol=0.06)
    np.testing.assert_allclose(m.mean(axis=0), p.b_lab_T, atol=2e-8)
    # 12 V on every wheel: +0.32 G per axis, so x (0.54 G) stays in range, but 24 V overflows.
    s = model.sample(1000.0, [1, 0, 0, 0], np.zeros(3), wheel_voltage_V=[12.0, 12.0, 12.0])
    assert not s.mag_overflow
    assert np.linalg.norm(s.mag_T - np.asarray(p.b_lab_T)) > 1.5e-5   # swamped
    strong = GY80Model(GY80Params(mag_odr_Hz=0.0, mag_wheel_coupling_T_per_V=2e-5 * np.eye(3)),
                       seed=12)
    s = strong.sample(0.0, [1, 0, 0, 0], np.zeros(3), wheel_voltage_V=[0.0, 0.0, 12.0])
    assert s.mag_overflow and s.mag_lsb[2] == -4096 and s.mag_lsb[0] != -4096
    assert -4096 in s.mag_lsb.tolist()
    assert s.mag_T[s.mag_lsb.tolist().index(-4096)] == pytest.approx(-4096 / 1090.0 * 1e-4)


def test_saturation_at_full_scale():
    model = GY80Model(GY80Params(noise=False), seed=0)
    s = model.sample(0.0, [1, 0, 0, 0], np.array([400.0, -400.0, 100.0]) * DEG,
                     omega_dot_rad_s2=np.zeros(3))
    fs = round(250.0 / 8.75e-3)
    assert s.gyro_saturated
    assert s.gyro_lsb.tolist() == [fs, -fs, round(100.0 / 8.75e-3)]
    # lever arm: 30 rad/s about z at 0.5 m gives a centripetal 450 m/s^2 (>> 2 g)
    p = GY80Params(noise=False, accel_lever_arm_m=(0.5, 0.0, 0.0))
    s = GY80Model(p, seed=0).sample(0.0, [1, 0, 0, 0], [0.0, 0.0, 30.0],
                                    omega_dot_rad_s2=np.zeros(3))
    assert s.accel_saturated and s.accel_lsb[0] == -512


def test_mag_held_between_output_samples():
    model = GY80Model(GY80Params(mag_odr_Hz=75.0), seed=2)
    out = [model.sample(k / 375.0, [1, 0, 0, 0], np.zeros(3)) for k in range(375)]
    assert sum(s.mag_new for s in out) == 75      # 75 Hz output data rate
    for a, b in zip(out, out[1:]):
        if not b.mag_new:
            np.testing.assert_array_equal(a.mag_T, b.mag_T)


def test_deterministic_for_a_seed():
    def run(seed):
        m = GY80Model(GY80Params(gyro_sensitivity_error_max=0.02), seed=seed)
        return np.array([np.concatenate([s.gyro_rad_s, s.accel_m_s2, s.mag_T])
                         for s in (m.sample(k * 0.01, [0.9, 0.1, 0.3, 0.3], [0.1, 0.2, 0.3])
                                   for k in range(100))])
    np.testing.assert_array_equal(run(7), run(7))
    assert not np.array_equal(run(7), run(8))
    m = GY80Model(GY80Params(gyro_sensitivity_error_max=0.02), seed=7)
    assert np.all(np.abs(m.gyro_scale - 1.0) <= 0.02) and np.any(m.gyro_scale != 1.0)


def test_encoder_quantisation_and_speed_from_counts():
    cpr = 2000
    enc = EncoderModel(cpr, seed=0)
    step = 2 * math.pi / cpr
    speed_true, dt = 37.3, 0.005
    angles, speeds = [], []
    for k in range(200):
        a, s = enc.measure(k * dt, speed_true * k * dt + 0.1, speed_true)
        angles.append(a)
        speeds.append(s)
    angles = np.array(angles)
    np.testing.assert_allclose(angles / step, np.round(angles / step), atol=1e-9)
    true_angles = speed_true * np.arange(200) * dt + 0.1
    assert np.all((true_angles - angles >= -1e-12) & (true_angles - angles < step))
    # each speed is off by at most one count per interval; the mean is right
    assert np.all(np.abs(np.array(speeds[1:]) - speed_true) <= step / dt + 1e-9)
    assert np.mean(speeds[1:]) == pytest.approx(speed_true, rel=0.01)


def test_encoder_spikes_are_rare_large_and_deterministic():
    def run(seed):
        enc = EncoderModel(1000, seed=seed, spike_probability=0.01, spike_scale=100)
        out = [enc.measure(k * 0.01, 5.0 * k * 0.01, 5.0)[1] for k in range(5000)]
        return np.array(out), enc.spike_count
    s1, n1 = run(4)
    s2, n2 = run(4)
    np.testing.assert_array_equal(s1, s2)
    assert 25 <= n1 <= 80
    big = np.abs(s1 - 5.0) > 40 * 2 * math.pi / 1000 / 0.01
    assert big.sum() >= n1          # every spike corrupts the speed on both sides of it
    assert np.median(np.abs(s1 - 5.0)) < 2 * math.pi / 1000 / 0.01
