"""Inertia and disturbance adaptation (corrected Eqs. 36-40).

docs/model.md, section Adaptation law.

Parameters ``a = [J11, J12, J13, J22, J23, J33]`` of the total inertia J. ``Y_r(v)`` is defined by
``J v = Y_r(v) a`` (the paper's Y matrix layout). With the law of :mod:`.sliding_mode`::

    J_b s_dot = Y a_tilde - K s - P sat(s/phi) + tau_tilde,
    Y = -[omega x] Y_r(omega) - Y_r(omega_dot_eq)          (erratum E13)

and the update laws (errata E12, E15: the printed signs are wrong)::

    a_hat_dot = +Gamma Y^T s,        tau_hat_dot = +Gamma1 s

integrated with forward Euler at the controller rate. Safeguards (docs/model.md, sections
Safeguards and Projection): freeze while any voltage is clipped, update only in the sliding phase
(max |s_i| <= s_gate), and project diag(J_hat_b) onto >= min_diag_fraction of its initial guess.
"""
from dataclasses import dataclass

import math

import numpy as np

from . import sliding_law as law


#: Index of each J entry in a = [J11, J12, J13, J22, J23, J33].
SYMMETRIC_INDEX = ((0, 1, 2), (1, 3, 4), (2, 4, 5))


def inertia_to_params(J):
    """a = [J11, J12, J13, J22, J23, J33] of a symmetric 3x3 J."""
    return np.array([J[0][0], J[0][1], J[0][2], J[1][1], J[1][2], J[2][2]], dtype=float)


def params_to_inertia(a):
    """Symmetric 3x3 J of a = [J11, J12, J13, J22, J23, J33]
    (:func:`.sliding_law.params_to_inertia`).
    """
    return np.array(law.params_to_inertia(a))


def regressor_r(v):
    """Y_r(v), 3x6, with J v = Y_r(v) a (paper Eq. 38 layout, alpha -> v)."""
    v1, v2, v3 = v
    return np.array([[v1, v2, v3, 0.0, 0.0, 0.0],
                     [0.0, v1, 0.0, v2, v3, 0.0],
                     [0.0, 0.0, v1, 0.0, v2, v3]])


def _floats(v):
    return tuple(np.asarray(v, dtype=float).tolist())


def regressor(omega, omega_dot_eq):
    """Y (3x6) = -[omega x] Y_r(omega) - Y_r(omega_dot_eq), so that Y a_tilde =
    (J_tilde omega) x omega - J_tilde omega_dot_eq (:func:`.sliding_law.regressor`, the form
    the law uses; the tests check it against the matrix definition).
    """
    return np.array(law.regressor(_floats(omega), _floats(omega_dot_eq)))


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
    J33] (symmetric by construction; the hot path: six floats, no matrix).
    """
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
    (|J_ij| <= sqrt(J_ii J_jj)).
    """
    (a, b, c), (d, e, f), (g, h, i) = J.tolist()
    if not (b == d and c == g and f == h) or not max(a, e, i) <= J_max:
        return False
    a -= J_w[0]
    e -= J_w[1]
    i -= J_w[2]
    m3 = a * (e * i - f * f) - b * (b * i - f * c) + c * (b * f - e * c)
    return a > 0.0 and a * e - b * b > 0.0 and m3 > 0.0 and math.isfinite(m3)


class Estimators:
    """State of J_hat and tau_hat with the update law and its safeguards.

    The state, all public: ``a_hat`` (6,) and ``J_hat`` (3x3, kg m^2, kept in step), ``tau_hat``
    (3,) N m, ``Y_prev`` (the previous period's regressor, 3x6, or None; used by
    ``decorrelated_regressor``) and ``updates_refused`` (:meth:`keep_in_set`). The arithmetic
    of one update is :func:`.sliding_law.estimator_step`, the law's own.
    """

    J_hat: np.ndarray  #: current total-inertia estimate, 3x3 kg m^2 (kept in step with a_hat)

    def __init__(self, J_hat0, J_w, params, tau_hat0=(0.0, 0.0, 0.0),
                 adapt_inertia=True, adapt_disturbance=True):
        self.params = params
        self.J_w = np.asarray(J_w, dtype=float)
        self.a0 = inertia_to_params(J_hat0)
        self.tau0 = np.asarray(tau_hat0, dtype=float)
        self.adapt_inertia = adapt_inertia
        self.adapt_disturbance = adapt_disturbance
        self._config_of = None
        self.updates_refused = 0        # updates that would have left the set (keep_in_set)
        self._J_w_list = self.J_w.tolist()
        self.reset()

    def reset(self):
        """Back to the initial guesses."""
        self.Y_prev = None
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
        that makes it physical); an update that breaks the upper bound is undone.
        """
        J = self.J_hat
        if J is J_before or params_in_set(self.a_hat.tolist(), self._J_w_list,
                                          self.params.J_hat_max):
            return
        self.updates_refused += 1
        Jb = J - np.diag(self.J_w)
        if not np.all(np.isfinite(Jb)):        # (a non-finite measurement): undone
            self.a_hat, self.J_hat = a_before, J_before
            return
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

    @property
    def diag_floor(self):
        """The projection floor of diag(J_hat_b) = a[0, 3, 5] - J_w: min_diag_fraction times
        the initial guess of the same, kg m^2.
        """
        return self.params.min_diag_fraction * (self.a0[[0, 3, 5]] - self.J_w)

    def config(self):
        """The ``estimator`` tuple of :func:`.sliding_law.estimator_step` (taken again when
        ``params`` is replaced).
        """
        p = self.params
        if self._config_of is not p:
            self._config = (
                bool(self.adapt_inertia), bool(self.adapt_disturbance),
                bool(p.decorrelated_regressor), bool(p.freeze_on_saturation), float(p.s_gate),
                tuple(np.broadcast_to(np.asarray(p.Gamma, dtype=float), 6).tolist()),
                tuple(np.broadcast_to(np.asarray(p.Gamma1, dtype=float), 3).tolist()),
                _floats(self.J_w), _floats(self.diag_floor))
            self._config_of = p
        return self._config

    def gate_open(self, s, saturated):
        """True when the safeguards allow an update this step."""
        p = self.params
        return law.adaptation_gate(_floats(s), bool(np.any(saturated)),
                                   p.freeze_on_saturation, p.s_gate)

    def update(self, dt, s, Y, saturated):
        """One forward-Euler step of the update laws; returns True if it was applied."""
        return self.update_checked(dt, s, Y, bool(np.any(saturated)))

    def update_checked(self, dt, s, Y, any_saturated):
        """:meth:`update` with whether any voltage was clipped given as one bool: s (3,) rad/s,
        Y (3x6) this period's regressor, dt s.
        """
        Y = np.asarray(Y, dtype=float)
        Y_prev = self.Y_prev
        updated, a_hat, tau_hat = law.estimator_step(
            _floats(self.a_hat), _floats(self.tau_hat), _rows(Y),
            law.ZERO_Y if Y_prev is None else _rows(Y_prev), Y_prev is not None, _floats(s),
            bool(any_saturated), self.config(), float(dt))
        if self.params.decorrelated_regressor:
            self.Y_prev = Y
        if updated:
            self.apply_update(np.array(a_hat), params_to_inertia(a_hat), np.array(tau_hat))
        return updated

    def apply_update(self, a_hat, J_hat, tau_hat):
        """Take the estimates of an update that was applied: a_hat (6,) and J_hat (3x3, the same
        inertia) if the inertia is adapted, tau_hat (3,) N m if the disturbance is.
        """
        if self.adapt_inertia:
            self.a_hat, self.J_hat = a_hat, J_hat
        if self.adapt_disturbance:
            self.tau_hat = tau_hat

    def take_over(self, other):
        """Continue from the state of ``other`` (estimates, regressor memory, refusal count):
        a law rebuilt from new parameters keeps what the old one learned.
        """
        self.a_hat, self.J_hat, self.tau_hat = other.a_hat, other.J_hat, other.tau_hat
        self.Y_prev, self.updates_refused = other.Y_prev, other.updates_refused


def _rows(M):
    return tuple(tuple(row) for row in M.tolist())
