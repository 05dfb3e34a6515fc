"""The topic contract, written once: every topic and service of the testbed graph with its
message type, QoS (as plain data), publishers, subscribers and content, plus the frames and
the label sets the messages carry. No rclpy here: :mod:`testbed_common.nodes.topics` builds
the rclpy QoS profiles from :data:`PROFILES`, the bag tools of testbed_bringup take types and
offered QoS from :data:`TOPICS`, and tools/interface_tables.py writes the topic and service
tables of docs/interfaces.md from :data:`TOPICS` and :data:`SERVICES`.

Names are relative (so a namespace holds a second testbed), except ``/diagnostics`` and
``/clock``, which ROS tools expect at the root; :func:`resolve` gives the full name.
"""
from dataclasses import dataclass

#: wheels/state joint names and the wheel order x, y, z of every per-wheel array.
WHEEL_NAMES = ('wheel_x', 'wheel_y', 'wheel_z')
#: Labels of the six independent elements of the symmetric inertia matrix J (kg m^2), in the
#: order of controller/inertia_estimate's data.
INERTIA_LABELS = ('J11', 'J12', 'J13', 'J22', 'J23', 'J33')

IMU_FRAME = 'imu_link'      # the IMU's axes (= body axes once the driver has rotated them)
BODY_FRAME = 'base_link'    # the platform body
LAB_FRAME = 'lab'           # the lab (inertial) frame: z up
#: frame id -> what it is.
FRAMES = {
    IMU_FRAME: 'axes of the IMU; the sensor-link driver rotates the chip axes into it, so its '
               'axes are the body axes',
    BODY_FRAME: 'the platform body: body axes, in which rates and torques are given',
    LAB_FRAME: 'the lab: inertial, z up; attitudes are of the body in this frame',
}


#: Topic names (:data:`TOPICS` has the type, QoS, publishers, subscribers and content).
IMU_RAW = 'imu/data_raw'
IMU_MAG = 'imu/mag'
IMU_DATA = 'imu/data'
WHEELS_STATE = 'wheels/state'
VOLTAGE_CMD = 'wheels/voltage_cmd'
ESTOP = 'estop'
REFERENCE = 'attitude/reference'
GROUND_TRUTH = 'attitude/ground_truth'
SLIDING = 'controller/sliding_surface'
ATTITUDE_ERROR = 'controller/attitude_error'
INERTIA_ESTIMATE = 'controller/inertia_estimate'
DISTURBANCE_ESTIMATE = 'controller/disturbance_estimate'
VOLTAGE_TELEMETRY = 'controller/voltage'
CONTROLLER_STATUS = 'controller/status'
DIAGNOSTICS = '/diagnostics'
CLOCK = '/clock'
#: Service names (:data:`SERVICES` has the type, servers and effect).
ARM_SERVICE = 'controller/arm'
RESET_ESTIMATES_SERVICE = 'controller/reset_estimates'
RESTART_TRAJECTORY_SERVICE = 'controller/restart_trajectory'
RESET_ESTOP_SERVICE = '~/reset_estop'
CALIBRATE_GYRO_SERVICE = 'imu/calibrate_gyro'


#: The policy values a contract profile may take.
RELIABILITIES = ('reliable', 'best_effort')
DURABILITIES = ('volatile', 'transient_local')
HISTORIES = ('keep_last', 'keep_all')


@dataclass(frozen=True)
class QosValues:
    """A QoS profile as plain values: reliability 'reliable'/'best_effort', durability
    'volatile'/'transient_local', history 'keep_last'/'keep_all', depth (samples; what a
    keep-all history ignores). Deadline, lifespan and liveliness: the rmw defaults.
    """

    reliability: str = 'reliable'
    durability: str = 'volatile'
    history: str = 'keep_last'
    depth: int = 10

    def problems(self):
        """What makes this profile unusable for a contract topic, as texts (none: valid). Not
        checked on construction: a bag may record other values (e.g. 'system_default').
        """
        out = []
        for policy, allowed in (('reliability', RELIABILITIES), ('durability', DURABILITIES),
                                ('history', HISTORIES)):
            if getattr(self, policy) not in allowed:
                out.append(f'{policy} {getattr(self, policy)!r}: expected one of '
                           f'{", ".join(allowed)}')
        if isinstance(self.depth, bool) or not isinstance(self.depth, int) or self.depth < 1:
            out.append(f'depth {self.depth!r}: expected an integer >= 1')
        return out

    def describe(self):
        """The profile in words, e.g. 'best effort, volatile, keep last 5'."""
        history = 'keep all' if self.history == 'keep_all' else f'keep last {self.depth}'
        return (f'{self.reliability.replace("_", " ")}, {self.durability.replace("_", " ")}, '
                f'{history}')


#: The named QoS profiles of the contract.
PROFILES = {
    # rclpy's qos_profile_sensor_data: subscribe best effort too
    'sensor': QosValues('best_effort', 'volatile', 'keep_last', 5),
    # wheel voltage commands
    'command': QosValues('reliable', 'volatile', 'keep_last', 10),
    # e-stop written (and read) latched: a late reader still sees a true from a latched writer
    'estop_latched': QosValues('reliable', 'transient_local', 'keep_last', 1),
    # e-stop read a second time: a volatile writer (``ros2 topic pub`` with its default QoS)
    # never matches a transient-local reader
    'estop_volatile': QosValues('reliable', 'volatile', 'keep_last', 10),
    # reference, telemetry, diagnostics, clock
    'telemetry': QosValues('reliable', 'volatile', 'keep_last', 10),
    # lockstep runs: every per-period topic reliable keep-all, written and read (back-pressure
    # instead of loss; the depth is ignored by a keep-all history)
    'lockstep': QosValues('reliable', 'volatile', 'keep_all', 1),
}


@dataclass(frozen=True)
class Topic:
    """One topic of the contract.

    ``qos`` names the profile (:data:`PROFILES`) its publishers offer, ``read_qos`` the
    profiles its subscribers take it with (empty: ``qos``); ``lockstep`` true: written and read
    with the 'lockstep' profile instead in lockstep runs. ``group`` is the table of
    docs/interfaces.md it belongs to (:data:`GROUPS`); ``content`` the fields, units and frames,
    as the doc shows them.
    """

    name: str
    type: str
    qos: str
    publishers: tuple
    subscribers: tuple
    content: str
    group: str
    read_qos: tuple = ()
    lockstep: bool = False

    def offered(self):
        """:class:`QosValues` the publishers offer (outside lockstep runs)."""
        return PROFILES[self.qos]

    def read_with(self):
        """The profile names the subscribers use (outside lockstep runs)."""
        return self.read_qos or (self.qos,)


@dataclass(frozen=True)
class Service:
    """One service: name (``~/`` = under each server's node name), type, the nodes that
    serve it, and what a call does.
    """

    name: str
    type: str
    servers: tuple
    effect: str


#: doc table -> its title in docs/interfaces.md.
GROUPS = {
    'sensors': 'Sensors and actuators',
    'telemetry': 'Reference and telemetry (controller)',
    'simulation': 'Simulation only',
    'diagnostics': 'Diagnostics',
}

_NO_ESTIMATOR = 'sim_plant (its truth, while no estimator runs)'

_TOPICS = (
    Topic(IMU_RAW, 'sensor_msgs/msg/Imu', 'sensor',
          ('sim_plant', 'sensor_link_driver'), ('estimator',),
          'body rates (rad/s) and specific force (m/s², +g on z when level) in frame '
          f'`{IMU_FRAME}`; `orientation_covariance[0] = -1` (REP-145); covariances from the '
          'datasheet noise', 'sensors', lockstep=True),
    Topic(IMU_MAG, 'sensor_msgs/msg/MagneticField', 'sensor',
          ('sim_plant', 'sensor_link_driver'), ('estimator',),
          f'magnetic field, tesla, frame `{IMU_FRAME}`', 'sensors', lockstep=True),
    Topic(IMU_DATA, 'sensor_msgs/msg/Imu', 'sensor',
          ('estimator', _NO_ESTIMATOR), ('attitude_controller',),
          'orientation of the body in the lab frame (ROS x, y, z, w: rotates body vectors into '
          'the lab, REP-103) with covariance (rad², body axes), bias-corrected rates (rad/s)',
          'sensors', lockstep=True),
    Topic(WHEELS_STATE, 'sensor_msgs/msg/JointState', 'sensor',
          ('sim_plant', 'sensor_link_driver'), ('attitude_controller', 'graph runner monitor'),
          f'names {", ".join(f"`{w}`" for w in WHEEL_NAMES)} (any order), position (rad) and '
          'velocity (rad/s) of each wheel relative to the body; effort empty', 'sensors',
          lockstep=True),
    Topic(VOLTAGE_CMD, 'std_msgs/msg/Float64MultiArray', 'command',
          ('attitude_controller',), ('sim_plant', 'sabertooth_driver'),
          'three armature voltages in volts, wheel order x, y, z; '
          f'`layout.dim[0].label = "{",".join(WHEEL_NAMES)}"`', 'sensors', lockstep=True),
    Topic(ESTOP, 'std_msgs/msg/Bool', 'estop_latched',
          ('an e-stop source outside the suite (e.g. `ros2 topic pub`)',),
          ('attitude_controller', 'sim_plant', 'sabertooth_driver'),
          'true latches the e-stop in the controller, the simulated plant and the Sabertooth '
          'driver: 0 V at once, and it stays; false clears nothing; each node clears it only by '
          'its `~/reset_estop` service (refused while a true arrived less than 1 s ago), the '
          'controller stays disarmed until armed again; a source repeats true at 2 Hz or more '
          'while it is active (docs/safety.md, "E-stop"); read twice, so that a latched writer '
          'and a volatile one (`ros2 topic pub` with its default QoS) both reach every reader',
          'sensors', read_qos=('estop_latched', 'estop_volatile')),
    Topic(REFERENCE, 'trajectory_msgs/msg/MultiDOFJointTrajectory', 'telemetry',
          ('attitude_controller',), ('graph runner monitor',),
          'one point: `transforms[0].rotation` = q_d (ROS x, y, z, w of the desired frame in '
          'the lab), `velocities[0].angular` = ω_d (rad/s, desired-frame axes), '
          '`accelerations[0].angular` = ω̇_d (rad/s²), `time_from_start` = time since the '
          'trajectory (re)started; `header.stamp` = the control instant, '
          f'`header.frame_id = {LAB_FRAME}`, `joint_names = [attitude]`', 'telemetry',
          lockstep=True),
    Topic(SLIDING, 'geometry_msgs/msg/Vector3Stamped', 'telemetry',
          ('attitude_controller',), ('graph runner monitor',),
          f's = δω + λσε, rad/s, body axes (frame `{BODY_FRAME}`)', 'telemetry', lockstep=True),
    Topic(ATTITUDE_ERROR, 'geometry_msgs/msg/Vector3Stamped', 'telemetry',
          ('attitude_controller',), (),
          'Euler-angle errors x = roll φ−φ_d, y = pitch θ−θ_d, z = yaw ψ−ψ_d (3-2-1, rad, '
          'wrapped to ±π)', 'telemetry', lockstep=True),
    Topic(INERTIA_ESTIMATE, 'std_msgs/msg/Float64MultiArray', 'telemetry',
          ('attitude_controller',), ('graph runner monitor',),
          f'Ĵ as [{", ".join(INERTIA_LABELS)}], kg m² (labels in `layout.dim[0].label`)',
          'telemetry', lockstep=True),
    Topic(DISTURBANCE_ESTIMATE, 'geometry_msgs/msg/Vector3Stamped', 'telemetry',
          ('attitude_controller',), ('graph runner monitor',),
          'τ̂, N m, body axes', 'telemetry', lockstep=True),
    Topic(VOLTAGE_TELEMETRY, 'geometry_msgs/msg/Vector3Stamped', 'telemetry',
          ('attitude_controller',), ('graph runner monitor',),
          'the voltages of this period (V), a stamped copy of `wheels/voltage_cmd` for plots '
          'and metrics', 'telemetry', lockstep=True),
    Topic(CONTROLLER_STATUS, 'diagnostic_msgs/msg/DiagnosticStatus', 'telemetry',
          ('attitude_controller',), (),
          '10 Hz, and at once on a change of state: level OK / WARN (disarmed, waiting) / '
          'ERROR (fault); `message` = state; values `mode` (law), `trajectory`, `armed`, '
          '`fault`, `saturated`, `adapting`, `error_angle_deg`, `tick`', 'telemetry'),
    Topic(GROUND_TRUTH, 'nav_msgs/msg/Odometry', 'telemetry',
          ('sim_plant', 'emulated_hardware'), ('graph runner monitor',),
          f'true attitude (pose.orientation, body in `{LAB_FRAME}`, child frame '
          f'`{BODY_FRAME}`) and body rate (twist.angular, rad/s, body axes)', 'simulation',
          lockstep=True),
    Topic(CLOCK, 'rosgraph_msgs/msg/Clock', 'telemetry',
          ('sim_plant', 'testbed_player (`testbed-play --clock`)'),
          ('every node with `use_sim_time:=true`',),
          "simulated time: the plant's, or the bag's when a bag is played", 'simulation',
          lockstep=True),
    Topic(DIAGNOSTICS, 'diagnostic_msgs/msg/DiagnosticArray', 'telemetry',
          ('every node',), (),
          'one status per node (name, level, message, key-value pairs), below', 'diagnostics'),
)

#: name -> :class:`Topic`, in the doc's order.
TOPICS = {t.name: t for t in _TOPICS}

_SERVICES = (
    Service(ARM_SERVICE, 'std_srvs/srv/SetBool', ('attitude_controller',),
            'true arms and clears a fault; refused while the e-stop is latched, while more than '
            'one node publishes `wheels/voltage_cmd`, and until both inputs have arrived and '
            'are fresh (younger than `input_timeout_s`); false disarms (0 V)'),
    Service(RESET_ESTIMATES_SERVICE, 'std_srvs/srv/Trigger', ('attitude_controller',),
            'Ĵ and τ̂ back to their initial values'),
    Service(RESTART_TRAJECTORY_SERVICE, 'std_srvs/srv/Trigger', ('attitude_controller',),
            "the trajectory's time origin becomes now"),
    Service(RESET_ESTOP_SERVICE, 'std_srvs/srv/Trigger',
            ('attitude_controller', 'sim_plant', 'sabertooth_driver'),
            "clears the node's e-stop latch (e.g. `/attitude_controller/reset_estop`); refused "
            '(success false, with the reason) while an e-stop true arrived less than 1 s ago; '
            'the controller stays disarmed (arm it again)'),
    Service(CALIBRATE_GYRO_SERVICE, 'std_srvs/srv/Trigger', ('sensor_link_driver',),
            're-estimates the gyro bias at rest over `gyro_bias_window_s`; refused while the '
            'link is not streaming, while an estimate runs, and when the std of any axis exceeds '
            '`gyro_bias_max_std_rad_s` or the mean exceeds the zero-rate level of the range'),
)

#: name -> :class:`Service`, in the doc's order.
SERVICES = {s.name: s for s in _SERVICES}


def resolve(name, namespace=''):
    """Fully qualified name of a topic or service: a relative ``name`` goes under
    ``namespace`` ('tb2', '/tb2' and '/tb2/' are the same; default: the root), an absolute
    one stays. ValueError for a private ``~/`` name (it resolves under a node's name, not a
    namespace) and for an empty one.
    """
    if not name or name.startswith('~'):
        raise ValueError(f'{name!r}: not a topic or service name that resolves in a '
                         'namespace (empty, or private to a node)')
    if name.startswith('/'):
        return name
    ns = namespace.strip('/')
    return f'/{ns}/{name}' if ns else f'/{name}'
