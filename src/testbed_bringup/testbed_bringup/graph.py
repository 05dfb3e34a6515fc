"""Which nodes make up the testbed graph, with which parameter files: one description used by
both the ROS launch file (launch/testbed.launch.py, for ``ros2 launch`` on the lab PC) and the
venv launcher ``testbed-launch`` (same nodes as processes, no ROS install needed).

``plant``:

* ``sim`` - the simulated plant and the controller on simulated time (``/clock`` from the plant);
  ``estimator=True`` runs the estimator on the plant's raw IMU topics instead of the plant's
  ``imu/data``;
* ``hardware`` - the Sabertooth and sensor-link drivers, the estimator and the controller on the
  steady clock (arm with ``controller/arm`` once the platform is ready);
* ``emulated`` - the hardware drivers against serial-level emulators of the Sabertooth and the
  sensor microcontroller fed by the simulated plant (hardware-in-the-loop without hardware).
"""
from dataclasses import dataclass, field
import os

PLANTS = ('sim', 'hardware', 'emulated')
TIME_MODES = ('realtime', 'lockstep')


@dataclass
class NodeSpec:
    """One node: package, executable, node name, parameter files and overrides."""

    package: str
    executable: str
    name: str
    params_files: list = field(default_factory=list)
    params: dict = field(default_factory=dict)


def config_dir():
    """The parameter files: the repository's config/ (venv) or share/testbed_bringup/config."""
    here = os.path.dirname(os.path.abspath(__file__))
    repo_config = os.path.normpath(os.path.join(here, '..', '..', '..', 'config'))
    if os.path.isfile(os.path.join(repo_config, 'controller.yaml')):
        return repo_config
    from ament_index_python.packages import get_package_share_directory
    return os.path.join(get_package_share_directory('testbed_bringup'), 'config')


def graph_nodes(plant='sim', estimator=False, time_mode='realtime', config=None):
    """The NodeSpecs of one testbed graph; ValueError names a bad argument."""
    if plant not in PLANTS:
        raise ValueError(f'plant:={plant!r}: expected one of {", ".join(PLANTS)}')
    if time_mode not in TIME_MODES:
        raise ValueError(f'time_mode:={time_mode!r}: expected one of {", ".join(TIME_MODES)}')
    cfg = config or config_dir()

    def f(name):
        return os.path.join(cfg, name)
    controller = NodeSpec('attitude_control', 'controller', 'attitude_controller',
                          [f('controller.yaml')])
    if plant == 'sim':
        plant_node = NodeSpec('sim_plant', 'plant', 'sim_plant', [f('sim_plant.yaml')],
                              {'time_mode': time_mode,
                               'sensors.publish_imu_data': not estimator})
        controller.params.update(use_sim_time=True, auto_arm=True)
        nodes = [plant_node, controller]
        if estimator:
            nodes.append(NodeSpec('attitude_control', 'estimator', 'estimator',
                                  [f('estimator.yaml')], {'use_sim_time': True}))
        return nodes
    if plant == 'hardware':
        return [NodeSpec('testbed_drivers', 'sabertooth_driver', 'sabertooth_driver',
                         [f('sabertooth.yaml')]),
                NodeSpec('testbed_drivers', 'sensor_link_driver', 'sensor_link_driver',
                         [f('sensor_link.yaml')]),
                NodeSpec('attitude_control', 'estimator', 'estimator', [f('estimator.yaml')]),
                controller]
    raise ValueError('plant:=emulated needs the serial-level emulator bridge, which is not '
                     'part of this release yet; use plant:=sim or plant:=hardware')
