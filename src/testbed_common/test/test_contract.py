"""The topic contract (testbed_common.contract) and the rclpy profiles built from it
(testbed_common.nodes.topics), against rosbags' Jazzy type store, rclpy's name expansion,
rclpy's predefined profiles and the QoS the nodes used before the contract existed. No graph.
"""
import importlib
import re

import pytest
from rclpy.duration import Duration
from rclpy.expand_topic_name import expand_topic_name
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy,
                       qos_profile_sensor_data, QoSProfile, ReliabilityPolicy)
from rclpy.validate_full_topic_name import validate_full_topic_name

from testbed_common import contract
from testbed_common.nodes import topics

#: The names as they were written in testbed_common.nodes.topics before the contract.
NAMES = {
    'IMU_RAW': 'imu/data_raw', 'IMU_MAG': 'imu/mag', 'IMU_DATA': 'imu/data',
    'WHEELS_STATE': 'wheels/state', 'VOLTAGE_CMD': 'wheels/voltage_cmd', 'ESTOP': 'estop',
    'REFERENCE': 'attitude/reference', 'GROUND_TRUTH': 'attitude/ground_truth',
    'SLIDING': 'controller/sliding_surface', 'ATTITUDE_ERROR': 'controller/attitude_error',
    'INERTIA_ESTIMATE': 'controller/inertia_estimate',
    'DISTURBANCE_ESTIMATE': 'controller/disturbance_estimate',
    'VOLTAGE_TELEMETRY': 'controller/voltage', 'CONTROLLER_STATUS': 'controller/status',
    'DIAGNOSTICS': '/diagnostics', 'ARM_SERVICE': 'controller/arm',
    'RESET_ESTIMATES_SERVICE': 'controller/reset_estimates',
    'RESTART_TRAJECTORY_SERVICE': 'controller/restart_trajectory',
    'WHEEL_NAMES': ('wheel_x', 'wheel_y', 'wheel_z'), 'IMU_FRAME': 'imu_link',
    'BODY_FRAME': 'base_link', 'LAB_FRAME': 'lab',
    'INERTIA_LABELS': ('J11', 'J12', 'J13', 'J22', 'J23', 'J33'),
}


@pytest.fixture(scope='module')
def jazzy():
    from rosbags.typesys import get_typestore, Stores
    return get_typestore(Stores.ROS2_JAZZY)


def test_the_node_constants_keep_their_names_and_values():
    for constant, value in NAMES.items():
        assert getattr(topics, constant) == value, constant
        assert getattr(contract, constant) == value, constant


def test_every_topic_constant_is_a_row_of_the_table():
    topic_names = {v for k, v in NAMES.items()
                   if isinstance(v, str) and '/' in v and not k.endswith('_SERVICE')
                   } | {'estop', '/clock'}
    assert topic_names == set(contract.TOPICS)
    assert {NAMES[k] for k in NAMES if k.endswith('_SERVICE')} <= set(contract.SERVICES)
    for name, t in contract.TOPICS.items():
        assert t.name == name
    assert contract.TOPICS['/clock'].type == 'rosgraph_msgs/msg/Clock'


def test_every_message_type_is_in_the_jazzy_typestore(jazzy):
    for t in contract.TOPICS.values():
        assert re.fullmatch(r'[a-z_]+/msg/[A-Z][A-Za-z0-9]*', t.type), t.type
        assert t.type in jazzy.types, (t.name, t.type)


def test_every_service_type_is_a_ros_service():
    # rosbags' type store holds messages only: the service types come from their packages
    for s in contract.SERVICES.values():
        pkg, kind, name = s.type.split('/')
        assert kind == 'srv', s.type
        srv = getattr(importlib.import_module(f'{pkg}.srv'), name)
        assert hasattr(srv, 'Request') and hasattr(srv, 'Response'), s.type


def test_names_are_relative_except_diagnostics_and_clock():
    absolute = {n for n in list(contract.TOPICS) + list(contract.SERVICES) if n.startswith('/')}
    assert absolute == {'/diagnostics', '/clock'}
    assert not any(n.startswith('~') for n in contract.TOPICS)
    for name in list(contract.TOPICS) + list(contract.SERVICES):
        assert validate_full_topic_name(expand_topic_name(name, 'some_node', '/tb2')), name


def test_every_profile_is_a_valid_qos():
    assert set(contract.PROFILES) == {'sensor', 'command', 'estop_latched', 'estop_volatile',
                                      'telemetry', 'lockstep'}
    for name, p in contract.PROFILES.items():
        assert p.problems() == [], name
    for t in contract.TOPICS.values():
        assert t.qos in contract.PROFILES, t.name
        assert set(t.read_with()) <= set(contract.PROFILES), t.name
        assert t.group in contract.GROUPS, t.name
        assert t.publishers and t.content, t.name


def test_an_invalid_profile_is_named_and_refused():
    bad = contract.QosValues('reliabel', 'volatile', 'keep_last', 0)
    problems = bad.problems()
    assert len(problems) == 2
    assert 'reliability' in problems[0] and 'depth' in problems[1]
    assert contract.QosValues(history='keep_everything').problems()[0].startswith('history')
    with pytest.raises(ValueError, match='reliability'):
        topics.qos_profile(bad)


POLICIES = ('history', 'depth', 'reliability', 'durability', 'lifespan', 'deadline',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions')


def same_in_every_policy(a, b):
    return all(getattr(a, p) == getattr(b, p) for p in POLICIES)


def test_sensor_profile_is_rclpys_sensor_data_profile():
    assert same_in_every_policy(topics.SENSOR_QOS, qos_profile_sensor_data)
    assert topics.SENSOR_QOS.reliability == ReliabilityPolicy.BEST_EFFORT
    assert topics.SENSOR_QOS.depth == 5


def test_built_profiles_equal_the_profiles_the_nodes_used():
    # written out as testbed_common.nodes.topics had them before they came from the contract
    def keep_last(depth, durability=DurabilityPolicy.VOLATILE):
        return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.RELIABLE, durability=durability)
    expected = {
        'COMMAND_QOS': keep_last(10),
        'ESTOP_QOS': keep_last(1, DurabilityPolicy.TRANSIENT_LOCAL),
        'ESTOP_VOLATILE_QOS': keep_last(10),
        'TELEMETRY_QOS': keep_last(10),
        'LOCKSTEP_QOS': QoSProfile(depth=1, history=HistoryPolicy.KEEP_ALL,
                                   reliability=ReliabilityPolicy.RELIABLE,
                                   durability=DurabilityPolicy.VOLATILE),
    }
    for name, profile in expected.items():
        built = getattr(topics, name)
        assert same_in_every_policy(built, profile), name
        assert built == profile, name
    assert topics.LOCKSTEP_QOS.deadline == Duration()
    assert topics.ESTOP_QOS.liveliness == LivelinessPolicy.SYSTEM_DEFAULT


def test_profile_descriptions():
    assert contract.PROFILES['sensor'].describe() == 'best effort, volatile, keep last 5'
    assert contract.PROFILES['lockstep'].describe() == 'reliable, volatile, keep all'
    assert (contract.PROFILES['estop_latched'].describe()
            == 'reliable, transient local, keep last 1')


@pytest.mark.parametrize('name', ['imu/data', 'controller/arm', '/clock', '/diagnostics'])
@pytest.mark.parametrize('namespace', ['', '/', 'tb2', '/tb2', '/tb2/', 'lab/tb2'])
def test_resolve_agrees_with_rclpy(name, namespace):
    ns = '/' + namespace.strip('/')
    assert contract.resolve(name, namespace) == expand_topic_name(name, 'some_node', ns)


def test_resolve_by_hand():
    assert contract.resolve('imu/data') == '/imu/data'
    assert contract.resolve('imu/data', 'tb2') == '/tb2/imu/data'
    assert contract.resolve('/clock', 'tb2') == '/clock'
    for name in ('~/reset_estop', ''):
        with pytest.raises(ValueError):
            contract.resolve(name, 'tb2')
