"""The plant against conservation laws, the motor's analytic step response, a numpy reference
and independent torque formulas.
"""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from testbed_common import quaternion as Q
from sim_plant.disturbances import GravityOffsetTorque, HarmonicTorque, NoTorque, SumOfTorques
from sim_plant.dynamics import (derivative_reference, from_flat, momentum_body,
                                normalize_flat, PlantParams, PlantState, to_flat)
from sim_plant.integrator import rk4_zoh
from sim_plant.plant import Plant

J6 = np.array([[0.4, -0.0016, 0.0174], [-0.0016, 3.3033, 0.0088], [0.0174, 0.0088, 3.3687]])
SEC6 = PlantParams(J=J6, J_w=np.full(3, 0.00172), T_m=np.full(3, 5.9935),
                   K_G=np.full(3, 28.053), e_max=40.0)


def spinning_state(seed=1):
    rng = np.random.default_rng(seed)
    return PlantState(q=Q.normalize(rng.normal(size=4)), omega=rng.normal(scale=0.3, size=3),
                      Omega=rng.normal(scale=200.0, size=3))


def inertial_momentum(params, state):
    return Q.attitude_matrix(state.q).T @ momentum_body(params, state)


def kinetic_energy(params, s):
    J_b = params.J_b
    return 0.5 * s.omega @ J_b @ s.omega + 0.5 * np.sum(params.J_w * (s.omega + s.Omega) ** 2)


@pytest.mark.parametrize('damping', ['relative', 'absolute'])
def test_inertial_momentum_conserved_under_arbitrary_voltages(damping):
    params = PlantParams(J=J6, J_w=SEC6.J_w, T_m=SEC6.T_m, K_G=SEC6.K_G, damping=damping)
    plant = Plant(params, spinning_state(), period_s=0.01, substeps=5)
    H0 = inertial_momentum(params, plant.state)
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(2000):                       # 20 s
        plant.step(rng.uniform(-40, 40, size=3))
        worst = max(worst, np.linalg.norm(inertial_momentum(params, plant.state) - H0))
    assert worst / np.linalg.norm(H0) < 1e-9


def test_energy_changes_by_the_motor_work_only():
    # dKE/dt = u . Omega (internal torque u at relative speed Omega), no external torque.
    plant = Plant(SEC6, spinning_state(3), period_s=0.001, substeps=1)
    e = np.array([12.0, -30.0, 5.0])
    work = 0.0
    KE0 = kinetic_energy(SEC6, plant.state)
    for _ in range(2000):
        s0 = plant.state
        u0 = plant.wheel_torque(e) @ s0.Omega
        plant.step(e)
        u1 = plant.wheel_torque(e) @ plant.state.Omega
        work += 0.5 * (u0 + u1) * 0.001
    assert kinetic_energy(SEC6, plant.state) - KE0 == pytest.approx(work, rel=1e-6)


def test_motor_step_response_eq30():
    # A body so heavy that it does not move: J_w Omega_dot + J_w/T_m Omega = J_w K_G/T_m e_a,
    # so Omega(t) = K_G e (1 - exp(-t/T_m)) (paper Eq. 30).
    params = PlantParams(J=np.eye(3) * 1e9, J_w=np.array([0.002, 0.003, 0.004]),
                         T_m=np.array([2.0, 5.0, 8.0]), K_G=np.array([20.0, 28.0, 35.0]))
    plant = Plant(params, PlantState(Q.IDENTITY.copy(), np.zeros(3), np.zeros(3)), 0.01, 5)
    e = np.array([10.0, -20.0, 30.0])
    for _ in range(300):
        plant.step(e)
    expected = params.K_G * e * (1.0 - np.exp(-3.0 / params.T_m))
    np.testing.assert_allclose(plant.state.Omega, expected, rtol=1e-6)


def test_fast_stepper_matches_the_numpy_reference():
    dist = SumOfTorques([HarmonicTorque((0.03, 0.03, -0.03), 0.03, (0, -math.pi / 2, 0)),
                         GravityOffsetTorque(20.0, (0.001, -0.002, 0.003))])

    def rhs(x, e, tau):
        dq, dw, dW = derivative_reference(SEC6, from_flat(x), e, tau)
        return list(dq) + list(dw) + list(dW)

    plant = Plant(SEC6, spinning_state(5), 0.01, 5, disturbance=dist)
    x = to_flat(plant.state)
    rng = np.random.default_rng(2)
    for k in range(200):
        e = tuple(rng.uniform(-40, 40, 3))
        x = rk4_zoh(rhs, x, e, k * 0.01, 0.01, 5, dist, normalize_flat)
        plant.step(e)
        np.testing.assert_allclose(plant.flat, x, rtol=1e-12, atol=1e-12)


def test_substep_convergence():
    def final_q(substeps):
        plant = Plant(SEC6, spinning_state(4), 0.01, substeps,
                      disturbance=HarmonicTorque((0.03, 0.03, -0.03), 0.03))
        rng = np.random.default_rng(11)
        for _ in range(500):
            plant.step(rng.uniform(-40, 40, 3))
        return plant.state.q
    assert np.abs(final_q(5) - final_q(20)).max() < 1e-8


def test_voltage_is_clipped_to_the_limit():
    p = Plant(SEC6, PlantState(Q.IDENTITY.copy(), np.zeros(3), np.zeros(3)))
    p.step([100.0, -100.0, 5.0])
    assert p.last_e_a == (40.0, -40.0, 5.0)


def test_paper_harmonic_torque_by_hand():
    tau = HarmonicTorque((0.03, 0.03, -0.03), 0.03, (0.0, -math.pi / 2, 0.0))
    np.testing.assert_allclose(tau(0.0, None), (0.03, 0.0, -0.03), atol=1e-15)
    t = 10.0
    np.testing.assert_allclose(tau(t, None), (0.03 * math.cos(0.3), 0.03 * math.sin(0.3),
                                              -0.03 * math.cos(0.3)), atol=1e-15)
    assert NoTorque()(1.0, None) == (0.0, 0.0, 0.0)


def test_gravity_offset_torque_against_scipy():
    q = Q.from_euler_321(0.4, 0.3, -0.2)
    r = np.array([0.002, -0.001, -0.004])
    m, g = 15.0, 9.81
    g_body = Rotation.from_quat(Q.to_xyzw(q)).inv().apply([0.0, 0.0, -g])
    np.testing.assert_allclose(GravityOffsetTorque(m, r, g)(0.0, q), np.cross(r, m * g_body),
                               atol=1e-15)
    # level table, CoM straight below the pivot: no torque (stable pendulum equilibrium)
    assert np.allclose(GravityOffsetTorque(m, (0, 0, -0.01), g)(0.0, Q.IDENTITY), 0.0)
