"""The controller's input handling, free of ROS: checks each ``imu/data`` and ``wheels/state``
sample, hands the good ones to the
:class:`~attitude_control.controller_runtime.ControllerRuntime`, and, in simulated time,
decides when a control step runs.

The controller node and the bag replay harness (``testbed_bringup.bags.replay``) both use it,
so a replay runs exactly the node's logic, message for message.

Stamps: per topic, a stamp may not go back and may not jump more than ``stamp_jump_max_s``
ahead of the last accepted one. While the controller is armed such an input is rejected (a
fault, 0 V); while it is not armed it starts a new time base instead (a restarted plant counts
from 0 again): the stamps held so far and the inputs are forgotten, so arming needs fresh inputs
on the new base. So nothing a stamp did can latch: re-arming after a fault accepts the new base.

Simulated time (``use_sim_time``, the lockstep graph): one step per instant at which both
inputs carry the same stamp, later than the last step's. Until the first step is acknowledged
by a newer instant, a repeat of the last instant (the plant re-sends its state when it got no
command) re-sends the last command instead.
"""
from attitude_control.plausibility import (Bounds, check_attitude, check_stamp, check_wheels,
                                           InputError)

IMU, WHEELS = 'imu/data', 'wheels/state'
STAMP_TOL_S = 1e-9


class ControllerInputs:
    """Checked inputs for ``runtime``.

    Args:
        runtime: the :class:`~attitude_control.controller_runtime.ControllerRuntime`.
        frames: accepted ``imu/data`` frame ids (empty: any).
        norm_tolerance: accepted | |q| - 1 | of the orientation.
        wheel_names: joint names in wheel order x, y, z.
        bounds: the plausibility :class:`~attitude_control.plausibility.Bounds`.
    """

    def __init__(self, runtime, frames, norm_tolerance, wheel_names, bounds=Bounds()):
        self.runtime = runtime
        self.frames = tuple(frames)
        self.norm_tolerance = norm_tolerance
        self.wheel_names = tuple(wheel_names)
        self.bounds = bounds
        self.last = {IMU: None, WHEELS: None}      # last accepted stamps, s
        self.last_tick = None                      # control time of the last step, s
        self.started = False                       # a step after the first has run
        self.stamp_in_order = False                # the last rejected sample's stamp was

    def _stamp(self, topic, stamp):
        """Check the stamp; '' if in order, or rebased when not armed; raises InputError."""
        try:
            check_stamp(stamp, self.last[topic], topic, self.bounds.stamp_jump_max_s)
        except InputError as exc:
            if exc.cause in ('stamp_back', 'stamp_jump') and not self.runtime.armed:
                self.new_time_base()
                return
            raise

    def new_time_base(self):
        """Forget the stamps, the last step's time and the inputs held (a restarted plant)."""
        self.last = {IMU: None, WHEELS: None}
        self.last_tick = None
        self.started = False
        self.runtime.forget_inputs()

    def imu(self, stamp, frame, xyzw, omega, t):
        """One imu/data sample (stamp s, frame id, orientation xyzw, rates rad/s) arriving at
        control time ``t``; returns '' if accepted, else the reason it was rejected (the
        runtime has counted it and gone to 0 V).
        """
        try:
            self._stamp(IMU, stamp)
        except InputError as exc:
            return self._rejected(IMU, exc, None)
        try:
            q, w = check_attitude(xyzw, omega, frame, self.frames, self.norm_tolerance,
                                  self.bounds.omega_max_rad_s)
        except InputError as exc:
            return self._rejected(IMU, exc, stamp)
        self.last[IMU] = stamp
        self.runtime.on_attitude(t, q, w, stamp)
        return ''

    def wheels(self, stamp, names, velocity, t):
        """One wheels/state sample (stamp s, joint names, velocities rad/s) at control time
        ``t``; returns '' if accepted, else the reason it was rejected.
        """
        try:
            self._stamp(WHEELS, stamp)
        except InputError as exc:
            return self._rejected(WHEELS, exc, None)
        try:
            Omega = check_wheels(names, velocity, self.wheel_names, self.bounds.Omega_max_rad_s)
        except InputError as exc:
            return self._rejected(WHEELS, exc, stamp)
        self.last[WHEELS] = stamp
        self.runtime.on_wheels(t, Omega, stamp)
        return ''

    def _rejected(self, topic, exc, stamp):
        """Count a rejection (a fault); a sample rejected for its content with an in-order
        ``stamp`` still marks its instant as arrived (``stamp_in_order``): in simulated time
        the instant's step then runs, at 0 V, and a lockstep plant keeps stepping.
        """
        self.runtime.on_bad_input(topic, str(exc), exc.cause)
        self.stamp_in_order = stamp is not None
        if stamp is not None:
            self.last[topic] = stamp
        return str(exc)

    def sim_action(self):
        """In simulated time, after an accepted input: ('step', t) to run a control step at t,
        ('resend', None) to re-send the last command, or (None, None).
        """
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
