"""Benchmark: cost of one estimator update in Python, MEKF beside the ahrs Madgwick baseline.

One update = gyro propagation + accelerometer vector update + magnetometer vector update (the
magnetometer is given at every sample here, the worst case). Both filters process the same
GY-80 model samples of the paper's Fig. 6 manoeuvre (400 Hz), side by side in the same run.
Prints the figures (median over repeats of the mean time per sample); not a test. Target: one
MEKF update within a budget of 100 us (median), in bench/report.py's table (exit status 1 when
missed).

Run: .venv/bin/python bench/bench_estimator.py [--quick]
"""
import argparse
import math
import statistics
import sys
import time

import numpy as np

from testbed_common import quaternion as qa
from attitude_control.estimation.baseline import MadgwickBaseline
from attitude_control.estimation.mekf import MEKF
from sim_plant.sensors import GY80Model, GY80Params

import report

RATE_HZ = 400.0
N = 4000
REPEATS = 7


def samples():
    model = GY80Model(GY80Params(mag_odr_Hz=0.0), seed=1)
    out = []
    for k in range(N):
        t = k / RATE_HZ
        psi, dpsi = math.sin(0.1257 * t), 0.1257 * math.cos(0.1257 * t)
        th, dth = math.cos(0.0785 * t), -0.0785 * math.sin(0.0785 * t)
        ph, dph = -math.sin(0.1047 * t), -0.1047 * math.cos(0.1047 * t)
        w = [dph - dpsi * math.sin(th), dth * math.cos(ph) + dpsi * math.sin(ph) * math.cos(th),
             -dth * math.sin(ph) + dpsi * math.cos(ph) * math.cos(th)]
        s = model.sample(t, qa.from_euler_321(psi, th, ph), w)
        out.append((t, s.gyro_rad_s, s.accel_m_s2, s.mag_T))
    return out


def run_once(f, data, warm=200):
    """Mean per-sample time (s) of f.step over data after ``warm`` samples."""
    for t, g, a, m in data[:warm]:
        f.step(t, g, a, m)
    t0 = time.perf_counter()
    for t, g, a, m in data[warm:]:
        f.step(t, g, a, m)
    return (time.perf_counter() - t0) / (len(data) - warm)


def time_parts(data, warm=200):
    """Per-sample time (s) of the three parts of the MEKF step, timed inside the same loop."""
    f = MEKF()
    for t, g, a, m in data[:warm]:
        f.step(t, g, a, m)
    pc = time.perf_counter
    tp = ta = tm = 0.0
    for t, g, a, m in data[warm:]:
        t0 = pc()
        f.predict(t, g)
        t1 = pc()
        f.update_accel(a)
        t2 = pc()
        f.update_mag(m)
        t3 = pc()
        tp, ta, tm = tp + t1 - t0, ta + t2 - t1, tm + t3 - t2
    n = len(data) - warm
    return tp / n, ta / n, tm / n, f


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--quick', action='store_true', help='3 repeats')
    args = ap.parse_args()
    repeats = 3 if args.quick else REPEATS
    rep = report.Report(__file__, quick=args.quick)
    report.need('ahrs', 'the ahrs package (the Madgwick baseline)', report.pip('AHRS==0.4.0'))
    data = samples()
    ekf, mad = [], []
    for _ in range(repeats):       # alternate so that both see the same machine load
        ekf.append(run_once(MEKF(), data))
        mad.append(run_once(MadgwickBaseline(gain=0.3), data))
    t_pred, t_acc, t_mag, f = time_parts(data)
    e_med, m_med = statistics.median(ekf), statistics.median(mad)
    print(f'samples: {N} at {RATE_HZ:.0f} Hz (Fig. 6 manoeuvre, GY-80 model), '
          f'mag at every sample, {repeats} alternating repeats, numpy {np.__version__}, '
          f'load average {open("/proc/loadavg").read().split()[0]}')
    print(f'MEKF     one update (propagate + accel + mag): median {e_med * 1e6:6.1f} us, '
          f'min {min(ekf) * 1e6:6.1f} us -> {e_med * RATE_HZ * 100:.2f} % of a core at '
          f'{RATE_HZ:.0f} Hz')
    print(f'         parts: propagate {t_pred * 1e6:.1f} us, accel update {t_acc * 1e6:.1f} us, '
          f'mag update {t_mag * 1e6:.1f} us (accepted {f.counters["accel_accepted"]}/'
          f'{f.counters["mag_accepted"]})')
    print(f'Madgwick one update (ahrs 0.4.0 updateMARG + wrapper): median {m_med * 1e6:6.1f} us, '
          f'min {min(mad) * 1e6:6.1f} us -> {m_med * RATE_HZ * 100:.2f} % of a core')
    print(f'ratio MEKF / Madgwick (medians): {e_med / m_med:.2f}; MEKF budget 100 us: '
          f'{"met" if e_med <= 100e-6 else "NOT met"}')
    rep.add(report.Target(
        'estimator.mekf_update', 'MEKF, one update (propagate + accel + mag), median over '
        f'{repeats} repeats', e_med * 1e6, 'us', baseline=m_med * 1e6,
        baseline_what='ahrs Madgwick, same samples',
        source='bench_estimator.py ("MEKF budget 100 us"); docs/estimation.md',
        details={'mekf_min_us': min(ekf) * 1e6, 'madgwick_min_us': min(mad) * 1e6,
                 'parts_us': {'propagate': t_pred * 1e6, 'accel': t_acc * 1e6,
                              'mag': t_mag * 1e6}}))
    return rep.finish()


if __name__ == '__main__':
    sys.exit(main())
