"""ROS 2 node for the sensor microcontroller (GY-80 IMU + three wheel encoders), one per port.

Thin wrapper: the link state, the hello checks, stuck-sensor detection, the gyro bias, the
covariances and the diagnostics values live in
:class:`testbed_drivers.sensor_link.core.SensorLinkCore` (tested without ROS). The node declares
the parameters, starts the core's reader thread (it waits on the serial port, so a frame is
handled as soon as its last byte arrives, and hands every output to :meth:`_emit`, which
publishes it from that thread: a sample's latency stays well under a millisecond), and serves
the diagnostics timer and the ``imu/calibrate_gyro`` service on the suite's executor.

Topics (relative names, remap with ``imu:=...`` etc.; :mod:`testbed_common.nodes.topics`):

* ``imu/data_raw`` sensor_msgs/Imu: body rates (rad/s, bias removed) and specific force
  (m/s^2), frame ``frame_id``; orientation_covariance[0] = -1; datasheet noise covariances.
* ``imu/mag`` sensor_msgs/MagneticField (T), hard/soft-iron calibrated.
* ``wheels/state`` sensor_msgs/JointState: ``wheel_names``, angle (rad) and speed (rad/s) of each
  wheel relative to the body.
* ``/diagnostics`` diagnostic_msgs/DiagnosticArray at ``diagnostics_period_s``.

All sensor topics use the sensor-data QoS (best effort): subscribe best effort.

Service ``imu/calibrate_gyro`` (std_srvs/Trigger): a gyro-bias estimate at rest over
``gyro_bias_window_s`` of MCU time; refused when the platform moves or the link is not
streaming. The call is answered when the window is over (the diagnostics timer waits that long).

Stamps: every frame's MCU time (u32 us, unwrapped) is mapped to ROS time with
:class:`testbed_drivers.sensor_link.clock_sync.ClockSync` (minimum-latency offset tracking), so
stamps are spaced like the MCU sample times.

Link handling: a missing device is reported on /diagnostics and retried with back-off; after
every open the node waits for a hello frame (Arduino auto-reset) and checks that the firmware's
full-scale ranges and counts per revolution match the parameters before publishing anything;
corrupted frames are counted and dropped; a pulled cable gives ERROR diagnostics and a
reconnect when the device returns.

Parameters: :data:`testbed_drivers.sensor_link.parameters.SCHEMA` (``ros2 param describe``
shows descriptions and rules). The parameter files and ``-p`` overrides are checked before the
node runs (testbed_common.nodes.parameters): an unknown key, a missing required one (``port``,
``wheel_directions``), a broken rule or a section that matches no node stops the node at start
(exit code 2) with an error naming the file, the key and the rule; the effective values are
logged. Settable at run time (``ros2 param set``, checked against the rule):
``hello_timeout_s``, ``link_timeout_s`` and ``stuck_samples`` (diagnostics thresholds, used from
the next diagnostics period); every other parameter is read-only.

/diagnostics: one status per port with a fixed key set (values of the MCU status and hello
frames read 'unknown' until the first one arrives).
"""
import sys
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState, MagneticField
from std_srvs.srv import Trigger

from testbed_common.nodes import diagnostics as diag
from testbed_common.nodes import signals, topics
from testbed_common.nodes.parameters import NodeParameters
from testbed_common.nodes.runner import run_node
from testbed_common.validation import ConfigError
from testbed_drivers.sensor_link.core import (ImuOutput, MagOutput, SensorLinkCore,
                                              WheelsOutput)
from testbed_drivers.sensor_link.parameters import NODE_NAME, SCHEMA, SUPPORTED_BAUDS

__all__ = ['NODE_NAME', 'SensorLinkDriver', 'SUPPORTED_BAUDS', 'main']

#: How long past its window a gyro-bias request waits for the samples, s.
CALIBRATION_GRACE_S = 2.0
#: Slice of that wait, s: the latest a SIGINT during a calibration is noticed.
CALIBRATION_SLICE_S = 0.05


def stamp(ns):
    """builtin_interfaces/Time of ``ns`` nanoseconds."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class SensorLinkDriver(Node):
    """Reads one sensor MCU and publishes IMU, magnetometer, wheel states and diagnostics."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.params = NodeParameters(self, SCHEMA, self._apply_changes)
        values = self.params.values
        try:
            self.core = SensorLinkCore(values, host_ns=self._now_ns, log=self._log)
        except ConfigError as exc:     # a rule across parameters: name the file too
            raise self.params.error(exc) from None
        self.params.log_effective()
        self.frame_id = values['frame_id']
        self.wheel_names = list(values['wheel_names'])
        self.pub_imu = self.create_publisher(Imu, topics.IMU_RAW, topics.SENSOR_QOS)
        self.pub_mag = self.create_publisher(MagneticField, topics.IMU_MAG, topics.SENSOR_QOS)
        self.pub_wheels = self.create_publisher(JointState, topics.WHEELS_STATE,
                                                topics.SENSOR_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        self.create_service(Trigger, topics.CALIBRATE_GYRO_SERVICE, self._on_calibrate)
        self.create_timer(values['diagnostics_period_s'], self._publish_diagnostics)
        self._send = {ImuOutput: self._send_imu, MagOutput: self._send_mag,
                      WheelsOutput: self._send_wheels}
        self.core.start(self._emit, alive=self.context.ok)

    def _apply_changes(self, changes):
        """The run-time hook of NodeParameters: the diagnostics thresholds, used from the
        next period ('' or the rule broken).
        """
        return self.core.stage(changes)

    def _now_ns(self):
        return self.get_clock().now().nanoseconds

    def _log(self, severity, text):
        logger = self.get_logger()      # (rclpy: one severity per call site)
        if severity == 'error':
            logger.error(text)
        elif severity == 'warning':
            logger.warning(text)
        else:
            logger.info(text)

    # ---------------------------------------------------------------- core outputs -> messages
    def _emit(self, output):
        """The reader thread's callback: one output of the core, published at once."""
        self._send[type(output)](output)

    def _send_imu(self, out):
        msg = Imu()
        msg.header.stamp = stamp(out.stamp_ns)
        msg.header.frame_id = self.frame_id
        msg.orientation_covariance[0] = -1.0
        av, la = msg.angular_velocity, msg.linear_acceleration
        av.x, av.y, av.z = out.angular_velocity_rad_s
        la.x, la.y, la.z = out.linear_acceleration_m_s2
        msg.angular_velocity_covariance = out.angular_velocity_covariance
        msg.linear_acceleration_covariance = out.linear_acceleration_covariance
        self.pub_imu.publish(msg)

    def _send_mag(self, out):
        msg = MagneticField()
        msg.header.stamp = stamp(out.stamp_ns)
        msg.header.frame_id = self.frame_id
        f = msg.magnetic_field
        f.x, f.y, f.z = out.magnetic_field_t
        msg.magnetic_field_covariance = out.magnetic_field_covariance
        self.pub_mag.publish(msg)

    def _send_wheels(self, out):
        js = JointState()
        js.header.stamp = stamp(out.stamp_ns)
        js.name = self.wheel_names
        js.position = list(out.positions_rad)
        js.velocity = list(out.velocities_rad_s)
        self.pub_wheels.publish(js)

    # ---------------------------------------------------------------- service, diagnostics
    def _on_calibrate(self, request, response):
        pending, why = self.core.begin_bias_estimate()
        if pending is None:
            response.success, response.message = False, why
            return response
        deadline = time.monotonic() + self.core.bias_window_s + CALIBRATION_GRACE_S
        while not pending.done.wait(CALIBRATION_SLICE_S):
            if signals.signalled():
                self.core.abandon_bias_estimate(pending, 'the driver is shutting down')
            elif time.monotonic() > deadline:
                self.core.abandon_bias_estimate(
                    pending, 'no IMU samples arrived during the calibration window')
        response.success, response.message = pending.result
        return response

    def _publish_diagnostics(self):
        level, message, values = self.core.status()
        port = self.core.port.port
        st = diag.status(f'{NODE_NAME}: {port}', level, message, port, values)
        self.pub_diag.publish(diag.array([st], stamp=self.get_clock().now().to_msg()))

    def shutdown(self):
        """Stop the reader thread and close the port (run_node calls it before
        ``destroy_node``; safe to call repeatedly). The sensor link has no outputs to zero.
        """
        core = getattr(self, 'core', None)      # None: the constructor refused the parameters
        if core is not None:
            core.close()

    def destroy_node(self):
        """Stop the reader thread and close the port, then destroy the node."""
        self.shutdown()
        return super().destroy_node()


def main(args=None):
    """Entry point (console script ``sensor_link_driver``); returns the process exit code.

    :func:`testbed_common.nodes.runner.run_node` on the suite's executor: spins until SIGINT or
    SIGTERM, then :meth:`SensorLinkDriver.shutdown` with every further signal ignored; exit
    code 0 (no traceback at any moment), 2 with an error naming a bad parameter (its file, key
    and rule).
    """
    return run_node(SensorLinkDriver, args, NODE_NAME)


if __name__ == '__main__':
    sys.exit(main())
