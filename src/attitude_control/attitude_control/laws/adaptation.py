"""Inertia and disturbance adaptation (corrected Eqs. 36-40, DERIVATION.md section 6).

Parameters ``a = [J11, J12, J13, J22, J23, J33]`` of the total inertia J. ``Y_r(v)`` is defined by
``J v = Y_r(v) a`` (the paper's Y matrix layout). With the law of :mod:`.sliding_mode`::

    J_b s_dot = Y a_tilde - K s - P sat(s/phi) + tau_tilde,
    Y = -[omega x] Y_r(omega) - Y_r(omega_dot_eq)          (erratum E13)

and the update laws (errata E12, E15: the printed signs are wrong)::

    a_hat_dot = +Gamma Y^T s,        tau_hat_dot = +Gamma1 s

integrated with forward Euler at the controller rate. Safeguards (section 6): freeze while any
voltage is clipped, update only in the sliding phase (max |s_i| <= s_gate), and project
diag(J_hat_b) onto >= min_diag_fraction of its initial guess.
"""
from dataclasses import dataclass

import numpy as np


#: Index of each J entry in a = [J11, J12, J13, J22, J23, J33].
SYMMETRIC_INDEX = ((0, 1, 2), (1, 3, 4), (2, 4, 5))


def inertia_to_params(J):
    """a = [J11, J12, J13, J22, J23, J33] of a symmetric 3x3 J."""
    return np.array([J[0][0], J[0][1], J[0][2], J[1][1], J[1][2], J[2][2]], dtype=float)


def params_to_inertia(a):
    """Symmetric 3x3 J of a = [J11, J12, J13, J22, J23, J33]."""
    return np.array([[a[0], a[1], a[2]], [a[1], a[3], a[4]], [a[2], a[4], a[5]]])


def regressor_r(v):
    """Y_r(v), 3x6, with J v = Y_r(v) a (paper Eq. 38 layout, alpha -> v)."""
    v1, v2, v3 = v
    return np.array([[v1, v2, v3, 0.0, 0.0, 0.0],
                     [0.0, v1, 0.0, v2, v3, 0.0],
                     [0.0, 0.0, v1, 0.0, v2, v3]])


def regressor(omega, omega_dot_eq):
    """Y = -[omega x] Y_r(omega) - Y_r(omega_dot_eq), so that Y a_tilde =
    (J_tilde omega) x omega - J_tilde omega_dot_eq.

    Written out element by element (one array instead of five per control period); the tests
    check it against the matrix definition.
    """
    w1, w2, w3 = (float(x) for x in omega)
    a1, a2, a3 = (float(x) for x in omega_dot_eq)
    # rows of [w x] Y_r(w): -w3 r2 + w2 r3, w3 r1 - w1 r3, -w2 r1 + w1 r2 (r_i rows of Y_r(w))
    return np.array([
        [-a1, w3 * w1 - a2, -w2 * w1 - a3, w3 * w2, w3 * w3 - w2 * w2, -w2 * w3],
        [-w3 * w1, -w3 * w2 - a1, w1 * w1 - w3 * w3, -a2, w1 * w2 - a3, w1 * w3],
        [w2 * w1, w2 * w2 - w1 * w1, w2 * w3 - a1, -w1 * w2, -w1 * w3 - a2, -a3]])


@dataclass(frozen=True)
class AdaptationParams:
    """Gains and safeguards of the estimators.

    Attributes:
        Gamma: diagonal of the 6x6 inertia adaptation gain (units of (kg m^2)^2 s / rad^2...).
        Gamma1: diagonal of the 3x3 disturbance adaptation gain, N m s/rad per s.
        s_gate: update only while max |s_i| <= s_gate, rad/s (inf disables the gate).
        freeze_on_saturation: no update while any voltage is clipped.
        min_diag_fraction: projection bound diag(J_hat_b) >= fraction x initial guess.
        decorrelated_regressor: update with the previous period's regressor, Y_{k-1}^T s_k.
            With noisy rates, Y_k (quadratic in omega, and omega_dot_eq holds
            -lambda/2 eta d_omega) and s_k share the same noise sample, so E[Y_k^T s_k] has a
            bias proportional to the noise variance that drifts J_hat (down to the projection
            floor at Gamma = 3e5 with GY-80 noise). A one-period-old regressor is uncorrelated
            with the new noise sample and differs from Y_k by O(dt).
    """

    Gamma: np.ndarray
    Gamma1: np.ndarray
    s_gate: float = 0.1
    freeze_on_saturation: bool = True
    min_diag_fraction: float = 0.01
    decorrelated_regressor: bool = False


class Estimators:
    """State of J_hat and tau_hat with the update law and its safeguards."""

    J_hat: np.ndarray  #: current total-inertia estimate, 3x3 kg m^2 (kept in step with a_hat)

    def __init__(self, J_hat0, J_w, params, tau_hat0=(0.0, 0.0, 0.0),
                 adapt_inertia=True, adapt_disturbance=True):
        self.params = params
        self.J_w = np.asarray(J_w, dtype=float)
        self.a0 = inertia_to_params(J_hat0)
        self.tau0 = np.asarray(tau_hat0, dtype=float)
        self.adapt_inertia = adapt_inertia
        self.adapt_disturbance = adapt_disturbance
        # diag(J_hat_b) = a[0, 3, 5] - J_w >= fraction * (initial guess of the same)
        self.diag_floor = params.min_diag_fraction * (self.a0[[0, 3, 5]] - self.J_w)
        self.reset()

    def reset(self):
        """Back to the initial guesses."""
        self._Y_prev = None
        self.a_hat = self.a0.copy()
        self.tau_hat = self.tau0.copy()
        self.J_hat = params_to_inertia(self.a_hat)

    def gate_open(self, s, saturated):
        """True when the safeguards allow an update this step."""
        p = self.params
        if p.freeze_on_saturation and saturated.any():
            return False
        return max(abs(s[0]), abs(s[1]), abs(s[2])) <= p.s_gate

    def update(self, dt, s, Y, saturated):
        """One forward-Euler step of the update laws; returns True if it was applied."""
        p = self.params
        if p.decorrelated_regressor:
            Y, self._Y_prev = self._Y_prev, Y
            if Y is None:
                return False
        if not self.gate_open(s, saturated):
            return False
        if self.adapt_inertia:
            a = self.a_hat + dt * p.Gamma * (Y.T @ s)
            for axis, i in enumerate((0, 3, 5)):   # projection of diag(J_hat_b)
                a[i] = max(a[i] - self.J_w[axis], self.diag_floor[axis]) + self.J_w[axis]
            self.a_hat = a
            self.J_hat = params_to_inertia(a)
        if self.adapt_disturbance:
            self.tau_hat = self.tau_hat + dt * p.Gamma1 * s
        return True
