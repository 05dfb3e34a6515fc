"""Attitude error kinematics and the sliding variable.

docs/model.md, sections Error kinematics and Sliding surface.

* Error quaternion (Eq. 10): ``dq = q (x) q_d^-1 = [eta, eps]``; A(dq) maps desired-frame
  components to body components.
* Rate error: ``d_omega = omega - A(dq) omega_d``; then ``dq_dot = 1/2 d_omega_bar (x) dq``
  (Eq. 11).
* The paper's 4-D surface (Eq. 17) with ``q_A = [-lambda, 0, 0, 0]`` is
  ``s_bar = omega_bar (x) dq - dq (x) omega_d_bar - q_A (x) q_i`` with
  ``q_i = dq - sigma i`` (Eq. 12), ``sigma = sgn(eta)``. Its body-frame form
  ``s_bar (x) dq^-1 = [lambda (1 - |eta|), s]`` has the vector part

      s = d_omega + lambda sigma eps                     [rad/s]

  which is the 3-D sliding variable the three wheels can drive to zero (erratum E4).
* Equivalent acceleration: ``s_dot = omega_dot - omega_dot_eq`` with

      omega_dot_eq = A(dq) omega_dot_d - d_omega x A(dq) omega_d
                     - (lambda sigma / 2) (eta d_omega - d_omega x eps).
"""
from dataclasses import dataclass
import math

import numpy as np

from testbed_common import quaternion as Q


def sgn(x):
    """Sign with sgn(0) = +1 (the selector sigma of Eq. 12)."""
    return 1.0 if x >= 0.0 else -1.0


@dataclass
class TrackingError:
    """Error quantities of one instant (all body axes).

    Attributes:
        dq: error quaternion q (x) q_d^-1.
        sigma: sgn(eta), +-1.
        omega_d_body: A(dq) omega_d, rad/s.
        d_omega: omega - A(dq) omega_d, rad/s.
        s: sliding variable d_omega + lambda sigma eps, rad/s.
        omega_dot_eq: equivalent acceleration (s_dot = omega_dot - omega_dot_eq), rad/s^2.
        omega_dot_ff: feed-forward acceleration A(dq) omega_dot_d - d_omega x A(dq) omega_d,
            the part of omega_dot_eq that does not depend on lambda, rad/s^2.
    """

    dq: np.ndarray
    sigma: float
    omega_d_body: np.ndarray
    d_omega: np.ndarray
    s: np.ndarray
    omega_dot_eq: np.ndarray
    omega_dot_ff: np.ndarray


def error_quaternion(q, q_d):
    """dq = q (x) q_d^-1 (Eq. 10)."""
    return Q.qmul(q, Q.conj(q_d))


def tracking_error(q, omega, q_d, omega_d, omega_dot_d, lam):
    """All error quantities for the sliding surface with q_A = [-lam, 0, 0, 0].

    Args:
        q: measured attitude (unit quaternion).
        omega: measured body rate, rad/s.
        q_d, omega_d, omega_dot_d: reference attitude, rate (rad/s, desired-frame axes) and
            acceleration (rad/s^2, desired-frame axes).
        lam: lambda = -w_qA > 0, 1/s.
    """
    dq, sigma, wd_b, d_omega, s, eq, ff = tracking_error_floats(
        q, omega, q_d, omega_d, omega_dot_d, lam)
    return TrackingError(np.array(dq), sigma, np.array(wd_b), np.array(d_omega), np.array(s),
                         np.array(eq), np.array(ff))


def tracking_error_floats(q, omega, q_d, omega_d, omega_dot_d, lam):
    """:func:`tracking_error` on Python floats: ``(dq, sigma, omega_d_body, d_omega, s,
    omega_dot_eq, omega_dot_ff)``, the vectors as tuples (the control laws' hot path; numpy's
    per-call overhead dominates on 3-vectors).

    The two products with A(dq) stay numpy's (BLAS, fused multiply-adds): written out in
    Python they would differ in the last bit, and the results must stay bit for bit those of
    the matrix form.
    """
    w1, x1, y1, z1 = Q._floats(q)
    w2, x2, y2, z2 = Q._floats(q_d)
    x2, y2, z2 = -x2, -y2, -z2                   # q_d^-1 = conj(q_d)
    # dq = q (x) q_d^-1, the paper product of quaternion.qmul
    w = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    x = w1 * x2 + w2 * x1 - (y1 * z2 - z1 * y2)
    y = w1 * y2 + w2 * y1 - (z1 * x2 - x1 * z2)
    z = w1 * z2 + w2 * z1 - (x1 * y2 - y1 * x2)
    sigma = sgn(w)
    # A(dq) of quaternion.attitude_matrix
    d = w * w - x * x - y * y - z * z
    A = np.array([[d + 2.0 * x * x, 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)],
                  [2.0 * (x * y - w * z), d + 2.0 * y * y, 2.0 * (y * z + w * x)],
                  [2.0 * (x * z + w * y), 2.0 * (y * z - w * x), d + 2.0 * z * z]])
    b0, b1, b2 = (A @ omega_d).tolist()          # A(dq) omega_d
    o0, o1, o2 = Q._floats(omega)
    e0, e1, e2 = o0 - b0, o1 - b1, o2 - b2       # d_omega
    ls = lam * sigma
    s = (e0 + ls * x, e1 + ls * y, e2 + ls * z)
    a0, a1, a2 = (A @ omega_dot_d).tolist()
    # A(dq) omega_dot_d - d_omega x A(dq) omega_d
    f0 = a0 - (e1 * b2 - e2 * b1)
    f1 = a1 - (e2 * b0 - e0 * b2)
    f2 = a2 - (e0 * b1 - e1 * b0)
    c = 0.5 * lam * sigma
    # - (lambda sigma / 2) (eta d_omega - d_omega x eps)
    eq = (f0 - c * (w * e0 - (e1 * z - e2 * y)),
          f1 - c * (w * e1 - (e2 * x - e0 * z)),
          f2 - c * (w * e2 - (e0 * y - e1 * x)))
    return (w, x, y, z), sigma, (b0, b1, b2), (e0, e1, e2), s, eq, (f0, f1, f2)


def surface_4d(q, omega, q_d, omega_d, lam):
    """The paper's 4-D surface s_bar of Eq. 17 (for tests and telemetry)."""
    dq = error_quaternion(q, q_d)
    q_A = np.array([-lam, 0.0, 0.0, 0.0])
    q_i = dq - sgn(dq[0]) * Q.IDENTITY
    return Q.qmul(Q.vec(omega), dq) - Q.qmul(dq, Q.vec(omega_d)) - Q.qmul(q_A, q_i)


def omega_dot_eq_paper(q, omega, q_d, omega_d, omega_dot_d, lam):
    """The paper's Eq. 24 with erratum E5 applied (the dot restored on omega_d in dq (x) ...).

    Vector part of ``[-w (x) dq_dot + dq_dot (x) w_d + dq (x) w_dot_d + q_A (x) dq_dot]
    (x) dq^-1``, from setting d s_bar/dt = 0 with dq_dot = 1/2 (w (x) dq - dq (x) w_d). It agrees
    with :func:`tracking_error`'s exact ``omega_dot_eq`` to O(|eps|^3) near the surface
    (docs/model.md, section Equivalent acceleration); kept as a documented, tested alternative.
    """
    dq = error_quaternion(q, q_d)
    wb = Q.vec(omega)
    wdb = Q.vec(omega_d)
    q_A = np.array([-lam, 0.0, 0.0, 0.0])
    dq_dot = 0.5 * (Q.qmul(wb, dq) - Q.qmul(dq, wdb))
    bracket = (-Q.qmul(wb, dq_dot) + Q.qmul(dq_dot, wdb) + Q.qmul(dq, Q.vec(omega_dot_d))
               + Q.qmul(q_A, dq_dot))
    return Q.qmul(bracket, Q.conj(dq))[1:]


def euler_errors_321(q, q_d):
    """(roll, pitch, yaw) errors phi - phi_d, theta - theta_d, psi - psi_d, wrapped to +-pi, rad.

    docs/model.md, section Error metrics: the suite's reading of the paper's Table 1.
    """
    y, p, r = Q.to_euler_321(q)
    yd, pd, rd = Q.to_euler_321(q_d)
    return np.array([_wrap_float(r - rd), _wrap_float(p - pd), _wrap_float(y - yd)])


def _wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _wrap_float(a):
    """:func:`_wrap` of a Python float (Python's % and numpy's remainder agree bit for bit)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi
