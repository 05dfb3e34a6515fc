"""Plausibility checks of the estimator's inputs before they reach the MEKF (pure).

A sample of ``imu/data_raw`` (gyro rad/s, specific force m/s^2) or ``imu/mag`` (T) that is not
finite, beyond its physical bound, or stamped before the last accepted one of its topic or more
than ``stamp_jump_max_s`` after it, is rejected: the filter never sees it, so its state is
exactly what it would be had the sample never been sent. The checks are those of
:mod:`attitude_control.plausibility` (``check_bound``, ``check_stamp``); the rejections are
counted per topic and cause (:data:`COUNTER_KEYS`, a fixed set declared up front) and the last
one is kept for the diagnostics.

Bounds (defaults, :class:`ImuLimits`): 20 rad/s per gyro axis; 160 m/s^2 = 16 g, the ADXL345's
largest range; 1e-3 T (Earth's field is ~5e-5 T, the HMC5883L saturates at 8.1 gauss =
8.1e-4 T).

Stamps: an isolated wild stamp (1e6 s in a 1000 s stream) is dropped and the stream goes on
against the last good one. A genuine discontinuity (a gap in the data, a restarted source)
would otherwise reject every later sample for ever; so :data:`RESYNC_SAMPLES` consecutive
samples whose stamps agree with each other (each within ``stamp_jump_max_s`` after the one
before) but all fail against the old anchor become the new anchor: the last of them is
accepted and reported as ``'forward'`` or ``'back'`` (the node then restarts the filter when
time went back: the old estimate cannot be propagated backwards).
"""
from dataclasses import dataclass
import math
from typing import NamedTuple

from attitude_control.plausibility import check_bound, check_stamp, InputError

IMU_RAW, IMU_MAG = 'imu/data_raw', 'imu/mag'
TOPICS = (IMU_RAW, IMU_MAG)
#: Causes of a rejection here (a subset of ``input_checks.CAUSES``).
CAUSES = ('non_finite', 'out_of_bounds', 'stamp_back', 'stamp_jump')
#: Diagnostics counter names: one per topic and cause.
COUNTER_KEYS = tuple(f'rejected {t} {c}' for t in TOPICS for c in CAUSES)
#: Consecutive mutually consistent stamps that re-anchor a topic's time (see the docstring).
RESYNC_SAMPLES = 3
#: The MEKF's rejection key of the same event, for the diagnostics counters that predate
#: these checks (``rejected_<key>`` keeps counting what it counted when the filter caught it).
FILTER_KEYS = {
    (IMU_RAW, 'angular_velocity', 'non_finite'): 'gyro_nonfinite',
    (IMU_RAW, 'angular_velocity', 'out_of_bounds'): 'gyro_range',
    (IMU_RAW, 'linear_acceleration', 'non_finite'): 'accel_nonfinite',
    (IMU_MAG, 'magnetic_field', 'non_finite'): 'mag_nonfinite',
    (IMU_RAW, 'stamp', 'stamp_back'): 'out_of_order',
    (IMU_MAG, 'stamp', 'stamp_back'): 'out_of_order',
    (IMU_RAW, 'stamp', 'non_finite'): 'time_invalid',
    (IMU_MAG, 'stamp', 'non_finite'): 'time_invalid',
}
REASON_MAX_CHARS = 200       # the diagnostics carry the reason: bounded


@dataclass(frozen=True)
class ImuLimits:
    """Plausibility bounds (SI); see the module docstring for the defaults' origin.

    Attributes:
        gyro_max_rad_s: largest accepted |angular velocity| component, rad/s.
        accel_max_m_s2: largest accepted |specific force| component, m/s^2.
        mag_max_T: largest accepted |magnetic field| component, T.
        stamp_jump_max_s: largest accepted forward step of a topic's stamp over its last
            accepted one, s.
    """

    gyro_max_rad_s: float = 20.0
    accel_max_m_s2: float = 160.0
    mag_max_T: float = 1e-3
    stamp_jump_max_s: float = 1.0

    def __post_init__(self):
        for name in ('gyro_max_rad_s', 'accel_max_m_s2', 'mag_max_T', 'stamp_jump_max_s'):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ValueError(f'ImuLimits.{name} must be a finite number > 0, not {v!r}')


@dataclass(frozen=True)
class Rejection:
    """One rejected sample: topic, the field at fault, cause (in CAUSES) and the reason."""

    topic: str
    field: str           # 'stamp', 'angular_velocity', 'linear_acceleration', 'magnetic_field'
    cause: str
    reason: str

    @property
    def key(self):
        """Its counter in :data:`COUNTER_KEYS`."""
        return f'rejected {self.topic} {self.cause}'


class Verdict(NamedTuple):
    """What a check decided: ``rejection`` (None: accepted) and ``reanchored`` (None,
    'forward' or 'back': this accepted sample started a new time base).
    """

    rejection: Rejection = None
    reanchored: str = None

    @property
    def ok(self):
        return self.rejection is None


class StampGate:
    """The stamp check of one topic: :func:`check_stamp` against the last accepted stamp,
    with re-anchoring after :data:`RESYNC_SAMPLES` consistent rejected stamps.
    """

    def __init__(self, topic, jump_max_s, resync_samples=RESYNC_SAMPLES):
        self.topic = topic
        self.jump_max_s = float(jump_max_s)
        self.resync_samples = int(resync_samples)
        self.last_s = None           # last accepted stamp, s
        self._run = []               # consecutive rejected stamps that agree with each other

    def check(self, stamp_s):
        """Raise InputError for a stamp that must be rejected (it then counts towards a
        re-anchoring); return None or 'forward'/'back' for an accepted one. Nothing is
        committed: :meth:`commit` does that once the whole sample passed.
        """
        try:
            check_stamp(stamp_s, self.last_s, self.topic, self.jump_max_s)
            return None
        except InputError as exc:
            if exc.cause not in ('stamp_back', 'stamp_jump'):
                raise
            run = self._run
            if run and run[-1] <= stamp_s <= run[-1] + self.jump_max_s:
                if len(run) + 1 >= self.resync_samples:
                    return 'back' if stamp_s < self.last_s else 'forward'
            raise

    def note_rejected(self, stamp_s):
        """A sample with this (finite) stamp was rejected for its stamp."""
        run = self._run
        if run and run[-1] <= stamp_s <= run[-1] + self.jump_max_s:
            run.append(stamp_s)
        else:
            self._run = [stamp_s]

    def commit(self, stamp_s):
        """The sample with this stamp was accepted."""
        self.last_s = stamp_s
        self._run = []


def _non_finite(values, topic, field, unit):
    for i, v in enumerate(values):
        if not math.isfinite(v):
            return f'{field}[{i}] is not finite ({v}) {unit}'
    return None


class ImuInputChecks:
    """Both topics' checks, counters and the last rejection (see the module docstring)."""

    def __init__(self, limits=None):
        self.limits = limits or ImuLimits()
        self.gates = {t: StampGate(t, self.limits.stamp_jump_max_s) for t in TOPICS}
        self.counters = dict.fromkeys(COUNTER_KEYS, 0)
        self.filter_equivalent = dict.fromkeys(sorted(set(FILTER_KEYS.values())), 0)
        self.reanchors = {t: 0 for t in TOPICS}
        self.rejected_total = 0
        self.last_rejection = None

    def imu(self, stamp_s, gyro_rad_s, accel_m_s2):
        """Check one imu/data_raw sample (stamp s, gyro rad/s, specific force m/s^2)."""
        lim = self.limits
        return self._check(IMU_RAW, stamp_s, (
            ('angular_velocity', tuple(gyro_rad_s), lim.gyro_max_rad_s, 'rad/s'),
            ('linear_acceleration', tuple(accel_m_s2), lim.accel_max_m_s2, 'm/s^2')))

    def mag(self, stamp_s, field_T):
        """Check one imu/mag sample (stamp s, field T)."""
        return self._check(IMU_MAG, stamp_s, (
            ('magnetic_field', tuple(field_T), self.limits.mag_max_T, 'T'),))

    def _check(self, topic, stamp_s, vectors):
        for field, values, _, unit in vectors:
            reason = _non_finite(values, topic, field, unit)
            if reason:
                return self._reject(topic, field, 'non_finite', reason)
        for field, values, limit, unit in vectors:
            try:
                check_bound(values, limit, field, unit)
            except InputError as exc:
                return self._reject(topic, field, exc.cause, str(exc))
        gate = self.gates[topic]
        try:
            reanchored = gate.check(stamp_s)
        except InputError as exc:
            if math.isfinite(stamp_s):
                gate.note_rejected(stamp_s)
            return self._reject(topic, 'stamp', exc.cause, str(exc))
        gate.commit(stamp_s)
        if reanchored:
            self.reanchors[topic] += 1
        return Verdict(reanchored=reanchored)

    def _reject(self, topic, field, cause, reason):
        if reason.startswith(f'{topic}: '):          # (check_stamp names the topic)
            reason = reason[len(topic) + 2:]
        rej = Rejection(topic, field, cause, reason[:REASON_MAX_CHARS])
        self.counters[rej.key] += 1
        legacy = FILTER_KEYS.get((topic, field, cause))
        if legacy:
            self.filter_equivalent[legacy] += 1
        self.rejected_total += 1
        self.last_rejection = rej
        return Verdict(rejection=rej)
