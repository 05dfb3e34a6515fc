"""Benchmarks of the bags: the replay harness's speed and the player's timing.

    .venv/bin/python bench/bench_bags.py [--quick]

1. Replay harness (``testbed_bringup.bags.replay``) on a 100 s, 100 Hz bag of the Fig. 6 run
   (the graph, lockstep, ideal sensors, the whole topic contract recorded, as the main job
   does), and on the same run with only the controller's topics. Baseline in the same run: the
   same replay with every message decoded by rosbags' generic deserializer (what the harness
   would cost without ``cdr_fields``). Target: the harness at least 1.17x the baseline's speed
   (the whole contract bag, best of 3 interleaved rounds): an absolute target of 200x real time
   restated as its margin over that baseline, because an absolute speed on a shared virtual
   machine moves with the host from day to day while the ratio does not.
2. Player at rate 1 (``testbed-play``), into a recorder in another process (``testbed-record``),
   on a live bag (the graph with the plant in real-time mode, 10 s). Timing error = publication
   time minus due time, from the player; and the recorder's reception times against the
   original bag's. Target: p99 within 1 ms of the baseline measured in the same round, a bare
   Python loop sleeping to the same due times without publishing (the timer floor of the
   machine), in the median of 5 interleaved rounds (report.median_round: a burst of CPU steal
   on a shared virtual machine hits one round, not the median); for the player's own figure
   and for the recorder's (the round trip's timing, which
   src/testbed_bringup/test/test_bag_round_trip.py leaves to this benchmark). Every round's
   figures are in the details.

The targets go to bench/report.py's table; the exit status is 1 when one fails.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import report

os.environ.setdefault('ROS_DOMAIN_ID', str(60 + os.getpid() % 40))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIG6 = os.path.join(REPO, 'config', 'scenarios', 'fig6.yaml')
CONTROLLER_TOPICS = ['imu/data', 'wheels/state', 'wheels/voltage_cmd']


def make_bag(path, duration_s, realtime=False, topics=None):
    from testbed_bringup.run_on_graph import run_graph
    from testbed_bringup.scenario_config import load_scenario
    sc = load_scenario(FIG6)
    sc.simulation.duration_s = duration_s
    sc.simulation.transient_s = min(sc.simulation.transient_s, duration_s / 2)
    run_graph(sc, record=False, progress=False, bag_path=path, bag_topics=topics,
              plant_overrides={'time_mode': 'realtime'} if realtime else None)
    return path


def decoded_replay(bag):
    """The harness's loop with rosbags decoding every message (the baseline)."""
    from attitude_control.input_handling import ControllerInputs
    from attitude_control.controller_schema import build_runtime, parameter_values
    from attitude_control.controller_runtime import finite_or_zero
    from testbed_bringup.bags.contract import WHEEL_NAMES
    from testbed_bringup.bags.replay import bag_parameters
    values = parameter_values(bag_parameters(bag))
    runtime, _ = build_runtime(values)
    inputs = ControllerInputs(runtime, values['imu_frame_ids'],
                              values['quaternion_norm_tolerance'], WHEEL_NAMES)
    out = []
    for topic, _, msg in bag.messages(['/imu/data', '/wheels/state', '/wheels/voltage_cmd']):
        if topic == '/wheels/voltage_cmd':
            continue
        st = msg.header.stamp
        stamp = st.sec + st.nanosec * 1e-9
        if topic == '/imu/data':
            o, w = msg.orientation, msg.angular_velocity
            inputs.imu(stamp, msg.header.frame_id, (o.x, o.y, o.z, o.w), (w.x, w.y, w.z), stamp)
        else:
            inputs.wheels(stamp, list(msg.name), list(msg.velocity), stamp)
        action, t = inputs.sim_action()
        if action == 'step':
            inputs.ticked(t)
            out.append(finite_or_zero(runtime.step(t).e_a))
    return out


def bench_replay(tmp, duration_s, rounds):
    from testbed_bringup.bags.reader import open_bag
    from testbed_bringup.bags.replay import replay
    full = make_bag(os.path.join(tmp, 'full'), duration_s)
    lean = make_bag(os.path.join(tmp, 'lean'), duration_s, topics=CONTROLLER_TOPICS)
    print(f'\n1. Replay harness, {duration_s:g} s at 100 Hz, best of {rounds} (interleaved)')
    rows = {'harness, whole contract bag': [], 'harness, controller topics only': [],
            'baseline: rosbags decoding, whole contract bag': []}
    res = None
    for _ in range(rounds):
        with open_bag(full) as bag:
            t = time.perf_counter()
            res = replay(bag)
            rows['harness, whole contract bag'].append(time.perf_counter() - t)
            assert res.ok, res.summary()
            t = time.perf_counter()
            base = decoded_replay(bag)
            rows['baseline: rosbags decoding, whole contract bag'].append(
                time.perf_counter() - t)
            assert np.array_equal(np.array(base), res.computed[:len(base)])
        with open_bag(lean) as bag:
            t = time.perf_counter()
            assert replay(bag).ok
            rows['harness, controller topics only'].append(time.perf_counter() - t)
    with open_bag(full) as bag:
        n_msgs = bag.message_count
    print(f'   ({res.compared} commands reproduced, max |dV| {res.max_abs_diff_V:g} V; the '
          f'whole bag holds {n_msgs} messages)')
    for name, ts in rows.items():
        best = min(ts)
        print(f'   {name:48s} {best:6.3f} s  {duration_s / best:6.0f}x real time'
              f'   (first round {ts[0]:.3f} s)')
    print("   (the first round of the process includes loading the law's compiled kernel "
          'from the numba cache)')
    speed = {name: duration_s / min(ts) for name, ts in rows.items()}
    return report.Target(
        'bags.replay', f'replay harness, {duration_s:g} s 100 Hz bag of the whole topic contract '
        f'(Fig. 6), best of {rounds}', speed['harness, whole contract bag'], 'x real time',
        baseline=speed['baseline: rosbags decoding, whole contract bag'],
        baseline_what="rosbags' generic decoding",
        source='README.md "Bags"; docs/benchmarks.md',
        details={'controller_topics_only_x_real_time': speed['harness, controller topics only'],
                 'messages': n_msgs, 'commands_reproduced': res.compared})


def percentiles(x_ms):
    return ' / '.join(f'{v:.3f}' for v in np.percentile(x_ms, [50, 99, 100]))


def bare_sleep_loop(due_s):
    """Lateness (s) of a bare loop sleeping to the due times, as the player does."""
    from testbed_common.nodes.runner import tune_process_for_latency
    from testbed_bringup.nodes.bag_player import Player
    tune_process_for_latency()
    t0 = time.perf_counter() + 0.01
    late = []
    for d in due_s:
        Player._sleep_until(t0 + d)
        late.append(time.perf_counter() - (t0 + d))
    return np.array(late)


def bench_player(tmp, duration_s, rounds):
    from testbed_bringup.bags.reader import open_bag
    from testbed_bringup.bags import schedule
    live = make_bag(os.path.join(tmp, 'live'), duration_s, realtime=True)
    with open_bag(live) as bag:
        msgs = bag.read(decode=False)
        orig = {}
        for topic, t, _ in msgs:
            orig.setdefault(topic, []).append(t)
    due = [d for d, *_ in schedule.build(msgs, 1.0).items]
    print(f'\n2. Player at rate 1: live bag, {len(msgs)} messages over {due[-1]:.1f} s '
          f'(lateness p50 / p99 / max, ms)')
    floor, player, recorder = [], [], []
    for r in range(rounds):
        late = bare_sleep_loop(due) * 1e3
        floor.append(late)
        print(f'   round {r + 1} baseline: bare sleep loop to the due times   {percentiles(late)}')
        out = os.path.join(tmp, f'rec{r}')
        env = dict(os.environ)
        rec = subprocess.Popen([sys.executable, '-m', 'testbed_bringup.nodes.bag_recorder',
                                '-o', out], env=env, stderr=subprocess.PIPE, text=True)
        play = subprocess.run([sys.executable, '-m', 'testbed_bringup.nodes.bag_player', live,
                               '--wait-for-subscribers', '20'], env=env, capture_output=True,
                              text=True)
        rec.send_signal(2)
        rec.communicate(timeout=30)
        if play.returncode != 0:
            raise RuntimeError(f'the player failed (exit {play.returncode}): {play.stderr}')
        line = play.stderr.strip().splitlines()[-1]
        print(f'   round {r + 1} player (its own report): {line.split(";", 1)[1].strip()}')
        player.append(play_lateness_ms(play.stderr))
        with open_bag(out) as bag:
            got = {}
            for topic, t, _ in bag.messages(decode=False):
                got.setdefault(topic, []).append(t)
        a = np.concatenate([np.array(orig[k], float) for k in sorted(orig)])
        b = np.concatenate([np.array(got[k], float) for k in sorted(orig)])
        err = np.abs((b - a) - np.median(b - a)) * 1e-6
        print(f'   round {r + 1} at the recorder vs the original bag            '
              f'{percentiles(err)}')
        recorder.append(err)
    floor_p99 = [float(np.percentile(x, 99)) for x in floor]
    player_p99 = [x[1] for x in player]
    recorder_p99 = [float(np.percentile(x, 99)) for x in recorder]
    details = {'baseline_p99_ms_per_round': floor_p99, 'rounds': rounds,
               'messages_per_round': len(msgs), 'bag_s': due[-1]}
    return [
        median_of_rounds(
            'bags.player_lateness', 'player at rate 1: lateness (publication - due time) p99, '
            'its own report', player_p99, floor_p99,
            dict(details, player_p50_ms_per_round=[x[0] for x in player])),
        median_of_rounds(
            'bags.player_timing', 'player at rate 1 -> recorder in another process: |timing '
            'error| vs the original bag, p99', recorder_p99, floor_p99,
            dict(details, p50_ms_per_round=[float(np.percentile(x, 50)) for x in recorder])),
    ]


def median_of_rounds(name, title, figures, baselines, details):
    """The median round by figure - its own round's baseline (report.median_round)."""
    k = report.median_round(figures, baselines)
    return report.Target(
        name, f'{title}; median of {len(figures)} rounds (round {k + 1})', figures[k], 'ms',
        baseline=baselines[k], baseline_what='bare sleep loop, same round',
        source='README.md "Bags"; docs/benchmarks.md',
        details=dict(details, p99_ms_per_round=figures))


def play_lateness_ms(stderr):
    """(p50, p99) of the player's lateness, ms, from its last line ('... lateness p50 X ms, p99
    Y ms, max Z ms'): the player prints no per-message figures.
    """
    line = stderr.strip().splitlines()[-1]
    return tuple(float(line.split(f'{p} ', 1)[1].split(' ms', 1)[0]) for p in ('p50', 'p99'))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--quick', action='store_true', help='10 s replay bag, 1 round')
    args = ap.parse_args()
    rep = report.Report(__file__, quick=args.quick)
    with tempfile.TemporaryDirectory(prefix='bench_bags_') as tmp:
        rep.attempt('bags.replay', lambda: bench_replay(
            tmp, 10.0 if args.quick else 100.0, 1 if args.quick else 3))
        rep.attempt(('bags.player_lateness', 'bags.player_timing'), lambda: bench_player(
            tmp, 3.0 if args.quick else 10.0, 1 if args.quick else 5))
    return rep.finish()


if __name__ == '__main__':
    sys.exit(main())
