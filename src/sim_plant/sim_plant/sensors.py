"""Sensor models of the testbed: the GY-80 IMU (L3G4200D, ADXL345, HMC5883L) and wheel encoders.

Pure python + numpy (no rclpy, no control law). Figures are the datasheet values collected in
``/work/shared/hardware/NOTES.md`` section 2:

* L3G4200D gyroscope at +-250 dps: 8.75 mdps/LSB, rate noise density 0.03 dps/sqrt(Hz) (at a
  50 Hz bandwidth), zero-rate level +-10 dps typical (a large untrimmed bias), sensitivity
  change +-2 %.
* ADXL345 accelerometer, full resolution, +-2 g: 3.9 mg/LSB, 10-bit output (-512..511), noise
  0.75 LSB rms (x, y) and 1.1 LSB rms (z) at 100 Hz output data rate, 0 g offset up to
  +-150 mg (x, y) / +-250 mg (z) before calibration.
* HMC5883L magnetometer at gain 1090 LSB/G (+-1.3 G): output -2048..2047, an axis that
  overflows reads -4096, noise floor about 2 mG, 75 Hz maximum continuous output rate.

Frames and conventions follow ``attitude_control.quaternion`` (paper quaternion, scalar first,
``A(q)`` maps lab components to body components). The IMU axes are the body axes. The lab frame
has z up, so gravity is ``-g z_lab`` and an accelerometer at rest measures the specific force
``+g A(q) z_lab``. All outputs are in SI units (rad/s, m/s^2, T) after quantisation to the LSB
and saturation, i.e. exactly what a driver converting the raw registers would publish.

Every random quantity comes from one ``numpy.random.Generator`` seeded in the constructor, so a
model is deterministic for a given seed and call sequence. ``noise=False`` in the parameters
switches off every random and systematic error (bias, drift, noise, offsets, scale errors);
quantisation and saturation remain, they are what the registers can represent.
"""
from dataclasses import dataclass, field
import math

import numpy as np

from attitude_control.quaternion import attitude_matrix

G0_M_S2 = 9.80665
DEG = math.pi / 180.0
GAUSS_T = 1e-4

# Default local field of the lab (T), lab axes: x along the horizontal component, z up.
DEFAULT_B_LAB_T = (2.2e-5, 0.0, -4.2e-5)


def _analog_sigma(output_rms_lsb):
    """Analog noise (LSB) to add before rounding so that the output rms is the datasheet figure.

    Datasheet noise is measured on the digital output, which includes the 1/12 LSB^2 of rounding.
    """
    return np.sqrt(np.maximum(np.square(output_rms_lsb) - 1.0 / 12.0, 0.0))


@dataclass
class GY80Params:
    """Parameters of :class:`GY80Model`; the defaults are the datasheet figures (NOTES.md s.2).

    Unit suffixes: ``_dps`` degrees per second, ``_lsb`` register counts, ``_g`` standard
    gravities, ``_T`` tesla, ``_Hz``, ``_s``.
    """

    noise: bool = True
    # --- L3G4200D gyroscope (+-250 dps range)
    gyro_sensitivity_dps_per_lsb: float = 8.75e-3
    gyro_full_scale_dps: float = 250.0
    gyro_noise_density_dps_sqrtHz: float = 0.03
    gyro_bandwidth_Hz: float = 50.0            # the datasheet noise figure is given at BW 50 Hz
    gyro_bias_sigma_dps: float = 3.0           # per-run constant bias ~ N(0, sigma^2), clipped
    gyro_bias_max_dps: float = 10.0            # zero-rate level, typical
    gyro_bias_rw_dps_per_sqrt_s: float = 1e-3  # slow drift: random walk of the bias
    gyro_bias_dps: tuple = None                # fixed per-run bias instead of a random draw
    gyro_sensitivity_error_max: float = 0.0    # e.g. 0.02: per-axis scale error in +-2 %
    # --- ADXL345 accelerometer (full resolution, +-2 g)
    accel_lsb_g: float = 3.9e-3
    accel_range_lsb: tuple = (-512, 511)
    accel_noise_lsb: tuple = (0.75, 0.75, 1.1)  # rms at the 100 Hz output data rate
    accel_odr_Hz: float = 100.0                # noise scales with sqrt(ODR / 100 Hz)
    accel_offset_g: tuple = (0.0, 0.0, 0.0)    # residual 0 g offset after calibration
    accel_lever_arm_m: tuple = (0.0, 0.0, 0.0)  # IMU position from the rotation centre, body
    gravity_m_s2: float = G0_M_S2
    # --- HMC5883L magnetometer (gain 1090 LSB/G)
    mag_gain_lsb_per_gauss: float = 1090.0
    mag_range_lsb: tuple = (-2048, 2047)
    mag_overflow_lsb: int = -4096
    mag_noise_gauss: float = 2e-3
    mag_odr_Hz: float = 75.0                   # a new reading at most every 1/ODR, else held
    b_lab_T: tuple = DEFAULT_B_LAB_T
    mag_hard_iron_T: tuple = (0.0, 0.0, 0.0)   # body-fixed offset field
    # Body field of the wheel motors per volt of each wheel (3x3, column j = wheel j), T/V.
    # Illustrative value (not a datasheet figure): 12 V on a wheel adds about half the
    # Earth field, enough to swamp the magnetometer.
    mag_wheel_coupling_T_per_V: tuple = field(default_factory=lambda: (
        (2.0e-6, 0.4e-6, 0.3e-6),
        (0.3e-6, 2.0e-6, 0.4e-6),
        (0.4e-6, 0.3e-6, 2.0e-6)))


@dataclass
class ImuSample:
    """One GY-80 reading in the body (IMU) frame, SI units, quantised and saturated."""

    t_s: float
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    mag_T: np.ndarray
    gyro_lsb: np.ndarray
    accel_lsb: np.ndarray
    mag_lsb: np.ndarray
    mag_new: bool          # False when the magnetometer output is a held (previous) reading
    gyro_saturated: bool
    accel_saturated: bool
    mag_overflow: bool


class GY80Model:
    """GY-80 IMU: gyro, accelerometer and magnetometer with datasheet errors.

    ``sample(t_s, q, omega_rad_s, wheel_voltage_V)`` returns the reading for the true attitude
    ``q`` (paper quaternion) and body rate ``omega_rad_s`` (body axes). Call it with
    non-decreasing times; the bias random walk advances with the elapsed time.
    """

    def __init__(self, params=None, seed=0):
        """Draw the per-run errors (gyro bias, scale errors) from ``seed``."""
        self.p = params if params is not None else GY80Params()
        self.rng = np.random.default_rng(seed)
        p = self.p
        if not p.noise:
            bias_dps = np.zeros(3)
        elif p.gyro_bias_dps is not None:
            bias_dps = np.asarray(p.gyro_bias_dps, dtype=float)
        else:
            bias_dps = np.clip(self.rng.normal(0.0, p.gyro_bias_sigma_dps, 3),
                               -p.gyro_bias_max_dps, p.gyro_bias_max_dps)
        self._bias_rad_s = bias_dps * DEG
        if p.noise and p.gyro_sensitivity_error_max > 0.0:
            self.gyro_scale = 1.0 + self.rng.uniform(-p.gyro_sensitivity_error_max,
                                                     p.gyro_sensitivity_error_max, 3)
        else:
            self.gyro_scale = np.ones(3)
        self._t_last = None
        self._omega_last = None
        self._mag_t = None
        self._mag_hold = None
        self.b_lab_T = np.asarray(p.b_lab_T, dtype=float)
        self.coupling = np.asarray(p.mag_wheel_coupling_T_per_V, dtype=float)

    @property
    def true_gyro_bias_rad_s(self):
        """The gyro bias (constant part plus drift) at the time of the last sample, rad/s."""
        return self._bias_rad_s.copy()

    @property
    def gyro_noise_rms_rad_s(self):
        """Per-sample white-noise standard deviation of the gyro, rad/s."""
        p = self.p
        return p.gyro_noise_density_dps_sqrtHz * math.sqrt(p.gyro_bandwidth_Hz) * DEG

    @property
    def accel_noise_rms_lsb(self):
        """Accelerometer output noise (x, y, z) in LSB rms at the configured ODR."""
        p = self.p
        return np.asarray(p.accel_noise_lsb) * math.sqrt(p.accel_odr_Hz / 100.0)

    def _advance_bias(self, t_s):
        if self._t_last is not None and self.p.noise:
            dt = t_s - self._t_last
            if dt > 0.0 and self.p.gyro_bias_rw_dps_per_sqrt_s > 0.0:
                self._bias_rad_s = self._bias_rad_s + self.rng.normal(
                    0.0, self.p.gyro_bias_rw_dps_per_sqrt_s * DEG * math.sqrt(dt), 3)

    def _gyro(self, omega):
        p = self.p
        rate_dps = self.gyro_scale * omega / DEG + self._bias_rad_s / DEG
        if p.noise:
            rate_dps = rate_dps + self.rng.normal(0.0, self.gyro_noise_rms_rad_s / DEG, 3)
        fs = round(p.gyro_full_scale_dps / p.gyro_sensitivity_dps_per_lsb)
        lsb = np.rint(rate_dps / p.gyro_sensitivity_dps_per_lsb)
        sat = bool(np.any(np.abs(lsb) > fs))
        lsb = np.clip(lsb, -fs, fs)
        return lsb * p.gyro_sensitivity_dps_per_lsb * DEG, lsb.astype(int), sat

    def _accel(self, A, omega, omega_dot):
        p = self.p
        f_body = p.gravity_m_s2 * A[:, 2]
        r = np.asarray(p.accel_lever_arm_m, dtype=float)
        if np.any(r):
            f_body = f_body + np.cross(omega_dot, r) + np.cross(omega, np.cross(omega, r))
        g_units = f_body / p.gravity_m_s2
        if p.noise:
            g_units = g_units + np.asarray(p.accel_offset_g, dtype=float)
        lsb = g_units / p.accel_lsb_g
        if p.noise:
            lsb = lsb + self.rng.normal(0.0, 1.0, 3) * _analog_sigma(self.accel_noise_rms_lsb)
        lsb = np.rint(lsb)
        lo, hi = p.accel_range_lsb
        sat = bool(np.any((lsb < lo) | (lsb > hi)))
        lsb = np.clip(lsb, lo, hi)
        return lsb * p.accel_lsb_g * p.gravity_m_s2, lsb.astype(int), sat

    def _mag(self, A, wheel_voltage_V):
        p = self.p
        b_T = A @ self.b_lab_T
        if p.noise:
            b_T = b_T + np.asarray(p.mag_hard_iron_T, dtype=float)
        if wheel_voltage_V is not None:
            b_T = b_T + self.coupling @ np.asarray(wheel_voltage_V, dtype=float)
        gain = p.mag_gain_lsb_per_gauss
        lsb = b_T / GAUSS_T * gain
        if p.noise:
            lsb = lsb + self.rng.normal(0.0, _analog_sigma(p.mag_noise_gauss * gain), 3)
        lsb = np.rint(lsb)
        lo, hi = p.mag_range_lsb
        over = (lsb < lo) | (lsb > hi)
        lsb[over] = p.mag_overflow_lsb
        # A driver converts the raw value; the overflow code -4096 comes out as a number too.
        return lsb / gain * GAUSS_T, lsb.astype(int), bool(np.any(over))

    def sample(self, t_s, q, omega_rad_s, wheel_voltage_V=None, omega_dot_rad_s2=None):
        """Reading at time ``t_s`` (s) for attitude ``q`` and body rate ``omega_rad_s`` (rad/s).

        ``wheel_voltage_V`` (3 values, V) adds the motor disturbance field to the magnetometer;
        ``omega_dot_rad_s2`` (body axes) is used for the lever-arm term of the accelerometer
        (finite difference of successive rates when omitted).
        """
        t_s = float(t_s)
        omega = np.asarray(omega_rad_s, dtype=float)
        if omega_dot_rad_s2 is None:
            if self._t_last is not None and t_s > self._t_last:
                omega_dot = (omega - self._omega_last) / (t_s - self._t_last)
            else:
                omega_dot = np.zeros(3)
        else:
            omega_dot = np.asarray(omega_dot_rad_s2, dtype=float)
        self._advance_bias(t_s)
        q = np.asarray(q, dtype=float)
        n = float(np.linalg.norm(q))
        if not (n > 0.0 and math.isfinite(n)):
            raise ValueError(f'invalid quaternion {q!r}')
        A = attitude_matrix(q / n)
        gyro, gyro_lsb, gyro_sat = self._gyro(omega)
        accel, accel_lsb, accel_sat = self._accel(A, omega, omega_dot)
        period = 1.0 / self.p.mag_odr_Hz if self.p.mag_odr_Hz > 0.0 else 0.0
        if self._mag_t is None or t_s - self._mag_t >= period - 1e-9:
            self._mag_hold = self._mag(A, wheel_voltage_V)
            self._mag_t = t_s
            mag_new = True
        else:
            mag_new = False
        mag, mag_lsb, mag_over = self._mag_hold
        self._t_last = t_s
        self._omega_last = omega
        return ImuSample(t_s=t_s, gyro_rad_s=gyro, accel_m_s2=accel, mag_T=mag.copy(),
                         gyro_lsb=gyro_lsb, accel_lsb=accel_lsb, mag_lsb=mag_lsb.copy(),
                         mag_new=mag_new, gyro_saturated=gyro_sat, accel_saturated=accel_sat,
                         mag_overflow=mag_over)


class EncoderModel:
    """Quadrature wheel encoder read by the microcontroller.

    ``counts_per_rev`` is the number of counts per wheel revolution after decoding (4 x lines
    for x4 decoding). ``measure`` returns the angle quantised to whole counts and the speed from
    the count difference over the interval since the previous call, like the host computes it.
    With ``spike_probability`` > 0 a reading is occasionally corrupted by about
    +-``spike_scale`` counts (torn multi-byte reads, NOTES.md s.4.1), which shows as a pair of
    large opposite speed spikes, as seen on the paper's encoders.
    """

    def __init__(self, counts_per_rev, seed=0, spike_probability=0.0, spike_scale=100):
        """Set the resolution (counts/rev), the seed and the spike statistics."""
        if counts_per_rev <= 0:
            raise ValueError('counts_per_rev must be positive')
        self.counts_per_rev = int(counts_per_rev)
        self.rad_per_count = 2.0 * math.pi / self.counts_per_rev
        self.spike_probability = float(spike_probability)
        self.spike_scale = float(spike_scale)
        self.rng = np.random.default_rng(seed)
        self._t_last = None
        self._count_last = None
        self.spike_count = 0

    def measure(self, t_s, wheel_angle_rad, wheel_speed_rad_s):
        """Return (quantised angle in rad, speed in rad/s from count differences).

        The first call has no previous count; it returns ``wheel_speed_rad_s`` as the speed.
        A repeated or earlier time returns speed 0 for that call.
        """
        count = math.floor(float(wheel_angle_rad) / self.rad_per_count)
        if self.spike_probability > 0.0 and self.rng.random() < self.spike_probability:
            sign = 1.0 if self.rng.random() < 0.5 else -1.0
            count += int(round(sign * self.spike_scale * self.rng.uniform(0.5, 1.5)))
            self.spike_count += 1
        if self._t_last is None:
            speed = float(wheel_speed_rad_s)
        elif t_s > self._t_last:
            speed = (count - self._count_last) * self.rad_per_count / (t_s - self._t_last)
        else:
            speed = 0.0
        self._t_last = float(t_s)
        self._count_last = count
        return count * self.rad_per_count, speed
