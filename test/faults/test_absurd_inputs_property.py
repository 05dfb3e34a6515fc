"""Property: absurd but finite inputs mixed into a Fig. 6 run at random never change J_hat,
tau_hat or the commands, except through the fault-and-0-V path (pure: the simulated plant and
the controller's input checks and runtime, the node's own code path minus the transport).

Run A is the clean closed loop (section-6 plant with the Fig. 6 disturbance, adaptive-sliding
law with J_hat(0) = 10 J, both estimators). Run B is the same run with absurd messages
(hypothesis picks the periods, the topic, the field and the value: body rates up to 1e300
rad/s, wheel speeds, non-unit quaternions, stamps far ahead or behind) delivered before the
period's good messages. Then, for every period:

* before the first absurd message, B's commands, J_hat and tau_hat equal A's bit for bit;
* from it on, every command of B is exactly 0 V, the controller reports a fault naming the
  rejected topic, and J_hat and tau_hat keep the values they had before it (no update from the
  rejected input, none while faulted);
* while the controller is not armed (after the first fault), a stamp far ahead or behind is
  taken as a new time base rather than rejected (a restarted plant); nothing else is accepted;
* J_hat stays symmetric with J_hat - diag(J_w) positive definite throughout (both runs).

After the run B is re-armed on the plant's (now different) state to show the fault is not a
latch: the next command is computed again.
"""
import os

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np

from attitude_control.input_handling import ControllerInputs
from attitude_control.controller_schema import bounds_of, build_runtime, parameter_values
from testbed_common.nodes import topics
from attitude_control.controller_runtime import finite_or_zero
from sim_plant import plant_schema
from sim_plant.plant_runtime import SimRuntime
from testbed_bringup.node_parameters_from_scenario import controller_params, plant_params
from testbed_bringup.scenario_config import load_scenario

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
N = 1100    # periods per run: 11 s of Fig. 6 (saturated at first; adapting from ~9 s)


def build():
    sc = load_scenario(os.path.join(REPO, 'config', 'scenarios', 'fig6.yaml'))
    pvalues = plant_schema.SCHEMA.defaults()
    pvalues.update(plant_params(sc, noise=True, seed=3))
    plant = SimRuntime(plant_schema.load(pvalues))
    values = parameter_values(controller_params(sc))
    ctl, _ = build_runtime(values)
    inputs = ControllerInputs(ctl, ('imu_link', 'base_link'), values['quaternion_norm_tolerance'],
                              topics.WHEEL_NAMES, bounds_of(values))
    return plant, ctl, inputs


def feed_good(inputs, snap):
    t = snap.stamp_ns * 1e-9
    q, w = snap.imu_data.q, snap.imu_data.angular_velocity_rad_s
    xyzw = [float(q[1]), float(q[2]), float(q[3]), float(q[0])]
    a = inputs.imu(t, 'imu_link', xyzw, [float(x) for x in w], t)
    b = inputs.wheels(t, list(topics.WHEEL_NAMES), [float(x) for x in snap.wheel_velocity_rad_s],
                      t)
    assert a == '' and b == '', (a, b)
    return t


def feed_absurd(inputs, snap, absurd):
    """One absurd message of the period (before its good ones); returns the rejection."""
    topic, field, value = absurd
    t = snap.stamp_ns * 1e-9
    q, w = snap.imu_data.q, snap.imu_data.angular_velocity_rad_s
    xyzw = [float(q[1]), float(q[2]), float(q[3]), float(q[0])]
    omega = [float(x) for x in w]
    Omega = [float(x) for x in snap.wheel_velocity_rad_s]
    stamp = t
    if field == 'stamp_ahead':
        stamp = t + abs(value)
    elif field == 'stamp_back':
        stamp = t - 0.005 - abs(value)
    elif field == 'rate':
        omega[int(abs(value)) % 3] = value
    elif field == 'quaternion':
        xyzw[int(abs(value)) % 4] = value
    elif field == 'speed':
        Omega[int(abs(value)) % 3] = value
    if topic == 'imu/data':
        return inputs.imu(stamp, 'imu_link', xyzw, omega, stamp)
    return inputs.wheels(stamp, list(topics.WHEEL_NAMES), Omega, stamp)


def estimates(ctl):
    est = ctl.law.estimators
    return est.J_hat.copy(), est.tau_hat.copy()


def in_set(J, J_w):
    Jb = J - np.diag(J_w)
    return np.array_equal(J, J.T) and np.all(np.linalg.eigvalsh(Jb) > 0)


def run(absurd_at=None):
    """(commands, J_hat, tau_hat, states, faults) per period; ``absurd_at`` {k: absurd}."""
    plant, ctl, inputs = build()
    plant.lockstep_poll(0.0, True)
    snap = plant.lockstep_poll(10.0, True)
    out = []
    wall = 10.0
    rejected = 0
    for k in range(N):
        for absurd in (absurd_at or {}).get(k, []):
            armed = ctl.armed
            why = feed_absurd(inputs, snap, absurd)
            # while not armed a stamp far off starts a new time base (a restarted plant)
            # instead of being rejected; anything else is always rejected
            assert why or (not armed and absurd[1].startswith('stamp')), absurd
            rejected += bool(why)
        t = feed_good(inputs, snap)
        r = ctl.step(t)
        cmd = finite_or_zero(r.e_a)
        J, tau = estimates(ctl)
        assert in_set(J, ctl.law.estimators.J_w)
        out.append((cmd, J, tau, r.state, r.fault))
        wall += 0.01
        snap = plant.command(cmd, wall).snapshot
    return out, (plant, ctl, inputs, snap, rejected)


CLEAN, _ = run()
HUGE = st.floats(min_value=1e4, max_value=1e300) | st.floats(min_value=-1e300, max_value=-1e4)
#: periods: anywhere, or while the estimates adapt (from period ~904 of the clean run)
PERIOD = st.integers(min_value=2, max_value=N - 2) | st.integers(min_value=950, max_value=N - 2)
ABSURD = st.one_of(
    st.tuples(st.just('imu/data'), st.sampled_from(['rate', 'quaternion', 'stamp_ahead',
                                                    'stamp_back']), HUGE),
    st.tuples(st.just('wheels/state'), st.sampled_from(['speed', 'stamp_ahead', 'stamp_back']),
              HUGE))


def test_the_clean_run_adapts_and_stays_armed():
    # the property below is only worth something if the clean run moves J_hat and tau_hat
    assert all(state == 'armed' for _, _, _, state, _ in CLEAN[1:])
    assert not np.array_equal(CLEAN[0][1], CLEAN[-1][1])
    assert not np.array_equal(CLEAN[0][2], CLEAN[-1][2])
    assert not np.array_equal(CLEAN[950][1], CLEAN[-1][1])      # adapting in the late window
    assert any(any(c) for c, *_ in CLEAN)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(PERIOD,
                       st.lists(ABSURD, min_size=1, max_size=3), min_size=1, max_size=4))
def test_absurd_inputs_only_fault_and_zero(absurd_at):
    first = min(absurd_at)
    out, (plant, ctl, inputs, snap, rejected) = run(absurd_at)
    for k in range(first):                      # untouched before the first absurd message
        assert out[k][0] == CLEAN[k][0], k
        assert np.array_equal(out[k][1], CLEAN[k][1]) and np.array_equal(out[k][2], CLEAN[k][2])
    J_before, tau_before = CLEAN[first - 1][1], CLEAN[first - 1][2]
    topic = absurd_at[first][0][0]
    for k in range(first, N):                   # the fault-and-0-V path, nothing else
        cmd, J, tau, state, fault = out[k]
        assert cmd == [0.0, 0.0, 0.0], (k, cmd)
        assert state == 'fault' and f'bad input on {topic}' in fault, (k, state, fault)
        assert np.array_equal(J, J_before) and np.array_equal(tau, tau_before), k
    assert rejected >= 1 and sum(ctl.rejected.values()) == rejected
    # not a latch: re-armed on fresh good inputs, the law computes again
    t = feed_good(inputs, snap)
    assert ctl.arm(True, t) == (True, 'armed')
    assert ctl.step(t).computed
