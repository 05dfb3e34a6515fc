"""The plant node as a separate process over a real ROS graph (rclpy + Fast DDS).

The node runs as ``python -m sim_plant.nodes.plant_node --ros-args --params-file
config/sim_plant.yaml -p ...`` (inheriting the isolated ROS domain of conftest.py); a peer
node in this process plays a tiny controller: it answers every new /clock stamp with one voltage
command (lockstep), or streams commands on a wall timer (realtime), and records every topic.
Every wait polls with a deadline (robust on a loaded 2-core machine).
"""
import math
import threading
import time

import numpy as np
import pytest
import yaml

from testbed_common import quaternion as Q
from testbed_common.nodes import topics
from testbed_common.testing.ros_helpers import OutputNode, PeerNode, wait_for
from sim_plant import plant_schema
from sim_plant.plant import Plant
from sim_plant.sensors import DEG
from testbed_common.testing.paths import CONFIG  # noqa: I100

pytestmark = pytest.mark.ros

PARAMS = CONFIG / 'sim_plant.yaml'
STARTUP_S = 120.0           # rclpy import + bootstrap re-exec + discovery on a loaded machine
REACT_S = 30.0              # waits for a reaction that takes a few periods (however slow)
STOP_S = 60.0               # a clean shutdown (SIGINT) on a loaded machine, then SIGKILL
PERIOD_NS = 10_000_000
IDEAL = ('sensors.noise:=false', 'sensors.encoder_quantisation:=false')


def ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def lockstep_voltage(k):
    """The peer's command for the state at t_k (beyond e_max at times: the plant clips)."""
    return [45.0 * math.sin(0.3 * k), 20.0, -30.0 * math.cos(0.2 * k)]


def flat_yaml():
    def flatten(d, prefix=''):
        out = {}
        for k, v in d.items():
            out.update(flatten(v, f'{prefix}{k}.') if isinstance(v, dict)
                       else {f'{prefix}{k}': v})
        return out
    return flatten(yaml.safe_load(PARAMS.read_text())['/**/sim_plant']['ros__parameters'])


class Peer(PeerNode):
    """In-process rclpy node: a tiny controller and a recorder of every plant topic."""

    def __init__(self, respond=False):
        from rclpy.qos import QoSProfile
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Imu, JointState, MagneticField
        from std_msgs.msg import Bool, Float64MultiArray
        super().__init__('sim_plant_test_peer')
        self.Bool, self.Float64MultiArray = Bool, Float64MultiArray
        self.lock = threading.Lock()
        self.msgs = {name: [] for name in ('truth', 'wheels', 'raw', 'mag', 'data', 'clock',
                                           'diag')}
        self.wall = {name: [] for name in self.msgs}
        self.respond = respond
        self.answered = set()
        self.sent = []
        n = self.node
        n.create_subscription(Odometry, topics.GROUND_TRUTH, self._rec('truth'),
                              topics.TELEMETRY_QOS)
        n.create_subscription(JointState, topics.WHEELS_STATE, self._rec('wheels'),
                              topics.SENSOR_QOS)
        n.create_subscription(Imu, topics.IMU_RAW, self._rec('raw'), topics.SENSOR_QOS)
        n.create_subscription(MagneticField, topics.IMU_MAG, self._rec('mag'),
                              topics.SENSOR_QOS)
        n.create_subscription(Imu, topics.IMU_DATA, self._rec('data'), topics.SENSOR_QOS)
        n.create_subscription(Clock, '/clock', self._on_clock, QoSProfile(depth=100))
        n.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._rec('diag'),
                              QoSProfile(depth=50))
        self.pub_cmd = n.create_publisher(Float64MultiArray, topics.VOLTAGE_CMD,
                                          topics.COMMAND_QOS)
        self.pub_estop = n.create_publisher(Bool, topics.ESTOP, topics.ESTOP_QOS)
        self.start()

    def _rec(self, name):
        def cb(msg):
            with self.lock:
                self.msgs[name].append(msg)
                self.wall[name].append(time.monotonic())
        return cb

    def _on_clock(self, msg):
        self._rec('clock')(msg)
        if self.respond:
            self.answer(ns(msg.clock))

    def answer(self, stamp_ns):
        """Send the command for the state at ``stamp_ns`` once (duplicates: t0 resends)."""
        with self.lock:
            if stamp_ns in self.answered:
                return
            self.answered.add(stamp_ns)
            k = stamp_ns // PERIOD_NS
            self.sent.append(k)
        self.send(lockstep_voltage(k))

    def send(self, volts):
        msg = self.Float64MultiArray()
        msg.data = [float(v) for v in volts]
        self.pub_cmd.publish(msg)

    def estop(self, active):
        self.pub_estop.publish(self.Bool(data=bool(active)))

    def reset_estop(self, timeout_s=30.0):
        """Call /sim_plant/reset_estop until it succeeds (refused within 1 s of a true)."""
        from std_srvs.srv import Trigger
        client = self.node.create_client(Trigger, '/sim_plant/reset_estop')
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if client.wait_for_service(timeout_sec=1.0):
                fut = client.call_async(Trigger.Request())
                while not fut.done() and time.monotonic() < deadline:
                    time.sleep(0.01)
                if fut.done() and fut.result().success:
                    return fut.result()
            time.sleep(0.3)
        raise AssertionError('/sim_plant/reset_estop never succeeded')

    def get(self, name):
        with self.lock:
            return list(self.msgs[name])

    def stamps(self, name):
        return [ns(m.clock) if name == 'clock' else ns(m.header.stamp) for m in self.get(name)]

    def diag_values(self):
        """Values of the plant's latest /diagnostics status ({} if none yet)."""
        for arr in reversed(self.get('diag')):
            for st in arr.status:
                if 'simulated plant' in st.name:
                    out = {kv.key: kv.value for kv in st.values}
                    out['_message'] = st.message
                    return out
        return {}


@pytest.fixture
def peer():
    p = Peer()
    yield p
    p.close()


def run_plant(*params, params_file=PARAMS):
    """The plant node in a child process, its output collected as it runs."""
    return OutputNode('sim_plant.nodes.plant_node', *params, params_file=params_file)


def test_lockstep_steps_once_per_command_and_equals_the_in_process_plant(peer):
    plant = run_plant(*IDEAL, 'duration_s:=0.5')
    try:
        # (1)+(3): the t0 state, re-published every 0.5 s while no command arrives
        assert wait_for(lambda: peer.stamps('truth').count(0) >= 2, STARTUP_S), plant.output
        assert set(peer.stamps('truth')) == {0} and set(peer.stamps('clock')) == {0}
        peer.respond = True
        peer.answer(0)
        n = 50                                   # duration_s 0.5 at 100 Hz
        # (the last state on each reliable topic: they are separate streams, either may lag)
        assert wait_for(lambda: n * PERIOD_NS in peer.stamps('clock') and
                        n * PERIOD_NS in peer.stamps('truth'), 60.0), plant.output
        assert wait_for(lambda: peer.diag_values().get('finished') == 'true', REACT_S)
        # the peer's answer to t_50 has reached the plant, which ignored it
        assert wait_for(lambda: peer.diag_values().get('ignored_finished') == '1', REACT_S)
        time.sleep(0.7)            # nothing more may come (slow: less time to see it, not a fail)
        truth = peer.get('truth')
        stamps = [ns(m.header.stamp) for m in truth]
        n0 = stamps.count(0)
        assert stamps == [0] * n0 + [k * PERIOD_NS for k in range(1, n + 1)]
        clock = peer.stamps('clock')
        assert clock == [0] * clock.count(0) + [k * PERIOD_NS for k in range(1, n + 1)]
        assert peer.sent == list(range(n + 1))   # the answer to t_50 is ignored
        d = peer.diag_values()
        assert d['steps'] == str(n), d
        assert d['_message'] == 'finished' and d['mode'] == 'lockstep'
        # (4) after the end: further commands are ignored, nothing is published
        for _ in range(2):
            peer.send([1.0, 1.0, 1.0])
        assert wait_for(lambda: peer.diag_values().get('ignored_finished') == '3', REACT_S)
        assert len(peer.get('truth')) == len(truth)

        # the same run in process: identical to the last bit (1e-12 asked)
        cfg = plant_schema.load({**flat_yaml(), 'sensors.noise': False,
                                 'sensors.encoder_quantisation': False})
        ref = Plant(cfg.plant, cfg.initial_state.copy(), period_s=cfg.period_s,
                    substeps=cfg.substeps, disturbance=cfg.disturbance)
        by_stamp = {ns(m.header.stamp): m for m in truth}
        wheels = {ns(m.header.stamp): m for m in peer.get('wheels')}
        data = {ns(m.header.stamp): m for m in peer.get('data')}
        worst = 0.0
        for k in range(n + 1):
            s = ref.state
            m = by_stamp[k * PERIOD_NS]
            o, w = m.pose.pose.orientation, m.twist.twist.angular
            assert (m.header.frame_id, m.child_frame_id) == ('lab', 'base_link')
            got = np.array([o.x, o.y, o.z, o.w, w.x, w.y, w.z])
            want = np.array(list(Q.to_xyzw(s.q)) + list(s.omega))
            worst = max(worst, float(np.max(np.abs(got - want))))
            if k * PERIOD_NS in wheels:
                js = wheels[k * PERIOD_NS]
                assert list(js.name) == list(topics.WHEEL_NAMES)
                assert list(js.velocity) == [float(x) for x in s.Omega]
            if k * PERIOD_NS in data:
                im = data[k * PERIOD_NS]
                assert (im.orientation.x, im.orientation.y, im.orientation.z,
                        im.orientation.w) == Q.to_xyzw(s.q)
                assert (im.angular_velocity.x, im.angular_velocity.y,
                        im.angular_velocity.z) == tuple(float(x) for x in s.omega)
            if k < n:
                ref.step(lockstep_voltage(k))
        assert worst <= 1e-12, worst
        assert len(wheels) > n // 2 and len(data) > n // 2    # best effort: most arrive
    finally:
        rc = plant.stop(STOP_S)
    assert rc == 0, plant.output
    assert 'Traceback' not in plant.output


def test_noise_gives_quantised_sensors_and_rep145_fields(peer):
    plant = run_plant('sensors.seed:=3')
    try:
        assert wait_for(lambda: 0 in peer.stamps('clock'), STARTUP_S), plant.output
        peer.respond = True
        peer.answer(0)
        n = 40
        assert wait_for(lambda: n * PERIOD_NS in peer.stamps('clock'), 60.0), plant.output
        raw = peer.get('raw')
        assert len(raw) > n // 2
        lsb_gyro = 8.75e-3 * DEG                  # L3G4200D at +-250 dps
        lsb_accel = 3.9e-3 * 9.80665              # ADXL345 full resolution
        for m in raw:
            assert m.header.frame_id == 'imu_link' and m.orientation_covariance[0] == -1.0
            g = np.array([m.angular_velocity.x, m.angular_velocity.y,
                          m.angular_velocity.z]) / lsb_gyro
            a = np.array([m.linear_acceleration.x, m.linear_acceleration.y,
                          m.linear_acceleration.z]) / lsb_accel
            np.testing.assert_allclose(g, np.rint(g), atol=1e-9)
            np.testing.assert_allclose(a, np.rint(a), atol=1e-9)
            assert m.angular_velocity_covariance[0] > 0.0
            assert m.angular_velocity_covariance[1] == 0.0
            assert m.linear_acceleration_covariance[8] > 0.0
        # at rest level-ish: about +g on z
        assert 9.0 < raw[0].linear_acceleration.z < 10.5
        count = 2.0 * math.pi / 4096
        for js in peer.get('wheels'):
            c = np.asarray(js.position) / count
            np.testing.assert_allclose(c, np.rint(c), atol=1e-6)
        # 75 Hz output data rate: fewer new readings than IMU samples (t0 + one per period) up
        # to t_n (the plant keeps stepping meanwhile: compare the same stretch of sim time)
        mags = [m for m in peer.get('mag') if ns(m.header.stamp) <= n * PERIOD_NS]
        assert 0 < len(mags) < n + 1
        at_rest = [m.magnetic_field for m in mags if ns(m.header.stamp) == 0]
        if at_rest:                                 # 0 V at t0: the earth field alone
            b = at_rest[0]
            assert 4.0e-5 < math.sqrt(b.x ** 2 + b.y ** 2 + b.z ** 2) < 5.5e-5   # tesla
        assert all(abs(m.magnetic_field.x) < 1e-3 for m in mags)
        # imu/data: orientation of the truth, bias-corrected rate close to the truth
        truth = {ns(m.header.stamp): m for m in peer.get('truth')}
        for im in peer.get('data'):
            t = truth.get(ns(im.header.stamp))
            if t is None:
                continue
            assert im.orientation == t.pose.pose.orientation
            assert abs(im.angular_velocity.x - t.twist.twist.angular.x) < 0.02
    finally:
        peer.respond = False          # (the lockstep loop would keep both busy while stopping)
        rc = plant.stop(STOP_S)
    assert rc == 0, plant.output


def test_realtime_holds_commands_zero_after_timeout_and_estop(peer):
    """Realtime: fresh commands are applied (the wheel speeds up), 0 V once they are older than
    command_timeout_s, while the e-stop is set and while the commands are not numbers (the
    wheel slows down). Each reaction is waited for as a change of the wheel speed, however
    many periods it takes: a slow machine runs fewer periods per second and its command stream
    may stall (a stall past the timeout gives 0 V early, which only makes the 0 V checks
    weaker), but it cannot fail the test. The rate is bench/'s.
    """
    # a timeout long against the stalls a loaded machine gives this test's command stream:
    # a stall past it would give 0 V, and the e-stop and reject checks could pass without them
    plant = run_plant(*IDEAL, 'time_mode:=realtime', 'command_timeout_s:=1.0')
    mode = {'send': None}               # None, 'volts' (20 V each) or 'bytes' (not numbers)
    stop = threading.Event()

    def stream():                       # a command every 20 ms
        while not stop.is_set():
            if mode['send'] == 'volts':
                peer.send([20.0, 20.0, 20.0])
            elif mode['send'] == 'bytes':
                peer.pub_cmd.publish(b'\x00\x01\x00\x00\x05\x00')
            time.sleep(0.02)

    def speeds():
        return [w.velocity[0] for w in peer.get('wheels')]

    def speeds_up(by=3.0):
        """Wait until wheel x is ``by`` rad/s faster than now (20 V: ~0.8 rad/s a period)."""
        base = speeds()[-1]
        assert wait_for(lambda: speeds()[-1] > base + by, REACT_S), (base, speeds()[-1])

    def slows_down(by=0.5):
        """Wait until wheel x is ``by`` rad/s below its fastest since now: only 0 V slows it
        (-0.1 to -0.4 rad/s a period at 50-200 rad/s; 20 V speeds it up at any of these).
        """
        n = len(speeds()) - 1
        assert wait_for(lambda: max(speeds()[n:]) - speeds()[-1] > by, REACT_S), speeds()[n:]

    thread = threading.Thread(target=stream, daemon=True)
    try:
        assert wait_for(lambda: len(peer.get('wheels')) > 10, STARTUP_S), plant.output
        assert abs(speeds()[-1]) < 1.0          # the disturbance alone moves them a little
        thread.start()
        mode['send'] = 'volts'
        assert wait_for(lambda: speeds()[-1] > 10.0, REACT_S), plant.output
        speeds_up()                              # accelerating while commands are fresh
        mode['send'] = None
        slows_down()                  # after command_timeout_s: 0 V, the motor damping
        assert wait_for(lambda: peer.diag_values().get('_message') == 'command timeout: 0 V',
                        REACT_S), peer.diag_values()
        # e-stop: 0 V although commands keep coming, until it is cleared
        mode['send'] = 'volts'
        speeds_up()
        peer.estop(True)
        slows_down()
        assert wait_for(lambda: peer.diag_values().get('estop') == 'latched', REACT_S)
        peer.estop(False)                       # a false alone clears nothing
        assert wait_for(lambda: peer.diag_values().get('estop_input') == 'released', REACT_S)
        slows_down()
        assert peer.diag_values().get('estop') == 'latched'
        peer.reset_estop()                      # the operator's reset
        speeds_up()
        # bytes that are not a Float64MultiArray: rejected and counted, 0 V, node alive
        mode['send'] = 'bytes'
        slows_down()
        assert wait_for(lambda: int(peer.diag_values().get('rejected_not_numbers', 0)) >= 20,
                        REACT_S), peer.diag_values()
        mode['send'] = 'volts'
        speeds_up()
        # the plant's own account: periods ran (the rate they ran at is the benchmark's), some
        # of them at 0 V after the timeout
        assert wait_for(lambda: int(peer.diag_values().get('timeout_periods', 0)) >= 1,
                        REACT_S), peer.diag_values()
        d = peer.diag_values()
        assert d['mode'] == 'realtime' and float(d['achieved_rate_hz']) > 0.0, d
        # stamps: integer multiples of the period, one period per step however late the step
        # ran: the diagnostics stamp the state after `steps` periods with steps x period; on
        # /clock they increase (a reader that fell behind may miss some: it keeps the last 10)
        st = peer.stamps('clock')
        assert len(st) > 10 and all(s % PERIOD_NS == 0 for s in st)
        assert all(b > a for a, b in zip(st, st[1:])), st[:20]
        steps = [(ns(arr.header.stamp), int(kv.value)) for arr in peer.get('diag')
                 for status in arr.status if 'simulated plant' in status.name
                 for kv in status.values if kv.key == 'steps']
        assert steps and all(stamp == k * PERIOD_NS for stamp, k in steps), steps
        assert steps[-1][1] > 10, steps
    finally:
        stop.set()
        if thread.is_alive():
            thread.join(2.0)
        rc = plant.stop(STOP_S)
    assert rc == 0, plant.output


def write_params(tmp_path, name, **changes):
    data = yaml.safe_load(PARAMS.read_text())
    prm = data['/**/sim_plant']['ros__parameters']
    for key, value in changes.items():
        node = prm
        *path, last = key.split('__')
        for part in path:
            node = node[part]
        node[last] = value
    path = tmp_path / f'{name}.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def test_bad_parameters_refuse_to_start(tmp_path):
    not_spd = [0.4, 0.0, 0.0, 0.0, -3.3, 0.0, 0.0, 0.0, 3.3]
    cases = [
        (write_params(tmp_path, 'not_spd', plant__J_kg_m2=not_spd),
         'plant.J_kg_m2', 'positive definite'),
        (write_params(tmp_path, 'wrong_type', control_rate_hz='fast'),
         'control_rate_hz', 'must be a number'),
        (write_params(tmp_path, 'bad_mode', time_mode='warp'), 'time_mode', 'warp'),
        (write_params(tmp_path, 'imu_rate', sensors__imu_rate_hz=150.0),
         'sensors.imu_rate_hz', 'integer multiple'),
    ]
    procs = [(run_plant(params_file=path), path, name, text) for path, name, text in cases]
    for proc, path, name, text in procs:
        try:
            rc = proc.wait(STARTUP_S)
        finally:
            proc.stop()
        err = ''.join(proc.err)
        assert rc == 2, proc.output
        assert f'{path}: {name}: ' in err and text in err, err   # file, key and rule
        assert 'Traceback' not in proc.output


def test_descriptors_ranges_read_only_and_runtime_timeout():
    """In process: descriptors after validation, read-only physics, command_timeout_s live."""
    import rclpy
    from rclpy.parameter import Parameter
    from sim_plant.nodes.plant_node import PlantNode
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    try:
        node = PlantNode(context=ctx, parameter_overrides=[
            Parameter('sensors.noise', value=False), Parameter('plant.e_max_V', value=24)])
        try:
            assert node.cfg.plant.e_max == 24.0 and node.cfg.noise is False
            d = node.describe_parameter('plant.e_max_V')
            assert d.read_only and d.description and d.additional_constraints.endswith('<= 40')
            assert node.describe_parameter('substeps').integer_range[0].from_value == 1
            assert node.describe_parameter('plant.J_kg_m2').additional_constraints
            res = node.set_parameters([Parameter('plant.e_max_V', value=30.0)])[0]
            assert not res.successful
            res = node.set_parameters([Parameter('command_timeout_s', value=0.25)])[0]
            assert res.successful and node.rt.command_timeout_s == 0.25
            res = node.set_parameters([Parameter('command_timeout_s', value='long')])[0]
            assert not res.successful and 'command_timeout_s' in res.reason
            assert node.rt.command_timeout_s == 0.25
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
