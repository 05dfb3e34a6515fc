"""Test helpers: the paper's Fig. 6 manoeuvre as ground truth, sampled by the GY-80 model.

Ground truth is computed here from the analytic 3-2-1 Euler angles and their analytic body
rates (docs/model.md, section Conventions), independently of the estimator code:
yaw psi = sin(0.1257 t), pitch theta = cos(0.0785 t), roll phi = -sin(0.1047 t) rad,
p = phi' - psi' s(theta), q = theta' c(phi) + psi' s(phi) c(theta),
r = -theta' s(phi) + psi' c(phi) c(theta).
The true attitude is ``q_d(t) (x) q_tilt`` with a constant tilt ``q_tilt`` of the table about all
three axes; a constant right factor leaves the body rates unchanged (q_dot = 1/2 w (x) q).
"""
import math

import numpy as np

from testbed_common import quaternion as qa
from sim_plant.sensors import GY80Model, GY80Params

Q_TILT = qa.from_euler_321(0.2, -0.15, 0.25)


def fig6_truth(t):
    """(q_true, omega_body_rad_s) of the Fig. 6 manoeuvre with the table tilt, at time t (s)."""
    psi, dpsi = math.sin(0.1257 * t), 0.1257 * math.cos(0.1257 * t)
    th, dth = math.cos(0.0785 * t), -0.0785 * math.sin(0.0785 * t)
    ph, dph = -math.sin(0.1047 * t), -0.1047 * math.cos(0.1047 * t)
    w = np.array([dph - dpsi * math.sin(th),
                  dth * math.cos(ph) + dpsi * math.sin(ph) * math.cos(th),
                  -dth * math.sin(ph) + dpsi * math.cos(ph) * math.cos(th)])
    return qa.qmul(qa.from_euler_321(psi, th, ph), Q_TILT), w


def simulate(rate_Hz=200.0, duration_s=100.0, seed=1, params=None, voltage_fn=None):
    """Sample the GY-80 model along the Fig. 6 truth.

    Returns a dict of arrays: t, q_true (N,4), omega (N,3), gyro, accel, mag (NaN rows where
    the magnetometer produced no new reading), bias_true (N,3).
    """
    model = GY80Model(params if params is not None else GY80Params(), seed=seed)
    n = int(round(duration_s * rate_Hz)) + 1
    dims = (('q_true', 4), ('omega', 3), ('gyro', 3), ('accel', 3), ('mag', 3),
            ('bias_true', 3))
    out = {k: np.zeros((n, d)) for k, d in dims}
    out['t'] = np.arange(n) / rate_Hz
    for k, t in enumerate(out['t']):
        q, w = fig6_truth(t)
        v = voltage_fn(t) if voltage_fn is not None else None
        s = model.sample(t, q, w, wheel_voltage_V=v)
        out['q_true'][k], out['omega'][k] = q, w
        out['gyro'][k], out['accel'][k] = s.gyro_rad_s, s.accel_m_s2
        out['mag'][k] = s.mag_T if s.mag_new else np.nan
        out['bias_true'][k] = model.true_gyro_bias_rad_s
    return out


def run_filter(filt, data):
    """Feed the samples to ``filt.step``; returns (q_est (N,4) NaN where invalid, bias or None)."""
    n = len(data['t'])
    q_est = np.full((n, 4), np.nan)
    bias = np.full((n, 3), np.nan) if hasattr(filt, 'bias_rad_s') else None
    for k in range(n):
        m = data['mag'][k]
        filt.step(data['t'][k], data['gyro'][k], data['accel'][k],
                  None if np.isnan(m[0]) else m)
        if filt.valid:
            q_est[k] = filt.q
            if bias is not None:
                bias[k] = filt.bias_rad_s
    return q_est, bias


def attitude_errors_deg(q_est, q_true):
    """Rotation angle (deg) between estimate and truth, via scipy (independent of qa)."""
    from scipy.spatial.transform import Rotation
    ok = ~np.isnan(q_est[:, 0])
    err = np.full(len(q_est), np.nan)
    r_est = Rotation.from_quat(q_est[ok][:, [1, 2, 3, 0]])
    r_true = Rotation.from_quat(q_true[ok][:, [1, 2, 3, 0]])
    err[ok] = np.degrees((r_true.inv() * r_est).magnitude())
    return err
