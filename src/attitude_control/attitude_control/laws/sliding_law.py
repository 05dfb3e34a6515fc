"""The sliding-mode family's law for one control period, written once.

Every term of the law is a small function on Python floats and tuples of floats, named after
the paper's quantities (corrected Eqs. 34-40, docs/model.md):

* :func:`error_quaternion` dq = q (x) q_d^-1 = [eta, eps] (Eq. 10) and :func:`attitude_matrix`
  A(dq);
* :func:`sliding_variable` s = d_omega + lambda sigma eps, d_omega = omega - A(dq) omega_d;
* :func:`equivalent_acceleration` (the exact omega_dot_eq) or
  :func:`equivalent_acceleration_paper` (Eq. 24 with erratum E5);
* :func:`switching` sat(s/phi) or sgn(s);
* :func:`body_torque` T_body = -(J_hat omega + J_w Omega) x omega + J_hat_b omega_dot_eq
  - K s - P sat(s/phi) - tau_hat;
* :func:`motor_voltage` e_a = (T_m / (K_G J_w)) [(J_w / T_m) Omega - T_body] and
  :func:`clip` to +-e_max;
* :func:`regressor` Y = -[omega x] Y_r(omega) - Y_r(omega_dot_eq) and :func:`estimator_step`:
  a_hat += dt Gamma Y^T s (diag(J_hat_b) projected onto its floor), tau_hat += dt Gamma1 s,
  with the freeze-on-saturation and sliding-phase safeguards;
* :func:`sliding_mode_period` composes them for one period.

Two ways to run the same source. The readable path
(:meth:`.SlidingModeController.compute_interpreted`) calls these functions from the
interpreter. The fast path, :func:`compiled_period`, is the same functions compiled by numba
(``register_jitable``: plain Python when called from Python, compiled when called from compiled
code), fed from float64 arrays and a configuration vector (:func:`pack_config`) and returning
one output vector; the layouts of both vectors are defined once below (``C_*``, ``OUT_*``).
Both run the same IEEE-754 operations in the same order (numba contracts nothing into fused
multiply-adds without fastmath, and every product is written out rather than left to a BLAS),
so they agree bit for bit, on any machine.

numba caches the compiled code on disk (``cache=True``) and recompiles when this file changes;
it does not notice changes in other files, which is why everything :func:`compiled_period`
calls is defined here.
"""
import math

import numba
from numba.extending import register_jitable
import numpy as np


def _layout(*sizes):
    """Consecutive fields of a flat float64 vector: an index for each field of size 1, a slice
    for each longer field; and the vector's length.
    """
    fields, start = [], 0
    for n in sizes:
        fields.append(start if n == 1 else slice(start, start + n))
        start += n
    return tuple(fields), start


#: Layout of the configuration vector (:func:`pack_config`, :func:`unpack_config`): the law
#: (lambda 1/s, phi rad/s, sgn instead of sat, the paper's omega_dot_eq, J_w kg m^2, K N m s/rad,
#: P N m, T_m/(K_G J_w) V/(N m), J_w/T_m N m s/rad, e_max V, damping on Omega + omega), whether
#: there are estimators, the Euler step (s) and the estimators (:meth:`.Estimators.config`).
((C_LAM, C_PHI, C_SGN, C_PAPER, C_J_W, C_K, C_P, C_VOLTS_PER_NM, C_C_D, C_E_MAX, C_ABSOLUTE,
  C_HAS_ESTIMATORS, C_DT, C_ADAPT_INERTIA, C_ADAPT_DISTURBANCE, C_DECORRELATED, C_FREEZE,
  C_S_GATE, C_GAMMA, C_GAMMA1, C_EST_J_W, C_FLOOR),
 N_CONFIG) = _layout(1, 1, 1, 1, 3, 3, 3, 3, 3, 1, 1, 1, 1, 1, 1, 1, 1, 1, 6, 3, 3, 3)

#: Layout of the output vector of one period (:func:`pack_result`): voltages after the clip
#: (V), T_body (N m), s (rad/s), dq, its rotation angle (rad), 1.0 if the estimators updated,
#: and the estimates after the period (a_hat, tau_hat N m, J_hat kg m^2 row by row; equal to
#: the ones before when not updated), the regressor Y of this period (row by row).
((OUT_E_A, OUT_T_BODY, OUT_S, OUT_DQ, OUT_ERROR_ANGLE, OUT_ADAPTING, OUT_A_HAT, OUT_TAU_HAT,
  OUT_J_HAT, OUT_Y),
 N_OUT) = _layout(3, 3, 3, 4, 1, 1, 6, 3, 9, 18)

ZERO3 = (0.0, 0.0, 0.0)
ZERO6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
ZERO_Y = (ZERO6, ZERO6, ZERO6)
#: The estimator configuration of a law without estimators (a placeholder, never used).
NO_ESTIMATORS = (False, False, False, False, 0.0, ZERO6, ZERO3, ZERO3, ZERO3)


# --------------------------------------------------------------------- quaternions, vectors
@register_jitable
def qmul(q1, q2):
    """Paper product q1 (x) q2 (Eq. 4): [w1 w2 - r1.r2, w1 r2 + w2 r1 - r1 x r2]."""
    w1, x1, y1, z1 = q1
    w2, x2, y2, z2 = q2
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + w2 * x1 - (y1 * z2 - z1 * y2),
            w1 * y2 + w2 * y1 - (z1 * x2 - x1 * z2),
            w1 * z2 + w2 * z1 - (x1 * y2 - y1 * x2))


@register_jitable
def conj(q):
    """q^-1 of a unit quaternion."""
    return (q[0], -q[1], -q[2], -q[3])


@register_jitable
def pure(v):
    """The quaternion [0, v] of a 3-vector."""
    return (0.0, v[0], v[1], v[2])


@register_jitable
def cross(a, b):
    """a x b."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@register_jitable
def matvec(M, v):
    """M v of a 3x3 M given as three rows."""
    return (M[0][0] * v[0] + M[0][1] * v[1] + M[0][2] * v[2],
            M[1][0] * v[0] + M[1][1] * v[1] + M[1][2] * v[2],
            M[2][0] * v[0] + M[2][1] * v[1] + M[2][2] * v[2])


@register_jitable
def attitude_matrix(q):
    """A(q) = (w^2 - r.r) I + 2 r r^T - 2 w [r x], rows (maps lab components to body)."""
    w, x, y, z = q
    d = w * w - x * x - y * y - z * z
    return ((d + 2.0 * x * x, 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)),
            (2.0 * (x * y - w * z), d + 2.0 * y * y, 2.0 * (y * z + w * x)),
            (2.0 * (x * z + w * y), 2.0 * (y * z - w * x), d + 2.0 * z * z))


@register_jitable
def clamp(v, lo, hi):
    """Python's ``min(max(v, lo), hi)`` (a NaN passes through)."""
    m = lo if lo > v else v
    return hi if hi < m else m


# --------------------------------------------------------------------- error kinematics
@register_jitable
def error_quaternion(q, q_d):
    """dq = q (x) q_d^-1 = [eta, eps] (Eq. 10)."""
    return qmul(q, conj(q_d))


@register_jitable
def error_angle(dq):
    """Rotation angle of dq, 2 atan2(|eps|, |eta|), rad."""
    w, x, y, z = dq
    return 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))


@register_jitable
def sliding_variable(dq, omega, omega_d_body, lam):
    """(sigma, d_omega, s): sigma = sgn(eta) with sgn(0) = +1, d_omega = omega - A(dq) omega_d
    (``omega_d_body`` = A(dq) omega_d, rad/s) and s = d_omega + lambda sigma eps (rad/s).
    """
    sigma = 1.0 if dq[0] >= 0.0 else -1.0
    d_omega = (omega[0] - omega_d_body[0], omega[1] - omega_d_body[1],
               omega[2] - omega_d_body[2])
    ls = lam * sigma
    s = (d_omega[0] + ls * dq[1], d_omega[1] + ls * dq[2], d_omega[2] + ls * dq[3])
    return sigma, d_omega, s


@register_jitable
def equivalent_acceleration(dq, sigma, d_omega, omega_d_body, omega_dot_d_body, lam):
    """The exact omega_dot_eq (rad/s^2), s_dot = omega_dot - omega_dot_eq:
    A(dq) omega_dot_d - d_omega x A(dq) omega_d - (lambda sigma / 2)(eta d_omega - d_omega x eps)
    (``omega_dot_d_body`` = A(dq) omega_dot_d).
    """
    eta, eps = dq[0], (dq[1], dq[2], dq[3])
    c_ff = cross(d_omega, omega_d_body)
    c_eps = cross(d_omega, eps)
    c = 0.5 * lam * sigma
    return (omega_dot_d_body[0] - c_ff[0] - c * (eta * d_omega[0] - c_eps[0]),
            omega_dot_d_body[1] - c_ff[1] - c * (eta * d_omega[1] - c_eps[1]),
            omega_dot_d_body[2] - c_ff[2] - c * (eta * d_omega[2] - c_eps[2]))


@register_jitable
def equivalent_acceleration_paper(dq, omega, omega_d, omega_dot_d, lam):
    """The paper's Eq. 24 with erratum E5: the vector part of
    ``[-w (x) dq_dot + dq_dot (x) w_d + dq (x) w_dot_d + q_A (x) dq_dot] (x) dq^-1`` with
    dq_dot = 1/2 (w (x) dq - dq (x) w_d), q_A = [-lambda, 0, 0, 0] (rad/s^2).
    """
    w_bar, w_d_bar = pure(omega), pure(omega_d)
    a, b = qmul(w_bar, dq), qmul(dq, w_d_bar)
    dq_dot = (0.5 * (a[0] - b[0]), 0.5 * (a[1] - b[1]), 0.5 * (a[2] - b[2]),
              0.5 * (a[3] - b[3]))
    u, v = qmul(w_bar, dq_dot), qmul(dq_dot, w_d_bar)
    x, y = qmul(dq, pure(omega_dot_d)), qmul((-lam, 0.0, 0.0, 0.0), dq_dot)
    bracket = (-u[0] + v[0] + x[0] + y[0], -u[1] + v[1] + x[1] + y[1],
               -u[2] + v[2] + x[2] + y[2], -u[3] + v[3] + x[3] + y[3])
    e = qmul(bracket, conj(dq))
    return (e[1], e[2], e[3])


# --------------------------------------------------------------------- the law, the motor model
@register_jitable
def switching(s, phi, use_sgn):
    """sgn(s) componentwise (sgn(0) = +1) if ``use_sgn``, else sat(s/phi) (phi rad/s)."""
    if use_sgn:
        return (1.0 if s[0] >= 0.0 else -1.0, 1.0 if s[1] >= 0.0 else -1.0,
                1.0 if s[2] >= 0.0 else -1.0)
    return (clamp(s[0] / phi, -1.0, 1.0), clamp(s[1] / phi, -1.0, 1.0),
            clamp(s[2] / phi, -1.0, 1.0))


@register_jitable
def body_torque(J_hat, J_w, omega, Omega, omega_dot_eq, s, K, P, switched, tau_hat):
    """T_body = -(J_hat omega + J_w Omega) x omega + J_hat_b omega_dot_eq - K s
    - P sat(s/phi) - tau_hat (N m), J_hat_b = J_hat - diag(J_w); ``switched`` is sat(s/phi)
    or sgn(s), K and P diagonals.
    """
    h = matvec(J_hat, omega)
    H_hat = (h[0] + J_w[0] * Omega[0], h[1] + J_w[1] * Omega[1], h[2] + J_w[2] * Omega[2])
    J_hat_b = ((J_hat[0][0] - J_w[0], J_hat[0][1], J_hat[0][2]),
               (J_hat[1][0], J_hat[1][1] - J_w[1], J_hat[1][2]),
               (J_hat[2][0], J_hat[2][1], J_hat[2][2] - J_w[2]))
    m = matvec(J_hat_b, omega_dot_eq)
    g = cross(H_hat, omega)
    return (-g[0] + m[0] - K[0] * s[0] - P[0] * switched[0] - tau_hat[0],
            -g[1] + m[1] - K[1] * s[1] - P[1] * switched[1] - tau_hat[1],
            -g[2] + m[2] - K[2] * s[2] - P[2] * switched[2] - tau_hat[2])


@register_jitable
def motor_voltage(T_body, Omega, omega, volts_per_Nm, c_d, absolute):
    """Unclipped e_a (V) = (T_m / (K_G J_w)) [(J_w / T_m) Omega - T_body] (erratum E9), with
    ``volts_per_Nm`` = T_m / (K_G J_w) and ``c_d`` = J_w / T_m; Omega + omega if ``absolute``
    (the damping of the paper's Eq. 31).
    """
    W = Omega
    if absolute:
        W = (Omega[0] + omega[0], Omega[1] + omega[1], Omega[2] + omega[2])
    return (volts_per_Nm[0] * (c_d[0] * W[0] - T_body[0]),
            volts_per_Nm[1] * (c_d[1] * W[1] - T_body[1]),
            volts_per_Nm[2] * (c_d[2] * W[2] - T_body[2]))


@register_jitable
def clip(e_a, e_max):
    """(e_a clipped to +-e_max, which channels were clipped); NaN counts as clipped."""
    c = (clamp(e_a[0], -e_max, e_max), clamp(e_a[1], -e_max, e_max),
         clamp(e_a[2], -e_max, e_max))
    return c, (c[0] != e_a[0], c[1] != e_a[1], c[2] != e_a[2])


# --------------------------------------------------------------------- the estimators
@register_jitable
def regressor(omega, omega_dot_eq):
    """Y (3 rows of 6) = -[omega x] Y_r(omega) - Y_r(omega_dot_eq), so that
    Y a_tilde = (J_tilde omega) x omega - J_tilde omega_dot_eq for a = [J11, J12, J13, J22,
    J23, J33] (erratum E13), written out element by element.
    """
    w1, w2, w3 = omega
    a1, a2, a3 = omega_dot_eq
    # rows of [w x] Y_r(w): -w3 r2 + w2 r3, w3 r1 - w1 r3, -w2 r1 + w1 r2 (r_i rows of Y_r(w))
    return ((-a1, w3 * w1 - a2, -w2 * w1 - a3, w3 * w2, w3 * w3 - w2 * w2, -w2 * w3),
            (-w3 * w1, -w3 * w2 - a1, w1 * w1 - w3 * w3, -a2, w1 * w2 - a3, w1 * w3),
            (w2 * w1, w2 * w2 - w1 * w1, w2 * w3 - a1, -w1 * w2, -w1 * w3 - a2, -a3))


@register_jitable
def regressor_transpose_times(Y, s):
    """Y^T s, a 6-tuple."""
    return (Y[0][0] * s[0] + Y[1][0] * s[1] + Y[2][0] * s[2],
            Y[0][1] * s[0] + Y[1][1] * s[1] + Y[2][1] * s[2],
            Y[0][2] * s[0] + Y[1][2] * s[1] + Y[2][2] * s[2],
            Y[0][3] * s[0] + Y[1][3] * s[1] + Y[2][3] * s[2],
            Y[0][4] * s[0] + Y[1][4] * s[1] + Y[2][4] * s[2],
            Y[0][5] * s[0] + Y[1][5] * s[1] + Y[2][5] * s[2])


@register_jitable
def params_to_inertia(a):
    """Rows of the symmetric J of a = [J11, J12, J13, J22, J23, J33]."""
    return ((a[0], a[1], a[2]), (a[1], a[3], a[4]), (a[2], a[4], a[5]))


@register_jitable
def adaptation_gate(s, any_saturated, freeze_on_saturation, s_gate):
    """True when the safeguards allow an update: no voltage clipped (if
    ``freeze_on_saturation``) and max |s_i| <= s_gate (rad/s).
    """
    if freeze_on_saturation and any_saturated:
        return False
    g = abs(s[0])
    if abs(s[1]) > g:
        g = abs(s[1])
    if abs(s[2]) > g:
        g = abs(s[2])
    return g <= s_gate


@register_jitable
def _floor_projection(a_ii, J_w_i, floor_i):
    """a_ii with J_hat_b,ii = a_ii - J_w,i raised to at least ``floor_i``."""
    v = a_ii - J_w_i
    return (floor_i if floor_i > v else v) + J_w_i


@register_jitable
def inertia_update(a_hat, Y, s, dt, Gamma, J_w, floor):
    """a_hat + dt Gamma Y^T s (Gamma diagonal, dt s), then diag(J_hat_b) = a[0, 3, 5] - J_w
    projected onto >= ``floor`` (kg m^2).
    """
    y = regressor_transpose_times(Y, s)
    a = (a_hat[0] + dt * Gamma[0] * y[0], a_hat[1] + dt * Gamma[1] * y[1],
         a_hat[2] + dt * Gamma[2] * y[2], a_hat[3] + dt * Gamma[3] * y[3],
         a_hat[4] + dt * Gamma[4] * y[4], a_hat[5] + dt * Gamma[5] * y[5])
    return (_floor_projection(a[0], J_w[0], floor[0]), a[1], a[2],
            _floor_projection(a[3], J_w[1], floor[1]), a[4],
            _floor_projection(a[5], J_w[2], floor[2]))


@register_jitable
def disturbance_update(tau_hat, s, dt, Gamma1):
    """tau_hat + dt Gamma1 s (Gamma1 diagonal), N m."""
    return (tau_hat[0] + dt * Gamma1[0] * s[0], tau_hat[1] + dt * Gamma1[1] * s[1],
            tau_hat[2] + dt * Gamma1[2] * s[2])


@register_jitable
def estimator_step(a_hat, tau_hat, Y, Y_prev, has_Y_prev, s, any_saturated, estimator, dt):
    """One forward-Euler step of the update laws with their safeguards:
    ``(updated, a_hat, tau_hat)`` (the estimates unchanged when not updated).

    ``estimator`` = (adapt_inertia, adapt_disturbance, decorrelated_regressor,
    freeze_on_saturation, s_gate, Gamma (6), Gamma1 (3), J_w (3), floor (3)), see
    :meth:`.Estimators.config`; with ``decorrelated_regressor`` the update uses ``Y_prev``,
    the previous period's regressor, and none happens before there is one.
    """
    (adapt_inertia, adapt_disturbance, decorrelated, freeze_on_saturation, s_gate, Gamma,
     Gamma1, J_w, floor) = estimator
    if decorrelated:
        if not has_Y_prev:
            return False, a_hat, tau_hat
        Y = Y_prev
    if not adaptation_gate(s, any_saturated, freeze_on_saturation, s_gate):
        return False, a_hat, tau_hat
    if adapt_inertia:
        a_hat = inertia_update(a_hat, Y, s, dt, Gamma, J_w, floor)
    if adapt_disturbance:
        tau_hat = disturbance_update(tau_hat, s, dt, Gamma1)
    return True, a_hat, tau_hat


# --------------------------------------------------------------------- one period
@register_jitable
def sliding_mode_period(q, omega, Omega, q_d, omega_d, omega_dot_d, J_hat, tau_hat, a_hat,
                        Y_prev, has_Y_prev, law, has_estimators, estimator, dt):
    """One control period of the law and its estimators.

    Args:
        q, omega, Omega: measured attitude (4), body rate (rad/s), wheel speeds (rad/s).
        q_d, omega_d, omega_dot_d: reference attitude (4), rate (rad/s) and acceleration
            (rad/s^2), desired-frame axes.
        J_hat (3 rows), tau_hat (3, N m), a_hat (6): the estimates used this period.
        Y_prev (3 rows of 6), has_Y_prev: the previous period's regressor.
        law: (lambda, phi, use_sgn, paper, J_w, K, P, volts_per_Nm, c_d, e_max, absolute),
            see :func:`law_config`.
        has_estimators, estimator, dt: whether the estimators run, their configuration
            (:func:`estimator_step`) and the Euler step, s.

    Returns:
        (e_a, saturated, T_body, s, dq, error_angle, updated, a_hat, tau_hat, Y): the clipped
        voltages (V), which were clipped, the body torque asked for (N m), the sliding
        variable (rad/s), the error quaternion and its angle (rad), whether the estimators
        updated, the estimates after the period, this period's regressor.
    """
    lam, phi, use_sgn, paper, J_w, K, P, volts_per_Nm, c_d, e_max, absolute = law
    dq = error_quaternion(q, q_d)
    A = attitude_matrix(dq)
    omega_d_body = matvec(A, omega_d)
    sigma, d_omega, s = sliding_variable(dq, omega, omega_d_body, lam)
    if paper:
        omega_dot_eq = equivalent_acceleration_paper(dq, omega, omega_d, omega_dot_d, lam)
    else:
        omega_dot_eq = equivalent_acceleration(dq, sigma, d_omega, omega_d_body,
                                               matvec(A, omega_dot_d), lam)
    T_body = body_torque(J_hat, J_w, omega, Omega, omega_dot_eq, s, K, P,
                         switching(s, phi, use_sgn), tau_hat)
    e_a, saturated = clip(motor_voltage(T_body, Omega, omega, volts_per_Nm, c_d, absolute),
                          e_max)
    Y = regressor(omega, omega_dot_eq)
    updated = False
    if has_estimators:
        updated, a_hat, tau_hat = estimator_step(
            a_hat, tau_hat, Y, Y_prev, has_Y_prev, s,
            saturated[0] or saturated[1] or saturated[2], estimator, dt)
    return e_a, saturated, T_body, s, dq, error_angle(dq), updated, a_hat, tau_hat, Y


# --------------------------------------------------------------------- vectors <-> tuples
@register_jitable
def put(vector, field, values):
    """vector[field] = values for a slice ``field`` of the layout."""
    for i in range(len(values)):
        vector[field.start + i] = values[i]


@register_jitable
def tuple3(v):
    """The 3 elements of an array as a tuple."""
    return (v[0], v[1], v[2])


@register_jitable
def tuple4(v):
    """The 4 elements of an array as a tuple."""
    return (v[0], v[1], v[2], v[3])


@register_jitable
def tuple6(v):
    """The 6 elements of an array as a tuple."""
    return (v[0], v[1], v[2], v[3], v[4], v[5])


@register_jitable
def rows3(M):
    """The rows of a (3, 3) array as tuples."""
    return (tuple3(M[0]), tuple3(M[1]), tuple3(M[2]))


@register_jitable
def rows6(M):
    """The rows of a (3, 6) array as tuples."""
    return (tuple6(M[0]), tuple6(M[1]), tuple6(M[2]))


@register_jitable
def get3(vector, field):
    """vector[field] of a 3-long field as a tuple."""
    return tuple3(vector[field])


@register_jitable
def get6(vector, field):
    """vector[field] of a 6-long field as a tuple."""
    return tuple6(vector[field])


def law_config(gains, actuator):
    """The ``law`` tuple of :func:`sliding_mode_period` from a
    :class:`~.sliding_mode.SlidingGains` and an :class:`~.actuator.ActuatorModel`.
    """
    volts_per_Nm, c_d = actuator.coefficients
    return (float(gains.lam), float(gains.phi), gains.switching == 'sgn',
            gains.equivalent_acceleration == 'paper', _floats3(actuator.J_w),
            _floats3(gains.K), _floats3(gains.P), volts_per_Nm, c_d, float(actuator.e_max),
            actuator.damping == 'absolute')


def _floats3(v):
    return tuple(np.broadcast_to(np.asarray(v, dtype=float), 3).tolist())


def pack_config(law, has_estimators, estimator, dt):
    """The configuration vector of :func:`compiled_period` (layout ``C_*``)."""
    c = np.zeros(N_CONFIG)
    (c[C_LAM], c[C_PHI], c[C_SGN], c[C_PAPER], c[C_J_W], c[C_K], c[C_P], c[C_VOLTS_PER_NM],
     c[C_C_D], c[C_E_MAX], c[C_ABSOLUTE]) = law
    c[C_HAS_ESTIMATORS], c[C_DT] = has_estimators, dt
    (c[C_ADAPT_INERTIA], c[C_ADAPT_DISTURBANCE], c[C_DECORRELATED], c[C_FREEZE], c[C_S_GATE],
     c[C_GAMMA], c[C_GAMMA1], c[C_EST_J_W], c[C_FLOOR]) = estimator
    return c


@register_jitable
def unpack_config(c):
    """(law, has_estimators, estimator, dt) of a configuration vector (:func:`pack_config`)."""
    law = (c[C_LAM], c[C_PHI], c[C_SGN] != 0.0, c[C_PAPER] != 0.0, get3(c, C_J_W),
           get3(c, C_K), get3(c, C_P), get3(c, C_VOLTS_PER_NM), get3(c, C_C_D), c[C_E_MAX],
           c[C_ABSOLUTE] != 0.0)
    estimator = (c[C_ADAPT_INERTIA] != 0.0, c[C_ADAPT_DISTURBANCE] != 0.0,
                 c[C_DECORRELATED] != 0.0, c[C_FREEZE] != 0.0, c[C_S_GATE], get6(c, C_GAMMA),
                 get3(c, C_GAMMA1), get3(c, C_EST_J_W), get3(c, C_FLOOR))
    return law, c[C_HAS_ESTIMATORS] != 0.0, estimator, c[C_DT]


@register_jitable
def pack_result(result, out, saturated_out):
    """Write a :func:`sliding_mode_period` result into the output vector (layout ``OUT_*``)
    and the clipped channels into the boolean array ``saturated_out``.
    """
    e_a, saturated, T_body, s, dq, angle, updated, a_hat, tau_hat, Y = result
    put(out, OUT_E_A, e_a)
    put(out, OUT_T_BODY, T_body)
    put(out, OUT_S, s)
    put(out, OUT_DQ, dq)
    out[OUT_ERROR_ANGLE] = angle
    out[OUT_ADAPTING] = 1.0 if updated else 0.0
    put(out, OUT_A_HAT, a_hat)
    put(out, OUT_TAU_HAT, tau_hat)
    J = params_to_inertia(a_hat)
    for row in range(3):
        for col in range(3):
            out[OUT_J_HAT.start + 3 * row + col] = J[row][col]
    for row in range(3):
        for col in range(6):
            out[OUT_Y.start + 6 * row + col] = Y[row][col]
    for i in range(3):
        saturated_out[i] = saturated[i]


@numba.njit(cache=True)
def compiled_period(q, omega, Omega, q_d, omega_d, omega_dot_d, J_hat, tau_hat, a_hat, Y_prev,
                    has_Y_prev, config):
    """:func:`sliding_mode_period` compiled, on float64 arrays: q, q_d (4,), omega, Omega,
    omega_d, omega_dot_d, tau_hat (3,), J_hat (3, 3), a_hat (6,), Y_prev (3, 6), the
    configuration vector of :func:`pack_config`. Returns the output vector (``OUT_*``) and a
    boolean array (3,) of the clipped channels; ValueError for an array of another size.
    """
    if (q.size != 4 or q_d.size != 4 or omega.size != 3 or Omega.size != 3
            or omega_d.size != 3 or omega_dot_d.size != 3 or tau_hat.size != 3
            or a_hat.size != 6 or J_hat.shape != (3, 3) or Y_prev.shape != (3, 6)
            or config.size != N_CONFIG):
        raise ValueError('compiled_period: an input array has the wrong shape')
    law, has_estimators, estimator, dt = unpack_config(config)
    result = sliding_mode_period(
        tuple4(q), tuple3(omega), tuple3(Omega), tuple4(q_d), tuple3(omega_d),
        tuple3(omega_dot_d), rows3(J_hat), tuple3(tau_hat), tuple6(a_hat), rows6(Y_prev),
        has_Y_prev, law, has_estimators, estimator, dt)
    out = np.empty(N_OUT)
    saturated = np.empty(3, np.bool_)
    pack_result(result, out, saturated)
    return out, saturated


_WARM = []


def warm_up():
    """Load (or, the first time on a machine, compile: a few seconds) :func:`compiled_period`
    now rather than in the first control period.
    """
    if not _WARM:
        z3, z4 = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
        config = pack_config(
            (1.0, 1.0, False, False, ZERO3, ZERO3, ZERO3, ZERO3, ZERO3, 1.0, False), True,
            (True, True, False, False, 1.0, ZERO6, ZERO3, ZERO3, ZERO3), 0.01)
        compiled_period(z4, z3, z3, z4, z3, z3, np.eye(3), z3, np.zeros(6), np.zeros((3, 6)),
                        False, config)
        _WARM.append(True)
