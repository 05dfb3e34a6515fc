"""Tracking metrics, accumulated online so a run's memory does not grow with its length.

Per axis (roll, pitch, yaw = phi - phi_d, theta - theta_d, psi - psi_d, 3-2-1, degrees;
docs/model.md, section Error metrics):

* ``rms_deg``: RMS over the whole run; ``rms_after_transient_deg``: RMS for t >= transient_s;
* ``settle_1deg_s`` / ``settle_0p1deg_s``: the first time after which |error| stays below 1 deg /
  0.1 deg until the end of the run (None if it is above at the last sample);
* ``peak_voltage_V``, ``saturation_fraction`` (share of periods with the voltage at its limit),
  ``peak_wheel_speed_rad_s``;
* plus the error angle 2 atan2(|eps|, |eta|): ``max_error_angle_after_transient_deg`` and its
  settling time below 1 deg.
"""
import math

import numpy as np

AXES = ('roll', 'pitch', 'yaw')
THRESHOLDS_DEG = {'1deg': 1.0, '0p1deg': 0.1}


class MetricsAccumulator:
    """Streaming metrics; call :meth:`add` once per control period, then :meth:`result`."""

    def __init__(self, transient_s, e_max_V):
        self.transient_s = float(transient_s)
        self.e_max = float(e_max_V)
        self.n = 0
        self.n_after = 0
        self.sq = np.zeros(3)
        self.sq_after = np.zeros(3)
        self.last_above = {k: np.full(3, -math.inf) for k in THRESHOLDS_DEG}
        self.angle_last_above_1deg = -math.inf
        self.max_angle_after = 0.0
        self.peak_v = np.zeros(3)
        self.n_sat = np.zeros(3)
        self.peak_W = np.zeros(3)
        self.finite = True
        self.t_last = 0.0
        self.period = None

    def add(self, t, euler_err_rad, error_angle_rad, e_a, Omega):
        """Record one period: time (s), Euler errors (rad), error angle (rad), voltages (V) and
        wheel speeds (rad/s; NaN where not measured). Non-finite errors or voltages mark the run
        as not finite (diverged).
        """
        err_deg = np.abs(euler_err_rad) * (180.0 / math.pi)
        e0, e1, e2 = e_a.tolist()
        if not math.isfinite(float(err_deg[0] + err_deg[1] + err_deg[2]) + e0 + e1 + e2):
            self.finite = False
        if self.n:
            self.period = t - self.t_last
        self.n += 1
        self.t_last = t
        self.sq += err_deg * err_deg
        if t >= self.transient_s - 1e-9:
            self.n_after += 1
            self.sq_after += err_deg * err_deg
            self.max_angle_after = max(self.max_angle_after, math.degrees(error_angle_rad))
        worst = max(err_deg.tolist())
        for key, thr in THRESHOLDS_DEG.items():
            if worst >= thr:
                self.last_above[key][err_deg >= thr] = t
        if math.degrees(error_angle_rad) >= 1.0:
            self.angle_last_above_1deg = t
        e_abs = np.abs(e_a)
        np.maximum(self.peak_v, e_abs, out=self.peak_v)
        self.n_sat += e_abs >= self.e_max * (1.0 - 1e-9)
        np.fmax(self.peak_W, np.abs(Omega), out=self.peak_W)    # a NaN (lost sample) is skipped

    def _settle(self, last_above):
        if last_above == -math.inf:
            return 0.0
        if last_above >= self.t_last:
            return None
        return float(last_above + (self.period or 0.0))

    def result(self):
        """Metrics as a JSON-ready dict."""
        per_axis = {}
        for i, axis in enumerate(AXES):
            per_axis[axis] = {
                'rms_deg': float(math.sqrt(self.sq[i] / max(self.n, 1))),
                'rms_after_transient_deg': float(math.sqrt(self.sq_after[i] /
                                                           max(self.n_after, 1))),
                'settle_1deg_s': self._settle(self.last_above['1deg'][i]),
                'settle_0p1deg_s': self._settle(self.last_above['0p1deg'][i]),
                'peak_voltage_V': float(self.peak_v[i]),
                'saturation_fraction': float(self.n_sat[i] / max(self.n, 1)),
                'peak_wheel_speed_rad_s': float(self.peak_W[i]),
            }
        return {
            'axes': per_axis,
            'transient_s': self.transient_s,
            'max_error_angle_after_transient_deg': float(self.max_angle_after),
            'settle_error_angle_1deg_s': self._settle(self.angle_last_above_1deg),
            'finite': bool(self.finite),
            'periods': self.n,
        }
