"""The per-period hot paths against independent statements (bench/bench_hotpath.py):

* the tracking error and the sliding-mode law on their fast paths (error_kinematics on floats,
  the compiled law; the compiled law equals its interpreted path bit for bit, test_law_kernel.py)
  against scipy's rotations, finite differences of the true motion, the motor model of the plant
  and the documented formulas of docs/model.md in matrix form, to round-off.

The GY-80 model is checked against its datasheets in src/sim_plant/test/test_sensors.py, the
plant's serialized messages in src/testbed_bringup/test/test_conversions.py.
"""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from testbed_common import quaternion as Q
from attitude_control import trajectories as T
from attitude_control.error_kinematics import (euler_errors_321, omega_dot_eq_paper,
                                               tracking_error)
from attitude_control.laws import Measurement
from attitude_control.laws.actuator import ActuatorModel
from attitude_control.laws.adaptation import (AdaptationParams, inertia_to_params,
                                              regressor_r)
from attitude_control.laws.sliding_mode import SlidingGains, SlidingModeController
from sim_plant.dynamics import derivative_reference, PlantParams, PlantState

J = np.array([[0.4, -0.0016, 0.0174], [-0.0016, 3.3033, 0.0088], [0.0174, 0.0088, 3.3687]])
J_W = np.full(3, 0.00172)
T_M, K_G = np.full(3, 5.9935), np.full(3, 28.053)


# ------------------------------------------------------------------ independent statements
def rotation(q):
    """scipy's rotation of a paper quaternion [w, x, y, z]: body -> lab, R = A(q)^T."""
    return Rotation.from_quat([q[1], q[2], q[3], q[0]])


def scipy_error(q, omega, ref, lam):
    """(s, dq up to its sign, error angle) from scipy: the paper's dq = q (x) q_d^-1 is the
    rotation R_d^-1 R, A(dq) omega_d = (R_d^-1 R)^-1 omega_d, s = d_omega + lambda sigma eps.
    """
    R_err = rotation(ref.q_d).inv() * rotation(q)
    x, y, z, w = R_err.as_quat()
    sigma = 1.0 if w >= 0.0 else -1.0
    d_omega = np.asarray(omega, dtype=float) - R_err.inv().apply(ref.omega_d)
    return d_omega + lam * sigma * np.array([x, y, z]), np.array([w, x, y, z]), \
        R_err.magnitude()


def same_up_to_sign(a, b, atol):
    return np.allclose(a, b, rtol=0, atol=atol) or np.allclose(a, -b, rtol=0, atol=atol)


def rk4(f, t, x, h):
    k1 = f(t, x)
    k2 = f(t + h / 2, x + h / 2 * k1)
    k3 = f(t + h / 2, x + h / 2 * k2)
    k4 = f(t + h, x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def random_state(rng, traj, near):
    t = rng.uniform(0, 50)
    ref = traj.reference(t)
    dq = Q.axis_angle(rng.normal(size=3), rng.uniform(0.0, 0.05 if near else 3.0))
    q = Q.qmul(dq, ref.q_d) * float(rng.choice([1.0, -1.0]))
    omega = Q.attitude_matrix(dq) @ ref.omega_d + rng.normal(scale=1e-3 if near else 0.1, size=3)
    return t, ref, q, omega, rng.normal(scale=300.0, size=3)


def make_law(kind='smc', J_hat=J, e_max=1e9, damping='relative', switching='sat',
             equivalent_acceleration='exact', compiled=True, **adapt):
    act = ActuatorModel(J_w=J_W, T_m=T_M, K_G=K_G, e_max=e_max, damping=damping)
    gains = SlidingGains(lam=1.3, K=np.array([4.0, 3.0, 5.0]), P=np.array([0.5, 0.4, 0.6]),
                         phi=0.02, switching=switching,
                         equivalent_acceleration=equivalent_acceleration)
    options = dict(Gamma=np.array([1.0, 0.01, 0.02, 1.0, 0.03, 1.0]),
                   Gamma1=np.array([20.0, 15.0, 25.0]), s_gate=math.inf,
                   freeze_on_saturation=False, min_diag_fraction=0.01)
    options.update(adapt)
    return SlidingModeController(
        kind, act, J_hat, gains, 0.01, AdaptationParams(**options) if kind != 'smc' else None,
        adapt_inertia=kind == 'adaptive_sliding', adapt_disturbance=kind != 'smc',
        compiled=compiled)


@pytest.mark.parametrize('compiled', [True, False])
def test_sliding_variable_and_error_angle_equal_scipy(compiled):
    rng = np.random.default_rng(3)
    law = make_law(compiled=compiled)
    for k in range(300):
        _, ref, q, omega, Omega = random_state(rng, T.section7_path(), near=k % 2 == 0)
        s, dq, angle = scipy_error(q, omega, ref, 1.3)
        tele = law.compute(0.0, Measurement(q, omega, Omega), ref).telemetry
        np.testing.assert_allclose(tele.s, s, rtol=0, atol=1e-12)
        assert same_up_to_sign(tele.dq, dq, 1e-12)
        assert tele.error_angle_rad == pytest.approx(angle, abs=1e-7)   # acos-free, but scipy's
        err = tracking_error(q, omega, ref.q_d, ref.omega_d, ref.omega_dot_d, 1.3)
        np.testing.assert_allclose(err.s, s, rtol=0, atol=1e-12)
        assert same_up_to_sign(err.dq, dq, 1e-12)


def test_tracking_error_accelerations_are_the_derivatives_of_the_motion():
    # a body turning with omega(t) = omega0 + alpha t (Rdot = R [omega x]) along a reference:
    # central differences of scipy's s and d_omega give alpha - omega_dot_eq and
    # alpha - omega_dot_ff
    rng = np.random.default_rng(4)
    traj, h, lam = T.section6_path(), 1e-4, 1.3
    for _ in range(40):
        t0, ref, q, omega0, _ = random_state(rng, traj, near=rng.random() < 0.5)
        alpha = rng.normal(scale=0.2, size=3)

        def rdot(t, R_flat):
            return (R_flat.reshape(3, 3) @ Q.skew(omega0 + alpha * t)).ravel()
        R0 = rotation(q).as_matrix().ravel()
        s_pm, dw_pm = [], []
        for dt in (h, -h):
            R = Rotation.from_matrix(rk4(rdot, 0.0, R0, dt).reshape(3, 3))
            x, y, z, w = R.as_quat()
            ref_t = traj.reference(t0 + dt)
            s, _, _ = scipy_error([w, x, y, z], omega0 + alpha * dt, ref_t, lam)
            s0, _, _ = scipy_error([w, x, y, z], omega0 + alpha * dt, ref_t, 0.0)
            s_pm.append(s)
            dw_pm.append(s0)                                  # lambda = 0: s = d_omega
        s_dot = (s_pm[0] - s_pm[1]) / (2 * h)
        d_omega_dot = (dw_pm[0] - dw_pm[1]) / (2 * h)
        err = tracking_error(q, omega0, ref.q_d, ref.omega_d, ref.omega_dot_d, lam)
        np.testing.assert_allclose(s_dot, alpha - err.omega_dot_eq, rtol=0, atol=2e-6)
        np.testing.assert_allclose(d_omega_dot, alpha - err.omega_dot_ff, rtol=0, atol=2e-6)


@pytest.mark.parametrize('damping', ['relative', 'absolute'])
@pytest.mark.parametrize('switching', ['sat', 'sgn'])
def test_closed_loop_sliding_dynamics_from_the_true_motion(damping, switching):
    # exact model, no clip: the plant (sim_plant's numpy model) driven by the law's held
    # voltages moves so that J_b s_dot = -K s - P sat(s/phi) (or sgn), with s_dot from central
    # differences of scipy's s along that motion
    plant = PlantParams(J=J, J_w=J_W, T_m=T_M, K_G=K_G, e_max=1e9, damping=damping)
    law = make_law(damping=damping, switching=switching)
    rng = np.random.default_rng(5)
    traj, h = T.section6_path(), 1e-4
    for k in range(20):
        t0, ref, q, omega, Omega = random_state(rng, traj, near=k % 2 == 0)
        out = law.compute(0.0, Measurement(q, omega, Omega), ref)

        def f(t, x):
            return np.concatenate(derivative_reference(
                plant, PlantState(x[0:4], x[4:7], x[7:10]), out.e_a, np.zeros(3)))
        x0 = np.concatenate([q, omega, Omega])
        s_pm = []
        for dt in (h, -h):
            x = rk4(f, 0.0, x0, dt)
            s_pm.append(scipy_error(x[0:4], x[4:7], traj.reference(t0 + dt), 1.3)[0])
        s_dot = (s_pm[0] - s_pm[1]) / (2 * h)
        s = scipy_error(q, omega, ref, 1.3)[0]
        g = law.gains
        switched = np.sign(s) + (s == 0.0) if switching == 'sgn' else np.clip(s / g.phi, -1, 1)
        np.testing.assert_allclose(plant.J_b @ s_dot, -g.K * s - g.P * switched,
                                   rtol=0, atol=2e-6)


@pytest.mark.parametrize('damping', ['relative', 'absolute'])
def test_voltages_invert_the_motor_model(damping):
    # with the plant's motor model (u = c_e e_a - c_d Omega_rel on the wheel, u = -T_body):
    # e_a = (T_m Omega_dot + Omega_rel) / K_G with J_w Omega_dot = -T_body; then clipped
    rng = np.random.default_rng(6)
    plant = PlantParams(J=J, J_w=J_W, T_m=T_M, K_G=K_G, e_max=1e9, damping=damping)
    for e_max in (1e9, 5.0):
        law = make_law(J_hat=3.0 * J, e_max=e_max, damping=damping)
        clipped = 0
        for k in range(200):
            _, ref, q, omega, Omega = random_state(rng, T.section6_path(), near=k % 2 == 0)
            out = law.compute(0.0, Measurement(q, omega, Omega), ref)
            T_body = out.telemetry.T_body
            W_rel = Omega + omega if damping == 'absolute' else Omega
            e = (T_M * (-T_body / J_W) + W_rel) / K_G
            np.testing.assert_allclose(out.e_a, np.clip(e, -e_max, e_max), rtol=1e-12,
                                       atol=1e-12)
            np.testing.assert_array_equal(out.telemetry.saturated, np.abs(e) > e_max)
            if e_max > 1e8:
                u = plant.c_e * out.e_a - plant.c_d * W_rel
                np.testing.assert_allclose(u, -T_body, rtol=1e-12, atol=1e-12)
            clipped += bool(out.telemetry.saturated.any())
        assert (clipped > 0) == (e_max < 1e8)


@pytest.mark.parametrize('equivalent_acceleration', ['exact', 'paper'])
def test_body_torque_is_the_documented_law(equivalent_acceleration):
    # T_body = -(J_hat omega + J_w Omega) x omega + J_hat_b omega_dot_eq - K s - P sat(s/phi)
    #          - tau_hat, in matrix form with error_kinematics' omega_dot_eq
    rng = np.random.default_rng(7)
    A = rng.normal(size=(3, 3))
    J_hat = 2.0 * J + 0.01 * (A + A.T)
    law = make_law('smc_disturbance', J_hat=J_hat, s_gate=0.0,            # gate shut
                   equivalent_acceleration=equivalent_acceleration)
    g = law.gains
    for k in range(200):
        _, ref, q, omega, Omega = random_state(rng, T.section7_path(), near=k % 2 == 0)
        tau_hat = rng.normal(scale=0.05, size=3)
        law.estimators.tau_hat = tau_hat
        out = law.compute(0.0, Measurement(q, omega, Omega), ref)
        err = tracking_error(q, omega, ref.q_d, ref.omega_d, ref.omega_dot_d, g.lam)
        w_dot_eq = err.omega_dot_eq if equivalent_acceleration == 'exact' else \
            omega_dot_eq_paper(q, omega, ref.q_d, ref.omega_d, ref.omega_dot_d, g.lam)
        T_body = (-np.cross(J_hat @ omega + J_W * Omega, omega)
                  + (J_hat - np.diag(J_W)) @ w_dot_eq - g.K * err.s
                  - g.P * np.clip(err.s / g.phi, -1.0, 1.0) - tau_hat)
        scale = 1.0 + np.abs(np.cross(J_hat @ omega + J_W * Omega, omega))
        np.testing.assert_allclose(out.telemetry.T_body / scale, T_body / scale, rtol=0,
                                   atol=1e-12)


@pytest.mark.parametrize('decorrelated', [False, True])
def test_estimator_step_is_the_update_law(decorrelated):
    # a_hat += dt Gamma Y^T s with Y = -[omega x] Y_r(omega) - Y_r(omega_dot_eq) (matrix form),
    # tau_hat += dt Gamma1 s; with the decorrelated option Y is the previous period's
    rng = np.random.default_rng(8)
    law = make_law('adaptive_sliding', decorrelated_regressor=decorrelated)
    est, dt = law.estimators, law.period_s
    Gamma, Gamma1 = est.params.Gamma, est.params.Gamma1
    Y_prev, updated = None, 0
    for k in range(100):
        _, ref, q, omega, Omega = random_state(rng, T.section6_path(), near=True)
        err = tracking_error(q, omega, ref.q_d, ref.omega_d, ref.omega_dot_d, law.gains.lam)
        Y = -Q.skew(omega) @ regressor_r(omega) - regressor_r(err.omega_dot_eq)
        a0, tau0 = est.a_hat.copy(), est.tau_hat.copy()
        out = law.compute(0.0, Measurement(q, omega, Omega), ref)
        Y_used = Y_prev if decorrelated else Y
        Y_prev = Y
        assert out.telemetry.adapting is (Y_used is not None)
        if Y_used is None:
            np.testing.assert_array_equal(est.a_hat, a0)
            continue
        updated += 1
        # (to the rounding of a_hat + increment: a few units in the last place of a_hat)
        np.testing.assert_allclose(est.a_hat - a0, dt * Gamma * (Y_used.T @ err.s), rtol=1e-9,
                                   atol=4 * np.spacing(np.max(np.abs(a0))))
        np.testing.assert_allclose(est.tau_hat - tau0, dt * Gamma1 * err.s, rtol=1e-9,
                                   atol=4 * np.spacing(np.max(np.abs(tau0)) + 1e-300))
        np.testing.assert_array_equal(est.J_hat, est.J_hat.T)
        np.testing.assert_array_equal(inertia_to_params(est.J_hat), est.a_hat)
    assert updated >= 99


def test_the_inertia_estimate_stays_physical():
    # a huge gain on random states: the set projection acts, and J_hat - diag(J_w) stays
    # symmetric positive definite with diag(J_hat_b) >= min_diag_fraction x its initial guess
    rng = np.random.default_rng(9)
    law = make_law('adaptive_sliding', J_hat=10.0 * J, Gamma=np.full(6, 1e7),
                   min_diag_fraction=0.3)
    est = law.estimators
    floor = 0.3 * (10.0 * np.diag(J) - J_W)
    for k in range(300):
        _, ref, q, omega, Omega = random_state(rng, T.section6_path(), near=k % 3 != 0)
        law.compute(0.0, Measurement(q, omega, Omega), ref)
        J_b = est.J_hat - np.diag(J_W)
        np.testing.assert_array_equal(J_b, J_b.T)
        assert np.linalg.eigvalsh(J_b)[0] > 0.0
        assert np.all(np.diag(J_b) >= floor * (1 - 1e-12))
    assert est.updates_refused > 0


def test_the_diagonal_floor_holds():
    # at rest on q_d with a body rate -c about x while the reference accelerates at -alpha:
    # s = (-c, 0, 0), omega_dot_eq = (-alpha + lambda c / 2, 0, 0), (Y^T s)_0 =
    # (-alpha + lambda c / 2) c < 0, so J11_hat falls by dt Gamma_0 times that each period
    # until diag(J_hat_b)_0 reaches its floor, and stays there
    law = make_law('adaptive_sliding', J_hat=10.0 * J, Gamma=np.full(6, 1e3),
                   min_diag_fraction=0.3)
    est, lam, c, alpha = law.estimators, law.gains.lam, 0.01, 1.0
    floor = 0.3 * (10.0 * J[0, 0] - J_W[0])
    ref = T.Reference(Q.IDENTITY.copy(), np.zeros(3), np.array([-alpha, 0.0, 0.0]))
    meas = Measurement(Q.IDENTITY.copy(), np.array([-c, 0.0, 0.0]), np.zeros(3))
    step = law.period_s * 1e3 * (-alpha + lam * c / 2) * c
    J11 = [est.J_hat[0, 0]]
    for _ in range(60):
        law.compute(0.0, meas, ref)
        J11.append(est.J_hat[0, 0])
    J11 = np.array(J11)
    free = J11[1:] - J_W[0] > floor * (1 + 1e-9)
    np.testing.assert_allclose(np.diff(J11)[free], step, rtol=1e-6)
    assert 10 < free.sum() < 60
    np.testing.assert_allclose(J11[-5:] - J_W[0], floor, rtol=1e-12)


def test_euler_errors_are_the_wrapped_angle_differences():
    rng = np.random.default_rng(2)
    for _ in range(300):
        _, ref, q, _, _ = random_state(rng, T.section7_path(), near=False)
        y, p, r = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_euler('ZYX')
        yd, pd, rd = Rotation.from_quat([ref.q_d[1], ref.q_d[2], ref.q_d[3],
                                         ref.q_d[0]]).as_euler('ZYX')
        want = (np.array([r - rd, p - pd, y - yd]) + np.pi) % (2.0 * np.pi) - np.pi
        got = euler_errors_321(q, ref.q_d)
        np.testing.assert_allclose(np.abs(np.angle(np.exp(1j * (got - want)))), 0.0,
                                   atol=1e-9)
