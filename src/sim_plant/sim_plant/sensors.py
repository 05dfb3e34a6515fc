"""Sensor models of the testbed: the GY-80 IMU (L3G4200D, ADXL345, HMC5883L) and wheel encoders.

Pure python + numpy (no rclpy, no control law). Figures are the values of the L3G4200D,
ADXL345 and HMC5883L datasheets:

* L3G4200D gyroscope at +-250 dps: 8.75 mdps/LSB, rate noise density 0.03 dps/sqrt(Hz) (at a
  50 Hz bandwidth), zero-rate level +-10 dps typical (a large untrimmed bias), sensitivity
  change +-2 %.
* ADXL345 accelerometer, full resolution, +-2 g: 3.9 mg/LSB, 10-bit output (-512..511), noise
  0.75 LSB rms (x, y) and 1.1 LSB rms (z) at 100 Hz output data rate, 0 g offset up to
  +-150 mg (x, y) / +-250 mg (z) before calibration.
* HMC5883L magnetometer at gain 1090 LSB/G (+-1.3 G): output -2048..2047, an axis that
  overflows reads -4096, noise floor about 2 mG, 75 Hz maximum continuous output rate.

Frames and conventions follow ``testbed_common.quaternion`` (paper quaternion, scalar first,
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


def _rint(x):
    """np.rint of a float (round half to even, sign of zero kept; inf and nan unchanged)."""
    if x - x != 0.0:
        return x
    r = float(round(x))
    return r if r != 0.0 else math.copysign(0.0, x)


def _quantise(a, b, c, lo, hi):
    """(np.rint of a, b, c clipped to [lo, hi], True if one was outside)."""
    a, b, c = _rint(a), _rint(b), _rint(c)
    out = a < lo or a > hi or b < lo or b > hi or c < lo or c > hi
    return [min(max(a, lo), hi), min(max(b, lo), hi), min(max(c, lo), hi)], out


def _int_array(values):
    """``np.array(values).astype(int)`` of whole-number floats."""
    try:
        return np.array(values, dtype=int)
    except (ValueError, OverflowError):          # nan, inf: numpy's conversion, as before
        return np.array(values).astype(int)


def _cross(a, b):
    a0, a1, a2 = a
    b0, b1, b2 = b
    return (a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)


def _floats3(v):
    if isinstance(v, np.ndarray):
        v = v.tolist()
    a, b, c = v
    return float(a), float(b), float(c)


@dataclass
class GY80Params:
    """Parameters of :class:`GY80Model`; the defaults are the datasheet figures (above).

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

    The parameters are read once, in the constructor. A sample runs on Python floats (numpy's
    per-call overhead dominates on 3-vectors, and the plant samples every period) and draws all
    its random numbers in one call, in the order bias drift, gyro, accelerometer, magnetometer:
    the same stream as one ``normal(0, sigma, 3)`` draw per quantity.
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
        self._bias = (bias_dps * DEG).tolist()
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
        # constants of sample(), as floats
        self._noise = bool(p.noise)
        self._scale = self.gyro_scale.tolist()
        self._gyro_sigma_dps = self.gyro_noise_rms_rad_s / DEG
        self._rw = p.gyro_bias_rw_dps_per_sqrt_s
        self._rw_scale = p.gyro_bias_rw_dps_per_sqrt_s * DEG
        self._gyro_fs = round(p.gyro_full_scale_dps / p.gyro_sensitivity_dps_per_lsb)
        self._lever = tuple(float(v) for v in p.accel_lever_arm_m)
        self._lever_nonzero = any(v != 0.0 for v in self._lever)
        self._accel_offset = tuple(float(v) for v in p.accel_offset_g)
        self._accel_sigma = np.broadcast_to(_analog_sigma(self.accel_noise_rms_lsb),
                                            3).tolist()
        self._accel_range = tuple(p.accel_range_lsb)
        self._b_lab = self.b_lab_T.tolist()
        self._hard_iron = tuple(float(v) for v in p.mag_hard_iron_T)
        self._coupling = self.coupling.tolist()
        self._mag_sigma = float(_analog_sigma(p.mag_noise_gauss * p.mag_gain_lsb_per_gauss))
        self._mag_period = 1.0 / p.mag_odr_Hz if p.mag_odr_Hz > 0.0 else 0.0

    @property
    def true_gyro_bias_rad_s(self):
        """The gyro bias (constant part plus drift) at the time of the last sample, rad/s."""
        return np.array(self._bias)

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

    def _gyro(self, omega, z):
        """(rad/s, LSB, saturated) of the body rate; z: 3 standard normals or None."""
        sens = self.p.gyro_sensitivity_dps_per_lsb
        fs = self._gyro_fs
        b0, b1, b2 = self._bias
        s0, s1, s2 = self._scale
        r0 = s0 * omega[0] / DEG + b0 / DEG
        r1 = s1 * omega[1] / DEG + b1 / DEG
        r2 = s2 * omega[2] / DEG + b2 / DEG
        if z is not None:
            sigma = self._gyro_sigma_dps
            r0 = r0 + (0.0 + sigma * z[0])
            r1 = r1 + (0.0 + sigma * z[1])
            r2 = r2 + (0.0 + sigma * z[2])
        # |lsb| > fs  <=>  lsb outside [-fs, fs]
        lsb, sat = _quantise(r0 / sens, r1 / sens, r2 / sens, -fs, fs)
        return [lsb[0] * sens * DEG, lsb[1] * sens * DEG, lsb[2] * sens * DEG], lsb, sat

    def _accel(self, a3, omega, omega_dot, z):
        """(m/s^2, LSB, saturated) of the specific force; a3 = A(q) e_z."""
        p = self.p
        g = p.gravity_m_s2
        f0, f1, f2 = g * a3[0], g * a3[1], g * a3[2]
        if self._lever_nonzero:
            r = self._lever
            c1 = _cross(omega_dot, r)
            c2 = _cross(omega, _cross(omega, r))
            f0, f1, f2 = f0 + c1[0] + c2[0], f1 + c1[1] + c2[1], f2 + c1[2] + c2[2]
        u0, u1, u2 = f0 / g, f1 / g, f2 / g
        if self._noise:
            o0, o1, o2 = self._accel_offset
            u0, u1, u2 = u0 + o0, u1 + o1, u2 + o2
        lsb_g = p.accel_lsb_g
        l0, l1, l2 = u0 / lsb_g, u1 / lsb_g, u2 / lsb_g
        if z is not None:
            s0, s1, s2 = self._accel_sigma
            l0 = l0 + (0.0 + z[0]) * s0
            l1 = l1 + (0.0 + z[1]) * s1
            l2 = l2 + (0.0 + z[2]) * s2
        lo, hi = self._accel_range
        lsb, sat = _quantise(l0, l1, l2, lo, hi)
        return [lsb[0] * lsb_g * g, lsb[1] * lsb_g * g, lsb[2] * lsb_g * g], lsb, sat

    def _mag(self, A, wheel_voltage_V, z):
        """(T, LSB, overflow) of the field; A = A(q) (rows)."""
        p = self.p
        b = self._b_lab
        b_T = [row[0] * b[0] + row[1] * b[1] + row[2] * b[2] for row in A]
        if self._noise:
            h = self._hard_iron
            b_T = [b_T[i] + h[i] for i in range(3)]
        if wheel_voltage_V is not None:
            v0, v1, v2 = _floats3(wheel_voltage_V)
            b_T = [b_T[i] + (row[0] * v0 + row[1] * v1 + row[2] * v2)
                   for i, row in enumerate(self._coupling)]
        gain = p.mag_gain_lsb_per_gauss
        lsb = [v / GAUSS_T * gain for v in b_T]
        if z is not None:
            sigma = self._mag_sigma
            lsb = [lsb[i] + (0.0 + sigma * z[i]) for i in range(3)]
        lsb = [_rint(v) for v in lsb]
        lo, hi = p.mag_range_lsb
        over = [v < lo or v > hi for v in lsb]
        overflow = float(p.mag_overflow_lsb)
        lsb = [overflow if o else v for v, o in zip(lsb, over)]
        # A driver converts the raw value; the overflow code -4096 comes out as a number too.
        return [v / gain * GAUSS_T for v in lsb], lsb, any(over)

    def sample(self, t_s, q, omega_rad_s, wheel_voltage_V=None, omega_dot_rad_s2=None):
        """Reading at time ``t_s`` (s) for attitude ``q`` and body rate ``omega_rad_s`` (rad/s).

        ``wheel_voltage_V`` (3 values, V) adds the motor disturbance field to the magnetometer;
        ``omega_dot_rad_s2`` (body axes) is used for the lever-arm term of the accelerometer
        (finite difference of successive rates when omitted).
        """
        t_s = float(t_s)
        omega = _floats3(omega_rad_s)
        t_last = self._t_last
        omega_dot = None
        if self._lever_nonzero:
            if omega_dot_rad_s2 is not None:
                omega_dot = _floats3(omega_dot_rad_s2)
            elif t_last is not None and t_s > t_last:
                dt = t_s - t_last
                wl = self._omega_last
                omega_dot = tuple((omega[i] - wl[i]) / dt for i in range(3))
            else:
                omega_dot = (0.0, 0.0, 0.0)
        qv = q.tolist() if isinstance(q, np.ndarray) else q
        try:
            w, x, y, z = (float(v) for v in qv)
        except (TypeError, ValueError):
            w = x = y = z = math.nan
        n = math.sqrt(w * w + x * x + y * y + z * z)
        if not (n > 0.0 and math.isfinite(n)):
            raise ValueError(f'invalid quaternion {np.asarray(q, dtype=float)!r}')
        mag_due = self._mag_t is None or t_s - self._mag_t >= self._mag_period - 1e-9
        # random numbers of this sample, in the order of the single-quantity draws
        drift = (self._noise and t_last is not None and t_s - t_last > 0.0
                 and self._rw > 0.0)
        count = (3 if drift else 0) + ((9 if mag_due else 6) if self._noise else 0)
        zs = self.rng.standard_normal(count).tolist() if count else None
        k = 0
        if drift:
            sd = self._rw_scale * math.sqrt(t_s - t_last)
            b = self._bias
            self._bias = [b[i] + (0.0 + sd * zs[i]) for i in range(3)]
            k = 3
        z_gyro = zs[k:k + 3] if self._noise else None
        z_accel = zs[k + 3:k + 6] if self._noise else None
        z_mag = zs[k + 6:k + 9] if self._noise and mag_due else None
        w, x, y, z = w / n, x / n, y / n, z / n
        d = w * w - x * x - y * y - z * z
        # third column of A(q) (attitude_matrix), the specific force direction
        a3 = (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), d + 2.0 * z * z)
        gyro, gyro_lsb, gyro_sat = self._gyro(omega, z_gyro)
        accel, accel_lsb, accel_sat = self._accel(a3, omega, omega_dot, z_accel)
        if mag_due:
            A = ((d + 2.0 * x * x, 2.0 * (x * y + w * z), a3[0]),
                 (2.0 * (x * y - w * z), d + 2.0 * y * y, a3[1]),
                 (2.0 * (x * z + w * y), 2.0 * (y * z - w * x), a3[2]))
            self._mag_hold = self._mag(A, wheel_voltage_V, z_mag)
            self._mag_t = t_s
        mag, mag_lsb, mag_over = self._mag_hold
        self._t_last = t_s
        self._omega_last = omega
        return ImuSample(t_s=t_s, gyro_rad_s=np.array(gyro), accel_m_s2=np.array(accel),
                         mag_T=np.array(mag), gyro_lsb=_int_array(gyro_lsb),
                         accel_lsb=_int_array(accel_lsb), mag_lsb=_int_array(mag_lsb),
                         mag_new=mag_due, gyro_saturated=gyro_sat, accel_saturated=accel_sat,
                         mag_overflow=mag_over)


class EncoderModel:
    """Quadrature wheel encoder read by the microcontroller.

    ``counts_per_rev`` is the number of counts per wheel revolution after decoding (4 x lines
    for x4 decoding). ``measure`` returns the angle quantised to whole counts and the speed from
    the count difference over the interval since the previous call, like the host computes it.
    With ``spike_probability`` > 0 a reading is occasionally corrupted by about
    +-``spike_scale`` counts (torn multi-byte reads of a counter an interrupt updates), which
    shows as a pair of large opposite speed spikes, as seen on the paper's encoders.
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
