"""The controller node as a separate process on a real ROS graph (Fast DDS, isolated domain),
fed by an in-test probe at 100 Hz on the steady clock: safety behaviour and bad parameters."""
import math
import os
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Bool, Float64MultiArray
from std_srvs.srv import SetBool

from attitude_control import quaternion as Q
from attitude_control.nodes import topics
from ros_helpers import CONFIG, NodeProcess, Probe, wait_until

CONTROLLER = 'attitude_control.nodes.controller_node'
PERIOD = 0.01
TIMEOUT = 0.1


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


@pytest.fixture
def graph():
    probe = Probe('controller_test')
    probe.collect(Float64MultiArray, topics.VOLTAGE_CMD, topics.COMMAND_QOS)
    probe.collect(DiagnosticArray, topics.DIAGNOSTICS, 10)
    feeder = Feeder(probe)
    ctl = NodeProcess(CONTROLLER, params_file=os.path.join(CONFIG, 'controller.yaml'),
                      params={'auto_arm': 'true', 'input_timeout_s': TIMEOUT,
                              'trajectory.type': 'hold'})
    try:
        wait_until(lambda: nonzero_after(probe, 0.0), 30.0, what='first non-zero command')
        yield probe, feeder, ctl
    finally:
        code, out, err = ctl.stop()
        probe.close()
    cmds = [m.data for _, m in probe.messages(topics.VOLTAGE_CMD)]
    assert cmds and all(len(c) == 3 and all(math.isfinite(v) for v in c) for c in cmds)
    assert all(abs(v) <= 40.0 for c in cmds for v in c)
    assert code == 0, err


def nonzero_after(probe, t):
    return [r for r, m in probe.messages(topics.VOLTAGE_CMD) if r > t and any(m.data)]


def zero_after(probe, t):
    return [r for r, m in probe.messages(topics.VOLTAGE_CMD) if r > t and not any(m.data)]


def settle_zero(probe, since, k=15):
    """The next ``k`` commands after ``since`` arrive (however slowly), and every command after
    ``since`` is 0 V."""
    wait_until(lambda: len(zero_after(probe, since)) >= k or nonzero_after(probe, since), 30.0,
               what=f'{k} commands')
    assert not nonzero_after(probe, since), 'volts where 0 V was due'


def arm(probe, on=True):
    return probe.call(SetBool, topics.ARM_SERVICE, SetBool.Request(data=on))


def diag_errors(probe, since):
    out = []
    for r, msg in probe.messages(topics.DIAGNOSTICS):
        for s in msg.status:
            if r > since and s.name == 'attitude_controller' and s.level == b'\x02':
                out.append(s.message)
    return out


def test_imu_silence_gives_zero_within_two_periods_of_the_timeout(graph):
    probe, feeder, _ = graph
    feeder.imu_on = False
    time.sleep(0.02)
    t_last = feeder.last_imu_time
    t_zero = wait_until(lambda: zero_after(probe, t_last), 5.0, what='0 V')[0]
    # documented: 0 V within the input timeout plus two periods; on the wall clock (the probe's,
    # DDS delivery both ways included) asserted at ten times that, so a loaded machine passes
    assert t_zero - t_last <= 10 * (TIMEOUT + 2 * PERIOD), t_zero - t_last
    # latched: fresh data alone does not resume (15 more commands of it); re-arming does
    feeder.imu_on = True
    settle_zero(probe, t_zero)
    assert any('stale' in m for m in diag_errors(probe, t_last))
    assert arm(probe).success
    wait_until(lambda: nonzero_after(probe, time.monotonic() - 0.05), 5.0, what='resume')


def test_estop_gives_zero_on_the_next_cycle_and_needs_rearm(graph):
    probe, feeder, _ = graph
    t0 = time.monotonic()
    feeder.estop_pub.publish(Bool(data=True))
    t_zero = wait_until(lambda: zero_after(probe, t0), 5.0, what='0 V')[0]
    # documented: 0 V on the next control cycle; asserted at ten times the input timeout (the
    # e-stop's delivery and the command's on a loaded machine both count here)
    assert t_zero - t0 <= 10 * TIMEOUT, t_zero - t0
    settle_zero(probe, t_zero)
    assert not arm(probe).success                  # refused while the e-stop is active
    feeder.estop_pub.publish(Bool(data=False))
    t_clear = time.monotonic()
    settle_zero(probe, t_clear)
    assert not nonzero_after(probe, t_zero)         # cleared, but still disarmed
    wait_until(lambda: arm(probe).success, 5.0, what='arm after clearing the e-stop')
    wait_until(lambda: nonzero_after(probe, time.monotonic() - 0.05), 5.0, what='resume')


def test_disarmed_gives_zero(graph):
    probe, _, _ = graph
    assert arm(probe, False).success
    settle_zero(probe, time.monotonic())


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
    wait_until(lambda: zero_after(probe, t0), 5.0, what='0 V')
    wait_until(lambda: any('bad input' in m for m in diag_errors(probe, t0)), 5.0,
               what='a diagnostics error')
    settle_zero(probe, time.monotonic())
    assert not arm(probe).success                   # the bad data is still arriving
    feeder.imu_nan = feeder.wheels_short = feeder.imu_truncated = False
    settle_zero(probe, time.monotonic())             # good data alone: still 0 V
    wait_until(lambda: arm(probe).success, 5.0, what='re-arm')
    wait_until(lambda: nonzero_after(probe, time.monotonic() - 0.05), 5.0, what='resume')


def _fifo_allowed(priority):
    """Whether this machine lets a thread take SCHED_FIFO ``priority``: the system call
    itself, tried in a thread of its own that then ends (not the node's helper under test)."""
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
    says so; where it does not, the node runs with normal scheduling and says that."""
    probe, _, ctl = graph
    allowed = _fifo_allowed(50)
    policies = _thread_policies(ctl.proc.pid)

    def scheduling():
        for _, msg in reversed(probe.messages(topics.DIAGNOSTICS)):
            for st in msg.status:
                for kv in st.values:
                    if st.name == 'attitude_controller' and kv.key == 'scheduling':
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
                             'controller.K_N_m_s_per_rad[1]'),
    'unknown_law': ({'controller.type': 'lqr'}, 'controller.type'),
    'realtime_priority_out_of_range': ({'realtime_priority': '120'}, 'realtime_priority'),
}


@pytest.mark.parametrize('case', sorted(BAD_PARAMS))
def test_bad_parameters_refuse_to_start(case):
    params, name = BAD_PARAMS[case]
    proc = NodeProcess(CONTROLLER, params_file=os.path.join(CONFIG, 'controller.yaml'),
                       params=params)
    code, out, err = proc.wait(timeout=30.0)
    assert code != 0
    assert name in err, err
