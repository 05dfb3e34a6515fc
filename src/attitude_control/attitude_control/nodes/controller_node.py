"""Controller node: imu/data + wheels/state in, wheels/voltage_cmd out (docs/interfaces.md).

Thin wiring of :class:`attitude_control.controller_runtime.ControllerRuntime` (supervisor, law,
trajectory). Parameters: :data:`attitude_control.controller_schema.SCHEMA` (declared with
descriptors; parameter files and overrides checked at start, naming file, key and rule; the
effective values logged; run-time changes of the settable ones checked and applied at the next
control period, all parameters of one request together; read-only ones refused).

Safety (docs/safety.md): e-stop latched on ``true`` (two subscriptions: transient-local and
volatile, so a default ``ros2 topic pub`` reaches it), cleared only by ``~/reset_estop``; a
second publisher on ``wheels/voltage_cmd`` refuses arming and faults an armed controller;
with ``use_sim_time`` a steady-clock watchdog faults when no input arrives or ``/clock`` stops
for ``steady_timeout_s``; ``/diagnostics`` has a fixed key set, at 1 Hz and at once on a change
of state.

Timing:

* without ``use_sim_time`` a timer on the **steady clock** runs one control step per period;
  input ages are measured on the same clock (arrival times);
* with ``use_sim_time`` (the simulated graph) one step runs per control period of **simulated
  time**: when imu/data and wheels/state stamped with the same new instant have both arrived.
  That makes a lockstep run deterministic: the plant advances one period per command, and the
  controller sends exactly one command per period. A timer on the simulated clock sends 0 V if
  the inputs go stale. Before its second step, a re-sent state (same stamp) arriving at least
  ``RESEND_AFTER_S`` after the first command makes it re-send that command, so a command lost
  during discovery does not stall the loop (and one merely in flight is not sent twice).
  With ``keep_all_outputs`` the command, the reference and the telemetry are reliable
  keep-all: a reader that falls behind holds the loop back instead of losing a period.

Run: ``controller --ros-args --params-file config/controller.yaml`` (or
``python -m attitude_control.nodes.controller_node``).
"""
import math
import sys
import time

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Bool, Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from trajectory_msgs.msg import MultiDOFJointTrajectory

from testbed_common.nodes.parameters import NodeParameters

from testbed_common.cdr import fields as cdr_fields
from attitude_control.input_handling import ControllerInputs
from attitude_control.controller_schema import (bounds_of, build_runtime, run_time_change,
                                                runtime_config, SCHEMA)
from attitude_control.plausibility import CAUSES
from attitude_control.laws import make_controller
from attitude_control.controller_runtime import finite_or_zero, TOPICS
from testbed_common.validation import ConfigError
from . import controller_messages as conv
from testbed_common.nodes import diagnostics as diag
from testbed_common.nodes import topics
from testbed_common.nodes.executor import fire_on_time
from testbed_common.nodes.runner import run_node, set_realtime_priority


#: Lockstep start: the plant re-sends its t0 state (every 0.5 s) until a command arrives. A
#: re-sent t0 that arrives sooner than this after the first command (a first step slowed by
#: loading the law kernel, a loaded machine) crossed that command in flight: answering it
#: would give the plant two commands for one period, and it would step twice. Only an older
#: command can have been lost (reliable delivery on a matched writer takes milliseconds), s.
RESEND_AFTER_S = 1.0
#: Lockstep start: how long the first step waits for readers the graph lists but that have not
#: matched this node's writers (QoS-incompatible readers never do), s.
MATCH_WAIT_S = 5.0
#: Rate of the one-writer check and of the steady-clock watchdog, Hz.
WATCH_RATE_HZ = 10.0


class ControllerNode(Node):
    """The attitude controller on the ROS graph."""

    def __init__(self, **kwargs):
        super().__init__('attitude_controller', **kwargs)
        overrides = {p.name: p.value for p in kwargs.get('parameter_overrides', [])}
        self.params = NodeParameters(self, SCHEMA, apply=self._on_change, overrides=overrides)
        values = self.params.values
        self.runtime, self.cfg = build_runtime(values, source=self._source_of(values))
        self.e_max_at_start = values['controller.e_max_V']
        self.period = 1.0 / values['control_rate_hz']
        self.inputs = ControllerInputs(self.runtime, values['imu_frame_ids'],
                                       values['quaternion_norm_tolerance'], topics.WHEEL_NAMES,
                                       bounds_of(values))
        self.sim = self.get_parameter('use_sim_time').value
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.last_cmd = None
        self._last_cmd_wall = None
        self._warned = {}
        # keep_all_outputs (lockstep runs): no reader of the per-period topics loses one; a
        # reader that falls behind holds the loop back (topics.publish_held)
        keep_all = self.keep_all = values['keep_all_outputs']
        self._send = topics.publish_held if keep_all else topics.publish_now
        self._match_wait_since = None
        self._deferred_t = None
        self.pub_cmd = self.create_publisher(Float64MultiArray, topics.VOLTAGE_CMD,
                                             topics.LOCKSTEP_QOS if keep_all
                                             else topics.COMMAND_QOS)
        self.out = conv.Outgoing()          # the per-period messages, serialized
        # Telemetry publishers without rclpy's default QoS-event handlers: each handler is one
        # more entity the executor re-adds to its wait set on every callback.
        q = topics.LOCKSTEP_QOS if keep_all else topics.TELEMETRY_QOS

        def pub(msg_type, topic, qos=q):
            return self.create_publisher(
                msg_type, topic, qos,
                event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
        self.pub_ref = pub(MultiDOFJointTrajectory, topics.REFERENCE)
        self.pub_s = pub(Vector3Stamped, topics.SLIDING)
        self.pub_err = pub(Vector3Stamped, topics.ATTITUDE_ERROR)
        self.pub_J = pub(Float64MultiArray, topics.INERTIA_ESTIMATE)
        self.pub_tau = pub(Vector3Stamped, topics.DISTURBANCE_ESTIMATE)
        self.pub_volt = pub(Vector3Stamped, topics.VOLTAGE_TELEMETRY)
        self.pub_status = pub(DiagnosticStatus, topics.CONTROLLER_STATUS,
                              topics.TELEMETRY_QOS)
        self.pub_diag = pub(DiagnosticArray, topics.DIAGNOSTICS, 10)
        self.per_period_pubs = (self.pub_cmd, self.pub_ref, self.pub_s, self.pub_err, self.pub_J,
                                self.pub_tau, self.pub_volt)
        # raw: the inputs are read from their CDR (cdr_fields), as the bag replay reads them
        self.create_subscription(Imu, topics.IMU_DATA, self.on_imu, topics.SENSOR_QOS, raw=True)
        self.create_subscription(JointState, topics.WHEELS_STATE, self.on_wheels,
                                 topics.SENSOR_QOS, raw=True)
        for qos in (topics.ESTOP_QOS, topics.ESTOP_VOLATILE_QOS):
            self.create_subscription(Bool, topics.ESTOP, self.on_estop, qos)
        self.create_service(Trigger, '~/reset_estop', self.on_reset_estop)
        self.create_service(SetBool, topics.ARM_SERVICE, self.on_arm)
        self.create_service(Trigger, topics.RESET_ESTIMATES_SERVICE, self.on_reset)
        self.create_service(Trigger, topics.RESTART_TRAJECTORY_SERVICE, self.on_restart)
        if self.sim and keep_all:
            self._match_timer = self.create_timer(0.01, self._on_match_timer, clock=self.steady)
        self.cmd_publishers = 1
        self._last_input_wall = None       # steady time of the last accepted input, s
        self._clock_seen = (None, None)     # (ROS time, steady time it was first seen), s
        if self.sim:     # staleness in simulated time; a stopped /clock on the steady clock
            self.create_timer(max(self.period, 0.5 * values['input_timeout_s']),
                              self.on_sim_timer)
        self.create_timer(1.0 / WATCH_RATE_HZ, self.on_watch, clock=self.steady)
        if not self.sim:
            timer = self.create_timer(self.period, self.on_steady_timer, clock=self.steady)
            fire_on_time(timer, min(values['timer_lead_s'], 0.5 * self.period))
        self._watch_ticks = 0             # (the watch publishes /diagnostics every 10th: 1 Hz;
        #                                    one timer less in every wait of the executor)
        self._last_state = None
        self.status_decimation = max(1, int(round(values['control_rate_hz'] / 10.0)))  # 10 Hz
        self.telemetry_decimation = values['telemetry_decimation']
        priority = values['realtime_priority']
        self.scheduling, refused = set_realtime_priority(priority)
        if refused:
            self.get_logger().warning(f'realtime_priority {priority}: SCHED_FIFO refused '
                                      f'({refused}); running with normal scheduling')
        self.params.log_effective()
        self.get_logger().info(
            f'{self.cfg.type} law, {values["trajectory.type"]} trajectory, '
            f'{values["control_rate_hz"]:g} Hz on the {"simulated" if self.sim else "steady"} '
            f'clock, auto_arm={values["auto_arm"]}')

    # --- parameters -------------------------------------------------------------------
    def _source_of(self, values):
        """The file (or 'command line') the law's parameters came from, for messages."""
        origins = sorted({self.params.origin.get(n, '') for n in values
                          if n.startswith('controller.')} - {'built-in default', ''})
        return ' + '.join(origins) or 'ROS parameters'

    def _on_change(self, changes):
        """A run-time change (each value within its own rule): check the combination, build
        what it changes and put it in place for the next control period and the next input;
        '' or the refusal. (Parameter services run between steps on the node's one thread,
        so a request's parameters take effect together, never inside a step.)
        """
        try:
            values, cfg = run_time_change(self.params.values, changes, self.e_max_at_start)
        except ConfigError as exc:
            return str(exc)
        law = make_controller(cfg) if any(n.startswith('controller.') for n in changes) \
            else None
        self._apply(values, cfg, law)
        self.get_logger().info('parameter change, from the next period: ' + ', '.join(
            f'{n} = {v}' for n, v in changes.items()))
        return ''

    def _apply(self, values, cfg, law):
        if law is not None:
            self.cfg = cfg
        self.runtime.replace_law(law if law is not None else self.runtime.law,
                                 runtime_config(values, cfg.gains.lam))
        self.inputs.bounds = bounds_of(values)
        self.inputs.norm_tolerance = values['quaternion_norm_tolerance']
        self.telemetry_decimation = values['telemetry_decimation']

    # --- time -------------------------------------------------------------------------
    def control_now(self):
        """Now on the control clock, s: the simulated time, or the steady clock (CLOCK_MONOTONIC,
        the clock of the steady timers; read with time.monotonic, far cheaper than rclpy's clock
        call, which every input pays under an input flood).
        """
        if self.sim:
            return self.get_clock().now().nanoseconds * 1e-9
        return time.monotonic()

    def _arrival(self, stamp_s):
        return stamp_s if self.sim else self.control_now()

    # --- inputs -----------------------------------------------------------------------
    def _reject(self, topic, reason):
        now = time.monotonic()
        if now - self._warned.get(topic, -1e9) > 1.0:        # rate-limited warning
            self._warned[topic] = now
            self.get_logger().warning(f'rejected {topic}: {reason} (0 V until re-armed)')
        if self.sim and self.inputs.stamp_in_order:
            self._maybe_step_sim()           # the instant's step runs (faulted: 0 V)
        elif self.runtime.state_name() != self._last_state:
            self.control_step(self.control_now(), stepped=False)  # 0 V now, not next period

    def _undecodable(self, topic, exc):
        reason = f'undecodable message: {exc}'
        self.runtime.on_bad_input(topic, reason, 'undecodable')   # counted, 0 V until re-armed
        self.inputs.stamp_in_order = False                       # (no stamp to go by)
        self._reject(topic, reason)

    def on_imu(self, raw):
        """imu/data (serialized): orientation (body in lab) and body rates."""
        try:
            stamp, frame, xyzw, omega = cdr_fields.imu_fields(raw)
        except cdr_fields.CdrError as exc:
            self._undecodable('imu/data', exc)
            return
        problem = self.inputs.imu(stamp, frame, xyzw, omega, self._arrival(stamp))
        if problem:
            self._reject('imu/data', problem)
        else:
            self._last_input_wall = time.monotonic()
            self._maybe_step_sim()

    def on_wheels(self, raw):
        """wheels/state (serialized): wheel speeds relative to the body."""
        try:
            stamp, names, velocity = cdr_fields.joint_state_fields(raw)
        except cdr_fields.CdrError as exc:
            self._undecodable('wheels/state', exc)
            return
        problem = self.inputs.wheels(stamp, names, velocity, self._arrival(stamp))
        if problem:
            self._reject('wheels/state', problem)
        else:
            self._last_input_wall = time.monotonic()
            self._maybe_step_sim()

    def on_estop(self, msg):
        """estop: true latches 0 V (disarmed) until ~/reset_estop; false alone clears nothing."""
        was = self.runtime.estop
        self.runtime.set_estop(bool(msg.data), time.monotonic())
        if msg.data:
            self.publish_command([0.0, 0.0, 0.0])
            if self.pub_volt.get_subscription_count():     # its stamped copy, as every command
                stamp = (int(round(self.control_now() * 1e9)) if self.sim
                         else self.get_clock().now().nanoseconds)
                self._send(self.pub_volt, self.out.vector3_stamped(stamp, (0.0, 0.0, 0.0)))
            if not was:
                self.get_logger().warning('e-stop: 0 V, disarmed (latched until ~/reset_estop)')
                self.publish_diagnostics()
        elif was:
            self.get_logger().warning('estop false received: the e-stop stays latched until '
                                      '~/reset_estop', throttle_duration_sec=5.0)

    def on_reset_estop(self, request, response):
        response.success, response.message = self.runtime.reset_estop(time.monotonic())
        self.get_logger().info(f'reset_estop: {response.message}')
        self.publish_diagnostics()
        return response

    # --- services ---------------------------------------------------------------------
    def on_arm(self, request, response):
        self.cmd_publishers = writers = self._command_publishers()   # (what the status says)
        # simulated time: a stopped plant leaves its last inputs fresh on the frozen clock;
        # arming then would be followed at once by the watchdog's fault
        stall = self._sim_stall() if request.data and self.sim else ''
        if request.data and writers > 1:
            response.success = False
            response.message = (f'cannot arm: {writers} publishers on {self.pub_cmd.topic_name}'
                                f' (another controller or tool is commanding the wheels)')
        elif stall:
            response.success, response.message = False, f'cannot arm: {stall}'
        else:
            response.success, response.message = self.runtime.arm(request.data,
                                                                  self.control_now())
        self.get_logger().info(f'arm({request.data}): {response.message}')
        self.publish_diagnostics()
        return response

    def on_reset(self, request, response):
        self.runtime.reset_estimates()
        response.success, response.message = True, 'estimates reset to their initial values'
        return response

    def on_restart(self, request, response):
        self.runtime.restart_trajectory(self.control_now())
        response.success, response.message = True, 'trajectory restarted'
        return response

    # --- control steps ----------------------------------------------------------------
    def _maybe_step_sim(self):
        if not self.sim:
            return
        action, t = self.inputs.sim_action()
        if action == 'step' and self.inputs.last_tick is None and not self._writers_matched():
            self._deferred_t = t    # stepped by _on_match_timer once the readers are matched
            return
        if action == 'step':
            self.control_step(t)
        elif action == 'resend' and self.last_cmd and \
                time.monotonic() - self._last_cmd_wall >= RESEND_AFTER_S:
            self.publish_command(self.last_cmd)         # the plant re-sent: command was lost

    def _on_match_timer(self):
        """keep_all_outputs: run a first step deferred until the readers were matched."""
        if self.inputs.last_tick is not None:
            self._match_timer.cancel()
        elif self._deferred_t is not None and self._writers_matched():
            t, self._deferred_t = self._deferred_t, None
            self.control_step(t)

    def _writers_matched(self):
        """keep_all_outputs (lockstep): before the first step, every reader the graph lists on
        the command and telemetry topics is matched to this node's writer, or a volatile writer
        would never send it the first period. A reader that cannot match (incompatible QoS) is
        waited for at most ``MATCH_WAIT_S``, then named in a warning.
        """
        if not self.keep_all:
            return True
        unmatched = [p.topic_name for p in self.per_period_pubs
                     if p.get_subscription_count() < self.count_subscribers(p.topic_name)]
        if not unmatched:
            return True
        now = time.monotonic()
        if self._match_wait_since is None:
            self._match_wait_since = now
        if now - self._match_wait_since < MATCH_WAIT_S:
            return False
        self.get_logger().warning(f'starting with unmatched readers on {", ".join(unmatched)} '
                                  f'(incompatible QoS?): they may miss the first periods',
                                  throttle_duration_sec=10.0)
        return True

    def _command_publishers(self):
        return self.count_publishers(self.pub_cmd.topic_name)

    def _sim_stall(self):
        """With use_sim_time: why the plant or /clock counts as stopped, '' if it does not: no
        accepted input for ``steady_timeout_s`` on the steady clock, or, while armed, no new
        /clock time for as long.
        """
        now = time.monotonic()
        ros_t = self.get_clock().now().nanoseconds
        if self._clock_seen[0] != ros_t or not self.runtime.armed:
            # (a /clock standing still counts only while armed: a lockstep plant holds its
            # clock at t0 until the first command, however long the start takes)
            self._clock_seen = (ros_t, now)
        limit = self.params.values['steady_timeout_s']
        if self._last_input_wall is not None and now - self._last_input_wall > limit:
            return (f'no input for {now - self._last_input_wall:.2f} s on the steady clock '
                    f'(timeout {limit:g} s): the plant or /clock stopped')
        if now - self._clock_seen[1] > limit:
            return f'/clock stopped for {now - self._clock_seen[1]:.2f} s (steady clock)'
        return ''

    def on_watch(self):
        """10 Hz, steady clock: the one-writer rule, and with use_sim_time the inputs and
        /clock on the steady clock (the simulated clock stops with the plant); /diagnostics
        every 10th time (1 Hz).
        """
        self._watch_ticks += 1
        if self._watch_ticks % int(WATCH_RATE_HZ) == 0:
            self.publish_diagnostics()
        self.cmd_publishers = n = self._command_publishers()
        rt = self.runtime
        fault = ''
        if n > 1:
            fault = (f'{n} publishers on {self.pub_cmd.topic_name}: another controller or tool '
                     f'is commanding the wheels')
        if self.sim:     # (the clock is followed while disarmed too: on_arm asks the same)
            fault = self._sim_stall() or fault
        if fault and rt.armed:
            rt.external_fault(fault)
            self.control_step(self.control_now(), stepped=False)

    def on_sim_timer(self):
        t = self.control_now()
        last = self.inputs.last_tick
        if last is not None and t - last > self.runtime.config.input_timeout_s:
            self.control_step(t, stepped=False)          # stale in simulated time: 0 V

    def on_steady_timer(self):
        self.control_step(self.control_now())

    def control_step(self, t, stepped=True):
        """One period: step the runtime, publish command, reference and telemetry.
        ``stepped`` False: an extra step out of the period's rhythm, to send 0 V at once on a
        fault (it does not count as the simulated period's step).
        """
        if stepped:
            self.inputs.ticked(t)
        r = self.runtime.step(t)
        stamp = int(round(t * 1e9)) if self.sim else self.get_clock().now().nanoseconds
        self.publish_command(finite_or_zero(r.e_a))
        if self.runtime.ticks % self.telemetry_decimation == 1 % self.telemetry_decimation:
            # (each message is built only when someone listens)
            t_traj = t - self.runtime.t_traj0          # (set by the step: 0.0 is a time)
            send = self._send
            if self.pub_ref.get_subscription_count():
                send(self.pub_ref, self.out.reference(stamp, t_traj, r.reference))
            for pub, field in ((self.pub_volt, 'e_a'), (self.pub_s, 's'),
                               (self.pub_err, 'euler_error'), (self.pub_tau, 'tau_hat')):
                if pub.get_subscription_count():          # (euler_error is computed on read)
                    value = getattr(r, field)
                    if value is not None:
                        send(pub, self.out.vector3_stamped(stamp, value))
            if r.J_hat is not None and self.pub_J.get_subscription_count():
                send(self.pub_J, self.out.inertia_estimate(r.J_hat))
        if self.runtime.ticks % self.status_decimation == 1 or r.state != self._last_state:
            self.pub_status.publish(self._status(r))
        if r.state != self._last_state:
            text = f'state {self._last_state} -> {r.state}' + (f': {r.fault}' if r.fault else '')
            if r.state in ('fault', 'estop'):      # (rclpy: one severity per call site)
                self.get_logger().warning(text)
            else:
                self.get_logger().info(text)
            self._last_state = r.state
            self.publish_diagnostics()

    def publish_command(self, e_a):
        self.last_cmd = list(e_a)
        self._last_cmd_wall = time.monotonic()
        self._send(self.pub_cmd, self.out.voltage_command(self.last_cmd))

    # --- status -----------------------------------------------------------------------
    def _status(self, r=None):
        """The controller's DiagnosticStatus: a fixed key set (counters by topic and cause,
        with ``r`` None: /diagnostics), a few hundred bytes whatever the inputs were. With a
        step result ``r`` (controller/status, 10 Hz): the state and the step's figures only,
        the counters being /diagnostics' (1 Hz): it is built inside the control period.
        """
        rt = self.runtime
        state = rt.state_name()
        level = {'armed': diag.OK, 'disarmed': diag.WARN, 'waiting_for_inputs': diag.WARN}.get(
            state, diag.ERROR)
        values = {'mode': self.cfg.type, 'trajectory': type(rt.trajectory).__name__,
                  'state': state, 'armed': rt.armed,
                  'estop': 'latched' if rt.estop else 'clear', 'fault': rt.fault or 'none',
                  'tick': rt.ticks, 'command_publishers': self.cmd_publishers,
                  'last_rejection': rt.last_rejection or 'none'}
        if r is not None:
            values.update(saturated=bool(r.saturated.any()), adapting=r.adapting,
                          error_angle_deg=f'{math.degrees(r.error_angle_rad):.4f}')
            message = state if not rt.fault else f'{state}: {rt.fault}'
            return diag.status('attitude_controller', level, message, values=values)
        values.update(rt.counters)
        est = getattr(rt.law, 'estimators', None)
        values['J_hat_updates_refused'] = est.updates_refused if est is not None else 0
        for topic in TOPICS:
            for cause in CAUSES:
                values[f'rejected {topic} {cause}'] = rt.rejected[(topic, cause)]
        message = state if not rt.fault else f'{state}: {rt.fault}'
        return diag.status('attitude_controller', level, message, values=values)

    def publish_diagnostics(self):
        stamp = self.get_clock().now().to_msg()
        status = self._status()
        status.values.append(KeyValue(key='scheduling', value=self.scheduling))
        self.pub_diag.publish(diag.array([status], stamp=stamp))

    def shutdown(self, ack_timeout_s=0.5):
        """0 V on wheels/voltage_cmd before leaving, acknowledged by the reliable readers.

        run_node calls this after SIGINT/SIGTERM with the context still valid (rclpy's own
        signal handler is not installed) and destroys the node only after it returns: a writer
        destroyed earlier can drop the sample in flight, and the wheels would only stop at the
        driver's own command timeout. The zero is written ``depth`` times on a keep-last
        writer: a reader acknowledges on a heartbeat, and Fast DDS adds one to a sample only
        once the writer's history is full (otherwise every heartbeat period, 3 s): so the
        acknowledgement takes milliseconds (every reader applies the same 0 V again). Keep-all
        (lockstep): written once, at most ``ack_timeout_s`` (s) waited for room. Then at most
        ``ack_timeout_s`` for every matched reliable reader to acknowledge; the outcome is
        logged.
        """
        from rclpy.duration import Duration
        from rclpy.qos import HistoryPolicy
        zero = [0.0, 0.0, 0.0]
        self.last_cmd = zero
        qos = self.pub_cmd.qos_profile
        keep_last = qos.history == HistoryPolicy.KEEP_LAST
        msg = self.out.voltage_command(zero)
        for _ in range(max(1, qos.depth) if keep_last else 1):
            topics.publish_held(self.pub_cmd, msg, give_up_s=ack_timeout_s)
        readers = self.pub_cmd.get_subscription_count()
        if self.pub_cmd.wait_for_all_acked(Duration(seconds=ack_timeout_s)):
            self.get_logger().info(f'shutdown: 0 V sent on {self.pub_cmd.topic_name}, '
                                   f'acknowledged by {readers} reader(s)')
        elif keep_last:
            self.get_logger().warning(f'shutdown: 0 V sent on {self.pub_cmd.topic_name}, not '
                                      f'acknowledged by all {readers} reader(s) within '
                                      f'{ack_timeout_s:g} s')
        else:      # keep-all: acknowledged at the next heartbeat, later than this waits
            self.get_logger().info(f'shutdown: 0 V sent on {self.pub_cmd.topic_name} to '
                                   f'{readers} reader(s)')


def main(args=None):
    """Entry point (console script ``controller``)."""
    return run_node(ControllerNode, args, 'attitude_controller')


if __name__ == '__main__':
    sys.exit(main())
