"""GY-80 raw registers -> SI units, axis maps, gyro bias at rest, magnetometer calibration.

Datasheet figures (from the L3G4200D, ADXL345 and HMC5883L datasheets):

* L3G4200D: sensitivity 8.75 / 17.50 / 70 mdps/digit at +-250 / 500 / 2000 dps (Table 4);
  rate noise density 0.03 dps/sqrt(Hz); zero-rate level +-10 / 15 / 75 dps; ODR/cut-off from
  CTRL_REG1 (Table 22); full scale from CTRL_REG4 FS1:FS0; BLE = 0 (little-endian).
* ADXL345: full resolution 3.9 mg/LSB at every range; 10-bit mode 3.9 / 7.8 / 15.6 / 31.2 mg/LSB
  at +-2 / 4 / 8 / 16 g; noise 0.75 LSB rms (X, Y) and 1.1 LSB rms (Z) at 100 Hz ODR full-res.
* HMC5883L: gain table 1370 ... 230 LSB/gauss (CRB GN2:0), output -2048 ... 2047, overflow reads
  -4096; noise floor about 2 milligauss; 1 gauss = 1e-4 T.

Axis maps are 3x3 rotation matrices ``R_body_chip`` (row-major, 9 numbers) with
``v_body = R_body_chip @ v_chip``; "body" is the ``imu_link`` frame, aligned with the platform
body. The inverse conversions (SI body -> register counts, with the chips' rounding and
saturation) are here too, so the virtual MCU is the exact inverse of the driver.
"""
import dataclasses
import math
from typing import Dict, Optional, Sequence, Tuple

import numpy as np

from testbed_common.validation import ConfigError

STANDARD_GRAVITY_M_S2 = 9.80665
DEG_TO_RAD = math.pi / 180.0
GAUSS_TO_TESLA = 1e-4

# ---- L3G4200D -----------------------------------------------------------------------------
L3G_WHO_AM_I = 0xD3
GYRO_SENSITIVITY_DPS_PER_LSB = {250: 8.75e-3, 500: 17.50e-3, 2000: 70.0e-3}
GYRO_FS_BITS = {250: 0b00, 500: 0b01, 2000: 0b10}
GYRO_ZERO_RATE_LEVEL_DPS = {250: 10.0, 500: 15.0, 2000: 75.0}
GYRO_NOISE_DENSITY_DPS_RTHZ = 0.03
GYRO_ODR_HZ = {0b00: 100, 0b01: 200, 0b10: 400, 0b11: 800}
# Table 22: cut-off (Hz) for DR (ODR) and BW bits.
GYRO_CUTOFF_HZ = {
    100: (12.5, 25.0, 25.0, 25.0),
    200: (12.5, 25.0, 50.0, 70.0),
    400: (20.0, 25.0, 50.0, 110.0),
    800: (30.0, 35.0, 50.0, 110.0),
}
INT16_MIN, INT16_MAX = -32768, 32767

# ---- ADXL345 ------------------------------------------------------------------------------
ADXL_DEVID = 0xE5
ACCEL_RANGES_G = (2, 4, 8, 16)
ACCEL_RANGE_BITS = {2: 0b00, 4: 0b01, 8: 0b10, 16: 0b11}
ACCEL_FULL_RES_G_PER_LSB = 3.9e-3
ACCEL_10BIT_G_PER_LSB = {2: 3.9e-3, 4: 7.8e-3, 8: 15.6e-3, 16: 31.2e-3}
ACCEL_NOISE_LSB_RMS_100HZ = (0.75, 0.75, 1.1)
ACCEL_ODR_CODES = {3200.0 / 2 ** (15 - code): code for code in range(6, 16)}  # 6.25 .. 3200 Hz
ADXL_FULL_RES_BIT = 0x08

# ---- HMC5883L -----------------------------------------------------------------------------
HMC_ID = b'H43'
MAG_GAIN_LSB_PER_GAUSS = (1370, 1090, 820, 660, 440, 390, 330, 230)  # index = GN2:0
MAG_ODR_HZ = (0.75, 1.5, 3.0, 7.5, 15.0, 30.0, 75.0)  # index = DO2:0
MAG_AVERAGING = (1, 2, 4, 8)  # index = MA1:0
MAG_COUNT_MIN, MAG_COUNT_MAX = -2048, 2047
MAG_OVERFLOW = -4096
MAG_NOISE_FLOOR_GAUSS = 2e-3


class HardwareConfigError(ConfigError):
    """A configuration value the hardware cannot have; ``parameter`` names it (a parameter or
    a register of a hello frame). A :class:`testbed_common.validation.ConfigError`.
    """

    def __init__(self, parameter: str, message: str):
        super().__init__(f'{parameter}: {message}')
        self.parameter = parameter


class CalibrationError(RuntimeError):
    """Calibration refused (platform moving, too few samples, implausible result)."""


def _choices(values) -> str:
    return ', '.join(str(v) for v in values)


@dataclasses.dataclass(frozen=True)
class Gy80Config:
    """Configured full-scale ranges and rates of the three chips (what the firmware writes)."""

    gyro_full_scale_dps: int = 250
    gyro_odr_hz: int = 200
    gyro_cutoff_hz: float = 50.0
    accel_range_g: int = 2
    accel_full_resolution: bool = True
    accel_odr_hz: float = 200.0
    mag_gain_lsb_per_gauss: int = 1090
    mag_odr_hz: float = 75.0
    mag_averaging: int = 1

    def __post_init__(self):
        """Reject values the chips do not have (names the offending field)."""
        if self.gyro_full_scale_dps not in GYRO_SENSITIVITY_DPS_PER_LSB:
            raise HardwareConfigError(
                'gyro_full_scale_dps', f'{self.gyro_full_scale_dps} dps is not a '
                f'L3G4200D range (choose {_choices(GYRO_FS_BITS)})')
        if self.gyro_odr_hz not in GYRO_CUTOFF_HZ:
            raise HardwareConfigError(
                'gyro_odr_hz', f'{self.gyro_odr_hz} Hz is not a L3G4200D ODR '
                f'(choose {_choices(GYRO_CUTOFF_HZ)})')
        if self.gyro_cutoff_hz not in GYRO_CUTOFF_HZ[self.gyro_odr_hz]:
            raise HardwareConfigError(
                'gyro_cutoff_hz', f'{self.gyro_cutoff_hz} Hz is not a cut-off of '
                f'ODR {self.gyro_odr_hz} Hz (choose '
                f'{_choices(sorted(set(GYRO_CUTOFF_HZ[self.gyro_odr_hz])))})')
        if self.accel_range_g not in ACCEL_RANGE_BITS:
            raise HardwareConfigError(
                'accel_range_g', f'+-{self.accel_range_g} g is not an ADXL345 '
                f'range (choose {_choices(ACCEL_RANGES_G)})')
        if float(self.accel_odr_hz) not in ACCEL_ODR_CODES:
            raise HardwareConfigError(
                'accel_odr_hz', f'{self.accel_odr_hz} Hz is not an ADXL345 ODR '
                f'(choose {_choices(sorted(ACCEL_ODR_CODES))})')
        if self.mag_gain_lsb_per_gauss not in MAG_GAIN_LSB_PER_GAUSS:
            raise HardwareConfigError(
                'mag_gain_lsb_per_gauss', f'{self.mag_gain_lsb_per_gauss} LSB/G '
                f'is not in the HMC5883L gain table '
                f'({_choices(MAG_GAIN_LSB_PER_GAUSS)})')
        if float(self.mag_odr_hz) not in MAG_ODR_HZ:
            raise HardwareConfigError(
                'mag_odr_hz', f'{self.mag_odr_hz} Hz is not an HMC5883L ODR '
                f'(choose {_choices(MAG_ODR_HZ)})')
        if self.mag_averaging not in MAG_AVERAGING:
            raise HardwareConfigError(
                'mag_averaging', f'{self.mag_averaging} is not an HMC5883L '
                f'averaging count (choose {_choices(MAG_AVERAGING)})')

    # ---- register images (what the firmware writes, what the hello frame reports) ----
    def registers(self) -> Dict[str, int]:
        """Return the register values for this configuration (names as in messages.Hello)."""
        dr = {v: k for k, v in GYRO_ODR_HZ.items()}[self.gyro_odr_hz]
        bw = GYRO_CUTOFF_HZ[self.gyro_odr_hz].index(self.gyro_cutoff_hz)
        return {
            # DR1 DR0 BW1 BW0 PD Zen Yen Xen: normal mode, all axes on
            'l3g_ctrl_reg1': (dr << 6) | (bw << 4) | 0x0F,
            # BDU = 1 (no update between MSB and LSB read), BLE = 0 (little-endian), FS
            'l3g_ctrl_reg4': 0x80 | (GYRO_FS_BITS[self.gyro_full_scale_dps] << 4),
            'adxl_bw_rate': ACCEL_ODR_CODES[float(self.accel_odr_hz)],
            'adxl_data_format': ((ADXL_FULL_RES_BIT if self.accel_full_resolution else 0)
                                 | ACCEL_RANGE_BITS[self.accel_range_g]),
            'hmc_cra': (MAG_AVERAGING.index(self.mag_averaging) << 5)
            | (MAG_ODR_HZ.index(float(self.mag_odr_hz)) << 2),
            'hmc_crb': MAG_GAIN_LSB_PER_GAUSS.index(self.mag_gain_lsb_per_gauss) << 5,
            'hmc_mode': 0x00,
        }

    @classmethod
    def from_registers(cls, l3g_ctrl_reg1: int, l3g_ctrl_reg4: int, adxl_bw_rate: int,
                       adxl_data_format: int, hmc_cra: int, hmc_crb: int,
                       **_ignored) -> 'Gy80Config':
        """Decode register values (e.g. a hello frame); HardwareConfigError naming the register."""
        fs_bits = (l3g_ctrl_reg4 >> 4) & 0b11
        fs = 2000 if fs_bits == 0b11 else {v: k for k, v in GYRO_FS_BITS.items()}[fs_bits]
        if l3g_ctrl_reg4 & 0x40:
            raise HardwareConfigError(
                'l3g_ctrl_reg4', f'0x{l3g_ctrl_reg4:02X}: BLE = 1 (big-endian) '
                'is not supported')
        odr = GYRO_ODR_HZ[(l3g_ctrl_reg1 >> 6) & 0b11]
        cutoff = GYRO_CUTOFF_HZ[odr][(l3g_ctrl_reg1 >> 4) & 0b11]
        rate_code = adxl_bw_rate & 0x0F
        accel_odr = {v: k for k, v in ACCEL_ODR_CODES.items()}.get(rate_code)
        if accel_odr is None:
            raise HardwareConfigError(
                'adxl_bw_rate', f'0x{adxl_bw_rate:02X}: rate code below 6.25 Hz')
        do = (hmc_cra >> 2) & 0b111
        if do >= len(MAG_ODR_HZ):
            raise HardwareConfigError('hmc_cra', f'0x{hmc_cra:02X}: DO = 7 is reserved')
        return cls(
            gyro_full_scale_dps=fs, gyro_odr_hz=odr, gyro_cutoff_hz=cutoff,
            accel_range_g=ACCEL_RANGES_G[adxl_data_format & 0b11],
            accel_full_resolution=bool(adxl_data_format & ADXL_FULL_RES_BIT),
            accel_odr_hz=accel_odr,
            mag_gain_lsb_per_gauss=MAG_GAIN_LSB_PER_GAUSS[(hmc_crb >> 5) & 0b111],
            mag_odr_hz=MAG_ODR_HZ[do], mag_averaging=MAG_AVERAGING[(hmc_cra >> 5) & 0b11])

    def range_mismatches(self, other: 'Gy80Config') -> Tuple[str, ...]:
        """Return the names of conversion-relevant fields that differ from ``other``."""
        names = ('gyro_full_scale_dps', 'accel_range_g', 'accel_full_resolution',
                 'mag_gain_lsb_per_gauss')
        return tuple(n for n in names if getattr(self, n) != getattr(other, n))

    # ---- scale factors ----
    @property
    def gyro_rad_s_per_lsb(self) -> float:
        """Return the gyro scale factor (datasheet sensitivity) in rad/s per LSB."""
        return GYRO_SENSITIVITY_DPS_PER_LSB[self.gyro_full_scale_dps] * DEG_TO_RAD

    @property
    def accel_m_s2_per_lsb(self) -> float:
        """Return the accelerometer scale factor in m/s^2 per LSB."""
        g_per_lsb = (ACCEL_FULL_RES_G_PER_LSB if self.accel_full_resolution
                     else ACCEL_10BIT_G_PER_LSB[self.accel_range_g])
        return g_per_lsb * STANDARD_GRAVITY_M_S2

    @property
    def accel_count_limits(self) -> Tuple[int, int]:
        """Return the output range in LSB (10 bits, or 10-13 bits in full resolution)."""
        bits = 10
        if self.accel_full_resolution:
            bits += ACCEL_RANGE_BITS[self.accel_range_g]
        return -(1 << (bits - 1)), (1 << (bits - 1)) - 1

    @property
    def mag_t_per_lsb(self) -> float:
        """Return the magnetometer scale factor in tesla per LSB."""
        return GAUSS_TO_TESLA / self.mag_gain_lsb_per_gauss

    # ---- datasheet noise as variances in chip axes ----
    def gyro_variance_rad2_s2(self) -> np.ndarray:
        """Per-axis gyro variance: density^2 x ENBW (pi/2 x cut-off), COMPUTED from Table 4."""
        sigma = GYRO_NOISE_DENSITY_DPS_RTHZ * math.sqrt(math.pi / 2 * self.gyro_cutoff_hz)
        return np.full(3, (sigma * DEG_TO_RAD) ** 2)

    def accel_variance_m2_s4(self) -> np.ndarray:
        """Per-axis accel variance: 0.75/0.75/1.1 LSB(3.9 mg) rms at 100 Hz, x sqrt(ODR/100)."""
        scale = ACCEL_FULL_RES_G_PER_LSB * STANDARD_GRAVITY_M_S2
        sigma = np.array(ACCEL_NOISE_LSB_RMS_100HZ) * scale * math.sqrt(self.accel_odr_hz / 100)
        return sigma ** 2

    def mag_variance_t2(self) -> np.ndarray:
        """Per-axis mag variance: 2 mG noise floor plus the quantisation of the chosen gain."""
        sigma2 = (MAG_NOISE_FLOOR_GAUSS * GAUSS_TO_TESLA) ** 2 + self.mag_t_per_lsb ** 2 / 12
        return np.full(3, sigma2)


def rotation_matrix(values: Sequence[float], parameter: str, tol: float = 1e-6) -> np.ndarray:
    """Validate a row-major 3x3 axis map: orthonormal with determinant +1 (no reflection)."""
    if len(values) != 9:
        raise HardwareConfigError(parameter, f'needs 9 numbers (row-major 3x3), got {len(values)}')
    r = np.asarray(values, dtype=float).reshape(3, 3)
    if not np.all(np.isfinite(r)):
        raise HardwareConfigError(parameter, 'contains a non-finite number')
    err = np.abs(r @ r.T - np.eye(3)).max()
    if err > tol:
        raise HardwareConfigError(
            parameter, f'is not a rotation: R R^T differs from I by {err:.3g} '
            '(rows must be orthonormal, e.g. a signed permutation)')
    det = np.linalg.det(r)
    if det < 0:
        raise HardwareConfigError(
            parameter, 'is a reflection (det = -1), not a rotation: the chips are '
            'right-handed, flip the sign of one more row')
    return r


def covariance_in_body(variance_chip: np.ndarray, r_body_chip: np.ndarray) -> np.ndarray:
    """Return the 3x3 covariance R diag(var) R^T (diagonal for signed-permutation maps)."""
    return r_body_chip @ np.diag(variance_chip) @ r_body_chip.T


class Gy80Converter:
    """Raw counts (chip axes) -> SI units in the body frame, with calibration applied."""

    def __init__(self, config: Gy80Config, gyro_axes: np.ndarray = np.eye(3),
                 accel_axes: np.ndarray = np.eye(3), mag_axes: np.ndarray = np.eye(3),
                 mag_hard_iron_t: Sequence[float] = (0.0, 0.0, 0.0),
                 mag_soft_iron: np.ndarray = np.eye(3)):
        self.config = config
        self.gyro_axes = np.asarray(gyro_axes, dtype=float)
        self.accel_axes = np.asarray(accel_axes, dtype=float)
        self.mag_axes = np.asarray(mag_axes, dtype=float)
        self.mag_hard_iron_t = np.asarray(mag_hard_iron_t, dtype=float)
        self.mag_soft_iron = np.asarray(mag_soft_iron, dtype=float)
        self.gyro_bias_rad_s = np.zeros(3)
        self._g = self.gyro_axes * config.gyro_rad_s_per_lsb
        self._a = self.accel_axes * config.accel_m_s2_per_lsb
        self._m = self.mag_axes * config.mag_t_per_lsb

    def gyro_rad_s_uncorrected(self, counts) -> np.ndarray:
        """Return the body rate in rad/s before bias removal."""
        return self._g @ np.asarray(counts, dtype=float)

    def gyro_rad_s(self, counts) -> np.ndarray:
        """Return the body rate in rad/s with the current bias estimate removed."""
        return self._g @ np.asarray(counts, dtype=float) - self.gyro_bias_rad_s

    def accel_m_s2(self, counts) -> np.ndarray:
        """Return the specific force in m/s^2 (body frame; +g upwards at rest)."""
        return self._a @ np.asarray(counts, dtype=float)

    def mag_t(self, counts) -> Optional[np.ndarray]:
        """Return the calibrated field in tesla, or None if an axis reads overflow (-4096)."""
        if MAG_OVERFLOW in counts:
            return None
        raw = self._m @ np.asarray(counts, dtype=float)
        return self.mag_soft_iron @ (raw - self.mag_hard_iron_t)

    # ---- inverse (used by the virtual MCU): SI body -> counts as the chips would output ----
    def gyro_counts(self, rate_rad_s, chip_bias_rad_s=(0.0, 0.0, 0.0)) -> Tuple[int, ...]:
        """Counts for a body rate plus an additive chip-frame zero-rate offset, saturated."""
        chip = self.gyro_axes.T @ np.asarray(rate_rad_s, float) + np.asarray(chip_bias_rad_s)
        return _quantise(chip / self.config.gyro_rad_s_per_lsb, INT16_MIN, INT16_MAX)

    def accel_counts(self, specific_force_m_s2) -> Tuple[int, ...]:
        """Counts for a body specific force, saturated to the configured output width."""
        chip = self.accel_axes.T @ np.asarray(specific_force_m_s2, float)
        lo, hi = self.config.accel_count_limits
        return _quantise(chip / self.config.accel_m_s2_per_lsb, lo, hi)

    def mag_counts(self, field_t) -> Tuple[int, ...]:
        """Counts for a body field (no iron effects); outside -2048..2047 reads -4096."""
        chip = self.mag_axes.T @ np.asarray(field_t, float) / self.config.mag_t_per_lsb
        out = []
        for v in chip:
            c = int(np.rint(v))
            out.append(c if MAG_COUNT_MIN <= c <= MAG_COUNT_MAX else MAG_OVERFLOW)
        return tuple(out)


def _quantise(values, lo: int, hi: int) -> Tuple[int, ...]:
    return tuple(int(min(hi, max(lo, np.rint(v)))) for v in values)


def estimate_gyro_bias(samples_rad_s, max_std_rad_s: float, max_bias_rad_s: float,
                       min_samples: int = 10) -> Tuple[np.ndarray, np.ndarray]:
    """Return (bias, std) per axis from samples taken at rest; raise CalibrationError if moving.

    The platform counts as moving when any axis' standard deviation exceeds ``max_std_rad_s``.
    A constant rotation has no variance, so the mean must also stay within ``max_bias_rad_s``
    (the datasheet zero-rate level of the range): a faster, steady spin is refused as well.
    """
    data = np.asarray(samples_rad_s, dtype=float).reshape(-1, 3)
    if len(data) < min_samples:
        raise CalibrationError(f'only {len(data)} gyro samples in the window '
                               f'(need {min_samples})')
    bias = data.mean(axis=0)
    std = data.std(axis=0, ddof=1)
    if np.any(std > max_std_rad_s):
        raise CalibrationError(f'platform moving: gyro std {np.round(std, 6).tolist()} rad/s '
                               f'exceeds {max_std_rad_s} rad/s')
    if np.any(np.abs(bias) > max_bias_rad_s):
        raise CalibrationError(f'mean rate {np.round(bias, 6).tolist()} rad/s exceeds the '
                               f'zero-rate level {max_bias_rad_s:.4g} rad/s: platform turning?')
    return bias, std


def fit_hard_soft_iron(samples_t, field_norm_t: Optional[float] = None
                       ) -> Tuple[np.ndarray, np.ndarray]:
    """Fit hard-iron offset h and soft-iron matrix S so that ``|S (b - h)| = field_norm_t``.

    Least-squares fit of the quadric ``b^T A b + q^T b + c = 0`` (an ellipsoid for samples
    covering many orientations); h = -A^-1 q / 2; S = sqrtm(A / k) * norm with
    k = h^T A h - c. S is symmetric (a rotation part of the distortion is not observable from
    the magnitude alone). ``field_norm_t`` defaults to the mean radius of the data.
    """
    b = np.asarray(samples_t, dtype=float).reshape(-1, 3)
    if len(b) < 9:
        raise CalibrationError(f'{len(b)} magnetometer samples, need at least 9')
    scale = np.abs(b).max() or 1.0
    x, y, z = (b / scale).T
    design = np.column_stack([x * x, y * y, z * z, 2 * x * y, 2 * x * z, 2 * y * z,
                              x, y, z, np.ones_like(x)])
    _, _, vt = np.linalg.svd(design, full_matrices=False)
    p = vt[-1]
    a = np.array([[p[0], p[3], p[4]], [p[3], p[1], p[5]], [p[4], p[5], p[2]]])
    q = p[6:9]
    c = p[9]
    if np.linalg.det(a) < 0:
        a, q, c = -a, -q, -c
    try:
        center = -0.5 * np.linalg.solve(a, q)
    except np.linalg.LinAlgError as exc:
        raise CalibrationError('degenerate magnetometer data (samples on a plane?)') from exc
    k = center @ a @ center - c
    m = a / k
    w, v = np.linalg.eigh(m)
    if np.any(w <= 0):
        raise CalibrationError('magnetometer data do not lie on an ellipsoid')
    sqrt_m = v @ np.diag(np.sqrt(w)) @ v.T  # maps the ellipsoid to the unit sphere
    hard = center * scale
    if field_norm_t is None:
        field_norm_t = float(np.mean(np.linalg.norm(b - hard, axis=1)))
    soft = sqrt_m / scale * field_norm_t
    return hard, soft
