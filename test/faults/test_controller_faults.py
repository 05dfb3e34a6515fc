"""Faults injected into a running controller (a separate process on a real ROS graph), and the
documented reaction on what it publishes: 0 V (wheels/voltage_cmd and its stamped copy
controller/voltage), the named fault on /diagnostics, and recovery only by the documented step
(re-arm; the e-stop reset service).

Three graphs, one controller process at a time (test/faults/fault_graph.py): on the steady
clock at 100 Hz, fed by a probe at 100 Hz (an absurd sample, a stamp far ahead, a restarted
source, a flood of rejected messages, a second command publisher, an e-stop from a default-QoS
publisher); the same at 1 Hz (0 V goes out when a fault is taken, not at the next period); and
with ``use_sim_time``, fed by a probe that is a simulated plant (``/clock`` + imu/data +
wheels/state stamped with it: the reference's trajectory time, the dead plant, the restarted
plant). The tests of one graph run in file order on its process; each starts from an armed
controller commanding volts (the restarted plant: from the dead plant the test before left).

The reactions are checked in the controller's own order: the stamps it writes on its periods
and /diagnostics, and the order in which its one writer sent the commands of a topic. Wall-clock
bounds only fail a test that hangs.
"""
import pathlib
import re
import time

import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Bool, Float64MultiArray
import yaml

from testbed_common.nodes import topics
from faults.fault_graph import (ERROR, finite_commands, Graph, ordered_zero_after_volts,
                                PERIOD, PERIOD_NS, POLL_S, SETTLE, time_of_ns, WAIT_S)
from testbed_common.testing.ros_helpers import CONFIG, wait_until

pytestmark = pytest.mark.ros

_LAW = yaml.safe_load(pathlib.Path(CONFIG, 'controller.yaml').read_text())[
    '/**/attitude_controller']['ros__parameters']['controller']
#: Steady graph: input_timeout_s longer than the config's 0.1 s, because the probe's feeder
#: runs in this test process and stalls on a loaded machine (a stall past the timeout is a
#: stale-input fault that the tests would have to tell from the injected one). The adaptation
#: runs in every armed period (no sliding-phase gate, no freeze on saturation), so that a
#: rejected sample that reached the law would show in the estimates.
STEADY_PARAMS = {'input_timeout_s': 1.0, 'trajectory.type': 'hold',
                 'controller.s_gate_rad_s': '1.0e+12',
                 'controller.freeze_on_saturation': 'false'}
STEADY_TIMEOUT_S = 1.0            # the default, explicit: the watchdog's limit on the steady clock
SIM_PARAMS = {'steady_timeout_s': STEADY_TIMEOUT_S}
#: A slow control rate, to tell 0 V sent at once (an extra command) from 0 V at the next period
SLOW_PARAMS = dict(STEADY_PARAMS, control_rate_hz=1.0)
SLOW_PERIOD_NS = 1_000_000_000
WATCH_PERIOD_S = 0.1
GAMMA1 = _LAW['Gamma1_per_s']                 # disturbance adaptation gains, 1/s
DIAG_MAX_BYTES = 4096
FLOOD = 2000
WATCHDOG_TEXT = re.compile(r'no input for (\d+\.\d+) s on the steady clock \(timeout [\d.]+ s\): '
                           r'the plant or /clock stopped|/clock stopped for (\d+\.\d+) s')


class Graphs:
    """One graph at a time (two controllers in one domain would be two command publishers)."""

    def __init__(self):
        self.kind = None
        self.graph = None

    def get(self, kind, ready=True):
        if self.kind != kind:
            self.close()
            self.graph = (Graph('sim', sim=True, params=SIM_PARAMS) if kind == 'sim'
                          else Graph(kind, params=SLOW_PARAMS if kind == 'slow'
                                     else STEADY_PARAMS))
            self.kind = kind
            self.graph.start()
        if ready:
            self.graph.ready()
        return self.graph

    def close(self):
        g, self.graph, self.kind = self.graph, None, None
        if g is None:
            return
        code, err = g.close()
        assert finite_commands(g.command_data()), 'a command not 3 finite volts within 40 V'
        assert code == 0, err[-3000:]


@pytest.fixture(scope='module')
def graphs():
    holder = Graphs()
    yield holder
    holder.close()


@pytest.fixture
def steady(graphs):
    return graphs.get('steady')


@pytest.fixture
def slow(graphs):
    return graphs.get('slow')


@pytest.fixture
def sim(graphs):
    return graphs.get('sim')


@pytest.fixture
def sim_as_left(graphs):
    """The simulated-time graph as the last test left it (a dead plant, not re-armed)."""
    return graphs.get('sim', ready=False)


def assert_zero_from_the_fault(g, fault, since):
    """The documented reaction in the controller's order: the commands it sent after
    ``since`` are (some with volts, then) only 0 V; every period it stamped after it
    published the fault is 0 V, and the first 0 V period is stamped before that status (the
    0 V went out before the fault was reported; that it goes out at once and not at the next
    period shows at 1 Hz: test_zero_is_sent_when_the_fault_is_taken_not_at_the_next_period).
    """
    after = g.wait_periods(fault.stamp_ns)
    assert not [st for st, nz in after if nz], 'a period with volts after the fault'
    flags = g.commands(since)
    assert ordered_zero_after_volts(flags), flags[-3 * SETTLE:]
    seq = g.periods(since=since)
    assert ordered_zero_after_volts([nz for _, nz in seq]), seq[-3 * SETTLE:]
    first_zero = next(st for st, nz in seq if not nz)
    assert first_zero <= fault.stamp_ns, (first_zero, fault.stamp_ns)


def assert_resumed_without_fault(g, armed):
    """After a successful arm (its status ``armed``, from :func:`rearm`): SETTLE periods
    stamped after it, all with volts, and every status published from it on says armed (never
    'armed' and then a fault).
    """
    periods = g.wait_periods(armed.stamp_ns, since=armed.asked)
    assert all(nz for _, nz in periods), periods
    after = g.next_status(time.monotonic())
    statuses = [s for s in g.statuses(armed.recv - 1e-6) if s.recv <= after.recv]
    assert statuses and all(s.state == 'armed' for s in statuses), statuses


def rearm(g):
    """Re-arm until commands with volts follow; the first 'armed' status of the arm that
    succeeded (refused requests publish their state too).
    """
    t = time.monotonic()
    g.rearm_and_resume()
    armed = g.wait_status(lambda s: s.state == 'armed', t, 'armed')
    armed.asked = t
    return armed


# --- the steady graph ------------------------------------------------------------------------
def test_absurd_body_rate_gives_zero_until_rearmed_and_leaves_the_estimates(steady):
    """One imu/data with body rates of 1e9 rad/s: rejected as out of bounds (counted once), a
    fault; 0 V from the very next command until re-armed; the estimates published after it
    are those of the last period before it.
    """
    g = steady
    before = g.next_status(time.monotonic())
    t0 = time.monotonic()

    def absurd(m):
        m.angular_velocity.x = m.angular_velocity.y = m.angular_velocity.z = 1e9
    g.feeder.inject(absurd)
    fault = g.wait_status(lambda s: s.state == 'fault', t0, 'the fault')
    assert fault.level == ERROR
    assert re.fullmatch(r'fault: bad input on imu/data: angular_velocity\[0\] = 1e\+09 rad/s '
                        r'exceeds the plausible 20 rad/s', fault.message), fault.message
    assert fault.values['fault'] == fault.message[len('fault: '):]
    assert fault.values['armed'] == 'false'
    assert fault.count('rejected imu/data out_of_bounds') == \
        before.count('rejected imu/data out_of_bounds') + 1
    assert fault.count('faults') == before.count('faults') + 1
    assert_zero_from_the_fault(g, fault, t0)
    # estimates. tau_hat (stamped with the period) adapts in every armed period: a period
    # publishes the estimate it used, then updates it by dt Gamma1 s (s of that period, on
    # controller/sliding_surface). After the fault it stays at the last armed period's
    # update (or at the published value, were the telemetry the updated one); the rejected
    # sample (s ~ 1e9 rad/s) would have moved it by ~5e7 N m.
    tau = g.stamped(topics.DISTURBANCE_ESTIMATE)
    s = g.stamped(topics.SLIDING)
    last_volts = max(st for st, nz in g.periods() if nz and st <= fault.stamp_ns)
    expected = [t + PERIOD * g1 * si for t, g1, si in zip(tau[last_volts], GAMMA1,
                                                          s[last_volts])]
    after = [v for st, v in tau.items() if st > last_volts]
    assert after and all(v == after[0] for v in after), after[:3]
    assert after[0] == pytest.approx(expected, rel=1e-9, abs=1e-12) or \
        after[0] == tau[last_volts], (after[0], expected, tau[last_volts])
    older = sorted(st for st in tau if st < last_volts)
    assert tau[older[-SETTLE]] != tau[last_volts], 'tau_hat did not adapt: the check is empty'
    # J_hat: 6 numbers (J11 J12 J13 J22 J23 J33), unchanged (omega = 0: no inertia
    # information), and no update was refused (a used sample would have left the set)
    J_before = [list(m.data) for r, m in g.probe.messages(topics.INERTIA_ESTIMATE) if r < t0]
    J_after = [list(m.data) for r, m in g.probe.messages(topics.INERTIA_ESTIMATE)
               if r > fault.recv]
    assert J_before and all(len(j) == 6 for j in J_before + J_after)
    assert J_after and all(j == J_before[-1] for j in J_after), (J_before[-1], J_after[:3])
    assert fault.count('J_hat_updates_refused') == before.count('J_hat_updates_refused')
    # latched: good data alone does not resume; arming does
    g.wait_commands(time.monotonic())
    assert ordered_zero_after_volts(g.commands(t0))
    armed = rearm(g)
    assert armed.values['fault'] == 'none'
    assert_resumed_without_fault(g, armed)


def test_stamp_far_ahead_is_rejected_and_does_not_latch(steady):
    """One imu/data stamped 1e6 s (the stream is at a few seconds): rejected as a stamp jump,
    a fault, 0 V. The stamps that follow are accepted (the rejected one is not remembered):
    re-arming succeeds and stays armed, without a new time base.
    """
    g = steady
    before = g.next_status(time.monotonic())
    t0 = time.monotonic()

    def far_ahead(m):
        m.header.stamp = time_of_ns(1_000_000 * 1_000_000_000)
    g.feeder.inject(far_ahead)
    fault = g.wait_status(lambda s: s.state == 'fault', t0, 'the fault')
    assert fault.level == ERROR
    assert re.fullmatch(r'fault: bad input on imu/data: imu/data: stamp 1000000\.000000000 s '
                        r'jumps [\d.e+]+ s ahead of the last \([\d.]+ s; at most 1 s\)',
                        fault.message), fault.message
    assert fault.count('rejected imu/data stamp_jump') == \
        before.count('rejected imu/data stamp_jump') + 1
    assert_zero_from_the_fault(g, fault, t0)
    armed = rearm(g)
    assert_resumed_without_fault(g, armed)
    last = g.last_status()
    for key in ('rejected imu/data stamp_jump', 'rejected imu/data stamp_back',
                'time_base_restarts'):
        assert last.count(key) == fault.count(key), key
    assert last.count('faults') == fault.count('faults')


def test_restarted_source_starts_a_new_time_base_while_faulted(steady):
    """The source stops (a stale-input fault) and comes back with its stamps from 0: not armed,
    that is a new time base, counted once; the inputs held before it are forgotten, so an arm
    request before both inputs arrived again is refused; with both, arming succeeds and the
    controller stays armed.
    """
    g = steady
    before = g.next_status(time.monotonic())
    t0 = time.monotonic()
    g.feeder.pause()
    fault = g.wait_status(lambda s: s.state == 'fault', t0, 'the stale-input fault')
    assert 'is stale' in fault.message, fault.message
    assert not g.arm().success                     # nothing fresh
    t_restart = time.monotonic()
    g.feeder.restart(imu=True, wheels=False)       # the restarted source: imu/data first
    restarted = g.wait_status(
        lambda s: s.count('time_base_restarts') > before.count('time_base_restarts'),
        t_restart, 'a new time base')
    assert restarted.count('time_base_restarts') == before.count('time_base_restarts') + 1
    assert restarted.count('rejected imu/data stamp_back') == \
        before.count('rejected imu/data stamp_back')          # a new base, not a rejection
    refused = g.arm()
    assert not refused.success and 'no wheels/state received yet' in refused.message, \
        refused.message
    assert ordered_zero_after_volts(g.commands(t0))
    g.feeder.wheels_on = True
    armed = rearm(g)
    assert_resumed_without_fault(g, armed)
    assert g.last_status().count('time_base_restarts') == restarted.count('time_base_restarts')


def _flood_messages(start_ns):
    """FLOOD rejected messages, four kinds, each with a stamp and values of its own (stamps
    0.4 ms apart after ``start_ns``: within the 1 s jump limit of the last accepted one).
    """
    out = []
    names = list(topics.WHEEL_NAMES)
    for i in range(FLOOD):
        stamp = time_of_ns(start_ns + (i + 1) * 400_000)
        kind = i % 4
        if kind < 2:
            m = Imu()
            m.header.stamp = stamp
            m.orientation.w = 1.0
            if kind == 0:                   # out_of_bounds
                m.header.frame_id = topics.IMU_FRAME
                m.angular_velocity.x = 25.0 + i
            else:                           # frame: a long id of its own
                m.header.frame_id = f'bogus_{i}_' + 'x' * (i % 700)
            out.append(('imu', m))
        else:
            j = JointState()
            j.header.stamp = stamp
            if kind == 2:                   # out_of_bounds
                j.name = names
                j.velocity = [2000.5 + i, 0.0, 0.0]
            else:                           # malformed: names of its own
                j.name = [f'wheel_{i}_{n}_' + 'y' * (i % 300) for n in range(3)]
                j.velocity = [0.0, 0.0, 0.0]
            j.position = [0.0] * 3
            out.append(('wheels', j))
    return out


FLOOD_KEYS = ('rejected imu/data out_of_bounds', 'rejected imu/data frame',
              'rejected wheels/state out_of_bounds', 'rejected wheels/state malformed')


def test_flood_of_rejections_keeps_diagnostics_bounded(steady):
    """2000 rejected messages, each different: the controller's status keeps its key set,
    every /diagnostics array it publishes stays under 4 kB, and it publishes at 1 Hz and on
    changes of state, not once per rejection.
    """
    g = steady
    node = g.probe.node
    imu_pub = node.create_publisher(Imu, topics.IMU_DATA, topics.SENSOR_QOS)
    wheel_pub = node.create_publisher(JointState, topics.WHEELS_STATE, topics.SENSOR_QOS)
    try:
        wait_until(lambda: imu_pub.get_subscription_count() and
                   wheel_pub.get_subscription_count(), WAIT_S, what='flood publishers matched')
        g.ready()
        before = g.next_status(time.monotonic())
        assert before.state == 'armed'
        last_ns = g.feeder.pause()          # no accepted input during the flood
        messages = _flood_messages(last_ns)
        t_start = time.monotonic()
        for i, (kind, m) in enumerate(messages):
            (imu_pub if kind == 'imu' else wheel_pub).publish(m)
            if i % 2:
                time.sleep(0.002)           # ~1 kHz: the controller's best-effort reader keeps
        t_end = time.monotonic()            # up on an idle machine (what it loses is counted)
        after = g.next_status(t_end + 1.0)
    finally:
        node.destroy_publisher(imu_pub)
        node.destroy_publisher(wheel_pub)
    g.feeder.resume()
    counted = {k: after.count(k) - before.count(k) for k in FLOOD_KEYS}
    assert 100 <= sum(counted.values()) <= FLOOD and all(counted.values()), counted
    assert after.state == 'fault' and 'bad input on' in after.message, after.message
    statuses = g.statuses(before.recv - 1e-6)
    for s in statuses:
        assert s.keys == before.keys, sorted(set(s.keys) ^ set(before.keys))
        assert len(s.values['fault']) <= 240 and len(s.values['last_rejection']) <= 240
    arrays = g.diagnostics()
    sizes = [len(serialize_message(m)) for _, m in arrays]
    assert max(sizes) <= DIAG_MAX_BYTES, max(sizes)
    during = [s for s in statuses if t_start <= s.recv <= t_end]
    states = [s.state for s in statuses if s.recv <= t_end]
    changes = sum(a != b for a, b in zip(states, states[1:]))
    assert len(during) <= (t_end - t_start) + 5 + changes, (len(during), t_end - t_start, changes)
    g.rearm_and_resume()


def test_second_command_publisher_faults_and_refuses_arming(steady):
    """Another writer on wheels/voltage_cmd (a second controller, a tool): the armed
    controller faults naming the two publishers, 0 V; arming is refused while it exists and
    succeeds once it is gone.
    """
    g = steady
    node = g.probe.node
    t0 = time.monotonic()
    other = node.create_publisher(Float64MultiArray, topics.VOLTAGE_CMD, topics.COMMAND_QOS)
    try:
        fault = g.wait_status(lambda s: s.state == 'fault', t0, 'the fault')
        assert fault.level == ERROR
        assert re.fullmatch(r'fault: 2 publishers on /wheels/voltage_cmd: another controller '
                            r'or tool is commanding the wheels', fault.message), fault.message
        assert fault.values['command_publishers'] == '2'
        assert_zero_from_the_fault(g, fault, t0)
        refused = g.arm()
        assert not refused.success
        assert refused.message.startswith('cannot arm: 2 publishers on /wheels/voltage_cmd'), \
            refused.message
        assert ordered_zero_after_volts(g.commands(t0))
    finally:
        node.destroy_publisher(other)
    armed = rearm(g)                          # refused until the graph shows one publisher
    assert armed.values['command_publishers'] == '1'
    assert_resumed_without_fault(g, armed)


def test_estop_from_a_default_qos_publisher(steady):
    """A reliable volatile publisher (what ``ros2 topic pub`` uses) reaches the controller:
    true latches 0 V; false does not clear it; the reset is refused while true keeps
    arriving (within 1 s of one) and succeeds after; then 0 V until armed.
    """
    g = steady
    node = g.probe.node
    qos = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    pub = node.create_publisher(Bool, topics.ESTOP, qos)
    held = None
    try:
        wait_until(lambda: pub.get_subscription_count() >= 1, WAIT_S, what='e-stop matched')
        g.ready()
        before = g.next_status(time.monotonic())
        t0 = time.monotonic()
        pub.publish(Bool(data=True))
        latched = g.wait_status(lambda s: s.values['estop'] == 'latched', t0, 'e-stop latched')
        assert latched.state == 'estop' and latched.level == ERROR, latched
        assert latched.count('estop_true_received') == before.count('estop_true_received') + 1
        assert_zero_from_the_fault(g, latched, t0)
        t_false = time.monotonic()
        pub.publish(Bool(data=False))
        ignored = g.wait_status(lambda s: s.count('estop_false_ignored') >
                                before.count('estop_false_ignored'), t_false, 'false counted')
        assert ignored.values['estop'] == 'latched' and ignored.state == 'estop'
        refused = g.arm()
        assert not refused.success and 'e-stop is active' in refused.message, refused.message
        # the button held: true at 20 Hz; the reset is refused while it is
        held = node.create_timer(0.05, lambda: pub.publish(Bool(data=True)))
        t_held = time.monotonic()
        g.wait_status(lambda s: s.count('estop_true_received') >=
                      latched.count('estop_true_received') + 3, t_held, 'trues received')
        refused = g.reset_estop()
        assert not refused.success and 'release' in refused.message, refused.message
        node.destroy_timer(held)
        held = None
        reset = wait_until(lambda: (r := g.reset_estop()).success and r, WAIT_S, period=0.3,
                           what='reset_estop accepted')
        assert 'cleared' in reset.message, reset.message
        t_reset = time.monotonic()
        cleared = g.wait_status(lambda s: s.values['estop'] == 'clear', t_held, 'e-stop clear')
        assert cleared.state in ('disarmed', 'fault') and cleared.values['armed'] == 'false'
        g.wait_periods(cleared.stamp_ns)
        g.wait_commands(t_reset)
        assert ordered_zero_after_volts(g.commands(t0))      # cleared, still disarmed: 0 V
    finally:
        if held is not None:
            node.destroy_timer(held)
        node.destroy_publisher(pub)
    armed = rearm(g)
    assert_resumed_without_fault(g, armed)


def _absurd(m):
    m.angular_velocity.x = 1e9


@pytest.mark.parametrize('fault_kind', ['absurd_imu', 'estop'])
def test_zero_is_sent_when_the_fault_is_taken_not_at_the_next_period(slow, fault_kind):
    """Control at 1 Hz: right after a period with volts, an absurd imu/data or an e-stop.
    The next period the controller stamps is 0 V and comes well within a period of the last
    one (an extra command when it took the fault, before the status saying so), not a whole
    period later at the next regular one.
    """
    g = slow
    node = g.probe.node
    pub = node.create_publisher(Bool, topics.ESTOP, topics.ESTOP_QOS)
    try:
        wait_until(lambda: pub.get_subscription_count() >= 1, WAIT_S, what='e-stop matched')
        t = time.monotonic()
        p0 = wait_until(lambda: [st for st, nz in g.periods(since=t) if nz], WAIT_S,
                        period=0.005, what='a period with volts')[0]
        t0 = time.monotonic()
        if fault_kind == 'estop':
            pub.publish(Bool(data=True))
        else:
            g.feeder.inject(_absurd)
        fault = g.wait_status(lambda s: s.state in ('fault', 'estop'), t0, 'the fault')
        assert (fault.state == 'estop') == (fault_kind == 'estop'), fault
        nxt = g.wait_periods(p0, n=1, since=t)[0]
        assert not nxt[1], (p0, nxt)
        assert nxt[0] - p0 < SLOW_PERIOD_NS // 2, (p0, nxt)
        assert nxt[0] <= fault.stamp_ns, (nxt, fault)
        if fault_kind == 'estop':
            node.destroy_publisher(pub)
            pub = None
            reset = wait_until(lambda: (r := g.reset_estop()).success and r, WAIT_S,
                               period=0.3, what='reset_estop accepted')
            assert 'cleared' in reset.message
    finally:
        if pub is not None:
            node.destroy_publisher(pub)
    g.rearm_and_resume()


# --- the simulated-time graph ----------------------------------------------------------------
def test_reference_time_from_start_is_the_trajectory_time(sim):
    """The probe's clock starts at 0 and the controller's first step is at 0 (the probe holds
    its first instant until a command answers it): the reference of the step at t = k * 10 ms
    has time_from_start = k * 10 ms.
    """
    g = sim
    refs = wait_until(lambda: len(r := g.probe.messages(topics.REFERENCE)) >= 200 and r,
                      WAIT_S, period=POLL_S, what='references')
    pairs = [(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec,
              m.points[0].time_from_start.sec * 1_000_000_000
              + m.points[0].time_from_start.nanosec) for _, m in refs]
    assert all(stamp % PERIOD_NS == 0 for stamp, _ in pairs), pairs[:5]
    wrong = [(stamp, tfs) for stamp, tfs in pairs if tfs != stamp]
    assert not wrong, wrong[:5]
    assert len({tfs for _, tfs in pairs}) >= 100            # not all 0


def test_dead_plant_gives_zero_and_the_watchdog_fault(sim):
    """The plant dies (/clock, imu/data and wheels/state stop at once): the simulated clock
    stops with it, so the steady-clock watchdog faults: the first command after the last
    input's period is 0 V, sent at the frozen time, and the first status that is not 'armed'
    is the watchdog's fault.
    """
    g = sim
    t_ready = time.monotonic()
    last_ns = g.feeder.pause()
    t_stop = time.monotonic()
    fault = g.wait_status(lambda s: s.state != 'armed', t_stop, 'the watchdog fault')
    assert fault.state == 'fault' and fault.level == ERROR, fault
    m = WATCHDOG_TEXT.search(fault.message)
    assert m, fault.message
    age = float(m.group(1) or m.group(2))
    # the controller's own measure: never before the limit (gross delays only above it); the
    # text rounds the age to 0.01 s, so an age just over the limit reads as the limit itself
    assert STEADY_TIMEOUT_S <= age <= 10 * (STEADY_TIMEOUT_S + WATCH_PERIOD_S), age
    # order: volts up to the last input's period, then only 0 V, at the frozen time
    g.wait_commands(t_stop, n=1)
    seq = g.periods(after_ns=last_ns - SETTLE * PERIOD_NS, since=t_ready - 30.0)
    flags = [nz for _, nz in seq]
    assert ordered_zero_after_volts(flags), seq[-5:]
    first_zero = flags.index(False)
    assert first_zero > 0 and seq[first_zero - 1][0] <= last_ns, (seq[-5:], last_ns)
    assert seq[first_zero][0] <= last_ns, (seq[-5:], last_ns)     # no new period: the watchdog
    assert ordered_zero_after_volts(g.commands(t_ready))
    statuses = g.statuses(t_stop)
    states = [s.state for s in statuses if s.recv <= fault.recv]
    assert states[-1] == 'fault' and all(s == 'armed' for s in states[:-1]), states
    # nothing arrives: still faulted, and arming is refused (it would fault again at once)
    t_arm = time.monotonic()
    refused = g.arm()
    assert not refused.success and refused.message.startswith('cannot arm: ') and \
        WATCHDOG_TEXT.search(refused.message), refused.message
    g.next_status(t_arm)
    assert all(s.state == 'fault' for s in g.statuses(fault.recv)), g.statuses(fault.recv)


def test_restarted_plant_is_accepted_after_rearm(sim_as_left):
    """The dead plant comes back with its clock from 0: a new time base (the controller is
    faulted), counted once; arming is refused until both inputs arrived on it, then succeeds
    and the controller stays armed.
    """
    g = sim_as_left
    if g.last_status().state == 'armed':            # (run alone: kill the plant first)
        g.feeder.pause()
        g.wait_status(lambda s: s.state == 'fault', time.monotonic(), 'the watchdog fault')
    before = g.next_status(time.monotonic())
    t_restart = time.monotonic()
    g.feeder.restart(imu=True, wheels=False)        # /clock and imu/data at t = 0, held
    restarted = g.wait_status(
        lambda s: s.count('time_base_restarts') > before.count('time_base_restarts'),
        t_restart, 'a new time base')
    assert restarted.count('time_base_restarts') == before.count('time_base_restarts') + 1
    refused = g.arm()
    assert not refused.success and 'no wheels/state received yet' in refused.message, \
        refused.message
    g.feeder.wheels_on = True                       # the first step (0 V), then the clock runs
    wait_until(lambda: not g.feeder.hold, WAIT_S, period=POLL_S, what='the plant answered')
    armed = rearm(g)
    assert_resumed_without_fault(g, armed)
    new = g.periods(since=t_restart)
    assert new[0] == (0, False), new[:3]        # the first step on the new base: t = 0, 0 V
    last = g.last_status()
    assert last.count('time_base_restarts') == restarted.count('time_base_restarts')
    assert last.count('faults') == before.count('faults'), armed
