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

import math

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


def _floats(v):
    return v.tolist() if isinstance(v, np.ndarray) else [float(x) for x in v]


def regressor(omega, omega_dot_eq):
    """Y = -[omega x] Y_r(omega) - Y_r(omega_dot_eq), so that Y a_tilde =
    (J_tilde omega) x omega - J_tilde omega_dot_eq.

    Written out element by element (one array instead of five per control period); the tests
    check it against the matrix definition.
    """
    w1, w2, w3 = _floats(omega)
    a1, a2, a3 = _floats(omega_dot_eq)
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
        J_hat_max: the inertia estimate is kept in the set of symmetric J_hat with
            J_hat - diag(J_w) positive definite and every diagonal element at most this, kg m^2
            (:meth:`Estimators.keep_in_set`; inf: no upper bound, positive definiteness kept).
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
    J_hat_max: float = math.inf


def params_in_set(a, J_w, J_max):
    """:func:`inertia_in_set` of the inertia with parameters ``a`` = [J11, J12, J13, J22, J23,
    J33] (symmetric by construction; the hot path: six floats, no matrix)."""
    j11, j12, j13, j22, j23, j33 = a
    if not max(j11, j22, j33) <= J_max:
        return False
    d1, d2, d3 = j11 - J_w[0], j22 - J_w[1], j33 - J_w[2]
    m3 = d1 * (d2 * d3 - j23 * j23) - j12 * (j12 * d3 - j23 * j13) + j13 * (j12 * j23 - d2 * j13)
    return d1 > 0.0 and d1 * d2 - j12 * j12 > 0.0 and m3 > 0.0 and math.isfinite(m3)


def inertia_in_set(J, J_w, J_max):
    """True if J (3x3) is symmetric, J - diag(J_w) is positive definite (Sylvester's criterion
    on the leading minors) and every diagonal element of J is at most J_max (kg m^2), all
    finite. Positive definite with a bounded diagonal bounds every element
    (|J_ij| <= sqrt(J_ii J_jj))."""
    (a, b, c), (d, e, f), (g, h, i) = J.tolist()
    if not (b == d and c == g and f == h) or not max(a, e, i) <= J_max:
        return False
    a -= J_w[0]
    e -= J_w[1]
    i -= J_w[2]
    m3 = a * (e * i - f * f) - b * (b * i - f * c) + c * (b * f - e * c)
    return a > 0.0 and a * e - b * b > 0.0 and m3 > 0.0 and math.isfinite(m3)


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
        self._gains_of = None
        self.updates_refused = 0        # updates that would have left the set (keep_in_set)
        self._J_w_list = self.J_w.tolist()
        self.reset()

    def reset(self):
        """Back to the initial guesses."""
        self._Y_prev = None
        self.a_hat = self.a0.copy()
        self.tau_hat = self.tau0.copy()
        self.J_hat = params_to_inertia(self.a_hat)

    def keep_in_set(self, a_before, J_before):
        """Keep this period's inertia update in the set of :func:`inertia_in_set` (counted in
        ``updates_refused`` when it had to act): the paper's update law with only the diagonal
        floor can make J_hat - diag(J_w) indefinite (seen in Fig. 6), and a law must never act
        on a non-physical inertia. An indefinite J_hat_b is projected onto the positive
        definite matrices (the nearest one in the Frobenius norm, its eigenvalues at least a
        numerical margin of 1e-6 of the initial guess's mean diagonal: the smallest change
        that makes it physical); an update that breaks the upper bound is undone."""
        J = self.J_hat
        if J is J_before or params_in_set(self.a_hat.tolist(), self._J_w_list,
                                          self.params.J_hat_max):
            return
        self.updates_refused += 1
        Jb = J - np.diag(self.J_w)
        w, V = np.linalg.eigh(0.5 * (Jb + Jb.T))
        floor = 1e-6 * float(np.mean(self.a0[[0, 3, 5]] - self.J_w))
        if floor > 0.0 and np.all(np.isfinite(w)):
            Jb = (V * np.maximum(w, floor)) @ V.T
            Jp = 0.5 * (Jb + Jb.T) + np.diag(self.J_w)
            if inertia_in_set(Jp, self.J_w, self.params.J_hat_max):
                self.a_hat = inertia_to_params(Jp)
                self.J_hat = params_to_inertia(self.a_hat)
                if inertia_in_set(self.J_hat, self.J_w, self.params.J_hat_max):
                    return
        self.a_hat, self.J_hat = a_before, J_before

    def gate_open(self, s, saturated):
        """True when the safeguards allow an update this step."""
        p = self.params
        if p.freeze_on_saturation and saturated.any():
            return False
        return max(abs(s[0]), abs(s[1]), abs(s[2])) <= p.s_gate

    def update(self, dt, s, Y, saturated):
        """One forward-Euler step of the update laws; returns True if it was applied."""
        return self.update_checked(dt, s, Y, bool(np.any(saturated)))

    def _gains(self):
        """Gamma, Gamma1, J_w and the projection floor as float lists (taken again if
        ``params`` is replaced)."""
        p = self.params
        if self._gains_of is not p:
            self._gain_lists = (np.broadcast_to(np.asarray(p.Gamma, dtype=float), 6).tolist(),
                                np.broadcast_to(np.asarray(p.Gamma1, dtype=float), 3).tolist(),
                                self.J_w.tolist(), self.diag_floor.tolist())
            self._gains_of = p
        return self._gain_lists

    def update_checked(self, dt, s, Y, any_saturated):
        """:meth:`update` with whether any voltage was clipped given as one bool (the control
        law's hot path). The vector arithmetic runs on Python floats, Y^T s stays numpy's
        (BLAS): the same numbers bit for bit."""
        p = self.params
        if p.decorrelated_regressor:
            Y, self._Y_prev = self._Y_prev, Y
            if Y is None:
                return False
        if p.freeze_on_saturation and any_saturated:
            return False
        s0, s1, s2 = _floats(s)
        if not max(abs(s0), abs(s1), abs(s2)) <= p.s_gate:
            return False
        Gamma, Gamma1, J_w, floor = self._gains()
        if self.adapt_inertia:
            a = self.a_hat.tolist()
            y = (Y.T @ s).tolist()
            a = [a[j] + dt * Gamma[j] * y[j] for j in range(6)]      # a_hat + dt Gamma Y^T s
            # projection of diag(J_hat_b) = a[0, 3, 5] - J_w
            a[0] = max(a[0] - J_w[0], floor[0]) + J_w[0]
            a[3] = max(a[3] - J_w[1], floor[1]) + J_w[1]
            a[5] = max(a[5] - J_w[2], floor[2]) + J_w[2]
            self.a_hat = np.array(a)
            self.J_hat = params_to_inertia(a)
        if self.adapt_disturbance:
            t0, t1, t2 = self.tau_hat.tolist()
            self.tau_hat = np.array([t0 + dt * Gamma1[0] * s0, t1 + dt * Gamma1[1] * s1,
                                     t2 + dt * Gamma1[2] * s2])
        return True
