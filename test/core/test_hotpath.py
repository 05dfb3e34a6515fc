"""The per-period hot paths on Python floats give the numbers of their numpy array form, bit for
bit (bench/bench_hotpath.py): the GY-80 model with its random stream, the tracking error, the
sliding-mode and adaptive laws with their estimators (the plant's serialized messages are
checked in test/graph/test_conversions.py).

The references below are the array forms the fast paths replaced, kept here verbatim."""
import math

import numpy as np
import pytest

from attitude_control import quaternion as Q
from attitude_control import trajectories as T
from attitude_control.error_kinematics import euler_errors_321, tracking_error
from attitude_control.laws import Measurement
from attitude_control.laws.actuator import ActuatorModel
from attitude_control.laws.adaptation import (AdaptationParams, inertia_to_params,
                                              params_to_inertia, regressor)
from attitude_control.laws.sliding_mode import SlidingGains, SlidingModeController, switching
from sim_plant.sensors import DEG, GAUSS_T, GY80Model, GY80Params

J = np.array([[0.4, -0.0016, 0.0174], [-0.0016, 3.3033, 0.0088], [0.0174, 0.0088, 3.3687]])
J_W = np.full(3, 0.00172)


# ------------------------------------------------------------------ GY-80
def _analog_sigma(output_rms_lsb):
    return np.sqrt(np.maximum(np.square(output_rms_lsb) - 1.0 / 12.0, 0.0))


class ReferenceGY80:
    """The array form of sim_plant.sensors.GY80Model.sample (one numpy draw per quantity)."""

    def __init__(self, p, seed):
        self.p = p
        self.rng = np.random.default_rng(seed)
        if not p.noise:
            bias_dps = np.zeros(3)
        elif p.gyro_bias_dps is not None:
            bias_dps = np.asarray(p.gyro_bias_dps, dtype=float)
        else:
            bias_dps = np.clip(self.rng.normal(0.0, p.gyro_bias_sigma_dps, 3),
                               -p.gyro_bias_max_dps, p.gyro_bias_max_dps)
        self.bias = bias_dps * DEG
        if p.noise and p.gyro_sensitivity_error_max > 0.0:
            self.scale = 1.0 + self.rng.uniform(-p.gyro_sensitivity_error_max,
                                                p.gyro_sensitivity_error_max, 3)
        else:
            self.scale = np.ones(3)
        self.t_last = self.omega_last = self.mag_t = self.mag_hold = None

    def sample(self, t_s, q, omega, wheel_voltage_V=None, omega_dot=None):
        p = self.p
        omega = np.asarray(omega, dtype=float)
        if omega_dot is None:
            if self.t_last is not None and t_s > self.t_last:
                omega_dot = (omega - self.omega_last) / (t_s - self.t_last)
            else:
                omega_dot = np.zeros(3)
        omega_dot = np.asarray(omega_dot, dtype=float)
        if self.t_last is not None and p.noise:
            dt = t_s - self.t_last
            if dt > 0.0 and p.gyro_bias_rw_dps_per_sqrt_s > 0.0:
                self.bias = self.bias + self.rng.normal(
                    0.0, p.gyro_bias_rw_dps_per_sqrt_s * DEG * math.sqrt(dt), 3)
        q = np.asarray(q, dtype=float)
        A = Q.attitude_matrix(q / float(np.linalg.norm(q)))
        # gyro
        rate = self.scale * omega / DEG + self.bias / DEG
        if p.noise:
            sigma = p.gyro_noise_density_dps_sqrtHz * math.sqrt(p.gyro_bandwidth_Hz)
            rate = rate + self.rng.normal(0.0, sigma * DEG / DEG, 3)
        fs = round(p.gyro_full_scale_dps / p.gyro_sensitivity_dps_per_lsb)
        g_lsb = np.rint(rate / p.gyro_sensitivity_dps_per_lsb)
        g_sat = bool(np.any(np.abs(g_lsb) > fs))
        g_lsb = np.clip(g_lsb, -fs, fs)
        gyro = g_lsb * p.gyro_sensitivity_dps_per_lsb * DEG
        # accelerometer
        f = p.gravity_m_s2 * A[:, 2]
        r = np.asarray(p.accel_lever_arm_m, dtype=float)
        if np.any(r):
            f = f + np.cross(omega_dot, r) + np.cross(omega, np.cross(omega, r))
        u = f / p.gravity_m_s2
        if p.noise:
            u = u + np.asarray(p.accel_offset_g, dtype=float)
        a_lsb = u / p.accel_lsb_g
        if p.noise:
            rms = np.asarray(p.accel_noise_lsb) * math.sqrt(p.accel_odr_Hz / 100.0)
            a_lsb = a_lsb + self.rng.normal(0.0, 1.0, 3) * _analog_sigma(rms)
        a_lsb = np.rint(a_lsb)
        lo, hi = p.accel_range_lsb
        a_sat = bool(np.any((a_lsb < lo) | (a_lsb > hi)))
        a_lsb = np.clip(a_lsb, lo, hi)
        accel = a_lsb * p.accel_lsb_g * p.gravity_m_s2
        # magnetometer
        period = 1.0 / p.mag_odr_Hz if p.mag_odr_Hz > 0.0 else 0.0
        new = self.mag_t is None or t_s - self.mag_t >= period - 1e-9
        if new:
            b = A @ np.asarray(p.b_lab_T, dtype=float)
            if p.noise:
                b = b + np.asarray(p.mag_hard_iron_T, dtype=float)
            if wheel_voltage_V is not None:
                b = b + np.asarray(p.mag_wheel_coupling_T_per_V, dtype=float) @ np.asarray(
                    wheel_voltage_V, dtype=float)
            gain = p.mag_gain_lsb_per_gauss
            m_lsb = b / GAUSS_T * gain
            if p.noise:
                m_lsb = m_lsb + self.rng.normal(0.0, _analog_sigma(p.mag_noise_gauss * gain), 3)
            m_lsb = np.rint(m_lsb)
            lo, hi = p.mag_range_lsb
            over = (m_lsb < lo) | (m_lsb > hi)
            m_lsb[over] = p.mag_overflow_lsb
            self.mag_hold = (m_lsb / gain * GAUSS_T, m_lsb.astype(int), bool(np.any(over)))
            self.mag_t = t_s
        self.t_last, self.omega_last = t_s, omega
        mag, m_lsb, m_over = self.mag_hold
        return dict(gyro_rad_s=gyro, accel_m_s2=accel, mag_T=mag, gyro_lsb=g_lsb.astype(int),
                    accel_lsb=a_lsb.astype(int), mag_lsb=m_lsb, mag_new=new,
                    gyro_saturated=g_sat, accel_saturated=a_sat, mag_overflow=m_over)


GY80_CASES = [dict(), dict(noise=False), dict(accel_lever_arm_m=(0.1, -0.05, 0.02)),
              dict(gyro_sensitivity_error_max=0.02, accel_offset_g=(0.01, 0.0, -0.02),
                   mag_hard_iron_T=(1e-6, 2e-6, 0.0)),
              dict(mag_odr_Hz=0.0, gyro_bias_dps=(1.0, 2.0, -3.0)),
              dict(mag_wheel_coupling_T_per_V=2e-5 * np.eye(3))]   # overflows


@pytest.mark.parametrize('case', range(len(GY80_CASES)))
def test_gy80_sample_equals_the_array_form_with_the_same_random_stream(case):
    params = GY80Params(**GY80_CASES[case])
    fast, ref = GY80Model(params, seed=case), ReferenceGY80(params, seed=case)
    rng = np.random.default_rng(50 + case)
    t = 0.0
    for k in range(600):
        t += float(rng.choice([0.0025, 0.01, 0.0]))
        q = rng.normal(size=4) * rng.uniform(0.5, 2.0)
        w = rng.normal(size=3) * float(rng.choice([0.1, 3.0, 10.0]))   # some saturate
        v = rng.normal(size=3) * 10.0 if k % 3 else None
        wd = rng.normal(size=3) if k % 5 == 0 else None
        got = fast.sample(t, list(q) if k % 2 else q, w, v, wd)
        want = ref.sample(t, q, w, v, wd)
        for name, value in want.items():
            x = getattr(got, name)
            if isinstance(value, np.ndarray):
                assert x.dtype == value.dtype and np.array_equal(x, value), (k, name)
            else:
                assert x == value, (k, name)
        np.testing.assert_array_equal(fast.true_gyro_bias_rad_s, ref.bias)
    assert fast.rng.random() == ref.rng.random()          # the same number of draws


# ------------------------------------------------------------------ error kinematics, laws
def reference_tracking_error(q, omega, q_d, omega_d, omega_dot_d, lam):
    dq = Q.qmul(q, Q.conj(q_d))
    eta, eps = float(dq[0]), dq[1:]
    sigma = 1.0 if eta >= 0.0 else -1.0
    A = Q.attitude_matrix(dq)
    wd_b = A @ omega_d
    d_omega = np.asarray(omega, dtype=float) - wd_b
    s = d_omega + lam * sigma * eps
    ff = A @ omega_dot_d - np.cross(d_omega, wd_b)
    eq = ff - 0.5 * lam * sigma * (eta * d_omega - np.cross(d_omega, eps))
    return dq, sigma, wd_b, d_omega, s, eq, ff


def random_inputs(rng, traj):
    ref = traj.reference(rng.uniform(0, 50))
    dq = Q.axis_angle(rng.normal(size=3), rng.uniform(0.0, 3.0))
    q = Q.qmul(dq, ref.q_d) * float(rng.choice([1.0, -1.0]))
    omega = Q.attitude_matrix(dq) @ ref.omega_d + rng.normal(scale=0.05, size=3)
    return ref, q, omega, rng.normal(scale=300.0, size=3)


def test_tracking_error_and_euler_errors_equal_the_array_form():
    rng = np.random.default_rng(3)
    for _ in range(300):
        ref, q, omega, _ = random_inputs(rng, T.section7_path())
        err = tracking_error(q, omega, ref.q_d, ref.omega_d, ref.omega_dot_d, 1.3)
        dq, sigma, wd_b, d_omega, s, eq, ff = reference_tracking_error(
            q, omega, ref.q_d, ref.omega_d, ref.omega_dot_d, 1.3)
        for got, want in ((err.dq, dq), (err.omega_d_body, wd_b), (err.d_omega, d_omega),
                          (err.s, s), (err.omega_dot_eq, eq), (err.omega_dot_ff, ff)):
            np.testing.assert_array_equal(got, want)
        assert err.sigma == sigma
        y, p, r = Q.to_euler_321(q)
        yd, pd, rd = Q.to_euler_321(ref.q_d)
        want = (np.array([r - rd, p - pd, y - yd]) + np.pi) % (2.0 * np.pi) - np.pi
        np.testing.assert_array_equal(euler_errors_321(q, ref.q_d), want)


class ReferenceLaw:
    """The array form of SlidingModeController.compute with its estimators."""

    def __init__(self, act, J_hat0, gains, period_s, adapt):
        self.act, self.g, self.dt, self.p = act, gains, period_s, adapt
        self.a_hat = inertia_to_params(J_hat0)
        self.J_hat = params_to_inertia(self.a_hat)
        self.tau_hat = np.zeros(3)
        self.floor = adapt.min_diag_fraction * (self.a_hat[[0, 3, 5]] - J_W)
        self.Y_prev = None

    def compute(self, q, omega, Omega, ref):
        g, p = self.g, self.p
        _, _, _, _, s, w_dot_eq, _ = reference_tracking_error(
            q, omega, ref.q_d, ref.omega_d, ref.omega_dot_d, g.lam)
        H = self.J_hat @ omega + J_W * Omega
        T_body = (-np.cross(H, omega) + (self.J_hat - np.diag(J_W)) @ w_dot_eq - g.K * s
                  - g.P * switching(s, g.phi, g.switching) - self.tau_hat)
        e_raw = self.act.voltage(T_body, Omega, omega)
        e_a, saturated = self.act.clip(e_raw)
        Y = regressor(omega, w_dot_eq)
        if p.decorrelated_regressor:
            Y, self.Y_prev = self.Y_prev, Y
        if Y is not None and not (p.freeze_on_saturation and saturated.any()) and \
                max(abs(s[0]), abs(s[1]), abs(s[2])) <= p.s_gate:
            a = self.a_hat + self.dt * p.Gamma * (Y.T @ s)
            for axis, i in enumerate((0, 3, 5)):
                a[i] = max(a[i] - J_W[axis], self.floor[axis]) + J_W[axis]
            self.a_hat, self.J_hat = a, params_to_inertia(a)
            self.tau_hat = self.tau_hat + self.dt * p.Gamma1 * s
        return e_a, T_body, s, saturated


LAW_CASES = [dict(), dict(switching='sgn', freeze_on_saturation=False), dict(damping='absolute'),
             dict(decorrelated_regressor=True), dict(freeze_on_saturation=False, e_max=2.0)]


@pytest.mark.parametrize('case', range(len(LAW_CASES)))
def test_adaptive_sliding_law_equals_the_array_form(case):
    c = LAW_CASES[case]
    act = ActuatorModel(J_w=J_W, T_m=np.full(3, 5.9935), K_G=np.full(3, 28.053),
                        e_max=c.get('e_max', 40.0), damping=c.get('damping', 'relative'))
    gains = SlidingGains(lam=1.0, K=np.array([4.0, 3.0, 5.0]), P=np.full(3, 0.5), phi=0.02,
                         switching=c.get('switching', 'sat'))
    adapt = AdaptationParams(Gamma=3e5 * np.array([1.0, 0.01, 0.01, 1.0, 0.01, 1.0]),
                             Gamma1=np.full(3, 20.0), s_gate=0.5,
                             freeze_on_saturation=c.get('freeze_on_saturation', True),
                             decorrelated_regressor=c.get('decorrelated_regressor', False))
    law = SlidingModeController('adaptive_sliding', act, 10.0 * J, gains, 0.01, adapt,
                                adapt_inertia=True, adapt_disturbance=True)
    ref_law = ReferenceLaw(act, 10.0 * J, gains, 0.01, adapt)
    rng = np.random.default_rng(10 + case)
    adapted = 0
    for _ in range(300):
        ref, q, omega, Omega = random_inputs(rng, T.section6_path())
        if rng.random() < 0.7:                            # near the surface: the gate opens
            q, omega = ref.q_d * 1.0, ref.omega_d + rng.normal(scale=1e-3, size=3)
        out = law.compute(0.0, Measurement(q, omega, Omega), ref)
        e_a, T_body, s, saturated = ref_law.compute(q, omega, Omega, ref)
        tele = out.telemetry
        np.testing.assert_array_equal(out.e_a, e_a)
        np.testing.assert_array_equal(tele.T_body, T_body)
        np.testing.assert_array_equal(tele.s, s)
        np.testing.assert_array_equal(tele.saturated, saturated)
        np.testing.assert_array_equal(law.estimators.J_hat, ref_law.J_hat)
        np.testing.assert_array_equal(law.estimators.tau_hat, ref_law.tau_hat)
        adapted += tele.adapting
    assert 50 < adapted < 300                             # both branches of the gate ran
