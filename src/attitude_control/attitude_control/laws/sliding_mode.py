"""Quaternion sliding-mode control with reaction-wheel motor dynamics.

The corrected Eqs. 34-35 (DERIVATION.md section 5) and, with estimators, Eqs. 36-40 (section 6).
The body torque the law asks for is::

    T_body = -(J_hat omega + J_w Omega) x omega + J_hat_b omega_dot_eq
             - K s - P sat(s/phi) - tau_hat

with J_hat_b = J_hat - J_w, the sliding variable s = d_omega + lambda sigma eps and the
equivalent acceleration omega_dot_eq of :mod:`attitude_control.error_kinematics`; the voltage
follows from the motor model (:mod:`.actuator`, erratum E9) and is clipped to +-e_max.

Three configurations, one class:

* SMC (known or guessed inertia, no estimator): Figs. 1, 2, 4;
* SMC with disturbance estimation (tau_hat_dot = Gamma1 s): Fig. 3;
* adaptive-sliding (J_hat and tau_hat adapted): Figs. 5, 6.
"""
from dataclasses import dataclass
import math

import numpy as np

from .adaptation import Estimators, regressor
from . import kernel
from .base import ControlOutput, Telemetry
from .. import quaternion as Q
from ..error_kinematics import omega_dot_eq_paper, tracking_error_floats

SWITCHING_FUNCTIONS = ('sat', 'sgn')
EQUIVALENT_ACCELERATIONS = ('exact', 'paper')

#: Run :meth:`SlidingModeController.compute` on the compiled kernel (False: the Python path).
USE_KERNEL = True
_F64 = np.dtype(np.float64)
_DUMMY6 = np.zeros(6)
_DUMMY36 = np.zeros((3, 6))


def _f64(v):
    """v as a float64 array (no copy when it is one already)."""
    if type(v) is np.ndarray and v.dtype is _F64:
        return v
    return np.asarray(v, dtype=float)


@dataclass(frozen=True)
class SlidingGains:
    """Sliding-surface and reaching-law gains.

    Attributes:
        lam: lambda = -w_qA, surface slope, 1/s (q_A = [-lambda, 0, 0, 0]).
        K: diagonal of K, N m s/rad.
        P: diagonal of P, N m.
        phi: boundary-layer width of sat(s/phi), rad/s.
        switching: 'sat' (boundary layer) or 'sgn' (the unsmoothed law).
        equivalent_acceleration: 'exact' closed form or 'paper' (Eq. 24 with erratum E5).
    """

    lam: float
    K: np.ndarray
    P: np.ndarray
    phi: float
    switching: str = 'sat'
    equivalent_acceleration: str = 'exact'


def switching(s, phi, kind):
    """sat(s/phi) componentwise, or sgn(s)."""
    if kind == 'sgn':
        return np.where(s >= 0.0, 1.0, -1.0)
    return np.minimum(np.maximum(s / phi, -1.0), 1.0)


class SlidingModeController:
    """SMC / SMC + tau_hat / adaptive-sliding behind the :class:`~.base.AttitudeController` API.

    Args:
        name: the controller name (telemetry and logs).
        actuator: :class:`~.actuator.ActuatorModel` (the controller's model of the wheels).
        J_hat0: initial total-inertia estimate, 3x3 kg m^2 (the truth for "known inertia").
        gains: :class:`SlidingGains`.
        period_s: control period, s (the estimators' Euler step).
        adaptation: :class:`~.adaptation.AdaptationParams` or None (no estimator at all).
        adapt_inertia, adapt_disturbance: which estimators run.
    """

    def __init__(self, name, actuator, J_hat0, gains, period_s, adaptation=None,
                 adapt_inertia=False, adapt_disturbance=False):
        self.name = name
        self.actuator = actuator
        self.gains = gains
        self.period_s = float(period_s)
        self._J_w = np.asarray(actuator.J_w, dtype=float)
        self._J_w_diag = np.diag(self._J_w)
        self._K = np.asarray(gains.K, dtype=float)
        self._P = np.asarray(gains.P, dtype=float)
        self.J_hat0 = np.asarray(J_hat0, dtype=float)
        # J_w, K, P as Python floats for compute()
        self._vectors = tuple(np.broadcast_to(a, 3).tolist()
                              for a in (self._J_w, self._K, self._P))
        self.estimators = None
        self._config_key = self._config_vector = None
        if USE_KERNEL:
            kernel.warm_up()        # not in the first control period
        if adaptation is not None and (adapt_inertia or adapt_disturbance):
            self.estimators = Estimators(self.J_hat0, self._J_w, adaptation,
                                         adapt_inertia=adapt_inertia,
                                         adapt_disturbance=adapt_disturbance)

    def reset(self):
        """Restore the initial estimates."""
        if self.estimators is not None:
            self.estimators.reset()

    def _estimates(self):
        if self.estimators is None:
            return self.J_hat0, np.zeros(3)
        return self.estimators.J_hat, self.estimators.tau_hat

    def compute(self, t, measurement, reference):
        """Voltages for this period; updates the estimators after computing them.

        The inertia estimate stays in its set (:meth:`.adaptation.Estimators.keep_in_set`).
        Runs the compiled kernel (:func:`.kernel.sliding_mode_step`), which gives the numbers
        of :meth:`_compute_python` bit for bit; the Python path runs instead when
        ``USE_KERNEL`` is False, when the kernel cannot reproduce this machine's BLAS products
        (:func:`.kernel.blas_modes`) or when J_hat is not a C-ordered float64 3x3 array.
        """
        est = self.estimators
        if est is None:
            return self._compute(t, measurement, reference, est)
        a_before, J_before = est.a_hat, est.J_hat
        out = self._compute(t, measurement, reference, est)
        est.keep_in_set(a_before, J_before)
        return out

    def _compute(self, t, measurement, reference, est):
        if USE_KERNEL:
            modes = kernel.blas_modes()
            if modes is not None:
                J_hat = self.J_hat0 if est is None else est.J_hat
                if J_hat.flags.c_contiguous and J_hat.dtype == _F64 and J_hat.shape == (3, 3):
                    return self._compute_kernel(measurement, reference, est, J_hat, modes)
        return self._compute_python(t, measurement, reference)

    def _config(self, est, modes):
        """The kernel's configuration vector, packed again when the gains, the actuator, the
        estimator parameters or the period are replaced."""
        key = self._config_key
        p = None if est is None else est.params
        if (key is None or key[0] is not self.gains or key[1] is not self.actuator
                or key[2] is not p or key[3] != self.period_s or key[4] is not modes):
            self._config_vector = kernel.pack_config(self, modes)
            self._config_key = (self.gains, self.actuator, p, self.period_s, modes)
        return self._config_vector

    def _compute_kernel(self, measurement, reference, est, J_hat, modes):
        cfg = self._config(est, modes)
        if est is None:
            tau_hat, a_hat, Y_prev = np.zeros(3), _DUMMY6, None
        else:
            tau_hat, a_hat, Y_prev = est.tau_hat, _f64(est.a_hat), est._Y_prev
        has_Y_prev = Y_prev is not None
        out, saturated = kernel.sliding_mode_step(
            _f64(measurement.q), _f64(measurement.omega), _f64(measurement.Omega),
            _f64(reference.q_d), _f64(reference.omega_d), _f64(reference.omega_dot_d),
            J_hat, _f64(tau_hat), a_hat, _f64(Y_prev) if has_Y_prev else _DUMMY36,
            has_Y_prev, cfg)
        adapting = out[17] != 0.0
        if est is not None:
            if est.params.decorrelated_regressor:
                est._Y_prev = out[36:54].reshape(3, 6)
            if adapting:
                if est.adapt_inertia:
                    est.a_hat = out[18:24]
                    est.J_hat = out[27:36].reshape(3, 3)
                if est.adapt_disturbance:
                    est.tau_hat = out[24:27]
        tele = Telemetry(s=out[6:9], dq=out[9:13], error_angle_rad=float(out[13]),
                         T_body=out[3:6], J_hat=J_hat, tau_hat=tau_hat,
                         saturated=saturated, adapting=bool(adapting))
        return ControlOutput(out[0:3], tele)

    def _compute_python(self, t, measurement, reference):
        """:meth:`compute` in interpreted Python (the reference the kernel is tested against).

        The vector arithmetic runs on Python floats (numpy costs about 1 us per operation on
        3-vectors, and this runs every control period), term by term as in the module
        docstring; the matrix-vector products stay numpy's, so the results are the same bit
        for bit as the array form.
        """
        g = self.gains
        q, omega, Omega = measurement.q, measurement.omega, measurement.Omega
        dq, _, _, _, s, w_dot_eq, _ = tracking_error_floats(
            q, omega, reference.q_d, reference.omega_d, reference.omega_dot_d, g.lam)
        if g.equivalent_acceleration == 'paper':
            w_dot_eq = omega_dot_eq_paper(q, omega, reference.q_d, reference.omega_d,
                                          reference.omega_dot_d, g.lam)
        J_hat, tau_hat = self._estimates()
        t0, t1, t2 = tau_hat.tolist()
        (Jw0, Jw1, Jw2), (K0, K1, K2), (P0, P1, P2) = self._vectors
        w0, w1, w2 = Q._floats(omega)
        s0, s1, s2 = s
        # the matrix products stay numpy's (BLAS): the same numbers bit for bit
        h0, h1, h2 = (J_hat @ omega).tolist()
        W0, W1, W2 = Q._floats(Omega)
        H0, H1, H2 = h0 + Jw0 * W0, h1 + Jw1 * W1, h2 + Jw2 * W2   # J_hat omega + J_w Omega
        w_dot_eq = np.array(w_dot_eq)
        m0, m1, m2 = ((J_hat - self._J_w_diag) @ w_dot_eq).tolist()   # J_hat_b omega_dot_eq
        if g.switching == 'sgn':
            x0, x1, x2 = (1.0 if s0 >= 0.0 else -1.0, 1.0 if s1 >= 0.0 else -1.0,
                          1.0 if s2 >= 0.0 else -1.0)
        else:
            phi = g.phi
            x0, x1, x2 = (min(max(s0 / phi, -1.0), 1.0), min(max(s1 / phi, -1.0), 1.0),
                          min(max(s2 / phi, -1.0), 1.0))
        # -(H_hat x omega) + J_hat_b omega_dot_eq - K s - P sat(s/phi) - tau_hat
        T_body = (-(H1 * w2 - H2 * w1) + m0 - K0 * s0 - P0 * x0 - t0,
                  -(H2 * w0 - H0 * w2) + m1 - K1 * s1 - P1 * x1 - t1,
                  -(H0 * w1 - H1 * w0) + m2 - K2 * s2 - P2 * x2 - t2)
        e_raw = self.actuator.voltage_floats(T_body, (W0, W1, W2), (w0, w1, w2))
        e_a, saturated = self.actuator.clip_floats(e_raw)
        adapting = False
        s = np.array(s)
        if self.estimators is not None:
            Y = regressor(omega, w_dot_eq)
            adapting = self.estimators.update_checked(self.period_s, s, Y, any(saturated))
        w, x, y, z = dq
        tele = Telemetry(s=s, dq=np.array(dq),
                         error_angle_rad=2.0 * math.atan2(math.sqrt(x * x + y * y + z * z),
                                                          abs(w)),
                         T_body=np.array(T_body), J_hat=J_hat, tau_hat=tau_hat,
                         saturated=np.array(saturated), adapting=adapting)
        return ControlOutput(np.array(e_a), tele)
