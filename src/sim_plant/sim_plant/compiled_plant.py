"""The plant's integration kernel, compiled with numba.

One control period of RK4 with zero-order-hold voltages for the equations of
:func:`sim_plant.dynamics.derivative_reference` (the readable numpy statement, which the tests
integrate independently and compare with this kernel). Compiled, the 20 right-hand-side
evaluations of a period cost a small fraction of what they cost in interpreted Python, which is
what lets a 100 s scenario run in well under a second, the ``scenario.fig6_in_process`` target
(bench/bench_scenario.py). numba caches the compiled code on disk, so only the first run on a
machine pays the compilation (a few seconds).

Disturbances enter in two parts: the torques of the time-only disturbances, evaluated by the
caller at the 2n+1 distinct stage times of the period, and the first moment ``M = m g r_cm`` of a
centre-of-mass offset, whose gravity torque ``tau = r_cm x (m g_B) = A(q) e_z x M`` is evaluated
inside at each stage attitude.
"""
import math

import numba
import numpy as np

#: Layout of the parameter vector P.
J_SLICE, JB_INV_SLICE, JW_SLICE, CE_SLICE, CD_SLICE, ABSOLUTE_INDEX = (
    slice(0, 9), slice(9, 18), slice(18, 21), slice(21, 24), slice(24, 27), 27)
N_PARAMS = 28


def pack_params(params):
    """The float64 parameter vector P of a :class:`~sim_plant.dynamics.PlantParams`."""
    P = np.zeros(N_PARAMS)
    P[J_SLICE] = np.asarray(params.J, dtype=float).ravel()
    P[JB_INV_SLICE] = np.linalg.inv(params.J_b).ravel()
    P[JW_SLICE] = params.J_w
    P[CE_SLICE] = params.c_e
    P[CD_SLICE] = params.c_d
    P[ABSOLUTE_INDEX] = 1.0 if params.damping == 'absolute' else 0.0
    return P


@numba.njit(cache=True)
def _rhs(x, e, tau, M, P, out):
    qw, qx, qy, qz = x[0], x[1], x[2], x[3]
    wx, wy, wz, Wx, Wy, Wz = x[4], x[5], x[6], x[7], x[8], x[9]
    # gravity torque of the CoM offset: a3 x M, a3 = A(q) e_z (third column of A)
    a0 = 2.0 * (qx * qz - qw * qy)
    a1 = 2.0 * (qy * qz + qw * qx)
    a2 = qw * qw - qx * qx - qy * qy + qz * qz
    t0 = tau[0] + a1 * M[2] - a2 * M[1]
    t1 = tau[1] + a2 * M[0] - a0 * M[2]
    t2 = tau[2] + a0 * M[1] - a1 * M[0]
    ab = P[27]
    # u = c_e e_a - c_d Omega_rel: torque on the wheels
    u0 = P[21] * e[0] - P[24] * (Wx + ab * wx)
    u1 = P[22] * e[1] - P[25] * (Wy + ab * wy)
    u2 = P[23] * e[2] - P[26] * (Wz + ab * wz)
    # H = J omega + J_w Omega; J_b omega_dot = H x omega - u + tau
    H0 = P[0] * wx + P[1] * wy + P[2] * wz + P[18] * Wx
    H1 = P[3] * wx + P[4] * wy + P[5] * wz + P[19] * Wy
    H2 = P[6] * wx + P[7] * wy + P[8] * wz + P[20] * Wz
    b0 = H1 * wz - H2 * wy - u0 + t0
    b1 = H2 * wx - H0 * wz - u1 + t1
    b2 = H0 * wy - H1 * wx - u2 + t2
    dw0 = P[9] * b0 + P[10] * b1 + P[11] * b2
    dw1 = P[12] * b0 + P[13] * b1 + P[14] * b2
    dw2 = P[15] * b0 + P[16] * b1 + P[17] * b2
    # q_dot = 1/2 [0, omega] (x) q, paper product (minus cross term)
    out[0] = -0.5 * (wx * qx + wy * qy + wz * qz)
    out[1] = 0.5 * (qw * wx - wy * qz + wz * qy)
    out[2] = 0.5 * (qw * wy - wz * qx + wx * qz)
    out[3] = 0.5 * (qw * wz - wx * qy + wy * qx)
    out[4] = dw0
    out[5] = dw1
    out[6] = dw2
    # Omega_dot = u / J_w - omega_dot
    out[7] = u0 / P[18] - dw0
    out[8] = u1 / P[19] - dw1
    out[9] = u2 / P[20] - dw2


@numba.njit(cache=True)
def rk4_period(x, e, taus, M, P, h, substeps):
    """Advance x (10,) in place by ``substeps`` RK4 steps of length h (s).

    ``taus`` (2 substeps + 1, 3): time-only torques at t0 + j h/2; ``M`` (3,): m g r_cm, N m.
    The quaternion is renormalised after each sub-step.
    """
    k1 = np.empty(10)
    k2 = np.empty(10)
    k3 = np.empty(10)
    k4 = np.empty(10)
    s = np.empty(10)
    for k in range(substeps):
        _rhs(x, e, taus[2 * k], M, P, k1)
        for i in range(10):
            s[i] = x[i] + 0.5 * h * k1[i]
        _rhs(s, e, taus[2 * k + 1], M, P, k2)
        for i in range(10):
            s[i] = x[i] + 0.5 * h * k2[i]
        _rhs(s, e, taus[2 * k + 1], M, P, k3)
        for i in range(10):
            s[i] = x[i] + h * k3[i]
        _rhs(s, e, taus[2 * k + 2], M, P, k4)
        for i in range(10):
            x[i] += (h / 6.0) * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        n = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3])
        for i in range(4):
            x[i] /= n
