"""Error kinematics and the sliding variable (docs/model.md, sections Error kinematics and
Sliding surface) against independent numerical derivatives and the paper's 4-D surface.
"""
import numpy as np
import pytest

from testbed_common import quaternion as Q
from attitude_control import trajectories as T
from attitude_control.error_kinematics import (error_quaternion, omega_dot_eq_paper,
                                               surface_4d, tracking_error)

LAM = 1.0
BODY = T.EulerHarmonic321(T.Harmonic(0.4, 0.3, 0.2), T.Harmonic(0.7, 0.21, 1.0, 0.1),
                          T.Harmonic(-0.5, 0.17, 0.4))
DESIRED = T.section6_path()


def states(t):
    b, d = BODY.reference(t), DESIRED.reference(t)
    return b.q_d, b.omega_d, b.omega_dot_d, d


@pytest.mark.parametrize('t', [0.5, 4.0, 9.0, 17.0])
def test_key_identity_of_the_4d_surface(t):
    q, w, _, d = states(t)
    err = tracking_error(q, w, d.q_d, d.omega_d, d.omega_dot_d, LAM)
    S = Q.qmul(surface_4d(q, w, d.q_d, d.omega_d, LAM), Q.conj(err.dq))
    eta = err.dq[0]
    assert S[0] == pytest.approx(LAM * (1.0 - abs(eta)), abs=1e-12)
    np.testing.assert_allclose(S[1:], err.s, atol=1e-12)
    # dq . s_bar = lambda (1 - |eta|): the 4-D surface is unreachable (erratum E4)
    assert err.dq @ surface_4d(q, w, d.q_d, d.omega_d, LAM) == pytest.approx(
        LAM * (1.0 - abs(eta)), abs=1e-12)


@pytest.mark.parametrize('t', [0.5, 4.0, 9.0, 17.0])
def test_error_kinematics_eq11(t):
    q, w, _, d = states(t)
    h = 1e-6
    dq = error_quaternion(q, d.q_d)
    qp, _, _, dp = states(t + h)
    qm, _, _, dm = states(t - h)
    num = (error_quaternion(qp, dp.q_d) - error_quaternion(qm, dm.q_d)) / (2 * h)
    err = tracking_error(q, w, d.q_d, d.omega_d, d.omega_dot_d, LAM)
    np.testing.assert_allclose(num, 0.5 * Q.qmul(Q.vec(err.d_omega), dq), atol=1e-8)


@pytest.mark.parametrize('t', [0.5, 4.0, 9.0, 17.0])
def test_equivalent_acceleration_closed_form(t):
    # s_dot = omega_dot - omega_dot_eq, with s_dot from finite differences of s along a known
    # body motion (independent of the closed form).
    q, w, w_dot, d = states(t)
    h = 1e-6

    def s_at(tt):
        qq, ww, _, dd = states(tt)
        return tracking_error(qq, ww, dd.q_d, dd.omega_d, dd.omega_dot_d, LAM).s

    s_dot = (s_at(t + h) - s_at(t - h)) / (2 * h)
    err = tracking_error(q, w, d.q_d, d.omega_d, d.omega_dot_d, LAM)
    np.testing.assert_allclose(w_dot - err.omega_dot_eq, s_dot, atol=1e-8)


def test_paper_eq24_agrees_near_the_manifold():
    # On s = 0 with a small attitude error the paper's Eq. 24 (with erratum E5) matches the exact
    # closed form; away from it the difference is -1/2 vec(S_bar (x) d_omega_bar).
    d = DESIRED.reference(3.0)
    dq = Q.axis_angle([0.3, -0.5, 0.8], 1e-3)
    q = Q.qmul(dq, d.q_d)
    eps = dq[1:]
    w = Q.attitude_matrix(dq) @ d.omega_d - LAM * eps      # puts the state on s = 0
    err = tracking_error(q, w, d.q_d, d.omega_d, d.omega_dot_d, LAM)
    np.testing.assert_allclose(err.s, 0.0, atol=1e-15)
    paper = omega_dot_eq_paper(q, w, d.q_d, d.omega_d, d.omega_dot_d, LAM)
    assert np.abs(paper - err.omega_dot_eq).max() < 1e-8
    # a large error off the manifold: the closed-form relation between the two
    q, w, _, d = states(9.0)
    err = tracking_error(q, w, d.q_d, d.omega_d, d.omega_dot_d, LAM)
    S = Q.qmul(surface_4d(q, w, d.q_d, d.omega_d, LAM), Q.conj(err.dq))
    np.testing.assert_allclose(
        omega_dot_eq_paper(q, w, d.q_d, d.omega_d, d.omega_dot_d, LAM),
        err.omega_dot_eq - 0.5 * Q.qmul(S, Q.vec(err.d_omega))[1:], atol=1e-12)


def test_reduced_order_lyapunov_on_the_surface():
    # On s = 0: V = q_i . q_i = 2 (1 - |eta|) and V_dot = -lambda |eps|^2 (section 4).
    d = DESIRED.reference(5.0)
    dq = Q.axis_angle([1.0, 2.0, -0.5], 0.8)
    q = Q.qmul(dq, d.q_d)
    w = Q.attitude_matrix(dq) @ d.omega_d - LAM * dq[1:]
    err = tracking_error(q, w, d.q_d, d.omega_d, d.omega_dot_d, LAM)
    np.testing.assert_allclose(err.s, 0.0, atol=1e-15)
    eta_dot = -0.5 * dq[1:] @ err.d_omega                  # from Eq. 11
    V_dot = -2.0 * np.sign(dq[0]) * eta_dot
    assert V_dot == pytest.approx(-LAM * dq[1:] @ dq[1:], rel=1e-12)
