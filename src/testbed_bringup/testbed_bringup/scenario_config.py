"""Scenario files: load, merge with their base parameter set, validate, build.

A scenario file (config/scenarios/*.yaml) names a base parameter set (config/params/*.yaml,
the paper's section-6 or section-7 values) and overrides what differs::

    name: fig6
    base: ../params/section6.yaml
    controller: {type: adaptive_sliding, inertia_guess_scale: 10.0}

Mappings merge key by key; lists and scalars replace. Every value is checked when loaded: a bad
one raises ConfigError naming the file, the key and the rule, before anything runs.

Most keys of a scenario are parameters of the controller node or of the plant node under
another path: :data:`TO_NODES` says which, and each such key takes the default and the rule of
that node parameter (its schema: :data:`attitude_control.controller_schema.SCHEMA`,
:data:`sim_plant.plant_schema.SCHEMA`), unless :data:`SCENARIO_DEFAULTS` says why not. The
values are gathered under the nodes' names (:attr:`Scenario.controller_parameters`,
:attr:`Scenario.plant_parameters`, :attr:`Scenario.disturbance_terms`) and the run's objects
are built from them by the functions the nodes use (controller_config, trajectory_config,
physical_plant, initial_state, disturbance_torque): a scenario runs in process as it runs on
the graph (testbed_bringup.node_parameters_from_scenario writes the same values as the nodes'
parameter files). Keys of the scenario alone: :data:`SCENARIO_ONLY`; node parameters no
scenario key gives: :data:`NODE_ONLY`.
"""
from dataclasses import dataclass
import math
import os

import yaml

from attitude_control.controller_config import (controller_config, EULER_AXES,
                                                HARMONIC_SETTINGS, trajectory_config)
from attitude_control.controller_schema import SCHEMA as CONTROLLER_SCHEMA
from sim_plant.plant_config import (disturbance_torque, initial_state, paper_harmonic,
                                    PAPER_TORQUE_AMPLITUDE_NM, PAPER_TORQUE_FREQUENCY_RAD_S,
                                    physical_plant)
from sim_plant.plant_schema import SCHEMA as PLANT_SCHEMA
from testbed_common import quaternion as Q
from testbed_common.parameters import REQUIRED
from testbed_common.parameters.sections import read, SCHEMA_DEFAULT
from testbed_common.validation import attitude_from, ConfigError, Section

TOP_KEYS = ('name', 'description', 'base', 'simulation', 'plant', 'initial_state',
            'disturbance', 'trajectory', 'controller')
DISTURBANCE_TYPES = ('harmonic', 'paper_harmonic', 'constant', 'gravity_offset')
CONTROLLER, PLANT = 'attitude_controller', 'sim_plant'
#: The node schemas the scenario's keys take their defaults and rules from.
SCHEMAS = {CONTROLLER: CONTROLLER_SCHEMA, PLANT: PLANT_SCHEMA}

#: The scenario's keys (their path in the file; ``disturbance[<type>].<key>``: a key of a
#: disturbance term of that type) -> the node parameters they give, ``((node, parameter),
#: ...)``. ``<section>.*`` maps every key of the section onto the parameter of the same name
#: under the prefix. An attitude (a mapping: ``quaternion_wxyz``, or ``yaw_deg``, ``pitch_deg``,
#: ``roll_deg``, checked by testbed_common.validation.attitude_from) gives the quaternion or
#: the 3-2-1 angles; ``paper_harmonic``'s amplitude a gives the amplitudes a (1, 1, -1).
TO_NODES = {
    'simulation.control_rate_hz': ((CONTROLLER, 'control_rate_hz'), (PLANT, 'control_rate_hz')),
    'simulation.substeps': ((PLANT, 'substeps'),),
    'simulation.duration_s': ((PLANT, 'duration_s'),),
    'plant.*': ((PLANT, 'plant.'),),
    'initial_state.attitude': ((PLANT, 'initial.q_wxyz'), (PLANT, 'initial.euler_321_deg')),
    'initial_state.omega_rad_s': ((PLANT, 'initial.omega_rad_s'),),
    'initial_state.Omega_rad_s': ((PLANT, 'initial.Omega_rad_s'),),
    'disturbance[harmonic].amplitude_Nm': ((PLANT, 'disturbance.harmonic.amplitude_Nm'),),
    'disturbance[harmonic].frequency_rad_s': ((PLANT, 'disturbance.harmonic.frequency_rad_s'),),
    'disturbance[harmonic].phase_rad': ((PLANT, 'disturbance.harmonic.phase_rad'),),
    'disturbance[paper_harmonic].amplitude_Nm': ((PLANT, 'disturbance.harmonic.amplitude_Nm'),),
    'disturbance[paper_harmonic].frequency_rad_s': ((PLANT,
                                                     'disturbance.harmonic.frequency_rad_s'),),
    'disturbance[constant].torque_Nm': ((PLANT, 'disturbance.constant_Nm'),),
    'disturbance[gravity_offset].mass_kg': ((PLANT, 'disturbance.cm_offset.mass_kg'),),
    'disturbance[gravity_offset].r_cm_m': ((PLANT, 'disturbance.cm_offset.r_cm_m'),),
    'disturbance[gravity_offset].g_m_s2': ((PLANT, 'disturbance.cm_offset.g_m_s2'),),
    'trajectory.type': ((CONTROLLER, 'trajectory.type'),),
    'trajectory.attitude': ((CONTROLLER, 'trajectory.attitude_euler_321_deg'),),
    'trajectory.start': ((CONTROLLER, 'trajectory.start_euler_321_deg'),),
    'trajectory.end': ((CONTROLLER, 'trajectory.end_euler_321_deg'),),
    'trajectory.t_start_s': ((CONTROLLER, 'trajectory.t_start_s'),),
    'trajectory.duration_s': ((CONTROLLER, 'trajectory.duration_s'),),
    'trajectory.yaw.*': ((CONTROLLER, 'trajectory.yaw.'),),
    'trajectory.pitch.*': ((CONTROLLER, 'trajectory.pitch.'),),
    'trajectory.roll.*': ((CONTROLLER, 'trajectory.roll.'),),
    'controller.*': ((CONTROLLER, 'controller.'),),
}

#: The default of a key computed from other keys of the scenario (:data:`SCENARIO_DEFAULTS`).
DERIVED = 'derived from the scenario'
_TESTBED = 'a scenario states the testbed it simulates'
_PLANTS = "the plant's: the law knows the wheels unless the scenario says otherwise"
_AXIS = 'an euler_harmonic angle states its harmonic'
#: Scenario keys that do not take their node parameter's default: key -> (default, why).
#: REQUIRED: the scenario must give it; :data:`DERIVED`: computed from other keys.
SCENARIO_DEFAULTS = {
    'simulation.duration_s': (REQUIRED, "a run must end (the plant node's default, 0, runs "
                              'forever)'),
    'plant.J_kg_m2': (REQUIRED, _TESTBED),
    'plant.J_w_kg_m2': (REQUIRED, _TESTBED),
    'plant.T_m_s': (REQUIRED, _TESTBED),
    'plant.K_G_rad_per_s_V': (REQUIRED, _TESTBED),
    'plant.e_max_V': (REQUIRED, _TESTBED),
    'initial_state.attitude': (REQUIRED, 'a scenario states where the run starts'),
    'disturbance[harmonic].amplitude_Nm': (REQUIRED, 'a harmonic term states its torque'),
    'disturbance[harmonic].frequency_rad_s': (REQUIRED, 'a harmonic term states its torque'),
    'disturbance[harmonic].phase_rad': ([0.0, 0.0, 0.0], "a term's phases are 0 unless given "
                                        "(the node's default phases are the paper torque's)"),
    'disturbance[paper_harmonic].amplitude_Nm': (PAPER_TORQUE_AMPLITUDE_NM, "the paper's "
                                                 'torque (the node default torque)'),
    'disturbance[paper_harmonic].frequency_rad_s': (PAPER_TORQUE_FREQUENCY_RAD_S, "the paper's "
                                                    'torque (the node default torque)'),
    'disturbance[constant].torque_Nm': (REQUIRED, 'a constant term states its torque'),
    'disturbance[gravity_offset].mass_kg': (REQUIRED, 'an offset term states its mass'),
    'disturbance[gravity_offset].r_cm_m': (REQUIRED, 'an offset term states its offset'),
    'trajectory.attitude': (REQUIRED, 'a hold states its attitude'),
    'trajectory.start': (REQUIRED, 'a slew states where it starts'),
    'trajectory.end': (REQUIRED, 'a slew states where it ends'),
    'trajectory.duration_s': (REQUIRED, 'a slew states how long it takes'),
    **{f'trajectory.{axis}.{setting}': (REQUIRED, _AXIS) for axis in EULER_AXES
       for setting in ('amplitude_rad', 'frequency_rad_s')},
    'controller.J_w_kg_m2': (DERIVED, _PLANTS),
    'controller.T_m_s': (DERIVED, _PLANTS),
    'controller.K_G_rad_per_s_V': (DERIVED, _PLANTS),
    'controller.e_max_V': (DERIVED, "the plant's: the drivers' limit"),
    'controller.damping': (DERIVED, _PLANTS),
    'controller.J_hat0_kg_m2': (DERIVED, 'controller.inertia_guess_scale x plant.J_kg_m2'),
}

#: Keys of the scenario alone (no node parameter): key -> (default, what for).
SCENARIO_ONLY = {
    'name': ('the file name', 'the run'),
    'description': ('', 'the run, in words'),
    'base': ('none', 'the parameter set the file overrides'),
    'simulation.transient_s': (20.0, 'start of the "after transient" window of the metrics'),
    'controller.inertia_guess_scale': (1.0, 'J_hat0 = scale x plant J when J_hat0_kg_m2 is '
                                       'left out'),
}

_RUN = 'set by the run (testbed_bringup.node_parameters_from_scenario)'
_LIVE = 'supervision of the live inputs and hardware, not part of the simulated testbed'
#: Node parameters no scenario key gives: node -> {parameter: why}.
NODE_ONLY = {
    CONTROLLER: {
        'input_timeout_s': _LIVE, 'steady_timeout_s': _LIVE, 'wheel_speed_limit_rad_s': _LIVE,
        'quaternion_norm_tolerance': _LIVE, 'imu_frame_ids': _LIVE,
        'limits.omega_max_rad_s': _LIVE, 'limits.Omega_max_rad_s': _LIVE,
        'limits.stamp_jump_max_s': _LIVE, 'auto_arm': _RUN, 'keep_all_outputs': _RUN,
        'telemetry_decimation': 'the rate of the telemetry topics (a graph run records every '
                                'period)',
        'timer_lead_s': 'steady-clock timing of a live controller',
        'realtime_priority': 'scheduling of a live controller',
    },
    PLANT: {
        'time_mode': _RUN, 'sensors.noise': _RUN, 'sensors.seed': _RUN,
        'sensors.encoder_quantisation': _RUN,
        'command_timeout_s': 'realtime mode only (a scenario runs in lockstep)',
        'publish_clock': 'the graph run needs /clock',
        'diagnostics_period_s': "the node's reporting", 'lockstep.start_grace_s': _RUN,
        'lockstep.resend_period_s': _RUN, 'lockstep.wait_for_subscribers': _RUN,
        'sensors.imu_rate_hz': _RUN, 'sensors.encoder_counts_per_rev': 'the sensor model',
        'sensors.encoder_spike_probability': 'fault injection',
        'sensors.publish_imu_data': _RUN,
        'sensors.imu_data_orientation_noise_rad': 'the sensor model',
        'sensors.mag_wheel_coupling_scale': 'the sensor model',
    },
}


def targets(key):
    """The node parameters scenario key ``key`` gives (:data:`TO_NODES`), ``((node,
    parameter), ...)``; KeyError for a key that gives none.
    """
    if key in TO_NODES:
        return TO_NODES[key]
    section, _, leaf = key.rpartition('.')
    if section + '.*' not in TO_NODES:
        raise KeyError(f'{key}: no node parameter')
    return tuple((node, prefix + leaf) for node, prefix in TO_NODES[section + '.*'])


def _read(sec, leaf, key, derived=None):
    """Scenario key ``key`` (``leaf`` in ``sec``) by its node parameter's default and rule
    (:data:`SCENARIO_DEFAULTS` where it differs); a value given to a second node must pass
    that node's rule too. A number stands for all three elements of a 3-vector.
    """
    default = SCENARIO_DEFAULTS.get(key, (SCHEMA_DEFAULT, ''))[0]
    if default is DERIVED:
        default = derived
    (node, name), *others = targets(key)
    p = SCHEMAS[node][name]
    value = read(sec, leaf, p, default=default, scalar_ok=p.length == 3)
    for node, name in others:
        _, why = SCHEMAS[node][name].normalize(value)
        if why:
            sec.fail(leaf, f'{why} (rule of {node}: {name})')
    return value


def _euler_321_deg(sec, key):
    """[yaw, pitch, roll], deg, of the attitude mapping ``key`` (checked by attitude_from, in
    the scenario's key names): the angles given (one left out is 0, as attitude_from reads
    it), or those of the quaternion given.
    """
    q = attitude_from(sec, key)
    given = sec.data[key]
    if 'quaternion_wxyz' in given:
        return [math.degrees(a) for a in Q.to_euler_321(q)]
    return [float(given.get(k, 0.0)) for k in ('yaw_deg', 'pitch_deg', 'roll_deg')]


def _initial_attitude(sec):
    """The plant node's initial attitude parameter of ``initial_state.attitude``."""
    euler = _euler_321_deg(sec, 'attitude')
    given = sec.data['attitude']
    if 'quaternion_wxyz' in given:
        return {'initial.q_wxyz': [float(x) for x in given['quaternion_wxyz']]}
    return {'initial.euler_321_deg': euler}


def _under(schema, prefix):
    return [name for name, _ in schema if name.startswith(prefix)]


def _plant_values(sec):
    values = {name: _read(sec, name[len('plant.'):], name)
              for name in _under(PLANT_SCHEMA, 'plant.')}
    sec.finish()
    return values


def _controller_values(sec, plant):
    """The controller node's ``controller.*`` values of the controller section."""
    scale = sec.number('inertia_guess_scale',
                       default=SCENARIO_ONLY['controller.inertia_guess_scale'][0], gt=0.0)
    derived = {'controller.J_w_kg_m2': plant['plant.J_w_kg_m2'],
               'controller.T_m_s': plant['plant.T_m_s'],
               'controller.K_G_rad_per_s_V': plant['plant.K_G_rad_per_s_V'],
               'controller.e_max_V': plant['plant.e_max_V'],
               'controller.damping': plant['plant.damping'],
               'controller.J_hat0_kg_m2': [scale * x for x in plant['plant.J_kg_m2']]}
    values = {name: _read(sec, name[len('controller.'):], name, derived.get(name))
              for name in _under(CONTROLLER_SCHEMA, 'controller.')}
    sec.finish()
    return values


def _trajectory_values(sec):
    """The controller node's ``trajectory.*`` values of the trajectory section (the type's
    keys; the schema's defaults for the others).
    """
    values = {name: CONTROLLER_SCHEMA[name].default
              for name in _under(CONTROLLER_SCHEMA, 'trajectory.')}
    kind = values['trajectory.type'] = _read(sec, 'type', 'trajectory.type')
    if kind == 'hold':
        values['trajectory.attitude_euler_321_deg'] = _euler_321_deg(sec, 'attitude')
    elif kind == 'eigen_axis_slew':
        values['trajectory.start_euler_321_deg'] = _euler_321_deg(sec, 'start')
        values['trajectory.end_euler_321_deg'] = _euler_321_deg(sec, 'end')
        for leaf in ('t_start_s', 'duration_s'):
            values[f'trajectory.{leaf}'] = _read(sec, leaf, f'trajectory.{leaf}')
    elif kind == 'euler_harmonic':
        for axis in EULER_AXES:
            h = sec.section(axis, required=True)
            for setting in HARMONIC_SETTINGS:
                name = f'trajectory.{axis}.{setting}'
                values[name] = _read(h, setting, name)
            h.finish()
    sec.finish()
    return values


def _disturbance_terms(items, source):
    """The checked disturbance terms of the ``disturbance`` list (plant_config's term
    mappings; ``paper_harmonic`` becomes its harmonic term).
    """
    if items is None or items == []:
        return []
    if not isinstance(items, list):
        Section({}, source, '').fail('disturbance', 'must be a list of disturbances')
    terms = []
    for i, item in enumerate(items):
        sec = Section(item, source, f'disturbance[{i}]')
        kind = sec.string('type', required=True, choices=DISTURBANCE_TYPES)

        def get(leaf):
            return _read(sec, leaf, f'disturbance[{kind}].{leaf}')
        if kind == 'paper_harmonic':
            a = sec.number('amplitude_Nm', SCENARIO_DEFAULTS[
                'disturbance[paper_harmonic].amplitude_Nm'][0])
            terms.append(paper_harmonic(a, get('frequency_rad_s')))
        elif kind == 'harmonic':
            terms.append({'type': 'harmonic', 'amplitude_Nm': get('amplitude_Nm'),
                          'frequency_rad_s': get('frequency_rad_s'),
                          'phase_rad': get('phase_rad')})
        elif kind == 'constant':
            terms.append({'type': 'constant', 'torque_Nm': get('torque_Nm')})
        else:
            terms.append({'type': 'gravity_offset', 'mass_kg': get('mass_kg'),
                          'r_cm_m': get('r_cm_m'), 'g_m_s2': get('g_m_s2')})
        sec.finish()
    return terms


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that rejects duplicate keys (PyYAML silently keeps the last one)."""


def _construct_mapping(loader, node, deep=False):
    seen = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise ConfigError(f'{loader.name}: line {key_node.start_mark.line + 1}: duplicate '
                              f'key {key!r}')
        seen.add(key)
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                                 _construct_mapping)


def read_yaml(path):
    """Parse a YAML file into a dict; syntax errors name the file and line."""
    try:
        with open(path, encoding='utf-8') as f:
            loader = _UniqueKeyLoader(f)
            loader.name = str(path)
            try:
                data = loader.get_single_data()
            finally:
                loader.dispose()
    except OSError as exc:
        raise ConfigError(f'{path}: cannot read: {exc.strerror}') from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f'{path}: invalid YAML: {exc}') from exc
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f'{path}: <top>: must be a mapping, got {type(data).__name__}')
    return data


def merge(base, override):
    """Deep merge: mappings key by key, everything else replaced by the override."""
    out = dict(base)
    for k, v in override.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out


def load_merged(path, _seen=()):
    """The scenario's data with its ``base`` chain merged in (base first)."""
    path = os.path.abspath(path)
    if path in _seen:
        raise ConfigError(f'{path}: base: circular reference')
    data = read_yaml(path)
    base = data.pop('base', None)
    if base is None:
        return data
    if not isinstance(base, str):
        raise ConfigError(f'{path}: base: must be a file path, got {base!r}')
    base_path = os.path.join(os.path.dirname(path), base)
    if not os.path.exists(base_path):
        raise ConfigError(f'{path}: base: file not found: {base_path}')
    return merge(load_merged(base_path, _seen + (path,)), data)


@dataclass
class Simulation:
    """Run settings (a test or a benchmark may shorten a run: not frozen).

    Attributes:
        duration_s: run length, s.
        control_rate_hz: control rate, Hz.
        substeps: RK4 sub-steps per control period.
        transient_s: start of the "after transient" window of the metrics, s.
    """

    duration_s: float
    control_rate_hz: float
    substeps: int
    transient_s: float

    @property
    def period_s(self):
        """Control period, s."""
        return 1.0 / self.control_rate_hz

    @property
    def n_steps(self):
        """Number of control periods."""
        return int(round(self.duration_s * self.control_rate_hz))


@dataclass
class Scenario:
    """A fully validated scenario: everything needed to run it, nothing half-configured.

    Attributes:
        name, description, source: the run, in words, and its file.
        simulation: the run settings.
        plant, initial_state, disturbance: the simulated testbed (sim_plant.plant_config).
        trajectory, controller: the reference and the law's configuration
            (attitude_control.controller_config).
        controller_parameters: the controller node's ``controller.*`` and ``trajectory.*``
            values the scenario gives (every one: the schema's defaults filled in).
        plant_parameters: the plant node's ``plant.*`` and ``initial.*`` values.
        disturbance_terms: the disturbance terms (plant_config.disturbance_torque's).
    """

    name: str
    description: str
    source: str
    simulation: Simulation
    plant: object
    initial_state: object
    disturbance: object
    trajectory: object
    controller: object
    controller_parameters: dict
    plant_parameters: dict
    disturbance_terms: tuple


def load_scenario(path):
    """Load, merge and validate a scenario file; raises ConfigError on any bad value."""
    source = os.path.relpath(os.path.abspath(path))
    data = load_merged(path)
    top = Section(data, source)
    name = top.string('name', default=os.path.splitext(os.path.basename(path))[0])
    description = top.string('description', default=SCENARIO_ONLY['description'][0])
    sim_sec = top.section('simulation')
    duration = _read(sim_sec, 'duration_s', 'simulation.duration_s')
    if not duration > 0.0:
        sim_sec.fail('duration_s', f'must be > 0 (a run must end), got {duration}')
    sim = Simulation(duration_s=duration,
                     control_rate_hz=_read(sim_sec, 'control_rate_hz',
                                           'simulation.control_rate_hz'),
                     substeps=_read(sim_sec, 'substeps', 'simulation.substeps'),
                     transient_s=sim_sec.number(
                         'transient_s', default=SCENARIO_ONLY['simulation.transient_s'][0],
                         ge=0.0))
    sim_sec.finish()
    if sim.transient_s >= sim.duration_s:
        sim_sec.fail('transient_s', f'must be shorter than duration_s ({sim.duration_s})')
    plant_values = _plant_values(top.section('plant', required=True))
    plant = physical_plant(plant_values, source)
    isec = top.section('initial_state', required=True)
    initial_values = {**_initial_attitude(isec), **{
        f'initial.{leaf}': _read(isec, leaf, f'initial_state.{leaf}')
        for leaf in ('omega_rad_s', 'Omega_rad_s')}}
    isec.finish()
    state0 = initial_state(initial_values, source)
    terms = _disturbance_terms(top.raw('disturbance', default=[]), source)
    traj_values = _trajectory_values(top.section('trajectory', required=True))
    controller_values = _controller_values(top.section('controller', required=True),
                                           plant_values)
    ctrl = controller_config({'control_rate_hz': sim.control_rate_hz, **controller_values},
                             source)
    top.finish()
    return Scenario(name=name, description=description, source=source, simulation=sim,
                    plant=plant, initial_state=state0, disturbance=disturbance_torque(terms),
                    trajectory=trajectory_config(traj_values).build(), controller=ctrl,
                    controller_parameters={**controller_values, **traj_values},
                    plant_parameters={**plant_values, **initial_values},
                    disturbance_terms=tuple(terms))
