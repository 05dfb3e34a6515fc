"""Every parameter written once: a scenario file's keys take their defaults and rules from the
node schemas (testbed_bringup.scenario_config.TO_NODES), every node parameter is either given
by a scenario key or listed as the node's alone with a reason, and a default written a second
time in the scenario loader makes a test here fail.

The default test changes each schema default (to another value within its rule) and loads a
scenario that leaves the key out: the loaded value must be the changed default, so a copy of
the old default anywhere in the loader shows.
"""
import copy
import dataclasses

import pytest
import yaml

from testbed_bringup import scenario_config as S
from testbed_bringup.node_parameters_from_scenario import controller_params, plant_params
from testbed_common.parameters import REQUIRED
from testbed_common.validation import ConfigError

SECTION6_J = [[0.4, -0.0016, 0.0174], [-0.0016, 3.3033, 0.0088], [0.0174, 0.0088, 3.3687]]
TRAJECTORIES = {           # the keys each trajectory type requires, nothing else
    'hold': {'type': 'hold', 'attitude': {'yaw_deg': 10.0}},
    'eigen_axis_slew': {'type': 'eigen_axis_slew', 'start': {'yaw_deg': 0.0},
                        'end': {'yaw_deg': 20.0, 'pitch_deg': 5.0}, 'duration_s': 10.0},
    'euler_harmonic': {'type': 'euler_harmonic',
                       **{axis: {'amplitude_rad': 0.1, 'frequency_rad_s': 0.2}
                          for axis in ('yaw', 'pitch', 'roll')}},
}
TERMS = {                  # the keys each disturbance term requires, nothing else
    'harmonic': {'type': 'harmonic', 'amplitude_Nm': [0.01, 0.02, 0.03],
                 'frequency_rad_s': 0.05},
    'paper_harmonic': {'type': 'paper_harmonic'},
    'constant': {'type': 'constant', 'torque_Nm': [0.001, 0.0, -0.002]},
    'gravity_offset': {'type': 'gravity_offset', 'mass_kg': 20.0, 'r_cm_m': [0.0, 0.0, 1e-4]},
}


def minimal(trajectory='hold', term=None):
    """A scenario with only the keys a scenario must give (no base file)."""
    data = {
        'simulation': {'duration_s': 30.0},
        'plant': {'J_kg_m2': SECTION6_J, 'J_w_kg_m2': 0.00172, 'T_m_s': 5.9935,
                  'K_G_rad_per_s_V': 28.053, 'e_max_V': 40.0},
        'initial_state': {'attitude': {'yaw_deg': -5.0, 'pitch_deg': 5.0}},
        'trajectory': copy.deepcopy(TRAJECTORIES[trajectory]),
        'controller': {'type': 'adaptive_sliding'},
    }
    if term is not None:
        data['disturbance'] = [copy.deepcopy(TERMS[term])]
    return data


def load(tmp_path, data, name='scenario.yaml'):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return S.load_scenario(path)


def node_values(sc):
    """What the scenario gives each node, as the graph run writes it."""
    return {S.CONTROLLER: controller_params(sc), S.PLANT: plant_params(sc)}


def mapped():
    """{(node, parameter): scenario key} of every node parameter a scenario key gives."""
    out = {}
    for key, targets in S.TO_NODES.items():
        if key.endswith('.*'):
            for node, prefix in targets:
                for name in S.SCHEMAS[node].params:
                    if name.startswith(prefix):
                        out[(node, name)] = key[:-1] + name[len(prefix):]
        else:
            for target in targets:
                out.setdefault(target, key)
    return out


def test_every_node_parameter_is_given_by_a_scenario_key_or_the_nodes_alone():
    given = mapped()
    for node, schema in S.SCHEMAS.items():
        only = S.NODE_ONLY[node]
        for name in schema.params:
            assert ((node, name) in given) != (name in only), (
                f'{node}: {name}: neither given by a scenario key nor listed in NODE_ONLY (or '
                'both)')
        for name, why in only.items():
            assert name in schema.params and why.strip(), (node, name)
    for node, name in given:
        assert name in S.SCHEMAS[node].params, (node, name)
    for key in S.SCENARIO_DEFAULTS:
        assert S.targets(key), key              # (KeyError for a key that maps nowhere)
    assert not set(S.SCENARIO_DEFAULTS) & set(S.SCENARIO_ONLY)


def _other_value(p):
    """A value within ``p``'s rule other than its default."""
    d = p.default
    if p.kind == 'bool':
        return not d
    if p.kind == 'string':
        return next(c for c in p.choices if c != d)
    if p.kind == 'integer':
        candidates = [d + 1, d - 1]
    elif p.kind == 'double':
        candidates = [d * 1.5, d * 0.5, d + 1.0, d + 0.25]
    else:
        candidates = [[x * 1.5 if x else 0.25 for x in d], [x * 0.5 + 0.125 for x in d]]
    for value in candidates:
        if value != d and not p.normalize(value)[1]:
            return value
    raise AssertionError(f'no other value for {p}')


def _cases():
    """(scenario key, (node, parameter), trajectory type, term type) of every key that takes
    its node parameter's default.
    """
    out = []
    for (node, name), key in sorted(mapped().items()):
        if key in S.SCENARIO_DEFAULTS or key.endswith(('.attitude', '.start', '.end')):
            continue
        if S.targets(key)[0] != (node, name) or S.SCHEMAS[node][name].required:
            continue                         # the default is the first target's
        trajectory = ('euler_harmonic' if key.startswith(('trajectory.yaw', 'trajectory.pitch',
                                                          'trajectory.roll'))
                      else 'eigen_axis_slew' if key == 'trajectory.t_start_s' else 'hold')
        term = key[len('disturbance['):key.index(']')] if key.startswith('disturbance[') \
            else None
        out.append((key, (node, name), trajectory, term))
    return out


CASES = _cases()


def test_the_default_cases_cover_the_mapped_keys():
    keys = {c[0] for c in CASES}
    assert {'controller.lambda_per_s', 'controller.J_hat_max_kg_m2', 'plant.damping',
            'simulation.control_rate_hz', 'simulation.substeps', 'trajectory.t_start_s',
            'trajectory.roll.offset_rad', 'disturbance[gravity_offset].g_m_s2',
            'initial_state.Omega_rad_s'} <= keys
    assert len(keys) >= 30


@pytest.mark.parametrize('key,target,trajectory,term', CASES, ids=[c[0] for c in CASES])
def test_a_left_out_key_takes_the_schema_default(tmp_path, monkeypatch, key, target, trajectory,
                                                 term):
    node, name = target
    p = S.SCHEMAS[node][name]
    assert p.default is not REQUIRED, key
    new = _other_value(p)
    monkeypatch.setitem(S.SCHEMAS[node].params, name, dataclasses.replace(p, default=new))
    sc = load(tmp_path, minimal(trajectory, term))
    values = node_values(sc)
    if term is None:
        got = [values[n][t] for n, t in S.targets(key)]
    else:
        leaf = key.split('.', 1)[1]
        got = [sc.disturbance_terms[0][leaf]]
    assert got == [new] * len(got), f'{key}: loaded {got}, the schema default is {new}'


def test_a_value_given_to_two_nodes_has_one_default():
    """simulation.control_rate_hz goes to the controller and to the plant: their schemas'
    defaults must agree (the scenario takes the first's).
    """
    shared = {key: targets for key, targets in S.TO_NODES.items()
              if len(targets) > 1 and key != 'initial_state.attitude'}   # (q or Euler angles)
    assert 'simulation.control_rate_hz' in shared
    for key, targets in shared.items():
        defaults = [S.SCHEMAS[n][t].default for n, t in targets]
        assert defaults == defaults[:1] * len(defaults), (key, targets, defaults)


def _required_cases():
    """(key, a complete scenario, the key's path in it, the name the refusal gives) of every
    key a scenario must give: those SCENARIO_DEFAULTS requires, and those the node requires.
    """
    required = [key for key, (default, _why) in S.SCENARIO_DEFAULTS.items()
                if default is REQUIRED]
    required += sorted(key for (node, name), key in mapped().items()
                       if S.SCHEMAS[node][name].required and key not in S.SCENARIO_DEFAULTS)
    out = []
    for key in required:
        if key.startswith('disturbance['):
            term, leaf = key[len('disturbance['):].split('].')
            out.append((key, minimal(term=term), ('disturbance', 0, leaf),
                        f'disturbance[0].{leaf}'))
            continue
        section, leaf = key.split('.', 1)
        trajectory = 'hold'
        if section == 'trajectory':
            trajectory = next(t for t, d in TRAJECTORIES.items() if leaf.split('.')[0] in d)
        path = (section, *leaf.split('.'))
        out.append((key, minimal(trajectory), path, key))
    return out


@pytest.mark.parametrize('key,data,path,named', _required_cases(),
                         ids=[c[0] for c in _required_cases()])
def test_a_key_the_scenario_must_give_is_required(tmp_path, key, data, path, named):
    load(tmp_path, data)                            # complete: loads
    d = data
    for part in path[:-1]:
        d = d[part]
    del d[path[-1]]
    with pytest.raises(ConfigError) as err:
        load(tmp_path, data)
    assert named in str(err.value) and 'required' in str(err.value), str(err.value)


def test_the_law_knows_the_plant_unless_told_otherwise(tmp_path):
    data = minimal()
    data['plant']['damping'] = 'absolute'
    data['controller']['inertia_guess_scale'] = 3.0
    sc = load(tmp_path, data)
    act = sc.controller.actuator
    assert act.J_w.tolist() == [0.00172] * 3 and act.T_m.tolist() == [5.9935] * 3
    assert act.K_G.tolist() == [28.053] * 3 and act.e_max == 40.0
    assert act.damping == 'absolute'
    assert sc.controller.J_hat0.tolist() == [[3.0 * x for x in row] for row in SECTION6_J]
    data['controller'].update(T_m_s=6.5, damping='relative', J_hat0_kg_m2=SECTION6_J)
    sc = load(tmp_path, data)
    assert sc.controller.actuator.T_m.tolist() == [6.5] * 3
    assert sc.controller.actuator.damping == 'relative'
    assert sc.controller.J_hat0.tolist() == SECTION6_J


def test_a_scenario_value_beyond_the_node_rule_is_refused(tmp_path):
    """The rules are the schemas': a gain the controller node would refuse is refused when
    the scenario is loaded, naming the scenario key.
    """
    data = minimal()
    data['controller']['K_N_m_s_per_rad'] = [4.0, 2e4, 4.0]        # node rule: <= 1e4
    with pytest.raises(ConfigError, match=r'controller\.K_N_m_s_per_rad\[1\]: must be <= '):
        load(tmp_path, data)
    data = minimal()
    data['simulation']['control_rate_hz'] = 5000.0                 # controller: <= 2000 Hz
    with pytest.raises(ConfigError, match=r'simulation\.control_rate_hz: must be <= 2000'):
        load(tmp_path, data)
