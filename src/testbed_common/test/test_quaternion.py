"""Quaternion algebra against the paper's propositions (as corrected), scipy and hand values."""
import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from testbed_common import quaternion as Q

finite = st.floats(-10.0, 10.0, allow_nan=False)
quat4 = st.tuples(finite, finite, finite, finite).map(np.array)
vec3 = st.tuples(finite, finite, finite).map(np.array)


def unit(q):
    n = np.linalg.norm(q)
    return q / n if n > 1e-3 else np.array([1.0, 0.0, 0.0, 0.0])


def test_product_hand_values():
    # Prop. 2 with the minus cross term: i (x) j = [0, -(e_x x e_y)] = -k (Hamilton gives +k).
    i, j, k = (np.array(v, float) for v in ([0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]))
    np.testing.assert_array_equal(Q.qmul(i, j), -k)
    np.testing.assert_array_equal(Q.qmul(j, i), k)
    # [1,2,3,4] (x) [5,6,7,8]: w = 5 - (12+21+32) = -60;
    # r = 1*(6,7,8) + 5*(2,3,4) - (2,3,4)x(6,7,8), (2,3,4)x(6,7,8) = (24-28, 24-16, 14-18)
    # = (-4, 8, -4), so r = (16+4, 22-8, 28+4) = (20, 14, 32)
    np.testing.assert_array_equal(Q.qmul(np.array([1., 2, 3, 4]), np.array([5., 6, 7, 8])),
                                  [-60, 20, 14, 32])


@given(quat4, quat4)
def test_matrix_forms_prop2(q1, q2):
    ref = Q.qmul(q1, q2)
    np.testing.assert_allclose(Q.M(q1) @ q2, ref, atol=1e-9)
    np.testing.assert_allclose(Q.N(q2) @ q1, ref, atol=1e-9)   # erratum E1: (4,4) entry = w2


def test_printed_N_has_erratum_E1():
    q2 = np.array([0.3, 0.1, -0.2, 0.5])
    printed = Q.N(q2).copy()
    printed[3, 3] = 0.9   # the paper prints w1 here; any other value breaks the identity
    q1 = np.array([0.9, 0.2, 0.1, -0.3])
    assert not np.allclose(printed @ q1, Q.qmul(q1, q2))


@given(quat4, vec3)
def test_prop3_quadratic_form(q, x4):
    # Erratum E2: [q]_M is not symmetric, but x^T [q]_M x = w |x|^2: negative definite as a
    # quadratic form exactly when w < 0.
    x = np.concatenate(([x4[0]], x4))
    assert x @ Q.M(q) @ x == pytest.approx(q[0] * (x @ x), abs=1e-9)


def test_prop3_not_symmetric():
    q = np.array([-0.5, 0.5, 0.5, 0.5])
    assert not np.allclose(Q.M(q), Q.M(q).T)
    assert np.all(np.linalg.eigvalsh(0.5 * (Q.M(q) + Q.M(q).T)) < 0)


@given(quat4)
def test_prop4_inverse(q):
    if np.linalg.norm(q) < 1e-3:
        return
    np.testing.assert_allclose(Q.qmul(q, Q.inv(q)), Q.IDENTITY, atol=1e-9)
    np.testing.assert_allclose(Q.qmul(Q.inv(q), q), Q.IDENTITY, atol=1e-9)


def test_prop5_vector_and_matrix_forms():
    v = np.array([1.0, -2.0, 3.0])
    K = np.array([[2.0, 0.1, 0.0], [0.1, 3.0, 0.2], [0.0, 0.2, 4.0]])
    np.testing.assert_array_equal(Q.vec(v), [0, 1, -2, 3])
    np.testing.assert_allclose(Q.mat(K) @ Q.vec(v), Q.vec(K @ v))


def test_prop6_kinematics_constant_rate():
    # For a constant body rate the solution is q(t) = [cos(|w|t/2), w_hat sin(|w|t/2)] (x) q0;
    # its attitude matrix must be scipy's R0 * exp(w t) (body-fixed rotation, right product).
    q0 = Q.from_euler_321(0.3, -0.2, 0.7)
    w = np.array([0.3, -0.5, 0.2])
    t = 2.7
    q_t = Q.qmul(Q.axis_angle(w, np.linalg.norm(w) * t), q0)
    R_t = Q.to_rotation(q0) * Rotation.from_rotvec(w * t)
    np.testing.assert_allclose(Q.attitude_matrix(q_t).T, R_t.as_matrix(), atol=1e-12)
    h = 1e-6
    q_p = Q.qmul(Q.axis_angle(w, np.linalg.norm(w) * (t + h)), q0)
    q_m = Q.qmul(Q.axis_angle(w, np.linalg.norm(w) * (t - h)), q0)
    np.testing.assert_allclose((q_p - q_m) / (2 * h), Q.derivative(q_t, w), atol=1e-9)


@given(quat4)
def test_prop7_neutral(q):
    np.testing.assert_array_equal(Q.qmul(q, Q.IDENTITY), q)
    np.testing.assert_array_equal(Q.qmul(Q.IDENTITY, q), q)


@given(quat4, quat4)
def test_prop8_corrected(q_A, q):
    # Erratum E3: (q_A (x) q) . q = w_A |q|^2 (= w_A only for a unit q).
    assert Q.qmul(q_A, q) @ q == pytest.approx(q_A[0] * (q @ q), rel=1e-9, abs=1e-9)


@given(quat4, quat4)
def test_N_orthogonal_and_transpose(q, p):
    q = unit(q)
    np.testing.assert_allclose(Q.N(q).T @ Q.N(q), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(Q.N(q).T @ p, Q.qmul(p, Q.inv(q)), atol=1e-9)


@given(quat4, quat4, vec3)
def test_attitude_matrix_composition_and_sandwich(q1, q2, v):
    q1, q2 = unit(q1), unit(q2)
    np.testing.assert_allclose(Q.attitude_matrix(Q.qmul(q1, q2)),
                               Q.attitude_matrix(q1) @ Q.attitude_matrix(q2), atol=1e-12)
    sandwich = Q.qmul(Q.qmul(q1, Q.vec(v)), Q.inv(q1))
    np.testing.assert_allclose(sandwich, Q.vec(Q.attitude_matrix(q1) @ v), atol=1e-9)


@settings(max_examples=200)
@given(quat4, quat4)
def test_scipy_mapping(q1, q2):
    q1, q2 = unit(q1), unit(q2)
    R1, R2 = Q.to_rotation(q1), Q.to_rotation(q2)
    np.testing.assert_allclose(R1.as_matrix(), Q.attitude_matrix(q1).T, atol=1e-12)
    # the paper's q1 (x) q2 is scipy's R(q2) * R(q1)
    np.testing.assert_allclose((R2 * R1).as_matrix(), Q.to_rotation(Q.qmul(q1, q2)).as_matrix(),
                               atol=1e-12)
    back = Q.from_rotation(R1)
    assert min(np.abs(back - q1).max(), np.abs(back + q1).max()) < 1e-12


@given(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_euler_321_against_scipy(yaw, pitch, roll):
    q = Q.from_euler_321(yaw, pitch, roll)
    R = Rotation.from_euler('ZYX', [yaw, pitch, roll])
    np.testing.assert_allclose(Q.to_rotation(q).as_matrix(), R.as_matrix(), atol=1e-12)
    # q(psi, theta, phi) = q_x(phi) (x) q_y(theta) (x) q_z(psi) in paper algebra
    seq = Q.qmul(Q.qmul(Q.axis_angle([1, 0, 0], roll), Q.axis_angle([0, 1, 0], pitch)),
                 Q.axis_angle([0, 0, 1], yaw))
    np.testing.assert_allclose(q, seq, atol=1e-12)
    np.testing.assert_allclose(Q.to_euler_321(q), R.as_euler('ZYX'), atol=1e-9)


def test_ros_xyzw_hand_example():
    # A 90 deg yaw: body x points along lab y. ROS (x, y, z, w) = (0, 0, sin 45, cos 45),
    # the orientation of the body in the lab frame (REP-103: rotates body vectors into the lab).
    q = Q.from_euler_321(math.pi / 2, 0.0, 0.0)
    x, y, z, w = Q.to_xyzw(q)
    assert (x, y) == (0.0, 0.0)
    assert z == pytest.approx(math.sqrt(0.5)) and w == pytest.approx(math.sqrt(0.5))
    np.testing.assert_allclose(Rotation.from_quat([x, y, z, w]).apply([1, 0, 0]), [0, 1, 0],
                               atol=1e-15)
    # and A(q) maps the lab y axis to the body x axis
    np.testing.assert_allclose(Q.attitude_matrix(q) @ [0, 1, 0], [1, 0, 0], atol=1e-15)
    np.testing.assert_array_equal(Q.from_xyzw(x, y, z, w), q)


def test_error_angle_and_normalize():
    assert Q.error_angle(Q.axis_angle([0, 1, 1], 0.3)) == pytest.approx(0.3)
    assert Q.error_angle(-Q.axis_angle([0, 1, 1], 0.3)) == pytest.approx(0.3)
    with pytest.raises(ValueError):
        Q.normalize(np.zeros(4))
    with pytest.raises(ValueError):
        Q.normalize(np.array([np.nan, 0, 0, 1.0]))
