"""Benchmark: the Fig. 6 scenario in process (100 s at 100 Hz control, 5 RK4 sub-steps).

Prints, for the project's plant (compiled RK4 kernel) and, side by side in the same run, the
baseline of the same loop integrating the readable numpy reference model with the generic
Python RK4 (over a shorter run, since it is much slower), the steps per second, the wall and
CPU time of a 100 s run and the real-time factor; then the peak Python heap of a 100 s and a
400 s run (tracemalloc) to show that memory stays flat with run length; then the tracking
accuracy of every paper scenario of config/scenarios (in process, perfect measurements or the
sensor models each file asks for): the RMS attitude error after the transient per axis, one
figure per scenario without a stated target (``accuracy.<scenario>``, the largest axis).
Target: 100 s of simulated time in <= 1 s of wall time (>= 100x real time), the
median of the interleaved runs; it goes to bench/report.py's table (exit status 1 when missed).

    .venv/bin/python bench/bench_scenario.py [--quick]
"""
import argparse
import glob
import os
import statistics
import sys
import time
import tracemalloc

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'src', 'testbed_bringup'))

import report  # noqa: E402

from testbed_bringup.run_in_process import run_scenario  # noqa: E402
from testbed_bringup.scenario_config import load_scenario  # noqa: E402

SCENARIOS = os.path.join(HERE, '..', 'config', 'scenarios')
FIG6 = os.path.join(SCENARIOS, 'fig6.yaml')
AXES = ('roll', 'pitch', 'yaw')


class _GenericDisturbance:
    """Hides ``split`` so the plant falls back to the generic integrator (the baseline)."""

    def __init__(self, inner):
        self.inner = inner

    def __call__(self, t, q):
        return self.inner(t, q)


def timed(scenario):
    w0, c0 = time.perf_counter(), time.process_time()
    res = run_scenario(scenario, record=True)
    return res, time.perf_counter() - w0, time.process_time() - c0


def accuracy(rep):
    """One ``accuracy.<scenario>`` figure per paper scenario: RMS error after the transient."""
    print('tracking accuracy, RMS attitude error after the transient (deg), in process:')
    for path in sorted(glob.glob(os.path.join(SCENARIOS, '*.yaml'))):
        name = os.path.splitext(os.path.basename(path))[0]
        m = run_scenario(load_scenario(path), record=False).metrics
        rms = [m['axes'][a]['rms_after_transient_deg'] for a in AXES]
        print(f'  {name:28s} ' + ' / '.join(f'{x:.4f}' for x in rms))
        rep.add(report.Target(
            f'accuracy.{name}', f'{name}: RMS attitude error after {m["transient_s"]:g} s, '
            'largest of roll / pitch / yaw (' + ' / '.join(f'{x:.3g}' for x in rms) + ' deg)',
            max(rms), 'deg', baseline_what='a tracking figure, no speed baseline',
            source=f'config/scenarios/{name}.yaml',
            details={f'rms_after_transient_deg_{a}': x for a, x in zip(AXES, rms)}))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--quick', action='store_true', help='2 runs, no memory figures')
    args = ap.parse_args()
    runs = 2 if args.quick else 5
    rep = report.Report(__file__, quick=args.quick)
    sc = load_scenario(FIG6)
    run_scenario(load_scenario(FIG6), record=False)   # warm-up (numba cache, imports)
    base = load_scenario(FIG6)
    base.simulation.duration_s = 10.0
    base.disturbance = _GenericDisturbance(base.disturbance)
    rows = {'kernel': [], 'baseline': []}
    for _ in range(runs):
        res, wall, cpu = timed(sc)
        rows['kernel'].append((res.steps, wall, cpu))
        res_b, wall_b, cpu_b = timed(base)
        rows['baseline'].append((res_b.steps, wall_b, cpu_b))
    print(f'Fig. 6 scenario, 100 Hz control, 5 RK4 sub-steps, median of {runs} interleaved runs')
    print(f'{"plant integrator":34s} {"steps/s":>9s} {"wall s/100 s":>13s} '
          f'{"CPU s/100 s":>12s} {"real-time x":>12s}')
    speed = {}
    for name, label in (('kernel', 'compiled kernel (project)'),
                        ('baseline', 'numpy reference + Python RK4')):
        steps = rows[name][0][0]
        wall = statistics.median(r[1] for r in rows[name])
        cpu = statistics.median(r[2] for r in rows[name])
        per100 = 10000 / steps
        speed[name] = 100.0 / (wall * per100)
        print(f'{label:34s} {steps / wall:9.0f} {wall * per100:13.3f} {cpu * per100:12.3f} '
              f'{100.0 / (wall * per100):12.1f}')
    ratio = statistics.median(b[1] / b[0] / (k[1] / k[0])
                              for k, b in zip(rows['kernel'], rows['baseline']))
    print(f'baseline / kernel wall time per step (paired median): {ratio:.1f}x')
    rep.add(report.Target(
        'scenario.fig6_in_process', 'Fig. 6 scenario in process (100 s at 100 Hz, 5 RK4 '
        f'sub-steps, recorded), median of {runs} runs', speed['kernel'], 'x real time',
        baseline=speed['baseline'], baseline_what='numpy model + Python RK4',
        source='bench_scenario.py',
        details={'baseline_over_kernel_wall_per_step': ratio}))
    accuracy(rep)
    if args.quick:
        return rep.finish()
    print()
    print('memory (tracemalloc peak of the Python heap during one run, plots recorded):')
    for duration in (100.0, 400.0):
        s = load_scenario(FIG6)
        s.simulation.duration_s = duration
        tracemalloc.start()
        run_scenario(s, record=True)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        print(f'  {duration:5.0f} s run: peak {peak / 1e6:6.2f} MB')
    return rep.finish()


if __name__ == '__main__':
    sys.exit(main())
