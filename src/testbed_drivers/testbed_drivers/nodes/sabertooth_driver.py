"""ROS 2 node ``sabertooth_driver``: wheel voltages -> two Sabertooth 2x32 on one serial line.

Thin wrapper: all protocol and safety logic lives in
:class:`testbed_drivers.sabertooth.bus.SabertoothDriverCore` (tested without ROS).

Topics (relative names):
  * ``wheels/voltage_cmd`` (std_msgs/Float64MultiArray, in): 3 voltages in volts, wheel order
    x, y, z; QoS reliable, keep last 10.
  * ``estop`` (std_msgs/Bool, in): true stops the wheels until a false arrives; QoS reliable,
    transient local, depth 1.
  * ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, out, ~1 Hz): link state, packets sent,
    errors, age of the last command, battery voltage, currents, temperatures.

Parameters: see :data:`PARAMETERS` (``ros2 param describe`` shows descriptions and ranges).
A bad configuration stops the node at start (exit code 2) with an error naming the parameter.
Command streaming and watchdogs run on a steady (wall) clock timer, independent of
``use_sim_time``.
"""
import sys

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Bool, Float64MultiArray

from testbed_drivers import diagnostics as diag
from testbed_drivers.nodes.spin import record_signals, spin_until_signal
from testbed_drivers.sabertooth.bus import SabertoothDriverCore
from testbed_drivers.sabertooth.config import BAUD_RATES, PROTOCOLS, SabertoothConfig

NODE_NAME = 'sabertooth_driver'
T = ParameterType


def _frange(lo, hi):
    return {'floating_point_range': [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]}


def _irange(lo, hi):
    return {'integer_range': [IntegerRange(from_value=lo, to_value=hi, step=1)]}


# name: (default, type, read_only, description, extra descriptor fields)
PARAMETERS = {
    'port': ('/dev/testbed_sabertooth', T.PARAMETER_STRING, True,
             'Serial device of the Sabertooth line (udev name), opened exclusively.', {}),
    'baud': (115200, T.PARAMETER_INTEGER, True,
             'Baud rate in bit/s; must match DEScribe.', {
                 'additional_constraints': f'one of {list(BAUD_RATES)}'}),
    'protocol': ('packet_crc', T.PARAMETER_STRING, True,
                 'packet_crc (default), packet_checksum or legacy (4-byte, fallback).', {
                     'additional_constraints': f'one of {list(PROTOCOLS)}'}),
    'wheel_addresses': ([128, 128, 129], T.PARAMETER_INTEGER_ARRAY, True,
                        'Sabertooth address (128..135) of wheels x, y, z.', {}),
    'wheel_channels': ([1, 2, 1], T.PARAMETER_INTEGER_ARRAY, True,
                       'Motor channel (1 or 2) of wheels x, y, z; each (address, channel) once.',
                       {}),
    'wheel_signs': ([1.0, 1.0, 1.0], T.PARAMETER_DOUBLE_ARRAY, True,
                    'Sign (+1/-1) applied to the voltage of wheels x, y, z (motor polarity).', {}),
    'voltage_limit_v': (12.0, T.PARAMETER_DOUBLE, False,
                        'Commands are clamped to +-this voltage, V.', _frange(0.0, 33.6)),
    'compensation_mode': ('battery', T.PARAMETER_STRING, True,
                          "'battery': V_ref = battery voltage read back (Get); 'fixed': V_ref = "
                          'fixed_compensation_v (DEScribe Fixed Battery Compensation).', {}),
    'fixed_compensation_v': (24.0, T.PARAMETER_DOUBLE, True,
                             'Full-scale output voltage with fixed compensation, V.',
                             _frange(1.0, 33.6)),
    'min_battery_v': (6.0, T.PARAMETER_DOUBLE, True,
                      'Battery read-backs below this are not trusted for compensation, V.',
                      _frange(0.0, 33.6)),
    'rate_hz': (100.0, T.PARAMETER_DOUBLE, True,
                'Command streaming rate, Hz.', _frange(1.0, 400.0)),
    'command_timeout_s': (0.25, T.PARAMETER_DOUBLE, False,
                          'A command older than this is stale: output 0 V, s.',
                          _frange(0.01, 10.0)),
    'serial_timeout_s': (0.1, T.PARAMETER_DOUBLE, True,
                         "Sabertooth's own serial timeout set at start (a few periods), s.",
                         _frange(0.001, 16.383)),
    'telemetry_period_s': (1.0, T.PARAMETER_DOUBLE, True,
                           'Period of battery/current/temperature read-back, s.',
                           _frange(0.1, 60.0)),
    'reconnect_initial_s': (0.2, T.PARAMETER_DOUBLE, True,
                            'First reconnect delay (doubles up to reconnect_max_s), s.',
                            _frange(0.01, 10.0)),
    'reconnect_max_s': (2.0, T.PARAMETER_DOUBLE, True,
                        'Largest reconnect delay, s.', _frange(0.01, 60.0)),
    'diagnostics_period_s': (1.0, T.PARAMETER_DOUBLE, True,
                             'Period of /diagnostics messages, s.', _frange(0.05, 60.0)),
}


class SabertoothDriverNode(Node):
    """Subscribes wheel voltages and e-stop, streams them to the Sabertooth bus."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        for name, (default, ptype, ro, text, extra) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(
                name=name, type=ptype, description=text, read_only=ro, **extra))
        prm = {name: self.get_parameter(name).value for name in PARAMETERS}
        cfg = SabertoothConfig(
            port=prm['port'], baud=int(prm['baud']), protocol=prm['protocol'],
            wheel_addresses=[int(a) for a in prm['wheel_addresses']],
            wheel_channels=[int(c) for c in prm['wheel_channels']],
            wheel_signs=[float(s) for s in prm['wheel_signs']],
            voltage_limit_v=prm['voltage_limit_v'], compensation_mode=prm['compensation_mode'],
            fixed_compensation_v=prm['fixed_compensation_v'],
            min_battery_v=prm['min_battery_v'], rate_hz=prm['rate_hz'],
            command_timeout_s=prm['command_timeout_s'],
            serial_timeout_s=prm['serial_timeout_s'],
            telemetry_period_s=prm['telemetry_period_s'],
            reconnect_initial_s=prm['reconnect_initial_s'],
            reconnect_max_s=prm['reconnect_max_s'])
        self.core = SabertoothDriverCore(cfg)   # validates: ValueError names the parameter
        self.cfg = cfg
        self.add_on_set_parameters_callback(self._on_set)
        cmd_qos = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                             reliability=ReliabilityPolicy.RELIABLE)
        estop_qos = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(Float64MultiArray, 'wheels/voltage_cmd', self._on_cmd, cmd_qos)
        self.create_subscription(Bool, 'estop', self._on_estop, estop_qos)
        self.diag_pub = self.create_publisher(DiagnosticArray, diag.TOPIC, 10)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0 / cfg.rate_hz, self._on_tick, clock=steady)
        self.create_timer(prm['diagnostics_period_s'], self._publish_diagnostics, clock=steady)
        self._link_up = None
        self.hardware_id = f'sabertooth2x32@{cfg.port} addresses {cfg.addresses}'
        self.get_logger().info(
            f'streaming to {cfg.port} at {cfg.baud} baud, protocol {cfg.protocol}, '
            f'{cfg.rate_hz:g} Hz, wheels x,y,z -> '
            + ', '.join(f'{a}/M{c}' for a, c in zip(cfg.wheel_addresses, cfg.wheel_channels)))

    def _on_set(self, params):
        for prm in params:
            if prm.name == 'voltage_limit_v':
                self.core.cfg.voltage_limit_v = float(prm.value)
            elif prm.name == 'command_timeout_s':
                self.core.gate.command_timeout_s = float(prm.value)
        return SetParametersResult(successful=True)

    def _on_cmd(self, msg):
        ok, reason = self.core.set_command(msg.data)
        if not ok:
            self.get_logger().warning(
                f'rejected wheels/voltage_cmd ({reason}); output 0 V '
                f'[{self.core.gate.rejected} rejected so far]', throttle_duration_sec=1.0)

    def _on_estop(self, msg):
        if bool(msg.data) != self.core.gate.estop:
            self.get_logger().warning('e-stop ACTIVE: wheels at 0 V' if msg.data
                                      else 'e-stop cleared')
        self.core.set_estop(msg.data)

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
        elif not up:
            self.get_logger().error(f'serial link down: {self.core.port.last_error}',
                                    throttle_duration_sec=5.0)

    def _publish_diagnostics(self):
        level, message, values = self.core.status()
        st = diag.status(f'{self.get_name()}: Sabertooth 2x32 bus', level, message,
                         self.hardware_id, values)
        self.diag_pub.publish(diag.array([st], self.get_clock().now().to_msg()))

    def shutdown_outputs(self):
        """Command 0 V on every channel and close the port (safe to call repeatedly)."""
        return self.core.shutdown()


def main(args=None):
    """Entry point (console script ``sabertooth_driver``); returns the process exit code."""
    record_signals()
    rclpy.init(args=args)
    try:
        node = SabertoothDriverNode()
    except Exception as exc:  # noqa: B902 - any configuration error must stop the node
        text = f'bad configuration: {exc}'
        rclpy.logging.get_logger(NODE_NAME).fatal(text)
        rclpy.try_shutdown()
        return 2
    try:
        spin_until_signal(node)      # a real error propagates after the zero below
    finally:
        node.shutdown_outputs()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
