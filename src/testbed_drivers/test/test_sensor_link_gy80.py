"""GY-80 raw -> SI conversions against datasheet values worked by hand, axis maps, calibration."""
import math

import numpy as np
import pytest

from testbed_common.validation import ConfigError
from testbed_drivers.sensor_link import gy80
from testbed_drivers.sensor_link.gy80 import (CalibrationError, Gy80Config, Gy80Converter,
                                              HardwareConfigError, rotation_matrix)

G = 9.80665


def test_gyro_datasheet_sensitivity():
    # L3G4200D Table 4: 8.75 mdps/digit at 250 dps -> 1000 counts = 8.75 dps = 0.152716 rad/s
    conv = Gy80Converter(Gy80Config(gyro_full_scale_dps=250))
    assert conv.gyro_rad_s((1000, -1000, 0)) == pytest.approx([0.1527163, -0.1527163, 0], 1e-6)
    # 500 dps: 17.50 mdps/digit; 2000 dps: 70 mdps/digit -> 1000 counts = 70 dps = 1.22173 rad/s
    assert Gy80Converter(Gy80Config(gyro_full_scale_dps=500)).gyro_rad_s((1000, 0, 0))[0] \
        == pytest.approx(17.5 * math.pi / 180, 1e-9)
    assert Gy80Converter(Gy80Config(gyro_full_scale_dps=2000)).gyro_rad_s((1000, 0, 0))[0] \
        == pytest.approx(1.2217305, 1e-7)


def test_accel_datasheet_scale():
    # ADXL345 full resolution 3.9 mg/LSB: 256 counts = 0.9984 g = 9.79096 m/s^2
    conv = Gy80Converter(Gy80Config(accel_range_g=2, accel_full_resolution=True))
    assert conv.accel_m_s2((0, 0, 256)) == pytest.approx([0, 0, 0.9984 * G], 1e-9)
    # FULL_RES keeps 3.9 mg/LSB at 16 g; 10-bit mode at 16 g is 31.2 mg/LSB
    assert Gy80Converter(Gy80Config(accel_range_g=16)).accel_m_s2((100, 0, 0))[0] \
        == pytest.approx(0.39 * G)
    ten_bit = Gy80Converter(Gy80Config(accel_range_g=16, accel_full_resolution=False))
    assert ten_bit.accel_m_s2((100, 0, 0))[0] == pytest.approx(3.12 * G)
    assert Gy80Config(accel_range_g=16).accel_count_limits == (-4096, 4095)  # 13 bits
    assert Gy80Config(accel_range_g=2).accel_count_limits == (-512, 511)  # 10 bits


def test_mag_datasheet_gain():
    # HMC5883L: gain 1090 LSB/G -> 1090 counts = 1 G = 1e-4 T; gain 230 -> 230 counts = 1 G
    conv = Gy80Converter(Gy80Config(mag_gain_lsb_per_gauss=1090))
    assert conv.mag_t((1090, -545, 0)) == pytest.approx([1e-4, -0.5e-4, 0], 1e-12)
    assert Gy80Converter(Gy80Config(mag_gain_lsb_per_gauss=230)).mag_t((230, 0, 0))[0] \
        == pytest.approx(1e-4)
    assert conv.mag_t((-4096, 0, 0)) is None  # overflow register value


def test_axis_rotation_and_inverse():
    # GY-80 mounted turned 90 deg about z: body x = chip y, body y = -chip x
    r = rotation_matrix([0, 1, 0, -1, 0, 0, 0, 0, 1], 'gyro_axes')
    conv = Gy80Converter(Gy80Config(), gyro_axes=r, accel_axes=r, mag_axes=r)
    assert conv.gyro_rad_s((1000, 0, 0)) == pytest.approx([0, -0.1527163, 0], 1e-6)
    assert conv.accel_m_s2((0, 256, 0)) == pytest.approx([0.9984 * G, 0, 0])
    body = np.array([0.3, -0.2, 0.1])
    counts = conv.gyro_counts(body)
    assert counts == (int(round(0.2 / conv.config.gyro_rad_s_per_lsb)),
                      int(round(0.3 / conv.config.gyro_rad_s_per_lsb)),
                      int(round(0.1 / conv.config.gyro_rad_s_per_lsb)))
    assert conv.gyro_rad_s(counts) == pytest.approx(body, abs=conv.config.gyro_rad_s_per_lsb)
    f = np.array([1.0, -2.0, 9.8])
    assert conv.accel_m_s2(conv.accel_counts(f)) == pytest.approx(
        f, abs=conv.config.accel_m_s2_per_lsb / 2 + 1e-12)
    b = np.array([2e-5, -1e-5, -4e-5])
    assert conv.mag_t(conv.mag_counts(b)) == pytest.approx(b, abs=conv.config.mag_t_per_lsb)


def test_inverse_saturates_like_the_chips():
    conv = Gy80Converter(Gy80Config())
    assert conv.gyro_counts((10.0, -10.0, 0)) == (32767, -32768, 0)  # beyond 250 dps
    assert conv.accel_counts((0, 0, 5 * G)) == (0, 0, 511)  # 2 g full-res: 10 bits
    assert conv.mag_counts((2e-4, 0, 0))[0] == gy80.MAG_OVERFLOW  # 2 G > 2047/1090 G


def test_bad_configuration_names_parameter():
    for kwargs, name in [({'gyro_full_scale_dps': 300}, 'gyro_full_scale_dps'),
                         ({'accel_range_g': 3}, 'accel_range_g'),
                         ({'mag_gain_lsb_per_gauss': 1000}, 'mag_gain_lsb_per_gauss'),
                         ({'gyro_odr_hz': 300}, 'gyro_odr_hz')]:
        with pytest.raises(HardwareConfigError, match=name) as exc:
            Gy80Config(**kwargs)
        assert exc.value.parameter == name
        # the suite's one ConfigError: what the node runner refuses a start with
        assert isinstance(exc.value, ConfigError)
    with pytest.raises(HardwareConfigError, match='gyro_axes: is not a rotation'):
        rotation_matrix([1, 1, 0, 0, 1, 0, 0, 0, 1], 'gyro_axes')
    with pytest.raises(HardwareConfigError, match='mag_axes: is a reflection'):
        rotation_matrix([1, 0, 0, 0, 1, 0, 0, 0, -1], 'mag_axes')
    with pytest.raises(HardwareConfigError, match='accel_axes: needs 9 numbers'):
        rotation_matrix([1, 0, 0], 'accel_axes')
    rotation_matrix([math.cos(0.3), -math.sin(0.3), 0, math.sin(0.3), math.cos(0.3), 0,
                     0, 0, 1], 'gyro_axes')  # a general rotation is fine


def test_registers_roundtrip_all_ranges():
    for fs in (250, 500, 2000):
        for rng in (2, 4, 8, 16):
            for gain in gy80.MAG_GAIN_LSB_PER_GAUSS:
                for full_res in (True, False):
                    c = Gy80Config(gyro_full_scale_dps=fs, accel_range_g=rng,
                                   mag_gain_lsb_per_gauss=gain, accel_full_resolution=full_res)
                    assert Gy80Config.from_registers(**c.registers()) == c
    # Default registers as the firmware writes them (docs / sensor_link.h)
    assert Gy80Config().registers() == {
        'l3g_ctrl_reg1': 0x6F, 'l3g_ctrl_reg4': 0x80, 'adxl_bw_rate': 0x0B,
        'adxl_data_format': 0x08, 'hmc_cra': 0x18, 'hmc_crb': 0x20, 'hmc_mode': 0x00}


def test_datasheet_noise_covariances():
    c = Gy80Config()  # 200 Hz, 50 Hz cut-off
    sigma_dps = 0.03 * math.sqrt(math.pi / 2 * 50)  # 0.266 dps
    assert c.gyro_variance_rad2_s2() == pytest.approx([(sigma_dps * math.pi / 180) ** 2] * 3)
    sigma_xy = 0.75 * 3.9e-3 * G * math.sqrt(2)  # 200 Hz ODR
    assert c.accel_variance_m2_s4()[0] == pytest.approx(sigma_xy ** 2)
    assert c.mag_variance_t2()[0] == pytest.approx((2e-7) ** 2 + (1e-4 / 1090) ** 2 / 12)
    r = rotation_matrix([0, 1, 0, -1, 0, 0, 0, 0, 1], 'accel_axes')
    cov = gy80.covariance_in_body(c.accel_variance_m2_s4(), r)
    assert np.count_nonzero(cov - np.diag(np.diag(cov))) == 0  # still diagonal
    assert cov[2, 2] == pytest.approx((1.1 * 3.9e-3 * G * math.sqrt(2)) ** 2)


def test_gyro_bias_at_rest_and_moving():
    rng = np.random.default_rng(1)
    bias = np.array([0.02, -0.01, 0.005])
    samples = bias + rng.normal(0, 0.003, (400, 3))
    est, std = gy80.estimate_gyro_bias(samples, max_std_rad_s=0.01, max_bias_rad_s=0.17)
    assert est == pytest.approx(bias, abs=4 * 0.003 / 20)
    assert std == pytest.approx([0.003] * 3, rel=0.2)
    t = np.arange(400) * 0.005
    moving = samples + np.outer(0.1 * np.sin(2 * t), [1, 0, 0])
    with pytest.raises(CalibrationError, match='platform moving'):
        gy80.estimate_gyro_bias(moving, 0.01, 0.17)
    with pytest.raises(CalibrationError, match='zero-rate level'):
        gy80.estimate_gyro_bias(samples + [0.5, 0, 0], 0.01, 0.17)
    with pytest.raises(CalibrationError, match='only 3'):
        gy80.estimate_gyro_bias(samples[:3], 0.01, 0.17)


def test_hard_soft_iron_fit_recovers_distortion():
    rng = np.random.default_rng(2)
    v = rng.normal(size=(500, 3))
    true = 5e-5 * v / np.linalg.norm(v, axis=1)[:, None]  # 50 uT in all directions
    distortion = np.array([[1.2, 0.1, 0.0], [0.1, 0.9, 0.05], [0.0, 0.05, 1.05]])
    hard = np.array([1.5e-5, -0.8e-5, 2.0e-5])
    measured = true @ distortion.T + hard
    h, s = gy80.fit_hard_soft_iron(measured, field_norm_t=5e-5)
    assert h == pytest.approx(hard, abs=1e-9)
    assert s == pytest.approx(np.linalg.inv(distortion), abs=1e-6)
    conv = Gy80Converter(Gy80Config(), mag_hard_iron_t=h, mag_soft_iron=s)
    counts = np.rint(measured[0] / conv.config.mag_t_per_lsb)
    assert conv.mag_t(counts) == pytest.approx(true[0], abs=3 * conv.config.mag_t_per_lsb)
    with pytest.raises(CalibrationError):
        gy80.fit_hard_soft_iron(measured[:5])
