"""ROS 2 node ``sim_plant``: the simulated testbed on the topic contract (docs/interfaces.md).

Thin wrapper: the physics is :class:`sim_plant.plant.Plant`, the stepping protocol, command
hold/timeout, e-stop and sensor sampling are :class:`sim_plant.sim_runtime.SimRuntime`, the
parameters are validated by :mod:`sim_plant.ros_params`, the messages are built by
:mod:`sim_plant.nodes.conversions`.

Topics (relative names from ``attitude_control.nodes.topics``):

* publishes ``imu/data_raw``, ``imu/mag`` (new readings only), ``wheels/state``, ``imu/data``
  (truth, optional) with sensor-data QoS; ``attitude/ground_truth`` (reliable); ``/clock``
  (reliable, keep last 10) and ``/diagnostics`` (~1 Hz wall and at once on a state change);
* subscribes ``wheels/voltage_cmd`` (reliable) and ``estop`` (reliable, transient local).

Every stamp is the simulated time t0 + k T in integer nanoseconds (t0 = 0); the plant owns the
clock and never uses ``use_sim_time``. Per control instant the sensor topics and the ground
truth are published first, then ``/clock``.

Time modes (parameter ``time_mode``):

* ``lockstep``: once ``wheels/voltage_cmd`` has a publisher and ``imu/data`` or
  ``wheels/state`` a subscriber, wait ``lockstep.start_grace_s`` (wall) and publish the state
  at t0; re-publish that same state every ``lockstep.resend_period_s`` until the first command
  arrives; every command then advances exactly one period and publishes the state at t_{k+1};
  at ``duration_s`` stop stepping, report finished on /diagnostics, ignore further commands.
* ``realtime``: a steady-clock timer at ``control_rate_hz`` steps with the last command
  (zero-order hold) and applies 0 V once it is older than ``command_timeout_s``.

Run: ``plant --ros-args --params-file config/sim_plant.yaml`` (or
``python -m sim_plant.nodes.plant_node ...``). A bad parameter stops the node at start with
one error naming it and exit code 2.
"""
import sys
import time

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.qos import QoSProfile
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu, JointState, MagneticField
from std_msgs.msg import Bool, Float64MultiArray

from attitude_control import cdr_fields
from attitude_control.nodes import topics
from attitude_control.nodes.runner import run_node
from attitude_control.validation import ConfigError
from sim_plant import ros_params
from sim_plant.sim_runtime import SimRuntime
from . import conversions as conv

NODE_NAME = 'sim_plant'
#: Overrides with these prefixes must be plant parameters (a typo must not fall back silently).
OWN_PREFIXES = ('plant.', 'initial.', 'disturbance.', 'sensors.', 'lockstep.')
CLOCK_QOS = QoSProfile(depth=10)          # reliable: reaches best-effort TimeSource readers too
LOCKSTEP_POLL_S = 0.02


def _descriptor(name, p, final):
    extra = {}
    if final and p.lo is not None and p.kind == 'double':
        extra['floating_point_range'] = [FloatingPointRange(
            from_value=float(p.lo), to_value=float(p.hi), step=0.0)]
    elif final and p.lo is not None and p.kind == 'integer':
        extra['integer_range'] = [IntegerRange(from_value=int(p.lo), to_value=int(p.hi),
                                               step=1)]
    # dynamic typing: the checks (and the messages naming the parameter) are ros_params'
    return ParameterDescriptor(name=name, description=p.description, dynamic_typing=True,
                               additional_constraints=p.constraints,
                               read_only=final and p.read_only, **extra)


class PlantNode(Node):
    """The simulated plant (see the module docstring)."""

    def __init__(self, **kwargs):
        """Declare and validate the parameters (ConfigError on a bad one), create the topics."""
        super().__init__(NODE_NAME, **kwargs)
        self.cfg = self._load_parameters()
        self.rt = SimRuntime(self.cfg)
        cfg = self.cfg
        sens = self.rt.sensors
        self.msgs = conv.Outgoing(sens.orientation_var, sens.imu_data_gyro_var, sens.gyro_var,
                                  sens.accel_var, sens.mag_var)
        # Lockstep: every per-period topic reliable keep-all (topics.LOCKSTEP_QOS), so no
        # reader (controller, estimator, monitor, recorder) loses a period; a reader that falls
        # behind holds the plant back (topics.publish_held). Best-effort readers still match.
        lockstep = cfg.time_mode == 'lockstep'
        sensor_qos = topics.LOCKSTEP_QOS if lockstep else topics.SENSOR_QOS
        self._send = topics.publish_held if lockstep else topics.publish_now
        self.pub_raw = self.create_publisher(Imu, topics.IMU_RAW, sensor_qos)
        self.pub_mag = self.create_publisher(MagneticField, topics.IMU_MAG, sensor_qos)
        self.pub_wheels = self.create_publisher(JointState, topics.WHEELS_STATE, sensor_qos)
        self.pub_imu_data = (self.create_publisher(Imu, topics.IMU_DATA, sensor_qos)
                             if cfg.publish_imu_data else None)
        self.pub_truth = self.create_publisher(
            Odometry, topics.GROUND_TRUTH, topics.LOCKSTEP_QOS if lockstep else
            topics.TELEMETRY_QOS)
        self.pub_clock = (self.create_publisher(ClockMsg, '/clock', topics.LOCKSTEP_QOS
                                                if lockstep else CLOCK_QOS)
                          if cfg.publish_clock else None)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        self.sub_cmd = self.create_subscription(Float64MultiArray, topics.VOLTAGE_CMD,
                                                self._on_command, topics.COMMAND_QOS, raw=True)
        self.create_subscription(Bool, topics.ESTOP, self._on_estop, topics.ESTOP_QOS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if cfg.time_mode == 'lockstep':
            self.create_timer(LOCKSTEP_POLL_S, self._on_lockstep_poll, clock=steady)
        else:
            self.create_timer(cfg.period_s, self._on_realtime_tick, clock=steady)
        self.create_timer(cfg.diagnostics_period_s, self._publish_diagnostics, clock=steady)
        self.add_on_set_parameters_callback(self._on_set)
        self._stamp_ns = 0
        self._state_text = None
        self.hardware_id = f'simulated testbed ({cfg.time_mode}, {cfg.control_rate_hz:g} Hz)'
        if self.get_parameter('use_sim_time').value:
            self.get_logger().warning('use_sim_time is true, but the plant owns the clock: it '
                                      'stamps with its simulated time and runs its timers on '
                                      'the steady clock regardless')
        self.get_logger().info(
            f'{cfg.time_mode} at {cfg.control_rate_hz:g} Hz, {cfg.substeps} RK4 sub-steps, '
            f'IMU {cfg.imu_per_period}x per period, noise {"on" if cfg.noise else "off"} '
            f'(seed {cfg.seed}), duration {cfg.duration_s:g} s (0: forever)')

    # ------------------------------------------------------------------ parameters
    def _load_parameters(self):
        """Declare everything, validate with ros_params.load, then lock the descriptors."""
        overrides = getattr(self, '_parameter_overrides', {}) or {}
        for name in sorted(overrides):
            if name not in ros_params.PARAMETERS and name != 'use_sim_time':
                if name.startswith(OWN_PREFIXES) or '.' not in name:
                    raise ConfigError(f'{ros_params.SOURCE}: {name}: unknown parameter of '
                                      f'the plant node (see config/sim_plant.yaml)')
                self.get_logger().warning(f'ignoring unknown parameter {name}')
        values = {}
        for name, p in ros_params.PARAMETERS.items():
            try:
                self.declare_parameter(name, p.default, _descriptor(name, p, final=False))
            except ParameterException as exc:
                raise ConfigError(f'{ros_params.SOURCE}: {name}: {exc}') from None
            values[name] = conv.parameter_value(self.get_parameter(name).value)
        cfg = ros_params.load(values)
        for name, p in ros_params.PARAMETERS.items():
            try:
                self.set_descriptor(name, _descriptor(name, p, final=True))
            except ParameterException as exc:
                raise ConfigError(f'{ros_params.SOURCE}: {name}: {exc}') from None
        return cfg

    def _on_set(self, params):
        for prm in params:
            if prm.name == 'command_timeout_s':
                try:
                    self.rt.command_timeout_s = ros_params.check_command_timeout(
                        conv.parameter_value(prm.value))
                except ConfigError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ inputs
    def _on_command(self, raw):
        """wheels/voltage_cmd, serialized (its data read by cdr_fields)."""
        try:
            data = cdr_fields.float64_array_data(raw)
        except cdr_fields.CdrError as exc:
            data, problem = None, f'undecodable message: {exc}'
        else:
            problem = f'got {len(data)} values'
        res = self.rt.command(data, time.monotonic())
        if res.cause is not None:
            self.get_logger().warning(
                f'rejected wheels/voltage_cmd ({res.cause}: need exactly 3 finite volts, '
                f'{problem}); holding 0 V [{sum(self.rt.rejected.values())} rejected so far]',
                throttle_duration_sec=1.0)
        if res.ignored == 'before_start':
            self.get_logger().warning('wheels/voltage_cmd before the t0 state: ignored',
                                      throttle_duration_sec=1.0)
        if res.snapshot is not None:
            self._publish(res.snapshot)
            if self.rt.finished:
                self.get_logger().info(f'finished: {self.rt.k} periods, simulated time '
                                       f'{self.rt.t_s:.6g} s; further commands are ignored')
                self._publish_diagnostics()

    def _on_estop(self, msg):
        if self.rt.set_estop(msg.data):
            self.get_logger().warning('e-stop ACTIVE: the plant applies 0 V' if msg.data
                                      else 'e-stop cleared')
            self._publish_diagnostics()

    # ------------------------------------------------------------------ time modes
    def _graph_ready(self):
        sensors_read = (self.pub_wheels.get_subscription_count() >= 1
                        or self.count_subscribers(self.pub_imu_data.topic_name
                                                  if self.pub_imu_data is not None
                                                  else topics.IMU_DATA) >= 1)
        extra = all(self._has_subscriber(t) for t in self.cfg.wait_for_subscribers)
        # the command reader's matched count, not the graph's: a command sent before this
        # reader matched the controller's writer would be lost
        return (sensors_read and extra and self.sub_cmd.get_publisher_count() >= 1
                and self._writers_matched())

    def _writers_matched(self):
        """Lockstep: every reader the graph lists on the plant's topics is matched to the plant's
        writer (the graph learns of a reader before the writer has matched it, and a volatile
        writer never sends a sample published before the match: t0 would be lost to it)."""
        if self.cfg.time_mode != 'lockstep':
            return True
        return all(pub.get_subscription_count() >= self.count_subscribers(pub.topic_name)
                   for pub in (self.pub_truth, self.pub_wheels, self.pub_raw, self.pub_mag,
                               self.pub_clock, self.pub_imu_data) if pub is not None)

    def _has_subscriber(self, topic):
        """A subscriber is matched on ``topic``: for the plant's own topics the DataWriter's
        matched count (the graph cache can list a reader before the writer has matched it)."""
        for pub in (self.pub_truth, self.pub_wheels, self.pub_raw, self.pub_mag, self.pub_clock,
                    self.pub_imu_data):
            if pub is not None and pub.topic_name.lstrip('/') == (
                    self.resolve_topic_name(topic).lstrip('/')):
                return pub.get_subscription_count() >= 1
        return self.count_subscribers(topic) >= 1

    def _on_lockstep_poll(self):
        was_started = self.rt.started
        ready = was_started or self._graph_ready()      # graph queries only until t0
        snap = self.rt.lockstep_poll(time.monotonic(), ready)
        if snap is not None:
            if not was_started:
                self.get_logger().info('graph ready: published the state at t0; stepping one '
                                       'period per wheels/voltage_cmd')
            self._publish(snap)
        if self.rt.state_text() != self._state_text:
            self._publish_diagnostics()

    def _on_realtime_tick(self):
        if not self.rt.started and self.cfg.wait_for_subscribers and not self._graph_ready():
            return                  # a recorder or monitor asked not to miss t0 (see params)
        snap = self.rt.realtime_tick(time.monotonic())
        if snap is not None:
            self._publish(snap)
        if self.rt.state_text() != self._state_text:
            self._publish_diagnostics()

    # ------------------------------------------------------------------ outputs
    def _publish(self, snap):
        """Publish one instant. What the controller waits for goes first (the critical path of a
        lockstep period): wheels/state and imu/data, or the raw IMU samples when an estimator
        makes imu/data; ground truth and /clock last."""
        msgs = self.msgs          # serialized messages (conversions.Outgoing)
        send = self._send
        wheels = msgs.joint_state(snap.stamp_ns, snap.wheel_position_rad,
                                  snap.wheel_velocity_rad_s)
        if self.pub_imu_data is not None and snap.imu_data is not None:
            imu = msgs.imu_data(snap.stamp_ns, snap.imu_data)
            send(self.pub_wheels, wheels)      # both built first: they leave back to back
            send(self.pub_imu_data, imu)
            wheels = None
        # (the raw topics are only built when someone listens: ~0.1 ms per period otherwise)
        raw_heard = self.pub_raw.get_subscription_count() > 0
        mag_heard = self.pub_mag.get_subscription_count() > 0
        for stamp_ns, sample in snap.imu_raw:
            if raw_heard:
                send(self.pub_raw, msgs.imu_raw(stamp_ns, sample))
            if sample.mag_new and mag_heard:
                send(self.pub_mag, msgs.magnetic_field(stamp_ns, sample))
        if wheels is not None:
            send(self.pub_wheels, wheels)
        send(self.pub_truth, msgs.ground_truth(snap.stamp_ns, snap.q, snap.omega))
        if self.pub_clock is not None:
            send(self.pub_clock, msgs.clock(snap.stamp_ns))
        self._stamp_ns = snap.stamp_ns

    def _publish_diagnostics(self):
        level, text, values = self.rt.status(time.monotonic())
        self._state_text = text
        self.pub_diag.publish(conv.diagnostics(f'{self.get_name()}: simulated plant', level,
                                               text, self.hardware_id, values,
                                               conv.time_msg(self._stamp_ns)))


def main(args=None):
    """Entry point (console script ``plant``); returns the process exit code."""
    return run_node(PlantNode, args, NODE_NAME)


if __name__ == '__main__':
    sys.exit(main())
