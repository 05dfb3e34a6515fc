"""testbed_common's parameter engine, pure: rules, normalization, resolution, the rcl rules
for parameter-file node names, ``--ros-args`` parsing and the file checks (expected values
written by hand from the rcl documentation: a bare node name is absolute, ``*`` is one token,
``**`` any number of tokens).
"""
import math

import pytest

from testbed_common.parameters import Param, ParamError, REQUIRED, Schema
from testbed_common.parameters.files import (file_sections, flatten, gather, matches,
                                             node_values, parse_ros_args)

SCHEMA = Schema('demo', {
    'rate_hz': Param('double', 100.0, 'rate', 'Hz', ge=1.0, le=1000.0, settable=True),
    'gain.K': Param('double_array', [1.0, 2.0, 3.0], 'gains', 'N m', length=3, gt=0.0),
    'mode': Param('string', 'a', 'mode', choices=('a', 'b')),
    'count': Param('integer', 5, 'count', ge=0),
    'flag': Param('bool', True, 'flag', settable=True),
    'J': Param('double_array', REQUIRED, 'inertia', 'kg m^2', length=2,
               check=lambda v: '' if v[0] < v[1] else 'first below second',
               check_text='increasing'),
})


def test_rules_in_words():
    assert SCHEMA['rate_hz'].rule() == 'a number in [1, 1000]'
    assert SCHEMA['gain.K'].rule() == '3 numbers, each > 0'
    assert SCHEMA['mode'].rule() == 'one of a, b'
    assert SCHEMA['count'].rule() == 'an integer >= 0'
    assert SCHEMA['J'].rule() == '2 numbers; increasing'


@pytest.mark.parametrize('name,value,why', [
    ('rate_hz', 0.5, 'must be >= 1, got 0.5'),
    ('rate_hz', math.nan, 'must be finite'),
    ('rate_hz', 'fast', 'must be a number'),
    ('rate_hz', True, 'must be a number'),            # a bool is not a number
    ('gain.K', [1.0, -2.0, 3.0], 'element [1] must be > 0, got -2'),
    ('gain.K', [1.0, 2.0], 'must have 3 elements, got 2'),
    ('gain.K', 'abc', 'must be a list'),
    ('mode', 'c', "must be one of a, b, got 'c'"),
    ('count', 2.0, 'must be an integer'),
    ('flag', 'yes', 'must be true or false'),
    ('J', [2.0, 1.0], 'first below second'),
])
def test_broken_rules_are_named(name, value, why):
    with pytest.raises(ParamError) as e:
        SCHEMA.check(name, value, 'f.yaml')
    assert str(e.value).startswith(f'f.yaml: {name}: ') and why in str(e.value)
    assert f'(rule: {SCHEMA[name].rule()})' in str(e.value)


def test_normalization():
    assert SCHEMA.check('rate_hz', 50, 'x') == 50.0 and isinstance(
        SCHEMA.check('rate_hz', 50, 'x'), float)                  # an integer for a double
    assert SCHEMA.check('gain.K', (1, 2, 3), 'x') == [1.0, 2.0, 3.0]


def test_resolve_required_unknown_and_defaults():
    with pytest.raises(ParamError, match='a.yaml: J: required parameter of demo is missing'):
        SCHEMA.resolve({'rate_hz': 10.0}, {'rate_hz': 'a.yaml'})
    with pytest.raises(ParamError, match='b.yaml: gain.k: unknown parameter of demo'):
        SCHEMA.resolve({'gain.k': 1.0, 'J': [1.0, 2.0]}, {'gain.k': 'b.yaml'})
    values, origin = SCHEMA.resolve({'J': [1.0, 2.0], 'use_sim_time': True}, {'J': 'c.yaml'})
    assert values['rate_hz'] == 100.0 and origin['rate_hz'] == 'built-in default'
    assert values['J'] == [1.0, 2.0] and origin['J'] == 'c.yaml'


def test_run_time_refusals():
    assert SCHEMA.refuse_change('rate_hz', 10.0) == ''
    assert 'read-only' in SCHEMA.refuse_change('mode', 'b')
    assert 'must be >= 1' in SCHEMA.refuse_change('rate_hz', 0.0)
    assert 'unknown' in SCHEMA.refuse_change('nope', 1)
    assert 'fixed at start' in SCHEMA.refuse_change('use_sim_time', False)


@pytest.mark.parametrize('pattern,fqn,expected', [
    ('demo', '/demo', True),
    ('demo', '/tb2/demo', False),          # a bare name is absolute
    ('/tb2/demo', '/tb2/demo', True),
    ('/**/demo', '/demo', True),           # ** is zero or more tokens
    ('/**/demo', '/a/b/demo', True),
    ('/*/demo', '/demo', False),           # * is exactly one token
    ('/*/demo', '/tb2/demo', True),
    ('/**', '/x/y', True),
    ('/**/other', '/demo', False),
])
def test_node_name_patterns(pattern, fqn, expected):
    assert matches(pattern, fqn) is expected


def test_ros_args():
    a = parse_ros_args(['prog', 'x', '--ros-args', '--params-file', 'p.yaml', '-p',
                        'rate_hz:=5.0', '-r', '__ns:=/tb2', '-p', 'other:K:=[1, 2]', '--',
                        '-p', 'ignored:=1'])
    assert a.params_files == ['p.yaml'] and a.namespace == '/tb2'
    assert a.overrides == [('', 'rate_hz', 5.0), ('other', 'K', [1, 2])]
    with pytest.raises(ParamError, match='expected name:=value'):
        parse_ros_args(['--ros-args', '-p', 'rate_hz=5'])


def test_files(tmp_path):
    assert flatten({'a': {'b': 1, 'c': {'d': 2}}, 'e': 3}) == {'a.b': 1, 'a.c.d': 2, 'e': 3}
    good = tmp_path / 'good.yaml'
    good.write_text("'/**/demo':\n  ros__parameters:\n    J: [1.0, 2.0]\n    gain:\n"  # noqa: Q000
                    '      K: [4.0, 5.0, 6.0]\nother_node:\n  ros__parameters:\n    x: 1\n')
    given, origin = gather(SCHEMA, '/tb2/demo', parse_ros_args(
        ['--ros-args', '--params-file', str(good), '-p', 'rate_hz:=20.0']))
    assert given == {'J': [1.0, 2.0], 'gain.K': [4.0, 5.0, 6.0], 'rate_hz': 20.0}
    assert origin['J'] == str(good) and origin['rate_hz'] == 'command line'
    assert node_values([good], '/other_node') == {'x': 1}
    typo = tmp_path / 'typo.yaml'
    typo.write_text('demmo:\n  ros__parameters:\n    J: [1.0, 2.0]\n')
    with pytest.raises(ParamError, match=f'{typo}: .*matches no node'):
        file_sections(str(typo), '/demo')
    elsewhere = tmp_path / 'elsewhere.yaml'
    elsewhere.write_text('/tb1/demo:\n  ros__parameters:\n    J: [1.0, 2.0]\n')
    with pytest.raises(ParamError, match='write /\\*\\*/demo'):
        file_sections(str(elsewhere), '/tb2/demo')
    unknown = tmp_path / 'unknown.yaml'
    unknown.write_text('demo:\n  ros__parameters:\n    gain:\n      k: [1.0]\n')
    with pytest.raises(ParamError, match=f'{unknown}: demo: gain.k: unknown parameter'):
        gather(SCHEMA, '/demo', parse_ros_args(['--ros-args', '--params-file', str(unknown)]))
