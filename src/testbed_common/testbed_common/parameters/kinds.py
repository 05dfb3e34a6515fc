"""Short constructors of :class:`~testbed_common.parameters.schema.Param` for the node schemas,
and the element checks several schemas share (one definition each).

``double(0.1, 'input timeout', 's', ge=1e-4)``, ``double_array([4, 4, 4], 'K', 'N m s/rad')``
(length 3 unless ``n`` says otherwise), ``integer``, ``boolean``, ``string(choices=...)``; the
checks return '' when the value is good, else the rule it breaks (``Param.check``).
"""
import math

import numpy as np

from testbed_common.validation import check_spd
from .schema import Param


def double(default, description, unit='', **kw):
    """A double."""
    return Param('double', default, description, unit, **kw)


def double_array(default, description, unit='', n=3, **kw):
    """A double array of ``n`` elements."""
    return Param('double_array', default, description, unit, length=n, **kw)


def integer(default, description, **kw):
    """An integer."""
    return Param('integer', default, description, **kw)


def boolean(default, description, **kw):
    """A bool."""
    return Param('bool', default, description, **kw)


def string(default, description, choices, **kw):
    """A string out of ``choices``."""
    return Param('string', default, description, choices=tuple(choices), **kw)


def spd_3x3(v):
    """'' if the 9 numbers (row-major) are a symmetric positive definite 3x3 matrix."""
    problems = []
    check_spd(np.array(v, dtype=float).reshape(3, 3), problems.append)
    return problems[0] if problems else ''


def unit_quaternion(v):
    """'' if the 4 numbers have norm 1 (within 1e-6)."""
    n = math.sqrt(sum(x * x for x in v))
    return '' if abs(n - 1.0) <= 1e-6 else f'must be a unit quaternion (norm {n:.9g})'


def pitch_within_90(v):
    """'' if the roll, pitch, yaw angles (deg) have the pitch in [-90, 90] (3-2-1 Euler)."""
    return '' if -90.0 <= v[1] <= 90.0 else f'pitch (element [1]) must be in [-90, 90], got {v[1]}'
