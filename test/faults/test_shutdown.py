"""Clean shutdown: 0 V on the wire under every signal pattern, no traceback at any moment.

The nodes run as the venv's console scripts (``.venv/bin/controller`` etc., what ``ros2
launch`` runs) in child processes, in a private namespace of the run's isolated domain:

* controller (armed, ``auto_arm``) against the simulated plant in realtime mode: after SIGINT,
  SIGTERM, or launch's pattern (SIGINT, SIGINT 30 ms later, SIGTERM 30 ms later) the last
  wheels/voltage_cmd a recording subscriber here received is exactly [0, 0, 0] and arrived
  after the first signal; exit code 0, no traceback, and the controller logged that its 0 V
  was acknowledged;
* Sabertooth driver on the virtual Sabertooth (a pty; a thread of this process) while it
  streams non-zero volts: after launch's pattern, or a burst of SIGINT/SIGTERM every 5 ms
  until it exits, the emulator's record of the wire holds an explicit zero command on every
  channel after the first signal and that zero is every channel's last event; exit code 0;
* start-up: controller, plant, Sabertooth driver and sensor-link driver get SIGINT the moment
  their entry point has installed its handlers (read from /proc: SIGTERM caught), and at
  fixed moments after spawn (imports, init, construction, spinning, depending on the
  machine's speed): exit code 0 and no traceback, every time;
* each phase, deterministically, for the one runner every node uses
  (testbed_common.nodes.runner.run_node, the drivers' too): a signal during rclpy.init, during
  the node's construction, while spinning (launch's pattern), and two more during the node's
  own shutdown: exit code 0, no traceback, and the shutdown ran with the context still valid;
  a bad configuration (an error type the node names in ``config_errors``) during the
  construction: exit code 2, one line naming it, no traceback.

What is asserted are outcomes (exit codes, messages received, the emulator's record, stderr
text); every wait is for an event, with a generous timeout.
"""
import os
import pathlib
import re
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from std_msgs.msg import Float64MultiArray

from testbed_common.nodes import topics
from testbed_common.testing.ros_helpers import CollectingProcess, Probe, wait_until
from testbed_drivers.emulators.virtual_sabertooth import VirtualSabertooth, VirtualSabertoothPty

pytestmark = pytest.mark.ros

REPO = pathlib.Path(__file__).resolve().parents[2]
CONFIG = REPO / 'config'
BIN = pathlib.Path(sys.executable).parent        # the venv's console scripts
NS = f'/shutdown_test_{os.getpid()}'           # the controller and the plant
NS_DRIVER = NS + '_driver'                      # the Sabertooth driver and its commands
NS_STARTUP = NS + '_startup'                    # nodes stopped during their start-up
STARTUP_S = 120.0      # imports, law kernel, discovery on a loaded 2-core machine
EXIT_S = 30.0           # a clean exit after the signal (bounded well below this)
WAIT_S = 30.0
ZERO = [0.0, 0.0, 0.0]
LAUNCH = (signal.SIGINT, signal.SIGINT, signal.SIGTERM)     # terminal, launch, escalation
PATTERNS = {'sigint': (signal.SIGINT,), 'sigterm': (signal.SIGTERM,), 'launch': LAUNCH}
GAP_S = 0.03            # between the signals of a pattern
EXPECTED = {(128, 1): 3.0, (128, 2): -4.0, (129, 1): 5.0}    # config/sabertooth.yaml wiring


class Script(CollectingProcess):
    """A console script of the venv in a child process; stdout and stderr collected."""

    def __init__(self, name, *ros_args, ns=NS):
        super().__init__([str(BIN / name), '--ros-args', '-r', f'__ns:={ns}', *ros_args],
                         cwd=REPO)

    @property
    def stderr(self):
        return ''.join(self.err)

    def signal(self, *sigs, gap_s=GAP_S):
        """Send ``sigs``, ``gap_s`` apart; the monotonic time of the first."""
        t0 = None
        for i, sig in enumerate(sigs):
            if i:
                time.sleep(gap_s)
            if self.proc.poll() is None:
                self.proc.send_signal(sig)
            t0 = time.monotonic() if t0 is None else t0
        return t0

    def wait(self, timeout=EXIT_S):
        """The exit code (SIGKILL and an AssertionError if it does not exit in time)."""
        try:
            rc = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            raise AssertionError(f'{self.proc.args[0]} did not exit within {timeout} s:\n'
                                 f'{self.output[-3000:]}') from None
        for t in self._threads:
            t.join(5.0)
        return rc

    def wait_for(self, predicate, timeout, what):
        """wait_until, naming this process and its output if it times out or the process
        exits first.
        """
        def done():
            if self.proc.poll() is not None:
                raise AssertionError(f'{self.proc.args[0]} exited ({self.proc.returncode}) '
                                     f'while waiting for {what}:\n{self.output[-3000:]}')
            return predicate()
        try:
            return wait_until(done, timeout, what=what)
        except AssertionError as exc:
            raise AssertionError(f'{exc}\n{self.output[-3000:]}') from None

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)


def handlers_installed(pid):
    """True once the process catches SIGTERM: the entry point's note-only handlers are in
    (Python's defaults leave SIGTERM uncaught; rclpy's handler is not installed).
    """
    try:
        with open(f'/proc/{pid}/status', encoding='ascii') as f:
            status = dict(line.split(':', 1) for line in f if ':' in line)
    except FileNotFoundError:
        return False
    return bool(int(status['SigCgt'], 16) & (1 << (signal.SIGTERM - 1)))


def assert_clean(script, rc):
    assert rc == 0, script.output[-3000:]
    assert 'Traceback' not in script.output, script.output[-3000:]


@pytest.fixture(scope='module')
def probe():
    pr = Probe('shutdown_test', namespace=NS)
    pr.collect(Float64MultiArray, topics.VOLTAGE_CMD, topics.COMMAND_QOS)
    yield pr
    pr.close()


# ------------------------------------------------------------- controller against the plant
@pytest.fixture(scope='class')
def plant(probe):
    proc = Script('plant', '--params-file', str(CONFIG / 'sim_plant.yaml'),
                  '-p', 'time_mode:=realtime')
    try:
        yield proc
    finally:
        proc.signal(signal.SIGINT)
        rc = proc.wait()
        assert_clean(proc, rc)


def commands(probe, since=0):
    return probe.messages(topics.VOLTAGE_CMD)[since:]


class TestControllerAgainstThePlant:
    """One realtime plant (class scope) and a fresh controller per signal pattern."""

    @pytest.mark.parametrize('pattern', sorted(PATTERNS))
    def test_last_command_is_an_acknowledged_zero(self, probe, plant, pattern):
        # the previous controller's writer must be gone: a second writer faults the plant
        wait_until(lambda: probe.node.count_publishers(topics.VOLTAGE_CMD) == 0, WAIT_S,
                   what='no writer on wheels/voltage_cmd')
        n0 = len(commands(probe))
        ctl = Script('controller', '--params-file', str(CONFIG / 'controller.yaml'),
                     '-p', 'use_sim_time:=true', '-p', 'auto_arm:=true')
        try:
            ctl.wait_for(lambda: any(any(m.data) for _, m in commands(probe, n0)), STARTUP_S,
                         what='a non-zero command (armed)')
            t_sig = ctl.signal(*PATTERNS[pattern])
            rc = ctl.wait()
        finally:
            ctl.kill()
        assert_clean(ctl, rc)
        # every reliable reader acknowledged the zero before the writer went away, so it is
        # here (the probe's executor thread may still be handing it over)
        wait_until(lambda: list(commands(probe, n0)[-1][1].data) == ZERO, WAIT_S,
                   what='the last command to be 0 V')
        got = commands(probe, n0)
        t_last, last = got[-1]
        assert list(last.data) == ZERO and t_last > t_sig, (t_last, t_sig, last.data)
        before = [m for t, m in got if t < t_sig]
        assert before and any(before[-1].data), 'no non-zero command before the signal'
        # ... and so did the plant: two readers
        acked = re.search(r'shutdown: 0 V sent on \S+, acknowledged by (\d+) reader', ctl.stderr)
        assert acked and int(acked.group(1)) >= 2, ctl.stderr[-3000:]


# ------------------------------------------------------- Sabertooth driver on the emulator
@pytest.fixture
def emulator(tmp_path):
    link = str(tmp_path / 'testbed_sabertooth')
    emu = VirtualSabertoothPty(VirtualSabertooth(battery_v=24.0), link_path=link).start()
    yield emu, link
    emu.stop()


@pytest.fixture
def commander(probe):
    """Streams EXPECTED's volts on wheels/voltage_cmd at 50 Hz from the probe (the only
    writer: there is no controller in this test).
    """
    pub = probe.node.create_publisher(Float64MultiArray, f'{NS_DRIVER}/{topics.VOLTAGE_CMD}',
                                      topics.COMMAND_QOS)
    volts = [EXPECTED[(128, 1)], EXPECTED[(128, 2)], EXPECTED[(129, 1)]]
    timer = probe.node.create_timer(0.02, lambda: pub.publish(Float64MultiArray(data=volts)))
    yield
    probe.node.destroy_timer(timer)
    probe.node.destroy_publisher(pub)


def burst(script):
    """SIGINT, then SIGINT and SIGTERM alternately every 5 ms until the process exits."""
    t0 = script.signal(signal.SIGINT)
    sigs = (signal.SIGTERM, signal.SIGINT)
    i = 0
    while script.proc.poll() is None:
        time.sleep(0.005)
        script.signal(sigs[i % 2])
        i += 1
    return t0


@pytest.mark.parametrize('pattern', ['launch', 'burst'])
def test_sabertooth_driver_zeroes_every_channel_despite_repeated_signals(emulator, commander,
                                                                         pattern):
    emu, link = emulator
    # a long Sabertooth timeout: a zero seen below is the driver's own explicit zero
    drv = Script('sabertooth_driver', '--params-file', str(CONFIG / 'sabertooth.yaml'),
                 '-p', f'port:={link}', '-p', 'serial_timeout_s:=10.0', ns=NS_DRIVER)
    try:
        drv.wait_for(lambda: all(abs(emu.voltages()[k] - v) <= 0.05
                                 for k, v in EXPECTED.items()),
                     STARTUP_S, what='the commanded volts on the emulator')
        t_sig = burst(drv) if pattern == 'burst' else drv.signal(*LAUNCH)
        rc = drv.wait()
    finally:
        drv.kill()
    assert_clean(drv, rc)
    events = emu.events()          # (time on this process's monotonic clock, addr, ch, value,
    #                                source), in the order the emulator acted
    after = [e for e in events if e[0] > t_sig]
    for key in EXPECTED:
        mine = [(v, src) for _t, a, c, v, src in after if (a, c) == key]
        assert (0, 'command') in mine, (key, mine)
        assert mine[-1] == (0, 'command'), (key, mine)
    assert not any(e[4] == 'timeout' for e in events)
    assert all(v == 0 for v in emu.values().values()), emu.values()


# ------------------------------------------------------------------------------ start-up
STARTUP_SCRIPTS = {
    'controller': ('--params-file', str(CONFIG / 'controller.yaml')),
    'plant': ('--params-file', str(CONFIG / 'sim_plant.yaml')),
    'sabertooth_driver': ('--params-file', str(CONFIG / 'sabertooth.yaml'),
                          '-p', 'port:=/nonexistent/testbed_sabertooth'),
    'sensor_link_driver': ('--params-file', str(CONFIG / 'sensor_link.yaml'),
                           '-p', 'port:=/nonexistent/testbed_sensors'),
}
#: Seconds after spawn; 0: the moment the handlers are in (during the imports).
MOMENTS = (0.0, 0.2, 0.5, 1.0, 2.0, 3.0)


@pytest.mark.parametrize('name', sorted(STARTUP_SCRIPTS))
def test_sigint_at_any_moment_of_start_up_exits_cleanly(name):
    for moment in MOMENTS:
        spawned = time.monotonic()
        proc = Script(name, *STARTUP_SCRIPTS[name], ns=NS_STARTUP)
        try:
            wait_until(lambda: handlers_installed(proc.proc.pid), STARTUP_S, period=0.001,
                       what=f'{name}: the entry point handlers')
            time.sleep(max(0.0, spawned + moment - time.monotonic()))
            proc.signal(signal.SIGINT)
            rc = proc.wait()
        finally:
            proc.kill()
        assert rc == 0, f'{name}, SIGINT {moment} s after spawn:\n{proc.output[-3000:]}'
        assert 'Traceback' not in proc.output, \
            f'{name}, SIGINT {moment} s after spawn:\n{proc.output[-3000:]}'


# --------------------------------------------------------- each phase, deterministically
PHASE_SCRIPT = textwrap.dedent("""
    import os, signal, sys, time
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import Float64MultiArray

    PHASE = sys.argv[1]

    class WiringError(Exception):
        pass

    def kick(*sigs):
        for sig in sigs:
            os.kill(os.getpid(), sig)

    class Demo(Node):
        def __init__(self):
            if PHASE == 'construction':
                kick(signal.SIGINT)
                time.sleep(0.05)
            if PHASE == 'config':
                raise WiringError('wheel_channels: wheel x and y on one channel')
            super().__init__('shutdown_demo')   # (rclpy's handler made these raise RCLError)
            self.pub = self.create_publisher(Float64MultiArray, 'demo_cmd', 10)
            self.create_timer(0.01, self.tick)
            self.ticks = 0

        def tick(self):
            self.ticks += 1
            if self.ticks == 1:
                print('spinning', flush=True)

        def shutdown(self):
            if PHASE == 'cleanup':
                kick(signal.SIGINT, signal.SIGTERM)
                time.sleep(0.05)
                kick(signal.SIGTERM)
            self.pub.publish(Float64MultiArray(data=[0.0, 0.0, 0.0]))
            print(f'shutdown ran, context ok: {rclpy.ok()}', flush=True)

    if PHASE == 'init':
        real_init = rclpy.init

        def init(**kw):
            kick(signal.SIGINT)
            real_init(**kw)
        rclpy.init = init
    from testbed_common.nodes.runner import run_node
    code = run_node(Demo, None, 'shutdown_demo', config_errors=(WiringError,))
    print(f'exit code {code}', flush=True)
    sys.exit(code)
    """)


@pytest.mark.parametrize('phase', ['init', 'construction', 'spin', 'cleanup'])
def test_signal_in_each_phase(phase):
    proc = subprocess.Popen([sys.executable, '-c', PHASE_SCRIPT, phase,
                             '--ros-args', '-r', f'__ns:={NS_STARTUP}'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        if phase in ('spin', 'cleanup'):
            assert proc.stdout.readline() == 'spinning\n'
            for i, sig in enumerate(LAUNCH):
                time.sleep(GAP_S if i else 0.0)
                proc.send_signal(sig)
        out, err = proc.communicate(timeout=EXIT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0 and 'Traceback' not in err, out + err
    assert out.rstrip().endswith('exit code 0'), out + err
    if phase == 'init':
        assert 'shutdown ran' not in out, out       # nothing was built: nothing to stop
    else:
        assert 'shutdown ran, context ok: True' in out, out + err


def test_bad_configuration_exits_2_naming_it():
    proc = subprocess.run([sys.executable, '-c', PHASE_SCRIPT, 'config',
                           '--ros-args', '-r', f'__ns:={NS_STARTUP}'],
                          capture_output=True, text=True, timeout=EXIT_S)
    assert proc.returncode == 2 and 'Traceback' not in proc.stderr, proc.stdout + proc.stderr
    assert ('shutdown_demo: refusing to start: wheel_channels: wheel x and y on one channel'
            in proc.stderr), proc.stderr
    assert 'shutdown ran' not in proc.stdout and 'exit code 2' in proc.stdout
