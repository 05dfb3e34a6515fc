"""The whole testbed: ``ros2 launch testbed_bringup testbed.launch.py plant:=sim|hardware``.

Arguments: ``plant`` (sim, hardware, emulated), ``estimator`` (true: estimate the attitude from
the raw IMU even in simulation), ``time_mode`` (realtime or lockstep, simulation only),
``namespace`` (to hold a second testbed), ``discovery`` (auto, localhost, subnet,
system_default). The nodes - package, executable, name, parameter files and overrides,
namespace, remaps, environment - come from testbed_bringup.graph (``graph_nodes``,
``launch_node_arguments``), the one description the venv launcher ``testbed-launch`` and the
graph runner start too; parameters from share/testbed_bringup/config (the repository's config/
folder).

Discovery: the nodes get ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (this computer only) unless
the environment of ``ros2 launch`` sets that variable (``discovery:=auto``, the default) or
``discovery:=`` names a range, which wins over the environment (testbed_bringup.processes.
discovery_range, shared with ``testbed-launch``); the range in effect is logged at start.
"""
import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, LogInfo, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from testbed_bringup.graph import (graph_nodes, launch_node_arguments, parse_flag, PLANTS,
                                   TIME_MODES)
from testbed_bringup.processes import (DISCOVERY_AUTO, DISCOVERY_CHOICES, DISCOVERY_VARIABLE,
                                       discovery_range)


def _discovery(context):
    """Set the discovery range for the node processes (only when the environment does not set
    it, or when ``discovery:=`` names one) and log the range in effect.
    """
    environ = getattr(context, 'environment', None)
    environ = os.environ if environ is None else environ
    value, why = discovery_range(LaunchConfiguration('discovery').perform(context), environ)
    actions = [LogInfo(msg=f'discovery: {DISCOVERY_VARIABLE}={value} ({why})')]
    if environ.get(DISCOVERY_VARIABLE, '').strip() != value:
        actions.insert(0, SetEnvironmentVariable(DISCOVERY_VARIABLE, value))
    return actions


def _nodes(context):
    """One Node action per node of the graph description (nothing else decided here)."""
    def arg(name):
        return LaunchConfiguration(name).perform(context)
    specs = graph_nodes(arg('plant'), parse_flag(arg('estimator'), 'estimator'),
                        arg('time_mode'), namespace=arg('namespace'))
    return [Node(output='screen', **launch_node_arguments(spec)) for spec in specs]


def generate_launch_description():
    """Launch description of the testbed graph."""
    return LaunchDescription([
        DeclareLaunchArgument('plant', default_value='sim', choices=list(PLANTS),
                              description='sim (simulated plant), hardware (drivers) or '
                                          'emulated (drivers on emulated serial ports)'),
        DeclareLaunchArgument('estimator', default_value='false', choices=['true', 'false'],
                              description='run the attitude estimator on the raw IMU topics'),
        DeclareLaunchArgument('time_mode', default_value='realtime', choices=list(TIME_MODES),
                              description='simulation pacing: wall clock or lockstep'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of all testbed topics'),
        DeclareLaunchArgument('discovery', default_value=DISCOVERY_AUTO,
                              choices=[DISCOVERY_AUTO] + list(DISCOVERY_CHOICES),
                              description='DDS discovery range of the nodes: auto '
                                          '(ROS_AUTOMATIC_DISCOVERY_RANGE of the environment, '
                                          'else localhost), localhost, subnet or '
                                          'system_default'),
        OpaqueFunction(function=_discovery),
        OpaqueFunction(function=_nodes),
    ])
