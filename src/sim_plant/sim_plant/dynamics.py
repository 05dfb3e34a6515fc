"""Rigid body with three body-axis reaction wheels on DC motors (DERIVATION.md section 2).

State ``(q, omega, Omega)``:

* ``q`` attitude quaternion (paper convention, scalar first, A(q) maps lab -> body);
* ``omega`` body angular velocity, body axes [rad/s];
* ``Omega`` wheel speeds *relative to the body* about body x, y, z [rad/s].

Model (J is the total, locked-rotor inertia; J_w the axial rotor inertias; J_b = J - J_w)::

    H      = J omega + J_w Omega                         total momentum, body axes [N m s]
    u      = c_e e_a - c_d Omega_rel                    motor torque on the wheel [N m]
    J_b omega_dot = H x omega - u + tau_d               (= paper Eq. 33)
    Omega_dot = u / J_w - omega_dot
    q_dot  = 1/2 omega_bar (x) q                        (Eq. 7)

with ``c_e = J_w K_G / T_m`` [N m/V] and ``c_d = J_w / T_m`` [N m s/rad] (Eqs. 29-30, L_a = 0).
``Omega_rel = Omega`` (back-EMF and friction act on the rotor speed relative to the stator); the
paper's Eq. 31 uses ``Omega + omega`` (erratum E8), available as ``damping='absolute'``.

The integrator's right-hand side (:func:`make_period_stepper`) is written with plain floats
rather than numpy: it is evaluated 20 times per control period (RK4, 5 sub-steps) and numpy's
per-call overhead on 3-vectors would dominate the run time (bench/bench_scenario.py). The numpy
:func:`derivative_reference` states the same equations in matrix form; the tests integrate it
with the generic :func:`sim_plant.integrator.rk4_zoh` and check the two agree.
"""
from dataclasses import dataclass
import math

import numpy as np

DAMPING_MODES = ('relative', 'absolute')


@dataclass(frozen=True)
class PlantParams:
    """Physical parameters of the testbed (SI units).

    Attributes:
        J: total (locked-rotor) inertia of body and rotors, 3x3, kg m^2.
        J_w: axial rotor inertias of the x, y, z wheels, kg m^2.
        T_m: motor time constants, s (Eq. 29).
        K_G: motor gains, rad/(s V) (Eq. 29).
        e_max: voltage limit of the drivers, V (|e_a| <= e_max).
        damping: 'relative' (back-EMF on the rotor speed relative to the body) or 'absolute'.
    """

    J: np.ndarray
    J_w: np.ndarray
    T_m: np.ndarray
    K_G: np.ndarray
    e_max: float = 40.0
    damping: str = 'relative'

    @property
    def J_b(self):
        """Inertia the body sees with free-spinning rotors, J - diag(J_w), kg m^2."""
        return np.asarray(self.J, dtype=float) - np.diag(self.J_w)

    @property
    def c_e(self):
        """Motor torque per volt, J_w K_G / T_m, N m/V."""
        return np.asarray(self.J_w) * np.asarray(self.K_G) / np.asarray(self.T_m)

    @property
    def c_d(self):
        """Motor damping (back-EMF and friction), J_w / T_m, N m s/rad."""
        return np.asarray(self.J_w) / np.asarray(self.T_m)


@dataclass
class PlantState:
    """Plant state: q (4,), omega (3,) rad/s, Omega (3,) rad/s relative to the body."""

    q: np.ndarray
    omega: np.ndarray
    Omega: np.ndarray

    def copy(self):
        """Return an independent copy."""
        return PlantState(self.q.copy(), self.omega.copy(), self.Omega.copy())


def momentum_body(params, state):
    """Total angular momentum H = J omega + J_w Omega in body axes, N m s."""
    return np.asarray(params.J) @ state.omega + np.asarray(params.J_w) * state.Omega


def derivative_reference(params, state, e_a, tau_d):
    """Matrix-form right-hand side (q_dot, omega_dot, Omega_dot); the readable statement.

    Args:
        params: :class:`PlantParams`.
        state: :class:`PlantState`.
        e_a: armature voltages (3,), V (not clipped here).
        tau_d: disturbance torque on the body (3,), body axes, N m.
    """
    from attitude_control import quaternion as Q
    q, w, W = state.q, state.omega, state.Omega
    W_rel = W + w if params.damping == 'absolute' else W
    u = params.c_e * np.asarray(e_a) - params.c_d * W_rel
    H = momentum_body(params, state)
    w_dot = np.linalg.solve(params.J_b, np.cross(H, w) - u + np.asarray(tau_d))
    W_dot = u / np.asarray(params.J_w) - w_dot
    return Q.derivative(q, w), w_dot, W_dot


def make_period_stepper(params):
    """A function advancing the flat state by one control period with RK4 and ZOH voltages.

    ``step(x, e_a, t0, period_s, substeps, disturbance) -> x_new`` where
    ``x = [qw, qx, qy, qz, wx, wy, wz, Wx, Wy, Wz]``, ``e_a`` the held voltages (V) and
    ``disturbance(t, q) -> tau`` (N m, body axes) is evaluated at the RK4 stage times. The
    quaternion is renormalised after each sub-step. The right-hand side is the one of
    :func:`derivative_reference`, written out in floats with the constants bound in a closure
    (see the module docstring for why); a disturbance with ``depends_on_attitude = False`` is
    evaluated once per distinct stage time (2 substeps + 1 per period, not 4 per substep).
    """
    J = np.asarray(params.J, dtype=float)
    B = np.linalg.inv(params.J_b)
    J00, J01, J02 = (float(v) for v in J[0])
    J10, J11, J12 = (float(v) for v in J[1])
    J20, J21, J22 = (float(v) for v in J[2])
    B00, B01, B02 = (float(v) for v in B[0])
    B10, B11, B12 = (float(v) for v in B[1])
    B20, B21, B22 = (float(v) for v in B[2])
    Jw0, Jw1, Jw2 = (float(v) for v in params.J_w)
    ce0, ce1, ce2 = (float(v) for v in params.c_e)
    cd0, cd1, cd2 = (float(v) for v in params.c_d)
    iJw0, iJw1, iJw2 = 1.0 / Jw0, 1.0 / Jw1, 1.0 / Jw2
    absolute = 1.0 if params.damping == 'absolute' else 0.0

    def f(qw, qx, qy, qz, wx, wy, wz, Wx, Wy, Wz, e0, e1, e2, tau):
        # u = c_e e_a - c_d Omega_rel (torque on the wheels)
        u0 = ce0 * e0 - cd0 * (Wx + absolute * wx)
        u1 = ce1 * e1 - cd1 * (Wy + absolute * wy)
        u2 = ce2 * e2 - cd2 * (Wz + absolute * wz)
        # H = J omega + J_w Omega;  b = H x omega - u + tau_d;  omega_dot = J_b^-1 b
        H0 = J00 * wx + J01 * wy + J02 * wz + Jw0 * Wx
        H1 = J10 * wx + J11 * wy + J12 * wz + Jw1 * Wy
        H2 = J20 * wx + J21 * wy + J22 * wz + Jw2 * Wz
        b0 = H1 * wz - H2 * wy - u0 + tau[0]
        b1 = H2 * wx - H0 * wz - u1 + tau[1]
        b2 = H0 * wy - H1 * wx - u2 + tau[2]
        dw0 = B00 * b0 + B01 * b1 + B02 * b2
        dw1 = B10 * b0 + B11 * b1 + B12 * b2
        dw2 = B20 * b0 + B21 * b1 + B22 * b2
        # q_dot = 1/2 [0, omega] (x) q with the paper's product (minus cross term);
        # Omega_dot = u / J_w - omega_dot
        return (-0.5 * (wx * qx + wy * qy + wz * qz),
                0.5 * (qw * wx - wy * qz + wz * qy),
                0.5 * (qw * wy - wz * qx + wx * qz),
                0.5 * (qw * wz - wx * qy + wy * qx),
                dw0, dw1, dw2, u0 * iJw0 - dw0, u1 * iJw1 - dw1, u2 * iJw2 - dw2)

    def step(x, e_a, t0, period_s, substeps, disturbance):
        h = period_s / substeps
        hh = 0.5 * h
        h6 = h / 6.0
        e0, e1, e2 = e_a
        qw, qx, qy, qz, wx, wy, wz, Wx, Wy, Wz = x
        time_only = not getattr(disturbance, 'depends_on_attitude', True)
        if time_only:
            taus = [disturbance(t0 + j * hh, None) for j in range(2 * substeps + 1)]
        for k in range(substeps):
            t = t0 + k * h
            q = (qw, qx, qy, qz)
            a = f(qw, qx, qy, qz, wx, wy, wz, Wx, Wy, Wz, e0, e1, e2,
                  taus[2 * k] if time_only else disturbance(t, q))
            s = (qw + hh * a[0], qx + hh * a[1], qy + hh * a[2], qz + hh * a[3],
                 wx + hh * a[4], wy + hh * a[5], wz + hh * a[6],
                 Wx + hh * a[7], Wy + hh * a[8], Wz + hh * a[9])
            b = f(*s, e0, e1, e2, taus[2 * k + 1] if time_only else disturbance(t + hh, s[0:4]))
            s = (qw + hh * b[0], qx + hh * b[1], qy + hh * b[2], qz + hh * b[3],
                 wx + hh * b[4], wy + hh * b[5], wz + hh * b[6],
                 Wx + hh * b[7], Wy + hh * b[8], Wz + hh * b[9])
            c = f(*s, e0, e1, e2, taus[2 * k + 1] if time_only else disturbance(t + hh, s[0:4]))
            s = (qw + h * c[0], qx + h * c[1], qy + h * c[2], qz + h * c[3],
                 wx + h * c[4], wy + h * c[5], wz + h * c[6],
                 Wx + h * c[7], Wy + h * c[8], Wz + h * c[9])
            d = f(*s, e0, e1, e2, taus[2 * k + 2] if time_only else disturbance(t + h, s[0:4]))
            qw += h6 * (a[0] + 2.0 * (b[0] + c[0]) + d[0])
            qx += h6 * (a[1] + 2.0 * (b[1] + c[1]) + d[1])
            qy += h6 * (a[2] + 2.0 * (b[2] + c[2]) + d[2])
            qz += h6 * (a[3] + 2.0 * (b[3] + c[3]) + d[3])
            wx += h6 * (a[4] + 2.0 * (b[4] + c[4]) + d[4])
            wy += h6 * (a[5] + 2.0 * (b[5] + c[5]) + d[5])
            wz += h6 * (a[6] + 2.0 * (b[6] + c[6]) + d[6])
            Wx += h6 * (a[7] + 2.0 * (b[7] + c[7]) + d[7])
            Wy += h6 * (a[8] + 2.0 * (b[8] + c[8]) + d[8])
            Wz += h6 * (a[9] + 2.0 * (b[9] + c[9]) + d[9])
            n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            qw *= n
            qx *= n
            qy *= n
            qz *= n
        return [qw, qx, qy, qz, wx, wy, wz, Wx, Wy, Wz]

    return step


def to_flat(state):
    """Flat list [q, omega, Omega] of a :class:`PlantState`."""
    return [float(v) for v in state.q] + [float(v) for v in state.omega] + \
        [float(v) for v in state.Omega]


def from_flat(x):
    """:class:`PlantState` of a flat list."""
    return PlantState(np.array(x[0:4]), np.array(x[4:7]), np.array(x[7:10]))


def normalize_flat(x):
    """Renormalise the quaternion part of a flat state in place."""
    n = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3])
    x[0] /= n
    x[1] /= n
    x[2] /= n
    x[3] /= n
