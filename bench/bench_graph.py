"""Benchmarks of the ROS graph: controller latency, controller rate, lockstep speed.

1. Latency: imu/data published -> the resulting wheels/voltage_cmd received, p50 / p99, through
   the controller node (simulated-time mode: it computes as soon as imu/data and wheels/state of
   a new instant are in) and, side by side in the same round, through a minimal echo node that
   takes the same inputs (/clock, wheels/state, imu/data) and republishes a Float64MultiArray
   as soon as imu/data arrives. Target: the controller adds at most 0.3 ms at p99 over the
   echo, in the median of 3 interleaved rounds. Both with normal scheduling
   (realtime_priority 0).
2. Rate: the controller on its steady-clock timer at 400 Hz; command period jitter p50 / p99
   from the DDS source stamps (when the controller published) and from the arrival times at the
   bench, and the controller process's CPU use. Baseline in the same run: a bare Python loop
   sleeping to 400 Hz deadlines, i.e. the timer jitter the machine gives any process. Runs:
   plain timer (timer_lead_s 0), woken 0.3 ms early (fire_on_time), and that with the control
   thread under SCHED_FIFO 50 (config/controller.yaml's realtime_priority; normal scheduling
   where the OS refuses it). Target: jitter p99 at the publisher, with the config file's
   setting (lead 0.3 ms + SCHED_FIFO 50), at most 10 % of 2.5 ms over the bare loop's p99 in
   the same round, in the median of 3 interleaved rounds. (Once < 10 % absolute; on a day a
   shared virtual machine's bare loop alone exceeds that, no process meets an absolute bound.)
   The CPU steal of each round is printed beside it.
3. Lockstep: the Fig. 6 scenario, 100 s at 100 Hz, plant and controller over DDS, each run in
   a fresh process as testbed-main runs it; beside it the same scenario in process. Target:
   10x real time (the whole run with node start-up), median of 3 runs.
Sections 1-3 each run the nodes with the suite's LeanExecutor (testbed_common/nodes/
executor.py) and, as the baseline, with rclpy's SingleThreadedExecutor (ATTITUDE_EXECUTOR).
All nodes run as separate processes in a private ROS domain.

    .venv/bin/python bench/bench_graph.py [--sections 1,2,3] [--quick]

The targets go to bench/report.py's table (the rclpy executor's figures in their details);
the exit status is 1 when one fails.
"""
import os
import statistics
import subprocess
import sys
import time

import report

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, '..'))
os.environ.setdefault('ROS_DOMAIN_ID', str(60 + os.getpid() % 40))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
sys.path.insert(0, os.path.join(REPO, 'src', 'testbed_bringup'))
from testbed_common.dds_discovery import use_quick_discovery  # noqa: E402
use_quick_discovery()       # as the main job does (config/fastdds_discovery.xml)

# The baseline of section 1: a node that takes the same inputs as the controller (its /clock
# time source under use_sim_time, wheels/state and imu/data, raw CDR as the controller takes
# them) and republishes a fixed command as soon as imu/data is in; so the difference is the
# controller's own work (decoding, checks, the law, encoding, its executor), not the DDS
# traffic of the two extra inputs every round trip carries.
ECHO = r"""
import sys
import rclpy
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray
from testbed_common.nodes import topics
from testbed_common.nodes.runner import make_executor
rclpy.init()
n = rclpy.create_node('echo', parameter_overrides=[Parameter('use_sim_time', value=True)])
pub = n.create_publisher(Float64MultiArray, topics.VOLTAGE_CMD, topics.COMMAND_QOS)
msg = Float64MultiArray(data=[0.0, 0.0, 0.0])
n.create_subscription(JointState, topics.WHEELS_STATE, lambda m: None, topics.SENSOR_QOS,
                      raw=True)
n.create_subscription(Imu, topics.IMU_DATA, lambda m: pub.publish(msg), topics.SENSOR_QOS,
                      raw=True)
try:
    rclpy.spin(n, executor=make_executor())
except BaseException:
    pass
finally:          # a participant that exits without shutting down slows later discoveries
    rclpy.try_shutdown()
"""


# The platform's own floor for section 2, in a process of its own: sleep to absolute deadlines
# at 400 Hz (no ROS, same timer slack as the nodes) and print the wake-up times.
TIMER_FLOOR = r"""
import ctypes, sys, time
ctypes.CDLL(None).prctl(29, 1, 0, 0, 0)
P, N = 0.0025, int(sys.argv[1])
t_next = time.perf_counter() + P
out = []
for _ in range(N):
    d = t_next - time.perf_counter()
    if d > 0:
        time.sleep(d)
    out.append(time.perf_counter())
    t_next += P
print(' '.join(repr(t) for t in out))
"""


def pct(values, p):
    v = sorted(values)
    return v[min(len(v) - 1, int(p / 100.0 * len(v)))]


class Bench:
    """The benchmark's own rclpy node (publishes inputs, receives commands)."""

    def __init__(self):
        import rclpy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Imu, JointState
        from std_msgs.msg import Float64MultiArray
        from testbed_common.nodes import topics
        from testbed_common.nodes.runner import (freeze_startup_objects, make_executor,
                                                 tune_process_for_latency)
        tune_process_for_latency()      # the measuring side gets the same tuning as the nodes
        rclpy.init()
        self.topics = topics
        self.node = rclpy.create_node('bench_graph')
        self.ex = make_executor()
        self.ex.add_node(self.node)
        self.Imu, self.JointState, self.Clock = Imu, JointState, Clock
        self.imu_pub = self.node.create_publisher(Imu, topics.IMU_DATA, topics.SENSOR_QOS)
        self.wheel_pub = self.node.create_publisher(JointState, topics.WHEELS_STATE,
                                                    topics.SENSOR_QOS)
        self.clock_pub = self.node.create_publisher(Clock, '/clock', 10)
        self.arrivals = []      # perf_counter at arrival
        self.sources = []       # the DDS source timestamp (writer's clock at publish), ns
        self.node.create_subscription(Float64MultiArray, topics.VOLTAGE_CMD, self.on_cmd,
                                      topics.COMMAND_QOS)
        freeze_startup_objects()

    def on_cmd(self, msg, info):
        self.arrivals.append(time.perf_counter())
        self.sources.append(info['source_timestamp'])

    def spin_for(self, seconds):
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            self.ex.spin_once(timeout_sec=0.001)

    def wait_matched(self, timeout=20.0):
        end = time.perf_counter() + timeout
        while time.perf_counter() < end:
            if self.imu_pub.get_subscription_count() and self.node.count_publishers(
                    self.topics.VOLTAGE_CMD):
                self.spin_for(0.5)
                return
            self.spin_for(0.05)
        raise RuntimeError('the node under test did not appear on the graph')

    def inputs(self, t_s):
        from testbed_common import quaternion as Q
        from attitude_control.nodes.controller_messages import time_from_s
        stamp = time_from_s(t_s)
        imu = self.Imu()
        imu.header.stamp = stamp
        imu.header.frame_id = 'imu_link'
        x, y, z, w = Q.to_xyzw(Q.from_euler_321(0.02, -0.01, 0.01))
        imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w = x, y, z, w
        js = self.JointState()
        js.header.stamp = stamp
        js.name = list(self.topics.WHEEL_NAMES)
        js.position = [0.0] * 3
        js.velocity = [5.0] * 3
        clock = self.Clock()
        clock.clock = stamp
        return imu, js, clock

    def latency(self, n, with_wheels):
        """n round trips: (wheels,) imu published -> first command received."""
        out = []
        for k in range(1, n + 1):
            imu, js, clock = self.inputs(1.0 + 0.01 * k)
            self.clock_pub.publish(clock)
            if with_wheels:
                self.wheel_pub.publish(js)
            before = len(self.arrivals)
            t0 = time.perf_counter()
            self.imu_pub.publish(imu)
            while len(self.arrivals) == before and time.perf_counter() - t0 < 0.5:
                self.ex.spin_once(timeout_sec=0.0005)
            if len(self.arrivals) > before:
                out.append(self.arrivals[before] - t0)
            self.spin_for(0.002)
        return out


def node_proc(module, *args, executor='lean'):
    env = dict(os.environ, ATTITUDE_EXECUTOR=executor)
    return subprocess.Popen([sys.executable, '-m', module, '--ros-args', *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)


def cpu_seconds(pid):
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def stop(p):
    p.send_signal(2)
    try:
        p.wait(10)
    except subprocess.TimeoutExpired:
        p.kill()


def wait_matched(b, proc):
    """The bench waits for the node ``proc``; stops it when it does not appear."""
    try:
        b.wait_matched()
    except BaseException:
        stop(proc)
        raise


def rate(b, params, name, kind, extra=(), seconds=10.0):
    """The controller at 400 Hz on its steady clock; jitter of the command arrivals, CPU.
    ``extra``: more parameters, 'name:=value'.
    """
    more = [x for p in extra for x in ('-p', p)]
    ctl = node_proc('attitude_control.nodes.controller_node', '--params-file', params,
                    '-p', 'control_rate_hz:=400.0', '-p', 'auto_arm:=true',
                    '-p', 'trajectory.type:=hold', '-p', 'telemetry_decimation:=4', *more,
                    executor=kind)
    wait_matched(b, ctl)
    b.arrivals.clear()
    b.sources.clear()
    c0, w0 = cpu_seconds(ctl.pid), time.perf_counter()
    t_next = time.perf_counter()
    k = 0
    while time.perf_counter() - w0 < seconds:
        now = time.perf_counter()
        if now >= t_next:
            imu, js, _ = b.inputs(0.0)
            now_msg = b.node.get_clock().now().to_msg()
            imu.header.stamp = js.header.stamp = now_msg
            b.wheel_pub.publish(js)
            b.imu_pub.publish(imu)
            k += 1
            t_next += 0.0025
        b.ex.spin_once(timeout_sec=max(0.0, t_next - time.perf_counter()))
    wall = time.perf_counter() - w0
    cpu = cpu_seconds(ctl.pid) - c0
    stop(ctl)
    n0 = len(b.arrivals) // 20                     # drop the start-up
    arr = b.arrivals[n0:]
    src = [1e-9 * t for t in b.sources[n0:]]
    print(f'   {name}: {len(arr) / (arr[-1] - arr[0]):.1f} commands/s, controller CPU '
          f'{100 * cpu / wall:.1f} % of one core ({k} input pairs sent)')
    out = {'cpu_percent': 100 * cpu / wall}
    for key, label, times in (('published', 'published (DDS source stamp)', src),
                              ('received', 'received by the bench', arr)):
        out[key] = print_jitter(label, times)
    b.spin_for(0.5)
    return out


def print_jitter(label, times):
    periods = [1e3 * (y - x) for x, y in zip(times, times[1:])]
    jitter = [abs(p - 2.5) for p in periods]
    print(f'      {label:29s} period p50 {statistics.median(periods):.3f} ms, '
          f'|period - 2.5 ms| p50 {pct(jitter, 50):.3f} p99 {pct(jitter, 99):.3f} '
          f'max {max(jitter):.3f} ms: p99 = {100 * pct(jitter, 99) / 2.5:.1f} % of the period')
    return jitter


def timer_floor(seconds):
    """Baseline: a bare Python process sleeping to 400 Hz deadlines (what the OS gives)."""
    out = subprocess.run([sys.executable, '-c', TIMER_FLOOR, str(int(seconds * 400))],
                         capture_output=True, text=True, check=True).stdout.split()
    times = [float(t) for t in out][len(out) // 20:]
    print('   baseline, a bare sleep-to-deadline loop (no ROS) in its own process:')
    return print_jitter('wake-ups', times)


def main():
    import argparse
    ap = argparse.ArgumentParser(description='benchmarks of the ROS graph')
    ap.add_argument('--sections', default='1,2,3', help='which sections to run (default all)')
    ap.add_argument('--leads', default='0,0.0003',
                    help='section 2: timer leads to compare, s (default 0,0.0003)')
    ap.add_argument('--priority', type=int, default=50,
                    help='section 2: also run with this realtime_priority (0: not)')
    ap.add_argument('--quick', action='store_true',
                    help='one round of sections 1-2, 100 round trips, 3 s rate runs')
    args = ap.parse_args()
    sections = set(args.sections.split(','))
    leads = [float(x) for x in args.leads.split(',')]
    params = os.path.join(REPO, 'config', 'controller.yaml')
    rep = report.Report(__file__, quick=args.quick)
    b = Bench()
    if '1' in sections:
        rep.attempt('graph.latency', lambda: latency_target(
            section_latency(b, params, 1 if args.quick else 3, 100 if args.quick else 500)))
    if '2' in sections:
        rep.attempt('graph.jitter_400hz', lambda: section_rate(
            b, params, leads, args.priority, 1 if args.quick else 3,
            3.0 if args.quick else 10.0))
    b.node.destroy_node()
    if '3' in sections:
        rep.attempt('graph.lockstep_fig6', section_lockstep)
    return rep.finish()


def section_latency(b, params, rounds=3, n=500):
    print(f'1. latency imu/data -> wheels/voltage_cmd (ms), {rounds} rounds of {n} round trips '
          "each, interleaved; controller with the LeanExecutor and, as baseline, rclpy's "
          'SingleThreadedExecutor; the echo takes the same three inputs')
    names = ('echo', 'controller', 'echo (rclpy executor)', 'controller (rclpy executor)')
    res = {name: [] for name in names}            # one list of round trips (s) per round
    for _ in range(rounds):
        s0 = report.cpu_times()
        for name, kind in (('echo', 'lean'), ('echo (rclpy executor)', 'standard')):
            echo = subprocess.Popen([sys.executable, '-c', ECHO], stdout=subprocess.DEVNULL,
                                    stderr=subprocess.DEVNULL,
                                    env=dict(os.environ, ATTITUDE_EXECUTOR=kind))
            wait_matched(b, echo)
            res[name].append(b.latency(n, with_wheels=True))
            stop(echo)
        for name, kind in (('controller', 'lean'), ('controller (rclpy executor)', 'standard')):
            ctl = node_proc('attitude_control.nodes.controller_node', '--params-file', params,
                            '-p', 'use_sim_time:=true', '-p', 'auto_arm:=true',
                            '-p', 'trajectory.type:=hold', '-p', 'realtime_priority:=0',
                            executor=kind)       # (normal scheduling, as the echo node)
            wait_matched(b, ctl)
            b.arrivals.clear()
            res[name].append(b.latency(n, with_wheels=True))
            stop(ctl)
            b.spin_for(0.5)
        print(f'   round {len(res["echo"])}: ' + ', '.join(
            f'{name} p99 {1e3 * pct(res[name][-1], 99):.3f}' for name in names)
            + f' ms; CPU steal {report.steal_percent(s0):.1f} %')
    for name, v in res.items():
        v = [1e3 * x for r in v for x in r]
        print(f'   {name:28s} n={len(v):4d}  p50 {statistics.median(v):6.3f}  '
              f'p99 {pct(v, 99):6.3f}  (all rounds)')
    pairs = (('controller', 'echo'), ('controller (rclpy executor)', 'echo (rclpy executor)'))
    for name, echo in pairs:
        added = [1e3 * (pct(a, 99) - pct(e, 99)) for a, e in zip(res[name], res[echo])]
        print(f'   {name} adds {", ".join(f"{x:.3f}" for x in added)} ms at p99 over {echo} '
              'in rounds 1-{0}; target <= 0.3 ms at p99 in the median round'.format(rounds))
    return res


def latency_target(res):
    def p99(name):
        return [1e3 * pct(r, 99) if r else float('nan') for r in res[name]]
    ctl, echo = p99('controller'), p99('echo')
    k = report.median_round([x if x == x else float('inf') for x in ctl], echo)
    return report.Target(
        'graph.latency', 'latency imu/data -> wheels/voltage_cmd through the controller '
        f'(LeanExecutor, simulated time), p99; median of {len(ctl)} rounds (round {k + 1})',
        ctl[k], 'ms', baseline=echo[k], baseline_what='echo node, same inputs, same round',
        source='README.md "Speed on the graph"',
        details={'controller_p99_ms_per_round': ctl, 'echo_p99_ms_per_round': echo,
                 'rclpy_executor_controller_p99_ms_per_round': p99('controller (rclpy executor)'),
                 'rclpy_executor_echo_p99_ms_per_round': p99('echo (rclpy executor)'),
                 'round_trips_answered': {n: [len(r) for r in v] for n, v in res.items()}})


def fifo_refused(priority):
    """Why the host refuses SCHED_FIFO at ``priority`` to a normal process ('' if not)."""
    probe = ('import os, sys\ntry:\n    os.sched_setscheduler(0, os.SCHED_FIFO, '
             'os.sched_param(int(sys.argv[1])))\nexcept Exception as e:\n    print(e)')
    return subprocess.run([sys.executable, '-c', probe, str(priority)], capture_output=True,
                          text=True).stdout.strip()


def section_rate(b, params, leads, priority, rounds=2, seconds=10.0):
    print(f'2. controller on its steady-clock timer at 400 Hz for {seconds:g} s (inputs at '
          '400 Hz, '
          'telemetry every 4th period = 100 Hz); target: jitter p99 at most 10 % of the period '
          "over a bare sleep loop's in the same round, in the median of the rounds. "
          'LeanExecutor with the timer lead of fire_on_time (timer_lead_s; 0: a plain timer) '
          'and with its control thread under SCHED_FIFO (realtime_priority)')
    runs = [(f'LeanExecutor, lead {1e3 * lead:.1f} ms', 'lean',
             [f'timer_lead_s:={lead!r}', 'realtime_priority:=0']) for lead in leads]
    if priority:          # config/controller.yaml's setting (50)
        runs.append((f'LeanExecutor, lead 0.3 ms, SCHED_FIFO {priority}', 'lean',
                     ['timer_lead_s:=0.0003', f'realtime_priority:={priority}']))
    runs.append(('rclpy executor', 'standard', ['realtime_priority:=0']))
    # the target's run: the config file's setting (or the longest lead without FIFO)
    judged = runs[-2][0]
    floor, got = [], {name: [] for name, _, _ in runs}
    per_round = {name: [] for name, _, _ in runs}
    failed_runs = []
    steal = []
    for _ in range(rounds):                            # interleaved with the baseline
        s0 = report.cpu_times()
        floor.append(timer_floor(seconds))
        for name, kind, extra in runs:
            try:
                r = rate(b, params, name, kind, extra, seconds)
            except RuntimeError as exc:        # one run lost; the others still count
                print(f'   {name}: failed: {exc}')
                failed_runs.append(f'{name}: {exc}')
                per_round[name].append(float('nan'))
                continue
            got[name].append(r)
            per_round[name].append(p99_percent(r['published']))
        steal.append(report.steal_percent(s0))
        print(f'   (CPU steal by the hypervisor during this round: {steal[-1]:.1f} %)')
    refused = fifo_refused(priority) if priority else ''
    floor_round = [p99_percent(f) for f in floor]
    judged_round = per_round[judged]
    k = report.median_round([x if x == x else float('inf') for x in judged_round], floor_round)
    print(f'   {judged}: p99 {", ".join(f"{x:.1f}" for x in judged_round)} % of the period '
          f'in rounds 1-{rounds}; the bare loop {", ".join(f"{x:.1f}" for x in floor_round)} %; '
          f'judged: round {k + 1} (the median of figure - baseline)')
    notes = [f'run failed: {x}' for x in failed_runs]
    if refused:
        notes.append(f'SCHED_FIFO {priority} refused here ({refused}): the run used normal '
                     'scheduling (rtprio rights: docs/interfaces.md)')
    note = '; '.join(notes)
    return report.Target(
        'graph.jitter_400hz', f'400 Hz controller timer, period jitter p99 at the publisher '
        f'(DDS source stamp), % of 2.5 ms; {judged}; median of {rounds} rounds',
        judged_round[k], '%', baseline=floor_round[k],
        baseline_what='bare sleep loop, same round', source='README.md "Speed on the graph"',
        note=note,
        details={'p99_percent_per_round': per_round, 'baseline_p99_percent_per_round':
                 floor_round, 'steal_percent_per_round': steal,
                 'p99_percent_received': {n: p99_percent([j for r in v for j in r['received']])
                                          for n, v in got.items()},
                 'controller_cpu_percent': {n: [r['cpu_percent'] for r in v]
                                            for n, v in got.items()},
                 'seconds_per_run': seconds, 'rounds': rounds})


def p99_percent(jitter):
    return 100 * pct(jitter, 99) / 2.5 if jitter else float('nan')


def section_lockstep(rounds=3):
    """Each run in a fresh process (bench_hotpath_lockstep.run), as ``testbed-main`` runs it:
    in this process, after sections 1-2 (rclpy initialised, the bench node's participant, the
    process tuning), the same run is much slower than in a fresh process, which is not what
    ``testbed-main`` does. LeanExecutor and rclpy's executor alternate; the median round is
    judged.
    """
    import bench_hotpath_lockstep as hl
    print(f'3. lockstep Fig. 6, 100 s at 100 Hz, {rounds} rounds, each run in its own process')
    sys.path.insert(0, os.path.join(REPO, 'src', 'testbed_bringup'))
    from testbed_bringup.run_in_process import run_scenario
    from testbed_bringup.scenario_config import load_scenario
    fig6 = os.path.join(REPO, 'config', 'scenarios', 'fig6.yaml')
    t0 = time.perf_counter()
    run_scenario(load_scenario(fig6), record=False)
    t_in = time.perf_counter() - t0
    names = (('LeanExecutor', 'lean'), ('rclpy executor', 'standard'))
    runs = {name: [] for name, _ in names}
    for _ in range(rounds):
        for name, kind in names:
            runs[name].append(hl.run(os.path.join(REPO, 'src'), executor=kind))
    for name, rs in runs.items():
        for r in rs:
            print(f'   over DDS, {name:15s} {r["wall"]:6.2f} s wall incl. node start-up '
                  f'({100 / r["wall"]:5.1f}x real time); the loop itself (first to last '
                  f'period) {r["loop"]:6.2f} s ({100 / r["loop"]:5.1f}x real time, '
                  f'{r["steps"] / r["loop"]:6.0f} periods/s); periods lost {r["lost"]}')
    print(f'   in process: {t_in:6.2f} s wall, {100 / t_in:5.1f}x real time; target over DDS: 10x')
    lean = [100 / r['wall'] for r in runs['LeanExecutor']]
    std = [100 / r['wall'] for r in runs['rclpy executor']]
    k = report.median_round(lean, [0.0] * rounds, smaller_is_better=False)
    lost = [r['lost'] for rs in runs.values() for r in rs]
    return report.Target(
        'graph.lockstep_fig6', 'lockstep Fig. 6 over DDS (100 s at 100 Hz), LeanExecutor, whole '
        f'run with node start-up, median of {rounds} runs', lean[k], 'x real time',
        baseline=sorted(std)[rounds // 2], baseline_what='rclpy executor, median run',
        source='README.md "Speed on the graph"',
        note=f'periods lost {lost}' if any(lost) else '',
        details={'x_real_time_per_run': lean, 'rclpy_executor_x_real_time_per_run': std,
                 'loop_x_real_time_per_run': [100 / r['loop'] for r in runs['LeanExecutor']],
                 'rclpy_executor_loop_x_real_time_per_run':
                     [100 / r['loop'] for r in runs['rclpy executor']],
                 'in_process_x_real_time': 100 / t_in, 'periods_lost': lost})


if __name__ == '__main__':
    sys.exit(main())
