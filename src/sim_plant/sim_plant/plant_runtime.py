"""The plant node's run-time logic, free of ROS: stepping, command hold and timeout, e-stop,
sensor sampling. The node only converts its :class:`Snapshot` objects to messages.

Two time modes (``SimConfig.time_mode``):

* ``lockstep``: :meth:`SimRuntime.lockstep_poll` (called on a wall timer) returns the state at
  t0 once the graph is ready and ``start_grace_s`` has passed, and again every
  ``resend_period_s`` until the first command arrives; each :meth:`SimRuntime.command` then
  advances exactly one control period with that command and returns the new state. Commands
  before the t0 state was published and after ``duration_s`` are ignored (counted). No wall-clock
  timeout: the plant waits for the controller by design.
* ``realtime``: :meth:`SimRuntime.realtime_tick` (called at ``control_rate_hz`` on a steady
  clock) advances one period with the last command, or 0 V once it is older than
  ``command_timeout_s`` (wall); :meth:`SimRuntime.command` only stores the command.

In both modes a malformed command (not exactly three finite numbers) is rejected, counted by
cause, and the held command becomes 0 V (in lockstep the period still advances, at 0 V, so the
loop cannot stall).

Safety (the contract every node that drives or simulates the wheels follows):

* e-stop latch: :meth:`SimRuntime.set_estop` with true latches it (0 V from the next period on,
  the held command is forgotten); a false does not clear it, it is only recorded as released.
  :meth:`SimRuntime.reset_estop` (the node's ``~/reset_estop`` service) clears it, refused while
  a true arrived less than :data:`ESTOP_HOLD_S` ago (steady clock): an active e-stop source
  repeats true at >= 2 Hz, so a reset cannot override a source that is still pressed.
* one writer on ``wheels/voltage_cmd``: the node reports the number of publishers on its
  command topic (:meth:`SimRuntime.set_command_publishers`, 10 Hz); with more than one, a
  command is not applied (ignored and counted as ``multiple_writers``: lockstep does not step
  on it, realtime runs at 0 V) and the status is ERROR. Back to one writer, the next command
  applies again (the ones before are not: the held command is forgotten at the conflict).

Sensors: the GY-80 model gives ``imu/data_raw`` at ``t_k + j T/m`` (j = 1..m, m =
``imu_per_period``; the period is integrated in m pieces of ``substeps/m`` RK4 steps each), the
encoder model (or the exact values) gives ``wheels/state`` at t_k. The wheel angle is not part of
the plant state: it is integrated here from the wheel speed with the trapezoidal rule per piece
(error about 1e-6 rad per period at full acceleration, far below one encoder count).
"""
from collections import deque
from dataclasses import dataclass
from fractions import Fraction
import math
import time

import numpy as np

from testbed_common import quaternion as Q
from .plant import Plant
from .sensors import DEG, EncoderModel, GAUSS_T, GY80Model, GY80Params

ZERO_V = (0.0, 0.0, 0.0)
REJECT_CAUSES = ('wrong_length', 'non_finite', 'not_numbers')
#: Why a command was ignored (not rejected: it may be well formed).
IGNORE_CAUSES = ('before_start', 'finished', 'multiple_writers')
#: A reset of the e-stop is refused while a true arrived less than this ago, s (steady clock).
ESTOP_HOLD_S = 1.0
#: Diagnostics message (and its level ERROR) while more than one node publishes commands.
MULTIPLE_WRITERS_TEXT = ('more than one publisher on wheels/voltage_cmd: commands not applied '
                         '(0 V)')
OK, WARN, ERROR = 0, 1, 2


def parse_command(data):
    """``(volts, None)`` for exactly three finite numbers, else ``(None, cause)``."""
    try:
        values = [float(x) for x in data]
    except (TypeError, ValueError):
        return None, 'not_numbers'
    if len(values) != 3:
        return None, 'wrong_length'
    if not all(math.isfinite(x) for x in values):
        return None, 'non_finite'
    return tuple(values), None


@dataclass
class ImuData:
    """``imu/data`` from the truth: orientation q (paper order, may carry rotation noise),
    bias-corrected (noise on) or exact (noise off) rate, accelerometer sample.
    """

    q: np.ndarray
    angular_velocity_rad_s: np.ndarray
    linear_acceleration_m_s2: np.ndarray


@dataclass
class Snapshot:
    """Everything published for one control instant t_k."""

    k: int                      # control periods since t0
    stamp_ns: int               # simulated time of t_k, ns
    t_s: float                  # Plant.t, s
    q: np.ndarray               # true attitude (paper, wxyz)
    omega: np.ndarray           # true body rate, rad/s
    Omega: np.ndarray           # true wheel speeds relative to the body, rad/s
    e_applied_V: tuple          # voltages held during the period that ended at t_k
    imu_raw: list               # [(stamp_ns, ImuSample)], 1 at t0 else m per period
    wheel_position_rad: tuple
    wheel_velocity_rad_s: tuple
    imu_data: ImuData = None    # None when publish_imu_data is false


@dataclass
class CommandResult:
    """What :meth:`SimRuntime.command` did: accepted or the rejection cause, the snapshot of
    the step it caused (lockstep), or why it was ignored.
    """

    accepted: bool
    cause: str = None
    snapshot: Snapshot = None
    ignored: str = None         # one of IGNORE_CAUSES ('before_start', 'finished': lockstep)


class Sensors:
    """GY-80, encoders and the truth-based imu/data of one run (seeded from ``cfg.seed``)."""

    def __init__(self, cfg):
        self.cfg = cfg
        gp = GY80Params(noise=cfg.noise)
        gp.mag_wheel_coupling_T_per_V = tuple(
            tuple(cfg.mag_wheel_coupling_scale * v for v in row)
            for row in gp.mag_wheel_coupling_T_per_V)
        self.gy80 = GY80Model(gp, seed=cfg.seed)
        self.encoders = [EncoderModel(cfg.encoder_counts_per_rev, seed=[cfg.seed, 1, i],
                                      spike_probability=cfg.encoder_spike_probability)
                         for i in range(3)]
        self.rng = np.random.default_rng([cfg.seed, 2])
        p = self.gy80.p
        lsb_gyro = p.gyro_sensitivity_dps_per_lsb * DEG
        lsb_accel = p.accel_lsb_g * p.gravity_m_s2
        lsb_mag = GAUSS_T / p.mag_gain_lsb_per_gauss
        quant = 1.0 / 12.0
        if cfg.noise:
            self.gyro_var = (self.gyro_rms() ** 2 + quant * lsb_gyro ** 2,) * 3
            self.accel_var = tuple(float(x) for x in
                                   (self.gy80.accel_noise_rms_lsb * lsb_accel) ** 2)
            self.mag_var = ((p.mag_noise_gauss * GAUSS_T) ** 2,) * 3
        else:
            self.gyro_var = (quant * lsb_gyro ** 2,) * 3
            self.accel_var = (quant * lsb_accel ** 2,) * 3
            self.mag_var = (quant * lsb_mag ** 2,) * 3
        self.imu_data_gyro_var = self.gyro_var if cfg.noise else (0.0,) * 3
        self.orientation_var = (cfg.imu_data_orientation_noise_rad ** 2,) * 3

    def gyro_rms(self):
        """Per-sample white-noise sigma of the gyro, rad/s."""
        return self.gy80.gyro_noise_rms_rad_s

    def imu(self, t_s, q, omega, e_applied):
        """One GY-80 reading of the true state."""
        return self.gy80.sample(t_s, q, omega, e_applied)

    def wheels(self, t_s, angle, Omega):
        """(positions, velocities) of wheels/state: encoder model or the exact truth."""
        if not self.cfg.encoder_quantisation:
            return tuple(float(a) for a in angle), tuple(float(w) for w in Omega)
        e0, e1, e2 = self.encoders
        p0, v0 = e0.measure(t_s, angle[0], Omega[0])
        p1, v1 = e1.measure(t_s, angle[1], Omega[1])
        p2, v2 = e2.measure(t_s, angle[2], Omega[2])
        return (p0, p1, p2), (v0, v1, v2)

    def imu_data(self, q, omega, sample):
        """imu/data from the truth: orientation (+ optional random rotation, body axes), the
        gyro reading minus the model's true bias (noise on) or the exact rate (noise off).
        """
        sigma = self.cfg.imu_data_orientation_noise_rad
        if sigma > 0.0:
            r = self.rng.normal(0.0, sigma, 3)
            angle = float(np.linalg.norm(r))
            if angle > 0.0:
                q = Q.qmul(Q.axis_angle(r / angle, angle), q)
        if self.cfg.noise:
            w = sample.gyro_rad_s - self.gy80.true_gyro_bias_rad_s
        else:
            w = np.array(omega, dtype=float)
        return ImuData(q=np.array(q, dtype=float), angular_velocity_rad_s=w,
                       linear_acceleration_m_s2=sample.accel_m_s2.copy())


class SimRuntime:
    """Plant + sensors + the lockstep / realtime protocol (see the module docstring)."""

    def __init__(self, cfg):
        self.cfg = cfg
        rate = Fraction(cfg.control_rate_hz)
        self._ns_num, self._ns_den = 1_000_000_000 * rate.denominator, rate.numerator
        m = cfg.imu_per_period
        self.m = m
        piece_s = cfg.period_s if m == 1 else cfg.period_s / m
        self.plant = Plant(cfg.plant, cfg.initial_state.copy(), period_s=piece_s,
                           substeps=cfg.substeps // m, disturbance=cfg.disturbance)
        self.sensors = Sensors(cfg)
        self.command_timeout_s = cfg.command_timeout_s
        self.k = 0
        self._wheel_angle = (0.0, 0.0, 0.0)
        self._initial = None
        # command and protocol state
        self.last_command = None          # accepted volts, or None (0 V)
        self.last_command_wall_s = None   # wall time of the last received command
        self.commands_received = 0
        self.commands_accepted = 0
        self.rejected = {c: 0 for c in REJECT_CAUSES}
        self.ignored = {c: 0 for c in IGNORE_CAUSES}
        # e-stop latch (see the module docstring)
        self.estop = False                # latched
        self.estop_input = 'none'         # last estop message: 'none', 'true' or 'released'
        self.estop_true_received = 0
        self.estop_false_ignored = 0
        self._estop_true_s = None         # steady time of the last true, s
        # one writer on wheels/voltage_cmd
        self.command_publishers = 0       # the node's last count
        self.writer_conflict = False      # more than one publisher
        self.started = False              # t0 published
        self.first_command_seen = False
        self.finished = False
        self.resends = 0
        self.timeouts = 0                 # realtime: periods stepped at 0 V after a timeout
        self._timed_out = False
        self._ready_since = None
        self._last_t0_wall = None
        self._tick_walls = deque(maxlen=400)
        self.last_applied_V = ZERO_V

    # ------------------------------------------------------------------ stepping
    def stamp_ns(self, k, m=1):
        """Simulated time of sample k at m samples per period, ns (as ``SimConfig.stamp_ns``,
        exact integer arithmetic: k * 10_000_000 at 100 Hz).
        """
        num, den = self._ns_num, self._ns_den * m
        return (2 * k * num + den) // (2 * den)

    @property
    def t_s(self):
        """Simulated time of the current state, s."""
        return self.plant.t

    def initial_snapshot(self):
        """The state at t0 (sampled once; re-publications send the same readings)."""
        if self._initial is None:
            s = self.plant.state
            sample = self.sensors.imu(self.plant.t, s.q, s.omega, ZERO_V)
            self._initial = self._snapshot(s, [(self.stamp_ns(0), sample)], ZERO_V)
        return self._initial

    def step(self, e_V):
        """Hold ``e_V`` (clipped by the plant) for one control period; the new snapshot."""
        plant = self.plant
        dt = plant.period_s
        samples = []
        a0, a1, a2 = self._wheel_angle
        for j in range(1, self.m + 1):
            b0, b1, b2 = plant.wheel_speeds
            s = plant.step(e_V)
            c0, c1, c2 = plant.wheel_speeds
            # trapezoidal rule on the wheel speed of this piece
            a0 = a0 + dt * (0.5 * (b0 + c0))
            a1 = a1 + dt * (0.5 * (b1 + c1))
            a2 = a2 + dt * (0.5 * (b2 + c2))
            sample = self.sensors.imu(plant.t, s.q, s.omega, plant.last_e_a)
            samples.append((self.stamp_ns(self.k * self.m + j, self.m), sample))
        self._wheel_angle = (a0, a1, a2)
        self.k += 1
        self.last_applied_V = plant.last_e_a
        if self.cfg.n_steps and self.k >= self.cfg.n_steps:
            self.finished = True
        return self._snapshot(s, samples, plant.last_e_a)

    @property
    def wheel_angle_rad(self):
        """Wheel angles integrated from the true speeds, rad (a copy)."""
        return np.array(self._wheel_angle)

    def _snapshot(self, s, samples, applied):
        pos, vel = self.sensors.wheels(self.plant.t, self._wheel_angle, self.plant.wheel_speeds)
        imu_data = (self.sensors.imu_data(s.q, s.omega, samples[-1][1])
                    if self.cfg.publish_imu_data else None)
        return Snapshot(k=self.k, stamp_ns=self.stamp_ns(self.k), t_s=self.plant.t, q=s.q,
                        omega=s.omega, Omega=s.Omega, e_applied_V=tuple(applied),
                        imu_raw=samples, wheel_position_rad=pos, wheel_velocity_rad_s=vel,
                        imu_data=imu_data)

    # ------------------------------------------------------------------ inputs
    def set_estop(self, active, now_s=None):
        """An ``estop`` message (``now_s``: steady clock, s; default ``time.monotonic()``).

        True latches the e-stop (and forgets the held command, so a reset never resumes an old
        one); false is only recorded as released (it never clears the latch: see
        :meth:`reset_estop`). Returns True when this message latched it (it was clear).
        """
        if now_s is None:
            now_s = time.monotonic()
        if not active:
            self.estop_false_ignored += 1
            self.estop_input = 'released'
            return False
        self.estop_true_received += 1
        self.estop_input = 'true'
        self._estop_true_s = now_s
        latched = not self.estop
        self.estop = True
        self.last_command = None
        return latched

    def reset_estop(self, now_s):
        """The operator's reset (``now_s``: steady clock, s); ``(success, message)``.

        Refused while a true arrived less than :data:`ESTOP_HOLD_S` ago (the e-stop source is
        still active); otherwise the latch is cleared and the next valid command applies.
        """
        if not self.estop:
            return True, 'e-stop was not active'
        age = now_s - self._estop_true_s
        if age < ESTOP_HOLD_S:
            return False, (f'refused: an estop true arrived {age:.3f} s ago (less than '
                           f'{ESTOP_HOLD_S:g} s): the e-stop source is still active; release '
                           f'it, then reset')
        self.estop = False
        return True, (f'e-stop cleared (last true {age:.3f} s ago); the next valid command '
                      f'applies')

    def set_command_publishers(self, count):
        """The number of publishers on ``wheels/voltage_cmd`` (the node counts at 10 Hz).

        Returns 'conflict' when it rises above one (the held command is forgotten), 'resolved'
        when it is back to one or none, None when nothing changed.
        """
        self.command_publishers = int(count)
        conflict = self.command_publishers > 1
        if conflict == self.writer_conflict:
            return None
        self.writer_conflict = conflict
        if conflict:
            self.last_command = None
            return 'conflict'
        return 'resolved'

    def command(self, data, wall_s):
        """A received ``wheels/voltage_cmd``; in lockstep it advances one period."""
        self.commands_received += 1
        self.last_command_wall_s = wall_s
        lockstep = self.cfg.time_mode == 'lockstep'
        if lockstep and not self.started:
            self.ignored['before_start'] += 1
            return CommandResult(accepted=False, ignored='before_start')
        if lockstep and self.finished:
            self.ignored['finished'] += 1
            return CommandResult(accepted=False, ignored='finished')
        if self.writer_conflict:          # which writer sent it is unknown: not applied
            self.ignored['multiple_writers'] += 1
            return CommandResult(accepted=False, ignored='multiple_writers')
        volts, cause = parse_command(data)
        if cause is not None:
            self.rejected[cause] += 1
            self.last_command = None
        else:
            self.commands_accepted += 1
            # while latched a command is not held either: a reset never resumes one sent
            # during the e-stop, the next command after it applies
            self.last_command = None if self.estop else volts
        result = CommandResult(accepted=cause is None, cause=cause)
        if lockstep:
            self.first_command_seen = True
            result.snapshot = self.step(self.applied_voltage(wall_s))
        return result

    def applied_voltage(self, wall_s):
        """The voltages the plant holds now: 0 V on e-stop, with more than one command writer,
        without a valid command, and (in realtime) once the last command is older than
        ``command_timeout_s``.
        """
        if self.estop or self.writer_conflict or self.last_command is None:
            return ZERO_V
        if self.cfg.time_mode == 'realtime' and self.command_age_s(wall_s) > \
                self.command_timeout_s:
            return ZERO_V
        return self.last_command

    def command_age_s(self, wall_s):
        """Wall time since the last received command, s (inf if none)."""
        if self.last_command_wall_s is None:
            return math.inf
        return wall_s - self.last_command_wall_s

    # ------------------------------------------------------------------ time modes
    def lockstep_poll(self, wall_s, graph_ready):
        """Lockstep start and re-publication; the t0 snapshot to publish now, or None."""
        if not self.started:
            if not graph_ready:
                self._ready_since = None
                return None
            if self._ready_since is None:
                self._ready_since = wall_s
            if wall_s - self._ready_since < self.cfg.start_grace_s:
                return None
            self.started = True
            self._last_t0_wall = wall_s
            return self.initial_snapshot()
        if self.first_command_seen or wall_s - self._last_t0_wall < self.cfg.resend_period_s:
            return None
        self._last_t0_wall = wall_s
        self.resends += 1
        return self.initial_snapshot()

    def realtime_tick(self, wall_s):
        """One realtime period: the t0 state on the first tick, then a step; None when
        finished.
        """
        self._tick_walls.append(wall_s)
        if not self.started:
            self.started = True
            return self.initial_snapshot()
        if self.finished:
            return None
        e = self.applied_voltage(wall_s)
        timed_out = (not self.estop and self.last_command is not None and e == ZERO_V
                     and self.command_age_s(wall_s) > self.command_timeout_s)
        if timed_out:
            self.timeouts += 1
        self._timed_out = timed_out
        return self.step(e)

    def achieved_rate_hz(self):
        """Realtime ticks per wall second over the last ~2 s (0 before two ticks)."""
        w = self._tick_walls
        while len(w) > 2 and w[-1] - w[0] > 2.0:
            w.popleft()
        if len(w) < 2 or w[-1] <= w[0]:
            return 0.0
        return (len(w) - 1) / (w[-1] - w[0])

    # ------------------------------------------------------------------ status
    def state_text(self):
        """A few words for the diagnostics message (its changes publish /diagnostics)."""
        if self.writer_conflict:
            return MULTIPLE_WRITERS_TEXT
        if self.finished:
            return 'finished'
        if self.estop:
            return 'e-stop'
        if self.cfg.time_mode == 'lockstep':
            if not self.started:
                return 'waiting for the graph'
            if not self.first_command_seen:
                return 'waiting for the first command'
            return 'stepping'
        return 'command timeout: 0 V' if self._timed_out else 'running'

    def status(self, wall_s):
        """(level, message, values) for /diagnostics.

        The keys are fixed for a configuration (the mode's keys, ``duration_s`` when set): the
        counters are per cause of REJECT_CAUSES and IGNORE_CAUSES, never built from a
        message.
        """
        text = self.state_text()
        level = OK if text in ('stepping', 'running', 'finished') else WARN
        if self.writer_conflict:
            level = ERROR
        age = self.command_age_s(wall_s)
        values = {
            'mode': self.cfg.time_mode,
            'sim_time_s': self.plant.t,
            'steps': self.k,
            'finished': self.finished,
            'estop': 'latched' if self.estop else 'clear',
            'estop_input': self.estop_input,
            'estop_true_received': self.estop_true_received,
            'estop_false_ignored': self.estop_false_ignored,
            'command_publishers': self.command_publishers,
            'command_age_s': age if math.isfinite(age) else 'none',
            'commands_received': self.commands_received,
            'commands_accepted': self.commands_accepted,
            'commands_rejected': sum(self.rejected.values()),
        }
        values.update({f'rejected_{c}': n for c, n in self.rejected.items()})
        values.update({f'ignored_{c}': n for c, n in self.ignored.items()})
        values['applied_V'] = ' '.join(f'{v:.6g}' for v in self.last_applied_V)
        if self.cfg.time_mode == 'lockstep':
            values['t0_resends'] = self.resends
        else:
            rate = self.achieved_rate_hz()
            values['achieved_rate_hz'] = rate
            values['target_rate_hz'] = self.cfg.control_rate_hz
            w = self._tick_walls
            slow = len(w) > 2 and w[-1] - w[0] >= 1.0 and rate < 0.8 * self.cfg.control_rate_hz
            values['slower_than_real_time'] = slow
            if slow:
                level = max(level, WARN)
            values['timeout_periods'] = self.timeouts
        if self.cfg.duration_s:
            values['duration_s'] = self.cfg.duration_s
        return level, text, values
