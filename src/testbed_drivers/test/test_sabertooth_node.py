"""The real sabertooth_driver node (separate process) over a pty against the virtual Sabertooth.

The driver runs as ``python -m testbed_drivers.nodes.sabertooth_driver`` in a child process
(inheriting the isolated ROS domain from conftest.py); the virtual Sabertooth runs in a
thread of this process; a peer node here publishes commands and reads /diagnostics.
Every wait polls with a generous deadline for something to happen; the timing checks read the
emulator's own records (the packets it acted on and its output events, stamped on its clock) and
count the driver's packets, never the test's wall clock, so a slow machine cannot fail them.
"""
import signal
import threading
import time

import pytest

from testbed_common.testing.ros_helpers import OutputNode, PeerNode, wait_for
from testbed_drivers.emulators.virtual_sabertooth import VirtualSabertooth, VirtualSabertoothPty
from testbed_common.testing.paths import CONFIG  # noqa: I100

pytestmark = pytest.mark.ros

PARAMS = CONFIG / 'sabertooth.yaml'
STARTUP_S = 30.0   # rclpy import + bootstrap re-exec on a loaded machine


class Driver(OutputNode):
    """The driver node in a child process; output collected by a thread."""

    def __init__(self, *params, params_file=True):
        super().__init__('testbed_drivers.nodes.sabertooth_driver', *params,
                         params_file=PARAMS if params_file else None)


class Peer(PeerNode):
    """In-process rclpy node: publishes wheel voltages / e-stop, records /diagnostics."""

    def __init__(self):
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Bool, Float64MultiArray
        super().__init__('sabertooth_test_peer')
        self.Float64MultiArray, self.Bool = Float64MultiArray, Bool
        self.cmd_pub = self.node.create_publisher(
            Float64MultiArray, 'wheels/voltage_cmd',
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.estop_pub = self.node.create_publisher(
            Bool, 'estop', QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                      durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.diag = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)
        self._cmd_lock = threading.Lock()
        self._command = None
        self._reset = None
        self.start()
        self._pubt = threading.Thread(target=self._pub_loop, daemon=True)
        self._pubt.start()

    def _on_diag(self, msg):
        for st in msg.status:
            if 'sabertooth_driver' in st.name:
                self.diag.append((time.monotonic(), st.level[0], st.message,
                                  {kv.key: kv.value for kv in st.values}))

    @property
    def command(self):
        return self._command

    @command.setter
    def command(self, cmd):
        # Under the publishing lock: once this returns, the old command is never published
        # again (however late the publisher thread is scheduled), so the order of commands the
        # driver receives is the order the test set them in.
        with self._cmd_lock:
            self._command = cmd

    def _pub_loop(self):
        while not self.stop_event.wait(0.02):       # 50 Hz stream while self.command is set
            with self._cmd_lock:
                if self._command is not None:
                    self.publish(self._command)

    def publish(self, data):
        self.cmd_pub.publish(self.Float64MultiArray(data=[float(x) for x in data]))

    def estop(self, active):
        self.estop_pub.publish(self.Bool(data=active))

    def reset_estop(self, name='/sabertooth_driver/reset_estop', timeout_s=10.0):
        """Call the driver's ~/reset_estop; the Trigger response."""
        from std_srvs.srv import Trigger
        if self._reset is None:
            self._reset = self.node.create_client(Trigger, name)
        assert self._reset.wait_for_service(timeout_s), name
        fut = self._reset.call_async(Trigger.Request())
        assert wait_for(fut.done, timeout_s), f'no response from {name}'
        return fut.result()

    def last_diag(self):
        return self.diag[-1] if self.diag else None

    def diag_since(self, t0):
        return [d for d in self.diag if d[0] >= t0]

    def close(self):
        self.stop_event.set()
        self._pubt.join(2.0)
        super().close()


@pytest.fixture(scope='module')
def peer():
    pr = Peer()
    yield pr
    pr.close()


@pytest.fixture
def link(tmp_path):
    return str(tmp_path / 'testbed_sabertooth')


def start_emulator(link, **kw):
    return VirtualSabertoothPty(VirtualSabertooth(battery_v=24.0, **kw), link_path=link).start()


def zeros(emu):
    return all(v == 0 for v in emu.values().values())


def near(emu, expected, tol=0.05):
    v = emu.voltages()
    return all(abs(v[k] - x) <= tol for k, x in expected.items())


EXPECTED = {(128, 1): 3.0, (128, 2): -4.0, (129, 1): 5.0}
ADDRESSES = (128, 129)
DRIVER_RATE_HZ = 100.0   # config/sabertooth.yaml rate_hz: 3 motor packets per period


def packets_since(emu, t0):
    """Packets the emulator acted on at or after ``t0`` (its clock)."""
    return [pk for t, pk in emu.packets() if t >= t0]


def diag_where(peer, t0, predicate):
    """The first /diagnostics values received at or after ``t0`` satisfying ``predicate``."""
    for d in peer.diag_since(t0):
        if predicate(d):
            return d
    return None


def test_missing_device_stream_diagnostics_pull_cable_and_reconnect(peer, link):
    peer.command = None
    drv = Driver(f'port:={link}', 'command_timeout_s:=5.0', 'diagnostics_period_s:=0.2',
                 'reconnect_max_s:=0.4')
    emu = None
    try:
        # 1. Device missing at start: the node keeps running and reports an ERROR.
        assert wait_for(lambda: peer.last_diag() is not None and peer.last_diag()[1] == 2,
                        STARTUP_S), drv.output
        assert 'not found' in peer.last_diag()[2] and drv.proc.poll() is None
        # 2. Device appears: connect, set serial timeout, zero; stream fresh commands.
        emu = start_emulator(link)
        assert wait_for(lambda: emu.core.timeout_s[128] == pytest.approx(0.1), 10.0)
        assert zeros(emu)
        peer.command = [3.0, -4.0, 5.0]
        assert wait_for(lambda: near(emu, EXPECTED), 10.0), emu.voltages()
        t0 = time.monotonic()

        def streaming_ok(d):
            return d[1] == 0 and d[3].get('battery_v_128') == '24.0'
        assert wait_for(lambda: diag_where(peer, t0, streaming_ok), 10.0), peer.last_diag()
        d = diag_where(peer, t0, streaming_ok)[3]
        assert d['link'] == 'up' and int(d['packets_sent']) > 0
        # fresh: younger than the driver's command_timeout_s (5 s here), i.e. being applied
        assert float(d['last_command_age_s']) < 5.0
        for key in ('battery_v_129', 'current_a_128_m1', 'temperature_c_129_m1', 'serial_errors'):
            assert key in d
        # 3. A bad message (wrong length) -> 0 V and counted. The stream is stopped first (the
        # setter waits for an in-flight publish), so the bad message is the driver's last one.
        peer.command = None
        peer.publish([1.0, 2.0])
        assert wait_for(lambda: zeros(emu), 5.0)
        t0 = time.monotonic()
        assert wait_for(lambda: any(int(x[3].get('rejected_commands', 0)) >= 1
                                    for x in peer.diag_since(t0)), 5.0)
        # 4. Pull the cable: the emulator's own timeout stops the wheels, ERROR on diagnostics.
        peer.command = [3.0, -4.0, 5.0]
        assert wait_for(lambda: near(emu, EXPECTED), 10.0)
        emu.pull_cable()
        peer.command = None         # no fresh commands during / after the outage
        assert zeros(emu)
        assert [e[4] for e in emu.events()[-4:]] == ['timeout'] * 4
        t0 = time.monotonic()
        assert wait_for(lambda: any(x[1] == 2 and x[3]['link'] == 'down'
                                    for x in peer.diag_since(t0)), 10.0)
        # 5. Port returns: reconnect, re-arm the timeout, stream ZERO (no stale resume: the
        # last command before the pull is younger than command_timeout_s). Counted in the
        # driver's own periods: 3 motor packets each; 70 periods = 0.7 s of its stream.
        t_restore = emu.clock()
        emu.restore_cable()
        assert wait_for(lambda: len(packets_since(emu, t_restore)) > 3 * 70, 20.0)
        assert zeros(emu)
        sets = [pk for pk in packets_since(emu, t_restore) if pk.kind == 'set']
        assert sets and sets[0].subtype == 0x40                     # timeout first
        assert all(pk.value == 0 for pk in sets if pk.subtype == 0)  # only zeros since
        t0 = time.monotonic()
        assert wait_for(lambda: any(x[3]['link'] == 'up' and int(x[3]['reconnects']) >= 1
                                    for x in peer.diag_since(t0)), 10.0)
        # 6. A fresh command resumes.
        peer.command = [3.0, -4.0, 5.0]
        assert wait_for(lambda: near(emu, EXPECTED), 10.0)
        # 7. E-stop (transient local) latches the wheels at 0 V; false does not clear it,
        # ~/reset_estop does (once no true arrived for 1 s), then commands apply again.
        peer.estop(True)
        assert wait_for(lambda: zeros(emu), 5.0)
        t0 = time.monotonic()
        assert wait_for(lambda: any(x[3]['estop'] == 'latched' for x in peer.diag_since(t0)),
                        5.0)
        # a transient-local message reaches both e-stop subscriptions: counted once
        assert [x[3]['estop_true_received'] for x in peer.diag_since(t0)
                if x[3]['estop'] == 'latched'][0] == '1'
        peer.estop(False)
        t0 = time.monotonic()
        assert wait_for(lambda: any(int(x[3]['estop_false_ignored']) >= 1
                                    for x in peer.diag_since(t0)), 5.0)
        assert zeros(emu) and peer.last_diag()[3]['estop'] == 'latched'
        assert wait_for(lambda: peer.reset_estop().success, 20.0, period_s=0.2)
        assert wait_for(lambda: near(emu, EXPECTED), 5.0)
        assert drv.proc.poll() is None
    finally:
        peer.command = None
        drv.proc.send_signal(signal.SIGINT)
        try:
            drv.wait(20)
        finally:
            drv.kill()
            if emu is not None:
                emu.stop()


def test_sigkill_stops_wheels_within_emulated_timeout(peer, link):
    emu = start_emulator(link)
    drv = Driver(f'port:={link}', 'serial_timeout_s:=0.2')
    try:
        peer.command = [3.0, -4.0, 5.0]
        assert wait_for(lambda: near(emu, EXPECTED), STARTUP_S), drv.output
        # the driver armed the Sabertooth's own serial timeout (Set TIMEOUT 200 ms)
        assert all(emu.core.timeout_s[a] == pytest.approx(0.2) for a in ADDRESSES)
        drv.proc.kill()                                    # SIGKILL: no chance to send zero
        drv.wait(10)
        assert wait_for(lambda: zeros(emu), 10.0)
        # The emulator's record, on its clock: after the last packet to an address, each of
        # its channels stopped once, by the timeout, exactly serial_timeout_s later. (A stall
        # of the driver before the kill may have timed out and restarted a channel earlier:
        # only the stops after the last packet count.)
        for addr in ADDRESSES:
            last_rx = max(t for t, pk in emu.packets()
                          if pk.address == addr and pk.kind in ('set', 'legacy'))
            stops = [e for e in emu.events() if e[1] == addr and e[0] > last_rx]
            assert sorted((c, v, src) for _t, _a, c, v, src in stops) == [
                (1, 0, 'timeout'), (2, 0, 'timeout')], stops
            for t, *_rest in stops:
                assert t - last_rx == pytest.approx(0.2, abs=1e-6)   # float sum of the clock
    finally:
        peer.command = None
        drv.kill()
        emu.stop()


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signal_sends_zero_before_exit(peer, link, sig):
    emu = start_emulator(link)
    # Long Sabertooth timeout: any zero seen below must be the driver's own explicit zero.
    drv = Driver(f'port:={link}', 'serial_timeout_s:=10.0')
    try:
        peer.command = [3.0, -4.0, 5.0]
        assert wait_for(lambda: near(emu, EXPECTED), STARTUP_S), drv.output
        drv.proc.send_signal(sig)
        rc = drv.wait(20)
        assert rc == 0, drv.output
        assert wait_for(lambda: zeros(emu), 10.0)
        assert not any(e[4] == 'timeout' for e in emu.events())
        last = {}
        for t, a, c, v, src in emu.events():
            last[(a, c)] = (v, src)
        assert all(last[k] == (0, 'command') for k in EXPECTED)
    finally:
        peer.command = None
        drv.kill()
        emu.stop()


@pytest.mark.parametrize('param,arg', [
    ('wheel_addresses', 'wheel_addresses:=[127,128,129]'),
    ('protocol', 'protocol:=foo'),
    ('wheel_channels', 'wheel_channels:=[1,1,1]'),
    ('baud', 'baud:=57600'),
])
def test_bad_config_exits_nonzero_naming_parameter(param, arg, link):
    drv = Driver(f'port:={link}', arg)
    try:
        rc = drv.wait(STARTUP_S)
    finally:
        drv.kill()
    assert rc != 0
    assert f'{param}:' in drv.output, drv.output
