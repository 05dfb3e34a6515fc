"""Analytic omega_d and omega_dot_d against numerical derivatives of q_d."""
import math

import numpy as np
import pytest

from testbed_common import quaternion as Q
from attitude_control import trajectories as T

TRAJECTORIES = {
    'hold': T.Hold(Q.from_euler_321(0.2, 0.1, -0.3)),
    'section6': T.section6_path(),
    'section7': T.section7_path(),
    'slew': T.EigenAxisSlew(Q.from_euler_321(0.1, 0.0, 0.0), Q.from_euler_321(1.2, 0.4, -0.6),
                            t_start_s=2.0, duration_s=10.0),
}
TIMES = [0.0, 0.37, 3.0, 7.5, 11.9, 33.3, 61.0]


def omega_from_qdot(q, qdot):
    # q_dot = 1/2 w_bar (x) q  ->  w_bar = 2 q_dot (x) q^-1
    return (2.0 * Q.qmul(qdot, Q.conj(q)))[1:]


@pytest.mark.parametrize('name', TRAJECTORIES)
def test_rates_match_finite_differences(name):
    traj = TRAJECTORIES[name]
    h = 1e-5
    for t in TIMES:
        r = traj.reference(t)
        rp, rm = traj.reference(t + h), traj.reference(t - h)
        assert np.linalg.norm(r.q_d) == pytest.approx(1.0, abs=1e-14)
        qdot = (rp.q_d - rm.q_d) / (2 * h)
        np.testing.assert_allclose(omega_from_qdot(r.q_d, qdot), r.omega_d, atol=1e-8)
        np.testing.assert_allclose((rp.omega_d - rm.omega_d) / (2 * h), r.omega_dot_d,
                                   atol=1e-8)


def test_section6_values_by_hand():
    # t = 0: [psi, theta, phi] = [sin 0, cos 0, -sin 0] = [0, 1, 0] rad;
    # rates [0.1257, 0, -0.1047] rad/s -> p = phi_dot - psi_dot sin(1) , q = 0 + 0,
    # r = 0 + psi_dot cos(0) cos(1)
    r = T.section6_path().reference(0.0)
    np.testing.assert_allclose(r.q_d, Q.from_euler_321(0.0, 1.0, 0.0), atol=1e-15)
    np.testing.assert_allclose(r.omega_d, [-0.1047 - 0.1257 * math.sin(1.0), 0.0,
                                           0.1257 * math.cos(1.0)], atol=1e-15)


def test_section7_values_by_hand():
    # t = 0: [cos 0, cos 0, -cos 0] = [1, 1, -1] rad, all rates zero.
    r = T.section7_path().reference(0.0)
    np.testing.assert_allclose(r.q_d, Q.from_euler_321(1.0, 1.0, -1.0), atol=1e-15)
    np.testing.assert_allclose(r.omega_d, 0.0, atol=1e-15)


def test_slew_is_rest_to_rest_and_reaches_the_target():
    q0, q1 = Q.from_euler_321(0.1, 0.0, 0.0), Q.from_euler_321(1.2, 0.4, -0.6)
    slew = T.EigenAxisSlew(q0, q1, t_start_s=2.0, duration_s=10.0)
    for t in (0.0, 2.0):
        r = slew.reference(t)
        np.testing.assert_allclose(r.q_d, q0, atol=1e-15)
        np.testing.assert_allclose(r.omega_d, 0.0, atol=1e-15)
    for t in (12.0, 20.0):
        r = slew.reference(t)
        assert Q.error_angle(Q.qmul(r.q_d, Q.conj(q1))) < 1e-12
        np.testing.assert_allclose(r.omega_d, 0.0, atol=1e-15)
        np.testing.assert_allclose(r.omega_dot_d, 0.0, atol=1e-15)
    # the rate is about a fixed axis with a quintic profile: peak 15/8 * angle / duration at
    # mid-slew
    mid = slew.reference(7.0)
    assert np.linalg.norm(mid.omega_d) == pytest.approx(1.875 * slew.angle / 10.0, rel=1e-12)
