"""Multiplicative extended Kalman filter (MEKF) for attitude and gyro bias from the GY-80.

State (Lefferts, Markley and Shuster 1982; Markley 2003; Crassidis and Junkins 2012, s.7.2):

* the reference (estimated) attitude ``q_hat`` (paper quaternion, ``A(q)`` lab -> body) and gyro
  bias ``b_hat`` (rad/s, body axes), kept outside the filter covariance;
* the 6-component error state ``x = [dtheta, db]`` with covariance ``P`` (6x6), where the true
  attitude is ``q = dq(dtheta) (x) q_hat`` with ``dq = [1, dtheta/2]`` (normalised), so
  ``A(q) = (I - [dtheta x]) A(q_hat)`` to first order: ``dtheta`` is a small rotation in body
  axes (rad) and ``P[:3, :3]`` is the attitude-error covariance in body axes (rad^2).

Gyro model: ``omega_meas = omega + b + eta_v``, ``b_dot = eta_u`` with white-noise densities
``sigma_v`` (rad/s/sqrt(Hz), angle random walk) and ``sigma_u`` (rad/s^2/sqrt(Hz), bias random
walk).

Propagation over ``dt`` uses the bias-corrected rate ``w = (omega_k + omega_k-1)/2 - b_hat``,
held constant over the interval, and the exact quaternion solution of ``q_dot = 1/2 w (x) q``
for constant rate: ``q_hat <- [cos(|w| dt/2), sin(|w| dt/2) w/|w|] (x) q_hat``. The error
transition matrix is the closed form ``Phi = [[Phi11, Phi12], [0, I]]`` with
``Phi11 = I - sin(th)/|w| [w x] + (1 - cos th)/|w|^2 [w x]^2`` and
``Phi12 = -I dt + (1 - cos th)/|w|^2 [w x] - (th - sin th)/|w|^3 [w x]^2`` (``th = |w| dt``),
and the discrete process noise ``Q11 = (sigma_v^2 dt + sigma_u^2 dt^3/3) I``,
``Q12 = -sigma_u^2 dt^2/2 I``, ``Q22 = sigma_u^2 dt I``.

Vector measurements: the accelerometer's specific-force direction and the magnetometer's field
direction, as unit vectors ``u = A(q) r + v`` with ``r`` the reference direction in lab axes,
``v`` white with covariance ``sigma^2 I`` (the unit-vector model of Shuster; the radial part is
harmless). ``H = [[A(q_hat) r x], 0]``. Each vector is processed as one 3-D update with an
innovation gate on the normalised innovation squared ``NIS = y^T S^-1 y`` (chi-square; with unit
vectors NIS has about 2 degrees of freedom) and a norm check (|a| against g, |m| against the
reference field) that catches accelerations during rotation and a magnetometer swamped by the
wheel motors. The covariance update is the Joseph form, followed by symmetrisation. The reset
moves ``dtheta`` into ``q_hat`` and ``db`` into ``b_hat`` (the first-order reset of ``P`` is
neglected, as usual for small corrections).

Lab frame and references (the choice made here): the lab frame is the one TRIAD defines at
start-up: z up (the accelerometer's specific-force direction), x along the horizontal component
of the local magnetic field, y = z x x, i.e. the same frame as Madgwick's earth frame. The
references are ``r_g = [0, 0, 1]`` and ``r_m = B_lab/|B_lab|``. ``B_lab`` is a parameter
(``mag_reference_lab_T``, e.g. [2.2e-5, 0, -4.2e-5] T); with ``mag_reference_from_startup`` the
field's inclination (dip) and magnitude are measured during the first ``startup_samples``
accelerometer/magnetometer pairs: the angle between the two vectors does not depend on the
attitude, so this works while the table already moves. The azimuth of ``B_lab`` (normally 0) is
kept. The air-bearing table tilts about every axis, so no level or heading is assumed: the
initial attitude is the TRIAD solution of the first valid pair with gravity as the primary vector.

Bad input is rejected and counted (see ``counters``): non-finite or zero-norm vectors, absurd
gyro rates, stamps out of order (dropped), time gaps longer than ``max_gap_s`` (the attitude is
re-initialised by TRIAD at the next valid pair and the bias covariance inflated), failed gates,
and numerical failures (the update is undone). The state is finite after every call.

Hot path: the vector update and the propagation use plain floats for the 3-vectors, the 3x3
inverse (adjugate of the symmetric S) and the transition matrix, and numpy only for the 6x6 /
6x3 products; the process noise is cached per ``dt`` (fixed IMU rate).
"""
from dataclasses import dataclass
import math

import numpy as np

from testbed_common import quaternion as qa
from attitude_control.estimation.triad import triad

DEG = math.pi / 180.0
G0_M_S2 = 9.80665
# Rejection counters (see MEKF.counters): sensor_cause, plus the time and numerical ones.
REJECTION_KEYS = ('gyro_nonfinite', 'gyro_range',
                  'accel_nonfinite', 'accel_zero_norm', 'accel_norm', 'accel_gate',
                  'mag_nonfinite', 'mag_zero_norm', 'mag_norm', 'mag_gate',
                  'out_of_order', 'time_invalid', 'time_gap', 'numerical')


@dataclass
class MekfParams:
    """Tuning of :class:`MEKF`; defaults follow the GY-80 datasheets (docs/estimation.md)."""

    # Gyro (L3G4200D): noise density 0.03 dps/sqrt(Hz); bias random walk (drift) density.
    gyro_noise_density_rad_s_sqrtHz: float = 0.03 * DEG
    gyro_bias_rw_rad_s2_sqrtHz: float = 2e-3 * DEG
    gyro_max_rad_s: float = 10.0              # readings beyond this are not physical: rejected
    # Unit-vector noise (rad): ADXL345 1.1 LSB x 3.9 mg = 4.3 mg; HMC5883L 2 mG / 0.47 G.
    accel_noise_rad: float = 5e-3
    mag_noise_rad: float = 5e-3
    # Gates: chi-square on NIS (16.27 = 3 dof, p = 0.999) and relative norm tolerances.
    accel_gate_chi2: float = 16.27
    mag_gate_chi2: float = 16.27
    accel_norm_tol: float = 0.05              # |(|a| - g)| / g
    mag_norm_tol: float = 0.10                # |(|m| - |B|)| / |B|
    gravity_m_s2: float = G0_M_S2
    mag_reference_lab_T: tuple = (2.2e-5, 0.0, -4.2e-5)
    mag_reference_from_startup: bool = True
    startup_samples: int = 100
    pair_max_dt_s: float = 0.05               # accel/mag readings this close form a pair
    # Initial / reset uncertainty (1 sigma).
    init_attitude_sigma_rad: float = 2.0 * DEG
    init_bias_sigma_rad_s: float = 5.0 * DEG
    max_bias_rad_s: float = 20.0 * DEG        # bias estimate clamp (zero-rate level is 10 dps)
    max_gap_s: float = 0.5
    max_attitude_var_rad2: float = (30.0 * DEG) ** 2   # trace of P11 beyond which: re-TRIAD


@dataclass
class NisStats:
    """Innovation statistics of one vector sensor."""

    last: float = float('nan')
    mean: float = float('nan')      # exponential moving average of accepted NIS (alpha 0.01)
    accepted: int = 0


def _unit3(v):
    """(x, y, z, norm) of a 3-vector as floats; norm is nan/inf/0 for bad input."""
    try:
        x, y, z = (float(c) for c in v)
    except (TypeError, ValueError):
        return 0.0, 0.0, 0.0, float('nan')
    n = math.sqrt(x * x + y * y + z * z) if all(map(math.isfinite, (x, y, z))) else float('nan')
    if n > 0.0 and math.isfinite(n):
        return x / n, y / n, z / n, n
    return x, y, z, n


class MEKF:
    """Multiplicative EKF: attitude (paper quaternion) and gyro bias from gyro, accel and mag."""

    def __init__(self, params=None):
        """Create an uninitialised filter; it initialises itself by TRIAD (see :meth:`step`)."""
        self.p = params if params is not None else MekfParams()
        p = self.p
        self._q = qa.IDENTITY.copy()
        self._b = np.zeros(3)
        self._P = self._initial_P()
        self._t = None
        self._gyro_last = None
        self._initialised = False
        self._needs_triad = True
        self._I6 = np.eye(6)
        self._q_cache_dt = None
        self._Q = None
        self.counters = dict.fromkeys(REJECTION_KEYS, 0)
        self.counters.update(reinit=0, accel_accepted=0, mag_accepted=0)
        self.nis = {'accel': NisStats(), 'mag': NisStats()}
        self.consecutive_rejections = {'accel': 0, 'mag': 0}
        # References: lab-frame unit vectors and the expected norms.
        self._r_g = (0.0, 0.0, 1.0)
        mx, my, mz, mn = _unit3(p.mag_reference_lab_T)
        if not (mn > 0.0 and math.isfinite(mn)):
            raise ValueError('mag_reference_lab_T must be a finite non-zero vector')
        self._r_m = (mx, my, mz)
        self._b_norm_T = mn
        self._azimuth = math.atan2(my, mx)
        self._startup_dot = []
        self._startup_norm = []
        self.startup_done = not p.mag_reference_from_startup
        self._last_accel_unit = None
        self._last_accel_t = None
        self._sv2 = p.gyro_noise_density_rad_s_sqrtHz ** 2
        self._su2 = p.gyro_bias_rw_rad_s2_sqrtHz ** 2
        # Q = Q1 dt + Q2 dt^2 + Q3 dt^3 (Crassidis and Junkins, Eq. 7.44 without rotation)
        i3, z3 = np.eye(3), np.zeros((3, 3))
        self._Q_parts = (np.block([[self._sv2 * i3, z3], [z3, self._su2 * i3]]),
                         np.block([[z3, -0.5 * self._su2 * i3], [-0.5 * self._su2 * i3, z3]]),
                         np.block([[self._su2 / 3.0 * i3, z3], [z3, z3]]))

    # ------------------------------------------------------------------ read-only state
    @property
    def initialised(self):
        """True once TRIAD has given an attitude."""
        return self._initialised

    @property
    def q(self):
        """Estimated attitude, paper quaternion [w, x, y, z] (A(q) lab -> body)."""
        return self._q.copy()

    @property
    def bias_rad_s(self):
        """Estimated gyro bias, rad/s, body axes."""
        return self._b.copy()

    @property
    def P(self):
        """Error covariance (6x6): attitude error (rad, body axes) and bias (rad/s)."""
        return self._P.copy()

    @property
    def attitude_covariance_rad2(self):
        """3x3 covariance of the attitude error, rad^2, body axes."""
        return self._P[:3, :3].copy()

    @property
    def t_s(self):
        """Time of the state (s), or None before the first sample."""
        return self._t

    @property
    def mag_reference_lab(self):
        """Unit magnetic reference direction in lab axes currently used."""
        return np.array(self._r_m)

    @property
    def mag_reference_norm_T(self):
        """Expected magnitude of the measured field (T)."""
        return self._b_norm_T

    def corrected_rate_rad_s(self, gyro_rad_s):
        """Bias-corrected body rate (rad/s) for a gyro reading."""
        return np.asarray(gyro_rad_s, dtype=float) - self._b

    # ------------------------------------------------------------------ helpers
    def _initial_P(self):
        p = self.p
        return np.diag([p.init_attitude_sigma_rad ** 2] * 3 + [p.init_bias_sigma_rad_s ** 2] * 3)

    def _count(self, key):
        self.counters[key] += 1
        return False

    def _check_vector(self, sensor, v):
        x, y, z, n = _unit3(v)
        if not math.isfinite(n):
            return self._count(f'{sensor}_nonfinite')
        if n == 0.0:
            return self._count(f'{sensor}_zero_norm')
        return (x, y, z, n)

    def _process_noise(self, dt):
        """Discrete Q for ``dt``; cached, since the IMU rate is fixed (stamps jitter by ns)."""
        cached = self._q_cache_dt
        if cached is None or abs(dt - cached) > 1e-6 * cached:
            q = self._Q_parts
            self._Q = q[0] * dt + q[1] * (dt * dt) + q[2] * (dt * dt * dt)
            self._q_cache_dt = dt
        return self._Q

    # ------------------------------------------------------------------ initialisation
    def initialise(self, accel_m_s2, mag_T, t_s=None):
        """Set the attitude by TRIAD (gravity primary). Keeps the bias estimate. Returns bool."""
        a = self._check_vector('accel', accel_m_s2)
        m = self._check_vector('mag', mag_T)
        if not a or not m:
            return False
        q = triad(a[:3], m[:3], self._r_g, self._r_m)
        if q is None:
            return self._count('numerical')
        if self._initialised:
            self.counters['reinit'] += 1
        self._q = q
        P = self._P.copy() if self._initialised else self._initial_P()
        P[:3, :] = 0.0
        P[:, :3] = 0.0
        P[:3, :3] = np.eye(3) * self.p.init_attitude_sigma_rad ** 2
        self._P = P
        self._initialised = True
        self._needs_triad = False
        if t_s is not None and math.isfinite(float(t_s)) and (self._t is None or t_s >= self._t):
            self._t = float(t_s)
        return True

    def _accumulate_startup(self, mu, n_m):
        """Collect the accel-mag angle and the field norm while the start-up window lasts."""
        a = self._last_accel_unit
        if a is None or self.startup_done:
            return
        self._startup_dot.append(a[0] * mu[0] + a[1] * mu[1] + a[2] * mu[2])
        self._startup_norm.append(n_m)
        if len(self._startup_dot) >= self.p.startup_samples:
            c = max(-1.0, min(1.0, sum(self._startup_dot) / len(self._startup_dot)))
            # c = r_g . r_m = z component of r_m = -sin(dip); horizontal part cos(dip)
            cos_dip = math.sqrt(max(0.0, 1.0 - c * c))
            self._r_m = (cos_dip * math.cos(self._azimuth), cos_dip * math.sin(self._azimuth), c)
            self._b_norm_T = float(np.median(self._startup_norm))
            self.startup_done = True

    # ------------------------------------------------------------------ propagation
    def _check_time(self, t_s):
        try:
            t = float(t_s)
        except (TypeError, ValueError):
            return self._count('time_invalid')
        if not math.isfinite(t):
            return self._count('time_invalid')
        if self._t is not None and t < self._t:
            return self._count('out_of_order')
        return t

    def predict(self, t_s, gyro_rad_s=None):
        """Propagate to ``t_s`` (s) with the gyro reading (rad/s); None holds the last reading.

        Returns False (and counts) when the stamp is out of order or invalid; a bad gyro
        reading is counted and replaced by the last good one.
        """
        t = self._check_time(t_s)
        if t is False:
            return False
        g = None
        if gyro_rad_s is not None:
            gx, gy, gz, gn = _unit3(gyro_rad_s)
            if not math.isfinite(gn):
                self._count('gyro_nonfinite')
            elif gn > self.p.gyro_max_rad_s:
                self._count('gyro_range')
            else:
                g = (gx * gn, gy * gn, gz * gn) if gn > 0.0 else (0.0, 0.0, 0.0)
        if self._t is None:
            self._t = t
            if g is not None:
                self._gyro_last = g
            return True
        dt = t - self._t
        if dt > self.p.max_gap_s:
            self._count('time_gap')
            self._t = t
            if g is not None:
                self._gyro_last = g
            self._reset_attitude_covariance(extra_bias_var=self._su2 * dt)
            return True
        g_last = self._gyro_last if self._gyro_last is not None else g
        if g is None:
            g = g_last
        self._t = t
        if g is None or dt == 0.0:
            if g is not None:
                self._gyro_last = g
            return True
        self._gyro_last = g
        if not self._initialised:
            return True
        b = self._b
        wx = 0.5 * (g[0] + g_last[0]) - float(b[0])
        wy = 0.5 * (g[1] + g_last[1]) - float(b[1])
        wz = 0.5 * (g[2] + g_last[2]) - float(b[2])
        wn2 = wx * wx + wy * wy + wz * wz
        wn = math.sqrt(wn2)
        th = wn * dt
        if th > 1e-6:
            s_th, c_th = math.sin(th), math.cos(th)
            s1 = s_th / wn
            c1 = (1.0 - c_th) / wn2
            d1 = (th - s_th) / (wn2 * wn)
            h = 0.5 * th
            sh = math.sin(h) / wn
            dq = (math.cos(h), sh * wx, sh * wy, sh * wz)
        else:
            s1 = dt
            c1 = 0.5 * dt * dt
            d1 = dt * dt * dt / 6.0
            dq = (1.0, 0.5 * dt * wx, 0.5 * dt * wy, 0.5 * dt * wz)
        q = qa.qmul(dq, self._q)
        self._q = q / math.sqrt(float(q @ q))
        # [w x]^2 = w w^T - |w|^2 I
        xx, yy, zz = wx * wx - wn2, wy * wy - wn2, wz * wz - wn2
        xy, xz, yz = wx * wy, wx * wz, wy * wz
        f11 = (1.0 + c1 * xx, s1 * wz + c1 * xy, -s1 * wy + c1 * xz,
               -s1 * wz + c1 * xy, 1.0 + c1 * yy, s1 * wx + c1 * yz,
               s1 * wy + c1 * xz, -s1 * wx + c1 * yz, 1.0 + c1 * zz)
        f12 = (-dt - d1 * xx, -c1 * wz - d1 * xy, c1 * wy - d1 * xz,
               c1 * wz - d1 * xy, -dt - d1 * yy, -c1 * wx - d1 * yz,
               -c1 * wy - d1 * xz, c1 * wx - d1 * yz, -dt - d1 * zz)
        F = np.array((f11[0], f11[1], f11[2], f12[0], f12[1], f12[2],
                      f11[3], f11[4], f11[5], f12[3], f12[4], f12[5],
                      f11[6], f11[7], f11[8], f12[6], f12[7], f12[8],
                      0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
                      0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
                      0.0, 0.0, 0.0, 0.0, 0.0, 1.0)).reshape(6, 6)
        P = F.dot(self._P).dot(F.T) + self._process_noise(dt)
        P = 0.5 * (P + P.T)
        if not math.isfinite(float(P.sum())):
            self._count('numerical')
            self._reset_attitude_covariance()
        elif P[0, 0] + P[1, 1] + P[2, 2] > self.p.max_attitude_var_rad2:
            # no usable vector update for a long time: the attitude is lost, start again
            self._reset_attitude_covariance()
        else:
            self._P = P
        return True

    def _reset_attitude_covariance(self, extra_bias_var=0.0):
        """Forget the attitude (wait for TRIAD); keep the bias with a bounded covariance."""
        P = self._P.copy()
        P[:3, :] = 0.0
        P[:, :3] = 0.0
        P[:3, :3] = np.eye(3) * self.p.init_attitude_sigma_rad ** 2
        P22 = P[3:, 3:] + np.eye(3) * extra_bias_var
        if not np.max(np.diag(P22)) <= self.p.init_bias_sigma_rad_s ** 2:
            P22 = np.eye(3) * self.p.init_bias_sigma_rad_s ** 2
        P[3:, 3:] = P22
        self._P = P
        self._needs_triad = True

    # ------------------------------------------------------------------ vector updates
    def _accel_ok(self, accel_m_s2):
        """Validity and norm checks of an accelerometer reading (counted); unit vector or False."""
        v = self._check_vector('accel', accel_m_s2)
        if v:
            self._last_accel_unit = v[:3]
            self._last_accel_t = self._t
            g = self.p.gravity_m_s2
            if abs(v[3] - g) > self.p.accel_norm_tol * g:
                v = self._count('accel_norm')
        if not v:
            self.consecutive_rejections['accel'] += 1
        return v

    def _mag_ok(self, mag_T):
        """Validity and norm checks of a magnetometer reading (counted); unit vector or False.

        The start-up statistics are collected here; the norm is checked once the reference
        norm is known (after the start-up window when it is measured).
        """
        v = self._check_vector('mag', mag_T)
        if v:
            if not self.startup_done:
                if (self._last_accel_t is not None and self._t is not None
                        and abs(self._t - self._last_accel_t) <= self.p.pair_max_dt_s):
                    self._accumulate_startup(v[:3], v[3])
            elif abs(v[3] - self._b_norm_T) > self.p.mag_norm_tol * self._b_norm_T:
                v = self._count('mag_norm')
        if not v:
            self.consecutive_rejections['mag'] += 1
        return v

    def update_accel(self, accel_m_s2):
        """Accelerometer update (specific force, m/s^2, body axes). Returns True if applied."""
        v = self._accel_ok(accel_m_s2)
        if not v or self._needs_triad:
            return False
        return self._vector_update('accel', v, self._r_g, self.p.accel_noise_rad ** 2,
                                   self.p.accel_gate_chi2)

    def update_mag(self, mag_T):
        """Magnetometer update (field, T, body axes). Returns True if applied."""
        v = self._mag_ok(mag_T)
        if not v or self._needs_triad:
            return False
        return self._vector_update('mag', v, self._r_m, self.p.mag_noise_rad ** 2,
                                   self.p.mag_gate_chi2)

    def _vector_update(self, sensor, u, r, sigma2, gate):
        w, x, y, z = (float(c) for c in self._q)
        rx, ry, rz = r
        # h = A(q_hat) r (the paper's A, lab -> body), plain floats
        ww, xx, yy, zz = w * w, x * x, y * y, z * z
        hx = (ww + xx - yy - zz) * rx + 2.0 * (x * y + w * z) * ry + 2.0 * (x * z - w * y) * rz
        hy = 2.0 * (x * y - w * z) * rx + (ww - xx + yy - zz) * ry + 2.0 * (y * z + w * x) * rz
        hz = 2.0 * (x * z + w * y) * rx + 2.0 * (y * z - w * x) * ry + (ww - xx - yy + zz) * rz
        yv0, yv1, yv2 = u[0] - hx, u[1] - hy, u[2] - hz
        Hh = np.array(((0.0, -hz, hy), (hz, 0.0, -hx), (-hy, hx, 0.0)))
        P = self._P
        PHt = P[:, :3].dot(Hh.T)                   # P H^T (6x3)
        S = Hh.dot(PHt[:3])                        # H P H^T (3x3)
        (a, b_, c), (_, d, e), (_, _, f) = S.tolist()
        a += sigma2
        d += sigma2
        f += sigma2
        A_, B_, C_ = d * f - e * e, c * e - b_ * f, b_ * e - c * d
        det = a * A_ + b_ * B_ + c * C_
        if not (det > 0.0 and math.isfinite(det)):
            return self._count('numerical')
        D_, E_, F_ = a * f - c * c, b_ * c - a * e, a * d - b_ * b_
        inv = 1.0 / det
        s00, s01, s02 = A_ * inv, B_ * inv, C_ * inv
        s11, s12, s22 = D_ * inv, E_ * inv, F_ * inv
        z0 = s00 * yv0 + s01 * yv1 + s02 * yv2
        z1 = s01 * yv0 + s11 * yv1 + s12 * yv2
        z2 = s02 * yv0 + s12 * yv1 + s22 * yv2
        nis = yv0 * z0 + yv1 * z1 + yv2 * z2
        stats = self.nis[sensor]
        stats.last = nis
        if not nis <= gate:
            self.consecutive_rejections[sensor] += 1
            return self._count(f'{sensor}_gate')
        K = PHt.dot(np.array(((s00, s01, s02), (s01, s11, s12), (s02, s12, s22))))
        dx = PHt.dot(np.array((z0, z1, z2)))       # K y = P H^T S^-1 y
        IKH = self._I6.copy()
        IKH[:, :3] -= K.dot(Hh)
        Pn = IKH.dot(P).dot(IKH.T) + sigma2 * K.dot(K.T)
        Pn = 0.5 * (Pn + Pn.T)
        d0, d1, d2, d3, d4, d5 = dx.tolist()
        if not math.isfinite(float(Pn.sum()) + d0 + d1 + d2 + d3 + d4 + d5):
            return self._count('numerical')
        q = qa.qmul((1.0, 0.5 * d0, 0.5 * d1, 0.5 * d2), self._q)
        self._q = q / math.sqrt(float(q @ q))
        bmax = self.p.max_bias_rad_s
        b0, b1, b2 = self._b.tolist()
        self._b = np.array((min(bmax, max(-bmax, b0 + d3)), min(bmax, max(-bmax, b1 + d4)),
                            min(bmax, max(-bmax, b2 + d5))))
        self._P = Pn
        stats.accepted += 1
        stats.mean = nis if stats.accepted == 1 else stats.mean + 0.01 * (nis - stats.mean)
        self.counters[f'{sensor}_accepted'] += 1
        self.consecutive_rejections[sensor] = 0
        return True

    # ------------------------------------------------------------------ one IMU sample
    def step(self, t_s, gyro_rad_s, accel_m_s2, mag_T=None):
        """Process one sample: propagate to ``t_s`` then the accel (and mag) updates.

        Before the first attitude, and again after a time gap, the filter (re-)initialises by
        TRIAD from the first accel and mag readings that pass their checks. Returns True when
        the state at ``t_s`` is valid (initialised, stamp accepted).
        """
        if not self.predict(t_s, gyro_rad_s):
            return False
        if self._needs_triad:
            a_ok = self._accel_ok(accel_m_s2)
            m_ok = self._mag_ok(mag_T) if mag_T is not None else False
            return bool(a_ok and m_ok and self.initialise(accel_m_s2, mag_T))
        self.update_accel(accel_m_s2)
        if mag_T is not None:
            self.update_mag(mag_T)
        return True

    @property
    def valid(self):
        """True when the estimate can be used (initialised and not waiting for TRIAD)."""
        return self._initialised and not self._needs_triad

    @property
    def needs_initialisation(self):
        """True until TRIAD succeeded, and again after a time gap."""
        return self._needs_triad

    def rejected_total(self):
        """Sum of all rejection counters."""
        return sum(self.counters[k] for k in REJECTION_KEYS)
