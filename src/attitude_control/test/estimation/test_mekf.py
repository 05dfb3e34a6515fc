"""MEKF accuracy against ground truth (Fig. 6 manoeuvre), bias estimation, covariance health,
TRIAD and the ahrs baseline conversion.
"""
import importlib.util
import math

from estimation_sim import attitude_errors_deg, fig6_truth, run_filter, simulate
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from testbed_common import quaternion as qa
from attitude_control.estimation.baseline import ahrs_from_paper, MadgwickBaseline, \
    paper_from_ahrs
from attitude_control.estimation.mekf import MEKF, MekfParams
from attitude_control.estimation.triad import triad
from sim_plant.sensors import GY80Params

DEG = math.pi / 180.0


def rms(x):
    return float(np.sqrt(np.nanmean(np.square(x))))


def test_truth_helper_is_consistent():
    """The analytic body rates integrate the analytic attitude (q_dot = 1/2 w (x) q)."""
    for t in (0.0, 7.3, 41.0, 88.8):
        h = 1e-5
        q_dot = (fig6_truth(t + h)[0] - fig6_truth(t - h)[0]) / (2 * h)
        q, w = fig6_truth(t)
        np.testing.assert_allclose(q_dot, qa.derivative(q, w), atol=1e-8)
    # Euler convention against scipy ('ZYX' intrinsic = 3-2-1)
    q = qa.from_euler_321(0.3, -0.4, 0.5)
    r = Rotation.from_euler('ZYX', [0.3, -0.4, 0.5])
    np.testing.assert_allclose(abs(np.dot(q, qa.from_rotation(r))), 1.0, atol=1e-12)


@pytest.mark.skipif(importlib.util.find_spec('attitude_control.trajectories') is None,
                    reason='trajectories module not written yet')
def test_truth_helper_matches_trajectories_module():
    """Cross-check with the project's analytic trajectory module, when it exists."""
    from attitude_control import trajectories
    if hasattr(trajectories, 'section6_path'):
        traj = trajectories.section6_path()
    elif hasattr(trajectories, 'make_trajectory'):
        traj = trajectories.make_trajectory('section6')
    else:
        pytest.skip('no section-6 trajectory in attitude_control.trajectories')
    from estimation_sim import Q_TILT
    for t in (0.0, 12.5, 60.0):
        ref = traj.reference(t)
        q_d, w_d = (ref.q_d, ref.omega_d) if hasattr(ref, 'q_d') else ref[:2]
        q, w = fig6_truth(t)
        assert abs(np.dot(qa.qmul(q_d, Q_TILT), q)) == pytest.approx(1.0, abs=1e-9)
        np.testing.assert_allclose(w_d, w, atol=1e-9)


@pytest.fixture(scope='module')
def fig6_results(fig6_data):
    d = fig6_data
    mekf = MEKF()
    q_ekf, bias = run_filter(mekf, d)
    madg = {}
    for gain in (0.041, 0.15, 0.3, 0.6):
        q_m, _ = run_filter(MadgwickBaseline(gain=gain), d)
        madg[gain] = attitude_errors_deg(q_m, d['q_true'])
    return d, mekf, attitude_errors_deg(q_ekf, d['q_true']), bias, madg


def test_fig6_attitude_accuracy_and_baseline(fig6_results):
    d, mekf, err, _, madg = fig6_results
    after = d['t'] > 20.0
    ekf_rms = rms(err[after])
    madg_rms = {g: rms(e[after]) for g, e in madg.items()}
    print(f'\nFig. 6 manoeuvre, 200 Hz, 100 s, GY-80 model seed 1: attitude error RMS after 20 s: '
          f'MEKF {ekf_rms:.3f} deg (max {np.nanmax(err[after]):.3f}); ahrs Madgwick '
          + ', '.join(f'gain {g}: {v:.3f} deg' for g, v in madg_rms.items()))
    assert not np.isnan(err[after]).any()
    assert ekf_rms <= 0.3
    assert ekf_rms < min(madg_rms.values())
    assert mekf.counters['mag_accepted'] > 6000 and mekf.counters['accel_accepted'] > 19000


def test_fig6_gyro_bias_converges(fig6_results):
    d, _, _, bias, _ = fig6_results
    k30 = int(np.searchsorted(d['t'], 30.0))
    true_b = d['bias_true']
    assert np.linalg.norm(true_b[0]) > 1.0 * DEG          # a real, large bias to find
    err_dps = np.abs(bias - true_b) / DEG
    print(f'\nbias truth {np.round(true_b[k30] / DEG, 3)} dps, estimate at 30 s '
          f'{np.round(bias[k30] / DEG, 3)} dps, error {np.round(err_dps[k30], 4)} dps, '
          f'max error after 30 s {np.max(err_dps[k30:]):.4f} dps')
    assert np.all(err_dps[k30:] <= 0.05)


@pytest.mark.parametrize('rate_Hz,seed', [(100.0, 2), (400.0, 3)])
def test_other_rates_and_seeds(rate_Hz, seed):
    d = simulate(rate_Hz=rate_Hz, duration_s=40.0, seed=seed,
                 params=GY80Params(gyro_sensitivity_error_max=0.02 if seed == 3 else 0.0))
    mekf = MEKF()
    q, bias = run_filter(mekf, d)
    err = attitude_errors_deg(q, d['q_true'])
    after = d['t'] > 20.0
    print(f'\n{rate_Hz:.0f} Hz seed {seed}: RMS {rms(err[after]):.3f} deg')
    assert rms(err[after]) <= 0.3
    k30 = int(np.searchsorted(d['t'], 30.0))
    tol = 0.05 if seed != 3 else 0.25     # +-2 % scale error shows up as a rate-dependent bias
    assert np.all(np.abs(bias[k30:] - d['bias_true'][k30:]) / DEG <= tol)


def test_covariance_symmetric_positive_definite_and_consistent(fig6_data):
    """Over the whole run P stays SPD and the errors are consistent with the reported sigma."""
    d = fig6_data
    mekf = MEKF()
    n = len(d['t'])
    nees = []
    for k in range(n):
        m = d['mag'][k]
        mekf.step(d['t'][k], d['gyro'][k], d['accel'][k], None if np.isnan(m[0]) else m)
        if k % 200 == 0:
            P = mekf.P
            np.testing.assert_array_equal(P, P.T)
            assert np.linalg.eigvalsh(P).min() > 0.0
            if d['t'][k] > 20.0:
                # attitude error in body axes: q_true = dq (x) q_hat  ->  dq = q_true (x) q_hat^-1
                dq = qa.qmul(d['q_true'][k], qa.conj(mekf.q))
                dth = 2.0 * dq[1:] * np.sign(dq[0])
                nees.append(dth @ np.linalg.solve(mekf.attitude_covariance_rad2, dth))
    # chi-square, 3 dof: the filter is tuned conservatively, it must not be over-confident
    assert np.mean(nees) < 3.0 * 3.0


def test_covariance_spd_over_long_static_run():
    """30 min at rest with updates at 100 Hz: P stays SPD and bounded (no blow-up, no collapse)."""
    from sim_plant.sensors import GY80Model
    model = GY80Model(GY80Params(), seed=9)
    q0 = qa.from_euler_321(1.0, 0.3, -0.2)
    samples = [model.sample(k * 0.01, q0, np.zeros(3)) for k in range(3000)]
    mekf = MEKF()
    k = 0
    for rep in range(60):                      # reuse the 30 s of samples, stamps keep going
        for s in samples:
            mekf.step(k * 0.01, s.gyro_rad_s, s.accel_m_s2, s.mag_T if s.mag_new else None)
            k += 1
        ev = np.linalg.eigvalsh(mekf.P)
        assert ev.min() > 0.0 and ev.max() < (10 * DEG) ** 2
        np.testing.assert_array_equal(mekf.P, mekf.P.T)
    assert mekf.rejected_total() == 0


def test_triad_against_scipy():
    rng = np.random.default_rng(0)
    r1, r2 = np.array([0.0, 0.0, 1.0]), np.array([2.2e-5, 0.0, -4.2e-5])
    for _ in range(20):
        rot = Rotation.random(random_state=rng.integers(1 << 30))   # body -> lab
        b1, b2 = rot.inv().apply(r1), rot.inv().apply(r2)
        q = triad(b1 * 9.8, b2, r1, r2)
        assert abs(np.dot(q, qa.from_rotation(rot))) == pytest.approx(1.0, abs=1e-9)
        np.testing.assert_allclose(qa.attitude_matrix(q) @ r1, b1, atol=1e-12)
    assert triad([0, 0, 1], [0, 0, 2], r1, r2) is None
    assert triad([0, 0, 0], [1, 0, 0], r1, r2) is None
    assert triad([np.nan, 0, 1], [1, 0, 0], r1, r2) is None


def test_ahrs_quaternion_conversion():
    """ahrs' quaternion is the body -> earth Hamilton quaternion: the DCM equals A(q)^T."""
    from ahrs.common.quaternion import Quaternion
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = qa.normalize(rng.normal(size=4))
        dcm = Quaternion(ahrs_from_paper(q)).to_DCM()
        np.testing.assert_allclose(dcm, qa.attitude_matrix(q).T, atol=1e-12)
        np.testing.assert_allclose(dcm, qa.to_rotation(q).as_matrix(), atol=1e-12)
        back = paper_from_ahrs(-ahrs_from_paper(q))
        assert back[0] >= 0.0 and abs(np.dot(back, q)) == pytest.approx(1.0)


def test_madgwick_earth_frame_is_the_lab_frame():
    """At rest, ahrs' Madgwick converges to the true attitude in our lab frame (z up, x north)."""
    q_true = qa.from_euler_321(0.7, 0.2, -0.3)
    A = qa.attitude_matrix(q_true)
    acc, mag = A @ [0.0, 0.0, 9.80665], A @ np.array([2.2e-5, 0.0, -4.2e-5])
    f = MadgwickBaseline(gain=0.1)
    f.step(0.0, np.zeros(3), acc, mag)
    f._q_ahrs = ahrs_from_paper(qa.from_euler_321(0.5, 0.3, -0.2))   # start 0.2 rad off
    for k in range(1, 3000):
        f.step(k * 0.01, np.full(3, 1e-9), acc, mag)
    assert qa.error_angle(qa.qmul(f.q, qa.conj(q_true))) < 0.2 * DEG


def test_mekf_lab_frame_and_reference_choice():
    """A configured field with a y component: TRIAD puts lab x along that azimuth as given."""
    b_lab = np.array([1.5e-5, 1.5e-5, -4.0e-5])
    q_true = qa.from_euler_321(-0.4, 0.1, 0.6)
    A = qa.attitude_matrix(q_true)
    f = MEKF(MekfParams(mag_reference_lab_T=tuple(b_lab), startup_samples=20))
    for k in range(200):
        f.step(k * 0.01, np.zeros(3), A @ [0, 0, 9.80665], A @ b_lab)
    assert f.valid
    assert qa.error_angle(qa.qmul(f.q, qa.conj(q_true))) < 1e-6
    np.testing.assert_allclose(f.mag_reference_lab, b_lab / np.linalg.norm(b_lab), atol=1e-9)
