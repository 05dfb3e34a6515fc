"""ROS 2 node ``sim_plant``: the simulated testbed on the topic contract (docs/interfaces.md).

Thin wrapper: the physics is :class:`sim_plant.plant.Plant`, the stepping protocol, command
hold/timeout, e-stop and sensor sampling are :class:`sim_plant.plant_runtime.SimRuntime`, the
parameters are :data:`sim_plant.plant_schema.SCHEMA` (declared with
testbed_common.nodes.parameters.NodeParameters, as every node of the suite declares its own)
and build a :class:`sim_plant.plant_config.SimConfig`, the messages are built by
:mod:`sim_plant.nodes.plant_messages`.

Topics (relative names from ``testbed_common.nodes.topics``):

* publishes ``imu/data_raw``, ``imu/mag`` (new readings only), ``wheels/state``, ``imu/data``
  (truth, optional) with sensor-data QoS; ``attitude/ground_truth`` (reliable); ``/clock``
  (reliable, keep last 10) and ``/diagnostics`` (~1 Hz wall and at once on a state change);
* subscribes ``wheels/voltage_cmd`` (reliable) and ``estop`` twice with one callback
  (reliable transient local depth 1, and reliable volatile depth 10, so both a latched and a
  volatile publisher reach it);
* serves ``~/reset_estop`` (std_srvs/Trigger).

Safety (:mod:`sim_plant.plant_runtime`): a true on ``estop`` latches 0 V; a false does not clear
it; ``~/reset_estop`` does, refused while a true arrived less than 1 s ago (steady clock).
A steady 10 Hz timer counts the publishers on ``wheels/voltage_cmd``: more than one gives
diagnostics ERROR ('more than one publisher on wheels/voltage_cmd', key
``command_publishers``) and commands are not applied (lockstep: no step; realtime: 0 V) until
there is one again. Diagnostics keys: ``estop`` ('latched'/'clear'), ``estop_input``,
``estop_true_received``, ``estop_false_ignored`` (a transient-local publisher's message
reaches both subscriptions: it counts twice), ``command_publishers``,
``ignored_multiple_writers``.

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

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu, JointState, MagneticField
from std_msgs.msg import Bool, Float64MultiArray
from std_srvs.srv import Trigger

from testbed_common.nodes.parameters import NodeParameters

from testbed_common.cdr import fields as cdr_fields
from testbed_common.nodes import topics
from testbed_common.nodes.runner import run_node
from sim_plant import plant_schema
from sim_plant.plant_runtime import SimRuntime
from . import plant_messages as conv

NODE_NAME = 'sim_plant'
CLOCK_QOS = QoSProfile(depth=10)          # reliable: reaches best-effort TimeSource readers too
LOCKSTEP_POLL_S = 0.02
#: E-stop, the second subscription: reliable, volatile, keep last 10, so a volatile publisher
#: (``ros2 topic pub /estop ...`` by default) reaches the plant; the first one is
#: ``topics.ESTOP_QOS`` (transient local: a late joiner sees a latched true).
ESTOP_VOLATILE_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.VOLATILE)
WRITER_CHECK_S = 0.1          # period of the one-writer check on wheels/voltage_cmd (steady)


class PlantNode(Node):
    """The simulated plant (see the module docstring)."""

    def __init__(self, **kwargs):
        """Declare and validate the parameters (ConfigError on a bad one), create the topics."""
        super().__init__(NODE_NAME, **kwargs)
        self.cfg = self._load_parameters(
            {p.name: p.value for p in kwargs.get('parameter_overrides', [])})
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
        # e-stop: the same callback on two subscriptions (transient local and volatile). A
        # volatile publisher cannot match the transient-local one by design: its
        # incompatible-QoS event is expected and not logged.
        self.create_subscription(
            Bool, topics.ESTOP, self._on_estop, topics.ESTOP_QOS,
            event_callbacks=SubscriptionEventCallbacks(incompatible_qos=lambda event: None))
        self.create_subscription(Bool, topics.ESTOP, self._on_estop, ESTOP_VOLATILE_QOS)
        self.create_service(Trigger, '~/reset_estop', self._on_reset_estop)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(WRITER_CHECK_S, self._check_writers, clock=steady)
        if cfg.time_mode == 'lockstep':
            self.create_timer(LOCKSTEP_POLL_S, self._on_lockstep_poll, clock=steady)
        else:
            self.create_timer(cfg.period_s, self._on_realtime_tick, clock=steady)
        self.create_timer(cfg.diagnostics_period_s, self._publish_diagnostics, clock=steady)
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
    def _load_parameters(self, overrides):
        """Declare the schema (plant_schema.SCHEMA: file and override checks naming file, key
        and rule), log the effective values, build the SimConfig (plant_schema.load: the
        cross-parameter rules).
        """
        self.params = NodeParameters(self, plant_schema.SCHEMA, apply=self._on_change,
                                     overrides=overrides)
        self.params.log_effective()
        values = {n: v for n, v in self.params.values.items() if v is not None}
        return plant_schema.load(values, source=self._source())

    def _source(self):
        files = sorted({o for o in self.params.origin.values()
                        if o not in ('built-in default', 'set at run time')})
        return ' + '.join(files) or plant_schema.SOURCE

    def _on_change(self, changes):
        """Run-time change of the settable parameters (command_timeout_s, already within its
        rule): applied at the next period; '' (nothing to refuse beyond the rule).
        """
        if 'command_timeout_s' in changes:
            self.rt.command_timeout_s = changes['command_timeout_s']
        return ''

    # ------------------------------------------------------------------ inputs
    def _on_command(self, raw):
        """wheels/voltage_cmd, serialized (its data read by cdr_fields)."""
        try:
            data = cdr_fields.float64_array_data(raw)
        except cdr_fields.CdrError as exc:
            data, problem = None, f'undecodable message: {exc}'
        else:
            problem = f'got {len(data)} values'
        if not self.rt.writer_conflict and self.sub_cmd.get_publisher_count() > 1:
            # a second writer matched since the last check: this command may be its one
            # (the matched count rises before its first sample can arrive; a few us)
            self._check_writers()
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
        """estop (either subscription): true latches the e-stop, false is only recorded."""
        if self.rt.set_estop(msg.data, time.monotonic()):
            self.get_logger().warning('e-stop LATCHED: the plant applies 0 V until '
                                      f'{self.get_fully_qualified_name()}/reset_estop')
            self._publish_diagnostics()
        elif not msg.data and self.rt.estop:
            self.get_logger().info('estop false received: recorded as released; the e-stop '
                                   'stays latched until ~/reset_estop',
                                   throttle_duration_sec=5.0)

    def _on_reset_estop(self, request, response):
        """~/reset_estop (std_srvs/Trigger): clear the latch unless a true is recent."""
        was = self.rt.estop
        response.success, response.message = self.rt.reset_estop(time.monotonic())
        log = self.get_logger()
        if was and response.success:
            log.warning(f'reset_estop: {response.message}')
        elif was:
            log.warning(f'reset_estop {response.message}')
        self._publish_diagnostics()
        return response

    def _check_writers(self):
        """10 Hz (and on a command when the reader matched a second writer): more than one
        publisher on wheels/voltage_cmd stops applying commands. The count is the larger of
        the graph's (every writer, also one whose QoS cannot match) and the reader's matched
        one (known before the graph cache lists the writer).
        """
        count = max(self.count_publishers(self.sub_cmd.topic_name),
                    self.sub_cmd.get_publisher_count())
        changed = self.rt.set_command_publishers(count)
        if changed == 'conflict':
            self.get_logger().error(
                f'{count} publishers on {self.sub_cmd.topic_name}: more than one publisher on '
                'wheels/voltage_cmd, commands are not applied (0 V'
                + ('; lockstep: no step' if self.cfg.time_mode == 'lockstep' else '') + ')')
        elif changed == 'resolved':
            self.get_logger().info(f'{count} publisher(s) on {self.sub_cmd.topic_name} again: '
                                   'the next command applies')
        if changed is not None:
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
        writer never sends a sample published before the match: t0 would be lost to it).
        """
        if self.cfg.time_mode != 'lockstep':
            return True
        return all(pub.get_subscription_count() >= self.count_subscribers(pub.topic_name)
                   for pub in (self.pub_truth, self.pub_wheels, self.pub_raw, self.pub_mag,
                               self.pub_clock, self.pub_imu_data) if pub is not None)

    def _has_subscriber(self, topic):
        """A subscriber is matched on ``topic``: for the plant's own topics the DataWriter's
        matched count (the graph cache can list a reader before the writer has matched it).
        """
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
        makes imu/data; ground truth and /clock last.
        """
        msgs = self.msgs          # serialized messages (conversions.Outgoing)
        send = self._send
        wheels = msgs.joint_state(snap.stamp_ns, snap.wheel_position_rad,
                                  snap.wheel_velocity_rad_s)
        if self.pub_imu_data is not None and snap.imu_data is not None:
            imu = msgs.imu_data(snap.stamp_ns, snap.imu_data)
            send(self.pub_wheels, wheels)      # both built first: they leave back to back
            send(self.pub_imu_data, imu)
            wheels = None
        # (the raw topics are only built when someone listens: they cost time every period)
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
