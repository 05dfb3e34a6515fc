"""A validated scenario -> the ROS parameters of the controller and simulated-plant nodes.

So any scenario file can run on the ROS graph exactly as it runs in process: the main job and
the integration tests write these dicts as ``--params-file`` YAML for each node. The values are
the scenario's own, gathered under the nodes' parameter names when it was loaded
(:mod:`testbed_bringup.scenario_config`, whose :data:`~testbed_bringup.scenario_config.TO_NODES`
is the one mapping), plus what the run sets (arming, time mode, sensor model).
"""
import yaml

from testbed_common.parameters.files import matches, sections
from testbed_common.parameters.schema import ParamError

from testbed_common.validation import ConfigError
from .scenario_config import CONTROLLER, PLANT, TO_NODES


def _simulation(sc, node):
    """The ``node`` parameters of the scenario's simulation section (TO_NODES)."""
    return {name: getattr(sc.simulation, key.split('.', 1)[1])
            for key, given in TO_NODES.items() if key.startswith('simulation.')
            for n, name in given if n == node}


def controller_params(sc, auto_arm=True):
    """Flat parameter dict of the controller node (``attitude_controller``)."""
    return {**_simulation(sc, CONTROLLER), 'auto_arm': bool(auto_arm),
            **sc.controller_parameters}


def _disturbance(sc):
    """The plant node's ``disturbance.*`` parameters of the scenario's terms: the node takes
    one term of each type; no harmonic term: its amplitude 0 (the node's default is the
    paper's torque).
    """
    p = {}
    for i, term in enumerate(sc.disturbance_terms):
        kind = term['type']
        names = {leaf: TO_NODES[f'disturbance[{kind}].{leaf}'][0][1] for leaf in term
                 if leaf != 'type'}
        if any(name in p for name in names.values()):
            raise ConfigError(f'{sc.source}: disturbance[{i}]: the plant node takes one '
                              f'{kind} term')
        p.update({names[leaf]: value for leaf, value in term.items() if leaf != 'type'})
    p.setdefault('disturbance.harmonic.amplitude_Nm', [0.0, 0.0, 0.0])
    return p


def plant_params(sc, time_mode='lockstep', noise=False, seed=0, duration=True):
    """Flat parameter dict of the simulated-plant node (``sim_plant``): ``noise`` turns on the
    GY-80 model and the encoder quantisation; ``duration`` False: the plant runs forever.
    """
    p = {**sc.plant_parameters, **_simulation(sc, PLANT), 'time_mode': time_mode,
         'sensors.noise': bool(noise), 'sensors.seed': int(seed),
         'sensors.encoder_quantisation': bool(noise)}
    if not duration:
        p['duration_s'] = 0.0
    p.update(_disturbance(sc))
    return p


def write_params_file(path, node_name, params):
    """Write ``{/**/node_name: {ros__parameters: params}}`` (nested at the dots) to ``path``:
    the section matches the node in any namespace (rcl's wildcard), so a namespaced graph
    gets the same parameters.
    """
    nested = {}
    for key, value in params.items():
        d = nested
        parts = key.split('.')
        for part in parts[:-1]:
            d = d.setdefault(part, {})
        d[parts[-1]] = value
    with open(path, 'w', encoding='utf-8') as f:
        yaml.safe_dump({f'/**/{node_name}': {'ros__parameters': nested}}, f, sort_keys=False)
    return path


def flat_parameters(nested, prefix=''):
    """A nested ``ros__parameters`` mapping -> flat names (``a: {b: 1}`` -> ``a.b``), as rcl
    reads a parameter file; the inverse of the nesting :func:`write_params_file` does.
    """
    out = {}
    for key, value in nested.items():
        if isinstance(value, dict):
            out.update(flat_parameters(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


def read_params_file(path, node_name, namespace=''):
    """Flat parameters a ROS 2 parameter file gives ``node_name`` (in ``namespace``): every
    section that matches it as rcl matches them (``name``, ``/**/name``, ``/**``), later ones
    winning; raises ConfigError naming the file when none does.
    """
    fqn = f'{namespace.rstrip("/")}/{node_name}' if namespace else f'/{node_name}'
    try:
        found = [values for key, values in sections(str(path)) if matches(key, fqn)]
    except ParamError as exc:
        raise ConfigError(str(exc)) from None
    if not found:
        raise ConfigError(f'{path}: no ros__parameters section for {node_name}')
    out = {}
    for values in found:
        out.update(values)
    return out
