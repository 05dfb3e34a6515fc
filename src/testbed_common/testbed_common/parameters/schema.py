"""A node's parameters described once: type, unit, shape, rule, default or required, settable
at run time or read-only, description (pure, no rclpy).

From one :class:`Schema` come the ROS parameter descriptors (:mod:`testbed_common.nodes.
parameters`), the checks of parameter files and command-line overrides at start, the checks of
run-time changes (``ros2 param set``), and the parameter tables of docs/interfaces.md
(:meth:`Schema.markdown_table`). Every refusal names the source (file, command line), the
parameter and the rule it breaks.
"""
from dataclasses import dataclass
import math
import numbers


class ParamError(ValueError):
    """A parameter value that breaks its rule; the message names source, parameter and rule."""


class _Required:
    def __repr__(self):
        return 'REQUIRED'


#: The default of a parameter that must be given (a parameter file or the command line).
REQUIRED = _Required()

KINDS = ('double', 'integer', 'bool', 'string', 'double_array', 'integer_array',
         'string_array')


def _is_number(v):
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _is_integer(v):
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def _g(x):
    return f'{x:g}' if isinstance(x, float) else str(x)


@dataclass(frozen=True)
class Param:
    """One parameter.

    Attributes:
        kind: one of :data:`KINDS` (ROS parameter types).
        default: the value when none is given, or :data:`REQUIRED`.
        description: what it is, for ``ros2 param describe`` and the docs.
        unit: SI unit ('' for none).
        length: arrays: the exact number of elements (None: any, at least one).
        gt, ge, lt, le: bounds of the value, or of each element of a numeric array.
        choices: the accepted strings.
        settable: True if ``ros2 param set`` may change it while the node runs (it takes
            effect at the node's next period); False: read-only after start.
        check: an extra rule over the whole value (e.g. symmetric positive definite): a
            function of the normalized value that returns '' or the rule broken.
        check_text: that rule in words, for the docs and the descriptor.
    """

    kind: str
    default: object = REQUIRED
    description: str = ''
    unit: str = ''
    length: int = None
    gt: float = None
    ge: float = None
    lt: float = None
    le: float = None
    choices: tuple = ()
    settable: bool = False
    check: object = None
    check_text: str = ''

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f'unknown parameter kind {self.kind!r}')

    @property
    def required(self):
        """True if the parameter has no default."""
        return self.default is REQUIRED

    @property
    def numeric(self):
        return self.kind in ('double', 'integer', 'double_array', 'integer_array')

    def bounds_text(self):
        """The numeric bounds in words ('> 0', 'in [1, 98]', '')."""
        lo = (f'> {_g(self.gt)}' if self.gt is not None else
              f'>= {_g(self.ge)}' if self.ge is not None else '')
        hi = (f'< {_g(self.lt)}' if self.lt is not None else
              f'<= {_g(self.le)}' if self.le is not None else '')
        if self.ge is not None and self.le is not None:
            return f'in [{_g(self.ge)}, {_g(self.le)}]'
        return ' and '.join(t for t in (lo, hi) if t)

    def rule(self):
        """The whole rule in words (the descriptor's additional_constraints, the docs)."""
        base = {'double': 'a number', 'integer': 'an integer', 'bool': 'true or false',
                'string': 'a string'}.get(self.kind)
        if base is None:
            what = {'double_array': 'numbers', 'integer_array': 'integers',
                    'string_array': 'strings'}[self.kind]
            base = f'{self.length} {what}' if self.length else f'a list of {what}'
            bounds = self.bounds_text()
            if bounds:
                base += f', each {bounds}'
        else:
            bounds = self.bounds_text()
            if bounds:
                base = f'{base} {bounds}'
        if self.choices:
            base = 'one of ' + ', '.join(self.choices)
        if self.check_text:
            base += f'; {self.check_text}'
        return base

    # --- validation -------------------------------------------------------------------
    def _number(self, v, what=''):
        what = f'{what} ' if what else ''
        integer = self.kind.startswith('integer')
        if not (_is_integer(v) if integer else _is_number(v)):
            return None, (f'{what}must be {"an integer" if integer else "a number"}, got '
                          f'{type(v).__name__} {v!r}')
        v = int(v) if integer else float(v)
        if not math.isfinite(v):
            return None, f'{what}must be finite, got {v}'
        for op, bound, ok in (('>', self.gt, lambda a, b: a > b),
                              ('>=', self.ge, lambda a, b: a >= b),
                              ('<', self.lt, lambda a, b: a < b),
                              ('<=', self.le, lambda a, b: a <= b)):
            if bound is not None and not ok(v, bound):
                return None, f'{what}must be {op} {_g(bound)}, got {_g(v)}'
        return v, ''

    def normalize(self, value):
        """(the value in its canonical Python type, '') or (None, the rule broken)."""
        k = self.kind
        if value is None:
            return None, 'is not set'
        if k == 'bool':
            return (value, '') if isinstance(value, bool) else (
                None, f'must be true or false, got {type(value).__name__} {value!r}')
        if k == 'string':
            if not isinstance(value, str):
                return None, f'must be a string, got {type(value).__name__} {value!r}'
            if self.choices and value not in self.choices:
                return None, f'must be one of {", ".join(self.choices)}, got {value!r}'
            out = value
        elif k in ('double', 'integer'):
            out, why = self._number(value)
            if why:
                return None, why
        else:
            if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
                return None, f'must be a list ({self.rule()}), got {value!r}'
            items = list(value)
            if not items:
                return None, f'must not be empty ({self.rule()})'
            if self.length is not None and len(items) != self.length:
                return None, f'must have {self.length} elements, got {len(items)}'
            out = []
            for i, x in enumerate(items):
                if k == 'string_array':
                    if not isinstance(x, str):
                        return None, f'element [{i}] must be a string, got {x!r}'
                    if self.choices and x not in self.choices:
                        return None, (f'element [{i}] must be one of {", ".join(self.choices)}'
                                      f', got {x!r}')
                    out.append(x)
                    continue
                v, why = self._number(x, f'element [{i}]')
                if why:
                    return None, why
                out.append(v)
        if self.check is not None:
            why = self.check(out)
            if why:
                return None, why
        return out, ''


class Schema:
    """The parameters of one node.

    Args:
        node: the node's name (messages, docs).
        params: ``{name: Param}`` in declaration order (flat dotted names).
        ignored: names the node accepts but does not own (``use_sim_time``: rclpy's).
    """

    def __init__(self, node, params, ignored=('use_sim_time',)):
        self.node = node
        self.params = dict(params)
        self.ignored = tuple(ignored)

    def __iter__(self):
        return iter(self.params.items())

    def __getitem__(self, name):
        return self.params[name]

    def __contains__(self, name):
        return name in self.params

    def known(self, name):
        """True for a parameter of this node (including the ignored rclpy ones)."""
        return name in self.params or name in self.ignored or name.startswith('qos_overrides.')

    def defaults(self):
        """``{name: default}`` of the parameters that have one."""
        return {n: p.default for n, p in self.params.items() if not p.required}

    def settable(self):
        """Names of the parameters that may change at run time."""
        return [n for n, p in self.params.items() if p.settable]

    def check(self, name, value, source):
        """The normalized value, or ParamError naming source, parameter and rule."""
        if name not in self.params:
            raise ParamError(f'{source}: {name}: unknown parameter of {self.node}')
        out, why = self.params[name].normalize(value)
        if why:
            raise ParamError(f'{source}: {name}: {why} (rule: {self.params[name].rule()})')
        return out

    def resolve(self, given, origin, default_source='built-in default'):
        """Every parameter's value from ``given`` (``{name: value}``; ``origin[name]`` says where
        each came from) and the defaults; raises ParamError for an unknown name, a missing
        required one or a broken rule. Returns ``(values, origin)``.
        """
        origin = dict(origin)
        for name in given:
            if not self.known(name):
                raise ParamError(f'{origin.get(name, "parameters")}: {name}: unknown parameter '
                                 f'of {self.node}')
        values = {}
        missing = [n for n, p in self.params.items() if p.required and given.get(n) is None]
        if missing:
            sources = sorted({s for s in origin.values()}) or ['no parameter file']
            raise ParamError(f'{", ".join(sources)}: {missing[0]}: required parameter of '
                             f'{self.node} is missing ({len(missing)} missing: '
                             f'{", ".join(missing)})')
        for name, p in self.params.items():
            if given.get(name) is not None:
                values[name] = self.check(name, given[name], origin.get(name, 'parameters'))
            else:
                values[name] = p.default
                origin[name] = default_source
        return values, origin

    def refuse_change(self, name, value):
        """'' if a run-time change of ``name`` to ``value`` passes its own rule, else why not
        (unknown, read-only or the rule broken).
        """
        if name in self.ignored:
            return f'{name}: fixed at start (restart the node to change it)'
        if name not in self.params:
            return f'{name}: unknown parameter of {self.node}'
        p = self.params[name]
        if not p.settable:
            return f'{name}: read-only while the node runs (set it in the parameter file)'
        _, why = p.normalize(value)
        return f'{name}: {why} (rule: {p.rule()})' if why else ''

    def markdown_table(self):
        """The docs table: parameter, type, unit, rule, default, run-time, description (free
        texts made safe for a table cell: a '|' would end it).
        """
        rows = ['| parameter | type | unit | rule | default | set at run time | description |',
                '|---|---|---|---|---|---|---|']
        for name, p in self.params.items():
            default = ('**required**' if p.required else 'unset' if p.default is None
                       else f'`{_yaml(p.default)}`')
            rows.append(f'| `{name}` | {p.kind} | {_cell(p.unit) or "-"} | {_cell(p.rule())} | '
                        f'{default} | {"yes" if p.settable else "no"} | '
                        f'{_cell(p.description)} |')
        return '\n'.join(rows)


def _cell(text):
    return str(text).replace('|', r'\|')


def _yaml(v):
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, (list, tuple)):
        return '[' + ', '.join(_yaml(x) for x in v) + ']'
    if isinstance(v, float):
        return f'{v:g}'
    if v == '':
        return "''"
    return str(v)
