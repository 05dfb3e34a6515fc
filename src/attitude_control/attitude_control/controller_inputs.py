"""The controller's input handling, free of ROS: checks each ``imu/data`` and ``wheels/state``
sample, hands the good ones to the :class:`~attitude_control.runtime.ControllerRuntime`, and, in
simulated time, decides when a control step runs.

The controller node and the bag replay harness (``testbed_bringup.bags.replay``) both use it,
so a replay runs exactly the node's logic, message for message.

Simulated time (``use_sim_time``, the lockstep graph): one step per instant at which both
inputs carry the same stamp, later than the last step's. Until the first step is acknowledged
by a newer instant, a repeat of the last instant (the plant re-sends its state when it got no
command) re-sends the last command instead.
"""
from .input_checks import check_attitude, check_stamp, check_wheels, InputError

IMU, WHEELS = 'imu/data', 'wheels/state'
STAMP_TOL_S = 1e-9


class ControllerInputs:
    """Checked inputs for ``runtime``.

    Args:
        runtime: the :class:`~attitude_control.runtime.ControllerRuntime`.
        frames: accepted ``imu/data`` frame ids (empty: any).
        norm_tolerance: accepted | |q| - 1 | of the orientation.
        wheel_names: joint names in wheel order x, y, z.
    """

    def __init__(self, runtime, frames, norm_tolerance, wheel_names):
        self.runtime = runtime
        self.frames = tuple(frames)
        self.norm_tolerance = norm_tolerance
        self.wheel_names = tuple(wheel_names)
        self.last = {IMU: None, WHEELS: None}      # last accepted stamps, s
        self.last_tick = None                      # control time of the last step, s
        self.started = False                       # a step after the first has run

    def imu(self, stamp, frame, xyzw, omega, t):
        """One imu/data sample (stamp s, frame id, orientation xyzw, rates rad/s) arriving at
        control time ``t``; returns '' if accepted, else the reason it was rejected (the
        runtime has counted it and gone to 0 V)."""
        try:
            check_stamp(stamp, self.last[IMU], IMU)
            q, w = check_attitude(xyzw, omega, frame, self.frames, self.norm_tolerance)
        except InputError as exc:
            self.runtime.on_bad_input(IMU, str(exc))
            return str(exc)
        self.last[IMU] = stamp
        self.runtime.on_attitude(t, q, w, stamp)
        return ''

    def wheels(self, stamp, names, velocity, t):
        """One wheels/state sample (stamp s, joint names, velocities rad/s) at control time
        ``t``; returns '' if accepted, else the reason it was rejected."""
        try:
            check_stamp(stamp, self.last[WHEELS], WHEELS)
            Omega = check_wheels(names, velocity, self.wheel_names)
        except InputError as exc:
            self.runtime.on_bad_input(WHEELS, str(exc))
            return str(exc)
        self.last[WHEELS] = stamp
        self.runtime.on_wheels(t, Omega, stamp)
        return ''

    def sim_action(self):
        """In simulated time, after an accepted input: ('step', t) to run a control step at t,
        ('resend', None) to re-send the last command, or (None, None)."""
        a, b = self.last[IMU], self.last[WHEELS]
        if a is None or b is None or abs(a - b) > STAMP_TOL_S:
            return None, None
        if self.last_tick is not None and a <= self.last_tick + STAMP_TOL_S:
            if not self.started and abs(a - self.last_tick) <= STAMP_TOL_S:
                return 'resend', None
            return None, None
        return 'step', a

    def ticked(self, t):
        """A control step runs at control time ``t``."""
        if self.last_tick is not None:
            self.started = True
        self.last_tick = t
