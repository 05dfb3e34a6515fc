"""Replay a bag's controller inputs through the controller core, deterministically (no DDS).

The bag's ``imu/data``, ``wheels/state`` and ``estop`` messages go, in their recorded order,
through the controller node's own input handling (:class:`attitude_control.input_handling.
ControllerInputs`) into a :class:`~attitude_control.controller_runtime.ControllerRuntime`
built from the node's parameters (:mod:`attitude_control.controller_schema`); in simulated
time a step runs whenever the node would run one. The commands the node would have
published, in order, are paired with the bag's ``wheels/voltage_cmd``, which is in
publication order too (one reliable publisher), by :class:`_Pairing`: the node's other
commands -- re-sends of its first command before the loop starts, 0 V on e-stop and on
shutdown -- are recognised and counted.

Bags recorded by the graph runs here carry the controller's parameters in metadata.yaml
(custom data ``testbed.controller_params``), so a replay needs nothing but the bag; other bags
need the parameter file. Only simulated-time (lockstep) runs replay deterministically: a node on
the steady clock steps on a timer whose instants the bag does not hold.
"""
from dataclasses import dataclass
import time

import numpy as np
import yaml

from testbed_common.cdr import fields as cdr_fields
from attitude_control.input_handling import ControllerInputs
from attitude_control.controller_schema import build_runtime, parameter_values
from attitude_control.controller_runtime import finite_or_zero
from .contract import resolve, WHEEL_NAMES
from .reader import BagError

PARAMS_KEY = 'testbed.controller_params'
TIME_MODE_KEY = 'testbed.time_mode'


class ReplayError(BagError):
    """The bag cannot be replayed (no parameters, not a simulated-time run, ...)."""


@dataclass
class ReplayResult:
    """Computed vs recorded commands (V, rows in wheel order x, y, z)."""

    computed: np.ndarray          # the command of every step the node would have run
    recorded: np.ndarray          # the bag's wheels/voltage_cmd, in order
    step_times_s: np.ndarray      # control time of each computed step
    compared: int                 # pairs compared
    max_abs_diff_V: float         # over the compared pairs
    first_diff_index: int         # first pair differing by more than the tolerance, or -1
    trailing_zero: int            # recorded 0 V besides the steps (e-stop, shutdown)
    unmatched_recorded: int       # recorded commands that match no step and no re-send
    unmatched_computed: int       # computed steps the bag has no command for
    rejected: dict                # input -> count rejected by the node's checks
    wall_s: float = 0.0
    tolerance_V: float = 1e-9
    repeats: int = 0              # recorded re-sends of the last command
    late_start_s: float = 0.0     # > 0: the bag starts this far into the run (see summary)

    @property
    def ok(self):
        return (self.compared > 0 and self.first_diff_index < 0 and self.unmatched_recorded == 0
                and self.unmatched_computed == 0)

    def summary(self):
        return (f'{self.compared} commands compared, max |dV| = {self.max_abs_diff_V:.3g} V '
                f'(tolerance {self.tolerance_V:g} V), '
                + (f'first difference at command {self.first_diff_index}, ' if
                   self.first_diff_index >= 0 else '')
                + f'{self.repeats} re-sent and {self.trailing_zero} extra 0 V commands, '
                f'{self.unmatched_recorded} recorded and '
                f'{self.unmatched_computed} computed without a partner; '
                f'{len(self.step_times_s)} steps in {self.wall_s:.3f} s wall'
                + (f"; the bag starts {self.late_start_s:.3f} s into the run: the controller's "
                   f'state then (estimates, trajectory origin) is not in it, so a difference is '
                   f'expected' if self.late_start_s > 0 else ''))


def bag_parameters(bag):
    """The controller parameters recorded in a bag's metadata (flat dict), or None."""
    text = bag.custom_data.get(PARAMS_KEY)
    if text is None:
        return None
    try:
        values = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ReplayError(bag.path, f'custom data {PARAMS_KEY} does not parse: {exc}') from exc
    if not isinstance(values, dict):
        raise ReplayError(bag.path, f'custom data {PARAMS_KEY} is not a mapping')
    return values


def replay(bag, params=None, overrides=None, namespace='', tolerance_V=1e-9):
    """Replay ``bag`` (an opened :class:`~.reader.Bag`) through the controller core.

    Args:
        params: flat controller parameters; default: the bag's recorded ones.
        overrides: parameters changed on top (e.g. a gain, to see a regression fail).
        namespace: the testbed's namespace in the bag (topics under it).
        tolerance_V: what counts as a difference.
    """
    given = params if params is not None else bag_parameters(bag)
    if given is None:
        raise ReplayError(bag.path, f'the bag has no recorded controller parameters '
                                    f"(custom data {PARAMS_KEY}): give the controller's "
                                    f'parameter file (testbed-replay --params FILE)')
    mode = bag.custom_data.get(TIME_MODE_KEY, 'lockstep')
    if mode != 'lockstep':
        raise ReplayError(bag.path, f'recorded in {mode} time: only simulated-time (lockstep) '
                                    f'runs replay deterministically')
    values = parameter_values({**given, **(overrides or {})}, source=f'{bag.path}')
    runtime, _ = build_runtime(values, source=f'{bag.path} parameters')
    inputs = ControllerInputs(runtime, values['imu_frame_ids'],
                              values['quaternion_norm_tolerance'], WHEEL_NAMES)
    imu_t, wheels_t = resolve('imu/data', namespace), resolve('wheels/state', namespace)
    cmd_t, estop_t = resolve('wheels/voltage_cmd', namespace), resolve('estop', namespace)
    bag.require([imu_t, wheels_t, cmd_t])
    for topic, msgtype in ((imu_t, 'sensor_msgs/msg/Imu'),
                           (wheels_t, 'sensor_msgs/msg/JointState'),
                           (cmd_t, 'std_msgs/msg/Float64MultiArray')):
        if bag.topics[topic].msgtype != msgtype:
            raise ReplayError(bag.path, f'{topic} is {bag.topics[topic].msgtype}, not {msgtype}')
    wanted = [imu_t, wheels_t, cmd_t] + ([estop_t] if estop_t in bag.topics else [])
    pairs = _Pairing(tolerance_V)
    rejected = {}
    t_wall = time.perf_counter()
    # serialized messages, the needed fields read straight from the CDR (cdr_fields: much
    # faster than decoding whole messages); the e-stop's Bool decoded as usual
    for topic, t_ns, raw in bag.messages(wanted, decode=False):
        try:
            if topic == cmd_t:
                pairs.recorded(cdr_fields.float64_array_data(raw))
                continue
            if topic == imu_t:
                stamp, frame, xyzw, omega = cdr_fields.imu_fields(raw)
                problem = inputs.imu(stamp, frame, xyzw, omega, stamp)
            elif topic == wheels_t:
                stamp, names, velocity = cdr_fields.joint_state_fields(raw)
                problem = inputs.wheels(stamp, names, velocity, stamp)
            else:
                active = bool(bag.typestore.deserialize_cdr(raw, 'std_msgs/msg/Bool').data)
                runtime.set_estop(active)
                if active:
                    pairs.estop()          # the node sends 0 V at once
                continue
        except cdr_fields.CdrError as exc:
            raise ReplayError(bag.path, f'{topic} message at {t_ns} ns: {exc}') from exc
        if problem:
            rejected[topic] = rejected.get(topic, 0) + 1
            continue
        action, t = inputs.sim_action()
        if action == 'step':
            inputs.ticked(t)
            pairs.computed(t, finite_or_zero(runtime.step(t).e_a))
    result = pairs.result(rejected, time.perf_counter() - t_wall)
    period = 1.0 / values['control_rate_hz']
    if result.step_times_s.size and result.step_times_s[0] > 1.5 * period:
        result.late_start_s = float(result.step_times_s[0])
    return result


class _Pairing:
    """Pairs the computed steps with the recorded commands, by count rather than by log order
    (a recorder can log a command a little before the inputs it was computed from).

    What the node publishes is its steps in order, and besides them: re-sends of its first
    command (the plant re-sends its t0 state until a command reaches it; the node re-sends
    only before its second step, and the recorder may or may not have logged the re-sent
    state), 0 V on each e-stop, and 0 V on shutdown. So with C the n computed steps and R the
    recorded commands, R[0] is step 0, the next r commands are re-sends of it, then come steps
    1 to n-1, e-stop zeros among them, and z zeros at the end, with r + z + e-stops =
    len(R) - n. Where several splits fit (a saturated start repeats the same command), they
    pair the same values.
    """

    def __init__(self, tolerance_V):
        self.tol = tolerance_V
        self.C, self.R, self.times = [], [], []
        self.estops = 0

    def computed(self, t, e_a):
        self.C.append(list(e_a))
        self.times.append(t)

    def recorded(self, data):
        self.R.append(list(data))

    def estop(self):
        self.estops += 1

    def result(self, rejected, wall):
        C, R = self.C, self.R
        zero = [0.0, 0.0, 0.0]
        extra = max(len(R) - len(C), 0)
        tail = 0
        while tail < min(extra, len(R)) and R[len(R) - 1 - tail] == zero:
            tail += 1
        body = R[:len(R) - tail]
        resends = 0
        if C and body:                   # re-sends of step 0 before step 1
            room = len(body) - len(C) - min(self.estops, len(body) - len(C))
            while resends < room and body[1 + resends] == body[0]:
                resends += 1
        diffs, first, estop_zeros, j = [], -1, 0, 0
        seq = body[:1] + body[1 + resends:]
        for i, c in enumerate(C):
            while j < len(seq) and seq[j] == zero and c != zero and estop_zeros < self.estops:
                estop_zeros += 1
                j += 1
            if j >= len(seq):
                break
            d = max(abs(a - b) for a, b in zip(c, seq[j]))
            if d > self.tol and first < 0:
                first = i
            diffs.append(d)
            j += 1
        n = len(diffs)
        return ReplayResult(np.array(C, dtype=float).reshape(-1, 3),
                            np.array(R, dtype=float).reshape(-1, 3),
                            np.array(self.times), n, max(diffs) if n else float('nan'), first,
                            tail + estop_zeros, len(seq) - j, len(C) - n, rejected, wall,
                            self.tol, resends)
