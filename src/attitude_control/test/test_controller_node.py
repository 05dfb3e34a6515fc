"""The controller node as a separate process on a real ROS graph (Fast DDS, isolated domain),
fed by an in-test probe at 100 Hz on the steady clock: safety behaviour and bad parameters.

The reaction times are counted in the controller's own control periods -- it sends one
wheels/voltage_cmd and one stamped copy on controller/voltage per period -- and ordered by the
stamps it writes, not timed by the test: a slow or busy machine delays messages and makes the
node skip periods, which cannot fail these checks. Wall-clock bounds are at least ten times
the documented figure, against gross delays only.
"""
import math
import os
import re
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Bool, Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from testbed_common import quaternion as Q
from testbed_common.nodes import topics
from testbed_common.testing.ros_helpers import CONFIG, NodeProcess, Probe, wait_for, wait_until

CONTROLLER = 'attitude_control.nodes.controller_node'
NODE = 'attitude_controller'             # its name in /diagnostics
PERIOD = 0.01
# input_timeout_s: longer than the config's 0.1 s, because the probe's feeder runs in this test
# process and stalls on a loaded machine (past 0.1 s once the graph runs, longer while a node
# starts); a stall past the timeout is lost input to the controller and latches 0 V
TIMEOUT = 0.5
SETTLE = 20             # commands waited for to show that something keeps (not) happening
WAIT_S = 30.0           # polls for something to happen (generous: a loaded 2-core machine)
STARTUP_S = 120.0       # a node process: rclpy import, law kernel load, discovery (loaded)


class Feeder:
    """Publishes imu/data and wheels/state at 100 Hz from the probe's executor."""

    def __init__(self, probe):
        self.probe = probe
        self.imu_pub = probe.node.create_publisher(Imu, topics.IMU_DATA, topics.SENSOR_QOS)
        self.wheel_pub = probe.node.create_publisher(JointState, topics.WHEELS_STATE,
                                                     topics.SENSOR_QOS)
        self.estop_pub = probe.node.create_publisher(Bool, topics.ESTOP, topics.ESTOP_QOS)
        self.imu_on = True
        self.imu_nan = False
        self.imu_truncated = False     # serialized bytes cut short: not a decodable Imu
        self.wheels_short = False
        self.last_imu_time = None
        self.ticks = 0                 # completed ticks
        self.q = Q.from_euler_321(0.05, -0.03, 0.02)     # 3-4 deg off the held identity
        probe.node.create_timer(PERIOD, self.tick)

    def tick(self):
        now = self.probe.node.get_clock().now().to_msg()
        if self.imu_on:
            m = Imu()
            m.header.stamp = now
            m.header.frame_id = 'imu_link'
            x, y, z, w = Q.to_xyzw(self.q)
            if self.imu_nan:
                x = float('nan')
            m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w = x, y, z, w
            self.imu_pub.publish(serialize_message(m)[:60] if self.imu_truncated else m)
            self.last_imu_time = time.monotonic()
        j = JointState()
        j.header.stamp = now
        j.name = list(topics.WHEEL_NAMES[:2] if self.wheels_short else topics.WHEEL_NAMES)
        j.position = [0.0] * len(j.name)
        j.velocity = [10.0] * len(j.name)
        self.wheel_pub.publish(j)
        self.ticks += 1

    def stop_imu(self):
        """Stop imu/data; the monotonic time the last sample was published (read once a tick
        that began after the switch has ended, so a tick under way at the switch counts).
        """
        n = self.ticks
        self.imu_on = False
        wait_until(lambda: self.ticks >= n + 2, WAIT_S, what='two feeder ticks')
        return self.last_imu_time


@pytest.fixture
def graph():
    probe = Probe('controller_test')
    probe.collect(Float64MultiArray, topics.VOLTAGE_CMD, topics.COMMAND_QOS)
    probe.collect(Vector3Stamped, topics.VOLTAGE_TELEMETRY, topics.TELEMETRY_QOS)
    probe.collect(DiagnosticArray, topics.DIAGNOSTICS, 10)
    feeder = Feeder(probe)
    ctl = NodeProcess(CONTROLLER, params_file=os.path.join(CONFIG, 'controller.yaml'),
                      params={'auto_arm': 'true', 'input_timeout_s': TIMEOUT,
                              'trajectory.type': 'hold'})
    try:
        wait_until(lambda: probe.messages(topics.VOLTAGE_CMD), STARTUP_S, what='a command')
        # auto_arm arms at the first good inputs; a stall past TIMEOUT before that latches 0 V
        # (likely while the node starts and discovers the probe): then arm by hand
        if not wait_for(lambda: nonzero_after(probe, 0.0), 2.0):
            rearm_and_resume(probe)
        wait_until(lambda: periods(probe), WAIT_S, what='controller/voltage')
        yield probe, feeder, ctl
    finally:
        code, out, err = ctl.stop(timeout=30.0)
        probe.close()
    cmds = [m.data for _, m in probe.messages(topics.VOLTAGE_CMD)]
    assert cmds and all(len(c) == 3 and all(math.isfinite(v) for v in c) for c in cmds)
    assert all(abs(v) <= 40.0 for c in cmds for v in c)
    assert code == 0, err


def nonzero_after(probe, t):
    return [r for r, m in probe.messages(topics.VOLTAGE_CMD) if r > t and any(m.data)]


def zero_after(probe, t):
    return [r for r, m in probe.messages(topics.VOLTAGE_CMD) if r > t and not any(m.data)]


def wait_commands(probe, t, n=SETTLE):
    """Wait until ``n`` commands arrived after ``t`` (probe time): that many control periods
    passed, however long the machine took for them.
    """
    wait_until(lambda: len([r for r, _ in probe.messages(topics.VOLTAGE_CMD) if r > t]) >= n,
               WAIT_S, what=f'{n} commands')


def periods(probe, after_ns=None):
    """(stamp ns, non-zero) of the control periods on controller/voltage (stamped by the
    controller when it ran the period; one per period), stamped after ``after_ns``.
    """
    out = []
    for _, m in probe.messages(topics.VOLTAGE_TELEMETRY):
        stamp = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        if after_ns is None or stamp > after_ns:
            out.append((stamp, any((m.vector.x, m.vector.y, m.vector.z))))
    return out


def statuses(probe):
    """(stamp ns, message, {key: value}) of the controller's /diagnostics, stamped on its
    clock when it published them (right after the event that made it publish).
    """
    out = []
    for _, msg in probe.messages(topics.DIAGNOSTICS):
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        for s in msg.status:
            if s.name == NODE:
                out.append((stamp, s.message, {kv.key: kv.value for kv in s.values}))
    return out


def first_status(probe, key, value, after_ns):
    """The stamp of the first controller status after ``after_ns`` with ``key`` == ``value``
    (waited for).
    """
    def find():
        return [st for st, _, v in statuses(probe) if st > after_ns and v.get(key) == value]
    return wait_until(find, WAIT_S, what=f'{key} {value} on /diagnostics')[0]


def arm(probe, on=True):
    return probe.call(SetBool, topics.ARM_SERVICE, SetBool.Request(data=on))


def reset_estop(probe):
    return probe.call(Trigger, f'/{NODE}/reset_estop', Trigger.Request())


def rearm_and_resume(probe):
    """Arming succeeds and commands with volts follow. Polled: good inputs may still be on
    their way, and a stall of the feeder past TIMEOUT right after arming would latch 0 V
    again (then arming is tried again).
    """
    def resumed():
        t = time.monotonic()
        return arm(probe).success and wait_for(lambda: nonzero_after(probe, t), 2.0)
    wait_until(resumed, WAIT_S, what='re-arm and resume')


def diag_errors(probe, since):
    out = []
    for r, msg in probe.messages(topics.DIAGNOSTICS):
        for s in msg.status:
            if r > since and s.name == NODE and s.level == b'\x02':
                out.append(s.message)
    return out


def diag_rejections(probe, since, topic):
    """The controller's counts of rejected ``topic`` messages in its errors (level ERROR)
    since ``since`` (counted whichever fault it latched first).
    """
    out = []
    for r, msg in probe.messages(topics.DIAGNOSTICS):
        for s in msg.status:
            if r > since and s.name == NODE and s.level == b'\x02':
                out += [int(kv.value) for kv in s.values
                        if kv.key.startswith(f'rejected {topic} ') and int(kv.value)]
    return out


def test_imu_silence_gives_zero_within_two_periods_of_the_timeout(graph):
    """Documented: 0 V within the input timeout plus two periods of the last imu/data. Counted
    in the controller's periods from when it received that sample (it says how old the sample
    was when it went to 0 V; the probe only knows when it sent it, and DDS may deliver it
    late): at most TIMEOUT / PERIOD + 1 periods with volts (one of them possibly the late call
    of a deadline just before the sample arrived), then 0 V. A slow controller skips periods,
    which only lowers the count.
    """
    probe, feeder, _ = graph
    t_last = feeder.stop_imu()
    t_zero = wait_until(lambda: zero_after(probe, t_last), WAIT_S, what='0 V')[0]
    # wall clock: ten times the documented TIMEOUT + 2 PERIOD
    assert t_zero - t_last <= 10 * (TIMEOUT + 2 * PERIOD), t_zero - t_last
    stale = wait_until(lambda: [m for m in diag_errors(probe, t_last) if 'stale' in m], WAIT_S,
                       what='a stale-input error')[0]
    # (imu/data; or the wheels, if a stall of the feeder let them go stale first: the same
    # count holds from that sample)
    age_s = float(re.search(r'is stale \((\d+\.\d+) s old', stale).group(1))
    zero = wait_until(lambda: [s for s, nz in periods(probe) if not nz], WAIT_S,
                      what='a 0 V period on controller/voltage')[0]
    # periods the controller ran after it received the last sample: stamped after
    # zero - age (less the 0.5 ms the age is rounded to, and 0.5 ms of clock slew: a period
    # at the border is left out, which can only lower the count)
    received = zero - int((age_s - 0.001) * 1e9)
    late = [s for s, nz in periods(probe, received) if s < zero]
    assert len(late) <= round(TIMEOUT / PERIOD) + 1, (len(late), stale)
    # latched: fresh data alone does not resume (SETTLE more periods of it); re-arming does
    feeder.imu_on = True
    wait_commands(probe, time.monotonic())
    assert not nonzero_after(probe, t_zero)
    rearm_and_resume(probe)


def test_estop_gives_zero_on_the_next_cycle_and_needs_rearm(graph):
    """Documented: 0 V on the next control cycle after the e-stop. In the controller's own
    order: every period it stamped after it took the e-stop (its /diagnostics says so at once)
    is 0 V, and after the first 0 V command no other kind arrives.
    """
    probe, feeder, _ = graph
    t0, t0_ns = time.monotonic(), time.time_ns()        # (the controller stamps ROS time)
    feeder.estop_pub.publish(Bool(data=True))
    t_zero = wait_until(lambda: zero_after(probe, t0), WAIT_S, what='0 V')[0]
    # wall clock, against gross delays only (the order below is the check): 100 periods, for
    # the documented one (a loaded host can take several periods to deliver both messages)
    assert t_zero - t0 <= 100 * PERIOD, t_zero - t0
    taken = first_status(probe, 'estop', 'latched', t0_ns)
    wait_until(lambda: len(periods(probe, taken)) >= SETTLE, WAIT_S, what='periods after')
    assert not [s for s, nz in periods(probe, taken) if nz], 'a period with volts after e-stop'
    assert not nonzero_after(probe, t_zero)
    assert not arm(probe).success                  # refused while the e-stop is active
    t_false = time.time_ns()
    feeder.estop_pub.publish(Bool(data=False))     # a false alone clears nothing
    wait_until(lambda: [v for st, _, v in statuses(probe) if st > t_false
                        and v.get('estop_false_ignored', '0') != '0'], WAIT_S,
               what='false counted')
    assert not arm(probe).success and statuses(probe)[-1][2]['estop'] == 'latched'
    # the operator's reset, at least 1 s after the last true (refused before: see test/core)
    reset = wait_until(lambda: (r := reset_estop(probe)).success and r, WAIT_S, period=0.5,
                       what='reset_estop accepted')
    assert 'cleared' in reset.message
    cleared = first_status(probe, 'estop', 'clear', t_false)
    wait_until(lambda: len(periods(probe, cleared)) >= SETTLE, WAIT_S, what='periods after')
    assert not nonzero_after(probe, t_zero)         # cleared, but still disarmed
    rearm_and_resume(probe)


def test_disarmed_gives_zero(graph):
    """0 V on every period from the one after the disarm request (the controller's order)."""
    probe, _, _ = graph
    t0_ns = time.time_ns()
    assert arm(probe, False).success
    disarmed = first_status(probe, 'armed', 'false', t0_ns)
    wait_until(lambda: len(periods(probe, disarmed)) >= SETTLE, WAIT_S, what='periods after')
    assert not [s for s, nz in periods(probe, disarmed) if nz], 'a period with volts'


@pytest.mark.parametrize('fault', ['nan', 'wrong_length', 'undecodable'])
def test_bad_input_gives_zero_and_an_error_until_good_data_and_rearm(graph, fault):
    probe, feeder, _ = graph
    t0 = time.monotonic()
    if fault == 'nan':
        feeder.imu_nan = True
    elif fault == 'undecodable':       # rclpy publishes bytes as they are: 60 of an Imu's 324
        feeder.imu_truncated = True
    else:
        feeder.wheels_short = True
    t_zero = wait_until(lambda: zero_after(probe, t0), WAIT_S, what='0 V')[0]
    topic = topics.WHEELS_STATE if fault == 'wrong_length' else topics.IMU_DATA
    wait_until(lambda: diag_rejections(probe, t0, topic), WAIT_S,
               what=f'an error counting the rejected {topic}')
    # the last good sample arrived before the error was published: > TIMEOUT later it is
    # stale (a slow machine only makes it older), so arming is refused
    time.sleep(2 * TIMEOUT)
    assert not arm(probe).success                   # the bad data is still arriving
    feeder.imu_nan = feeder.wheels_short = feeder.imu_truncated = False
    wait_commands(probe, time.monotonic())
    assert not nonzero_after(probe, t_zero)         # good data alone: still 0 V
    rearm_and_resume(probe)


def _fifo_allowed(priority):
    """Whether the host lets a thread take SCHED_FIFO ``priority``: the system call
    itself, tried in a thread of its own that then ends (not the node's helper under test).
    """
    out = []

    def attempt():
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except OSError:
            out.append(False)
        else:
            out.append(True)
    t = threading.Thread(target=attempt)
    t.start()
    t.join()
    return out[0]


def _thread_policies(pid):
    """{thread id: scheduling policy} of a process, from /proc (0 normal, 1 SCHED_FIFO)."""
    out = {}
    for tid in os.listdir(f'/proc/{pid}/task'):
        with open(f'/proc/{pid}/task/{tid}/stat') as f:
            fields = f.read().rsplit(')', 1)[1].split()
        out[int(tid)] = int(fields[38])          # field 41 of stat(5): policy
    return out


def test_realtime_priority_puts_only_the_control_thread_under_fifo(graph):
    """config/controller.yaml asks for SCHED_FIFO 50. Where the OS allows it, the node's main
    thread (timer, step, command) runs under it, the DDS threads do not, and /diagnostics
    says so; where it does not, the node runs with normal scheduling and says that.
    """
    probe, _, ctl = graph
    allowed = _fifo_allowed(50)
    policies = _thread_policies(ctl.proc.pid)

    def scheduling():
        for _, msg in reversed(probe.messages(topics.DIAGNOSTICS)):
            for st in msg.status:
                for kv in st.values:
                    if st.name == NODE and kv.key == 'scheduling':
                        return kv.value
        return None
    wait_until(lambda: scheduling() is not None, 5.0, what='scheduling in /diagnostics')
    others = [p for tid, p in policies.items() if tid != ctl.proc.pid]
    assert others and all(p == 0 for p in others), policies
    if allowed:
        assert policies[ctl.proc.pid] == 1 and scheduling() == 'SCHED_FIFO 50'
    else:
        assert policies[ctl.proc.pid] == 0 and scheduling() == 'SCHED_OTHER'


BAD_PARAMS = {
    'out_of_range_gain': ({'controller.phi_rad_s': '-0.5'}, 'controller.phi_rad_s'),
    'wrong_type': ({'controller.e_max_V': 'forty'}, 'controller.e_max_V'),
    'inertia_not_positive_definite': (
        {'controller.J_hat0_kg_m2': '[1.0,0.0,0.0,0.0,1.0,0.0,0.0,0.0,-1.0]'},
        'controller.J_hat0_kg_m2'),
    'negative_gain_vector': ({'controller.K_N_m_s_per_rad': '[4.0,-4.0,4.0]'},
                             'controller.K_N_m_s_per_rad'),
    'unknown_law': ({'controller.type': 'lqr'}, 'controller.type'),
    'realtime_priority_out_of_range': ({'realtime_priority': '120'}, 'realtime_priority'),
}


@pytest.mark.parametrize('case', sorted(BAD_PARAMS))
def test_bad_parameters_refuse_to_start(case):
    params, name = BAD_PARAMS[case]
    proc = NodeProcess(CONTROLLER, params_file=os.path.join(CONFIG, 'controller.yaml'),
                       params=params)
    code, out, err = proc.wait(timeout=STARTUP_S)
    assert code != 0
    assert name in err, err
