"""Run-time parameter changes on the real controller node (``ros2 param set``'s service): every
settable parameter's valid change shows in what the controller sends, an invalid one is refused
with its rule, every read-only one is refused, nothing is accepted and ignored.

The controller runs in simulated time (``use_sim_time``), driven instant by instant by this
test: /clock, wheels/state, imu/data for instant k, then wait for the controller's stamped copy
of the command (``controller/voltage``) of that instant. So the commands are a deterministic
function of the inputs and of the parameter changes, and a change made between instants k and
k + 1 takes effect at k + 1 ("the next control period").

The reference is the pure core (the same ControllerRuntime and ControllerInputs built from the
same parameters) fed the same inputs, with the change applied at the same instant; a second
copy without the change shows that the change made a difference (so the test can fail).
Parameters whose effect is a fault (a limit lowered below what the inputs show) are checked
the same way, then restored and the controller re-armed; the timeouts and the decimation,
whose effect depends on timers, are checked on the behaviour (0 V and the named fault; the
telemetry rate) at the end.
"""
import copy
import math
import os
import time

import numpy as np
import pytest
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from testbed_common import quaternion as Q
from attitude_control.input_handling import ControllerInputs
from attitude_control.controller_schema import (bounds_of, build_runtime, parameter_values,
                                                run_time_change, runtime_config, SCHEMA,
                                                unused_by_law)
from attitude_control.laws import make_controller
from testbed_common.nodes import topics
from testbed_bringup.node_parameters_from_scenario import read_params_file
from testbed_common.testing.ros_helpers import CONFIG, NodeProcess, Probe, wait_until

CONTROLLER = 'attitude_control.nodes.controller_node'
NODE = '/attitude_controller'
OVERRIDES = {'use_sim_time': True, 'auto_arm': True, 'trajectory.type': 'hold',
             'realtime_priority': 0, 'input_timeout_s': 0.5, 'steady_timeout_s': 30.0,
             'controller.e_max_V': 30.0}      # (the drivers' limit at start: 30 V)
T0_NS, PERIOD_NS = 1_000_000_000, 10_000_000
CLOCK_LEAD_NS = 50_000_000          # /clock runs 50 ms ahead of the input stamps (transport)
WINDOW = 25                         # instants compared after each change
WAIT_S = 60.0
OMEGA = [0.001, -0.0008, 0.0005]
WHEELS = [10.0, -5.0, 3.0]
NORM = 1.0 + 2e-4                   # the orientation is sent slightly off unit norm

# settable parameter -> (valid new value, [values that must be refused]); a value of None in
# the refused list means 'generated from the rule'
LAW_CHANGES = [
    ('controller.lambda_per_s', 1.5),
    ('controller.K_N_m_s_per_rad', [6.0, 7.0, 9.0]),
    ('controller.P_N_m', [0.3, 0.1, 0.25]),
    ('controller.phi_rad_s', 0.01),
    ('controller.Gamma_gain', 6.0e5),
    ('controller.Gamma_weights', [2.0, 0.02, 0.01, 1.0, 0.05, 0.5]),
    ('controller.Gamma1_per_s', [10.0, 12.0, 14.0]),
    ('controller.e_max_V', 1.0),
    ('controller.freeze_on_saturation', False),     # (saturated at 1 V: adaptation resumes)
    ('controller.s_gate_rad_s', 1e-7),              # (adaptation stops)
]
FAULT_CHANGES = [          # a limit below what the inputs show: fault, 0 V; then restored
    ('wheel_speed_limit_rad_s', 5.0, 'wheel x'),
    ('limits.Omega_max_rad_s', 5.0, 'exceeds the plausible'),
    ('limits.omega_max_rad_s', 0.0005, 'exceeds the plausible'),
    ('quaternion_norm_tolerance', 1e-4, 'not a unit quaternion'),
]


def instant(k):
    """(stamp ns, orientation xyzw, rates, wheel speeds) of instant k."""
    q = Q.from_euler_321(0.002 + 2e-5 * k, -0.0015, 0.001)
    x, y, z, w = Q.to_xyzw(q)
    return T0_NS + k * PERIOD_NS, [NORM * v for v in (x, y, z, w)], list(OMEGA), list(WHEELS)


class Reference:
    """The pure core the node wraps, fed as the node is fed."""

    def __init__(self, values):
        self.values = dict(values)
        self.e_max0 = values['controller.e_max_V']
        self.rt, self.cfg = build_runtime(values)
        self.inputs = ControllerInputs(self.rt, values['imu_frame_ids'],
                                       values['quaternion_norm_tolerance'], topics.WHEEL_NAMES,
                                       bounds_of(values))

    def step(self, k):
        t_ns, xyzw, omega, Omega = instant(k)
        t = t_ns * 1e-9
        self.inputs.wheels(t, list(topics.WHEEL_NAMES), Omega, t)
        self.inputs.imu(t, 'imu_link', xyzw, omega, t)
        action, ts = self.inputs.sim_action()
        assert action == 'step'
        self.inputs.ticked(ts)
        r = self.rt.step(ts)
        J = r.J_hat                        # the estimate this step used (as telemetered)
        self.J_used = [J[0, 0], J[0, 1], J[0, 2], J[1, 1], J[1, 2], J[2, 2]]
        return [float(v) for v in r.e_a]

    def change(self, changes):
        values, cfg = run_time_change(self.values, changes, self.e_max0)
        law = make_controller(cfg) if any(n.startswith('controller.') for n in changes) \
            else self.rt.law
        self.rt.replace_law(law, runtime_config(values, cfg.gains.lam))
        self.inputs.bounds = bounds_of(values)
        self.inputs.norm_tolerance = values['quaternion_norm_tolerance']
        self.values = values

    def J_hat(self):
        J = self.rt.law.estimators.J_hat
        return [J[0, 0], J[0, 1], J[0, 2], J[1, 1], J[1, 2], J[2, 2]]


class Driver:
    """The test's side of the graph: publishes each instant, collects the controller."""

    def __init__(self):
        self.probe = p = Probe('runtime_parameters_test')
        p.collect(Vector3Stamped, topics.VOLTAGE_TELEMETRY, topics.TELEMETRY_QOS)
        p.collect(Float64MultiArray, topics.VOLTAGE_CMD, topics.COMMAND_QOS)
        p.collect(Float64MultiArray, topics.INERTIA_ESTIMATE, topics.TELEMETRY_QOS)
        p.collect(DiagnosticArray, topics.DIAGNOSTICS, 50)
        n = p.node
        self.clock = n.create_publisher(Clock, '/clock', QoSProfile(depth=10))
        self.imu = n.create_publisher(Imu, topics.IMU_DATA, topics.SENSOR_QOS)
        self.wheels = n.create_publisher(JointState, topics.WHEELS_STATE, topics.SENSOR_QOS)
        self.k = -1

    def publish(self, k):
        t_ns, xyzw, omega, Omega = instant(k)
        c = Clock()
        c.clock.sec, c.clock.nanosec = divmod(t_ns + CLOCK_LEAD_NS, 1_000_000_000)
        self.clock.publish(c)
        stamp = Clock().clock
        stamp.sec, stamp.nanosec = divmod(t_ns, 1_000_000_000)
        j = JointState()
        j.header.stamp = stamp
        j.name = list(topics.WHEEL_NAMES)
        j.position = [0.0] * 3
        j.velocity = Omega
        self.wheels.publish(j)
        m = Imu()
        m.header.stamp = stamp
        m.header.frame_id = 'imu_link'
        m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w = xyzw
        m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = omega
        self.imu.publish(m)

    def voltages(self):
        """{stamp ns: [V_x, V_y, V_z]} of controller/voltage."""
        out = {}
        for _, m in self.probe.messages(topics.VOLTAGE_TELEMETRY):
            s = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            out[s] = [m.vector.x, m.vector.y, m.vector.z]
        return out

    def step(self, k):
        """Instant k in, its command out (waited for; inputs re-sent if lost in discovery).
        Only a command stamped k that arrives after the inputs counts: a fault's extra 0 V
        command is stamped with the controller's clock, which runs ahead of the inputs.
        """
        t_ns = instant(k)[0]
        n0 = len(self.probe.messages(topics.VOLTAGE_TELEMETRY))

        def answer():
            for _, m in self.probe.messages(topics.VOLTAGE_TELEMETRY)[n0:]:
                if m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec == t_ns:
                    return [m.vector.x, m.vector.y, m.vector.z]
            return None

        def done():
            if answer() is not None:
                return True
            self.publish(k)          # best effort: a lost sample is sent again (same stamp)
            return False
        wait_until(done, WAIT_S, period=0.05, what=f'the command of instant {k}')
        self.k = k
        return answer()

    def status(self):
        for _, arr in reversed(self.probe.messages(topics.DIAGNOSTICS)):
            for st in arr.status:
                if st.name == 'attitude_controller':
                    return st.message, {kv.key: kv.value for kv in st.values}
        return '', {}

    def set(self, **changes):
        """SetParametersAtomically (what ``ros2 param set`` calls for one parameter)."""
        req = SetParametersAtomically.Request()
        req.parameters = [Parameter(n.replace('__', '.'), value=v).to_parameter_msg()
                          for n, v in changes.items()]
        return self.probe.call(SetParametersAtomically, f'{NODE}/set_parameters_atomically',
                               req).result

    def arm(self):
        return self.probe.call(SetBool, topics.ARM_SERVICE, SetBool.Request(data=True))


def values_of_node():
    given = read_params_file(os.path.join(CONFIG, 'controller.yaml'), 'attitude_controller')
    given.update(OVERRIDES)
    given.pop('use_sim_time')
    return parameter_values(given)


def invalid_values(name):
    """Values that break ``name``'s rule (NaN, beyond each bound, wrong length, wrong type)."""
    p = SCHEMA[name]
    if p.kind == 'bool':
        return ['yes', 1.5]
    if p.kind == 'integer':
        return [p.ge - 1, 2.5]
    scalar = []
    if p.gt is not None:
        scalar.append(p.gt - abs(p.gt) - 1.0)
    if p.ge is not None:
        scalar.append(p.ge - abs(p.ge) - 1.0)
    if p.le is not None:
        scalar.append(p.le * 2.0 + 1.0)
    scalar.append(float('nan'))
    if p.kind == 'double':
        return scalar + ['fast']
    n = p.length or 3
    return [[v] * n for v in scalar] + [[1.0] * (n + 1)]


@pytest.fixture(scope='module')
def graph():
    args = []
    for k, v in OVERRIDES.items():
        args += ['-p', f'{k}:={str(v).lower() if isinstance(v, bool) else v}']
    ctl = NodeProcess(CONTROLLER, *args, params_file=os.path.join(CONFIG, 'controller.yaml'))
    drv = Driver()
    try:
        yield drv, Reference(values_of_node())
    finally:
        code, out, err = ctl.stop(timeout=30.0)
        drv.probe.close()
    assert code == 0, err


def compare(drv, ref, n, other=None):
    """Run n instants; the node's commands equal the reference's bit for bit. Returns
    (whether ``other``, a reference without the change, ever differed; the node's commands).
    """
    differed, got_all = False, []
    for _ in range(n):
        k = drv.k + 1
        got = drv.step(k)
        want = ref.step(k)
        assert got == want, (k, got, want, drv.status()[0], ref.rt.fault)
        if other is not None and other.step(k) != want:
            differed = True
        got_all.append(got)
    return differed, got_all


def test_settable_and_read_only_parameters(graph):
    drv, ref = graph
    compare(drv, ref, WINDOW)
    assert drv.status()[0] == 'armed' or any(any(v) for v in drv.voltages().values())
    # 1. every law parameter: the change shows in the commands from the next instant on
    for name, value in LAW_CHANGES:
        without = copy.deepcopy(ref)
        res = drv.set(**{name: value})
        assert res.successful, (name, res.reason)
        ref.change({name: value})
        differed, _ = compare(drv, ref, WINDOW, without)
        J_node = list(drv.probe.messages(topics.INERTIA_ESTIMATE)[-1][1].data)
        assert J_node == ref.J_used, name
        assert differed or ref.J_hat() != without.J_hat(), f'{name}: the change made no difference'
    # 2. limits lowered below what the inputs show: fault and 0 V from the next instant on
    for name, value, why in FAULT_CHANGES:
        start = ref.values[name]
        without = copy.deepcopy(ref)
        assert drv.set(**{name: value}).successful, name
        ref.change({name: value})
        differed, got = compare(drv, ref, 5, without)
        assert differed and all(not any(v) for v in got), (name, got)
        wait_until(lambda: why in drv.status()[0], WAIT_S, what=f'{name}: fault {why!r}')
        assert drv.set(**{name: start}).successful
        ref.change({name: start})
        compare(drv, ref, 2)
        assert drv.arm().success
        ref.rt.arm(True, instant(drv.k)[0] * 1e-9)
        _, got = compare(drv, ref, 3)
        assert all(any(v) for v in got), f'{name}: not resumed after re-arm'
    # 3. invalid values: refused with the rule; the commands go on as before
    for name in SCHEMA.settable():
        for bad in invalid_values(name):
            res = drv.set(**{name: bad})
            assert not res.successful and name in res.reason, (name, bad, res.reason)
            if not (isinstance(bad, float) and math.isnan(bad)) and not isinstance(bad, str):
                assert 'rule' in res.reason or 'must' in res.reason, (name, bad, res.reason)
    res = drv.set(**{'controller.e_max_V': 35.0})           # above the start-up value
    assert not res.successful and 'may only be lowered' in res.reason, res.reason
    for name in unused_by_law(ref.values):                  # another law's gain: no effect
        res = drv.set(**{name: SCHEMA[name].default})
        assert not res.successful and 'not used by the adaptive_sliding law' in res.reason
    # 4. every read-only parameter: refused, whatever the value (here: its current one)
    for name, p in SCHEMA:
        if p.settable:
            continue
        res = drv.set(**{name: ref.values[name]})
        assert not res.successful and 'read-only' in res.reason, (name, res.reason)
    res = drv.set(use_sim_time=False)
    assert not res.successful, res.reason
    compare(drv, ref, WINDOW)                                # none of it had any effect

    # 5. timeouts and decimation: the behaviour they name
    assert drv.set(input_timeout_s=0.02).successful          # /clock leads the inputs 50 ms

    def stale():               # instants go on: the controller's simulated-time timer looks
        drv.step(drv.k + 1)    # at input ages between them
        return 'stale' in drv.status()[0]
    wait_until(stale, WAIT_S, period=0.05, what='the stale-input fault')
    assert not any(drv.step(drv.k + 1))
    assert drv.set(input_timeout_s=0.5).successful
    drv.step(drv.k + 1)
    armed = drv.arm()
    assert armed.success, armed.message
    assert any(drv.step(drv.k + 1)), drv.status()
    assert drv.set(steady_timeout_s=0.3).successful
    time.sleep(1.5)                                          # nothing arrives: the watchdog
    wait_until(lambda: 'steady clock' in drv.status()[0], WAIT_S, what='the watchdog fault')
    assert not any(drv.step(drv.k + 1))
    assert drv.set(steady_timeout_s=30.0).successful
    armed = drv.arm()
    assert armed.success, armed.message
    assert any(drv.step(drv.k + 1)), drv.status()
    n_cmd = len(drv.probe.messages(topics.VOLTAGE_CMD))
    n_tel = len(drv.probe.messages(topics.VOLTAGE_TELEMETRY))
    assert drv.set(telemetry_decimation=3).successful
    first = drv.k + 1
    for k in range(first, first + 9):                        # commands every instant
        drv.publish(k)
        wait_until(lambda: len(drv.probe.messages(topics.VOLTAGE_CMD)) >= n_cmd + k - first + 1,
                   WAIT_S, what='a command per instant')
    stamps = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
              for _, m in drv.probe.messages(topics.VOLTAGE_TELEMETRY)[n_tel:]]
    wait_until(lambda: len(drv.probe.messages(topics.VOLTAGE_TELEMETRY)) >= n_tel + 3, WAIT_S,
               what='three telemetry messages')
    stamps = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
              for _, m in drv.probe.messages(topics.VOLTAGE_TELEMETRY)[n_tel:]]
    assert len(stamps) == 3 and np.all(np.diff(stamps) == 3 * PERIOD_NS), stamps
