"""Lockstep Fig. 6 over DDS (bench_graph section 3, LeanExecutor), old tree vs this tree,
alternating in one run so machine load hits both alike.

``old`` is ``src/`` at ``bench_hotpath.BASE`` (git archive, first on ``PYTHONPATH``; the node
processes inherit it), ``new`` the checkout. Each run prints the loop's wall time (first to last
period) and its speed in x real time.

No target of its own (the 10x real time of the lockstep run is judged in bench_graph's
``graph.lockstep_fig6``): bench/report.py's table shows the loop's speed, new against old, as
a figure without a target (info). Without the old tree the baseline is absent.

    .venv/bin/python bench/bench_hotpath_lockstep.py [--rounds 2] [--quick]
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import bench_hotpath as hp  # noqa: E402
import report  # noqa: E402

# One lockstep run in a fresh process (as testbed-main runs it: no state of an earlier
# measurement in the process); argv: the scenario file, the executor ('lean' or 'standard').
RUN = r"""
import json, os, sys, tempfile, time
os.environ['ATTITUDE_EXECUTOR'] = sys.argv[2]
try:                                   # a tree from before the module names of today
    from testbed_bringup.graph_run import run_graph
except ImportError:
    from testbed_bringup.run_on_graph import run_graph
from testbed_bringup.scenario_config import load_scenario
import sim_plant
with tempfile.TemporaryDirectory() as tmp:
    t0 = time.perf_counter()
    res = run_graph(load_scenario(sys.argv[1]), workdir=tmp, record=False, progress=False)
    wall = time.perf_counter() - t0
g = res.metrics['graph']
print(json.dumps({'src': sim_plant.__path__[0], 'wall': wall, 'loop': g['loop_wall_s'],
                  'lost': g['periods_lost'], 'steps': res.steps,
                  'rms': [res.metrics['axes'][a]['rms_deg'] for a in ('roll', 'pitch', 'yaw')]}))
"""


def run(src, numba_cache=None, executor='lean'):
    """One lockstep Fig. 6 run over DDS on the packages under ``src`` (first on PYTHONPATH,
    which the node processes inherit), in a process of its own: wall (with node start-up) and
    loop seconds, periods lost, steps, RMS errors.
    """
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(os.path.join(src, p) for p in hp.PACKAGES)
    env.setdefault('ROS_DOMAIN_ID', str(60 + os.getpid() % 40))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if numba_cache:
        env['NUMBA_CACHE_DIR'] = numba_cache
    fig6 = os.path.join(hp.REPO, 'config', 'scenarios', 'fig6.yaml')
    proc = subprocess.run([sys.executable, '-c', RUN, fig6, executor], env=env,
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise SystemExit(f'run on {src} failed:\n{proc.stderr[-3000:]}')
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--rounds', type=int, default=2)
    ap.add_argument('--quick', action='store_true', help='1 round')
    args = ap.parse_args()
    if args.quick:
        args.rounds = 1
    rep = report.Report(__file__, quick=args.quick)
    out = {'old': [], 'new': []}
    with tempfile.TemporaryDirectory(prefix='hotpath_base_') as tmp:
        base_src, why = hp.base_tree(tmp)
        for _ in range(args.rounds):
            if base_src:
                out['old'].append(run(base_src, os.path.join(tmp, 'numba_cache')))
            out['new'].append(run(os.path.join(hp.REPO, 'src')))
    print(f'lockstep Fig. 6 over DDS, LeanExecutor, 100 s at 100 Hz; old = {hp.BASE}, '
          'new = this checkout, alternating')
    for which in ('old', 'new'):
        for r in out[which]:
            print(f'   {which}: loop {r["loop"]:6.2f} s ({100 / r["loop"]:5.1f}x real time), '
                  f'{r["wall"]:6.2f} s incl. start-up; periods lost {r["lost"]}; RMS '
                  f'{", ".join(f"{x:.6f}" for x in r["rms"])} deg')
    same = all(a['rms'] == b['rms'] for a in out['old'] for b in out['new'])
    print(f'   RMS errors of old and new identical: {same}')

    def speed(which):
        return statistics.median(100 / r['loop'] for r in out[which]) if out[which] else None
    rep.add(report.Target(
        'hotpath.lockstep_loop', 'lockstep Fig. 6 over DDS, LeanExecutor, the loop (first to '
        f'last period), median of {args.rounds}', speed('new'), 'x real time',
        baseline=speed('old'),
        baseline_what=f'tree at {hp.BASE}' if base_src else why,
        source='bench_hotpath_lockstep.py (figures only; 10x judged in graph.lockstep_fig6)',
        note='' if same else 'the RMS errors of old and new differ',
        details={'new_loop_s': [r['loop'] for r in out['new']],
                 'old_loop_s': [r['loop'] for r in out['old']],
                 'periods_lost_new': [r['lost'] for r in out['new']]}))
    return rep.finish()


if __name__ == '__main__':
    sys.exit(main())
