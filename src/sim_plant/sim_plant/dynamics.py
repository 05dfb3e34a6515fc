"""Rigid body with three body-axis reaction wheels on DC motors (docs/model.md, section Plant).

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

:func:`derivative_reference` states the equations in matrix form (numpy); the integrator runs
them compiled (:mod:`sim_plant.compiled_plant`, numba) because in interpreted Python the 20
right-hand-side evaluations of RK4 with 5 sub-steps would dominate the control period
(bench/bench_scenario.py measures both). The tests integrate the reference with the generic
:func:`sim_plant.integrator.rk4_zoh` and check that the two agree.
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
    from testbed_common import quaternion as Q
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
    ``disturbance(t, q) -> tau`` (N m, body axes) is evaluated at the RK4 stage times; q is
    renormalised after each sub-step. The equations are those of :func:`derivative_reference`,
    run by the compiled kernel of :mod:`sim_plant.compiled_plant` when the disturbance can be
    split into time-only torques plus a centre-of-mass gravity torque (all built-in ones can),
    and by the generic :func:`sim_plant.integrator.rk4_zoh` on the numpy reference otherwise.
    """
    from . import compiled_plant as kernel
    from .integrator import rk4_zoh
    P = kernel.pack_params(params)
    # load (or, the first time on a machine, compile: seconds) the kernel now, not in the first
    # period of a run: a lockstep plant that compiles there lets the controller's first
    # periods pass unmatched (same argument types as step() below)
    kernel.rk4_period(np.array([1.0] + [0.0] * 9), np.zeros(3), np.zeros((3, 3)), np.zeros(3),
                      P, 0.01, 1)

    def reference_rhs(x, e, tau):
        dq, dw, dW = derivative_reference(params, from_flat(x), e, tau)
        return list(dq) + list(dw) + list(dW)

    stage_offsets = {}      # (period_s, substeps) -> the stage times minus t0, s

    def step(x, e_a, t0, period_s, substeps, disturbance):
        split = getattr(disturbance, 'split', None)
        parts = split() if split is not None else None
        if parts is None:
            return rk4_zoh(reference_rhs, x, e_a, t0, period_s, substeps, disturbance,
                           normalize_flat)
        time_part, M = parts
        offsets = stage_offsets.get((period_s, substeps))
        if offsets is None:
            hh = 0.5 * period_s / substeps
            offsets = stage_offsets[(period_s, substeps)] = hh * np.arange(2 * substeps + 1)
        taus = time_part(t0 + offsets)
        xa = np.array(x, dtype=float)
        kernel.rk4_period(xa, np.asarray(e_a, dtype=float), taus, M, P,
                          period_s / substeps, substeps)
        return xa.tolist()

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
