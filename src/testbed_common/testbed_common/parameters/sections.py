"""A node parameter read from a checked mapping by the parameter's own rule (pure, no rclpy).

A scenario file gives some of a node's parameters (testbed_bringup.scenario_config), and a node's
pure core may be handed its values without a node (sim_plant.plant_schema.load). Both read each
value with :func:`read`: its default and its rule come from the :class:`~.schema.Param` of the
node's schema, so neither is written a second time, and a refusal is worded as every other
check of a :class:`~testbed_common.validation.Section`: file, key (and element) and rule.
"""
import numpy as np

from .schema import REQUIRED

#: :func:`read`'s ``default`` when the Param's own default applies.
SCHEMA_DEFAULT = object()
_OPS = (('gt', '>', lambda a, b: a > b), ('ge', '>=', lambda a, b: a >= b),
        ('lt', '<', lambda a, b: a < b), ('le', '<=', lambda a, b: a <= b))


def read(sec, key, p, default=SCHEMA_DEFAULT, scalar_ok=False):
    """The value of ``key`` in ``sec`` (a :class:`~testbed_common.validation.Section`) by the
    rule of ``p``, normalized as :meth:`~.schema.Param.normalize` gives it (float, int, bool,
    str, list), or None when absent with no default.

    Args:
        sec: the checked mapping (its messages name the file and the key's path).
        key: the key in ``sec``.
        p: the :class:`~.schema.Param` whose kind, bounds, choices and check apply.
        default: the value when absent; by default ``p.default``; :data:`~.schema.REQUIRED`:
            the key must be present.
        scalar_ok: a number stands for every element of a numeric array (the scenario files'
            ``T_m_s: 5.9935``).

    A 9-element double array is a 3x3 matrix: 9 numbers row-major, or 3 rows of 3. Raises
    ConfigError naming the file, the key (``key[i]`` for an element) and the rule.
    """
    if default is SCHEMA_DEFAULT:
        default = p.default
    required = default is REQUIRED
    d = None if required else default
    kind = p.kind
    if kind == 'double':
        v = sec.number(key, d, required=required, gt=p.gt, ge=p.ge, lt=p.lt, le=p.le)
    elif kind == 'integer':
        v = sec.integer(key, d, required=required)
        if v is not None:
            _bounds(sec, key, p, v)
    elif kind == 'bool':
        v = sec.boolean(key, d, required=required)
    elif kind == 'string':
        v = sec.string(key, d, required=required, choices=p.choices or None)
    elif kind == 'double_array' and p.length == 9:
        m = sec.matrix3(key, d, required=required)
        v = None if m is None else [float(x) for x in np.asarray(m).ravel()]
        for i, x in enumerate(v or ()):
            _bounds(sec, f'{key}[{i // 3}][{i % 3}]', p, x)
    elif kind == 'double_array' and p.length is not None:
        arr = sec.vector(key, n=p.length, default=d, required=required, scalar_ok=scalar_ok)
        v = None if arr is None else [float(x) for x in arr]
        for i, x in enumerate(v or ()):
            _bounds(sec, f'{key}[{i}]', p, x)
    else:
        raise TypeError(f'{key}: a {kind} parameter of unfixed length is not read from a '
                        f'section')
    if v is not None:
        _, why = p.normalize(v)     # the whole rule: choices, the check (e.g. SPD)
        if why:
            sec.fail(key, why)
    return v


def _bounds(sec, key, p, x):
    for attr, op, ok in _OPS:
        bound = getattr(p, attr)
        if bound is not None and not ok(x, bound):
            sec.fail(key, f'must be {op} {bound}, got {x}')
