"""ROS 2 node ``sabertooth_driver``: wheel voltages -> two Sabertooth 2x32 on one serial line.

Thin wrapper: all protocol and safety logic lives in
:class:`testbed_drivers.sabertooth.bus.SabertoothDriverCore` (tested without ROS).

Topics and services (relative names; names and QoS from :mod:`testbed_common.nodes.topics`):
  * ``wheels/voltage_cmd`` (std_msgs/Float64MultiArray, in): 3 voltages in volts, wheel order
    x, y, z; QoS reliable, volatile, keep last 10. One writer: the node checks the number of
    publishers on it at 10 Hz (steady clock); while there is more than one, the wheels get
    0 V and /diagnostics says ERROR 'more than one publisher on wheels/voltage_cmd' (key
    ``command_publishers``); once one is left, its next command applies again.
  * ``estop`` (std_msgs/Bool, in), subscribed twice with one callback: reliable + transient
    local + keep last 1 (a latched e-stop publisher), and reliable + volatile + keep last 10
    (``ros2 topic pub /estop std_msgs/msg/Bool "{data: true}"`` with its default QoS).
    ``true`` latches: 0 V at once, and it stays; ``false`` does NOT clear it (it is only
    counted, ``estop_false_ignored``).
  * ``~/reset_estop`` (std_srvs/Trigger, node-private: ``/sabertooth_driver/reset_estop``):
    clears the latch; refused (success false, says why) while an e-stop ``true`` arrived
    less than 1.0 s ago (steady clock: an e-stop source repeats ``true`` at >= 2 Hz while it
    is active); not latched: success, 'e-stop was not active'. After a reset the wheels stay
    at 0 V until a new command arrives.
  * ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, out, every ``diagnostics_period_s``):
    one status with a fixed key set: link state, packets, errors, rejected commands by cause,
    age of the last command, ``estop`` (latched/clear), ``estop_true_received``,
    ``estop_false_ignored``, ``command_publishers``, battery voltages, currents, temperatures.

Parameters: :data:`testbed_drivers.sabertooth.parameters.SCHEMA` (``ros2 param describe``
shows descriptions and rules). The parameter files and ``-p`` overrides are checked before the
node runs (testbed_common.nodes.parameters): an unknown key, a missing required one, a broken
rule or a section that matches no node stops the node at start (exit code 2) with an error
naming the file, the key and the rule; the effective values are logged. Only
``command_timeout_s`` can be set at run time (``ros2 param set``; checked, then applied at the
next command period); every other parameter is read-only (``voltage_limit_v`` too: the
controller's ``e_max_V`` is set to the same value at start).
Command streaming and watchdogs run on a steady (wall) clock timer, independent of
``use_sim_time``.
"""
import sys

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Bool, Float64MultiArray
from std_srvs.srv import Trigger

from testbed_common.nodes import diagnostics as diag
from testbed_common.nodes import topics
from testbed_common.nodes.parameters import NodeParameters
from testbed_common.nodes.runner import run_node
from testbed_drivers.sabertooth.bus import MULTIPLE_WRITERS, SabertoothDriverCore
from testbed_drivers.sabertooth.config import SabertoothConfig
from testbed_drivers.sabertooth.parameters import NODE_NAME, SCHEMA

#: The two e-stop subscriptions (one callback): a latched publisher and ``ros2 topic pub``.
ESTOP_QOS = (topics.ESTOP_QOS, topics.ESTOP_VOLATILE_QOS)
#: Period of the check for a second writer on wheels/voltage_cmd, s (steady clock).
WRITER_CHECK_PERIOD_S = 0.1


class SabertoothDriverNode(Node):
    """Subscribes wheel voltages and e-stop, streams them to the Sabertooth bus."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.params = NodeParameters(self, SCHEMA, self._apply_changes)
        values = self.params.values
        try:
            cfg = SabertoothConfig.from_values(values)
            self.core = SabertoothDriverCore(cfg)   # cross-parameter rules: ValueError
        except ValueError as exc:
            raise self.params.error(exc) from None
        self.cfg = cfg
        self.params.log_effective()
        self._cmd_sub = self.create_subscription(Float64MultiArray, topics.VOLTAGE_CMD,
                                                 self._on_cmd, topics.COMMAND_QOS)
        for qos in ESTOP_QOS:
            self.create_subscription(Bool, topics.ESTOP, self._on_estop, qos)
        self.create_service(Trigger, topics.RESET_ESTOP_SERVICE, self._on_reset_estop)
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0 / cfg.rate_hz, self._on_tick, clock=steady)
        self.create_timer(values['diagnostics_period_s'], self._publish_diagnostics, clock=steady)
        self.create_timer(WRITER_CHECK_PERIOD_S, self._check_writers, clock=steady)
        self._last_diag = None
        self._link_up = None
        self.hardware_id = f'sabertooth2x32@{cfg.port} addresses {cfg.addresses}'
        self.get_logger().info(
            f'streaming to {cfg.port} at {cfg.baud} baud, protocol {cfg.protocol}, '
            f'{cfg.rate_hz:g} Hz, wheels x,y,z -> '
            + ', '.join(f'{a}/M{c}' for a, c in zip(cfg.wheel_addresses, cfg.wheel_channels)))

    def _apply_changes(self, changes):
        """The run-time hook of NodeParameters: the core checks the whole configuration and
        stages the change for its next period ('' or the rule broken).
        """
        return self.core.stage(changes)

    def _on_cmd(self, msg):
        ok, reason = self.core.set_command(msg.data)
        if not ok:
            self.get_logger().warning(
                f'rejected {self._cmd_sub.topic_name} ({reason}); output 0 V '
                f'[{self.core.gate.rejected} rejected so far]', throttle_duration_sec=1.0)

    def _on_estop(self, msg, info):
        stamp, seq = info.get('source_timestamp'), info.get('publication_sequence_number')
        verdict = self.core.on_estop(bool(msg.data), key=(stamp, seq) if stamp else None)
        if verdict == 'latched':
            self.get_logger().error('e-stop LATCHED: wheels at 0 V; clear it with '
                                    f'{self.get_fully_qualified_name()}/reset_estop once the '
                                    'e-stop source has stopped')
        elif verdict == 'false' and self.core.gate.estop:
            self.get_logger().warning('estop false received and ignored: the e-stop stays '
                                      'latched until ~/reset_estop', throttle_duration_sec=1.0)
        self._publish_on_change()

    def _on_reset_estop(self, request, response):
        response.success, response.message = self.core.reset_estop()
        if response.success:        # (rclpy: one severity per call site)
            self.get_logger().info(f'~/reset_estop: {response.message}')
        else:
            self.get_logger().warning(f'~/reset_estop: {response.message}')
        self._publish_on_change()
        return response

    def _check_writers(self):
        count = self._cmd_sub.get_publisher_count()
        change = self.core.set_command_publishers(count)
        if change == 'conflict':
            self.get_logger().error(f'{MULTIPLE_WRITERS} ({self._cmd_sub.topic_name}: {count} '
                                    f'publishers): output 0 V until one is left')
        elif change == 'resolved':
            self.get_logger().info(f'{self._cmd_sub.topic_name}: {count} publisher(s) again: '
                                   'commands apply again from the next one')
        if change:
            self._publish_on_change()

    def _on_tick(self):
        self.core.step()
        up = self.core.port.is_open
        if up != self._link_up:
            if up:
                self.get_logger().info(f'serial link up on {self.cfg.port}; sent serial '
                                       f'timeout {self.cfg.serial_timeout_s:g} s and zero')
            else:
                self.get_logger().error(f'serial link down: {self.core.port.last_error}')
            self._link_up = up
            self._publish_on_change()
        elif not up:
            self.get_logger().error(f'serial link down: {self.core.port.last_error}',
                                    throttle_duration_sec=5.0)

    def _publish_on_change(self):
        """/diagnostics at once when the level or the message changed (an e-stop, a second
        writer, a link change, a reset), not only at the periodic rate.
        """
        level, message, _ = self.core.status()
        if (level, message) != self._last_diag:
            self._publish_diagnostics()

    def _publish_diagnostics(self):
        level, message, values = self.core.status()
        self._last_diag = (level, message)
        st = diag.status(f'{self.get_name()}: Sabertooth 2x32 bus', level, message,
                         self.hardware_id, values)
        self.diag_pub.publish(diag.array([st], self.get_clock().now().to_msg()))

    def shutdown(self):
        """The safe stop: command 0 V on every channel, then close the port (run_node calls
        it, with the context still valid, before ``destroy_node``; safe to call repeatedly).
        Returns True if the zero went out on an open port.
        """
        return self.core.shutdown()


def main(args=None):
    """Entry point (console script ``sabertooth_driver``); returns the process exit code.

    :func:`testbed_common.nodes.runner.run_node` on the suite's executor: spins until SIGINT or
    SIGTERM, then :meth:`SabertoothDriverNode.shutdown` (0 V on every channel, then close the
    port) with every further signal ignored, so a second Ctrl-C or launch's SIGTERM cannot cut
    it; exit code 0 (2: bad configuration, 1: the safe stop raised).
    """
    return run_node(SabertoothDriverNode, args, NODE_NAME)


if __name__ == '__main__':
    sys.exit(main())
