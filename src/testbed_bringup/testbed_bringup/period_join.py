"""Join a run's per-period messages by stamp and feed the tracking metrics (:mod:`.metrics`),
free of ROS: the graph runner's monitor node (:mod:`.graph_run`) feeds it live messages, the bag
evaluator (:mod:`.bags.evaluate`) a bag's; both give the metrics the in-process runner gives.
Both hand over serialized CDR: decoding whole messages into rclpy objects (Odometry and
MultiDOFJointTrajectory above all) would cost the monitor a large share of each control period,
which it shares the cores with the lockstep loop for; ``cdr_fields`` reads just the needed
fields.

Each period k (stamp k * period) needs the attitude (``attitude/ground_truth``, or ``imu/data``
for runs without a ground truth), the reference and the voltage (``controller/voltage``);
``wheels/state``, the sliding variable and the estimates are added where present.
"""
from dataclasses import dataclass
import time

import numpy as np

from testbed_common.cdr import fields as cdr_fields
from testbed_common import quaternion as Q
from attitude_control.error_kinematics import euler_errors_321
from .bags.contract import WHEEL_NAMES
from .metrics import MetricsAccumulator
from testbed_bringup.plot_history import DecimatingRecorder
from testbed_bringup.run_in_process import CHANNELS


_REQUIRED = ('q', 'q_d', 'e_a')    # wheels/state is best effort: a lost one leaves Omega NaN
#: The topic each field of a period comes from (for the message naming a lost period).
FIELD_TOPICS = {'q': 'attitude/ground_truth (or imu/data)', 'q_d': 'attitude/reference',
                'e_a': 'controller/voltage', 's': 'controller/sliding_surface',
                'Omega': 'wheels/state'}


@dataclass
class _Tick:
    q: np.ndarray = None
    omega: np.ndarray = None
    q_d: np.ndarray = None
    e_a: np.ndarray = None
    Omega: np.ndarray = None
    s: np.ndarray = None


class TickJoiner:
    """Per-period join of a run's messages; :attr:`metrics` accumulates complete periods.

    Args:
        period_s: control period (stamps are multiples of it).
        transient_s, e_max_V: for :class:`~.metrics.MetricsAccumulator`.
        record: also keep the decimated history for plots (then |s| is required too).
    """

    def __init__(self, period_s, transient_s, e_max_V, record=True):
        self.required = _REQUIRED + (('s',) if record else ())   # plots show |s| too
        self.period = period_s
        self.metrics = MetricsAccumulator(transient_s, e_max_V)
        self.rec = DecimatingRecorder(CHANNELS) if record else None
        self.pending = {}
        self.seen = {}
        self.skipped = 0
        self.wheels_lost = 0
        self.lost = []             # (period k, the fields that never came), in order
        self.next_k = 0
        self.t_latest = -1.0
        self.wall_first = self.wall_last = None     # perf_counter at the first, last truth
        self.J_hat = np.full(6, np.nan)
        self.tau_hat = np.full(3, np.nan)

    def _tick(self, stamp, field):
        k = int(round(stamp / self.period))
        self.seen[field] = max(self.seen.get(field, -1), k)
        if k < self.next_k:
            return None
        return self.pending.setdefault(k, _Tick())

    # Each handler takes a message as serialized CDR (a raw subscription, a bag read with
    # decode=False) and reads the few fields it needs with testbed_common.cdr.fields.

    def on_truth(self, raw):
        """attitude/ground_truth (nav_msgs/Odometry)."""
        self.wall_last = time.perf_counter()
        if self.wall_first is None:
            self.wall_first = self.wall_last
        stamp, _, _, xyzw, omega = cdr_fields.odometry_fields(raw)
        self._attitude(stamp, xyzw, omega)

    def on_imu(self, raw):
        """imu/data as the attitude, for runs without a ground truth (the hardware)."""
        stamp, _, xyzw, omega = cdr_fields.imu_fields(raw)
        self._attitude(stamp, xyzw, omega)

    def _attitude(self, stamp, xyzw, omega):
        tick = self._tick(stamp, 'q')
        if tick is not None:
            tick.q = Q.from_xyzw(*xyzw)
            tick.omega = np.array(omega)
            self.t_latest = max(self.t_latest, stamp)
            self._flush()

    def on_ref(self, raw):
        """attitude/reference (trajectory_msgs/MultiDOFJointTrajectory)."""
        stamp, xyzw, _, _ = cdr_fields.reference_fields(raw)
        tick = self._tick(stamp, 'q_d')
        if tick is not None:
            tick.q_d = Q.from_xyzw(*xyzw)
            self._flush()

    def vector_into(self, field):
        """Handler storing a Vector3Stamped's vector as ``field`` of its period's tick."""
        def on_vector(raw):
            stamp, _, v = cdr_fields.vector3_stamped_fields(raw)
            tick = self._tick(stamp, field)
            if tick is not None:
                setattr(tick, field, np.array(v))
                self._flush()
        return on_vector

    def on_wheels(self, raw):
        """wheels/state (sensor_msgs/JointState), velocities in WHEEL_NAMES order."""
        stamp, names, velocity = cdr_fields.joint_state_fields(raw)
        tick = self._tick(stamp, 'Omega')
        if tick is not None:
            index = {n: i for i, n in enumerate(names)}
            tick.Omega = np.array([velocity[index[n]] for n in WHEEL_NAMES])
            self._flush()

    def on_J(self, raw):
        """controller/inertia_estimate (std_msgs/Float64MultiArray)."""
        self.J_hat = np.array(cdr_fields.float64_array_data(raw))

    def on_tau(self, raw):
        """controller/disturbance_estimate (geometry_msgs/Vector3Stamped)."""
        self.tau_hat = np.array(cdr_fields.vector3_stamped_fields(raw)[2])

    def waiting_for(self):
        """What the next period to join still lacks (for a stall message)."""
        tick = self.pending.get(self.next_k)
        if tick is None:
            return f'period {self.next_k}: nothing received yet'
        missing = [f for f in self.required if getattr(tick, f) is None]
        return f'period {self.next_k} lacks {", ".join(missing) or "nothing"}'

    def _skip(self, missing):
        if len(self.lost) < 100:                  # the first ones name the problem
            self.lost.append((self.next_k, missing))
        self.skipped += 1
        self.next_k += 1

    def lost_text(self, limit=3):
        """The first lost periods, what each lacked and from which topic (for an error)."""
        parts = [f'period {k} (t = {k * self.period:.6g} s) lacks '
                 + ', '.join(f'{f} from {FIELD_TOPICS.get(f, f)}' for f in missing)
                 for k, missing in self.lost[:limit]]
        more = len(self.lost) - limit
        return '; '.join(parts) + (f'; and {more} more' if more > 0 else '')

    def _flush(self):
        """Feed complete ticks to the metrics, in order.

        Each topic arrives in stamp order, so a tick still missing a field once that topic has
        delivered a later stamp will never complete (a best-effort sample was lost): it is
        skipped and counted.
        """
        while True:
            tick = self.pending.get(self.next_k)
            if tick is None:
                # nothing of this period came (a run joined late, a lost burst): skip it once
                # every required topic has delivered a later one
                if self.pending and all(self.seen.get(f, -1) > self.next_k
                                        for f in self.required):
                    self._skip(list(self.required))
                    continue
                return
            missing = [f for f in self.required if getattr(tick, f) is None]
            if missing:
                if all(self.seen.get(f, -1) > self.next_k for f in missing):
                    del self.pending[self.next_k]
                    self._skip(missing)
                    continue
                return
            del self.pending[self.next_k]
            t = self.next_k * self.period
            self.next_k += 1
            err = euler_errors_321(tick.q, tick.q_d)
            angle = Q.error_angle(Q.qmul(tick.q, Q.conj(tick.q_d)))
            Omega = tick.Omega if tick.Omega is not None else np.full(3, np.nan)
            self.metrics.add(t, err, angle, tick.e_a, Omega)
            if tick.Omega is None:
                self.wheels_lost += 1
                if len(self.lost) < 100:
                    self.lost.append((self.next_k - 1, ['Omega']))
            if self.rec is not None:
                self.rec.add(t=t, q=tick.q, q_d=tick.q_d, euler_err=err, omega=tick.omega,
                             Omega=Omega, e_a=tick.e_a,
                             s=tick.s if tick.s is not None else np.full(3, np.nan),
                             J_hat=self.J_hat, tau_hat=self.tau_hat, tau_d=np.full(3, np.nan),
                             error_angle=angle)
