"""Faults on the ``plant:=emulated`` graph: the emulated hardware, the REAL driver nodes and the
estimator as processes (graph.graph_nodes('emulated')); this test is the command source (as in
the bring-up checklist, docs/hardware-setup.md section 7, steps 8-9), so it decides when fresh
commands arrive. Faults are injected through the emulated_hardware services; the wheels'
applied voltages are read from ``emulated_hardware/applied_voltage`` (stamped with the ROS time
of the emulator sample). One graph is shared by the tests of this module (about 1 min).
The harmonic disturbance is off, so the uncontrolled platform only turns by the wheels'
reaction torque.
"""
import math
import threading
import time

import numpy as np
import pytest
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from hil_graph import EmulatedGraph, stamp_s
from ros_helpers import Probe, wait_until

pytestmark = pytest.mark.ros
COMMAND_V = (2.0, -3.0, 4.0)
SERIAL_TIMEOUT_S = 0.1          # config/sabertooth.yaml serial_timeout_s (set by the driver)
TICK_MARGIN_S = 0.03            # emulator timeout tick + bridge period + published decimation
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
        from attitude_control.nodes import topics
        self.topics = topics
        self.graph = EmulatedGraph(
            overrides={BRIDGE: {'disturbance.harmonic.amplitude_Nm': [0.0, 0.0, 0.0]}},
            skip=('attitude_controller',))
        self.probe = Probe('hil_fault_probe', namespace=self.graph.namespace)
        p = self.probe
        p.collect(Vector3Stamped, f'{BRIDGE}/applied_voltage', _qos())
        p.collect(DiagnosticArray, topics.DIAGNOSTICS, _qos(), keep=5000)
        p.collect(Imu, topics.IMU_RAW, _qos(False))
        p.collect(JointState, topics.WHEELS_STATE, _qos(False))
        p.collect(Odometry, topics.GROUND_TRUTH, _qos())
        self.Float64MultiArray = Float64MultiArray
        self.pub = p.node.create_publisher(Float64MultiArray, topics.VOLTAGE_CMD,
                                           topics.COMMAND_QOS)
        self.command = None
        self._lock = threading.Lock()
        p.node.create_timer(0.02, self._publish)

    def _publish(self):
        with self._lock:
            cmd = self.command
        if cmd is not None:
            self.pub.publish(self.Float64MultiArray(data=list(cmd)))

    def set_command(self, volts):
        """Publish ``volts`` at 50 Hz from now on (None: stop publishing)."""
        with self._lock:
            self.command = volts

    def applied(self):
        """[(stamp s, (vx, vy, vz))] of the applied voltages received so far."""
        return [(stamp_s(m.header.stamp), (m.vector.x, m.vector.y, m.vector.z))
                for _, m in self.probe.messages(f'{BRIDGE}/applied_voltage')]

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
        res = self.probe.call(srv_type, f'{BRIDGE}/{name}', srv_type.Request(**fields))
        assert res.success, res.message
        return res

    def wait_applied(self, volts, timeout=5.0, tol=0.05):
        """Wait until the emulated Sabertooth applies ``volts`` (V, wheel order)."""
        def ok():
            self.graph.check_alive()
            v = self.last_applied()
            return v is not None and all(abs(a - b) <= tol for a, b in zip(v, volts))
        wait_until(ok, timeout, what=f'applied voltages {volts}')

    def first_zero_after(self, t_s):
        """Stamp of the first all-zero applied voltage at or after ROS time ``t_s``."""
        for stamp, v in self.applied():
            if stamp >= t_s and all(x == 0.0 for x in v):
                return stamp
        return None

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
        r.wait_applied(COMMAND_V, timeout=10.0)
        yield r
    finally:
        r.close()


def test_pulled_sabertooth_line_stops_wheels_reports_and_reconnects(rig):
    rig.wait_applied(COMMAND_V)
    t_pull = time.time()                          # ROS time (system clock) before the pull
    rig.call('SetBool', 'pull_sabertooth_cable', data=True)
    wait_until(lambda: rig.first_zero_after(t_pull) is not None, 2.0, what='wheels stopped')
    assert rig.first_zero_after(t_pull) - t_pull <= SERIAL_TIMEOUT_S + TICK_MARGIN_S
    wait_until(lambda: rig.status(SABERTOOTH).level == b'\x02', 5.0,
               what='driver ERROR on /diagnostics')
    assert all(v == 0.0 for v in rig.last_applied())
    reconnects = int(rig.values(SABERTOOTH).get('reconnects', 0))
    # no fresh command: after the reconnect the driver must keep the wheels at zero
    rig.set_command(None)
    rig.call('SetBool', 'pull_sabertooth_cable', data=False)
    wait_until(lambda: (rig.values(SABERTOOTH).get('link') == 'up'
                        and int(rig.values(SABERTOOTH).get('reconnects', 0)) > reconnects),
               10.0, what='driver reconnected (link up on /diagnostics)')
    t_up = time.time()
    time.sleep(0.5)
    assert all(all(x == 0.0 for x in v) for s, v in rig.applied() if s >= t_up - 0.2)
    rig.set_command(COMMAND_V)                    # fresh commands: the wheels run again
    rig.wait_applied(COMMAND_V, timeout=2.0)


def test_corrupted_sensor_frames_counted_dropped_never_published(rig):
    err_keys = ('crc_errors', 'cobs_errors', 'length_errors', 'version_errors',
                'unknown_type_errors', 'overflow_errors')

    def errors():
        v = rig.values(SENSOR_LINK)
        return sum(int(v.get(k, 0)) for k in err_keys)
    before = errors()
    t0 = time.time()
    rig.call('Trigger', 'corrupt_sensor_frames')
    wait_until(lambda: errors() >= before + 10, 5.0, what='10 corrupted frames counted')
    time.sleep(0.3)
    truth = [(stamp_s(m.header.stamp), m.twist.twist.angular)
             for _, m in rig.probe.messages(rig.topics.GROUND_TRUTH)]
    t_truth = np.array([t for t, _ in truth])
    checked = 0
    for _, m in rig.probe.messages(rig.topics.IMU_RAW):
        s = stamp_s(m.header.stamp)
        if s < t0 - 0.5:
            continue
        i = int(np.argmin(np.abs(t_truth - s)))
        w = truth[i][1]
        gyro = m.angular_velocity
        err = max(abs(gyro.x - w.x), abs(gyro.y - w.y), abs(gyro.z - w.z))
        assert err < 0.03, f'imu/data_raw at {s:.3f} s: gyro off the truth by {err:.4f} rad/s'
        a = m.linear_acceleration
        assert abs(math.sqrt(a.x ** 2 + a.y ** 2 + a.z ** 2) - 9.80665) < 0.3
        checked += 1
    assert checked >= 100
    assert rig.status(SENSOR_LINK).level in (b'\x00', b'\x01')   # still streaming


def test_encoder_spike_never_reaches_wheels_state(rig):
    def rejected():
        return int(rig.values(SENSOR_LINK).get('encoder_spikes_rejected', 0))
    wait_until(lambda: all(abs(v) > 20.0 for v in rig.probe.last(
        rig.topics.WHEELS_STATE).velocity), 20.0, what='wheels spinning')
    before = rejected()
    t0 = time.time()
    rig.call('Trigger', 'encoder_spike')
    wait_until(lambda: rejected() > before, 5.0, what='spike counted as rejected')
    time.sleep(0.3)
    prev = None
    checked = 0
    for _, m in rig.probe.messages(rig.topics.WHEELS_STATE):
        s = stamp_s(m.header.stamp)
        if s < t0 - 0.5:
            continue
        assert all(abs(v) < 200.0 for v in m.velocity), m.velocity
        if prev is not None:
            dt = s - prev[0]
            for p0, p1, v in zip(prev[1], m.position, m.velocity):
                assert abs(p1 - p0 - v * dt) < 0.5, 'wheel position jumped'
        prev = (s, list(m.position))
        checked += 1
    assert checked >= 100


def test_stuck_gyro_is_reported(rig):
    rig.call('SetBool', 'stuck_sensor', data=True)
    try:
        wait_until(lambda: 'stuck' in rig.status(SENSOR_LINK).message
                   and 'gyro' in rig.status(SENSOR_LINK).message, 6.0,
                   what='sensor_link_driver WARN naming the stuck gyro')
        assert rig.status(SENSOR_LINK).level == b'\x01'
    finally:
        rig.call('SetBool', 'stuck_sensor', data=False)
    wait_until(lambda: 'stuck' not in rig.status(SENSOR_LINK).message, 6.0,
               what='stuck warning cleared')


def test_sigkill_of_the_sabertooth_driver_stops_wheels_within_timeout(rig):
    rig.set_command(COMMAND_V)
    rig.wait_applied(COMMAND_V)
    proc = rig.graph.procs[SABERTOOTH].proc
    t_kill = time.time()
    proc.kill()                                   # SIGKILL: no chance to send zero
    proc.wait(5.0)
    wait_until(lambda: rig.first_zero_after(t_kill) is not None, 2.0, what='wheels stopped')
    assert rig.first_zero_after(t_kill) - t_kill <= SERIAL_TIMEOUT_S + TICK_MARGIN_S
    wait_until(lambda: rig.values(BRIDGE).get('sabertooth_timed_out') not in (None, '[]'),
               3.0, what='the emulator reporting its serial timeout')
    rig.graph.start(SABERTOOTH)                   # the rest of the graph keeps running
    rig.wait_applied(COMMAND_V, timeout=30.0)
