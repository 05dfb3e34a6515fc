"""Bad input: NaN/inf, zero vectors, time gaps, stamps out of order, disturbed vectors.

Each case checks the counter of its cause, that the state stays finite, and (where the truth is
known) that the estimate stays close to it.
"""
import math

from estimation_sim import attitude_errors_deg, run_filter, simulate
from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from testbed_common import quaternion as qa
from attitude_control.estimation.mekf import MEKF, MekfParams

DEG = math.pi / 180.0
B_LAB = np.array([2.2e-5, 0.0, -4.2e-5])
Q_TRUE = qa.from_euler_321(0.8, -0.3, 0.4)
A_TRUE = qa.attitude_matrix(Q_TRUE)
ACC = A_TRUE @ [0.0, 0.0, 9.80665]
MAG = A_TRUE @ B_LAB


def assert_finite(f):
    assert np.all(np.isfinite(f.q)) and abs(np.linalg.norm(f.q) - 1.0) < 1e-9
    assert np.all(np.isfinite(f.bias_rad_s))
    P = f.P
    assert np.all(np.isfinite(P))
    np.testing.assert_array_equal(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 0.0


def static_filter(n=200, **kw):
    f = MEKF(MekfParams(startup_samples=50, **kw))
    for k in range(n):
        f.step(k * 0.01, np.zeros(3), ACC, MAG)
    assert f.valid
    return f, n * 0.01


def err_deg(f):
    return math.degrees(qa.error_angle(qa.qmul(f.q, qa.conj(Q_TRUE))))


@pytest.mark.parametrize('bad', [[np.nan, 0.0, 1.0], [np.inf, 0.0, 0.0], [0.0, -np.inf, 1.0],
                                 'abc', None, [1.0, 2.0]])
def test_nonfinite_vectors_rejected(bad):
    f, t = static_filter()
    q0 = f.q
    f.step(t, np.zeros(3), bad, bad)
    assert f.counters['accel_nonfinite'] == 1 if bad is not None else True
    if bad is not None:
        assert f.counters['mag_nonfinite'] == 1
    np.testing.assert_allclose(f.q, q0, atol=1e-12)
    f.step(t + 0.01, bad if bad is not None else [np.nan] * 3, ACC, MAG)
    assert f.counters['gyro_nonfinite'] == 1
    assert_finite(f)
    assert err_deg(f) < 0.01


def test_zero_norm_vectors_rejected():
    f, t = static_filter()
    f.step(t, np.zeros(3), np.zeros(3), np.zeros(3))
    assert f.counters['accel_zero_norm'] == 1 and f.counters['mag_zero_norm'] == 1
    assert_finite(f)
    assert err_deg(f) < 0.01


def test_absurd_gyro_rejected():
    f, t = static_filter()
    f.step(t, [1e6, 0.0, 0.0], ACC, MAG)
    assert f.counters['gyro_range'] == 1
    assert err_deg(f) < 0.01


def test_stamp_out_of_order_dropped():
    f, t = static_filter()
    q0, P0 = f.q, f.P
    assert f.step(t - 0.5, [0.3, 0.0, 0.0], ACC, MAG) is False
    assert f.counters['out_of_order'] == 1
    np.testing.assert_array_equal(f.q, q0)
    np.testing.assert_array_equal(f.P, P0)
    assert f.step(float('nan'), np.zeros(3), ACC, MAG) is False
    assert f.counters['time_invalid'] == 1
    assert f.step(t, np.zeros(3), ACC, MAG)          # equal stamp is fine (dt = 0)


def test_time_gap_reinitialises_by_triad():
    f, t = static_filter()
    f._q = qa.normalize(qa.qmul(qa.axis_angle([0, 0, 1], 0.5), f._q))   # pretend it drifted
    # 3 s later (the table moved meanwhile): the old attitude cannot be trusted
    assert f.step(t + 3.0, np.zeros(3), ACC, None) is False
    assert f.counters['time_gap'] == 1 and not f.valid
    assert f.step(t + 3.01, np.zeros(3), ACC, MAG)
    assert f.valid and f.counters['reinit'] == 1
    assert err_deg(f) < 0.01
    assert_finite(f)


def test_accel_during_rotation_rejected():
    f, t = static_filter()
    # centripetal/tangential acceleration of 0.3 g: norm check
    assert not f.update_accel(ACC + 0.3 * 9.80665 * np.array([1.0, 0.0, 0.0]))
    assert f.counters['accel_norm'] == 1
    # 3 deg off in direction with the right norm: chi-square gate
    bad = qa.attitude_matrix(qa.axis_angle([1, 0, 0], 3 * DEG)) @ ACC
    assert not f.update_accel(bad)
    assert f.counters['accel_gate'] == 1 and f.nis['accel'].last > 16.27
    assert err_deg(f) < 0.01


def test_magnetometer_swamped_by_wheel_motor():
    """Wheel voltages ramp up to 12 V between 30 s and 45 s and stay until 55 s.

    The gates reject the disturbed readings (first by chi-square while the norm is still
    plausible, then by the norm), the attitude stays accurate on gyro + accelerometer, while a
    filter without gates is pulled off by several degrees.
    """
    def volts(t):
        if 30.0 <= t < 45.0:
            return np.full(3, 12.0 * (t - 30.0) / 15.0)
        return np.full(3, 12.0) if 45.0 <= t < 55.0 else np.zeros(3)
    d = simulate(rate_Hz=100.0, duration_s=70.0, seed=4, voltage_fn=volts)
    gated = MEKF()
    q_g, _ = run_filter(gated, d)
    ungated = MEKF(MekfParams(mag_gate_chi2=math.inf, mag_norm_tol=math.inf))
    q_u, _ = run_filter(ungated, d)
    e_g = attitude_errors_deg(q_g, d['q_true'])
    e_u = attitude_errors_deg(q_u, d['q_true'])
    window = (d['t'] > 30.0) & (d['t'] < 60.0)
    print(f'\nmag swamped 30-55 s: max error gated {np.max(e_g[window]):.3f} deg, '
          f'without gates {np.max(e_u[window]):.3f} deg; rejected by gate '
          f'{gated.counters["mag_gate"]}, by norm {gated.counters["mag_norm"]}')
    assert gated.counters['mag_gate'] > 20 and gated.counters['mag_norm'] > 500
    assert np.max(e_g[window]) < 0.5
    assert np.max(e_u[window]) > 3.0
    assert np.max(e_g[d['t'] > 60.0]) < 0.3          # and it takes the mag back afterwards
    assert gated.consecutive_rejections['mag'] == 0


def test_recovers_after_garbage_burst():
    f, t = static_filter()
    rng = np.random.default_rng(0)
    for k in range(500):
        junk = rng.choice([np.nan, np.inf, -np.inf, 0.0, 1e300, -1e-300, 5.0], size=9)
        f.step(t + rng.normal(0.0, 1.0), junk[:3], junk[3:6], junk[6:])
    assert_finite(f)
    t = max(t, f.t_s) + 1.0
    for k in range(1000):
        f.step(t + 0.01 * k, np.zeros(3), ACC, MAG)
    assert f.valid and err_deg(f) < 0.05


finite_or_bad = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-20.0, max_value=20.0),
    st.sampled_from([0.0, 9.80665, 2.2e-5, -4.2e-5, 1e-300, 1e300]))
vec3 = st.one_of(st.lists(finite_or_bad, min_size=3, max_size=3), st.none(),
                 st.sampled_from([tuple(ACC), tuple(MAG)]))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                                    st.floats(min_value=-1.0, max_value=2.0)),
                          vec3, vec3, vec3), min_size=1, max_size=40))
def test_state_never_non_finite(samples):
    f, t0 = static_filter(n=60)
    t = t0
    for dt, g, a, m in samples:
        t = t + dt if math.isfinite(dt) else dt
        f.step(t, [0.0, 0.0, 0.0] if g is None else g, a, m)
        f.predict(t)
        assert_finite(f)
