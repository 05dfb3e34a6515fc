"""Controller node: imu/data + wheels/state in, wheels/voltage_cmd out (docs/interfaces.md).

Thin wiring of :class:`attitude_control.runtime.ControllerRuntime` (supervisor, law,
trajectory): parameters are declared with descriptions and ranges, validated by the same
checks as the scenario files (:mod:`attitude_control.params`), and a bad one stops the node at
start with a message naming it.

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
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Bool, Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from trajectory_msgs.msg import MultiDOFJointTrajectory

from attitude_control import cdr_fields
from attitude_control.controller_inputs import ControllerInputs
from attitude_control.controller_params import build_runtime, PARAMETERS, READ_ONLY
from attitude_control.runtime import finite_or_zero
from attitude_control.validation import ConfigError
from . import conversions as conv
from . import topics
from .executor import fire_on_time
from .runner import run_node, set_realtime_priority


#: Lockstep start: the plant re-sends its t0 state (every 0.5 s) until a command arrives. A
#: re-sent t0 that arrives sooner than this after the first command (a first step slowed by
#: loading the law kernel, a loaded machine) crossed that command in flight: answering it
#: would give the plant two commands for one period, and it would step twice. Only an older
#: command can have been lost (reliable delivery on a matched writer takes milliseconds), s.
RESEND_AFTER_S = 1.0
#: Lockstep start: how long the first step waits for readers the graph lists but that have not
#: matched this node's writers (QoS-incompatible readers never do), s.
MATCH_WAIT_S = 5.0


def _range(lo, hi):
    return [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]


class ControllerNode(Node):
    """The attitude controller on the ROS graph."""

    def __init__(self, **kwargs):
        super().__init__('attitude_controller', **kwargs)
        values = {}
        for name, (default, text, rng) in PARAMETERS.items():
            desc = ParameterDescriptor(description=text, read_only=name in READ_ONLY)
            if rng is not None:
                desc.floating_point_range = _range(*rng)
            values[name] = self.declare_parameter(name, default, desc).value
        self.runtime, self.cfg = build_runtime(values)
        self.period = 1.0 / values['control_rate_hz']
        self.inputs = ControllerInputs(self.runtime, values['imu_frame_ids'],
                                       values['quaternion_norm_tolerance'], topics.WHEEL_NAMES)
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
        # more entity the executor re-adds to its wait set on every callback (~10 us each).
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
        self.create_subscription(Bool, topics.ESTOP, self.on_estop, topics.ESTOP_QOS)
        self.create_service(SetBool, topics.ARM_SERVICE, self.on_arm)
        self.create_service(Trigger, topics.RESET_ESTIMATES_SERVICE, self.on_reset)
        self.create_service(Trigger, topics.RESTART_TRAJECTORY_SERVICE, self.on_restart)
        if self.sim and keep_all:
            self._match_timer = self.create_timer(0.01, self._on_match_timer, clock=self.steady)
        if self.sim:     # staleness watchdog on the ROS (simulated) clock
            self.create_timer(max(self.period, 0.5 * values['input_timeout_s']),
                              self.on_sim_timer)
        else:
            timer = self.create_timer(self.period, self.on_steady_timer, clock=self.steady)
            fire_on_time(timer, min(values['timer_lead_s'], 0.5 * self.period))
        self.create_timer(1.0, self.publish_diagnostics, clock=self.steady)
        self._last_state = None
        self.status_decimation = max(1, int(round(values['control_rate_hz'] / 10.0)))  # 10 Hz
        self.telemetry_decimation = values['telemetry_decimation']
        if self.telemetry_decimation < 1:
            raise ConfigError(f'ROS parameters: telemetry_decimation: must be >= 1, got '
                              f'{self.telemetry_decimation}')
        priority = values['realtime_priority']
        if not 0 <= priority <= 98:
            raise ConfigError(f'ROS parameters: realtime_priority: must be 0 (off) to 98, got '
                              f'{priority}')
        self.scheduling, refused = set_realtime_priority(priority)
        if refused:
            self.get_logger().warning(f'realtime_priority {priority}: SCHED_FIFO refused '
                                      f'({refused}); running with normal scheduling')
        self.get_logger().info(
            f'{self.cfg.type} law, {values["trajectory.type"]} trajectory, '
            f'{values["control_rate_hz"]:g} Hz on the {"simulated" if self.sim else "steady"} '
            f'clock, auto_arm={values["auto_arm"]}')

    # --- time -------------------------------------------------------------------------
    def control_now(self):
        """Now on the control clock, s."""
        if self.sim:
            return self.get_clock().now().nanoseconds * 1e-9
        return self.steady.now().nanoseconds * 1e-9

    def _arrival(self, stamp_s):
        return stamp_s if self.sim else self.control_now()

    # --- inputs -----------------------------------------------------------------------
    def _reject(self, topic, reason):
        now = time.monotonic()
        if now - self._warned.get(topic, -1e9) > 1.0:        # rate-limited warning
            self._warned[topic] = now
            self.get_logger().warning(f'rejected {topic}: {reason} (0 V until re-armed)')
        self.publish_diagnostics()

    def _undecodable(self, topic, exc):
        reason = f'undecodable message: {exc}'
        self.runtime.on_bad_input(topic, reason)      # counted, 0 V until re-armed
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
            self._maybe_step_sim()

    def on_estop(self, msg):
        """estop: true stops the wheels until cleared (then re-arm)."""
        self.runtime.set_estop(bool(msg.data))
        if msg.data:
            self.publish_command([0.0, 0.0, 0.0])
            self.get_logger().warning('e-stop: 0 V, disarmed')
        self.publish_diagnostics()

    # --- services ---------------------------------------------------------------------
    def on_arm(self, request, response):
        response.success, response.message = self.runtime.arm(request.data, self.control_now())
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
        waited for at most ``MATCH_WAIT_S``, then named in a warning."""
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

    def on_sim_timer(self):
        t = self.control_now()
        last = self.inputs.last_tick
        if last is not None and t - last > self.runtime.config.input_timeout_s:
            self.control_step(t)                         # stale in simulated time: 0 V

    def on_steady_timer(self):
        self.control_step(self.control_now())

    def control_step(self, t):
        """One period: step the runtime, publish command, reference and telemetry."""
        self.inputs.ticked(t)
        r = self.runtime.step(t)
        stamp = int(round(t * 1e9)) if self.sim else self.get_clock().now().nanoseconds
        self.publish_command(finite_or_zero(r.e_a))
        if self.runtime.ticks % self.telemetry_decimation == 1 % self.telemetry_decimation:
            # (each message is built only when someone listens: ~25 us saved per topic)
            t_traj = t - (self.runtime.t_traj0 or t)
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
        rt = self.runtime
        state = rt.state_name()
        level = {'armed': conv.OK, 'disarmed': conv.WARN, 'waiting_for_inputs': conv.WARN}.get(
            state, conv.ERROR)
        values = {'mode': self.cfg.type, 'trajectory': type(rt.trajectory).__name__,
                  'armed': rt.armed, 'estop': rt.estop, 'fault': rt.fault or 'none',
                  'tick': rt.ticks}
        if r is not None:
            values.update(saturated=bool(r.saturated.any()), adapting=r.adapting,
                          error_angle_deg=f'{math.degrees(r.error_angle_rad):.4f}')
        for key, n in sorted(rt.rejected.items()):
            values[f'rejected {key}'] = n
        message = state if not rt.fault else f'{state}: {rt.fault}'
        return conv.status('attitude_controller', level, message, values)

    def publish_diagnostics(self):
        stamp = self.get_clock().now().to_msg()
        status = self._status()
        status.values.append(KeyValue(key='scheduling', value=self.scheduling))
        self.pub_diag.publish(conv.diagnostic_array(stamp, [status]))

    def shutdown(self):
        """Zero volts before leaving."""
        for _ in range(3):
            self.publish_command([0.0, 0.0, 0.0])


def main(args=None):
    """Entry point (console script ``controller``)."""
    return run_node(ControllerNode, args, 'attitude_controller')


if __name__ == '__main__':
    sys.exit(main())
