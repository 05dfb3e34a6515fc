"""The controller's supervisor and input checks without ROS."""
import numpy as np
import pytest

from testbed_common import quaternion as Q
from attitude_control import trajectories as T
from attitude_control.plausibility import check_attitude, check_stamp, check_wheels, InputError
from attitude_control.laws.actuator import ActuatorModel
from attitude_control.laws.sliding_mode import SlidingGains, SlidingModeController
from attitude_control.controller_runtime import ControllerRuntime, finite_or_zero, RuntimeConfig

J = np.diag([0.4, 3.3, 3.4])
ACT = ActuatorModel(J_w=np.full(3, 0.00172), T_m=np.full(3, 5.9935), K_G=np.full(3, 28.053),
                    e_max=40.0)
GAINS = SlidingGains(lam=1.0, K=np.full(3, 4.0), P=np.full(3, 0.5), phi=0.02)
Q_OFF = Q.from_euler_321(0.05, 0.02, -0.03)


def runtime(**cfg):
    law = SlidingModeController('smc', ACT, J, GAINS, 0.01)
    return ControllerRuntime(law, T.Hold(Q.IDENTITY), RuntimeConfig(**cfg))


def feed(rt, t, Omega=(0.0, 0.0, 0.0)):
    rt.on_attitude(t, Q_OFF, np.zeros(3))
    rt.on_wheels(t, np.array(Omega, dtype=float))


def test_waits_for_inputs_then_auto_arms_once():
    rt = runtime(auto_arm=True)
    r = rt.step(0.0)
    assert r.state == 'waiting_for_inputs' and not r.e_a.any()
    feed(rt, 0.01)
    r = rt.step(0.01)
    assert r.state == 'armed' and r.computed and np.abs(r.e_a).max() > 0


def test_stale_input_faults_latches_and_rearm_needs_fresh_data():
    rt = runtime(auto_arm=True, input_timeout_s=0.1)
    feed(rt, 0.0)
    assert rt.step(0.0).armed
    assert rt.step(0.1).armed                      # exactly at the timeout: still fresh
    r = rt.step(0.11)
    assert not r.e_a.any() and r.state == 'fault' and 'stale' in r.fault
    feed(rt, 0.2)
    assert rt.step(0.2).state == 'fault'           # latched: fresh data alone is not enough
    ok, _ = rt.arm(True, 0.2)
    assert ok and rt.step(0.2).computed


def test_estop_and_disarm_give_zero_volts():
    rt = runtime(auto_arm=True)
    feed(rt, 0.0)
    assert rt.step(0.0).computed
    rt.set_estop(True, now_steady=100.0)
    r = rt.step(0.01)
    assert r.state == 'estop' and not r.e_a.any()
    assert rt.arm(True, 0.01) == (False, 'e-stop is active (reset it with ~/reset_estop first)')
    rt.set_estop(False, now_steady=100.1)            # a false alone does not clear the latch
    assert rt.step(0.01).state == 'estop' and not rt.arm(True, 0.01)[0]
    ok, text = rt.reset_estop(now_steady=100.5)      # a true arrived 0.5 s ago: refused
    assert not ok and 'release' in text and rt.step(0.01).state == 'estop'
    assert rt.reset_estop(now_steady=101.0)[0]       # 1 s after the last true: cleared
    assert rt.step(0.01).state == 'disarmed' and not rt.step(0.01).e_a.any()
    assert rt.counters['estop_true_received'] == 1 and rt.counters['estop_false_ignored'] == 1
    assert rt.arm(True, 0.01)[0]
    rt.arm(False, 0.01)
    assert not rt.step(0.01).e_a.any()


def test_bad_input_faults_and_counts():
    rt = runtime(auto_arm=True)
    feed(rt, 0.0)
    rt.step(0.0)
    keys = set(rt.rejected)
    for _ in range(50):                              # one counter per topic and cause
        rt.on_bad_input('imu/data', 'orientation[0] is not finite (nan)', 'non_finite')
    r = rt.step(0.0)
    assert r.state == 'fault' and 'bad input on imu/data' in r.fault and not r.e_a.any()
    assert set(rt.rejected) == keys and rt.rejected[('imu/data', 'non_finite')] == 50
    assert sum(rt.rejected.values()) == 50 and rt.counters['faults'] == 1


def test_wheel_overspeed_faults():
    rt = runtime(auto_arm=True, wheel_speed_limit_rad_s=1000.0)
    feed(rt, 0.0, Omega=(0.0, -1000.5, 0.0))
    r = rt.step(0.0)
    assert r.state == 'fault' and 'wheel y' in r.fault and not r.e_a.any()


def test_non_finite_law_output_is_never_passed_on():
    rt = runtime(auto_arm=True)
    feed(rt, 0.0)
    rt.law.compute = lambda t, m, ref: type('O', (), {'e_a': np.array([1.0, np.nan, 0.0])})()
    r = rt.step(0.0)
    assert not r.e_a.any() and r.state == 'fault'
    assert finite_or_zero([1.0, float('inf'), 2.0]) == [0.0, 0.0, 0.0]


def test_input_checks():
    q, w = check_attitude((0.0, 0.0, 0.0, 1.0), (0.1, 0.2, 0.3), 'imu_link', ('imu_link',), 1e-3)
    np.testing.assert_array_equal(q, [1, 0, 0, 0])
    with pytest.raises(InputError, match='unit quaternion'):
        check_attitude((0.0, 0.0, 0.0, 1.01), (0, 0, 0), 'imu_link', (), 1e-3)
    with pytest.raises(InputError, match='frame_id'):
        check_attitude((0.0, 0.0, 0.0, 1.0), (0, 0, 0), 'map', ('imu_link',), 1e-3)
    with pytest.raises(InputError, match='angular_velocity\\[1\\]'):
        check_attitude((0.0, 0.0, 0.0, 1.0), (0, float('inf'), 0), 'imu_link', (), 1e-3)
    names = ['wheel_z', 'wheel_x', 'wheel_y']
    np.testing.assert_array_equal(check_wheels(names, [3.0, 1.0, 2.0],
                                               ('wheel_x', 'wheel_y', 'wheel_z')), [1, 2, 3])
    with pytest.raises(InputError, match='2 names but 3'):
        check_wheels(names[:2], [1.0, 2.0, 3.0], ('wheel_x', 'wheel_y', 'wheel_z'))
    with pytest.raises(InputError, match='joint names'):
        check_wheels(['a', 'b', 'c'], [1.0, 2.0, 3.0], ('wheel_x', 'wheel_y', 'wheel_z'))
    check_stamp(1.0, 1.0, 'imu/data')                 # a re-sent message: equal is fine
    with pytest.raises(InputError, match='goes back'):
        check_stamp(0.99, 1.0, 'imu/data')


def test_euler_error_telemetry_armed_disarmed_and_without_inputs():
    # Q_OFF is yaw 0.05, pitch 0.02, roll -0.03 rad against a hold at identity:
    # the errors (roll, pitch, yaw) are those angles (hand values, no wrap involved)
    rt = runtime(auto_arm=True)
    assert np.all(rt.step(0.0).euler_error == 0.0)            # no inputs yet: zero
    feed(rt, 0.01)
    armed = rt.step(0.01)
    assert armed.computed
    np.testing.assert_allclose(armed.euler_error, [-0.03, 0.02, 0.05], rtol=0, atol=1e-12)
    rt.arm(False, 0.02)
    feed(rt, 0.02)
    disarmed = rt.step(0.02)
    assert not disarmed.computed
    np.testing.assert_allclose(disarmed.euler_error, [-0.03, 0.02, 0.05], rtol=0, atol=1e-12)
