"""Faults on the ``plant:=emulated`` graph: the emulated hardware, the REAL driver nodes and the
estimator as processes (graph.graph_nodes('emulated')); this test is the command source (as in
the bring-up checklist, docs/hardware-setup.md section 7, steps 8-9), so it decides when fresh
commands arrive. Faults are injected through the emulated_hardware services; the wheels'
applied voltages are read from ``emulated_hardware/applied_voltage`` (stamped with the ROS time
of the emulator sample). One graph is shared by the tests of this module (about 1 min).
The harmonic disturbance is off, so the uncontrolled platform only turns by the wheels'
reaction torque.

Timing is read from the nodes' own records, not from the test's wall clock: the bridge stamps
every applied-voltage sample and its own /diagnostics (both on its ROS clock), so "the wheels
stop at the pull" is an order of stamps, and message counts stand for durations. The one
wall-clock bound left (SIGKILL -> 0 V) is ten times the documented serial timeout.
"""
import contextlib
import math
import threading
import time

import numpy as np
import pytest
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from hil_graph import EmulatedGraph, stamp_s
from testbed_common.testing.ros_helpers import Probe, wait_until

pytestmark = pytest.mark.ros
COMMAND_V = (2.0, -3.0, 4.0)
SERIAL_TIMEOUT_S = 0.1          # config/sabertooth.yaml serial_timeout_s (set by the driver)
APPLIED_RATE_HZ = 100           # applied-voltage samples per second of bridge time (200 Hz IMU,
#                                 truth_decimation 2 in config/emulated_hardware.yaml)
SABERTOOTH = 'sabertooth_driver'
SENSOR_LINK = 'sensor_link_driver'
BRIDGE = 'emulated_hardware'
STARTUP_S = 90.0


def _qos(reliable=True):
    return QoSProfile(depth=2000, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT)


class Rig:
    """The shared graph, a probe, and a command publisher at 50 Hz."""

    def __init__(self):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import Vector3Stamped
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import Imu, JointState
        from std_msgs.msg import Float64MultiArray
        from testbed_common.nodes import topics
        self.topics = topics
        self.graph = EmulatedGraph(
            overrides={BRIDGE: {'disturbance.harmonic.amplitude_Nm': [0.0, 0.0, 0.0]}},
            skip=('attitude_controller',))
        self.probe = Probe('hil_fault_probe', namespace=self.graph.namespace)
        p = self.probe
        p.collect(Vector3Stamped, f'{BRIDGE}/applied_voltage', _qos())
        self._applied = []       # converted once (polls must not hog the probe's GIL)
        p.collect(DiagnosticArray, topics.DIAGNOSTICS, _qos(), keep=5000)
        # The 100-200 Hz sensor topics only while a test reads them (collecting()): the probe
        # is one Python thread, and with every topic at once it falls seconds behind on a
        # loaded machine (its backlog would then make every wait a race against it).
        self.heavy = {topics.IMU_RAW: (Imu, _qos(False)),
                      topics.WHEELS_STATE: (JointState, _qos(False)),
                      topics.GROUND_TRUTH: (Odometry, _qos())}
        self.Float64MultiArray = Float64MultiArray
        self.pub = p.node.create_publisher(Float64MultiArray, topics.VOLTAGE_CMD,
                                           topics.COMMAND_QOS)
        self.command = None
        self._lock = threading.Lock()
        p.node.create_timer(0.02, self._publish)

    def _publish(self):
        # published under the lock: once set_command returns, the old command is never sent
        with self._lock:
            if self.command is not None:
                self.pub.publish(self.Float64MultiArray(data=list(self.command)))

    def set_command(self, volts):
        """Publish ``volts`` at 50 Hz from now on (None: stop publishing)."""
        with self._lock:
            self.command = volts

    @contextlib.contextmanager
    def collecting(self, *topics):
        """A second probe recording ``topics`` (of ``self.heavy``) during the with block."""
        sensors = Probe('hil_fault_probe_sensors', namespace=self.graph.namespace)
        try:
            for topic in topics:
                msg_type, qos = self.heavy[topic]
                sensors.collect(msg_type, topic, qos)
            wait_until(lambda: all(len(sensors.messages(t)) >= 20 for t in topics), 30.0,
                       period=0.05, what=f'messages on {topics}')
            yield sensors
        finally:
            sensors.close()

    def applied(self):
        """[(stamp s, (vx, vy, vz))] of the applied voltages received so far."""
        msgs = self.probe.messages(f'{BRIDGE}/applied_voltage')   # (keeps 100000: 16 min)
        self._applied.extend((stamp_s(m.header.stamp), (m.vector.x, m.vector.y, m.vector.z))
                             for _, m in msgs[len(self._applied):])
        return list(self._applied)

    def last_applied(self):
        a = self.applied()
        return a[-1][1] if a else None

    def status(self, node):
        """The latest DiagnosticStatus whose name starts with ``node``."""
        for _, arr in reversed(self.probe.messages(self.topics.DIAGNOSTICS)):
            for st in arr.status:
                if st.name.startswith(node):
                    return st
        return None

    def values(self, node):
        st = self.status(node)
        return {kv.key: kv.value for kv in st.values} if st is not None else {}

    def call(self, srv, name, **fields):
        from std_srvs.srv import SetBool, Trigger
        srv_type = {'SetBool': SetBool, 'Trigger': Trigger}[srv]
        res = self.probe.call(srv_type, f'{BRIDGE}/{name}', srv_type.Request(**fields),
                              timeout=30.0)
        assert res.success, res.message
        return res

    def wait_applied(self, volts, timeout=5.0, tol=0.05):
        """Wait until the emulated Sabertooth applies ``volts`` (V, wheel order)."""
        def ok():
            self.graph.check_alive()
            v = self.last_applied()
            return v is not None and all(abs(a - b) <= tol for a, b in zip(v, volts))
        wait_until(ok, timeout, period=0.05, what=f'applied voltages {volts}')

    def first_zero_after(self, t_s):
        """Stamp of the first all-zero applied voltage at or after ROS time ``t_s``."""
        for stamp, v in self.applied():
            if stamp >= t_s and all(x == 0.0 for x in v):
                return stamp
        return None

    def bridge_report(self, since, key, value):
        """ROS stamp of the first bridge /diagnostics received after ``since`` (monotonic)
        whose ``key`` reads ``value``; None if none yet.
        """
        for rx, arr in self.probe.messages(self.topics.DIAGNOSTICS):
            if rx < since:
                continue
            for st in arr.status:
                if st.name.startswith(BRIDGE) and {kv.key: kv.value for kv in st.values}.get(
                        key) == value:
                    return stamp_s(arr.header.stamp)
        return None

    @staticmethod
    def count(probe, topic, after_s):
        """Messages on ``topic`` received so far whose header stamp is >= ``after_s``."""
        return sum(stamp_s(m.header.stamp) >= after_s for _, m in probe.messages(topic))

    def close(self):
        self.set_command(None)
        codes = self.graph.stop()
        self.probe.close()
        return codes


@pytest.fixture(scope='module')
def rig():
    r = Rig()
    try:
        def up():
            r.graph.check_alive()
            st = r.status(SENSOR_LINK)
            return (st is not None and st.level == b'\x00'
                    and r.values(SENSOR_LINK).get('gyro_bias_status') == 'estimated'
                    and r.values(SABERTOOTH).get('link') == 'up')
        wait_until(up, STARTUP_S, period=0.05, what='drivers streaming')
        r.set_command(COMMAND_V)
        r.wait_applied(COMMAND_V, timeout=30.0)
        yield r
    finally:
        r.close()


def test_pulled_sabertooth_line_stops_wheels_reports_and_reconnects(rig):
    rig.wait_applied(COMMAND_V, timeout=10.0)
    t_call = time.monotonic()
    rig.call('SetBool', 'pull_sabertooth_cable', data=True)
    # The bridge reports from inside the pull (after pulling, stamped on its ROS clock, the
    # clock of the applied-voltage stamps): every sample it stamps later is 0 V.
    t_pulled = wait_until(lambda: rig.bridge_report(t_call, 'sabertooth_line', 'pulled'),
                          10.0, what='the bridge reporting the pulled line')
    slack = 1e-3     # the bridge's ROS-clock origin vs its steady clock (microseconds)
    wait_until(lambda: rig.first_zero_after(t_pulled + slack) is not None, 10.0,
               what='wheels stopped')
    first_after = next(v for s, v in rig.applied() if s > t_pulled + slack)
    assert all(x == 0.0 for x in first_after), first_after   # at once, not at a timeout
    wait_until(lambda: rig.status(SABERTOOTH).level == b'\x02', 10.0,
               what='driver ERROR on /diagnostics')
    reconnects = int(rig.values(SABERTOOTH).get('reconnects', 0))
    # no fresh command: after the reconnect the driver must keep the wheels at zero
    rig.set_command(None)
    rig.call('SetBool', 'pull_sabertooth_cable', data=False)

    def reconnected_waiting():
        v = rig.values(SABERTOOTH)
        return (v.get('link') == 'up' and int(v.get('reconnects', 0)) > reconnects
                and v.get('output_state') == 'waiting for a fresh command')
    wait_until(reconnected_waiting, 20.0, what='driver reconnected, waiting for a fresh command')
    # half a second of the bridge's samples after the reconnect (counted, not slept)
    n = len(rig.applied())
    wait_until(lambda: len(rig.applied()) >= n + APPLIED_RATE_HZ // 2, 20.0,
               what='applied voltages after the reconnect')
    after_pull = [v for s, v in rig.applied() if s > t_pulled + slack]
    assert all(all(x == 0.0 for x in v) for v in after_pull), 'wheels ran without a command'
    rig.set_command(COMMAND_V)                    # fresh commands: the wheels run again
    rig.wait_applied(COMMAND_V, timeout=10.0)


def test_corrupted_sensor_frames_counted_dropped_never_published(rig):
    err_keys = ('crc_errors', 'cobs_errors', 'length_errors', 'version_errors',
                'unknown_type_errors', 'overflow_errors')

    def errors():
        v = rig.values(SENSOR_LINK)
        return sum(int(v.get(k, 0)) for k in err_keys)
    with rig.collecting(rig.topics.IMU_RAW, rig.topics.GROUND_TRUTH) as sensors:
        before = errors()
        disconnects = rig.values(SENSOR_LINK).get('disconnects')
        t0 = time.time()
        rig.call('Trigger', 'corrupt_sensor_frames')
        wait_until(lambda: errors() >= before + 10, 10.0, what='10 corrupted frames counted')
        # 100 IMU samples (0.5 s of MCU time) stamped after the corruption was requested: they
        # cover the 10 damaged frames, however long they took to arrive
        wait_until(lambda: rig.count(sensors, rig.topics.IMU_RAW, t0) >= 100
                   and rig.count(sensors, rig.topics.GROUND_TRUTH, t0 + 0.5) > 0, 30.0,
                   what='imu/data_raw and the truth after the corruption')
        truth = [(stamp_s(m.header.stamp), m.twist.twist.angular)
                 for _, m in sensors.messages(rig.topics.GROUND_TRUTH)]
        t_truth = np.array([t for t, _ in truth])
        checked = 0
        for _, m in sensors.messages(rig.topics.IMU_RAW):
            s = stamp_s(m.header.stamp)
            if s < t0 - 0.5:
                continue
            i = int(np.argmin(np.abs(t_truth - s)))
            if abs(t_truth[i] - s) > 0.01:        # its truth sample not received (yet)
                continue
            w = truth[i][1]
            gyro = m.angular_velocity
            err = max(abs(gyro.x - w.x), abs(gyro.y - w.y), abs(gyro.z - w.z))
            assert err < 0.03, f'imu/data_raw at {s:.3f} s: gyro off the truth by {err:.4f} rad/s'
            a = m.linear_acceleration
            assert abs(math.sqrt(a.x ** 2 + a.y ** 2 + a.z ** 2) - 9.80665) < 0.3
            checked += 1
        assert checked >= 100
    # still streaming: never disconnected; OK or WARN (the dropped frames) once reported
    wait_until(lambda: rig.values(SENSOR_LINK).get('link_state') == 'streaming'
               and rig.status(SENSOR_LINK).level in (b'\x00', b'\x01'), 10.0,
               what='sensor link streaming')
    assert rig.values(SENSOR_LINK).get('disconnects') == disconnects


def test_encoder_spike_never_reaches_wheels_state(rig):
    def rejected():
        return int(rig.values(SENSOR_LINK).get('encoder_spikes_rejected', 0))

    with rig.collecting(rig.topics.WHEELS_STATE) as sensors:
        def spinning():
            js = sensors.last(rig.topics.WHEELS_STATE)
            return js is not None and all(abs(v) > 20.0 for v in js.velocity)
        wait_until(spinning, 60.0, what='wheels spinning')
        before = rejected()
        t0 = time.time()
        rig.call('Trigger', 'encoder_spike')
        wait_until(lambda: rejected() > before, 10.0, what='spike counted as rejected')
        # 100 samples (0.5 s of MCU time) stamped after the spike was requested, counted
        wait_until(lambda: rig.count(sensors, rig.topics.WHEELS_STATE, t0) >= 100, 30.0,
                   what='wheels/state after the spike')
        prev = None
        checked = 0
        for _, m in sensors.messages(rig.topics.WHEELS_STATE):
            s = stamp_s(m.header.stamp)
            if s < t0 - 0.5:
                continue
            assert all(abs(v) < 200.0 for v in m.velocity), m.velocity
            # consecutive samples (best effort: a gap of lost messages is not compared)
            if prev is not None and s - prev[0] <= 0.05:
                dt = s - prev[0]
                for p0, p1, v in zip(prev[1], m.position, m.velocity):
                    assert abs(p1 - p0 - v * dt) < 0.5, 'wheel position jumped'
            prev = (s, list(m.position))
            checked += 1
        assert checked >= 100


def test_stuck_gyro_is_reported(rig):
    rig.call('SetBool', 'stuck_sensor', data=True)
    try:

        def stuck_report():
            st = rig.status(SENSOR_LINK)
            return st if 'stuck' in st.message and 'gyro' in st.message else None
        st = wait_until(stuck_report, 20.0, what='sensor_link_driver WARN naming the stuck gyro')
        assert st.level == b'\x01', st.message
    finally:
        rig.call('SetBool', 'stuck_sensor', data=False)
    wait_until(lambda: 'stuck' not in rig.status(SENSOR_LINK).message, 20.0,
               what='stuck warning cleared')


def test_sigkill_of_the_sabertooth_driver_stops_wheels_within_timeout(rig):
    rig.set_command(COMMAND_V)
    rig.wait_applied(COMMAND_V, timeout=10.0)
    proc = rig.graph.procs[SABERTOOTH].proc
    t_kill = time.time()                          # ROS time (system clock) before the kill
    proc.kill()                                   # SIGKILL: no chance to send zero
    proc.wait(10.0)
    wait_until(lambda: rig.first_zero_after(t_kill) is not None, 10.0, what='wheels stopped')
    t_zero = rig.first_zero_after(t_kill)
    # The stop is the emulated Sabertooths' own serial timeout (the driver is dead), both of
    # them; its exact 0.1 s on the emulator's clock is checked by
    # src/testbed_drivers/test/test_sabertooth_node.py. Here, at ten times the documented
    # serial_timeout_s (an emulated-hardware stamp against the test's clock):
    assert t_zero - t_kill <= 10 * SERIAL_TIMEOUT_S, t_zero - t_kill
    wait_until(lambda: rig.values(BRIDGE).get('sabertooth_timed_out') == '[128, 129]', 10.0,
               what='the emulator reporting the serial timeout of both drivers')
    t_restart = time.time()
    # and the wheels stay stopped while no driver runs
    assert all(all(x == 0.0 for x in v) for s, v in rig.applied() if t_zero <= s <= t_restart)
    rig.graph.start(SABERTOOTH)                   # the rest of the graph keeps running
    rig.wait_applied(COMMAND_V, timeout=60.0)
