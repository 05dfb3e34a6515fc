"""ROS 2 node ``emulated_hardware``: the simulated plant behind a virtual Sabertooth and a
virtual sensor microcontroller on pseudo-terminals (``plant:=emulated``).

Thin wrapper over :class:`testbed_bringup.emulated_hardware.EmulatedHardware`: it creates the
two ptys (the symlinks ``sabertooth_port`` and ``sensors_port``, which the real driver nodes
open as their ``port``), runs the emulated hardware on a steady-clock timer at the IMU rate and
publishes:

* ``attitude/ground_truth`` nav_msgs/Odometry (reliable): true attitude (body in ``lab``, child
  frame ``base_link``) and body rate at every IMU sample, stamped with the ROS time of the
  sample (ROS time at start + MCU time: the instant the sample goes out);
* ``~/applied_voltage`` geometry_msgs/Vector3Stamped (reliable): the voltages across the
  motors x, y, z (V) held from that stamp on, as read from the emulated Sabertooth;
* ``/diagnostics``: platform state, plant and MCU time, real-time lag, link and fault counters.

Plant parameters: the flat names of the ``sim_plant`` node (validated by
:mod:`sim_plant.plant_schema`; config/emulated_hardware.yaml holds the Fig. 6 conditions). The
Sabertooth wheel map and the sensor-link ranges, axis maps and counts come from the drivers'
parameter files (``driver_params_files``, read as the drivers in this node's namespace read
them: :func:`testbed_bringup.graph.driver_parameters`), so the emulated hardware is wired like
the config.

Fault injection (std_srvs services, private names):

* ``~/pull_sabertooth_cable`` SetBool: true pulls the Sabertooth line (outputs stop, the pty
  disappears), false plugs a fresh pty in under the same path;
* ``~/pull_sensor_cable`` SetBool: the same for the sensor MCU (plugging it back reboots it);
* ``~/corrupt_sensor_frames`` Trigger: one random byte of each of the next
  ``fault.corrupt_frames`` frames on the wire is changed;
* ``~/drop_sensor_frames`` Trigger: the next ``fault.drop_frames`` frames are not sent;
* ``~/encoder_spike`` Trigger: the next encoder frame carries ``fault.encoder_spike_factor``
  times the true counts;
* ``~/stuck_sensor`` SetBool: ``fault.stuck_sensor`` (gyro, accel or mag) freezes / recovers.
"""
import os
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_srvs.srv import SetBool, Trigger

from testbed_common.nodes.parameters import NodeParameters
from testbed_common.parameters import Param, Schema

from testbed_common.nodes import topics
from testbed_common.nodes.runner import run_node
from sim_plant import plant_schema
from sim_plant.nodes import plant_messages as conv
from testbed_bringup import emulated_hardware
from testbed_bringup.graph import driver_parameters, SABERTOOTH_NODE, SENSOR_LINK_NODE
from testbed_common.nodes import diagnostics as diag
from testbed_drivers.emulators.pty_port import PtyPort
from testbed_drivers.emulators.virtual_mcu import VirtualMcu
from testbed_drivers.emulators.virtual_sabertooth import VirtualSabertooth, VirtualSabertoothPty

NODE_NAME = 'emulated_hardware'
NS_PER_S = 1_000_000_000

#: The node's own parameters (the plant's come from sim_plant.plant_schema.SCHEMA).
OWN_PARAMETERS = {
    'sabertooth_port': Param('string', '/tmp/testbed_sabertooth', 'symlink to the emulated '
                             'Sabertooth pty (= the sabertooth_driver port)'),
    'sensors_port': Param('string', '/tmp/testbed_sensors', 'symlink to the emulated sensor '
                          'MCU pty (= the sensor_link_driver port)'),
    'driver_params_files': Param('string_array', [''], 'parameter files of the drivers (wheel '
                                 'map, sensor ranges, axis maps, counts); later files win'),
    'battery_v': Param('double', 33.6, 'battery voltage of the emulated Sabertooths', 'V',
                       ge=6.0, le=33.6),
    'describe_timeout_s': Param('double', 0.1, 'DEScribe serial timeout of the emulated '
                                'Sabertooths (<= 0: Infinity)', 's', le=16.383),
    'sabertooth_replies': Param('bool', True, 'the emulated Sabertooths answer Get requests '
                                '(S2 wired)'),
    'pace_sabertooth_at_baud': Param('bool', True, 'receive no faster than the driver baud '
                                     'rate'),
    'hold_until_command': Param('bool', True, 'platform clamped at the initial state until the '
                                'Sabertooth applies a non-zero voltage'),
    'max_catch_up_s': Param('double', 0.25, 'largest real-time lag caught up in one tick', 's',
                            gt=0.0, le=60.0),
    'mag_motor_field_scale': Param('double', 1.0, "factor on the GY-80 model's field of the "
                                   'wheel motors at the magnetometer (1: as the sim plant; 0: '
                                   'none)', ge=0.0, le=100.0),
    'truth_decimation': Param('integer', 1, 'publish the ground truth and the applied voltage '
                              'every n-th IMU sample', ge=1, le=100000),
    'fault.corrupt_frames': Param('integer', 10, 'frames damaged per corrupt_sensor_frames '
                                  'call', ge=0, le=1000000),
    'fault.drop_frames': Param('integer', 10, 'frames dropped per drop_sensor_frames call',
                               ge=0, le=1000000),
    'fault.encoder_spike_factor': Param('double', 100.0, 'count multiplier of encoder_spike',
                                        gt=0.0, le=1e9),
    'fault.stuck_sensor': Param('string', 'gyro', 'sensor frozen by stuck_sensor',
                                choices=('gyro', 'accel', 'mag')),
}
#: The node's parameter schema: the simulated plant's and its own (OWN_SCHEMA: the docs list
#: the plant's once, under sim_plant).
SCHEMA = Schema(NODE_NAME, {**plant_schema.SCHEMA.params, **OWN_PARAMETERS})
OWN_SCHEMA = Schema(NODE_NAME, OWN_PARAMETERS)


class EmulatedHardwareNode(Node):
    """The emulated testbed hardware (see the module docstring)."""

    def __init__(self, **kwargs):
        """Validate the parameters (ConfigError / ValueError), create the ptys and topics."""
        super().__init__(NODE_NAME, **kwargs)
        self.params = NodeParameters(
            self, SCHEMA, overrides={p.name: p.value for p in kwargs.get('parameter_overrides',
                                                                         [])})
        self.params.log_effective()
        values = self.params.values
        self.cfg = plant_schema.load({n: values[n] for n in plant_schema.SCHEMA.params
                                      if values[n] is not None})
        p = {name: values[name] for name in OWN_PARAMETERS}
        self.prm = p
        files = [f for f in p['driver_params_files'] if f]
        saber = driver_parameters(files, SABERTOOTH_NODE, self.get_namespace())
        link = driver_parameters(files, SENSOR_LINK_NODE, self.get_namespace())
        self.wiring = emulated_hardware.sabertooth_wiring(saber)
        imu_rate_hz = self.cfg.control_rate_hz * self.cfg.imu_per_period
        mcu_cfg = emulated_hardware.mcu_config(link, imu_rate_hz)
        emulated_hardware.warm_up(self.cfg)
        self._made_dirs = []
        for path in (p['sabertooth_port'], p['sensors_port']):
            folder = os.path.dirname(os.path.abspath(path))
            if not os.path.isdir(folder):
                os.makedirs(folder, exist_ok=True)
                self._made_dirs.append(folder)
        timeout = p['describe_timeout_s'] if p['describe_timeout_s'] > 0 else None
        core = VirtualSabertooth(sorted({a for a, _, _ in self.wiring}), p['battery_v'],
                                 describe_timeout_s=timeout, replies=p['sabertooth_replies'])
        self.sabertooth = VirtualSabertoothPty(
            core, link_path=p['sabertooth_port'],
            baud=int(saber['baud']) if p['pace_sabertooth_at_baud'] else None).start()
        self.mcu = VirtualMcu(mcu_cfg, port=PtyPort(p['sensors_port']), seed=self.cfg.seed)
        self.hardware = emulated_hardware.EmulatedHardware(
            self.cfg, self.sabertooth, self.mcu, self.wiring,
            wheel_directions=[int(d) for d in link['wheel_directions']],
            hold_until_command=p['hold_until_command'], max_catch_up_s=p['max_catch_up_s'],
            mag_motor_field_scale=p['mag_motor_field_scale'])
        self.faults = {'sabertooth_cable_pulls': 0, 'sensor_cable_pulls': 0,
                       'corrupted_frames_requested': 0, 'dropped_frames_requested': 0,
                       'encoder_spikes': 0, 'stuck_sensor': 'none'}
        self.pub_truth = self.create_publisher(Odometry, topics.GROUND_TRUTH,
                                               topics.TELEMETRY_QOS)
        self.pub_volt = self.create_publisher(Vector3Stamped, '~/applied_voltage',
                                              topics.TELEMETRY_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        self.create_service(SetBool, '~/pull_sabertooth_cable', self._on_pull_sabertooth)
        self.create_service(SetBool, '~/pull_sensor_cable', self._on_pull_sensors)
        self.create_service(Trigger, '~/corrupt_sensor_frames', self._on_corrupt)
        self.create_service(Trigger, '~/drop_sensor_frames', self._on_drop)
        self.create_service(Trigger, '~/encoder_spike', self._on_spike)
        self.create_service(SetBool, '~/stuck_sensor', self._on_stuck)
        self._mono0 = None
        self._n_truth = -1
        self._decimation = max(1, int(p['truth_decimation']))
        self._ros0_ns = None
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.hardware.dt, self._on_tick, clock=steady)
        self.create_timer(self.cfg.diagnostics_period_s, self._publish_diagnostics,
                          clock=steady)
        self.hardware_id = (f'emulated Sabertooth {p["sabertooth_port"]}, emulated sensor MCU '
                            f'{p["sensors_port"]}')
        self.get_logger().info(
            f'emulated Sabertooth on {p["sabertooth_port"]} (wheels x,y,z -> '
            + ', '.join(f'{a}/M{c}' for a, c, _ in self.wiring)
            + f', battery {p["battery_v"]:g} V), sensor MCU on {p["sensors_port"]} '
            f'(IMU {imu_rate_hz:g} Hz); platform '
            + ('clamped until the first non-zero voltage' if self.hardware.held else 'free'))

    # ------------------------------------------------------------------ real time
    def _on_tick(self):
        mono = time.monotonic()
        if self._mono0 is None:
            self._mono0 = mono
            self._ros0_ns = self.get_clock().now().nanoseconds
            self.mcu.boot(0.0)
        for truth in self.hardware.tick(mono - self._mono0):
            self._n_truth += 1
            if self._n_truth % self._decimation:
                continue
            stamp_ns = self._ros0_ns + int(round(truth.t_s * NS_PER_S))
            self.pub_truth.publish(conv.ground_truth(stamp_ns, truth.q, truth.omega_rad_s))
            v = Vector3Stamped()
            v.header.stamp = conv.time_msg(stamp_ns)
            v.header.frame_id = topics.BODY_FRAME
            v.vector.x, v.vector.y, v.vector.z = (float(e) for e in self.hardware.e_V)
            self.pub_volt.publish(v)

    # ------------------------------------------------------------------ faults
    def _mcu_t(self):
        return self.hardware.t_s

    def _on_pull_sabertooth(self, request, response):
        if request.data:
            self.sabertooth.pull_cable()
            self.faults['sabertooth_cable_pulls'] += 1
            response.message = 'Sabertooth line pulled: outputs stopped'
        else:
            self.sabertooth.restore_cable()
            response.message = f'Sabertooth line plugged in at {self.prm["sabertooth_port"]}'
        self.get_logger().warning(response.message)
        response.success = True
        self._publish_diagnostics()
        return response

    def _on_pull_sensors(self, request, response):
        if request.data:
            self.mcu.pull_cable()
            self.hardware.sensor_link_up = False
            self.faults['sensor_cable_pulls'] += 1
            response.message = 'sensor MCU cable pulled'
        else:
            self.mcu.plug_cable(self._mcu_t(), reboot=True)
            self.hardware.sensor_link_up = True
            response.message = f'sensor MCU plugged in (rebooted) at {self.prm["sensors_port"]}'
        self.get_logger().warning(response.message)
        response.success = True
        return response

    def _on_corrupt(self, request, response):
        n = int(self.prm['fault.corrupt_frames'])
        self.mcu.corrupt_next(n)
        self.faults['corrupted_frames_requested'] += n
        response.success, response.message = True, f'corrupting the next {n} sensor frames'
        return response

    def _on_drop(self, request, response):
        n = int(self.prm['fault.drop_frames'])
        self.mcu.drop_next(n)
        self.faults['dropped_frames_requested'] += n
        response.success, response.message = True, f'dropping the next {n} sensor frames'
        return response

    def _on_spike(self, request, response):
        factor = float(self.prm['fault.encoder_spike_factor'])
        self.mcu.spike_next_encoder(factor)
        self.faults['encoder_spikes'] += 1
        response.success = True
        response.message = f'next encoder frame: {factor:g} x the true counts'
        return response

    def _on_stuck(self, request, response):
        sensor = self.prm['fault.stuck_sensor']
        self.mcu.set_stuck(sensor, bool(request.data))
        self.faults['stuck_sensor'] = sensor if request.data else 'none'
        response.success = True
        response.message = f'{sensor} {"stuck" if request.data else "recovered"}'
        return response

    # ------------------------------------------------------------------ diagnostics
    def _publish_diagnostics(self):
        values = self.hardware.status()
        values.update(self.faults)
        saber_open = self.sabertooth.pty.is_open
        core = self.sabertooth.core
        values.update({
            'sabertooth_line': 'plugged' if saber_open else 'pulled',
            'sabertooth_bytes_received': self.sabertooth.bytes_received,
            'sabertooth_packets_acted': core.acted,
            'sabertooth_motor_commands': core.motor_commands,
            'sabertooth_timed_out': [a for a in core.addresses if core.timed_out[a]],
            'sensor_line': 'plugged' if self.mcu.port.is_open else 'pulled',
            'sensor_frames_sent': self.mcu.frames_sent,
        })
        level, message = diag.OK, values['platform']
        if not saber_open or not self.mcu.port.is_open or self.faults['stuck_sensor'] != 'none':
            level, message = diag.WARN, 'fault injected: ' + ', '.join(
                t for t, on in (('Sabertooth line pulled', not saber_open),
                                ('sensor cable pulled', not self.mcu.port.is_open),
                                (f'{self.faults["stuck_sensor"]} stuck',
                                 self.faults['stuck_sensor'] != 'none')) if on)
        st = diag.status(f'{self.get_name()}: emulated testbed hardware', level, message,
                         self.hardware_id, values)
        self.pub_diag.publish(diag.array([st], self.get_clock().now().to_msg()))

    def shutdown(self):
        """Called by run_node on exit: stop the emulators and remove the ptys."""
        self.close()

    def close(self):
        """Stop the emulators, remove the ptys and the folders this node created."""
        self.sabertooth.stop()
        self.mcu.close()
        for folder in self._made_dirs:
            try:
                os.rmdir(folder)
            except OSError:
                pass


def main(args=None):
    """Entry point (console script ``emulated_hardware``); returns the process exit code."""
    return run_node(EmulatedHardwareNode, args, NODE_NAME)


if __name__ == '__main__':
    sys.exit(main())
