"""Benchmark of the controller under an input flood: imu/data at 10 kHz from another process.

The target: under a 10 kHz flood of valid-looking imu/data from another
process, the controller keeps its 100 Hz command period within 10 % at p99, keeps controlling
on the newest sample (or reports 'input flood' and sends 0 V, documented), and the flood adds
no memory.

Processes, each from this interpreter (the venv), in a private ROS domain:

* the controller on its steady-clock timer (no use_sim_time), config/controller.yaml with
  auto_arm true, realtime_priority 0 (normal scheduling, as the other processes) and a hold
  trajectory at yaw 0; a fresh process each round;
* a source process (:data:`SOURCE`): wheels/state at 100 Hz and imu/data -- a unit quaternion,
  frame imu_link, a body rate of 0.1 rad/s about z, specific force 9.81 m/s^2 up, stamps from
  one clock (CLOCK_REALTIME, strictly increasing) -- at 100 Hz in a baseline round and at
  10 kHz in a flood round, both on the QoS the controller subscribes with (topics.SENSOR_QOS).
  The messages are serialized by testbed_common.cdr.encode (one struct pack each), so one
  Python process reaches 10 kHz; it sleeps to each sample's deadline and publishes the
  overdue ones at once when a wake-up was late. The rate achieved is measured; a flood round
  below 9 kHz does not count;
* this process, the recorder: wheels/voltage_cmd arrival times (CLOCK_MONOTONIC), the
  controller's controller/attitude_error and controller/status, and the controller's VmRSS
  (/proc/<pid>/status) every 0.5 s.

Each sample's yaw is 0.1 rad/s times its stamp (from the middle of the round), so the yaw
error of each control step (controller/attitude_error, stamped at the step; hold at yaw 0)
names the sample that step used; the lag is how many samples the source had published (the
publish call returned) before that step's stamp after the one used: 0 is the newest. Its
sign is checked on the graph (the sign that matches the samples' stamps is taken).

Figures per round, baseline (100 Hz inputs) and flood (10 kHz) interleaved, 3 of each, 15 s
each (about 2.5 minutes in all):

* command period: p99 of |period - 10 ms| / 10 ms at the recorder, %; rule <= 10 %;
* memory: the controller's VmRSS at the end of the round minus at 2 s into it, MB; <= 5 MB;
* newest sample: p99 lag of the sample each step used, in samples of the round; <= 10
  samples (1 ms at 10 kHz: the fire_on_time lead of 0.3 ms, during which no message is taken,
  plus the step itself and the DDS hop);
* armed: the share of the round's controller/status messages that say armed (or 'input flood'
  with every command 0 V, the documented alternative), %; >= 100 %.

Each is judged on the median round pair (bench/report.py), the baseline round's figure beside
it; every round's figures go to the details.

Beside each round a bare Python loop sleeping to 100 Hz deadlines (no ROS) gives the timer
floor of that moment; on a shared virtual machine its p99 can move by tens of per cent within
one run, so a round hit by a burst of CPU steal misses 10 % whatever the controller does: the
median round pair is judged, and every round's floor and steal are printed and in the details.

    .venv/bin/python bench/bench_flood.py [--rounds 3] [--seconds 15] [--quick]
"""
import argparse
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import report

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, '..'))
os.environ.setdefault('ROS_DOMAIN_ID', str(60 + os.getpid() % 40))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
sys.path.insert(0, os.path.join(REPO, 'src', 'testbed_bringup'))
from testbed_common.dds_discovery import use_quick_discovery  # noqa: E402
use_quick_discovery()       # as the main job does (config/fastdds_discovery.xml)

PERIOD_S = 0.01             # the controller's command period (config/controller.yaml), s
BASE_HZ = 100.0             # imu/data rate of a baseline round, Hz
FLOOD_HZ = 10000.0          # imu/data rate of a flood round, Hz
MIN_FLOOD_HZ = 9000.0       # a flood round below this rate does not count, Hz
YAW_RATE = 0.1              # yaw of the samples: YAW_RATE * (stamp - the round's middle), rad/s
WARM_S = 2.0                # 100 Hz inputs before the round (the controller arms), s
SETTLE_S = 2.0              # memory growth is counted from this far into the round, s
RSS_EVERY_S = 0.5           # VmRSS sampling period, s
MATCH_TOL_NS = 1000         # a yaw matches a sample's stamp within this, ns

# The input source, in a process of its own: argv imu_hz, warm_s, run_s, output prefix. Warm-up
# at 100 Hz, then the round at imu_hz; wheels/state at 100 Hz throughout. Writes the round's
# stamps and publish-return times (CLOCK_REALTIME ns) and the round's start and end
# (CLOCK_MONOTONIC ns) to <prefix>.npz.
SOURCE = r"""
import ctypes, math, sys, time
import numpy as np
ctypes.CDLL(None).prctl(29, 1, 0, 0, 0)         # timer slack 1 ns: on-time wake-ups
import rclpy
from sensor_msgs.msg import Imu, JointState
from testbed_common.cdr import encode as cdr_encode
from testbed_common.nodes import topics
imu_hz, warm_s, run_s, out, yaw_rate = (float(sys.argv[1]), float(sys.argv[2]),
                                        float(sys.argv[3]), sys.argv[4], float(sys.argv[5]))
rclpy.init()
node = rclpy.create_node('flood_source')
imu_pub = node.create_publisher(Imu, topics.IMU_DATA, topics.SENSOR_QOS)
wheel_pub = node.create_publisher(JointState, topics.WHEELS_STATE, topics.SENSOR_QOS)
imu_enc = cdr_encode.Imu(topics.IMU_FRAME)
js_enc = cdr_encode.JointState(topics.BODY_FRAME, topics.WHEEL_NAMES)
end = time.monotonic() + 30.0
while not (imu_pub.get_subscription_count() and wheel_pub.get_subscription_count()):
    if time.monotonic() > end:
        print('source: no subscriber on imu/data and wheels/state in 30 s', flush=True)
        sys.exit(4)
    time.sleep(0.02)
time.sleep(0.3)
mono, real, sleep, sin, cos = time.monotonic_ns, time.time_ns, time.sleep, math.sin, math.cos
origin = real() + int(1e9 * (warm_s + 0.5 * run_s))      # yaw 0 in the middle of the round
K = yaw_rate * 1e-9
POS, VEL, W, A = (0.0, 0.0, 0.0), (5.0, 5.0, 5.0), (0.0, 0.0, yaw_rate), (0.0, 0.0, 9.81)
last = [0]


def run(hz, seconds, stamps=None, done=None):
    n = int(round(seconds * hz))
    p, pw = int(round(1e9 / hz)), 10_000_000
    t0 = mono()
    next_imu = next_w = t0
    i = 0
    while i < n:
        now = mono()
        if now >= next_w:
            s = max(real(), last[0] + 1)
            last[0] = s
            wheel_pub.publish(js_enc.encode(s, POS, VEL))
            next_w += pw
        if now >= next_imu:
            s = max(real(), last[0] + 1)
            last[0] = s
            h = 0.5 * K * (s - origin)
            imu_pub.publish(imu_enc.encode(s, (0.0, 0.0, sin(h), cos(h)), W, A))
            if stamps is not None:
                stamps[i] = s
                done[i] = real()
            i += 1
            next_imu += p
            if now - next_imu > 100 * p:     # a stall of > 100 samples: not caught up
                next_imu = now
            continue
        wait = min(next_imu, next_w) - mono()
        if wait > 0:
            sleep(wait * 1e-9)
    return t0, mono()


run(100.0, warm_s)
n = int(round(run_s * imu_hz))
stamps, done = np.zeros(n, np.int64), np.zeros(n, np.int64)
c0 = time.process_time()
t0, t1 = run(imu_hz, run_s, stamps, done)
cpu = time.process_time() - c0
np.savez(out, stamps=stamps, done=done, meta=np.array([t0, t1, origin], np.int64),
         cpu=np.array([cpu]))
node.destroy_node()
rclpy.try_shutdown()
"""

# The machine's own timer floor, measured beside each round: a bare Python loop (no ROS, the
# same timer slack) sleeping to 100 Hz deadlines until SIGINT, then printing its wake-up times
# (CLOCK_MONOTONIC ns). On a shared virtual machine its p99 moves from day to day and with the
# load.
TIMER_FLOOR = r"""
import ctypes, time
ctypes.CDLL(None).prctl(29, 1, 0, 0, 0)
P = 10_000_000
out = []
t_next = time.monotonic_ns() + P
try:
    while True:
        d = t_next - time.monotonic_ns()
        if d > 0:
            time.sleep(d * 1e-9)
        out.append(time.monotonic_ns())
        t_next += P
except KeyboardInterrupt:
    pass
print(' '.join(str(t) for t in out), flush=True)
"""


def pct(values, p):
    v = sorted(values)
    return v[min(len(v) - 1, int(p / 100.0 * len(v)))] if v else float('nan')


def rss_kb(pid):
    """The process's resident set (VmRSS of /proc/<pid>/status), kB; None once it is gone."""
    try:
        with open(f'/proc/{pid}/status') as f:
            for line in f:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def cpu_seconds(pid, tid=None):
    """User + system CPU time of a process (of its thread ``tid``), s (0 once it is gone)."""
    path = f'/proc/{pid}/stat' if tid is None else f'/proc/{pid}/task/{tid}/stat'
    try:
        with open(path) as f:
            fields = f.read().rsplit(')', 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def stop(p, timeout=10.0):
    if p.poll() is not None:
        return
    p.send_signal(2)
    try:
        p.wait(timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()


def expected_yaw_sign():
    """The sign s with yaw error = s * measured yaw for a hold at yaw 0, from the controller's
    own error kinematics (pure; the graph check in :func:`pick_sign` has the last word).
    """
    from testbed_common import quaternion as Q
    from attitude_control.error_kinematics import euler_errors_321
    e = euler_errors_321(Q.from_euler_321(0.3, 0.0, 0.0), Q.from_euler_321(0.0, 0.0, 0.0))
    return 1.0 if e[2] > 0 else -1.0


class Recorder:
    """The bench's rclpy node: command arrivals, attitude errors and status of the controller."""

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticStatus
        from geometry_msgs.msg import Vector3Stamped
        from std_msgs.msg import Float64MultiArray
        from testbed_common.nodes import topics
        from testbed_common.nodes.runner import (freeze_startup_objects, make_executor,
                                                 tune_process_for_latency)
        tune_process_for_latency()
        rclpy.init()
        self.topics = topics
        self.node = rclpy.create_node('bench_flood')
        self.ex = make_executor()
        self.ex.add_node(self.node)
        self.node.create_subscription(Float64MultiArray, topics.VOLTAGE_CMD, self.on_cmd,
                                      topics.COMMAND_QOS, raw=True)
        self.node.create_subscription(Vector3Stamped, topics.ATTITUDE_ERROR, self.on_err,
                                      topics.TELEMETRY_QOS, raw=True)
        self.node.create_subscription(DiagnosticStatus, topics.CONTROLLER_STATUS,
                                      self.on_status, topics.TELEMETRY_QOS)
        self.clear()
        freeze_startup_objects()

    def clear(self):
        self.cmd_t, self.cmd_src, self.cmd_raw = [], [], []
        self.err_raw = []
        self.status = []          # (arrival ns, message, {key: value})

    def on_cmd(self, raw, info):
        self.cmd_t.append(time.monotonic_ns())
        self.cmd_src.append(info['source_timestamp'])
        self.cmd_raw.append(raw)

    def on_err(self, raw):
        self.err_raw.append(raw)

    def on_status(self, msg):
        self.status.append((time.monotonic_ns(), msg.message,
                            {kv.key: kv.value for kv in msg.values}))

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.005)

    def shutdown(self):
        import rclpy
        self.node.destroy_node()
        rclpy.try_shutdown()


def controller_cmd(params, extra=()):
    return [sys.executable, '-m', 'attitude_control.nodes.controller_node', '--ros-args',
            '--params-file', params, '-p', 'auto_arm:=true', '-p', 'realtime_priority:=0',
            '-p', 'trajectory.type:=hold', *[x for p in extra for x in ('-p', p)]]


def run_round(rec, params, imu_hz, seconds, workdir, tag):
    """One round: a fresh controller, a source at ``imu_hz``; what the recorder saw."""
    out = os.path.join(workdir, f'{tag}')
    log = open(os.path.join(workdir, f'{tag}.controller.log'), 'w+')
    ctl = subprocess.Popen(controller_cmd(params), stdout=log, stderr=subprocess.STDOUT)
    floor = subprocess.Popen([sys.executable, '-c', TIMER_FLOOR], stdout=subprocess.PIPE,
                             stderr=subprocess.DEVNULL, text=True)
    src = subprocess.Popen([sys.executable, '-c', SOURCE, repr(imu_hz), repr(WARM_S),
                            repr(seconds), out, repr(YAW_RATE)],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    rec.clear()
    rss = []                     # (monotonic ns, kB)
    cpu = []                     # (monotonic ns, controller CPU s)
    s0 = report.cpu_times()
    try:
        next_rss = time.monotonic()
        deadline = time.monotonic() + WARM_S + seconds + 60.0
        while src.poll() is None:
            if ctl.poll() is not None:
                log.seek(0)
                lines = log.read().strip().splitlines() or ['no output']
                print('\n'.join(lines[-15:]), file=sys.stderr)
                raise RuntimeError(f'the controller exited with status {ctl.returncode}: '
                                   f'{lines[-1]}')
            if time.monotonic() > deadline:
                raise RuntimeError('the source did not finish in time')
            rec.ex.spin_once(timeout_sec=0.005)
            now = time.monotonic()
            if now >= next_rss:
                kb = rss_kb(ctl.pid)
                if kb is not None:
                    rss.append((time.monotonic_ns(), kb))
                    cpu.append((time.monotonic_ns(), cpu_seconds(ctl.pid),
                                cpu_seconds(ctl.pid, ctl.pid)))
                next_rss += RSS_EVERY_S
        rec.spin_for(0.2)        # the last commands in flight
        steal = report.steal_percent(s0)
    finally:
        stop(src)
        stop(ctl)
        floor.send_signal(2)
        try:
            wakeups = [int(x) for x in floor.communicate(timeout=10)[0].split()]
        except subprocess.TimeoutExpired:
            floor.kill()
            floor.wait()
            wakeups = []
        log.close()
    text = src.stdout.read() if src.stdout else ''
    if src.returncode != 0 or not os.path.exists(out + '.npz'):
        raise RuntimeError(f'the source failed (status {src.returncode}): {text.strip()[-400:]}')
    with np.load(out + '.npz') as z:
        data = {k: z[k] for k in z.files}
    os.unlink(out + '.npz')
    t0, t1, origin = (int(x) for x in data['meta'])
    return {'imu_hz_asked': imu_hz, 't0': t0, 't1': t1, 'origin': origin,
            'stamps': data['stamps'], 'done': data['done'],
            'source_cpu_s': float(data['cpu'][0]),
            'cmd_t': list(rec.cmd_t), 'cmd_src': list(rec.cmd_src), 'cmd_raw': list(rec.cmd_raw),
            'err_raw': list(rec.err_raw), 'status': list(rec.status), 'rss': rss, 'cpu': cpu,
            'floor': wakeups, 'steal': steal}


def decode_errors(raws):
    """[(step stamp ns, yaw error rad)] of serialized controller/attitude_error messages."""
    from rclpy.serialization import deserialize_message
    from geometry_msgs.msg import Vector3Stamped
    out = []
    for raw in raws:
        m = deserialize_message(raw, Vector3Stamped)
        out.append((m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec, m.vector.z))
    return out


def decode_commands(raws):
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray
    return [list(deserialize_message(raw, Float64MultiArray).data) for raw in raws]


def lags(r, errors, sign):
    """Lag (samples) of the sample each step of the round used behind the newest published
    before the step, and how many steps matched no sample of the round.
    """
    stamps, done = r['stamps'], r['done']
    out, unmatched = [], 0
    for t_step, yaw_err in errors:
        if not (stamps[0] <= t_step <= done[-1]) or yaw_err == 0.0:
            continue               # outside the round, or a step without a trusted attitude
        used = r['origin'] + sign * yaw_err / (YAW_RATE * 1e-9)
        i = int(np.searchsorted(stamps, used))
        best = min((j for j in (i - 1, i) if 0 <= j < len(stamps)),
                   key=lambda j: abs(stamps[j] - used), default=None)
        if best is None or abs(stamps[best] - used) > MATCH_TOL_NS:
            unmatched += 1
            continue
        newest = int(np.searchsorted(done, t_step, side='right')) - 1
        out.append(newest - best)
    return out, unmatched


def pick_sign(rounds):
    """The sign of yaw error against the measured yaw that matches the samples' stamps."""
    best = None
    for sign in (1.0, -1.0):
        n = sum(len(lags(r, r['errors'], sign)[0]) for r in rounds)
        if best is None or n > best[1]:
            best = (sign, n)
    return best


def period_jitter(times_ns):
    """|period - 10 ms| / 10 ms of consecutive times (ns), %."""
    return [100.0 * abs(1e-9 * (b - a) - PERIOD_S) / PERIOD_S
            for a, b in zip(times_ns, times_ns[1:])]


def analyse(r, sign, seconds):
    """The round's figures."""
    t0, t1 = r['t0'], r['t1']
    achieved = len(r['stamps']) / (1e-9 * (r['done'][-1] - r['stamps'][0]))
    arr = [t for t in r['cmd_t'] if t0 <= t <= t1]
    jitter = period_jitter(arr)
    floor = period_jitter([t for t in r['floor'] if t0 <= t <= t1])
    src = [t for t, a in zip(r['cmd_src'], r['cmd_t']) if t0 <= a <= t1]
    src_jitter = period_jitter(src)
    rss = [(t, kb) for t, kb in r['rss'] if t0 <= t <= t1 + int(0.5e9)]
    after = [(t, kb) for t, kb in rss if t >= t0 + int(SETTLE_S * 1e9)]
    growth = (after[-1][1] - after[0][1]) / 1024.0 if len(after) >= 2 else float('nan')
    peak = (max(kb for _, kb in after) - after[0][1]) / 1024.0 if after else float('nan')
    cpu = [c for c in r['cpu'] if t0 <= c[0] <= t1 + int(0.5e9)]
    span = 1e-9 * (cpu[-1][0] - cpu[0][0]) if len(cpu) >= 2 else float('nan')
    ctl_cpu = 100.0 * (cpu[-1][1] - cpu[0][1]) / span if len(cpu) >= 2 else float('nan')
    main_cpu = 100.0 * (cpu[-1][2] - cpu[0][2]) / span if len(cpu) >= 2 else float('nan')
    lag, unmatched = lags(r, r['errors'], sign)
    status = [(t, m, v) for t, m, v in r['status'] if t0 <= t <= t1]
    cmds = decode_commands([raw for raw, a in zip(r['cmd_raw'], r['cmd_t']) if t0 <= a <= t1])
    zero = all(v == 0.0 for c in cmds for v in c)
    conforming = [m for _, m, _ in status
                  if m.startswith('armed') or ('input flood' in m and zero)]
    armed_pct = 100.0 * len(conforming) / len(status) if status else float('nan')
    states = sorted({m.split(':')[0] for _, m, _ in status})
    rejected = {k: v for k, v in (status[-1][2] if status else {}).items()
                if k.startswith('rejected') and v not in ('0', '0.0')}     # the non-zero
    return {'imu_hz': achieved, 'commands': len(arr), 'p99_percent': pct(jitter, 99),
            'p50_percent': pct(jitter, 50), 'max_percent': max(jitter, default=float('nan')),
            'p99_percent_source_stamp': pct(src_jitter, 99),
            'p99_percent_bare_loop': pct(floor, 99),
            'rss_growth_MB': growth, 'rss_peak_over_start_MB': peak,
            'rss_MB_at_start': after[0][1] / 1024.0 if after else float('nan'),
            'controller_cpu_percent': ctl_cpu, 'controller_main_thread_cpu_percent': main_cpu,
            'source_cpu_percent': 100.0 * r['source_cpu_s'] / seconds,
            'lag_p50': pct(lag, 50), 'lag_p99': pct(lag, 99),
            'lag_max': max(lag, default=float('nan')), 'lag_steps': len(lag),
            'lag_unmatched': unmatched,
            'lag_p99_ms': pct(lag, 99) * 1e3 / achieved if lag else float('nan'),
            'armed_percent': armed_pct, 'status_messages': len(status), 'states': states,
            'commands_nonzero_percent': (100.0 * sum(any(v != 0.0 for v in c) for c in cmds)
                                         / len(cmds) if cmds else float('nan')),
            'rejected': rejected, 'steal_percent': r['steal']}


def print_round(name, f):
    print(f'   {name:8s} imu/data {f["imu_hz"]:7.0f} Hz; {f["commands"]} commands, '
          f'|period - 10 ms| p50 {f["p50_percent"]:.2f} p99 {f["p99_percent"]:.2f} max '
          f'{f["max_percent"]:.1f} % (at the publisher p99 {f["p99_percent_source_stamp"]:.2f} '
          f'%, a bare 100 Hz sleep loop beside it p99 {f["p99_percent_bare_loop"]:.2f} %)',
          flush=True)
    print(f'   {"":8s} RSS {f["rss_MB_at_start"]:.1f} MB at {SETTLE_S:g} s, growth '
          f'{f["rss_growth_MB"]:+.3f} MB (peak {f["rss_peak_over_start_MB"]:+.3f}); '
          f'controller CPU {f["controller_cpu_percent"]:.0f} % (its node thread '
          f'{f["controller_main_thread_cpu_percent"]:.0f} %, the DDS threads the rest), '
          f'source CPU {f["source_cpu_percent"]:.0f} %', flush=True)
    print(f'   {"":8s} sample used: lag p50 {f["lag_p50"]} p99 {f["lag_p99"]} max '
          f'{f["lag_max"]} samples ({f["lag_steps"]} steps, {f["lag_unmatched"]} unmatched; '
          f'p99 {f["lag_p99_ms"]:.2f} ms); armed in {f["armed_percent"]:.1f} % of '
          f'{f["status_messages"]} status messages (states {", ".join(f["states"]) or "-"}); '
          f'commands non-zero {f["commands_nonzero_percent"]:.0f} %; rejected '
          f'{f["rejected"] or "none"}; CPU steal {f["steal_percent"]:.1f} %', flush=True)


def measure(params, pairs, seconds):
    """Interleaved baseline and flood rounds; {'baseline': [figures], 'flood': [figures]}."""
    print(f'input flood: {pairs} baseline round(s) (imu/data at {BASE_HZ:g} Hz) and {pairs} '
          f'flood round(s) ({FLOOD_HZ:g} Hz) of {seconds:g} s, interleaved, each with a fresh '
          f'controller (steady clock, 100 Hz, hold, realtime_priority 0) after {WARM_S:g} s of '
          f'{BASE_HZ:g} Hz inputs; load average {os.getloadavg()[0]:.2f}', flush=True)
    rec = Recorder()
    params_path = params
    raw = {'baseline': [], 'flood': []}
    workdir = tempfile.mkdtemp(prefix='bench_flood_')
    try:
        for k in range(pairs):
            for name, hz in (('baseline', BASE_HZ), ('flood', FLOOD_HZ)):
                r = run_round(rec, params_path, hz, seconds, workdir, f'{name}{k}')
                r['errors'] = decode_errors(r.pop('err_raw'))
                raw[name].append(r)
                print(f'   round {k + 1} {name}: done ({len(r["cmd_t"])} commands, '
                      f'{len(r["stamps"])} samples)', flush=True)
                rec.spin_for(0.3)
    finally:
        rec.shutdown()
        for f in os.listdir(workdir):
            os.unlink(os.path.join(workdir, f))
        os.rmdir(workdir)
    sign, n = pick_sign(raw['baseline'] + raw['flood'])
    print(f'   yaw error = {sign:+g} x measured yaw (matched {n} steps; the error kinematics '
          f'give {expected_yaw_sign():+g})')
    got = {name: [analyse(r, sign, seconds) for r in rs] for name, rs in raw.items()}
    for k in range(pairs):
        print(f'   round pair {k + 1}:')
        for name in ('baseline', 'flood'):
            print_round(name, got[name][k])
    got['yaw_sign'] = sign
    return got


def targets(got, pairs, seconds):
    base, flood = got['baseline'], got['flood']
    ok = [k for k in range(pairs) if flood[k]['imu_hz'] >= MIN_FLOOD_HZ]
    low = [f'{flood[k]["imu_hz"]:.0f} Hz' for k in range(pairs) if k not in ok]
    note = (f'flood round(s) below {MIN_FLOOD_HZ:g} Hz not counted: {", ".join(low)}'
            if low else '')
    per_round = {key: {'baseline': [b[key] for b in base], 'flood': [f[key] for f in flood]}
                 for key in base[0] if key not in ('states', 'rejected')}
    details = {'per_round': per_round, 'rounds_counted': [k + 1 for k in ok],
               'seconds_per_round': seconds, 'yaw_sign': got['yaw_sign'],
               'states': {'baseline': [b['states'] for b in base],
                          'flood': [f['states'] for f in flood]},
               'rejected': {'baseline': [b['rejected'] for b in base],
                            'flood': [f['rejected'] for f in flood]}}

    def pick(key, smaller_is_better=True):
        """(figure, baseline, pair number) of the median pair. Every rule here is on the
        figure alone, so the median is that of the figures (as bench_graph.py's lockstep
        target); the baseline is the same pair's.
        """
        if not ok:
            return float('nan'), float('nan'), None
        fig = [flood[k][key] for k in ok]
        bl = [base[k][key] for k in ok]
        clean = [x if x == x else (math.inf if smaller_is_better else -math.inf) for x in fig]
        i = report.median_round(clean, [0.0] * len(clean), smaller_is_better=smaller_is_better)
        return fig[i], bl[i], ok[i] + 1

    def which(k):
        return f'median of {len(ok)} round pair(s) (pair {k})' if k else 'no flood round counted'

    out = []
    fig, bl, k = pick('p99_percent')
    floor = (f'a bare 100 Hz sleep loop (no ROS) beside the judged flood round: p99 '
             f'{flood[k - 1]["p99_percent_bare_loop"]:.1f} %, beside its baseline round '
             f'{base[k - 1]["p99_percent_bare_loop"]:.1f} %' if k else '')
    out.append(report.Target(
        'flood.command_period', 'wheels/voltage_cmd period at a recorder process, p99 of '
        f'|period - 10 ms| / 10 ms, imu/data at 10 kHz from another process; {which(k)}',
        fig, '%', baseline=bl, baseline_what='imu/data at 100 Hz, same run',
        note='; '.join(x for x in (note, floor) if x), details=details))
    fig, bl, k = pick('rss_growth_MB')
    out.append(report.Target(
        'flood.memory_growth', f'controller VmRSS growth from {SETTLE_S:g} s into a '
        f'{seconds:g} s flood round to its end; {which(k)}', fig, 'MB', baseline=bl,
        baseline_what='the same in a 100 Hz round', note=note))
    fig, bl, k = pick('lag_p99')
    out.append(report.Target(
        'flood.newest_sample', 'imu/data sample each control step used, behind the newest '
        f'published before the step, p99, samples at 10 kHz; {which(k)}', fig, 'samples',
        baseline=bl, baseline_what='the same at 100 Hz (samples of 10 ms)', note=note))
    fig, bl, k = pick('armed_percent', smaller_is_better=False)
    out.append(report.Target(
        'flood.armed', 'controller/status messages during a flood round saying armed (or '
        f"'input flood' with 0 V); {which(k)}", fig, '%', baseline=bl,
        baseline_what='the same in a 100 Hz round', note=note))
    return out


def main():
    ap = argparse.ArgumentParser(description='the controller under a 10 kHz imu/data flood')
    ap.add_argument('--rounds', type=int, default=3, help='round pairs (default 3)')
    ap.add_argument('--seconds', type=float, default=15.0, help='seconds per round (default 15)')
    ap.add_argument('--quick', action='store_true', help='one pair of 5 s rounds')
    args = ap.parse_args()
    pairs, seconds = (1, 5.0) if args.quick else (args.rounds, args.seconds)
    params = os.path.join(REPO, 'config', 'controller.yaml')
    rep = report.Report(__file__, quick=args.quick)
    names = ('flood.command_period', 'flood.memory_growth', 'flood.newest_sample',
             'flood.armed')
    t0 = time.perf_counter()
    rep.attempt(names, lambda: targets(measure(params, pairs, seconds), pairs, seconds))
    print(f'   ({time.perf_counter() - t0:.0f} s; load average {os.getloadavg()[0]:.2f})')
    return rep.finish()


if __name__ == '__main__':
    sys.exit(main())
