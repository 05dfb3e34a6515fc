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

Timing: the filter runs on the header stamps. A magnetometer message is applied at its own stamp:
it waits until an IMU message with a later or equal stamp arrives, the filter propagates to the
magnetometer stamp (gyro held), applies it, then propagates to the IMU stamp.

Run: ``estimator --ros-args --params-file config/estimator.yaml`` (or
``python -m attitude_control.nodes.estimator_node``).
"""
import math
import sys

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from sensor_msgs.msg import Imu, MagneticField

from attitude_control import quaternion as qa
from attitude_control.estimation.mekf import MEKF, MekfParams, REJECTION_KEYS
from . import conversions as conv
from . import topics
from .runner import run_node

DEG = math.pi / 180.0


def _fr(lo, hi):
    return {'floating_point_range': [FloatingPointRange(from_value=float(lo),
                                                        to_value=float(hi), step=0.0)]}


def _ir(lo, hi):
    return {'integer_range': [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]}


# name: (default, description, range). Defaults: GY-80 datasheets (NOTES.md s.2).
PARAMETERS = {
    'frame_id': ('imu_link', 'frame_id of imu/data (REP-145 default imu_link)', {}),
    'gyro_noise_density_dps_sqrtHz': (0.03, 'L3G4200D rate noise density, dps/sqrt(Hz)',
                                      _fr(1e-4, 10.0)),
    'gyro_bandwidth_Hz': (50.0, 'gyro noise bandwidth for the angular_velocity covariance when '
                          'imu/data_raw gives none, Hz', _fr(0.1, 1000.0)),
    'gyro_bias_rw_dps_s_sqrtHz': (2e-3, 'gyro bias random-walk density, dps/s/sqrt(Hz)',
                                  _fr(0.0, 10.0)),
    'gyro_max_rad_s': (10.0, 'gyro readings above this magnitude are rejected, rad/s',
                       _fr(0.1, 1000.0)),
    'accel_noise_rad': (5e-3, 'accelerometer direction noise (1 sigma), rad (ADXL345: 4.3 mg/g)',
                        _fr(1e-5, 1.0)),
    'mag_noise_rad': (5e-3, 'magnetometer direction noise (1 sigma), rad (HMC5883L 2 mG/0.47 G)',
                      _fr(1e-5, 1.0)),
    'accel_gate_chi2': (16.27, 'chi-square gate on the accelerometer NIS (3 dof, p=0.999)',
                        _fr(0.1, 1e9)),
    'mag_gate_chi2': (16.27, 'chi-square gate on the magnetometer NIS (3 dof, p=0.999)',
                      _fr(0.1, 1e9)),
    'accel_norm_tol': (0.05, 'reject accel when ||a| - g| > tol g (dynamic acceleration)',
                       _fr(0.0, 100.0)),
    'mag_norm_tol': (0.10, 'reject mag when ||m| - |B|| > tol |B| (wheel-motor field)',
                     _fr(0.0, 100.0)),
    'gravity_m_s2': (9.80665, 'local gravity, m/s^2', _fr(9.7, 9.9)),
    'mag_reference_lab_t': ([2.2e-5, 0.0, -4.2e-5], 'local magnetic field in lab axes '
                            '(x along its horizontal part, z up), T', {}),
    'mag_reference_from_startup': (True, 'measure the field inclination and magnitude from the '
                                   'first startup_samples accel/mag pairs', {}),
    'startup_samples': (100, 'accel/mag pairs averaged for the start-up field reference',
                        _ir(1, 1000000)),
    'init_attitude_sigma_deg': (2.0, 'attitude sigma after TRIAD initialisation, deg',
                                _fr(0.01, 90.0)),
    'init_bias_sigma_dps': (5.0, 'initial gyro-bias sigma, dps (zero-rate level +-10 dps)',
                            _fr(0.001, 100.0)),
    'max_gap_s': (0.5, 'longer gaps between samples re-initialise the attitude by TRIAD, s',
                  _fr(0.001, 100.0)),
    'diagnostics_period_s': (1.0, 'period of /diagnostics, s', _fr(0.05, 60.0)),
    'keep_all_outputs': (False, 'lockstep runs: publish imu/data reliable keep-all, so the '
                         'controller never loses a period; a reader that falls behind holds '
                         'the loop back; false: sensor-data QoS', {}),
    'input_timeout_s': (1.0, 'no imu/data_raw for this long: diagnostics ERROR, s',
                        _fr(0.01, 600.0)),
}


def stamp_s(header):
    """Header stamp in seconds (float)."""
    return header.stamp.sec + 1e-9 * header.stamp.nanosec


class EstimatorNode(Node):
    """MEKF attitude estimator node (see module docstring)."""

    def __init__(self, **kwargs):
        """Declare the parameters, build the filter, create the topics and timer."""
        super().__init__('estimator', **kwargs)
        for name, (default, text, rng) in PARAMETERS.items():
            self.declare_parameter(name, default,
                                   ParameterDescriptor(description=text, read_only=True, **rng))
        g = {name: self.get_parameter(name).value for name in PARAMETERS}
        self.frame_id = g['frame_id']
        ref = [float(v) for v in g['mag_reference_lab_t']]
        if len(ref) != 3 or not all(map(math.isfinite, ref)) or np.linalg.norm(ref) == 0.0:
            raise ValueError('mag_reference_lab_t must be 3 finite values, not all zero')
        self.params = MekfParams(
            gyro_noise_density_rad_s_sqrtHz=g['gyro_noise_density_dps_sqrtHz'] * DEG,
            gyro_bias_rw_rad_s2_sqrtHz=g['gyro_bias_rw_dps_s_sqrtHz'] * DEG,
            gyro_max_rad_s=g['gyro_max_rad_s'],
            accel_noise_rad=g['accel_noise_rad'], mag_noise_rad=g['mag_noise_rad'],
            accel_gate_chi2=g['accel_gate_chi2'], mag_gate_chi2=g['mag_gate_chi2'],
            accel_norm_tol=g['accel_norm_tol'], mag_norm_tol=g['mag_norm_tol'],
            gravity_m_s2=g['gravity_m_s2'], mag_reference_lab_T=tuple(ref),
            mag_reference_from_startup=g['mag_reference_from_startup'],
            startup_samples=g['startup_samples'],
            init_attitude_sigma_rad=g['init_attitude_sigma_deg'] * DEG,
            init_bias_sigma_rad_s=g['init_bias_sigma_dps'] * DEG, max_gap_s=g['max_gap_s'])
        self.filter = MEKF(self.params)
        self.gyro_var = (g['gyro_noise_density_dps_sqrtHz'] * DEG) ** 2 * g['gyro_bandwidth_Hz']
        self.input_timeout_s = g['input_timeout_s']
        self.pending_mag = []          # (stamp_s, (x, y, z)) waiting for a later IMU stamp
        self.counts = dict(imu_received=0, mag_received=0, published=0, mag_queue_overflow=0)
        self.last_input_wall = None
        keep_all = g['keep_all_outputs']
        self.pub = self.create_publisher(Imu, 'imu/data', topics.LOCKSTEP_QOS if keep_all
                                         else qos_profile_sensor_data)
        self._send = topics.publish_held if keep_all else topics.publish_now
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(Imu, 'imu/data_raw', self.on_imu, qos_profile_sensor_data)
        self.create_subscription(MagneticField, 'imu/mag', self.on_mag, qos_profile_sensor_data)
        self.create_timer(g['diagnostics_period_s'], self.publish_diagnostics)

    # ------------------------------------------------------------------ callbacks
    def on_mag(self, msg):
        """Queue a magnetometer reading until an IMU sample at or after its stamp."""
        self.counts['mag_received'] += 1
        m = msg.magnetic_field
        self.pending_mag.append((stamp_s(msg.header), (m.x, m.y, m.z)))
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
        vals.update({f'rejected_{k}': f.counters[k] for k in REJECTION_KEYS})
        vals.update(self.counts)
        now = self.get_clock().now()
        if self.last_input_wall is None:
            level, message = conv.STALE, 'waiting for imu/data_raw'
        elif (now - self.last_input_wall).nanoseconds * 1e-9 > self.input_timeout_s:
            level, message = conv.ERROR, 'no imu/data_raw'
        elif not f.valid:
            level, message = conv.WARN, 'initialising (waiting for valid accel + mag)'
        elif f.consecutive_rejections['mag'] > 100:
            level, message = conv.WARN, 'magnetometer rejected (disturbed field?)'
        elif f.consecutive_rejections['accel'] > 100:
            level, message = conv.WARN, 'accelerometer rejected (dynamic acceleration?)'
        else:
            level, message = conv.OK, 'tracking'
        return conv.status('estimator: attitude MEKF', level, message, vals, hardware_id='gy80')

    def publish_diagnostics(self):
        """Publish /diagnostics."""
        self.pub_diag.publish(conv.diagnostic_array(self.get_clock().now().to_msg(),
                                                    [self.diagnostic_status()]))


def main(args=None):
    """Entry point (console script ``estimator``)."""
    return run_node(EstimatorNode, args, 'estimator')


if __name__ == '__main__':
    sys.exit(main())
