"""Control laws against the closed-loop identities they are built on (docs/model.md, sections
Control laws and Adaptation law), with the true plant's derivative computed independently by
the numpy reference model.
"""
import numpy as np
import pytest

from testbed_common import quaternion as Q
from attitude_control import trajectories as T
from attitude_control.error_kinematics import tracking_error
from attitude_control.laws import Measurement
from attitude_control.laws.actuator import ActuatorModel
from attitude_control.laws.adaptation import (AdaptationParams, inertia_to_params, regressor,
                                              regressor_r)
from attitude_control.laws.pd import PDGains, QuaternionPDController
from attitude_control.laws.sliding_mode import SlidingGains, SlidingModeController, switching
from sim_plant.dynamics import derivative_reference, PlantParams, PlantState

J = np.array([[0.4, -0.0016, 0.0174], [-0.0016, 3.3033, 0.0088], [0.0174, 0.0088, 3.3687]])
J_W = np.full(3, 0.00172)
PLANT = PlantParams(J=J, J_w=J_W, T_m=np.full(3, 5.9935), K_G=np.full(3, 28.053), e_max=1e9)
ACT = ActuatorModel(J_w=J_W, T_m=PLANT.T_m, K_G=PLANT.K_G, e_max=1e9)
GAINS = SlidingGains(lam=1.0, K=np.full(3, 4.0), P=np.full(3, 0.5), phi=0.02)
REF = T.section6_path()


def random_state(seed):
    rng = np.random.default_rng(seed)
    ref = REF.reference(rng.uniform(0, 50))
    dq = Q.axis_angle(rng.normal(size=3), rng.uniform(0.0, 1.0))
    q = Q.qmul(dq, ref.q_d)
    omega = Q.attitude_matrix(dq) @ ref.omega_d + rng.normal(scale=0.02, size=3)
    Omega = rng.normal(scale=300.0, size=3)
    return ref, PlantState(q, omega, Omega)


def s_dot(ref, state, e_a, tau_d=np.zeros(3)):
    _, w_dot, _ = derivative_reference(PLANT, state, e_a, tau_d)
    err = tracking_error(state.q, state.omega, ref.q_d, ref.omega_d, ref.omega_dot_d, 1.0)
    return w_dot - err.omega_dot_eq, err.s


@pytest.mark.parametrize('seed', range(8))
def test_exact_model_gives_the_sliding_dynamics(seed):
    # J_b s_dot = -K s - P sat(s/phi) to 1e-12 with J_hat = J, tau_hat = tau_d = 0, no clip.
    ref, state = random_state(seed)
    law = SlidingModeController('smc', ACT, J, GAINS, 0.01)
    out = law.compute(0.0, Measurement(state.q, state.omega, state.Omega), ref)
    sd, s = s_dot(ref, state, out.e_a)
    lhs = PLANT.J_b @ sd
    rhs = -GAINS.K * s - GAINS.P * switching(s, GAINS.phi, 'sat')
    np.testing.assert_allclose(lhs, rhs, atol=1e-12)


@pytest.mark.parametrize('seed', range(8))
def test_wrong_inertia_enters_through_the_regressor(seed):
    # J_b s_dot = Y a_tilde - K s - P sat(s/phi) + tau_tilde (section 6), Y of erratum E13.
    ref, state = random_state(seed)
    rng = np.random.default_rng(100 + seed)
    J_hat = J * 3.0 + np.diag([0.1, 0.2, 0.3])
    tau_d = rng.normal(scale=0.03, size=3)
    adapt = AdaptationParams(Gamma=np.ones(6), Gamma1=np.ones(3), s_gate=0.0)  # gate shut
    law = SlidingModeController('adaptive_sliding', ACT, J_hat, GAINS, 0.01, adaptation=adapt,
                                adapt_inertia=True, adapt_disturbance=True)
    law.estimators.tau_hat = rng.normal(scale=0.03, size=3)
    tau_hat = law.estimators.tau_hat.copy()
    out = law.compute(0.0, Measurement(state.q, state.omega, state.Omega), ref)
    sd, s = s_dot(ref, state, out.e_a, tau_d)
    err = tracking_error(state.q, state.omega, ref.q_d, ref.omega_d, ref.omega_dot_d, 1.0)
    a_tilde = inertia_to_params(J) - inertia_to_params(J_hat)
    Y = regressor(state.omega, err.omega_dot_eq)
    rhs = Y @ a_tilde - GAINS.K * s - GAINS.P * switching(s, GAINS.phi, 'sat') + \
        (tau_d - tau_hat)
    np.testing.assert_allclose(PLANT.J_b @ sd, rhs, atol=1e-11)


def test_regressor_definitions():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(3, 3))
    Jt = A + A.T
    a = inertia_to_params(Jt)
    v, w = rng.normal(size=3), rng.normal(size=3)
    np.testing.assert_allclose(regressor_r(v) @ a, Jt @ v, atol=1e-14)
    np.testing.assert_allclose(regressor(w, v) @ a, np.cross(Jt @ w, w) - Jt @ v, atol=1e-13)


@pytest.mark.parametrize('seed', range(5))
def test_update_laws_make_the_lyapunov_derivative_negative(seed):
    # V = 1/2 s^T J_b s + 1/2 a~^T Gamma^-1 a~ + 1/2 t~^T Gamma1^-1 t~, constant tau_d:
    # V_dot = -s^T K s - s^T P sat(s/phi) <= 0 with the corrected signs (errata E12, E15).
    ref, state = random_state(seed)
    rng = np.random.default_rng(200 + seed)
    Gamma, Gamma1 = rng.uniform(1, 10, 6), rng.uniform(1, 10, 3)
    adapt = AdaptationParams(Gamma=Gamma, Gamma1=Gamma1, s_gate=np.inf,
                             freeze_on_saturation=False, min_diag_fraction=1e-9)
    J_hat = J * 2.0
    tau_d = rng.normal(scale=0.03, size=3)
    law = SlidingModeController('adaptive_sliding', ACT, J_hat, GAINS, 1e-7, adaptation=adapt,
                                adapt_inertia=True, adapt_disturbance=True)
    a0, t0 = law.estimators.a_hat.copy(), law.estimators.tau_hat.copy()
    out = law.compute(0.0, Measurement(state.q, state.omega, state.Omega), ref)
    a_dot = (law.estimators.a_hat - a0) / 1e-7
    tau_hat_dot = (law.estimators.tau_hat - t0) / 1e-7
    sd, s = s_dot(ref, state, out.e_a, tau_d)
    a_tilde = inertia_to_params(J) - a0
    V_dot = s @ PLANT.J_b @ sd - a_tilde @ (a_dot / Gamma) - (tau_d - t0) @ (tau_hat_dot / Gamma1)
    expected = -s @ (GAINS.K * s) - s @ (GAINS.P * switching(s, GAINS.phi, 'sat'))
    assert V_dot == pytest.approx(expected, rel=1e-5, abs=1e-9)
    assert expected < 0


def test_safeguards_freeze_gate_and_projection():
    ref, state = random_state(1)
    meas = Measurement(state.q, state.omega, state.Omega)
    act = ActuatorModel(J_w=J_W, T_m=PLANT.T_m, K_G=PLANT.K_G, e_max=1e-3)  # always clipped
    adapt = AdaptationParams(Gamma=np.full(6, 1e6), Gamma1=np.ones(3), s_gate=np.inf)
    law = SlidingModeController('a', act, J, GAINS, 0.01, adapt, True, True)
    out = law.compute(0.0, meas, ref)
    assert out.telemetry.saturated.all() and not out.telemetry.adapting
    np.testing.assert_array_equal(law.estimators.a_hat, inertia_to_params(J))
    # gate: with s_gate below |s| nothing moves even when not saturated
    gated = SlidingModeController('a', ACT, J, GAINS, 0.01,
                                  AdaptationParams(np.ones(6), np.ones(3), s_gate=1e-9),
                                  True, True)
    assert not gated.compute(0.0, meas, ref).telemetry.adapting
    # projection: a huge gain drives diag(J_hat_b) down to 1 % of its initial guess at most
    proj = SlidingModeController('a', ACT, J, GAINS, 1.0,
                                 AdaptationParams(np.full(6, 1e12), np.ones(3), s_gate=np.inf,
                                                  freeze_on_saturation=False), True, True)
    for _ in range(5):
        proj.compute(0.0, meas, ref)
    diag_b = np.diag(proj.estimators.J_hat) - J_W
    assert np.all(diag_b >= 0.01 * (np.diag(J) - J_W) - 1e-15)
    proj.reset()
    np.testing.assert_array_equal(proj.estimators.J_hat, J)


def test_voltage_law_sign_erratum_e9():
    # A positive body-torque request about x must make the x wheel accelerate negatively
    # (reaction), so e_a < (J_w/T_m) Omega / c_e: at rest the voltage is negative.
    law = SlidingModeController('smc', ACT, J, GAINS, 0.01)
    ref = T.Reference(Q.IDENTITY.copy(), np.zeros(3), np.zeros(3))
    q = Q.axis_angle([1, 0, 0], -0.1)     # rotated -0.1 rad about x: needs +x torque
    out = law.compute(0.0, Measurement(q, np.zeros(3), np.zeros(3)), ref)
    assert out.telemetry.T_body[0] > 0 and out.e_a[0] < 0


def test_voltage_limit_is_never_exceeded():
    act = ActuatorModel(J_w=J_W, T_m=PLANT.T_m, K_G=PLANT.K_G, e_max=40.0)
    law = SlidingModeController('smc', act, J * 10, GAINS, 0.01)
    for seed in range(20):
        ref, state = random_state(seed)
        e = law.compute(0.0, Measurement(state.q, state.omega * 50, state.Omega), ref).e_a
        assert np.all(np.abs(e) <= 40.0)


@pytest.mark.parametrize('seed', range(5))
def test_pd_with_exact_model(seed):
    # J_b d_omega_dot = -K_p sigma eps - K_d d_omega with an exact model and no disturbance.
    ref, state = random_state(seed)
    gains = PDGains(K_p=np.array([2.0, 3.0, 4.0]), K_d=np.array([1.0, 1.5, 2.0]))
    law = QuaternionPDController('pd', ACT, J, gains, 0.01)
    out = law.compute(0.0, Measurement(state.q, state.omega, state.Omega), ref)
    _, w_dot, _ = derivative_reference(PLANT, state, out.e_a, np.zeros(3))
    err = tracking_error(state.q, state.omega, ref.q_d, ref.omega_d, ref.omega_dot_d, 1.0)
    d_omega_dot = w_dot - err.omega_dot_ff      # d/dt(omega - A(dq) omega_d)
    eps = err.sigma * err.dq[1:]
    np.testing.assert_allclose(PLANT.J_b @ d_omega_dot, -gains.K_p * eps - gains.K_d *
                               err.d_omega, atol=1e-12)


def test_decorrelated_regressor_uses_the_previous_period():
    adapt = AdaptationParams(Gamma=np.ones(6), Gamma1=np.zeros(3) + 1e-12, s_gate=np.inf,
                             freeze_on_saturation=False, min_diag_fraction=1e-9,
                             decorrelated_regressor=True)
    from attitude_control.laws.adaptation import Estimators
    est = Estimators(J * 2, J_W, adapt, adapt_disturbance=False)
    rng = np.random.default_rng(3)
    Y1, Y2 = rng.normal(size=(3, 6)), rng.normal(size=(3, 6))
    s1, s2 = rng.normal(size=3) * 1e-3, rng.normal(size=3) * 1e-3
    assert not est.update(0.01, s1, Y1, np.zeros(3, bool))       # no previous regressor yet
    a0 = est.a_hat.copy()
    assert est.update(0.01, s2, Y2, np.zeros(3, bool))
    np.testing.assert_allclose(est.a_hat - a0, 0.01 * (Y1.T @ s2), atol=1e-15)


def test_same_sample_regressor_is_biased_by_rate_noise():
    # Why the option exists: with white rate noise n, Y(omega + n) and s(omega + n) share n, so
    # the mean of Y_k^T s_k is biased by ~lambda/2 var(n) J-diagonal terms; Y_{k-1}^T s_k is not.
    rng = np.random.default_rng(0)
    ref = REF.reference(30.0)
    dq = Q.axis_angle([0.2, 0.5, -0.1], 1e-3)
    q = Q.qmul(dq, ref.q_d)
    omega0 = Q.attitude_matrix(dq) @ ref.omega_d - dq[1:]       # on the surface, s = 0
    sigma = 3.7e-3                                               # GY-80 rate noise, rad/s
    same, delayed, Y_prev = np.zeros(6), np.zeros(6), None
    n_samples = 20000
    for _ in range(n_samples):
        w = omega0 + rng.normal(scale=sigma, size=3)
        err = tracking_error(q, w, ref.q_d, ref.omega_d, ref.omega_dot_d, 1.0)
        Y = regressor(w, err.omega_dot_eq)
        same += Y.T @ err.s
        if Y_prev is not None:
            delayed += Y_prev.T @ err.s
        Y_prev = Y
    same, delayed = same / n_samples, delayed / n_samples
    bias = 0.5 * sigma ** 2                      # -Y_r(-lambda/2 n) . n on the diagonal terms
    np.testing.assert_allclose(same[[0, 3, 5]], bias, rtol=0.1)
    assert np.all(np.abs(delayed[[0, 3, 5]]) < 0.1 * bias)
