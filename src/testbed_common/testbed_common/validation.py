"""Checks for parameter files: every error names the file, the key and the rule broken.

A :class:`Section` wraps one mapping of a YAML file (or of ROS parameters) and hands out typed,
checked values. It records which keys were read, so :meth:`Section.finish` can reject unknown
keys (a typo must not silently fall back to a default). Nothing here knows about any law.
"""
import math
import numbers

import numpy as np

from . import quaternion as Q

DAMPING_MODES = ('relative', 'absolute')


class ConfigError(ValueError):
    """A parameter that breaks a rule; the message names file, key and rule."""


def _is_number(v):
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


class Section:
    """A checked view of one mapping.

    Args:
        data: the mapping (dict) or None (treated as empty).
        source: the file name (or 'ROS parameters') for messages.
        path: dotted path of this mapping inside the file, '' for the top.
    """

    def __init__(self, data, source, path=''):
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise ConfigError(f'{source}: {path or "<top>"}: must be a mapping, '
                              f'got {type(data).__name__}')
        self.data = data
        self.source = source
        self.path = path
        self._used = set()

    def where(self, key):
        """'file: a.b.key' for messages."""
        return f'{self.source}: {self.path + "." if self.path else ""}{key}'

    def fail(self, key, rule):
        """Raise a ConfigError for ``key``."""
        raise ConfigError(f'{self.where(key)}: {rule}')

    def has(self, key):
        """True if the key is present."""
        return key in self.data

    def _get(self, key, default):
        self._used.add(key)
        if key not in self.data:
            if default is _REQUIRED:
                self.fail(key, 'is required but missing')
            return default
        return self.data[key]

    def section(self, key, required=False):
        """Sub-mapping as a Section (empty if missing and not required)."""
        value = self._get(key, _REQUIRED if required else None)
        return Section(value, self.source, self.path + '.' + key if self.path else key)

    def raw(self, key, default=None):
        """The value without checks (for nested structures checked by the caller)."""
        return self._get(key, default)

    def number(self, key, default=None, *, required=False, gt=None,
               ge=None, lt=None, le=None):
        """A finite real number with optional bounds."""
        v = self._get(key, _REQUIRED if required else default)
        if v is None:
            return None
        return self.check_number(key, v, gt=gt, ge=ge, lt=lt, le=le)

    def check_number(self, key, v, gt=None, ge=None, lt=None, le=None):
        """Check that v is a finite real within bounds; return it as float."""
        if not _is_number(v):
            self.fail(key, f'must be a number, got {type(v).__name__} {v!r}{_hint(v)}')
        v = float(v)
        if not math.isfinite(v):
            self.fail(key, f'must be finite, got {v}')
        if gt is not None and not v > gt:
            self.fail(key, f'must be > {gt}, got {v}')
        if ge is not None and not v >= ge:
            self.fail(key, f'must be >= {ge}, got {v}')
        if lt is not None and not v < lt:
            self.fail(key, f'must be < {lt}, got {v}')
        if le is not None and not v <= le:
            self.fail(key, f'must be <= {le}, got {v}')
        return v

    def integer(self, key, default=None, *, required=False, ge=None, le=None):
        """An integer (bool rejected) with optional bounds."""
        v = self._get(key, _REQUIRED if required else default)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, numbers.Integral):
            self.fail(key, f'must be an integer, got {type(v).__name__} {v!r}')
        if ge is not None and v < ge:
            self.fail(key, f'must be >= {ge}, got {v}')
        if le is not None and v > le:
            self.fail(key, f'must be <= {le}, got {v}')
        return int(v)

    def boolean(self, key, default=None, *, required=False):
        """A true/false value."""
        v = self._get(key, _REQUIRED if required else default)
        if v is None:
            return None
        if not isinstance(v, bool):
            self.fail(key, f'must be true or false, got {type(v).__name__} {v!r}')
        return v

    def string(self, key, default=None, *, required=False, choices=None):
        """A string, optionally one of ``choices``."""
        v = self._get(key, _REQUIRED if required else default)
        if v is None:
            return None
        if not isinstance(v, str):
            self.fail(key, f'must be a string, got {type(v).__name__} {v!r}')
        if choices is not None and v not in choices:
            self.fail(key, f'unknown value {v!r}; expected one of {", ".join(choices)}')
        return v

    def vector(self, key, n=3, default=None, *, required=False, positive=False,
               nonnegative=False, scalar_ok=True):
        """A length-n vector of finite reals (a scalar is broadcast when ``scalar_ok``)."""
        v = self._get(key, _REQUIRED if required else default)
        if v is None:
            return None
        if _is_number(v) and scalar_ok:
            v = [v] * n
        if not isinstance(v, (list, tuple, np.ndarray)):
            self.fail(key, f'must be a list of {n} numbers, got {type(v).__name__} {v!r}')
        if len(v) != n:
            self.fail(key, f'must have {n} elements, got {len(v)}')
        out = np.empty(n)
        for i, x in enumerate(v):
            if not _is_number(x):
                self.fail(f'{key}[{i}]', f'must be a number, got {type(x).__name__} {x!r}')
            if not math.isfinite(float(x)):
                self.fail(f'{key}[{i}]', f'must be finite, got {x}')
            if positive and not x > 0:
                self.fail(f'{key}[{i}]', f'must be > 0, got {x}')
            if nonnegative and not x >= 0:
                self.fail(f'{key}[{i}]', f'must be >= 0, got {x}')
            out[i] = float(x)
        return out

    def matrix3(self, key, default=None, *, required=False, spd=False):
        """A 3x3 matrix given nested ([[..],[..],[..]]) or flat row-major (9 numbers)."""
        v = self._get(key, _REQUIRED if required else default)
        if v is None:
            return None
        if isinstance(v, np.ndarray):
            v = v.tolist()
        if not isinstance(v, (list, tuple)):
            self.fail(key, f'must be a 3x3 matrix (3 rows or 9 numbers), got {v!r}')
        if len(v) == 3 and all(isinstance(r, (list, tuple)) for r in v):
            rows = v
            if any(len(r) != 3 for r in rows):
                self.fail(key, 'must be a 3x3 matrix: every row needs 3 numbers')
            flat = [x for r in rows for x in r]
        elif len(v) == 9:
            flat = list(v)
        else:
            self.fail(key, f'must be a 3x3 matrix (3 rows or 9 numbers), got {len(v)} items')
        for i, x in enumerate(flat):
            if not _is_number(x):
                self.fail(f'{key}[{i // 3}][{i % 3}]',
                          f'must be a number, got {type(x).__name__} {x!r}')
            if not math.isfinite(float(x)):
                self.fail(f'{key}[{i // 3}][{i % 3}]', f'must be finite, got {x}')
        M = np.array(flat, dtype=float).reshape(3, 3)
        if spd:
            check_spd(M, lambda rule: self.fail(key, rule))
        return M

    def finish(self):
        """Reject keys that were never read (unknown or misspelt)."""
        unknown = sorted(set(self.data) - self._used)
        if unknown:
            self.fail(unknown[0], f'unknown key (known here: {", ".join(sorted(self._used))})')


_REQUIRED = object()


def _hint(v):
    """YAML 1.1 reads 3.0e5 (no sign in the exponent) as a string: say so."""
    if isinstance(v, str):
        try:
            float(v)
        except ValueError:
            return ''
        return ' (YAML reads exponents without a sign as text: write e.g. 3.0e+5)'
    return ''


def check_spd(M, fail):
    """Call ``fail(rule)`` unless M is symmetric positive definite."""
    scale = max(1.0, float(np.max(np.abs(M))))
    if not np.allclose(M, M.T, rtol=0.0, atol=1e-12 * scale):
        fail('must be symmetric (M = M^T)')
    eig = np.linalg.eigvalsh(0.5 * (M + M.T))
    if not eig[0] > 0.0:
        fail(f'must be positive definite (smallest eigenvalue {eig[0]:.3g})')


def check_inertia_vs_wheels(J, J_w, fail):
    """J must be SPD and every wheel inertia smaller than the body's (J_b = J - J_w SPD)."""
    check_spd(J, fail)
    for i in range(3):
        if not J_w[i] < J[i, i]:
            fail(f'wheel inertia J_w[{i}] = {J_w[i]} must be smaller than J[{i}][{i}] = '
                 f'{J[i, i]}')
    J_b = J - np.diag(J_w)
    if np.linalg.eigvalsh(0.5 * (J_b + J_b.T))[0] <= 0.0:
        fail('J - diag(J_w) must be positive definite (wheels cannot outweigh the body)')


def attitude_from(sec, key):
    """An attitude given as {yaw_deg, pitch_deg, roll_deg} (3-2-1) or {quaternion_wxyz: [...]}."""
    a = sec.section(key, required=True)
    if a.has('quaternion_wxyz'):
        q = a.vector('quaternion_wxyz', n=4, scalar_ok=False)
        n = float(np.linalg.norm(q))
        if abs(n - 1.0) > 1e-6:
            a.fail('quaternion_wxyz', f'must be a unit quaternion (norm {n:.9g})')
        a.finish()
        return q / n
    yaw = a.number('yaw_deg', default=0.0)
    pitch = a.number('pitch_deg', default=0.0, ge=-90.0, le=90.0)
    roll = a.number('roll_deg', default=0.0)
    a.finish()
    return Q.from_euler_321(math.radians(yaw), math.radians(pitch), math.radians(roll))
