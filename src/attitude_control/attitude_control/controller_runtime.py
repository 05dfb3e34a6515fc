"""The controller's run-time logic, free of ROS: inputs, safety supervisor, one control step.

The node feeds it checked inputs and calls :meth:`ControllerRuntime.step` once per control
period; it returns the voltages to publish (always finite, 0 V whenever the inputs cannot be
trusted), the reference and the telemetry. Times are on one *control clock* chosen by the node:
the simulated time (input stamps) with use_sim_time, the steady clock otherwise.

Safety (docs/safety.md): 0 V when disarmed, on e-stop, when an input is older than
``input_timeout_s``, after a rejected input (malformed, non-finite, implausible, a stamp out of
order), when a wheel is faster than ``wheel_speed_limit_rad_s``, and on a fault the node
reports (:meth:`ControllerRuntime.external_fault`: a stopped clock, a second command
publisher). Every fault disarms and stays until :meth:`arm` succeeds, which needs fresh, valid
inputs and no e-stop. The e-stop latches on ``true`` and is cleared only by
:meth:`reset_estop`. The inertia estimate stays in a configured set whatever the inputs
(:meth:`~attitude_control.laws.adaptation.Estimators.keep_in_set`).
"""
from dataclasses import dataclass, field
import math

import numpy as np

from testbed_common import quaternion as Q
from .error_kinematics import euler_errors_321, tracking_error
from attitude_control.plausibility import CAUSES
from .laws import Measurement

ZERO = np.zeros(3)
#: An e-stop reset is refused while a ``true`` arrived less than this ago (steady clock), s: a
#: source must repeat ``true`` at 2 Hz or more while it is active.
ESTOP_HOLD_S = 1.0
#: The topics whose rejections are counted (one counter per topic and cause: a fixed key set).
TOPICS = ('imu/data', 'wheels/state')
#: Longest fault text kept (the diagnostics stay small whatever a message contained).
FAULT_TEXT_MAX = 240


@dataclass(frozen=True)
class RuntimeConfig:
    """Supervisor settings (the controller node's parameters of the same names; these defaults
    are the parameters' defaults, :data:`attitude_control.controller_schema.SCHEMA` takes them
    from here).

    Attributes:
        input_timeout_s: an input older than this gives 0 V and a fault, s.
        wheel_speed_limit_rad_s: a faster wheel gives 0 V and a fault, rad/s.
        auto_arm: arm once at start-up when valid inputs arrive.
        lam: the law's sliding-surface slope lambda (controller.lambda_per_s), for the
            telemetry while disarmed, 1/s.
    """

    input_timeout_s: float = 0.1
    wheel_speed_limit_rad_s: float = 1100.0
    auto_arm: bool = False
    lam: float = 1.0


@dataclass
class _Input:
    value: object = None
    t: float = None          # arrival/stamp time on the control clock, s
    stamp: float = None      # message stamp, s (for ordering checks)


@dataclass
class StepResult:
    """What one control step produces. ``q`` is the measured attitude the step used (None when
    the inputs were not trusted); :attr:`euler_error` is computed from it when first read.
    """

    t: float
    e_a: np.ndarray
    reference: object
    state: str
    armed: bool
    fault: str
    computed: bool = False                 # the law ran (armed, inputs good)
    s: np.ndarray = field(default_factory=lambda: ZERO.copy())
    q: np.ndarray = None
    error_angle_rad: float = float('nan')
    J_hat: np.ndarray = None
    tau_hat: np.ndarray = None
    saturated: np.ndarray = field(default_factory=lambda: np.zeros(3, bool))
    adapting: bool = False
    _euler: np.ndarray = field(default=None, repr=False)

    @property
    def euler_error(self):
        """3-2-1 Euler-angle errors (roll, pitch, yaw; rad) of q against the reference's q_d;
        zero when the step had no trusted attitude. Only telemetry reads it, so it is computed
        on first use, not on every control step.
        """
        if self._euler is None:
            self._euler = (ZERO.copy() if self.q is None
                           else euler_errors_321(self.q, self.reference.q_d))
        return self._euler


class ControllerRuntime:
    """Inputs + supervisor + law + trajectory.

    Args:
        law: an :class:`~attitude_control.laws.base.AttitudeController`.
        trajectory: object with ``reference(t)``.
        config: :class:`RuntimeConfig`.
    """

    def __init__(self, law, trajectory, config):
        self.law = law
        self.trajectory = trajectory
        self.config = config
        self.attitude = _Input()
        self.wheels = _Input()
        self.armed = False
        self.estop = False
        self.estop_last_true = None        # steady time of the last estop true, s
        self.fault = ''
        self.t_traj0 = None
        self.ticks = 0
        self._auto_armed = False
        #: rejected inputs per (topic, cause) and the other counters: a fixed key set
        self.rejected = {(topic, cause): 0 for topic in TOPICS for cause in CAUSES}
        self.counters = {'faults': 0, 'time_base_restarts': 0,
                         'estop_true_received': 0, 'estop_false_ignored': 0,
                         'parameter_changes': 0}
        self.last_rejection = ''

    # --- inputs -------------------------------------------------------------------------
    def on_attitude(self, t, q, omega, stamp=None):
        """A checked imu/data sample (q paper quaternion, omega rad/s) at control time t."""
        self.attitude = _Input((q, omega), t, stamp)

    def on_wheels(self, t, Omega, stamp=None):
        """A checked wheels/state sample (Omega rad/s relative to the body) at time t."""
        self.wheels = _Input(Omega, t, stamp)

    def on_bad_input(self, topic, reason, cause='malformed'):
        """A rejected message: counted by topic and cause, and a fault (0 V, disarm)."""
        key = (topic, cause) if (topic, cause) in self.rejected else (topic, 'malformed')
        self.rejected[key] = self.rejected.get(key, 0) + 1
        self.last_rejection = _clip(f'{topic}: {reason}')
        self._set_fault(f'bad input on {topic}: {reason}')

    def forget_inputs(self):
        """A new time base (a restarted plant): the inputs held so far are dropped, so arming
        needs fresh ones, and the trajectory starts again at the next step (its time origin
        was on the old base).
        """
        self.attitude = _Input()
        self.wheels = _Input()
        self.t_traj0 = None
        self.counters['time_base_restarts'] += 1

    def external_fault(self, text):
        """A fault the node detects (a stopped clock, another command publisher): 0 V,
        disarmed until re-armed.
        """
        self._set_fault(text)

    def set_estop(self, active, now_steady=None):
        """An estop message: ``true`` latches (0 V, disarmed); ``false`` is only counted, the
        latch stays until :meth:`reset_estop`.
        """
        if active:
            self.estop = True
            self.armed = False
            self.estop_last_true = now_steady
            self.counters['estop_true_received'] += 1
        else:
            self.counters['estop_false_ignored'] += 1

    def reset_estop(self, now_steady):
        """The operator's reset: (success, message). Refused while a ``true`` arrived less than
        :data:`ESTOP_HOLD_S` ago; the controller stays disarmed afterwards (arm again).
        """
        if not self.estop:
            return True, 'e-stop was not active'
        last = self.estop_last_true
        if last is not None and now_steady - last < ESTOP_HOLD_S:
            return False, (f'e-stop true received {now_steady - last:.2f} s ago: release the '
                           f'e-stop (stop publishing true) and reset after {ESTOP_HOLD_S:g} s')
        self.estop = False
        return True, 'e-stop cleared; the controller is disarmed (call controller/arm)'

    # --- services -----------------------------------------------------------------------
    def arm(self, on, t):
        """Arm or disarm; returns (success, message)."""
        if not on:
            self.armed = False
            return True, 'disarmed'
        if self.estop:
            return False, 'e-stop is active (reset it with ~/reset_estop first)'
        problem = self._input_problem(t)
        if problem:
            return False, f'cannot arm: {problem}'
        self.fault = ''
        self.armed = True
        return True, 'armed'

    def reset_estimates(self):
        """Initial J_hat and tau_hat."""
        self.law.reset()

    def restart_trajectory(self, t):
        """The trajectory's time origin becomes t."""
        self.t_traj0 = t

    def replace_law(self, law, config=None):
        """A run-time parameter change: ``law`` (built from the new parameters) takes over at
        the next step with the estimates of the old one (J_hat, tau_hat and the regressor
        memory carry over); ``config`` replaces the supervisor settings.
        """
        old = getattr(self.law, 'estimators', None)
        new = getattr(law, 'estimators', None)
        if old is not None and new is not None:
            new.take_over(old)
        self.law = law
        if config is not None:
            self.config = config
        self.counters['parameter_changes'] += 1

    # --- the control step ---------------------------------------------------------------
    def _set_fault(self, text):
        if not self.fault:
            self.fault = _clip(text)
            self.counters['faults'] += 1
        self.armed = False

    def _input_problem(self, t):
        timeout = self.config.input_timeout_s
        for name, inp in (('imu/data', self.attitude), ('wheels/state', self.wheels)):
            if inp.t is None:
                return f'no {name} received yet'
            if t - inp.t > timeout + 1e-9:
                return f'{name} is stale ({t - inp.t:.3f} s old, timeout {timeout:g} s)'
        return ''

    @property
    def inputs_seen(self):
        """True once both inputs have arrived at least once."""
        return self.attitude.t is not None and self.wheels.t is not None

    def state_name(self):
        """'estop', 'fault', 'armed', 'disarmed' or 'waiting_for_inputs'."""
        if self.estop:
            return 'estop'
        if self.fault:
            return 'fault'
        if self.armed:
            return 'armed'
        return 'disarmed' if self.inputs_seen else 'waiting_for_inputs'

    def step(self, t):
        """One control period at control-clock time t (s)."""
        if self.t_traj0 is None:
            self.t_traj0 = t
        ref = self.trajectory.reference(t - self.t_traj0)
        problem = self._input_problem(t)
        if problem and self.armed and self.inputs_seen:
            self._set_fault(problem)
        if not problem and not self._auto_armed and self.config.auto_arm and not self.estop:
            self._auto_armed = True
            self.arm(True, t)
        if not problem:
            Omega = self.wheels.value
            limit = self.config.wheel_speed_limit_rad_s
            for i, w in enumerate(Q._floats(Omega)):
                if abs(w) > limit:
                    self._set_fault(f'wheel {"xyz"[i]} at {Omega[i]:.1f} rad/s exceeds the '
                                    f'limit {limit:g} rad/s')
                    break
        self.ticks += 1
        state, armed, fault = self.state_name(), self.armed, self.fault or problem
        if problem:
            return StepResult(t=t, e_a=ZERO.copy(), reference=ref, state=state, armed=armed,
                              fault=fault)
        q, omega = self.attitude.value
        meas = Measurement(q=q, omega=omega, Omega=self.wheels.value)
        if self.armed and not self.estop:
            out = self.law.compute(t, meas, ref)
            e = np.asarray(out.e_a, dtype=float)
            if not all(math.isfinite(v) for v in e.tolist()):   # never publish non-finite volts
                self._set_fault('the law returned a non-finite voltage')
                return StepResult(t=t, e_a=ZERO.copy(), reference=ref, state='fault',
                                  armed=False, fault=self.fault)
            tele = out.telemetry
            # (one construction with every field: the defaults would be built and replaced)
            result = StepResult(t=t, e_a=e, reference=ref, state=state, armed=armed,
                                fault=fault, computed=True, s=tele.s, q=q,
                                error_angle_rad=tele.error_angle_rad, J_hat=tele.J_hat,
                                tau_hat=tele.tau_hat, saturated=tele.saturated,
                                adapting=tele.adapting)
        else:
            result = StepResult(t=t, e_a=ZERO.copy(), reference=ref, state=state, armed=armed,
                                fault=fault, q=q)
            err = tracking_error(q, omega, ref.q_d, ref.omega_d, ref.omega_dot_d,
                                 self.config.lam)
            result.s = err.s
            result.error_angle_rad = Q.error_angle(err.dq)
        if result.J_hat is None:
            est = getattr(self.law, 'estimators', None)
            result.J_hat = est.J_hat if est is not None else self.law.J_hat0
            result.tau_hat = est.tau_hat if est is not None else ZERO.copy()
        return result


def _clip(text):
    return text if len(text) <= FAULT_TEXT_MAX else text[:FAULT_TEXT_MAX - 3] + '...'


def finite_or_zero(values):
    """Voltages safe to publish: any non-finite entry makes the whole command 0 V."""
    return [float(v) for v in values] if all(math.isfinite(v) for v in values) else [0.0] * 3
