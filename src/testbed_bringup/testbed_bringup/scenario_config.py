"""Scenario files: load, merge with their base parameter set, validate, build.

A scenario file (config/scenarios/*.yaml) names a base parameter set (config/params/*.yaml,
the paper's section-6 or section-7 values) and overrides what differs::

    name: fig6
    base: ../params/section6.yaml
    controller: {type: adaptive_sliding, inertia_guess_scale: 10.0}

Mappings merge key by key; lists and scalars replace. Every value is checked when loaded
(:mod:`attitude_control.validation`): a bad one raises ConfigError naming the file, the key and
the rule, before anything runs.
"""
from dataclasses import dataclass
import os

import numpy as np
import yaml

from attitude_control.laws.actuator import ActuatorModel
from attitude_control.params import controller_config, trajectory
from attitude_control.validation import ConfigError, Section
from sim_plant.params import disturbance, initial_state, plant_params

TOP_KEYS = ('name', 'description', 'base', 'simulation', 'plant', 'initial_state',
            'disturbance', 'trajectory', 'controller')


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
    """Run settings: duration_s, control_rate_hz, substeps, transient_s."""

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
    """A fully validated scenario: everything needed to run it, nothing half-configured."""

    name: str
    description: str
    source: str
    simulation: Simulation
    plant: object
    initial_state: object
    disturbance: object
    trajectory: object
    controller: object
    disturbance_spec: list
    trajectory_spec: dict


def load_scenario(path):
    """Load, merge and validate a scenario file; raises ConfigError on any bad value."""
    source = os.path.relpath(os.path.abspath(path))
    data = load_merged(path)
    top = Section(data, source)
    name = top.string('name', default=os.path.splitext(os.path.basename(path))[0])
    description = top.string('description', default='')
    sim_sec = top.section('simulation')
    sim = Simulation(duration_s=sim_sec.number('duration_s', default=100.0, gt=0.0),
                     control_rate_hz=sim_sec.number('control_rate_hz', default=100.0, gt=0.0),
                     substeps=sim_sec.integer('substeps', default=5, ge=1, le=1000),
                     transient_s=sim_sec.number('transient_s', default=20.0, ge=0.0))
    sim_sec.finish()
    if sim.transient_s >= sim.duration_s:
        sim_sec.fail('transient_s', f'must be shorter than duration_s ({sim.duration_s})')
    plant = plant_params(top.section('plant', required=True))
    state0 = initial_state(top.section('initial_state', required=True))
    dist_items = top.raw('disturbance', default=[])
    dist = disturbance(dist_items, source)
    traj_sec = top.section('trajectory', required=True)
    traj = trajectory(traj_sec)
    csec = top.section('controller', required=True)
    scale = csec.number('inertia_guess_scale', default=1.0, gt=0.0)
    truth = ActuatorModel(J_w=np.asarray(plant.J_w), T_m=np.asarray(plant.T_m),
                          K_G=np.asarray(plant.K_G), e_max=plant.e_max, damping=plant.damping)
    ctrl = controller_config(csec, sim.period_s, actuator_defaults=truth,
                             J_hat0_default=scale * np.asarray(plant.J))
    csec.finish()
    top.finish()
    return Scenario(name=name, description=description, source=source, simulation=sim,
                    plant=plant, initial_state=state0, disturbance=dist, trajectory=traj,
                    controller=ctrl, disturbance_spec=list(dist_items or []),
                    trajectory_spec=dict(traj_sec.data))
