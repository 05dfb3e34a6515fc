"""The controller node as a process on a real ROS graph, fed by an in-test probe, for the fault
tests of test/faults/test_controller_faults.py.

:class:`Feeder` publishes imu/data and wheels/state at 100 Hz from the probe's executor, stamped
with the probe's own time base (``k * 10 ms``, so a test can restart it from 0 or stamp one
message far ahead), and with ``sim`` also ``/clock`` (the plant's QoS) at the same instants: a
simulated plant. :class:`Graph` starts the controller (config/controller.yaml plus overrides),
records what it publishes and reads the records back: the control periods it stamped
(controller/voltage, one per command), the commands themselves (wheels/voltage_cmd, in the order
its one writer sent them) and its /diagnostics status.

Everything is ordered by what the controller stamped or by the order of one writer's messages on
one reliable topic; wall-clock bounds only fail a test that hangs.
"""
import math
import os
import threading
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory

from testbed_common import quaternion as Q
from testbed_common.nodes import topics
from testbed_common.testing.ros_helpers import CONFIG, NodeProcess, Probe, wait_for, wait_until
from sim_plant.nodes.plant_node import CLOCK_QOS

CONTROLLER = 'attitude_control.nodes.controller_node'
NODE = 'attitude_controller'             # its status name in /diagnostics
PERIOD = 0.01
PERIOD_NS = 10_000_000
SETTLE = 20             # control periods waited for to show that something keeps (not) happening
WAIT_S = 60.0           # polls for something to happen (generous: a loaded 2-core machine)
STARTUP_S = 120.0       # a node process: rclpy import, law kernel load, discovery (loaded)
POLL_S = 0.05           # the records grow to ~10^4 messages: poll them at 20 Hz, not faster
ERROR = b'\x02'


def ns_of(stamp):
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def time_of_ns(ns):
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class Feeder:
    """imu/data + wheels/state (+ /clock with ``sim``) every 10 ms, stamped ``k * 10 ms``.

    With ``hold`` (the default with ``sim``: a plant waiting for its first command) the instant
    ``k`` is re-sent every 0.1 s until a wheels/voltage_cmd arrives, then the time advances
    by one period a tick: the controller's first step is at the feeder's first instant.
    """

    def __init__(self, probe, sim=False, q=None, Omega=10.0):
        node = probe.node
        self.sim = sim
        self.lock = threading.Lock()
        self.imu_pub = node.create_publisher(Imu, topics.IMU_DATA, topics.SENSOR_QOS)
        self.wheel_pub = node.create_publisher(JointState, topics.WHEELS_STATE,
                                               topics.SENSOR_QOS)
        self.clock_pub = node.create_publisher(Clock, '/clock', CLOCK_QOS) if sim else None
        self.xyzw = Q.to_xyzw(Q.from_euler_321(0.05, -0.03, 0.02) if q is None else q)
        self.Omega = Omega
        self.on = True               # publish at all (False: the plant is dead)
        self.imu_on = True
        self.wheels_on = True
        self.k = 0                   # the instant published next (or re-sent while holding)
        self.hold = sim
        self._hold_commands = 0
        self.commands = 0            # wheels/voltage_cmd received
        self.once = None             # f(Imu): changes the next imu/data only
        self.injected_ns = None      # time.time_ns() when that imu/data went out
        self.ticks = 0
        self.last_stamp_ns = None    # stamp of the last instant published
        node.create_subscription(Float64MultiArray, topics.VOLTAGE_CMD, self._on_command,
                                 topics.COMMAND_QOS)
        node.create_timer(PERIOD, self._tick)

    def _on_command(self, _msg):
        self.commands += 1

    def _tick(self):
        with self.lock:
            if self.on:
                self._publish()
            self.ticks += 1

    def _publish(self):
        if self.hold:
            if self.commands <= self._hold_commands:     # not answered yet: re-send
                if self.ticks % 10 == 0:
                    self._send(self.k)
                return
            self.hold = False
            self.k += 1
        self._send(self.k)
        self.k += 1

    def _send(self, k):
        stamp_ns = k * PERIOD_NS
        stamp = time_of_ns(stamp_ns)
        if self.clock_pub is not None:
            self.clock_pub.publish(Clock(clock=stamp))
        if self.imu_on:
            m = Imu()
            m.header.stamp = stamp
            m.header.frame_id = topics.IMU_FRAME
            o = m.orientation
            o.x, o.y, o.z, o.w = (float(v) for v in self.xyzw)
            if self.once is not None:
                self.once(m)
                self.once = None
                self.injected_ns = time.time_ns()
            self.imu_pub.publish(m)
        if self.wheels_on:
            j = JointState()
            j.header.stamp = stamp
            j.name = list(topics.WHEEL_NAMES)
            j.position = [0.0] * 3
            j.velocity = [float(self.Omega)] * 3
            self.wheel_pub.publish(j)
        self.last_stamp_ns = stamp_ns

    def inject(self, change):
        """Change the next imu/data with ``change(msg)``; returns once it was published."""
        with self.lock:
            self.once = change
        wait_until(lambda: self.once is None, WAIT_S, period=POLL_S, what='the injected imu')

    def pause(self):
        """Stop publishing everything at once (between two ticks); the last stamp sent, ns."""
        with self.lock:
            self.on = False
            return self.last_stamp_ns

    def resume(self):
        with self.lock:
            self.on = True

    def restart(self, hold=None, imu=True, wheels=True):
        """A restarted source: the stamps start from 0 again (held until answered with
        ``hold``, the default with ``sim``).
        """
        with self.lock:
            self.k = 0
            self.hold = self.sim if hold is None else hold
            self._hold_commands = self.commands
            self.imu_on, self.wheels_on = imu, wheels
            self.on = True


class Graph:
    """The controller process, a probe recording its outputs and a :class:`Feeder`."""

    def __init__(self, name, sim=False, params=None):
        self.sim = sim
        self.probe = Probe(f'fault_probe_{name}')
        p = self.probe
        p.collect(Float64MultiArray, topics.VOLTAGE_CMD, topics.COMMAND_QOS)
        p.collect(Vector3Stamped, topics.VOLTAGE_TELEMETRY, topics.TELEMETRY_QOS)
        p.collect(DiagnosticArray, topics.DIAGNOSTICS, 10)
        if sim:
            p.collect(MultiDOFJointTrajectory, topics.REFERENCE, topics.TELEMETRY_QOS)
        else:            # the estimates, and the sliding surface they adapt with
            p.collect(Vector3Stamped, topics.DISTURBANCE_ESTIMATE, topics.TELEMETRY_QOS)
            p.collect(Vector3Stamped, topics.SLIDING, topics.TELEMETRY_QOS)
            p.collect(Float64MultiArray, topics.INERTIA_ESTIMATE, topics.TELEMETRY_QOS)
        self.feeder = Feeder(p, sim=sim)
        all_params = {'auto_arm': 'true', 'use_sim_time': 'true' if sim else 'false'}
        all_params.update(params or {})
        self.params = all_params
        self.period = 1.0 / float(all_params.get('control_rate_hz', 1.0 / PERIOD))
        self.ctl = NodeProcess(CONTROLLER, params_file=os.path.join(CONFIG, 'controller.yaml'),
                               params=all_params)

    def start(self):
        """Wait for the first command, then for an armed controller commanding volts."""
        wait_until(lambda: self.probe.messages(topics.VOLTAGE_CMD) or not self.ctl.alive(),
                   STARTUP_S, period=POLL_S, what='a first command')
        assert self.ctl.alive(), self.ctl.wait(5.0)
        self.ready()
        return self

    def close(self):
        """Stop the controller (SIGINT); (exit code, stderr)."""
        try:
            code, _, err = self.ctl.stop(timeout=30.0)
        finally:
            self.probe.close()
        return code, err

    # --- records -------------------------------------------------------------------------
    def _since(self, topic, since):
        return [(r, m) for r, m in self.probe.messages(topic) if since is None or r > since]

    def commands(self, since=None):
        """Whether each wheels/voltage_cmd had volts, in the order sent (received after
        ``since``, probe monotonic time).
        """
        return [any(m.data) for _, m in self._since(topics.VOLTAGE_CMD, since)]

    def command_data(self, since=None):
        return [list(m.data) for _, m in self._since(topics.VOLTAGE_CMD, since)]

    def periods(self, after_ns=None, since=None):
        """(stamp ns, volts?) of each control period on controller/voltage, in the order sent,
        stamped after ``after_ns`` and received after ``since``.
        """
        out = []
        for _, m in self._since(topics.VOLTAGE_TELEMETRY, since):
            st = ns_of(m.header.stamp)
            if after_ns is None or st > after_ns:
                out.append((st, any((m.vector.x, m.vector.y, m.vector.z))))
        return out

    def stamped(self, topic, since=None):
        """{stamp ns: (x, y, z)} of a Vector3Stamped topic."""
        return {ns_of(m.header.stamp): (m.vector.x, m.vector.y, m.vector.z)
                for _, m in self._since(topic, since)}

    def diagnostics(self, since=None):
        """(receive time, DiagnosticArray) of the arrays holding the controller's status."""
        return [(r, m) for r, m in self._since(topics.DIAGNOSTICS, since)
                if any(s.name == NODE for s in m.status)]

    def statuses(self, since=None):
        """Status(recv, stamp ns, level, message, keys, values) of the controller's
        /diagnostics, in the order received (one writer: the order published).
        """
        out = []
        for r, m in self.diagnostics(since):
            for s in m.status:
                if s.name == NODE:
                    out.append(Status(r, ns_of(m.header.stamp), s.level, s.message,
                                      [kv.key for kv in s.values],
                                      {kv.key: kv.value for kv in s.values}))
        return out

    def last_status(self):
        st = self.statuses(time.monotonic() - 30.0) or self.statuses()
        return st[-1] if st else None

    def wait_status(self, predicate, since, what):
        """The first status received after ``since`` that satisfies ``predicate`` (waited
        for).
        """
        def find():
            return [s for s in self.statuses(since) if predicate(s)]
        return wait_until(find, WAIT_S, period=POLL_S, what=what)[0]

    def next_status(self, since):
        """The first status received after ``since`` (the 1 Hz one at the latest)."""
        return self.wait_status(lambda s: True, since, 'a status on /diagnostics')

    def wait_periods(self, after_ns, n=SETTLE, since=None):
        """Wait until ``n`` control periods stamped after ``after_ns`` arrived; returns them."""
        return wait_until(lambda: (p := self.periods(after_ns, since)) and len(p) >= n and p,
                          WAIT_S, period=POLL_S, what=f'{n} control periods')

    def wait_commands(self, since, n=SETTLE):
        return wait_until(lambda: (c := self.commands(since)) and len(c) >= n and c, WAIT_S,
                          period=POLL_S, what=f'{n} commands')

    # --- services ------------------------------------------------------------------------
    def arm(self, on=True):
        return self.probe.call(SetBool, topics.ARM_SERVICE, SetBool.Request(data=on))

    def reset_estop(self):
        return self.probe.call(Trigger, f'/{NODE}/reset_estop', Trigger.Request())

    def rearm_and_resume(self):
        """Arming succeeds and commands with volts follow (polled: good inputs may still be on
        their way, and a stall of the feeder may fault the controller again). The response.
        """
        def resumed():
            t = time.monotonic()
            r = self.arm()
            return r.success and wait_for(lambda: any(self.commands(t)),
                                          3.0 + 2 * self.period) and r
        return wait_until(resumed, WAIT_S, period=0.2, what='re-arm and resume')

    def ready(self):
        """Armed and commanding volts now (re-armed if a stall of the feeder faulted it)."""
        t = time.monotonic()
        n = 5 if self.period <= 2 * PERIOD else 2
        if not (wait_for(lambda: len(self.commands(t)) >= n, 5.0 + n * self.period,
                         period_s=POLL_S)
                and all(self.commands(t)) and self.last_status() is not None
                and self.last_status().values['state'] == 'armed'):
            self.rearm_and_resume()


class Status:
    """One controller status on /diagnostics."""

    def __init__(self, recv, stamp_ns, level, message, keys, values):
        self.recv, self.stamp_ns, self.level, self.message = recv, stamp_ns, level, message
        self.keys, self.values = keys, values

    @property
    def state(self):
        return self.values.get('state')

    def count(self, key):
        return int(self.values[key])

    def __repr__(self):
        return f'Status({self.message!r}, stamp {self.stamp_ns})'


def ordered_zero_after_volts(flags):
    """True if ``flags`` (volts? in the order sent) is commands with volts (none or more),
    then only 0 V (at least one).
    """
    if not flags or flags[-1]:
        return False
    first_zero = flags.index(False)
    return not any(flags[first_zero:])


def finite_commands(data):
    """Every command is 3 finite volts within the 40 V limit."""
    return all(len(c) == 3 and all(math.isfinite(v) and abs(v) <= 40.0 for v in c)
               for c in data)
