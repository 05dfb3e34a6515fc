"""The Sabertooth driver's safety contract: e-stop latch and reset, one writer, bounded
diagnostics.

Pure (the core, an injected clock, the emulator core in memory): the latch logic with its
1.0 s hold, the one-writer gate, the fixed status keys and the size of a status message.

Real node (``python -m testbed_drivers.nodes.sabertooth_driver`` in a namespace of its own,
the virtual Sabertooth on a pty in a thread here, a peer node here): an e-stop ``true`` from a
volatile publisher (``ros2 topic pub``'s QoS) puts 0 V on the wire and it stays after a
``false``; ``~/reset_estop`` is refused while ``true`` keeps arriving and accepted once it has
stopped; a second publisher on ``wheels/voltage_cmd`` gives 0 V and ERROR diagnostics, and the
commands apply again once it is gone. What the tests assert is the emulator's record of the
packets on the wire and the messages the node published; the waits are for events, with
generous deadlines.
"""
import math
import os
import pathlib
import threading
import time

import pytest

from testbed_common.testing.ros_helpers import OutputNode, wait_for
from testbed_drivers.emulators.virtual_sabertooth import VirtualSabertooth, VirtualSabertoothPty
from testbed_drivers.sabertooth.bus import (ESTOP_HOLD_S, EstopLatch, MULTIPLE_WRITERS,
                                            SabertoothDriverCore)
from testbed_drivers.sabertooth.config import SabertoothConfig

REPO = pathlib.Path(__file__).resolve().parents[2]
PARAMS = REPO / 'config' / 'sabertooth.yaml'
STARTUP_S = 30.0
NS = f'/sabertooth_safety_{os.getpid()}'
EXPECTED = {(128, 1): 3.0, (128, 2): -4.0, (129, 1): 5.0}
COMMAND = [3.0, -4.0, 5.0]
STATUS_LIMIT_BYTES = 4096


# ------------------------------------------------------------------ pure: the latch
def test_estop_true_latches_false_is_only_counted():
    latch = EstopLatch()
    assert latch.reset(0.0) == (True, 'e-stop was not active')
    assert latch.message(False, 0.0) == 'false' and not latch.latched
    assert latch.message(True, 1.0) == 'latched' and latch.latched
    assert latch.message(True, 1.2) == 'true'
    for t in (1.3, 5.0, 100.0):
        assert latch.message(False, t) == 'false' and latch.latched
    assert (latch.true_received, latch.false_ignored) == (2, 4)


def test_estop_reset_refused_within_the_hold_after_a_true():
    latch = EstopLatch()
    latch.message(True, 10.0)
    ok, why = latch.reset(10.0 + ESTOP_HOLD_S - 1e-3)
    assert not ok and 'refused' in why and 'less than 1 s' in why, why
    latch.message(True, 10.5)                       # the source repeats true: hold restarts
    assert not latch.reset(11.4)[0]
    ok, text = latch.reset(10.5 + ESTOP_HOLD_S)
    assert ok and text.startswith('e-stop cleared') and not latch.latched
    assert latch.reset(12.0) == (True, 'e-stop was not active')
    assert (latch.resets, latch.resets_refused) == (1, 2)


def test_estop_message_seen_on_both_subscriptions_counts_once():
    latch = EstopLatch()
    assert latch.message(True, 0.0, key=(123, 1)) == 'latched'
    assert latch.message(True, 0.0, key=(123, 1)) == 'duplicate'
    assert latch.message(True, 0.1, key=(124, 2)) == 'true'
    assert latch.true_received == 2


# ------------------------------------------------------------------ pure: the core
class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class WirePort:
    """A SerialPort look-alike feeding the in-memory emulator (always connected)."""

    def __init__(self, emu, clock):
        self.emu, self.clock, self._rx = emu, clock, b''
        self.is_open = False
        self.open_count = self.io_errors = self.open_failures = 0
        self.last_error = ''

    def ensure_open(self, now=None):
        if not self.is_open:
            self.is_open, self.open_count = True, self.open_count + 1
        return True

    def write(self, data):
        self._rx += self.emu.feed(data, self.clock())
        return True

    def read(self, max_bytes=4096):
        data, self._rx = self._rx, b''
        return data

    def flush(self):
        return True

    def close(self):
        self.is_open = False


def make_core(**cfg):
    clock = Clock()
    emu = VirtualSabertooth(battery_v=24.0)
    core = SabertoothDriverCore(SabertoothConfig(**cfg), port=WirePort(emu, clock), clock=clock)
    return core, emu, clock


def run(core, clock, periods):
    for _ in range(periods):
        clock.t += 0.01
        core.step()


def streaming(core, emu, clock):
    run(core, clock, 200)               # battery read back, first command fresh
    core.set_command(COMMAND)
    run(core, clock, 2)
    assert emu.output_value(128, 1) != 0


def test_estop_zero_at_once_and_until_reset_then_a_fresh_command():
    core, emu, clock = make_core(command_timeout_s=5.0)
    streaming(core, emu, clock)
    n = len(emu.events)
    assert core.on_estop(True) == 'latched'
    assert len(emu.events) > n and all(v == 0 for v in emu.values.values())   # no step yet
    core.on_estop(False)
    core.set_command(COMMAND)
    run(core, clock, 50)
    assert all(v == 0 for v in emu.values.values())
    level, message, values = core.status()
    assert (level, values['estop'], values['estop_false_ignored']) == (1, 'latched', 1)
    assert not core.reset_estop()[0]                   # 0.5 s after the true
    clock.t += ESTOP_HOLD_S
    assert core.reset_estop()[0]
    run(core, clock, 5)
    assert all(v == 0 for v in emu.values.values())    # nothing resumed after the reset
    core.set_command(COMMAND)
    run(core, clock, 2)
    assert emu.output_value(128, 1) != 0 and core.status()[2]['estop'] == 'clear'


def test_second_writer_zero_and_error_until_one_is_left():
    core, emu, clock = make_core(command_timeout_s=5.0)
    streaming(core, emu, clock)
    assert core.set_command_publishers(1) is None
    assert core.set_command_publishers(2) == 'conflict'
    assert all(v == 0 for v in emu.values.values())    # at once
    for _ in range(20):
        core.set_command(COMMAND)                       # commands keep arriving: not applied
        run(core, clock, 1)
        assert all(v == 0 for v in emu.values.values())
    level, message, values = core.status()
    assert level == 2 and MULTIPLE_WRITERS in message
    assert (values['command_publishers'], values['writer_conflicts']) == (2, 1)
    assert core.set_command_publishers(3) is None
    assert core.set_command_publishers(1) == 'resolved'
    run(core, clock, 5)
    assert all(v == 0 for v in emu.values.values())    # the last command may be the other's
    core.set_command(COMMAND)
    run(core, clock, 2)
    assert emu.output_value(128, 1) != 0 and core.status()[0] == 0


def test_status_keys_fixed_and_message_small():
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import serialize_message
    from testbed_common.nodes import diagnostics as diag
    core, emu, clock = make_core()
    keys = core.status_keys()
    seen = []

    def snap():
        level, message, values = core.status()
        assert list(values) == keys, set(values) ^ set(keys)
        st = diag.status('sabertooth_driver: Sabertooth 2x32 bus', level, message,
                         'sabertooth2x32@' + 'p' * 100, values)
        size = len(serialize_message(DiagnosticArray(status=[st])))
        assert size <= STATUS_LIMIT_BYTES, size
        seen.append(level)
    snap()                                          # never started
    streaming(core, emu, clock)
    snap()
    for bad in ([1.0], [math.nan, 0.0, 0.0], 'x' * 10000, [1.0] * 5000):
        core.set_command(bad)
        snap()
    core.on_estop(True)
    snap()
    core.set_command_publishers(7)
    snap()
    core.port.last_error = 'e' * 100000             # an exception text of any length
    core.port.is_open = False
    snap()
    assert {0, 1, 2} <= set(seen)
    values = core.status()[2]
    assert values['rejected_commands'] == 4
    assert (values['rejected_wrong_length'], values['rejected_non_finite'],
            values['rejected_not_numbers']) == (2, 1, 1)


# ------------------------------------------------------------------ the real node
class Peer:
    """In-process node: streams commands, publishes e-stops with ``ros2 topic pub``'s QoS,
    makes a second command publisher on demand, records /diagnostics, calls the reset.
    """

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from std_msgs.msg import Bool, Float64MultiArray
        from std_srvs.srv import Trigger
        self.rclpy, self.Bool, self.Float64MultiArray, self.Trigger = (
            rclpy, Bool, Float64MultiArray, Trigger)
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node('sabertooth_safety_peer', namespace=NS, context=self.ctx)
        self.cmd_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.cmd_pub = self.node.create_publisher(Float64MultiArray, 'wheels/voltage_cmd',
                                                  self.cmd_qos)
        # ros2 topic pub's default: reliable, volatile, keep last
        self.estop_pub = self.node.create_publisher(Bool, 'estop', 10)
        self.reset_client = self.node.create_client(Trigger,
                                                    f'{NS}/sabertooth_driver/reset_estop')
        self.diag = []
        self.lock = threading.Lock()
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.rogue = None
        self.rogue_sent = 0
        self.command = COMMAND
        self.estop_repeat = False
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._spin, daemon=True),
                         threading.Thread(target=self._stream, daemon=True)]
        for t in self._threads:
            t.start()

    def _on_diag(self, msg):
        for st in msg.status:
            if st.name.startswith('sabertooth_driver'):
                with self.lock:
                    self.diag.append((time.monotonic(), st.level[0], st.message,
                                      {kv.key: kv.value for kv in st.values}))

    def _spin(self):
        while not self._stop.is_set() and self.ctx.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def _stream(self):
        i = 0
        while not self._stop.wait(0.02):        # commands at 50 Hz; e-stops at 10 Hz
            with self.lock:
                command, rogue, repeat = self.command, self.rogue, self.estop_repeat
            if command is not None:
                self.cmd_pub.publish(self.Float64MultiArray(data=command))
            if rogue is not None:
                rogue[1].publish(self.Float64MultiArray(data=[9.0, 9.0, 9.0]))
                self.rogue_sent += 1
            if repeat and i % 5 == 0:
                self.estop(True)
            i += 1

    def estop(self, active):
        self.estop_pub.publish(self.Bool(data=active))

    def repeat_estop(self, on):
        with self.lock:
            self.estop_repeat = on

    def add_rogue(self):
        """A second node publishing (other) commands on the same topic."""
        node = self.rclpy.create_node('rogue_commander', namespace=NS, context=self.ctx)
        pub = node.create_publisher(self.Float64MultiArray, 'wheels/voltage_cmd', self.cmd_qos)
        with self.lock:
            self.rogue = (node, pub)

    def remove_rogue(self):
        with self.lock:
            node, self.rogue = self.rogue[0], None
        node.destroy_node()

    def reset(self, timeout_s=10.0):
        assert self.reset_client.wait_for_service(timeout_s)
        fut = self.reset_client.call_async(self.Trigger.Request())
        assert wait_for(fut.done, timeout_s), 'no response from ~/reset_estop'
        return fut.result()

    def diag_since(self, t0):
        with self.lock:
            return [d for d in self.diag if d[0] >= t0]

    def first_diag(self, t0, predicate):
        return next((d for d in self.diag_since(t0) if predicate(d)), None)

    def close(self):
        self._stop.set()
        for t in self._threads:
            t.join(2.0)
        if self.rogue is not None:
            self.remove_rogue()
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def rig(tmp_path):
    link = str(tmp_path / 'testbed_sabertooth')
    emu = VirtualSabertoothPty(VirtualSabertooth(battery_v=24.0), link_path=link).start()
    peer = Peer()
    drv = OutputNode('testbed_drivers.nodes.sabertooth_driver', f'port:={link}',
                     'command_timeout_s:=5.0', 'diagnostics_period_s:=0.2',
                     params_file=PARAMS, ros_args=('-r', f'__ns:={NS}'))
    try:
        assert wait_for(lambda: near(emu), STARTUP_S), drv.output
        yield emu, peer, drv
        assert drv.proc.poll() is None, drv.output
    finally:
        code = drv.stop()
        peer.close()
        emu.stop()
    assert code == 0, drv.output


def zeros(emu):
    return all(v == 0 for v in emu.values().values())


def near(emu, tol=0.05):
    v = emu.voltages()
    return all(abs(v[k] - x) <= tol for k, x in EXPECTED.items())


def motor_values_since(emu, t0):
    """Duty values of the motor packets the emulator acted on at or after ``t0`` (its clock)."""
    return [value for t, _a, _c, value, source in emu.events()
            if t >= t0 and source == 'command']


def counter(d, key):
    return int(d[3][key])


@pytest.mark.ros
def test_estop_from_volatile_publisher_latches_and_reset_needs_a_quiet_second(rig):
    emu, peer, drv = rig
    t0 = time.monotonic()
    peer.estop(True)                                    # once, volatile (ros2 topic pub)
    assert wait_for(lambda: zeros(emu), 10.0), emu.values()
    assert wait_for(lambda: peer.first_diag(t0, lambda d: d[3]['estop'] == 'latched'), 10.0), \
        peer.diag_since(t0)[-1:]
    latched = peer.first_diag(t0, lambda d: d[3]['estop'] == 'latched')
    assert counter(latched, 'estop_true_received') == 1 and latched[1] == 1
    # false does not clear it: counted, and the wire stays at 0 V while commands stream in
    t_wire = emu.clock()
    t1 = time.monotonic()
    peer.estop(False)
    assert wait_for(lambda: peer.first_diag(t1, lambda d: counter(d, 'estop_false_ignored')
                                            == 1), 10.0)
    t2 = time.monotonic()
    assert wait_for(lambda: peer.first_diag(
        t2, lambda d: counter(d, 'accepted_commands') > counter(latched, 'accepted_commands')
        + 20), 10.0)
    after = motor_values_since(emu, t_wire)
    assert len(after) > 30 and set(after) == {0}, sorted(set(after))
    assert zeros(emu) and peer.diag_since(t2)[-1][3]['estop'] == 'latched'
    # reset refused while true keeps arriving (10 Hz)
    peer.repeat_estop(True)
    t4 = time.monotonic()
    assert wait_for(lambda: peer.first_diag(t4, lambda d: counter(d, 'estop_true_received')
                                            >= 4), 10.0)
    refused = []
    assert wait_for(lambda: refused.append(peer.reset()) or not refused[-1].success, 20.0,
                    period_s=0.1)
    assert 'refused' in refused[-1].message and 'less than 1 s' in refused[-1].message
    assert zeros(emu)
    # the source stops: the reset is accepted (once a second has passed: the node's clock)
    peer.repeat_estop(False)
    answers = []
    assert wait_for(lambda: answers.append(peer.reset()) or answers[-1].success, 20.0,
                    period_s=0.2)
    assert answers[-1].message.startswith('e-stop cleared'), answers[-1].message
    assert all('refused' in a.message for a in answers[:-1])
    assert wait_for(lambda: near(emu), 10.0), emu.voltages()     # fresh commands apply
    again = peer.reset()
    assert again.success and again.message == 'e-stop was not active'
    t3 = time.monotonic()
    assert wait_for(lambda: peer.first_diag(t3, lambda d: d[3]['estop'] == 'clear' and
                                            counter(d, 'estop_resets') == 1), 10.0)


@pytest.mark.ros
def test_second_publisher_gives_zero_and_error_until_it_is_gone(rig):
    emu, peer, drv = rig
    t0 = time.monotonic()
    peer.add_rogue()

    def conflict(d):
        return d[1] == 2 and MULTIPLE_WRITERS in d[2] and d[3]['command_publishers'] == '2'
    assert wait_for(lambda: peer.first_diag(t0, conflict), 20.0), peer.diag_since(t0)[-1:]
    assert wait_for(lambda: zeros(emu), 10.0), emu.values()
    t_wire, sent = emu.clock(), peer.rogue_sent
    assert wait_for(lambda: peer.rogue_sent > sent + 20, 10.0)      # both keep publishing
    after = motor_values_since(emu, t_wire)
    assert len(after) > 30 and set(after) == {0}, sorted(set(after))
    assert 'more than one publisher on wheels/voltage_cmd' in drv.output
    peer.remove_rogue()
    assert wait_for(lambda: near(emu), 20.0), emu.voltages()
    t1 = time.monotonic()
    assert wait_for(lambda: peer.first_diag(
        t1, lambda d: d[1] == 0 and d[3]['command_publishers'] == '1'
        and counter(d, 'writer_conflicts') == 1), 10.0)
