"""Attitude estimator node: GY-80 imu/data_raw + imu/mag -> imu/data (REP-145), MEKF core.

Thin rclpy wrapper around :class:`attitude_control.estimation.mekf.MEKF` (docs/estimation.md).

Topics (relative names; remap the namespace with ``imu:=...``), sensor-data QoS:

* subscribes ``imu/data_raw`` (sensor_msgs/Imu: body rates rad/s, specific force m/s^2) and
  ``imu/mag`` (sensor_msgs/MagneticField, T);
* publishes ``imu/data`` (sensor_msgs/Imu): orientation of the body (``frame_id``, default
  ``imu_link``) in the lab frame as ROS x, y, z, w (:func:`quaternion.to_xyzw`), the 3x3
  attitude-error covariance of the filter (rad^2, about the body/imu axes, row-major), the
  bias-corrected angular velocity (its covariance: the input's, or the datasheet white noise
  when the input has none, plus the bias covariance), and the input linear acceleration and its
  covariance unchanged;
* publishes ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, every ``diagnostics_period_s``):
  bias estimate, attitude sigma, NIS statistics, accepted and rejected updates per cause.

Input plausibility (:mod:`attitude_control.estimation.imu_checks`): a sample that is not
finite, beyond ``gyro_max_rad_s`` / ``accel_max_m_s2`` / ``mag_max_T`` (per component), stamped
before the last accepted one of its topic or more than ``stamp_jump_max_s`` after it, is never
given to the MEKF (its state stays exactly as if the sample had not been sent). It is counted
(``rejected imu/data_raw out_of_bounds`` etc.: every topic x cause declared up front), logged
as a throttled warning naming topic and reason, and /diagnostics is ERROR with that reason while
rejections keep coming within a diagnostics period (back to OK by itself afterwards; the
``last_rejection`` key keeps the reason). The filter's older counters (``rejected_out_of_order``,
``rejected_gyro_range``, ``rejected_*_nonfinite``, ``rejected_time_invalid``) count the same
events whichever of the two caught them. A restarted source (stamps consistently back) re-anchors
after a few samples and restarts the filter.

Timing: the filter runs on the header stamps. A magnetometer message is applied at its own stamp:
it waits until an IMU message with a later or equal stamp arrives, the filter propagates to the
magnetometer stamp (gyro held), applies it, then propagates to the IMU stamp.

Parameters: :data:`attitude_control.estimation.estimator_schema.SCHEMA` (units, ranges,
defaults; they build an :class:`~attitude_control.estimation.estimator_schema.EstimatorConfig`),
declared by testbed_common's NodeParameters: the parameter files and ``-p`` overrides are
checked before the node starts (a bad file refuses the start naming file, key and rule, exit
code 2), the effective values are logged with their sources; all are read-only.

Run: ``estimator --ros-args --params-file config/estimator.yaml`` (or
``python -m attitude_control.nodes.estimator_node``).
"""
import math
import sys

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Imu, MagneticField

from testbed_common.nodes.parameters import NodeParameters

from testbed_common import quaternion as qa
from attitude_control.estimation import imu_checks
from attitude_control.estimation.mekf import MEKF, REJECTION_KEYS
from attitude_control.estimation.estimator_schema import estimator_config, SCHEMA
from testbed_common.nodes import diagnostics as diag
from testbed_common.nodes import topics
from testbed_common.nodes.runner import run_node

DEG = math.pi / 180.0


def stamp_s(header):
    """Header stamp in seconds (float)."""
    return header.stamp.sec + 1e-9 * header.stamp.nanosec


class EstimatorNode(Node):
    """MEKF attitude estimator node (see module docstring)."""

    def __init__(self, **kwargs):
        """Declare the parameters, build the filter, create the topics and timer."""
        super().__init__('estimator', **kwargs)
        overrides = {p.name: p.value for p in kwargs.get('parameter_overrides', [])}
        self.parameters = NodeParameters(self, SCHEMA, overrides=overrides)  # all read-only
        cfg = self.cfg = estimator_config(self.parameters.values)
        self.frame_id = cfg.frame_id
        self.params = cfg.mekf
        self.filter = MEKF(self.params)
        self.checks = imu_checks.ImuInputChecks(cfg.limits)
        self._rejected_at_last_diag = 0
        self.gyro_var = cfg.gyro_variance_rad2_s2
        self.input_timeout_s = cfg.input_timeout_s
        self.pending_mag = []          # (stamp_s, (x, y, z)) waiting for a later IMU stamp
        self.counts = dict(imu_received=0, mag_received=0, published=0, mag_queue_overflow=0)
        self.last_input_wall = None
        keep_all = cfg.keep_all_outputs
        self.pub = self.create_publisher(Imu, 'imu/data', topics.LOCKSTEP_QOS if keep_all
                                         else qos_profile_sensor_data)
        self._send = topics.publish_held if keep_all else topics.publish_now
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(Imu, 'imu/data_raw', self.on_imu, qos_profile_sensor_data)
        self.create_subscription(MagneticField, 'imu/mag', self.on_mag, qos_profile_sensor_data)
        # the steady clock: with use_sim_time the simulated clock stops with the plant, and the
        # diagnostics must not; a change of level goes out within 0.1 s
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(cfg.diagnostics_period_s, self.publish_diagnostics, clock=steady)
        self.create_timer(0.1, self._publish_on_change, clock=steady)
        self._last_level = None
        self.parameters.log_effective()

    # ------------------------------------------------------------------ callbacks
    def on_mag(self, msg):
        """Check a magnetometer reading, queue it until an IMU sample at or after its stamp."""
        self.counts['mag_received'] += 1
        m = msg.magnetic_field
        t, field = stamp_s(msg.header), (m.x, m.y, m.z)
        verdict = self.checks.mag(t, field)
        if not verdict.ok:
            self.get_logger().warning(self._rejection_text(verdict.rejection),
                                      throttle_duration_sec=1.0)
            return
        if verdict.reanchored == 'back':
            self.pending_mag = []        # readings of the old time base would wait for ever
        self.pending_mag.append((t, field))
        if len(self.pending_mag) > 50:
            self.pending_mag.pop(0)
            self.counts['mag_queue_overflow'] += 1

    def on_imu(self, msg):
        """Run the filter to this IMU stamp and publish imu/data."""
        self.counts['imu_received'] += 1
        self.last_input_wall = self.get_clock().now()
        t = stamp_s(msg.header)
        w, a = msg.angular_velocity, msg.linear_acceleration
        gyro, accel = (w.x, w.y, w.z), (a.x, a.y, a.z)
        verdict = self.checks.imu(t, gyro, accel)
        if not verdict.ok:               # never reaches the filter
            self.get_logger().warning(self._rejection_text(verdict.rejection),
                                      throttle_duration_sec=1.0)
            return
        if verdict.reanchored == 'back':
            self._restart_filter(t)
        f = self.filter
        due = [m for m in self.pending_mag if m[0] <= t]
        self.pending_mag = [m for m in self.pending_mag if m[0] > t]
        due.sort(key=lambda m: m[0])
        latest_mag = None
        for t_m, mag in due:
            if f.valid:
                if f.predict(t_m):
                    f.update_mag(mag)
            else:
                latest_mag = mag
        ok = f.step(t, gyro, accel, latest_mag if not f.valid else None)
        if ok and f.valid:
            self.publish_estimate(msg, gyro)

    def _rejection_text(self, rej):
        return (f'rejected {rej.topic} ({rej.cause}): {rej.reason}; not given to the filter '
                f'[{self.checks.counters[rej.key]} so far]')

    def _restart_filter(self, t):
        """imu/data_raw time went back for good (a restarted source): a fresh filter (the
        counters carry on), re-initialised by TRIAD from the next accel + mag pair.
        """
        counters = self.filter.counters
        self.filter = MEKF(self.params)
        self.filter.counters.update(counters)
        near = self.checks.limits.stamp_jump_max_s       # keep the new time base's readings
        self.pending_mag = [m for m in self.pending_mag if abs(m[0] - t) <= near]
        self.get_logger().warning(f'imu/data_raw stamps went back to {t:.6f} s and stayed: '
                                  'filter restarted')

    def publish_estimate(self, raw, gyro):
        """Publish the estimate for the IMU message ``raw`` (REP-145 imu/data)."""
        f = self.filter
        out = Imu()
        out.header.stamp = raw.header.stamp
        out.header.frame_id = self.frame_id
        x, y, z, w = qa.to_xyzw(f.q)
        out.orientation.x, out.orientation.y, out.orientation.z, out.orientation.w = x, y, z, w
        out.orientation_covariance = [float(v) for v in f.attitude_covariance_rad2.ravel()]
        rate = f.corrected_rate_rad_s(gyro)
        if not np.all(np.isfinite(rate)):
            rate = np.full(3, math.nan)      # a rejected gyro reading is not made up
        out.angular_velocity.x, out.angular_velocity.y, out.angular_velocity.z = (
            float(v) for v in rate)
        cov_in = np.asarray(raw.angular_velocity_covariance, dtype=float).reshape(3, 3)
        if not (cov_in[0, 0] >= 0.0 and np.all(np.isfinite(cov_in)) and np.any(cov_in)):
            cov_in = np.eye(3) * self.gyro_var
        out.angular_velocity_covariance = [float(v) for v in (cov_in + f.P[3:, 3:]).ravel()]
        out.linear_acceleration = raw.linear_acceleration
        out.linear_acceleration_covariance = raw.linear_acceleration_covariance
        self._send(self.pub, out)
        self.counts['published'] += 1

    # ------------------------------------------------------------------ diagnostics
    def diagnostic_status(self):
        """DiagnosticStatus of the estimator (level, message, key values)."""
        f = self.filter
        b = f.bias_rad_s / DEG
        sig_att = math.degrees(math.sqrt(max(0.0, float(np.trace(f.attitude_covariance_rad2)))))
        sig_b = math.degrees(math.sqrt(max(0.0, float(np.trace(f.P[3:, 3:])))))
        vals = {'initialised': f.valid, 'gyro_bias_x_dps': b[0], 'gyro_bias_y_dps': b[1],
                'gyro_bias_z_dps': b[2], 'gyro_bias_sigma_dps': sig_b,
                'attitude_sigma_deg': sig_att,
                'nis_accel_last': f.nis['accel'].last, 'nis_accel_mean': f.nis['accel'].mean,
                'nis_mag_last': f.nis['mag'].last, 'nis_mag_mean': f.nis['mag'].mean,
                'accel_accepted': f.counters['accel_accepted'],
                'mag_accepted': f.counters['mag_accepted'], 'reinit': f.counters['reinit'],
                'accel_consecutive_rejections': f.consecutive_rejections['accel'],
                'mag_consecutive_rejections': f.consecutive_rejections['mag'],
                'startup_reference_done': f.startup_done}
        checks = self.checks
        vals.update({f'rejected_{k}': f.counters[k] + checks.filter_equivalent.get(k, 0)
                     for k in REJECTION_KEYS})
        vals.update(checks.counters)
        vals.update({f'stamp_reanchored {t}': n for t, n in checks.reanchors.items()})
        last = checks.last_rejection
        vals['last_rejection'] = self._rejection_text(last) if last else 'none'
        vals.update(self.counts)
        now = self.get_clock().now()
        if checks.rejected_total != self._rejected_at_last_diag:
            level, message = diag.ERROR, (f'rejected {last.topic} ({last.cause}): '
                                          f'{last.reason}')
        elif self.last_input_wall is None:
            level, message = diag.STALE, 'waiting for imu/data_raw'
        elif (now - self.last_input_wall).nanoseconds * 1e-9 > self.input_timeout_s:
            level, message = diag.ERROR, 'no imu/data_raw'
        elif not f.valid:
            level, message = diag.WARN, 'initialising (waiting for valid accel + mag)'
        elif f.consecutive_rejections['mag'] > 100:
            level, message = diag.WARN, 'magnetometer rejected (disturbed field?)'
        elif f.consecutive_rejections['accel'] > 100:
            level, message = diag.WARN, 'accelerometer rejected (dynamic acceleration?)'
        else:
            level, message = diag.OK, 'tracking'
        return diag.status('estimator: attitude MEKF', level, message, hardware_id='gy80',
                           values=vals)

    def _publish_on_change(self):
        """10 Hz: publish at once when the level changed (the rejection window of
        :meth:`publish_diagnostics` is not restarted by this).
        """
        status = self.diagnostic_status()
        if status.level != self._last_level:
            self._publish(status)

    def publish_diagnostics(self):
        """Publish /diagnostics (ERROR while inputs were rejected since the last one)."""
        status = self.diagnostic_status()
        self._rejected_at_last_diag = self.checks.rejected_total
        self._publish(status)

    def _publish(self, status):
        self._last_level = status.level
        self.pub_diag.publish(diag.array([status], stamp=self.get_clock().now().to_msg()))


def main(args=None):
    """Entry point (console script ``estimator``)."""
    return run_node(EstimatorNode, args, 'estimator')


if __name__ == '__main__':
    sys.exit(main())
