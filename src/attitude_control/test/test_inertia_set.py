"""The inertia estimate stays physical: symmetric, J_hat - diag(J_w) positive definite, a
bounded diagonal (Estimators.keep_in_set), checked against numpy's eigenvalues and against the
definition of the nearest positive definite matrix (Higham 1988, "Computing a nearest
symmetric positive semidefinite matrix": for a symmetric A, the Frobenius-nearest matrix with
eigenvalues >= eps keeps A's eigenvectors and clips its eigenvalues at eps).
"""
import math

from hypothesis import given, settings, strategies as st
import numpy as np

from attitude_control.laws.adaptation import (AdaptationParams, Estimators, inertia_in_set,
                                              inertia_to_params, params_in_set,
                                              params_to_inertia)

J_W = np.array([0.00172] * 3)
J0 = np.array([[4.0, -0.016, 0.174], [-0.016, 33.033, 0.088], [0.174, 0.088, 33.687]])


def estimators(J_max=math.inf):
    p = AdaptationParams(Gamma=np.ones(6), Gamma1=np.ones(3), J_hat_max=J_max)
    return Estimators(J0, J_W, p)


def test_membership_against_eigenvalues():
    rng = np.random.default_rng(4)
    for _ in range(2000):
        A = rng.normal(size=(3, 3))
        J = A @ A.T * rng.uniform(0.0, 2.0) + np.diag(J_W) + rng.normal(scale=0.3) * np.eye(3)
        J = 0.5 * (J + J.T)
        expected = bool(np.linalg.eigvalsh(J - np.diag(J_W))[0] > 0.0) and J.diagonal().max() \
            <= 20.0
        assert inertia_in_set(J, J_W, 20.0) == expected
        assert params_in_set(inertia_to_params(J).tolist(), J_W.tolist(), 20.0) == expected
    asym = J0.copy()
    asym[0, 1] += 1e-9
    assert not inertia_in_set(asym, J_W, math.inf)
    nan = J0.copy()
    nan[2, 2] = math.nan
    assert not inertia_in_set(nan, J_W, math.inf)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-40.0, 40.0), min_size=6, max_size=6))
def test_an_indefinite_update_is_projected_to_the_nearest_positive_definite(a):
    est = estimators()
    a_before, J_before = est.a_hat, est.J_hat
    est.a_hat = np.array(a)
    est.J_hat = params_to_inertia(est.a_hat)
    was_in = inertia_in_set(est.J_hat, J_W, math.inf)
    J_asked = est.J_hat.copy()
    est.keep_in_set(a_before, J_before)
    assert inertia_in_set(est.J_hat, J_W, math.inf)
    if was_in:
        assert np.array_equal(est.J_hat, J_asked) and est.updates_refused == 0
        return
    assert est.updates_refused == 1
    # the projection: same eigenvectors, eigenvalues clipped at the margin
    Jb = J_asked - np.diag(J_W)
    w, V = np.linalg.eigh(Jb)
    eps = 1e-6 * np.mean(J0.diagonal() - J_W)
    nearest = (V * np.maximum(w, eps)) @ V.T + np.diag(J_W)
    np.testing.assert_allclose(est.J_hat, nearest, rtol=0, atol=1e-9 * max(1.0, abs(w).max()))
    assert np.array_equal(est.a_hat, inertia_to_params(est.J_hat))


def test_an_update_beyond_the_bound_is_undone():
    est = estimators(J_max=40.0)
    a_before, J_before = est.a_hat, est.J_hat
    J = J0.copy()
    J[1, 1] = 41.0
    est.a_hat = inertia_to_params(J)
    est.J_hat = params_to_inertia(est.a_hat)
    est.keep_in_set(a_before, J_before)
    assert est.J_hat is J_before and est.a_hat is a_before and est.updates_refused == 1


def test_a_non_finite_update_is_undone():
    # (a NaN measurement can reach a_hat through the previous period's regressor)
    for bad in (math.nan, math.inf):
        est = estimators()
        a_before, J_before = est.a_hat, est.J_hat
        a = est.a_hat.copy()
        a[1] = bad
        est.a_hat, est.J_hat = a, params_to_inertia(a)
        est.keep_in_set(a_before, J_before)
        assert est.J_hat is J_before and est.a_hat is a_before and est.updates_refused == 1


def test_take_over_continues_from_the_old_state():
    old, new = estimators(), estimators(J_max=100.0)
    old.a_hat = old.a_hat * 1.1
    old.J_hat = params_to_inertia(old.a_hat)
    old.tau_hat = np.array([0.01, -0.02, 0.03])
    old.Y_prev = np.arange(18.0).reshape(3, 6)
    old.updates_refused = 4
    new.take_over(old)
    for name in ('a_hat', 'J_hat', 'tau_hat', 'Y_prev'):
        np.testing.assert_array_equal(getattr(new, name), getattr(old, name))
    assert new.updates_refused == 4 and new.params.J_hat_max == 100.0
    new.reset()
    np.testing.assert_array_equal(new.J_hat, J0)
    assert new.Y_prev is None
