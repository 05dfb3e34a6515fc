"""The sliding-mode law's two paths: the compiled period (SlidingModeController.compute, numba)
and the readable path (compute_interpreted: the same functions of attitude_control.laws.
sliding_law run by the interpreter) give the same numbers bit for bit, for every law variant,
over many periods, on random and odd inputs; and the layouts of the vectors that carry the
configuration and the result into and out of the compiled code. What the law computes is
checked against independent statements in test_hotpath.py and test_laws.py.
"""
import math

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from testbed_common import quaternion as Q
from attitude_control import trajectories as T
from attitude_control.laws import Measurement
from attitude_control.laws import sliding_law as L
from attitude_control.laws.actuator import ActuatorModel
from attitude_control.laws.adaptation import AdaptationParams
from attitude_control.laws.sliding_mode import SlidingGains, SlidingModeController

J = np.array([[0.4, -0.0016, 0.0174], [-0.0016, 3.3033, 0.0088], [0.0174, 0.0088, 3.3687]])
J_W = np.full(3, 0.00172)

#: (law type, options): every branch of the law, the actuator and the estimators.
VARIANTS = {
    'smc': dict(kind='smc'),
    'smc_sgn': dict(kind='smc', switching='sgn'),
    'smc_paper': dict(kind='smc', equivalent_acceleration='paper'),
    'smc_absolute': dict(kind='smc', damping='absolute'),
    'smc_clipped': dict(kind='smc', e_max=2.0),
    'smc_tau_hat': dict(kind='smc_disturbance'),
    'smc_tau_hat_sgn_paper': dict(kind='smc_disturbance', switching='sgn',
                                  equivalent_acceleration='paper', freeze_on_saturation=False),
    'smc_tau_hat_decorrelated': dict(kind='smc_disturbance', decorrelated_regressor=True),
    'adaptive': dict(kind='adaptive_sliding'),
    'adaptive_sgn_nofreeze': dict(kind='adaptive_sliding', switching='sgn',
                                  freeze_on_saturation=False, e_max=5.0),
    'adaptive_paper_absolute': dict(kind='adaptive_sliding', equivalent_acceleration='paper',
                                    damping='absolute'),
    'adaptive_decorrelated': dict(kind='adaptive_sliding', decorrelated_regressor=True),
    'adaptive_decorrelated_paper_sgn': dict(kind='adaptive_sliding', switching='sgn',
                                            equivalent_acceleration='paper',
                                            decorrelated_regressor=True,
                                            freeze_on_saturation=False),
    'adaptive_no_gate': dict(kind='adaptive_sliding', s_gate=math.inf,
                             freeze_on_saturation=False, e_max=3.0),
    'adaptive_projection': dict(kind='adaptive_sliding', s_gate=math.inf, gamma=1e9,
                                min_diag_fraction=0.5, freeze_on_saturation=False),
    'adaptive_inertia_only': dict(kind='adaptive_sliding', disturbance=False),
    'adaptive_freeze_clipped': dict(kind='adaptive_sliding', e_max=1.0, s_gate=math.inf),
}


def make_law(kind='smc', switching='sat', equivalent_acceleration='exact', damping='relative',
             e_max=40.0, s_gate=0.1, freeze_on_saturation=True, decorrelated_regressor=False,
             min_diag_fraction=0.01, gamma=3e5, disturbance=True, J_hat0=None, compiled=True):
    act = ActuatorModel(J_w=J_W, T_m=np.full(3, 5.9935), K_G=np.full(3, 28.053), e_max=e_max,
                        damping=damping)
    gains = SlidingGains(lam=1.3, K=np.array([4.0, 3.0, 5.0]), P=np.array([0.5, 0.4, 0.6]),
                         phi=0.02, switching=switching,
                         equivalent_acceleration=equivalent_acceleration)
    adapt = AdaptationParams(Gamma=gamma * np.array([1.0, 0.01, 0.02, 1.0, 0.03, 1.0]),
                             Gamma1=np.array([20.0, 15.0, 25.0]), s_gate=s_gate,
                             freeze_on_saturation=freeze_on_saturation,
                             min_diag_fraction=min_diag_fraction,
                             decorrelated_regressor=decorrelated_regressor)
    J0 = 10.0 * J if J_hat0 is None else J_hat0
    return SlidingModeController(
        kind, act, J0, gains, 0.01, adapt if kind != 'smc' else None,
        adapt_inertia=kind == 'adaptive_sliding',
        adapt_disturbance=kind != 'smc' and disturbance, compiled=compiled)


def twins(**options):
    """(the law on the compiled path, the same law on the interpreted path)."""
    return make_law(compiled=True, **options), make_law(compiled=False, **options)


def random_inputs(rng, traj, near=0.5):
    ref = traj.reference(rng.uniform(0, 60))
    if rng.random() < near:                        # close to the surface: the gate opens
        dq = Q.axis_angle(rng.normal(size=3), rng.uniform(0.0, 0.05))
        q = Q.qmul(dq, ref.q_d)
        omega = Q.attitude_matrix(dq) @ ref.omega_d + rng.normal(scale=1e-3, size=3)
    else:
        dq = Q.axis_angle(rng.normal(size=3), rng.uniform(0.0, 3.1))
        q = Q.qmul(dq, ref.q_d) * float(rng.choice([1.0, -1.0]))
        omega = rng.normal(scale=float(rng.choice([0.01, 0.3, 3.0])), size=3)
    return q, omega, rng.normal(scale=300.0, size=3), ref


def assert_same(fast_out, ref_out):
    """Every output and telemetry field identical (bit for bit, NaN == NaN)."""
    np.testing.assert_array_equal(fast_out.e_a, ref_out.e_a)
    a, b = fast_out.telemetry, ref_out.telemetry
    for name in ('s', 'dq', 'T_body', 'J_hat', 'tau_hat', 'saturated'):
        x, y = getattr(a, name), getattr(b, name)
        assert isinstance(x, np.ndarray) and x.shape == y.shape and x.dtype == y.dtype, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    assert a.error_angle_rad == b.error_angle_rad or (
        math.isnan(a.error_angle_rad) and math.isnan(b.error_angle_rad))
    assert type(a.error_angle_rad) is float
    assert a.adapting is b.adapting and a.extra == b.extra == {}


def assert_same_estimates(fast, ref):
    if ref.estimators is None:
        assert fast.estimators is None
        return
    e, r = fast.estimators, ref.estimators
    np.testing.assert_array_equal(e.a_hat, r.a_hat)
    np.testing.assert_array_equal(e.tau_hat, r.tau_hat)
    np.testing.assert_array_equal(e.J_hat, r.J_hat)
    assert e.updates_refused == r.updates_refused
    assert (e.Y_prev is None) == (r.Y_prev is None)
    if r.Y_prev is not None:
        np.testing.assert_array_equal(e.Y_prev, r.Y_prev)


def step_both(fast, ref, meas, reference, t=0.0):
    got = fast.compute(t, meas, reference)
    want = ref.compute(t, meas, reference)
    assert_same(got, want)
    assert_same_estimates(fast, ref)
    return got


def test_twins_run_different_paths(monkeypatch):
    # the comparisons below compare two paths, not one path with itself
    fast, ref = twins(kind='adaptive_sliding')
    q, omega, Omega, reference = random_inputs(np.random.default_rng(10), T.section6_path())
    calls = []
    real = L.compiled_period

    def counting(*args):
        calls.append(1)
        return real(*args)
    monkeypatch.setattr(L, 'compiled_period', counting)
    step_both(fast, ref, Measurement(q, omega, Omega), reference)
    assert calls == [1]
    fast.compute_interpreted(0.0, Measurement(q, omega, Omega), reference)
    assert calls == [1]


@pytest.mark.parametrize('variant', sorted(VARIANTS))
def test_compiled_equals_interpreted_over_many_steps(variant):
    fast, ref = twins(**VARIANTS[variant])
    rng = np.random.default_rng(sum(map(ord, variant)))
    traj = T.section6_path() if rng.random() < 0.5 else T.section7_path()
    adapted = saturated = 0
    for k in range(400):
        q, omega, Omega, reference = random_inputs(rng, traj)
        out = step_both(fast, ref, Measurement(q, omega, Omega), reference, 0.01 * k)
        adapted += out.telemetry.adapting
        saturated += bool(out.telemetry.saturated.any())
    if fast.estimators is not None and variant != 'adaptive_freeze_clipped':
        assert adapted > 20                        # the update ran, the state moved
        assert not np.array_equal(fast.estimators.tau_hat, np.zeros(3)) or \
            not fast.estimators.adapt_disturbance
    if variant == 'adaptive_freeze_clipped':
        assert adapted == 0 and saturated == 400
    fast.reset()
    ref.reset()
    assert_same_estimates(fast, ref)


@pytest.mark.parametrize('variant', sorted(VARIANTS))
def test_closed_loop_estimates_after_many_steps(variant):
    # a slow trajectory tracked closely for 1000 periods: the estimators integrate for long
    fast, ref = twins(**VARIANTS[variant])
    rng = np.random.default_rng(7)
    traj = T.section6_path()
    for k in range(1000):
        reference = traj.reference(0.01 * k)
        dq = Q.axis_angle([0.3, -0.2, 0.5], 0.01 * math.sin(0.05 * k))
        q = Q.qmul(dq, reference.q_d)
        omega = Q.attitude_matrix(dq) @ reference.omega_d + rng.normal(scale=3e-3, size=3)
        step_both(fast, ref, Measurement(q, omega, rng.normal(scale=100.0, size=3)), reference)


finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
vec3 = st.tuples(finite, finite, finite)
quat = st.tuples(*[st.floats(-1.0, 1.0, allow_nan=False)] * 4).filter(
    lambda v: sum(x * x for x in v) > 1e-6)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(variant=st.sampled_from(sorted(VARIANTS)), q=quat, q_d=quat, omega=vec3, Omega=vec3,
       omega_d=vec3, omega_dot_d=vec3, tau=vec3, scale=st.sampled_from([1e-6, 1e-3, 1.0]))
def test_compiled_equals_interpreted_on_random_states(variant, q, q_d, omega, Omega, omega_d,
                                                      omega_dot_d, tau, scale):
    fast, ref = twins(**VARIANTS[variant])
    if fast.estimators is not None:               # start from the same non-trivial estimates
        for law in (fast, ref):
            law.estimators.tau_hat = np.array(tau) * 1e-3
    meas = Measurement(Q.normalize(np.array(q)), np.array(omega) * scale, np.array(Omega))
    reference = T.Reference(Q.normalize(np.array(q_d)), np.array(omega_d) * scale,
                            np.array(omega_dot_d) * scale)
    for _ in range(3):                            # and the next steps from the updated state
        step_both(fast, ref, meas, reference)


@pytest.mark.parametrize('variant', ['smc', 'smc_sgn', 'adaptive', 'adaptive_decorrelated',
                                     'adaptive_no_gate', 'adaptive_paper_absolute'])
def test_non_finite_inputs_propagate_alike(variant):
    # NaN passes through the clip (and counts as clipped); inf saturates
    fast, ref = twins(**VARIANTS[variant])
    traj = T.section6_path()
    rng = np.random.default_rng(1)
    nan_volts = 0
    for bad in (math.nan, math.inf, -math.inf):
        for field in ('q', 'omega', 'Omega', 'omega_d'):
            q, omega, Omega, reference = random_inputs(rng, traj, near=1.0)
            values = dict(q=q.copy(), omega=omega.copy(), Omega=Omega.copy())
            r = T.Reference(reference.q_d, reference.omega_d.copy(), reference.omega_dot_d)
            target = r.omega_d if field == 'omega_d' else values[field]
            target[int(rng.integers(0, 3))] = bad
            with np.errstate(all='ignore'):
                out = step_both(fast, ref, Measurement(**values), r)
            nan_volts += bool(np.isnan(out.e_a).any())
            assert np.all(out.telemetry.saturated[np.isnan(out.e_a)])
            # and a good step afterwards
            step_both(fast, ref, Measurement(q, omega, Omega), reference)
    assert nan_volts > 0


def test_sgn_at_zero_and_sat_at_the_boundary_layer_edge():
    for switching in ('sgn', 'sat'):
        fast, ref = twins(kind='smc', switching=switching)
        reference = T.Reference(Q.IDENTITY.copy(), np.zeros(3), np.zeros(3))
        for omega in ([0.0, -0.0, 0.0], [0.02, -0.02, 0.0], [0.02 * (1 + 1e-16), -0.04, 1e-300]):
            step_both(fast, ref, Measurement(Q.IDENTITY.copy(), np.array(omega), np.zeros(3)),
                      reference)


def test_voltage_exactly_at_the_limit_is_not_clipped():
    # e_max chosen as the computed voltage itself: equal means not clipped
    law = make_law(kind='smc', e_max=1e9)
    rng = np.random.default_rng(2)
    q, omega, Omega, reference = random_inputs(rng, T.section6_path())
    meas = Measurement(q, omega, Omega)
    e = law.compute(0.0, meas, reference).e_a
    e_max = float(np.max(np.abs(e)))
    fast, ref = twins(kind='smc', e_max=e_max)
    out = step_both(fast, ref, meas, reference)
    assert not out.telemetry.saturated.any()
    assert np.max(np.abs(out.e_a)) == e_max


def test_gate_exactly_at_s_gate():
    rng = np.random.default_rng(5)
    q, omega, Omega, reference = random_inputs(rng, T.section6_path(), near=1.0)
    probe = make_law(kind='smc')
    s = probe.compute(0.0, Measurement(q, omega, Omega), reference).telemetry.s
    gate = float(np.max(np.abs(s)))
    for s_gate in (gate, float(np.nextafter(gate, 0.0))):
        fast, ref = twins(kind='adaptive_sliding', s_gate=s_gate, freeze_on_saturation=False)
        out = step_both(fast, ref, Measurement(q, omega, Omega), reference)
        assert out.telemetry.adapting is (s_gate == gate)


def test_gate_and_freeze_safeguards():
    rng = np.random.default_rng(6)
    q, omega, Omega, reference = random_inputs(rng, T.section6_path(), near=1.0)
    meas = Measurement(q, omega, Omega)
    for options, adapting in ((dict(e_max=1e-3), False),
                              (dict(e_max=1e-3, freeze_on_saturation=False), True),
                              (dict(s_gate=1e-12, e_max=1e9), False),
                              (dict(s_gate=math.inf, e_max=1e9), True)):
        fast, ref = twins(kind='adaptive_sliding', **options)
        assert step_both(fast, ref, meas, reference).telemetry.adapting is adapting


def test_replaced_parameters_estimates_and_inputs():
    fast, ref = twins(kind='adaptive_sliding', s_gate=math.inf, freeze_on_saturation=False)
    rng = np.random.default_rng(8)
    traj = T.section7_path()
    for k in range(60):
        q, omega, Omega, reference = random_inputs(rng, traj, near=1.0)
        if k == 10:                                # estimates set from outside
            for law in (fast, ref):
                law.estimators.tau_hat = np.array([0.01, -0.02, 0.03])
                law.estimators.a_hat = law.estimators.a_hat * 1.1
        if k == 20:                                # parameters replaced: repacked
            p = fast.estimators.params
            new = AdaptationParams(p.Gamma * 2.0, p.Gamma1 * 0.5, s_gate=0.05,
                                   decorrelated_regressor=True)
            fast.estimators.params = ref.estimators.params = new
        if k == 30:
            for law in (fast, ref):
                law.period_s = 0.02
        if k == 40:
            for law in (fast, ref):
                law.gains = SlidingGains(lam=0.7, K=law.gains.K * 2.0, P=law.gains.P, phi=0.05,
                                         switching='sgn', equivalent_acceleration='paper')
        if k % 3 == 0:                             # lists and int arrays are accepted too
            meas = Measurement(list(q), [float(x) for x in omega], np.rint(Omega).astype(int))
        else:
            meas = Measurement(q, omega, Omega)
        step_both(fast, ref, meas, reference)


def test_a_replaced_parameter_takes_effect():
    # T_body is linear in K and tau_hat: replacing them changes it by exactly -dK s - d_tau
    for compiled in (True, False):
        law = make_law(kind='smc_disturbance', s_gate=0.0, compiled=compiled)   # gate shut
        rng = np.random.default_rng(12)
        q, omega, Omega, reference = random_inputs(rng, T.section6_path(), near=1.0)
        meas = Measurement(q, omega, Omega)
        before = law.compute(0.0, meas, reference).telemetry
        dK, d_tau = np.array([1.0, -0.5, 2.0]), np.array([0.01, 0.02, -0.03])
        law.gains = SlidingGains(lam=law.gains.lam, K=law.gains.K + dK, P=law.gains.P,
                                 phi=law.gains.phi)
        law.estimators.tau_hat = law.estimators.tau_hat + d_tau
        after = law.compute(0.0, meas, reference).telemetry
        np.testing.assert_allclose(after.T_body - before.T_body, -dK * before.s - d_tau,
                                   rtol=0, atol=1e-12)
        assert not np.array_equal(after.T_body, before.T_body)


def test_fortran_ordered_and_non_symmetric_inertia():
    J_F = np.asfortranarray(10.0 * J + np.diag([0.0, 0.1, 0.2]) + 0.01 * np.triu(np.ones(3)))
    fast, ref = twins(kind='smc', J_hat0=J_F)
    rng = np.random.default_rng(9)
    for _ in range(50):
        q, omega, Omega, reference = random_inputs(rng, T.section6_path())
        step_both(fast, ref, Measurement(q, omega, Omega), reference)


def test_zero_boundary_layer_raises_on_both_paths():
    fast, ref = twins(kind='smc')
    for law in (fast, ref):
        law.gains = SlidingGains(lam=1.0, K=law.gains.K, P=law.gains.P, phi=0.0)
    meas = Measurement(Q.IDENTITY.copy(), np.array([0.1, 0.0, 0.0]), np.zeros(3))
    reference = T.Reference(Q.IDENTITY.copy(), np.zeros(3), np.zeros(3))
    for law in (fast, ref):
        with pytest.raises(ZeroDivisionError):
            law.compute(0.0, meas, reference)


@pytest.mark.parametrize('field', ['q', 'omega', 'Omega', 'q_d', 'omega_d'])
def test_wrong_sizes_are_refused_on_both_paths(field):
    # the compiled code does not check bounds itself: a short array must not be read past
    q, omega, Omega, reference = random_inputs(np.random.default_rng(13), T.section6_path())
    values = dict(q=q, omega=omega, Omega=Omega, q_d=reference.q_d, omega_d=reference.omega_d)
    values[field] = values[field][:-1]
    meas = Measurement(values['q'], values['omega'], values['Omega'])
    r = T.Reference(values['q_d'], values['omega_d'], reference.omega_dot_d)
    for law in twins(kind='adaptive_sliding'):
        with pytest.raises(ValueError):
            law.compute(0.0, meas, r)


def _fields(layout_names):
    return [(name, getattr(L, name)) for name in layout_names]


@pytest.mark.parametrize('prefix, total', [('C_', L.N_CONFIG), ('OUT_', L.N_OUT)])
def test_layouts_tile_their_vectors(prefix, total):
    # every element belongs to exactly one named field
    names = [n for n in dir(L) if n.startswith(prefix)]
    assert len(names) >= 10
    owner = [None] * total
    for name, field in _fields(names):
        idx = range(total)[field] if isinstance(field, slice) else [field]
        for i in idx:
            assert owner[i] is None, (name, owner[i])
            owner[i] = name
    assert None not in owner


def test_the_configuration_vector_round_trips():
    law = make_law(kind='adaptive_sliding', switching='sgn', equivalent_acceleration='paper',
                   damping='absolute', decorrelated_regressor=True, freeze_on_saturation=False)
    tuples = law.configuration()
    c = L.pack_config(*tuples)
    assert c.shape == (L.N_CONFIG,)
    assert L.unpack_config(c) == tuples                  # interpreted
    assert L.unpack_config(list(c)) == tuples
    # and the values are the parameters, not placeholders
    lam, phi, use_sgn, paper, J_w, K, P, volts_per_Nm, c_d, e_max, absolute = tuples[0]
    assert (lam, phi, use_sgn, paper, absolute, e_max) == (1.3, 0.02, True, True, True, 40.0)
    assert K == (4.0, 3.0, 5.0) and P == (0.5, 0.4, 0.6) and J_w == tuple(J_W)
    np.testing.assert_allclose(volts_per_Nm, 5.9935 / (28.053 * J_W), rtol=1e-15)
    np.testing.assert_allclose(c_d, J_W / 5.9935, rtol=1e-15)
    inertia, disturbance, decorrelated, freeze, s_gate, Gamma, Gamma1, est_J_w, floor = \
        tuples[2]
    assert (inertia, disturbance, decorrelated, freeze, s_gate) == (True, True, True, False, 0.1)
    np.testing.assert_allclose(Gamma, 3e5 * np.array([1.0, 0.01, 0.02, 1.0, 0.03, 1.0]))
    assert Gamma1 == (20.0, 15.0, 25.0) and est_J_w == tuple(J_W)
    np.testing.assert_allclose(floor, 0.01 * (10.0 * np.diag(J) - J_W), rtol=1e-15)
    assert tuples[1] is True and tuples[3] == 0.01
