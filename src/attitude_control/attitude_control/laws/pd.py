"""Quaternion PD baseline with gyroscopic and feed-forward terms.

The controller a lab would pick instead of sliding mode::

    T_body = -(J_hat omega + J_w Omega) x omega
             + J_hat_b (A(dq) omega_dot_d - d_omega x A(dq) omega_d)
             - K_p sigma eps - K_d d_omega

(sigma eps is the shortest-way attitude error, d_omega = omega - A(dq) omega_d), converted to
voltages with the same motor model and limit as the sliding-mode laws. With an exact model it
gives the error dynamics J_b d_omega_dot = -K_p sigma eps - K_d d_omega (+ tau_d): no
disturbance rejection beyond the proportional stiffness.
"""
from dataclasses import dataclass

import numpy as np

from .base import ControlOutput, LawTelemetry
from testbed_common import quaternion as Q
from ..error_kinematics import tracking_error


@dataclass(frozen=True)
class PDGains:
    """K_p (N m per unit quaternion error, ~ N m / (rad/2)) and K_d (N m s/rad) diagonals, and
    lambda (1/s) used only to report s = d_omega + lambda sigma eps for comparison.
    """

    K_p: np.ndarray
    K_d: np.ndarray
    lam: float = 1.0


class QuaternionPDController:
    """PD law behind the :class:`~.base.AttitudeController` API (no estimators)."""

    def __init__(self, name, actuator, J_hat0, gains, period_s):
        self.name = name
        self.actuator = actuator
        self.gains = gains
        self.period_s = float(period_s)
        self.J_hat0 = np.asarray(J_hat0, dtype=float)
        self._J_w = np.asarray(actuator.J_w, dtype=float)
        self._Kp = np.asarray(gains.K_p, dtype=float)
        self._Kd = np.asarray(gains.K_d, dtype=float)

    def reset(self):
        """Nothing to reset (no estimates)."""

    def compute(self, t, measurement, reference):
        """Voltages for this period."""
        q, omega, Omega = measurement.q, measurement.omega, measurement.Omega
        err = tracking_error(q, omega, reference.q_d, reference.omega_d, reference.omega_dot_d,
                             self.gains.lam)
        J_hat_b = self.J_hat0 - np.diag(self._J_w)
        H_hat = self.J_hat0 @ omega + self._J_w * Omega
        eps = err.sigma * err.dq[1:]
        T_body = (-Q.cross(H_hat, omega) + J_hat_b @ err.omega_dot_ff - self._Kp * eps
                  - self._Kd * err.d_omega)
        e_a, saturated = self.actuator.clip(self.actuator.voltage(T_body, Omega, omega))
        tele = LawTelemetry(s=err.s, dq=err.dq, error_angle_rad=Q.error_angle(err.dq),
                            T_body=T_body, J_hat=self.J_hat0, tau_hat=np.zeros(3),
                            saturated=saturated)
        return ControlOutput(e_a, tele)
