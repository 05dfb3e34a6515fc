"""Per-step cost of SlidingModeController.compute: the interpreted path
(``compute_interpreted``, the law's functions run by the interpreter) vs the compiled period
(``compute``), side by side in the same run, for every law variant, on states near the sliding
surface (the estimators' gate opens) and far from it. Also checks that both give the same
numbers (exit status 1 when not). No speed target is stated: bench/report.py's table shows the
Fig. 6 law (adaptive, near the surface) against the interpreted path as a figure without a
target (info).

    .venv/bin/python bench/bench_law_kernel.py [--steps N] [--repeats R]
"""
import argparse
import math
import statistics
import sys
import time

import numpy as np

from testbed_common import quaternion as Q
from attitude_control import trajectories as T
from attitude_control.laws import Measurement, sliding_law
from attitude_control.laws.actuator import ActuatorModel
from attitude_control.laws.adaptation import AdaptationParams
from attitude_control.laws.sliding_mode import SlidingGains, SlidingModeController

import report

J = np.array([[0.4, -0.0016, 0.0174], [-0.0016, 3.3033, 0.0088], [0.0174, 0.0088, 3.3687]])
J_W = np.full(3, 0.00172)

VARIANTS = [
    ('smc sat', dict(kind='smc')),
    ('smc sgn', dict(kind='smc', switching='sgn')),
    ('smc paper', dict(kind='smc', equivalent_acceleration='paper')),
    ('smc_tau_hat', dict(kind='smc_disturbance')),
    ('adaptive', dict(kind='adaptive_sliding')),
    ('adaptive paper', dict(kind='adaptive_sliding', equivalent_acceleration='paper')),
    ('adaptive decorrelated', dict(kind='adaptive_sliding', decorrelated_regressor=True)),
]


def make_law(kind, switching='sat', equivalent_acceleration='exact',
             decorrelated_regressor=False):
    act = ActuatorModel(J_w=J_W, T_m=np.full(3, 5.9935), K_G=np.full(3, 28.053), e_max=40.0)
    gains = SlidingGains(lam=1.0, K=np.full(3, 4.0), P=np.full(3, 0.5), phi=0.02,
                         switching=switching, equivalent_acceleration=equivalent_acceleration)
    adapt = AdaptationParams(Gamma=3e5 * np.array([1.0, 0.01, 0.01, 1.0, 0.01, 1.0]),
                             Gamma1=np.full(3, 20.0), s_gate=0.1,
                             freeze_on_saturation=False,
                             decorrelated_regressor=decorrelated_regressor)
    return SlidingModeController(kind, act, 10.0 * J, gains, 0.01,
                                 adapt if kind != 'smc' else None,
                                 adapt_inertia=kind == 'adaptive_sliding',
                                 adapt_disturbance=kind != 'smc')


def inputs(n, near, seed=0):
    rng = np.random.default_rng(seed)
    traj = T.section6_path()
    out = []
    for k in range(n):
        ref = traj.reference(0.01 * k)
        dq = Q.axis_angle(rng.normal(size=3), 0.01 if near else 1.0)
        q = Q.qmul(dq, ref.q_d)
        omega = Q.attitude_matrix(dq) @ ref.omega_d + rng.normal(scale=1e-3 if near else 0.1,
                                                                 size=3)
        out.append((Measurement(q, omega, rng.normal(scale=100.0, size=3)), ref))
    return out


def time_per_step(fn, data):
    t0 = time.perf_counter()
    for meas, ref in data:
        fn(0.0, meas, ref)
    return (time.perf_counter() - t0) / len(data) * 1e6


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--steps', type=int, default=5000)
    ap.add_argument('--repeats', type=int, default=5)
    ap.add_argument('--quick', action='store_true', help='1000 steps, 3 repeats')
    args = ap.parse_args()
    if args.quick:
        args.steps, args.repeats = min(args.steps, 1000), min(args.repeats, 3)
    rep = report.Report(__file__, quick=args.quick)
    t0 = time.perf_counter()
    sliding_law.warm_up()
    make_law('adaptive_sliding').compute(0.0, *inputs(1, True)[0])
    print(f'compiled period ready (load or compile) in {time.perf_counter() - t0:.2f} s')
    print(f'{"variant":24s} {"states":6s} {"python us":>10s} {"kernel us":>10s} {"speed-up":>9s}'
          f' {"adapting":>8s}')
    worst = 0.0
    figures = {}
    for name, options in VARIANTS:
        for near in (True, False):
            data = inputs(args.steps, near)
            old, new = make_law(**options), make_law(**options)
            # the same numbers (one pass, both laws from the same state)
            adapting = 0
            for meas, ref in data[:500]:
                a = new.compute(0.0, meas, ref)
                b = old.compute_interpreted(0.0, meas, ref)
                adapting += a.telemetry.adapting
                for x, y in ((a.e_a, b.e_a), (a.telemetry.s, b.telemetry.s),
                             (a.telemetry.T_body, b.telemetry.T_body)):
                    d = np.abs(x - y) / np.maximum(np.abs(y), 1e-300)
                    worst = max(worst, float(np.max(d)))
            t_old, t_new = [], []
            for _ in range(args.repeats):               # alternating, the same states
                old.reset()
                new.reset()
                t_old.append(time_per_step(old.compute_interpreted, data))
                t_new.append(time_per_step(new.compute, data))
            o, n = statistics.median(t_old), statistics.median(t_new)
            figures[f'{name}, {"near" if near else "far"}'] = {'python_us': o, 'kernel_us': n}
            print(f'{name:24s} {"near" if near else "far":6s} {o:10.2f} {n:10.2f} '
                  f'{o / n:8.1f}x {adapting / 5:7.0f}%')
    print(f'max relative difference kernel vs Python: {worst:.3g}')
    fig6 = figures['adaptive, near']
    rep.add(report.Target(
        'law_kernel.adaptive', 'SlidingModeController.compute, adaptive (the Fig. 6 law), states '
        f'near the surface, median of {args.repeats}', fig6['kernel_us'], 'us',
        baseline=fig6['python_us'], baseline_what='compute_interpreted',
        source='bench_law_kernel.py (figures only)',
        note='' if worst == 0.0 else f'kernel vs Python differ by {worst:.3g} (relative)',
        details={'variants': figures, 'max_relative_difference': worst}))
    status = rep.finish()
    return status if worst == 0.0 or not math.isfinite(worst) else 1


if __name__ == '__main__':
    sys.exit(main())
