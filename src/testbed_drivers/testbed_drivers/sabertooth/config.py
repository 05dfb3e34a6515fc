"""Validated configuration of the Sabertooth bus (pure Python, no rclpy).

Every check raises ``ValueError`` whose message starts with the offending parameter name, so
the node can stop at start-up with an error that names the parameter. The per-parameter rules
and the defaults are the node's schema (:data:`testbed_drivers.sabertooth.parameters.SCHEMA`);
the rules across parameters are here (:meth:`SabertoothConfig.validate`).
"""
from dataclasses import dataclass, field, fields, replace

from testbed_drivers.sabertooth.parameters import (BAUD_RATES, COMPENSATION_MODES, default,
                                                   PROTOCOLS, SCHEMA, WHEEL_NAMES)

__all__ = ['BAUD_RATES', 'BENCH', 'COMPENSATION_MODES', 'PROTOCOLS', 'SabertoothConfig',
           'WHEEL_NAMES']

#: The lab's bench wiring (config/sabertooth.yaml), the dataclass's values of the parameters
#: the node requires (they have no default in the schema: the node never guesses them); for
#: tests and benches that build a config in code.
BENCH = {'port': '/dev/testbed_sabertooth', 'wheel_addresses': [128, 128, 129],
         'wheel_channels': [1, 2, 1], 'wheel_signs': [1.0, 1.0, 1.0], 'voltage_limit_v': 12.0}


def _d(name):
    return field(default_factory=lambda: default(name)) if isinstance(
        SCHEMA[name].default, (list, tuple)) else field(default=default(name))


def _bench(name):
    value = BENCH[name]
    return field(default_factory=lambda: list(value)) if isinstance(value, list) else \
        field(default=value)


@dataclass
class SabertoothConfig:
    """Everything the bus core needs; units are in the field names (seconds, volts, hertz).

    ``wheel_addresses[i]``, ``wheel_channels[i]`` and ``wheel_signs[i]`` map wheel ``i``
    (order x, y, z) onto a driver address (128..135), a channel (1 or 2) and a sign (+1/-1).
    Defaults: the schema's (:mod:`~testbed_drivers.sabertooth.parameters`), and :data:`BENCH`
    for the parameters the node requires.
    """

    port: str = _bench('port')
    baud: int = _d('baud')
    protocol: str = _d('protocol')
    wheel_addresses: list = _bench('wheel_addresses')
    wheel_channels: list = _bench('wheel_channels')
    wheel_signs: list = _bench('wheel_signs')
    voltage_limit_v: float = _bench('voltage_limit_v')
    compensation_mode: str = _d('compensation_mode')
    fixed_compensation_v: float = _d('fixed_compensation_v')
    min_battery_v: float = _d('min_battery_v')
    rate_hz: float = _d('rate_hz')
    command_timeout_s: float = _d('command_timeout_s')
    serial_timeout_s: float = _d('serial_timeout_s')
    telemetry_period_s: float = _d('telemetry_period_s')
    reconnect_initial_s: float = _d('reconnect_initial_s')
    reconnect_max_s: float = _d('reconnect_max_s')

    @classmethod
    def from_values(cls, values):
        """The config of the node's parameter values (``{name: value}``, the schema's names;
        the node-only ones are left out).
        """
        return cls(**{f.name: values[f.name] for f in fields(cls)})

    def changed(self, changes):
        """A validated copy with ``changes`` (``{field: value}``) applied; ValueError naming
        the parameter if the result breaks a rule.
        """
        return replace(self, **changes).validate()

    def validate(self):
        """Raise ``ValueError`` naming the parameter if anything is wrong; return self.

        First every field's own rule (the schema's; values are normalized: integers, floats,
        lists), then the rules across fields.
        """
        for f in fields(self):
            p = SCHEMA[f.name]
            value, why = p.normalize(getattr(self, f.name))
            if why:
                if f.name in ('wheel_addresses', 'wheel_channels', 'wheel_signs') and \
                        'elements' in why:
                    why += ' (wheels x, y, z); a wheel is missing'
                raise ValueError(f'{f.name}: {why} (rule: {p.rule()})')
            setattr(self, f.name, value)
        seen = {}
        for i, key in enumerate(zip(self.wheel_addresses, self.wheel_channels)):
            if key in seen:
                raise ValueError(f'wheel_channels: wheels {WHEEL_NAMES[seen[key]]} and '
                                 f'{WHEEL_NAMES[i]} are both mapped to address {key[0]} '
                                 f'channel {key[1]} (rule: each (address, channel) once; see '
                                 f'also wheel_addresses)')
            seen[key] = i
        if self.compensation_mode == 'battery' and self.protocol == 'legacy':
            raise ValueError("compensation_mode: 'battery' needs battery read-back, which "
                             "the legacy protocol cannot do; use 'fixed' with legacy")
        if self.reconnect_max_s < self.reconnect_initial_s:
            raise ValueError(f'reconnect_max_s: {self.reconnect_max_s:g} s is below '
                             f'reconnect_initial_s = {self.reconnect_initial_s:g} s (rule: '
                             f'reconnect_max_s >= reconnect_initial_s)')
        frame = {'packet_crc': 10, 'packet_checksum': 9, 'legacy': 4}[self.protocol]
        line_limit_hz = self.baud / (10.0 * frame * len(self.wheel_addresses))
        if self.rate_hz > 0.9 * line_limit_hz:
            raise ValueError(f'rate_hz: {self.rate_hz} Hz exceeds 90 % of what {self.baud} '
                             f'baud carries with {self.protocol} ({line_limit_hz:.0f} Hz for '
                             f'{len(self.wheel_addresses)} wheels); lower it or raise baud')
        if self.serial_timeout_s < 2.0 / self.rate_hz:
            raise ValueError(f'serial_timeout_s: {self.serial_timeout_s} s is shorter than two '
                             f'command periods at rate_hz={self.rate_hz}')
        if self.protocol == 'legacy' and self.serial_timeout_s > 12.7:
            raise ValueError('serial_timeout_s: legacy command 14 allows at most 12.7 s')
        return self

    @property
    def use_crc(self):
        """True when the new packet protocol is CRC protected."""
        return self.protocol == 'packet_crc'

    @property
    def addresses(self):
        """Sorted distinct driver addresses on the line."""
        return sorted(set(self.wheel_addresses))
