"""CPU cost of one lockstep period on the critical path, in process and without DDS.

The Fig. 6 scenario (adaptive-sliding, J_hat(0) = 10 J, harmonic disturbance) as the graph runs
it, plant and controller coupled in a closed loop, each part timed per period:

* plant ``SimRuntime.command`` (parse, hold, RK4 period, GY-80 + encoder sampling, snapshot),
  with the sensor model as ``bench_graph`` section 3 runs it (noise and encoder quantisation
  off) and as the main job runs it (GY-80 noise, bias, quantisation, encoder quantisation on);
* the plant node's message building of one instant (wheels/state, imu/data, ground truth,
  /clock; ``sim_plant.nodes.plant_messages``: message objects before, serialized CDR since);
* the controller: unpacking and checking imu/data and wheels/state (the node's
  ``conversions`` on objects before, ``cdr_fields`` on the CDR since, and ``plausibility``),
  then ``ControllerRuntime.on_attitude / on_wheels / step``.

Old and new side by side in the same run: the worker runs once on the checked-out ``src/`` and
once on a copy of ``src/`` at ``BASE`` (``git archive``, put first on ``PYTHONPATH``, which
wins over the editable installs), alternating. The commands of both are compared: the
optimisation must not change the results beyond float rounding.

No speed target is stated; bench/report.py's
table shows the sum of the medians per period, new against old, as figures without a target
(info). Without git or without ``BASE`` in the clone the old tree's baseline is absent.

    .venv/bin/python bench/bench_hotpath.py [--quick]    # old vs new table
    .venv/bin/python bench/bench_hotpath.py --profile plant|controller   # cProfile, this tree
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time

import report

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, '..'))
BASE = '7fd5802'          # the commit before the hot-path work
PACKAGES = ('attitude_control', 'sim_plant', 'testbed_bringup', 'testbed_drivers')
N_PERIODS = 3000          # 30 s of the scenario per run
REPEATS = 3


# ---------------------------------------------------------------------------- worker
def first(*names):
    """The first of the modules ``names`` that imports: the old tree's name first (it has
    only that one), then today's.
    """
    import importlib
    for name in names[:-1]:
        try:
            return importlib.import_module(name)
        except ImportError:
            pass
    return importlib.import_module(names[-1])


def _checks():
    m = first('attitude_control.input_checks', 'attitude_control.plausibility')
    return m.check_attitude, m.check_wheels


def build(noise):
    """(SimRuntime, ControllerRuntime) of Fig. 6 as the graph builds them."""
    try:                                         # the parameter schemas
        from attitude_control.controller_schema import build_runtime, parameter_values
        from sim_plant import plant_schema
        from testbed_bringup.node_parameters_from_scenario import controller_params, plant_params
        PARAMETERS = None
        plant_defaults, plant_load = plant_schema.SCHEMA.defaults, plant_schema.load
    except ImportError:                          # before the schema modules were named so
        from sim_plant import ros_params
        from testbed_bringup.graph_params import controller_params, plant_params
        plant_defaults, plant_load = ros_params.defaults, ros_params.load
        try:
            from attitude_control.controller_params import build_runtime, parameter_values
            PARAMETERS = None
        except ImportError:
            try:
                from attitude_control.controller_params import PARAMETERS, build_runtime
            except ImportError:                  # before the parameters left the node module
                from attitude_control.nodes.controller_node import PARAMETERS, build_runtime
    SimRuntime = first('sim_plant.sim_runtime', 'sim_plant.plant_runtime').SimRuntime
    from testbed_bringup.scenario_config import load_scenario
    sc = load_scenario(os.path.join(REPO, 'config', 'scenarios', 'fig6.yaml'))
    pvalues = plant_defaults()
    pvalues.update(plant_params(sc, noise=noise, seed=7))
    rt = SimRuntime(plant_load(pvalues))
    if PARAMETERS is None:
        cvalues = parameter_values(controller_params(sc))
    else:
        cvalues = {name: spec[0] for name, spec in PARAMETERS.items()}
        cvalues.update(controller_params(sc))
    ctl, _ = build_runtime(cvalues)
    return rt, ctl


def closed_loop(noise, n, timed=True):
    """Run n periods; per-period ns of each part and the commands sent."""
    check_attitude, check_wheels = _checks()
    cconv = first('attitude_control.nodes.conversions',
                  'attitude_control.nodes.controller_messages')
    topics = first('attitude_control.nodes.topics', 'testbed_common.nodes.topics')
    finite_or_zero = first('attitude_control.runtime',
                           'attitude_control.controller_runtime').finite_or_zero
    pconv = first('sim_plant.nodes.conversions', 'sim_plant.nodes.plant_messages')
    rt, ctl = build(noise)
    sens = rt.sensors
    clock = time.perf_counter_ns
    parts = {'plant_step': [], 'plant_msgs': [], 'ctl_checks': [], 'ctl_runtime': []}
    commands = []
    rt.lockstep_poll(0.0, True)
    snap = rt.lockstep_poll(10.0, True)
    frames = ('imu_link', 'base_link')
    wall = 10.0
    if hasattr(cconv, 'imu_fields'):             # the inputs as message objects
        imu_fields, wheel_fields = cconv.imu_fields, cconv.wheel_fields
    else:                                        # serialized, read by cdr_fields
        cdr_fields = first('attitude_control.cdr_fields', 'testbed_common.cdr.fields')
        imu_fields, wheel_fields = cdr_fields.imu_fields, cdr_fields.joint_state_fields
    if hasattr(pconv, 'Outgoing'):               # serialized messages (cdr_encode)
        msgs = pconv.Outgoing(sens.orientation_var, sens.imu_data_gyro_var, sens.gyro_var,
                              sens.accel_var, sens.mag_var)
        build_wheels, build_truth, build_clock = (msgs.joint_state, msgs.ground_truth,
                                                  msgs.clock)

        def build_imu(stamp_ns, data):
            return msgs.imu_data(stamp_ns, data)
    elif hasattr(pconv, 'ReusedMessages'):      # reused message objects
        msgs = pconv.ReusedMessages(sens.orientation_var, sens.imu_data_gyro_var,
                                    sens.gyro_var, sens.accel_var, sens.mag_var)
        build_wheels, build_truth, build_clock = (msgs.joint_state, msgs.ground_truth,
                                                  msgs.clock)

        def build_imu(stamp_ns, data):
            return msgs.imu_data(stamp_ns, data)
    else:
        build_wheels, build_truth, build_clock = (pconv.joint_state, pconv.ground_truth,
                                                  pconv.clock)

        def build_imu(stamp_ns, data):
            return pconv.imu_data(stamp_ns, data, sens.orientation_var, sens.imu_data_gyro_var,
                                  sens.accel_var)
    for k in range(n + 1):
        t0 = clock()
        wheels = build_wheels(snap.stamp_ns, snap.wheel_position_rad, snap.wheel_velocity_rad_s)
        imu = build_imu(snap.stamp_ns, snap.imu_data)
        build_truth(snap.stamp_ns, snap.q, snap.omega)
        build_clock(snap.stamp_ns)
        t1 = clock()
        stamp, frame, xyzw, omega = imu_fields(imu)
        q, w = check_attitude(xyzw, omega, frame, frames, 1e-3)
        wstamp, names, velocity = wheel_fields(wheels)
        Omega = check_wheels(names, velocity, topics.WHEEL_NAMES)
        t2 = clock()
        ctl.on_attitude(stamp, q, w, stamp)
        ctl.on_wheels(wstamp, Omega, wstamp)
        r = ctl.step(stamp)
        cmd = finite_or_zero(r.e_a)
        t3 = clock()
        commands.append(cmd)
        if k == n:
            break
        wall += 0.01
        res = rt.command(cmd, wall)
        t4 = clock()
        snap = res.snapshot
        parts['plant_msgs'].append(t1 - t0)
        parts['ctl_checks'].append(t2 - t1)
        parts['ctl_runtime'].append(t3 - t2)
        parts['plant_step'].append(t4 - t3)
    final = {'q': [float(x) for x in snap.q], 'omega': [float(x) for x in snap.omega],
             'Omega': [float(x) for x in snap.Omega],
             'J_hat': [float(x) for x in r.J_hat.ravel()],
             'tau_hat': [float(x) for x in r.tau_hat],
             'wheel_position': [float(x) for x in snap.wheel_position_rad],
             'imu_gyro': [float(x) for x in snap.imu_raw[-1][1].gyro_rad_s],
             'imu_mag': [float(x) for x in snap.imu_raw[-1][1].mag_T]}
    return parts, commands, final


def worker(n, repeats):
    out = {'src': os.path.dirname(__import__('sim_plant').__path__[0])}
    closed_loop(False, 50)                       # warm-up: numba cache, imports
    for noise in (False, True):
        best = {}
        for _ in range(repeats):
            parts, commands, final = closed_loop(noise, n)
            for name, v in parts.items():
                med = statistics.median(v) / 1e3
                mean = statistics.fmean(v) / 1e3
                b = best.get(name)
                if b is None or med < b[0]:
                    best[name] = (med, mean)
        out['noise' if noise else 'ideal'] = {'us': best, 'commands': commands, 'final': final}
    print(json.dumps(out))


def profile(which, n):
    import cProfile
    import pstats
    rt, ctl = build(False)
    closed_loop(False, 50)
    parts, commands, _ = closed_loop(False, 10)
    if which == 'plant':
        rt.lockstep_poll(0.0, True)
        rt.lockstep_poll(10.0, True)
        cmds = commands * (n // len(commands) + 1)
        pr = cProfile.Profile()
        pr.enable()
        for k in range(n):
            rt.command(cmds[k], 10.0 + 0.01 * k)
        pr.disable()
    else:
        check_attitude, check_wheels = _checks()
        rt.lockstep_poll(0.0, True)
        snap = rt.lockstep_poll(10.0, True)
        x, y, z, w = snap.q[1], snap.q[2], snap.q[3], snap.q[0]
        q, om = check_attitude((x, y, z, w), tuple(snap.omega), 'imu_link', (), 1e-3)
        Om = check_wheels(['wheel_x', 'wheel_y', 'wheel_z'], list(snap.Omega),
                          ('wheel_x', 'wheel_y', 'wheel_z'))
        pr = cProfile.Profile()
        pr.enable()
        for k in range(n):
            t = 0.01 * k
            ctl.on_attitude(t, q, om, t)
            ctl.on_wheels(t, Om, t)
            ctl.step(t)
        pr.disable()
    pstats.Stats(pr).sort_stats('tottime').print_stats(25)


# ---------------------------------------------------------------------------- driver
def base_tree(tmp):
    """(a copy of src/ at BASE, extracted with git archive (no worktree, no checkout), '') or
    (None, why not).
    """
    tar_path = os.path.join(tmp, 'base.tar')
    try:
        with open(tar_path, 'wb') as f:
            proc = subprocess.run(['git', '-C', REPO, 'archive', BASE, 'src'], stdout=f,
                                  stderr=subprocess.PIPE, text=False)
    except FileNotFoundError:
        why = 'git is not installed (apt-get install git)'
        print(f'no baseline: {why}')
        return None, why
    if proc.returncode != 0:          # e.g. a shallow clone: the baseline is not there
        why = (f'commit {BASE} is not in this clone '
               f'({proc.stderr.decode(errors="replace").strip()}); git fetch --unshallow gets it')
        print(f'no baseline: {why}')
        return None, why
    with tarfile.open(tar_path) as tar:
        tar.extractall(tmp, filter='data')
    return os.path.join(tmp, 'src'), ''


def run_worker(src, n, repeats, numba_cache=None):
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(os.path.join(src, p) for p in PACKAGES)
    if numba_cache:
        env['NUMBA_CACHE_DIR'] = numba_cache
    proc = subprocess.run([sys.executable, os.path.abspath(__file__), '--worker', '-n', str(n),
                           '--repeats', str(repeats)], env=env, capture_output=True,
                          text=True, check=False)
    if proc.returncode != 0:
        raise SystemExit(f'worker on {src} failed:\n{proc.stderr}')
    return json.loads(proc.stdout.strip().splitlines()[-1])


def max_rel_diff(a, b):
    worst = 0.0
    for x, y in zip(a, b):
        scale = max(abs(x), abs(y), 1e-300)
        worst = max(worst, abs(x - y) / scale if scale > 1e-9 else abs(x - y))
    return worst


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--worker', action='store_true', help=argparse.SUPPRESS)
    ap.add_argument('--profile', choices=('plant', 'controller'))
    ap.add_argument('-n', type=int, default=N_PERIODS, help='periods per run')
    ap.add_argument('--repeats', type=int, default=REPEATS)
    ap.add_argument('--quick', action='store_true', help='500 periods, 1 run, 1 round')
    args = ap.parse_args()
    if args.quick:
        args.n, args.repeats = min(args.n, 500), 1
    if args.worker:
        return worker(args.n, args.repeats)
    if args.profile:
        return profile(args.profile, args.n)
    rep = report.Report(__file__, quick=args.quick)
    rounds = 1 if args.quick else 2
    with tempfile.TemporaryDirectory(prefix='hotpath_base_') as tmp:
        base_src, why = base_tree(tmp)
        new_src = os.path.join(REPO, 'src')
        runs = {'old': [], 'new': []}
        for _ in range(rounds):                   # alternate: machine load hits both alike
            if base_src:
                runs['old'].append(run_worker(base_src, args.n, args.repeats,
                                              os.path.join(tmp, 'numba_cache')))
            runs['new'].append(run_worker(new_src, args.n, args.repeats))
    print(f'Fig. 6 closed loop in process, {args.n} periods x {args.repeats} runs x {rounds} '
          'rounds; us per period, median (mean) of the best run')
    if not base_src:
        runs['old'] = runs['new']        # the table's old column then repeats the new one
        print(f'  (no old tree: {why}; the old column repeats the new one)')
    print(f'  old = {BASE}, imported from {runs["old"][0]["src"]}')
    print(f'  new = this checkout, imported from {runs["new"][0]["src"]}')
    labels = {'plant_step': 'plant: command -> snapshot (step + GY-80 + encoders)',
              'plant_msgs': 'plant: build wheels/state, imu/data, truth, clock',  # noqa: E501
              'ctl_checks': 'controller: unpack + check inputs',
              'ctl_runtime': 'controller: on_attitude/on_wheels/step'}
    print('  (message building: rclpy objects old, serialized CDR new; unpacking: attributes of a '
          'taken object old, the fields read from the CDR new; taking an object, 26-33 us of '
          'imu/data + wheels/state in rclpy, is not in these figures: bench/bench_cdr.py)')
    for mode, title in (('ideal', 'sensors ideal (bench_graph section 3)'),
                        ('noise', 'GY-80 noise + encoder quantisation (main job)')):
        print(f'  {title}')
        totals = {'old': 0.0, 'new': 0.0}
        for part, label in labels.items():
            row = {}
            for which in ('old', 'new'):
                med, mean = min((r[mode]['us'][part] for r in runs[which]),
                                key=lambda mm: mm[0])
                row[which] = (med, mean)
                totals[which] += med
            (mo, ao), (mn, an) = row['old'], row['new']
            print(f'    {label:55s} old {mo:7.1f} ({ao:6.1f})  new {mn:7.1f} ({an:6.1f})  '
                  f'x{mo / mn:4.2f}')
        print(f'    {"sum of medians":55s} old {totals["old"]:7.1f}           new '
              f'{totals["new"]:7.1f}           x{totals["old"] / totals["new"]:4.2f}')
        old, new = runs['old'][0][mode], runs['new'][0][mode]
        flat_old = [v for c in old['commands'] for v in c]
        flat_new = [v for c in new['commands'] for v in c]
        d_cmd = max_rel_diff(flat_old, flat_new)
        d_fin = max(max_rel_diff(old['final'][k], new['final'][k]) for k in old['final'])
        print(f'    same results: max relative difference of the {len(old["commands"])} '
              f'commands {d_cmd:.2e}, of the final state / estimates / readings {d_fin:.2e}')
        rep.add(report.Target(
            f'hotpath.period_{mode}', f'one lockstep period in process, sum of the medians of '
            f'its parts, {title}', totals['new'], 'us',
            baseline=totals['old'] if base_src else None,
            baseline_what=f'tree at {BASE}'
            if base_src else why, source='README.md "Speed on the graph" (figures only)',
            details={'max_rel_diff_commands': d_cmd, 'max_rel_diff_final': d_fin}))
    return rep.finish()


if __name__ == '__main__':
    sys.exit(main())
