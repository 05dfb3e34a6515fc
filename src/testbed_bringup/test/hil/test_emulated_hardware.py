"""The emulated hardware's core without ROS (emulated_hardware.EmulatedHardware): timing,
clamp, wiring, configuration.
"""
import io

import numpy as np
import pytest
import yaml

from sim_plant import plant_schema
from testbed_bringup import emulated_hardware
from testbed_bringup.graph import driver_parameters, graph_nodes
from testbed_bringup.node_parameters_from_scenario import flat_parameters, read_params_file
from testbed_drivers.emulators.virtual_mcu import VirtualMcu
from testbed_drivers.sensor_link import messages as m
from testbed_drivers.sensor_link.parser import FrameParser
from testbed_common.testing.paths import CONFIG  # noqa: I100


class FakeSabertooth:
    def __init__(self):
        self.volts = {(128, 1): 0.0, (128, 2): 0.0, (129, 1): 0.0}

    def wheel_voltages(self, wiring):
        return [pol * self.volts[(a, c)] for a, c, pol in wiring]


def _emulated_sim_values():
    doc = yaml.safe_load((CONFIG / 'emulated_hardware.yaml').read_text())
    flat = flat_parameters(doc['/**/emulated_hardware']['ros__parameters'])
    return {k: v for k, v in flat.items() if k in plant_schema.SCHEMA.params}


def test_emulated_plant_is_the_sim_plant_fig6_plant():
    sim = read_params_file(CONFIG / 'sim_plant.yaml', 'sim_plant')
    emu = _emulated_sim_values()
    for key, value in sim.items():
        if key.startswith(('plant.', 'initial.', 'disturbance.')) or key == 'control_rate_hz':
            assert emu[key] == value, key


def _hardware(hold=True):
    cfg = plant_schema.load(_emulated_sim_values())
    files = [CONFIG / 'sabertooth.yaml', CONFIG / 'sensor_link.yaml']
    saber = driver_parameters(files, 'sabertooth_driver')
    link = driver_parameters(files, 'sensor_link_driver')
    line = io.BytesIO()                         # the MCU's serial line, kept in memory
    mcu = VirtualMcu(emulated_hardware.mcu_config(link, 200.0), port=line)
    mcu.boot()
    st = FakeSabertooth()
    b = emulated_hardware.EmulatedHardware(cfg, st, mcu,
                                           emulated_hardware.sabertooth_wiring(saber),
                                           hold_until_command=hold)
    return b, st, line


def test_samples_at_the_imu_rate_and_clamped_until_the_first_voltage():
    b, st, line = _hardware()
    assert b.dt == pytest.approx(0.005)
    out = []
    for k in range(1, 41):                      # 0.2 s in 5 ms ticks
        out += b.tick(k * 0.005)
    assert [t.t_s for t in out] == pytest.approx([0.005 * i for i in range(41)])
    assert b.held and b.plant.t == 0.0
    q0 = out[0].q
    assert all(np.allclose(t.q, q0) for t in out)
    st.volts[(129, 1)] = 5.0                    # wheel z
    for k in range(41, 81):
        out += b.tick(k * 0.005)
    assert not b.held and b.released_at_s == pytest.approx(0.205)
    assert out[-1].Omega_rad_s[2] > 0.5 > 10 * abs(out[-1].Omega_rad_s[0])
    frames = FrameParser().feed(line.getvalue())
    imu = [f for f in frames if f.msg_type == m.IMU]
    enc = [f for f in frames if f.msg_type == m.ENCODERS]
    assert len(imu) == len(enc) == len(out)
    assert enc[-1].msg.counts[2] > 10 * abs(enc[-1].msg.counts[0])


def test_late_tick_catches_up_and_a_long_stall_pauses_the_plant():
    b, _, _ = _hardware(hold=False)
    assert len(b.tick(0.1)) == 21               # 0 .. 100 ms, one tick 95 ms late
    assert b.slips == 0
    b.tick(2.0)                                 # beyond max_catch_up_s: plant pauses
    assert b.slips == 1
    assert b.t_s > 2.0 and b.plant.t < 0.5


def test_emulated_graph_gives_both_sides_the_same_ports():
    specs = {s.name: s for s in graph_nodes('emulated')}
    hardware = specs['emulated_hardware'].params
    assert specs['sabertooth_driver'].params['port'] == hardware['sabertooth_port']
    assert specs['sensor_link_driver'].params['port'] == hardware['sensors_port']
    assert set(specs) == {'emulated_hardware', 'sabertooth_driver', 'sensor_link_driver',
                          'estimator', 'attitude_controller'}
