"""The plant node's pure logic: ROS parameter validation and the lockstep/realtime runtime.

No rclpy: :mod:`sim_plant.plant_schema` and :mod:`sim_plant.plant_runtime` are driven directly
with wall times chosen by the test.
"""
import math

import numpy as np
import pytest
import yaml

from testbed_common import quaternion as Q
from testbed_common.validation import ConfigError
from sim_plant import plant_schema
from sim_plant.plant import Plant
from sim_plant.sensors import DEG
from sim_plant.plant_runtime import parse_command, SimRuntime, ZERO_V
from testbed_bringup.node_parameters_from_scenario import flat_parameters
from testbed_common.testing.paths import CONFIG  # noqa: I100

YAML = CONFIG / 'sim_plant.yaml'
FIG6 = CONFIG / 'scenarios' / 'fig6.yaml'


def yaml_values(**over):
    values = flat_parameters(yaml.safe_load(YAML.read_text())['/**/sim_plant']['ros__parameters'])
    values.update({k.replace('__', '.'): v for k, v in over.items()})
    return values


def config(**over):
    return plant_schema.load(yaml_values(**over))


def ideal(**over):
    """Noise and quantisation off: every output is the plant's float state."""
    return config(**{'sensors__noise': False, 'sensors__encoder_quantisation': False, **over})


def reference_plant(cfg):
    return Plant(cfg.plant, cfg.initial_state.copy(), period_s=cfg.period_s,
                 substeps=cfg.substeps, disturbance=cfg.disturbance)


def start_lockstep(rt, wall=0.0):
    """Run the start-up: graph ready at ``wall``, t0 after the grace; returns (t0, wall)."""
    assert rt.lockstep_poll(wall, True) is None
    wall += rt.cfg.start_grace_s
    snap = rt.lockstep_poll(wall, True)
    assert snap is not None and snap.k == 0 and snap.stamp_ns == 0
    return snap, wall


# ---------------------------------------------------------------------- parameters
def test_yaml_is_the_fig6_scenario():
    from testbed_bringup.scenario_config import load_scenario
    sc = load_scenario(FIG6)
    cfg = config()
    for name in ('J', 'J_w', 'T_m', 'K_G'):
        np.testing.assert_array_equal(getattr(cfg.plant, name), getattr(sc.plant, name))
    assert (cfg.plant.e_max, cfg.plant.damping) == (sc.plant.e_max, sc.plant.damping)
    np.testing.assert_array_equal(cfg.initial_state.q, sc.initial_state.q)
    np.testing.assert_array_equal(cfg.initial_state.omega, 0.0)
    np.testing.assert_array_equal(cfg.initial_state.Omega, 0.0)
    for t in (0.0, 1.234, 50.0, 99.99):
        assert cfg.disturbance(t, cfg.initial_state.q) == sc.disturbance(t, sc.initial_state.q)
    tau = cfg.disturbance(10.0, None)
    assert tau == pytest.approx((0.03 * math.cos(0.3), 0.03 * math.sin(0.3),
                                 -0.03 * math.cos(0.3)), abs=1e-15)
    assert (cfg.control_rate_hz, cfg.substeps, cfg.time_mode) == (100.0, 5, 'lockstep')
    assert cfg.period_s == sc.simulation.period_s
    # the defaults of the table are the same physics
    d = plant_schema.load({'initial.euler_321_deg': [-5.0, 5.0, 0.0]})
    np.testing.assert_array_equal(d.plant.J, cfg.plant.J)
    np.testing.assert_array_equal(d.initial_state.q, cfg.initial_state.q)


def test_every_parameter_has_a_description_and_the_yaml_names_exist():
    for name, p in plant_schema.SCHEMA:
        kinds = ('double', 'integer', 'bool', 'string', 'double_array')
        assert p.description and p.kind in kinds, name
        if p.kind in ('double', 'integer') and p.ge is not None:
            assert p.ge <= p.default <= p.le, name
    assert set(yaml_values()) <= set(plant_schema.SCHEMA.params)


@pytest.mark.parametrize('name, value, text', [
    ('plant.J_kg_m2', [0.4, 0.1, 0.0, 0.0, 3.3, 0.0, 0.0, 0.0, 3.3], 'must be symmetric'),
    ('plant.J_kg_m2', [0.4, 0.0, 0.0, 0.0, -3.3, 0.0, 0.0, 0.0, 3.3], 'positive definite'),
    ('plant.J_kg_m2', [0.4, 0.0, 0.0], '3x3'),
    ('plant.J_w_kg_m2', [0.00172, 0.0, 0.00172], 'must be > 0'),
    ('plant.T_m_s', [6.0, float('nan'), 6.0], 'finite'),
    ('plant.e_max_V', 'forty', 'must be a number'),
    ('plant.e_max_V', float('nan'), 'finite'),
    ('plant.damping', 'sticky', 'unknown value'),
    ('initial.q_wxyz', [1.0, 0.0, 0.0, 0.2], 'unit quaternion'),
    ('initial.euler_321_deg', [0.0, 95.0, 0.0], 'pitch'),
    ('initial.omega_rad_s', [0.0, 0.0], 'must have 3 elements'),
    ('control_rate_hz', 'fast', 'must be a number'),
    ('control_rate_hz', 0.0, '>='),
    ('substeps', 2.5, 'integer'),
    ('time_mode', 'warp', "unknown value 'warp'"),
    ('command_timeout_s', -1.0, '>='),
    ('publish_clock', 'yes', 'true or false'),
    ('sensors.imu_rate_hz', 150.0, 'integer multiple'),
    ('sensors.imu_rate_hz', 200.0, 'substeps (5) must be a multiple of 2'),
    ('sensors.seed', -3, '>='),
    ('sensors.encoder_spike_probability', 2.0, '<='),
    ('disturbance.harmonic.amplitude_Nm', [0.03, 'x', 0.0], 'must be a number'),
    ('disturbance.cm_offset.mass_kg', -1.0, '>='),
    ('no_such_parameter', 1.0, 'unknown parameter'),
])
def test_bad_parameter_names_the_parameter(name, value, text):
    over = {name.replace('.', '__'): value}
    if name == 'initial.q_wxyz':
        over['initial__euler_321_deg'] = None        # the yaml gives Euler angles
    with pytest.raises(ConfigError) as err:
        plant_schema.load(yaml_values(**over))
    msg = str(err.value)
    assert msg.startswith(f'ROS parameters: {name}') and text in msg, msg


def test_attitude_either_quaternion_or_euler():
    with pytest.raises(ConfigError, match='initial.q_wxyz: give either'):
        config(initial__q_wxyz=[1.0, 0.0, 0.0, 0.0])
    q = Q.from_euler_321(0.1, 0.2, 0.3)
    cfg = config(initial__euler_321_deg=None, initial__q_wxyz=list(q))
    np.testing.assert_allclose(cfg.initial_state.q, q, atol=1e-15)
    cfg = config(initial__euler_321_deg=None)
    np.testing.assert_array_equal(cfg.initial_state.q, [1.0, 0.0, 0.0, 0.0])


def test_disturbance_terms_map_onto_the_builders():
    cfg = config(disturbance__harmonic__amplitude_Nm=[0.0, 0.0, 0.0],
                 disturbance__constant_Nm=[0.01, 0.0, -0.02],
                 disturbance__cm_offset__mass_kg=50.0,
                 disturbance__cm_offset__r_cm_m=[0.0, 0.0, -0.001])
    q = Q.from_euler_321(0.0, 0.0, math.radians(10.0))     # roll 10 deg: pendulum torque on x
    tau = cfg.disturbance(3.0, q)
    expected_x = 0.01 - 50.0 * 9.80665 * 0.001 * math.sin(math.radians(10.0))
    assert tau[0] == pytest.approx(expected_x, rel=1e-9)
    assert tau[1] == pytest.approx(0.0, abs=1e-15) and tau[2] == pytest.approx(-0.02)
    none = config(disturbance__harmonic__amplitude_Nm=[0.0, 0.0, 0.0])
    assert none.disturbance(1.0, q) == (0.0, 0.0, 0.0)


def test_stamps_are_integer_nanoseconds_without_drift():
    cfg = config()
    assert [cfg.stamp_ns(k) for k in (0, 1, 7, 10 ** 7)] == [0, 10 ** 7, 7 * 10 ** 7, 10 ** 14]
    cfg30 = config(control_rate_hz=30.0)
    assert cfg30.stamp_ns(3) == 10 ** 8 and cfg30.stamp_ns(30 * 10 ** 6) == 10 ** 15
    rt = SimRuntime(cfg30)
    assert all(rt.stamp_ns(k, m) == cfg30.stamp_ns(k, m) for k in range(0, 200, 7)
               for m in (1, 2, 5))


def test_parse_command():
    assert parse_command([1, 2.5, -3]) == ((1.0, 2.5, -3.0), None)
    assert parse_command([1.0, 2.0]) == (None, 'wrong_length')
    assert parse_command([1.0, 2.0, 3.0, 4.0]) == (None, 'wrong_length')
    assert parse_command([1.0, float('inf'), 0.0]) == (None, 'non_finite')
    assert parse_command([1.0, float('nan'), 0.0]) == (None, 'non_finite')
    assert parse_command(['a', 0.0, 0.0]) == (None, 'not_numbers')


# ---------------------------------------------------------------------- lockstep
def test_lockstep_start_waits_for_graph_and_grace():
    rt = SimRuntime(ideal())
    assert rt.lockstep_poll(0.0, False) is None
    assert rt.lockstep_poll(1.0, True) is None          # ready since 1.0
    assert rt.lockstep_poll(1.2, False) is None         # lost again: grace restarts
    assert rt.lockstep_poll(1.3, True) is None
    assert rt.lockstep_poll(1.5, True) is None
    assert rt.lockstep_poll(1.6, True).k == 0
    assert rt.state_text() == 'waiting for the first command'


def test_lockstep_commands_before_start_are_ignored():
    rt = SimRuntime(ideal())
    res = rt.command([1.0, 1.0, 1.0], 0.0)
    assert res.ignored == 'before_start' and res.snapshot is None and rt.k == 0
    assert rt.ignored['before_start'] == 1


def test_lockstep_resends_t0_only_before_the_first_command():
    rt = SimRuntime(config())          # noise on: a resend must repeat the same readings
    t0, wall = start_lockstep(rt)
    assert rt.lockstep_poll(wall + 0.49, True) is None
    again = rt.lockstep_poll(wall + 0.5, True)
    assert again is t0 and rt.resends == 1
    assert rt.lockstep_poll(wall + 0.8, True) is None
    assert rt.lockstep_poll(wall + 1.0, True) is t0 and rt.resends == 2
    assert rt.command([0.0, 0.0, 0.0], wall + 1.1).snapshot.k == 1
    for w in np.arange(wall + 1.2, wall + 10.0, 0.25):
        assert rt.lockstep_poll(w, True) is None
    assert rt.resends == 2 and rt.k == 1


def test_lockstep_one_step_per_command_equals_the_plant():
    cfg = ideal()
    rt = SimRuntime(cfg)
    ref = reference_plant(cfg)
    t0, wall = start_lockstep(rt)
    np.testing.assert_array_equal(t0.q, ref.state.q)
    rng = np.random.default_rng(3)
    angle = np.zeros(3)
    for k in range(1, 201):
        e = rng.uniform(-50.0, 50.0, 3)            # beyond e_max: both clip the same way
        before = ref.state.Omega
        snap = rt.command(list(e), wall + 1e-3 * k).snapshot
        s = ref.step(e)
        angle = angle + 0.01 * (0.5 * (before + s.Omega))
        assert snap.k == k and rt.k == k and snap.stamp_ns == k * 10_000_000
        assert snap.t_s == ref.t
        np.testing.assert_array_equal(snap.q, s.q)
        np.testing.assert_array_equal(snap.omega, s.omega)
        np.testing.assert_array_equal(snap.Omega, s.Omega)
        assert snap.wheel_velocity_rad_s == tuple(s.Omega)
        np.testing.assert_allclose(snap.wheel_position_rad, angle, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(snap.imu_data.q, s.q)
        np.testing.assert_array_equal(snap.imu_data.angular_velocity_rad_s, s.omega)
        assert snap.e_applied_V == ref.last_e_a
        assert len(snap.imu_raw) == 1 and snap.imu_raw[0][0] == snap.stamp_ns
    assert max(abs(v) for v in rt.last_applied_V) <= 40.0


def test_lockstep_duration_stops_and_ignores_commands():
    rt = SimRuntime(ideal(duration_s=0.05))
    _, wall = start_lockstep(rt)
    for k in range(1, 6):
        assert rt.command([1.0, 2.0, 3.0], wall).snapshot.k == k
    assert rt.finished and rt.state_text() == 'finished'
    res = rt.command([1.0, 2.0, 3.0], wall)
    assert res.ignored == 'finished' and res.snapshot is None and rt.k == 5
    level, text, values = rt.status(wall)
    assert (level, text) == (0, 'finished')
    assert values['finished'] is True and values['ignored_finished'] == 1
    assert values['sim_time_s'] == pytest.approx(0.05, abs=1e-15)


def test_lockstep_bad_command_is_rejected_and_steps_at_zero_volts():
    cfg = ideal()
    rt = SimRuntime(cfg)
    ref = reference_plant(cfg)
    _, wall = start_lockstep(rt)
    rt.command([10.0, 10.0, 10.0], wall)
    ref.step((10.0, 10.0, 10.0))
    for bad in ([10.0, 10.0], [10.0, float('nan'), 1.0], [1.0, 2.0, 3.0, 4.0]):
        res = rt.command(bad, wall)
        assert not res.accepted and res.snapshot is not None
        assert res.snapshot.e_applied_V == ZERO_V
        ref.step(ZERO_V)
        np.testing.assert_array_equal(res.snapshot.Omega, ref.state.Omega)
    assert rt.rejected == {'wrong_length': 2, 'non_finite': 1, 'not_numbers': 0}
    _, _, values = rt.status(wall)
    assert values['commands_rejected'] == 3 and values['commands_received'] == 4


def test_lockstep_estop_applies_zero_until_cleared():
    rt = SimRuntime(ideal())
    _, wall = start_lockstep(rt)
    assert rt.command([5.0, 5.0, 5.0], wall).snapshot.e_applied_V == (5.0, 5.0, 5.0)
    assert rt.set_estop(True, 0.0) and not rt.set_estop(True, 0.0)
    assert rt.command([5.0, 5.0, 5.0], wall).snapshot.e_applied_V == ZERO_V
    assert rt.state_text() == 'e-stop' and rt.status(wall)[0] >= 1
    assert not rt.set_estop(False, 0.1) and rt.estop          # a false clears nothing
    assert rt.command([5.0, 5.0, 5.0], wall).snapshot.e_applied_V == ZERO_V
    assert not rt.reset_estop(0.5)[0] and rt.estop            # < 1 s after the last true
    assert rt.reset_estop(1.5)[0] and not rt.estop
    assert rt.command([5.0, 5.0, 5.0], wall).snapshot.e_applied_V == (5.0, 5.0, 5.0)


def test_lockstep_has_no_wall_timeout():
    rt = SimRuntime(ideal())
    _, wall = start_lockstep(rt)
    rt.command([5.0, 5.0, 5.0], wall)
    assert rt.applied_voltage(wall + 100.0) == (5.0, 5.0, 5.0)


# ---------------------------------------------------------------------- realtime
def test_realtime_holds_then_zero_after_timeout():
    cfg = ideal(time_mode='realtime', command_timeout_s=0.1)
    rt = SimRuntime(cfg)
    assert rt.realtime_tick(0.0).k == 0               # the t0 state first
    assert rt.realtime_tick(0.01).e_applied_V == ZERO_V   # no command yet
    rt.command([3.0, -4.0, 5.0], 0.015)
    applied = [rt.realtime_tick(0.02 + 0.01 * i).e_applied_V for i in range(20)]
    # held for 0.1 s of wall time (ticks at 0.02 .. 0.11), then 0 V
    assert applied[:10] == [(3.0, -4.0, 5.0)] * 10 and applied[10:] == [ZERO_V] * 10
    assert rt.state_text() == 'command timeout: 0 V' and rt.timeouts == 10
    rt.command([1.0, 1.0, 1.0], 0.3)
    assert rt.realtime_tick(0.31).e_applied_V == (1.0, 1.0, 1.0)
    assert rt.state_text() == 'running'
    assert rt.k == 22


def test_realtime_commands_do_not_step_and_estop_zeroes():
    rt = SimRuntime(ideal(time_mode='realtime'))
    rt.realtime_tick(0.0)
    for _ in range(5):
        assert rt.command([2.0, 2.0, 2.0], 0.001).snapshot is None
    assert rt.k == 0
    rt.set_estop(True, 0.0)
    assert rt.realtime_tick(0.01).e_applied_V == ZERO_V
    rt.set_estop(False, 0.01)
    assert rt.realtime_tick(0.02).e_applied_V == ZERO_V      # latched: false clears nothing
    assert rt.reset_estop(1.5)[0]
    assert rt.realtime_tick(0.021).e_applied_V == ZERO_V     # the old command is forgotten
    rt.command([2.0, 2.0, 2.0], 0.022)
    assert rt.realtime_tick(0.023).e_applied_V == (2.0, 2.0, 2.0)
    rt.command([1.0], 0.021)                            # malformed: 0 V held
    assert rt.realtime_tick(0.03).e_applied_V == ZERO_V


def test_realtime_rate_and_duration():
    rt = SimRuntime(ideal(time_mode='realtime', duration_s=0.5))
    ticks = [rt.realtime_tick(0.01 * i) for i in range(80)]
    assert sum(t is not None for t in ticks) == 51     # t0 + 50 steps
    assert rt.finished and rt.k == 50
    assert rt.achieved_rate_hz() == pytest.approx(100.0, rel=1e-6)
    assert rt.status(1.0)[2]['target_rate_hz'] == 100.0


# ---------------------------------------------------------------------- sensors
def test_noise_gives_quantised_gyro_accel_and_encoders():
    cfg = config(sensors__seed=7)
    rt = SimRuntime(cfg)
    _, wall = start_lockstep(rt)
    lsb_gyro = 8.75e-3 * DEG
    lsb_accel = 3.9e-3 * 9.80665
    count = 2.0 * math.pi / 4096
    for k in range(30):
        snap = rt.command([20.0, -20.0, 10.0], wall).snapshot
        sample = snap.imu_raw[0][1]
        g = sample.gyro_rad_s / lsb_gyro
        a = sample.accel_m_s2 / lsb_accel
        np.testing.assert_allclose(g, np.rint(g), atol=1e-9)
        np.testing.assert_allclose(a, np.rint(a), atol=1e-9)
        c = np.asarray(snap.wheel_position_rad) / count
        np.testing.assert_allclose(c, np.rint(c), atol=1e-6)
        # imu/data: the gyro reading minus the model's true bias (an ideal bias estimate)
        np.testing.assert_array_equal(snap.imu_data.angular_velocity_rad_s,
                                      sample.gyro_rad_s - rt.sensors.gy80.true_gyro_bias_rad_s)
    bias = rt.sensors.gy80.true_gyro_bias_rad_s
    assert np.all(np.abs(bias) > 0.0)
    assert np.max(np.abs(snap.imu_data.angular_velocity_rad_s - snap.omega)) < 0.02
    assert snap.wheel_velocity_rad_s != tuple(snap.Omega)


def test_noise_off_imu_data_is_exact_and_orientation_noise_is_small():
    rt = SimRuntime(ideal(sensors__imu_data_orientation_noise_rad=0.01))
    _, wall = start_lockstep(rt)
    errs = []
    for _ in range(200):
        snap = rt.command([5.0, 5.0, 5.0], wall).snapshot
        np.testing.assert_array_equal(snap.imu_data.angular_velocity_rad_s, snap.omega)
        dq = Q.qmul(snap.imu_data.q, Q.conj(snap.q))
        errs.append(Q.error_angle(dq))
        assert abs(np.linalg.norm(snap.imu_data.q) - 1.0) < 1e-12
    rms = math.sqrt(np.mean(np.square(errs)))
    # |r| of a 3-D N(0, 0.01^2) rotation vector: rms 0.01 sqrt(3)
    assert 0.012 < rms < 0.022
    assert rt.sensors.orientation_var == (1e-4, 1e-4, 1e-4)


def test_imu_rate_multiple_samples_inside_the_period():
    cfg = ideal(sensors__imu_rate_hz=500.0)
    assert cfg.imu_per_period == 5
    rt = SimRuntime(cfg)
    t0, wall = start_lockstep(rt)
    assert len(t0.imu_raw) == 1
    ref = SimRuntime(ideal())
    start_lockstep(ref)
    for k in range(1, 51):
        snap = rt.command([10.0, -5.0, 2.0], wall).snapshot
        r = ref.command([10.0, -5.0, 2.0], wall).snapshot
        assert [s for s, _ in snap.imu_raw] == [(k - 1) * 10_000_000 + j * 2_000_000
                                                for j in range(1, 6)]
        assert snap.stamp_ns == k * 10_000_000 and snap.imu_raw[-1][0] == snap.stamp_ns
        # same RK4 step size: the same trajectory up to rounding
        np.testing.assert_allclose(snap.omega, r.omega, rtol=0, atol=1e-12)
        np.testing.assert_allclose(snap.Omega, r.Omega, rtol=1e-12, atol=1e-12)
    assert snap.t_s == pytest.approx(0.5, abs=1e-12)


def test_encoder_spikes_and_mag_only_new_readings():
    rt = SimRuntime(config(sensors__encoder_spike_probability=0.2, sensors__seed=1))
    _, wall = start_lockstep(rt)
    news = []
    for _ in range(100):
        snap = rt.command([1.0, 1.0, 1.0], wall).snapshot
        news.append(snap.imu_raw[0][1].mag_new)
    assert sum(e.spike_count for e in rt.sensors.encoders) > 20
    assert 40 <= sum(news) <= 60          # 75 Hz output data rate sampled at 100 Hz


def test_realtime_reports_running_slow():
    rt = SimRuntime(ideal(time_mode='realtime'))
    for i in range(40):
        rt.realtime_tick(0.05 * i)                     # 20 Hz instead of 100 Hz
    level, _, values = rt.status(2.0)
    assert level == 1 and values['slower_than_real_time'] is True
    assert values['achieved_rate_hz'] == pytest.approx(20.0, rel=1e-6)
