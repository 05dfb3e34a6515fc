"""The estimator node's parameters, described once (:data:`SCHEMA`), and the configuration
they build (:class:`EstimatorConfig`; pure, no rclpy).

The node (:mod:`attitude_control.nodes.estimator_node`) declares :data:`SCHEMA` with
testbed_common.nodes.parameters (descriptors, parameter-file and ``-p`` checks at start naming
file, key and rule); config/estimator.yaml is the lab file. Defaults: the GY-80 datasheets
(L3G4200D, ADXL345, HMC5883L; docs/estimation.md, section 6); those in the filter's own units
are taken from :class:`~.mekf.MekfParams` and :class:`~.imu_checks.ImuLimits` (written there
once). The unit of each parameter is also in its name (config files and tests use those
names).

Every parameter is read-only (set at start-up): the noise densities and initial sigmas are
built into the filter's process-noise cache and initial covariance, the QoS and the timer are
created once, and the start-up reference is measured once; none of them can change safely
between two samples.
"""
from dataclasses import dataclass
import math

from testbed_common.parameters import Param, Schema
from testbed_common.parameters.kinds import double as D
from .imu_checks import ImuLimits
from .mekf import MekfParams

DEG = math.pi / 180.0


def _field(v):
    """'' if the lab-frame field reference is finite and not all zero."""
    if not all(math.isfinite(x) for x in v):
        return f'must be finite, got {v}'
    if not any(v):
        return f'must not be all zero (no field direction), got {v}'
    return ''


#: name -> Param (declaration order; every one read-only).
SCHEMA = Schema('estimator', {
    'frame_id': Param('string', 'imu_link', 'frame_id of imu/data (REP-145 default imu_link)'),
    'gyro_noise_density_dps_sqrtHz': D(0.03, 'L3G4200D rate noise density',
                                       'deg/s/sqrt(Hz)', ge=1e-4, le=10.0),
    'gyro_bandwidth_Hz': D(50.0, 'gyro noise bandwidth for the angular_velocity covariance '
                           'when imu/data_raw gives none', 'Hz', ge=0.1, le=1000.0),
    'gyro_bias_rw_dps_s_sqrtHz': D(2e-3, 'gyro bias random-walk density (0: a constant bias)',
                                   'deg/s^2/sqrt(Hz)', ge=0.0, le=10.0),
    'gyro_max_rad_s': D(ImuLimits.gyro_max_rad_s, 'imu/data_raw samples with an angular '
                        'velocity component above this are rejected before the filter (which '
                        'also drops a gyro reading whose norm exceeds it)', 'rad/s', ge=0.1,
                        le=1000.0),
    'accel_max_m_s2': D(ImuLimits.accel_max_m_s2, 'imu/data_raw samples with a specific-force '
                        'component above this are rejected (160 = 16 g, the largest range of '
                        'the ADXL345)', 'm/s^2', ge=1.0, le=10000.0),
    'mag_max_T': D(ImuLimits.mag_max_T, 'imu/mag samples with a field component above this are '
                   'rejected (Earth ~5e-5 T; the HMC5883L saturates at 8.1e-4 T)', 'T', ge=1e-6,
                   le=0.1),
    'stamp_jump_max_s': D(ImuLimits.stamp_jump_max_s, 'a sample stamped more than this after '
                          'the last accepted one of its topic is rejected (one going back '
                          'always is)', 's', ge=0.001, le=1e6),
    'accel_noise_rad': D(MekfParams.accel_noise_rad, 'accelerometer direction noise (1 sigma; '
                         'ADXL345: 4.3 mg/g)', 'rad', ge=1e-5, le=1.0),
    'mag_noise_rad': D(MekfParams.mag_noise_rad, 'magnetometer direction noise (1 sigma; '
                       'HMC5883L 2 mG/0.47 G)', 'rad', ge=1e-5, le=1.0),
    'accel_gate_chi2': D(MekfParams.accel_gate_chi2, 'chi-square gate on the accelerometer NIS '
                         '(3 dof, p=0.999)', '', ge=0.1, le=1e9),
    'mag_gate_chi2': D(MekfParams.mag_gate_chi2, 'chi-square gate on the magnetometer NIS (3 '
                       'dof, p=0.999)', '', ge=0.1, le=1e9),
    'accel_norm_tol': D(MekfParams.accel_norm_tol, 'reject accel when ||a| - g| > tol g '
                        '(dynamic acceleration); 0 would reject every reading', '', gt=0.0,
                        le=100.0),
    'mag_norm_tol': D(MekfParams.mag_norm_tol, 'reject mag when ||m| - |B|| > tol |B| '
                      '(wheel-motor field); 0 would reject every reading', '', gt=0.0,
                      le=100.0),
    'gravity_m_s2': D(MekfParams.gravity_m_s2, 'local gravity', 'm/s^2', ge=9.7, le=9.9),
    'mag_reference_lab_t': Param('double_array', list(MekfParams.mag_reference_lab_T),
                                 'local magnetic field in lab axes (x along its horizontal '
                                 'part, z up)', 'T', length=3, check=_field,
                                 check_text='finite, not all zero'),
    'mag_reference_from_startup': Param('bool', MekfParams.mag_reference_from_startup,
                                        'measure the field inclination and magnitude from the '
                                        'first startup_samples accel/mag pairs'),
    'startup_samples': Param('integer', MekfParams.startup_samples, 'accel/mag pairs averaged '
                             'for the start-up field reference', ge=1, le=1000000),
    'init_attitude_sigma_deg': D(2.0, 'attitude sigma after TRIAD initialisation', 'deg',
                                 ge=0.01, le=90.0),
    'init_bias_sigma_dps': D(5.0, 'initial gyro-bias sigma (zero-rate level +-10 dps)',
                             'deg/s', ge=0.001, le=100.0),
    'max_gap_s': D(MekfParams.max_gap_s, 'longer gaps between samples re-initialise the '
                   'attitude by TRIAD', 's', ge=0.001, le=100.0),
    'diagnostics_period_s': D(1.0, 'period of /diagnostics', 's', ge=0.05, le=60.0),
    'keep_all_outputs': Param('bool', False, 'lockstep runs: publish imu/data reliable '
                              'keep-all, so the controller never loses a period; a reader that '
                              'falls behind holds the loop back; false: sensor-data QoS'),
    'input_timeout_s': D(1.0, 'no imu/data_raw for this long: diagnostics ERROR', 's',
                         ge=0.01, le=600.0),
})
assert not SCHEMA.settable()


def mekf_params(values):
    """The filter's :class:`~.mekf.MekfParams` of ``values`` (SCHEMA's names, SI inside)."""
    v = values
    return MekfParams(
        gyro_noise_density_rad_s_sqrtHz=v['gyro_noise_density_dps_sqrtHz'] * DEG,
        gyro_bias_rw_rad_s2_sqrtHz=v['gyro_bias_rw_dps_s_sqrtHz'] * DEG,
        gyro_max_rad_s=v['gyro_max_rad_s'],
        accel_noise_rad=v['accel_noise_rad'], mag_noise_rad=v['mag_noise_rad'],
        accel_gate_chi2=v['accel_gate_chi2'], mag_gate_chi2=v['mag_gate_chi2'],
        accel_norm_tol=v['accel_norm_tol'], mag_norm_tol=v['mag_norm_tol'],
        gravity_m_s2=v['gravity_m_s2'],
        mag_reference_lab_T=tuple(float(x) for x in v['mag_reference_lab_t']),
        mag_reference_from_startup=v['mag_reference_from_startup'],
        startup_samples=v['startup_samples'],
        init_attitude_sigma_rad=v['init_attitude_sigma_deg'] * DEG,
        init_bias_sigma_rad_s=v['init_bias_sigma_dps'] * DEG, max_gap_s=v['max_gap_s'])


def imu_limits(values):
    """The input plausibility :class:`~.imu_checks.ImuLimits` of ``values``."""
    return ImuLimits(gyro_max_rad_s=values['gyro_max_rad_s'],
                     accel_max_m_s2=values['accel_max_m_s2'], mag_max_T=values['mag_max_T'],
                     stamp_jump_max_s=values['stamp_jump_max_s'])


def gyro_variance(values):
    """Per-axis variance of the gyro white noise over its bandwidth, (rad/s)^2: the
    angular_velocity covariance when imu/data_raw gives none.
    """
    return (values['gyro_noise_density_dps_sqrtHz'] * DEG) ** 2 * values['gyro_bandwidth_Hz']


@dataclass(frozen=True)
class EstimatorConfig:
    """Everything the estimator node runs with, checked (:func:`estimator_config`).

    Attributes:
        frame_id: frame_id of imu/data.
        mekf: the filter's tuning (SI).
        limits: the input plausibility bounds (SI).
        gyro_variance_rad2_s2: per-axis angular_velocity variance when imu/data_raw gives
            none, (rad/s)^2.
        input_timeout_s: no imu/data_raw for this long: diagnostics ERROR, s.
        diagnostics_period_s: period of /diagnostics, s.
        keep_all_outputs: publish imu/data reliable keep-all (lockstep runs).
    """

    frame_id: str
    mekf: MekfParams
    limits: ImuLimits
    gyro_variance_rad2_s2: float
    input_timeout_s: float
    diagnostics_period_s: float
    keep_all_outputs: bool


def estimator_config(values):
    """The :class:`EstimatorConfig` of checked ``values`` (SCHEMA's names)."""
    return EstimatorConfig(frame_id=values['frame_id'], mekf=mekf_params(values),
                           limits=imu_limits(values),
                           gyro_variance_rad2_s2=gyro_variance(values),
                           input_timeout_s=values['input_timeout_s'],
                           diagnostics_period_s=values['diagnostics_period_s'],
                           keep_all_outputs=values['keep_all_outputs'])
