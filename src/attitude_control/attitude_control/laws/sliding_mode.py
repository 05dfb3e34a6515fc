"""Quaternion sliding-mode control with reaction-wheel motor dynamics.

The corrected Eqs. 34-35 (docs/model.md, section Control laws) and, with estimators, Eqs. 36-40
(section Adaptation law). The body torque the law asks for is::

    T_body = -(J_hat omega + J_w Omega) x omega + J_hat_b omega_dot_eq
             - K s - P sat(s/phi) - tau_hat

with J_hat_b = J_hat - J_w, the sliding variable s = d_omega + lambda sigma eps and the
equivalent acceleration omega_dot_eq (docs/model.md, sections Sliding surface and Equivalent
acceleration); the voltage follows from the motor model (:mod:`.actuator`, erratum E9) and is
clipped to +-e_max. The arithmetic of one period is written once, in :mod:`.sliding_law`:
:meth:`SlidingModeController.compute` runs it compiled,
:meth:`SlidingModeController.compute_interpreted` (the readable path) runs the same functions
in the interpreter, and the two agree bit for bit.

Three configurations, one class:

* SMC (known or guessed inertia, no estimator): Figs. 1, 2, 4;
* SMC with disturbance estimation (tau_hat_dot = Gamma1 s): Fig. 3;
* adaptive-sliding (J_hat and tau_hat adapted): Figs. 5, 6.
"""
from dataclasses import dataclass

import numpy as np

from . import sliding_law
from .adaptation import Estimators
from .base import ControlOutput, LawTelemetry
from .sliding_law import (OUT_A_HAT, OUT_ADAPTING, OUT_DQ, OUT_E_A, OUT_ERROR_ANGLE, OUT_J_HAT,
                          OUT_S, OUT_T_BODY, OUT_TAU_HAT, OUT_Y)

SWITCHING_FUNCTIONS = ('sat', 'sgn')
EQUIVALENT_ACCELERATIONS = ('exact', 'paper')

_F64 = np.dtype(np.float64)
_NO_A_HAT = np.zeros(6)
_NO_Y_PREV = np.zeros((3, 6))


def _f64(v):
    """v as a float64 array (no copy when it is one already)."""
    if type(v) is np.ndarray and v.dtype is _F64:
        return v
    return np.asarray(v, dtype=float)


def _c64(M):
    """M as a C-ordered float64 array (no copy when it is one already)."""
    if type(M) is np.ndarray and M.dtype is _F64 and M.flags.c_contiguous:
        return M
    return np.ascontiguousarray(M, dtype=float)


def _floats(v, n):
    """The n elements of v as a tuple of Python floats."""
    t = tuple(np.asarray(v, dtype=float).tolist())
    if len(t) != n:
        raise ValueError(f'expected {n} elements, got {len(t)}')
    return t


def _rows(M, n):
    """The rows of a 3 x n matrix as tuples of Python floats."""
    M = np.asarray(M, dtype=float)
    if M.shape != (3, n):
        raise ValueError(f'expected a (3, {n}) array, got {M.shape}')
    return tuple(tuple(row) for row in M.tolist())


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
    """sat(s/phi) componentwise (phi rad/s), or sgn(s) for kind 'sgn', of a 3-vector s
    (:func:`.sliding_law.switching`).
    """
    return np.array(sliding_law.switching(_floats(s, 3), phi, kind == 'sgn'))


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
        compiled: :meth:`compute` runs the compiled period (False: the interpreted one, the
            same numbers, slower).

    ``gains``, ``actuator``, ``period_s`` and ``estimators.params`` may be replaced between
    periods; the next period uses the new values.
    """

    def __init__(self, name, actuator, J_hat0, gains, period_s, adaptation=None,
                 adapt_inertia=False, adapt_disturbance=False, compiled=True):
        self.name = name
        self.actuator = actuator
        self.gains = gains
        self.period_s = float(period_s)
        self.J_hat0 = np.asarray(J_hat0, dtype=float)
        self.compiled = compiled
        self.estimators = None
        self._config_key = None
        if compiled:
            sliding_law.warm_up()        # not in the first control period
        if adaptation is not None and (adapt_inertia or adapt_disturbance):
            self.estimators = Estimators(self.J_hat0, actuator.J_w, adaptation,
                                         adapt_inertia=adapt_inertia,
                                         adapt_disturbance=adapt_disturbance)

    def reset(self):
        """Restore the initial estimates."""
        if self.estimators is not None:
            self.estimators.reset()

    def compute(self, t, measurement, reference):
        """Voltages for this period; updates the estimators after computing them.

        The inertia estimate stays in its set (:meth:`.adaptation.Estimators.keep_in_set`).
        Runs :func:`.sliding_law.compiled_period` (:meth:`compute_interpreted` when
        ``compiled`` is False).
        """
        period = self._compiled_period if self.compiled else self._interpreted_period
        return self._compute(measurement, reference, period)

    def compute_interpreted(self, t, measurement, reference):
        """:meth:`compute` with the law's functions run by the interpreter (the readable path:
        :func:`.sliding_law.sliding_mode_period` called directly); the same numbers bit for bit.
        """
        return self._compute(measurement, reference, self._interpreted_period)

    def _compute(self, measurement, reference, period):
        est = self.estimators
        if est is None:
            return period(measurement, reference, None)
        a_before, J_before = est.a_hat, est.J_hat
        out = period(measurement, reference, est)
        est.keep_in_set(a_before, J_before)
        return out

    def configuration(self):
        """(law, has_estimators, estimator, dt) of :func:`.sliding_law.sliding_mode_period`,
        and the configuration vector, taken again when the gains, the actuator, the estimator
        parameters or the period are replaced.
        """
        est = self.estimators
        p = None if est is None else est.params
        key = self._config_key
        if (key is None or key[0] is not self.gains or key[1] is not self.actuator
                or key[2] is not p or key[3] != self.period_s):
            self._config = (sliding_law.law_config(self.gains, self.actuator), est is not None,
                            sliding_law.NO_ESTIMATORS if est is None else est.config(),
                            self.period_s)
            self._config_vector = sliding_law.pack_config(*self._config)
            self._config_key = (self.gains, self.actuator, p, self.period_s)
        return self._config

    def _compiled_period(self, measurement, reference, est):
        self.configuration()
        if est is None:
            J_hat, tau_hat, a_hat, Y_prev = self.J_hat0, np.zeros(3), _NO_A_HAT, None
        else:
            J_hat, tau_hat, a_hat, Y_prev = est.J_hat, est.tau_hat, est.a_hat, est.Y_prev
        out, saturated = sliding_law.compiled_period(
            _f64(measurement.q), _f64(measurement.omega), _f64(measurement.Omega),
            _f64(reference.q_d), _f64(reference.omega_d), _f64(reference.omega_dot_d),
            _c64(J_hat), _f64(tau_hat), _f64(a_hat),
            _NO_Y_PREV if Y_prev is None else _c64(Y_prev), Y_prev is not None,
            self._config_vector)
        return self._finish(out, saturated, est, J_hat, tau_hat)

    def _interpreted_period(self, measurement, reference, est):
        law, has_estimators, estimator, dt = self.configuration()
        if est is None:
            J_hat, tau_hat, a_hat, Y_prev = self.J_hat0, np.zeros(3), _NO_A_HAT, None
        else:
            J_hat, tau_hat, a_hat, Y_prev = est.J_hat, est.tau_hat, est.a_hat, est.Y_prev
        result = sliding_law.sliding_mode_period(
            _floats(measurement.q, 4), _floats(measurement.omega, 3),
            _floats(measurement.Omega, 3), _floats(reference.q_d, 4),
            _floats(reference.omega_d, 3), _floats(reference.omega_dot_d, 3), _rows(J_hat, 3),
            _floats(tau_hat, 3), _floats(a_hat, 6),
            sliding_law.ZERO_Y if Y_prev is None else _rows(Y_prev, 6), Y_prev is not None,
            law, has_estimators, estimator, dt)
        out = np.empty(sliding_law.N_OUT)
        saturated = np.empty(3, dtype=bool)
        sliding_law.pack_result(result, out, saturated)
        return self._finish(out, saturated, est, J_hat, tau_hat)

    @staticmethod
    def _finish(out, saturated, est, J_hat, tau_hat):
        """The estimators' new state and the output of a period from its output vector."""
        adapting = bool(out[OUT_ADAPTING] != 0.0)
        if est is not None:
            if est.params.decorrelated_regressor:
                est.Y_prev = out[OUT_Y].reshape(3, 6)
            if adapting:
                est.apply_update(out[OUT_A_HAT], out[OUT_J_HAT].reshape(3, 3), out[OUT_TAU_HAT])
        tele = LawTelemetry(s=out[OUT_S], dq=out[OUT_DQ],
                            error_angle_rad=float(out[OUT_ERROR_ANGLE]), T_body=out[OUT_T_BODY],
                            J_hat=J_hat, tau_hat=tau_hat, saturated=saturated, adapting=adapting)
        return ControlOutput(out[OUT_E_A], tele)
