"""Validated configuration of the Sabertooth bus (pure Python, no rclpy).

Every check raises ``ValueError`` whose message starts with the offending parameter name, so
the node can stop at start-up with an error that names the parameter.
"""
from dataclasses import dataclass, field
import math

from testbed_drivers.sabertooth.protocol import ADDRESS_MAX, ADDRESS_MIN

PROTOCOLS = ('packet_crc', 'packet_checksum', 'legacy')
BAUD_RATES = (2400, 9600, 19200, 38400, 115200)
COMPENSATION_MODES = ('battery', 'fixed')
WHEEL_NAMES = ('x', 'y', 'z')


@dataclass
class SabertoothConfig:
    """Everything the bus core needs; units are in the field names (seconds, volts, hertz).

    ``wheel_addresses[i]``, ``wheel_channels[i]`` and ``wheel_signs[i]`` map wheel ``i``
    (order x, y, z) onto a driver address (128..135), a channel (1 or 2) and a sign (+1/-1).
    """

    port: str = '/dev/testbed_sabertooth'
    baud: int = 115200
    protocol: str = 'packet_crc'
    wheel_addresses: list = field(default_factory=lambda: [128, 128, 129])
    wheel_channels: list = field(default_factory=lambda: [1, 2, 1])
    wheel_signs: list = field(default_factory=lambda: [1.0, 1.0, 1.0])
    voltage_limit_v: float = 12.0
    compensation_mode: str = 'battery'
    fixed_compensation_v: float = 24.0
    min_battery_v: float = 6.0
    rate_hz: float = 100.0
    command_timeout_s: float = 0.25
    serial_timeout_s: float = 0.1
    telemetry_period_s: float = 1.0
    reconnect_initial_s: float = 0.2
    reconnect_max_s: float = 5.0

    def validate(self):
        """Raise ``ValueError`` naming the parameter if anything is wrong; return self."""
        if not isinstance(self.port, str) or not self.port:
            raise ValueError(f'port: must be a non-empty device path, got {self.port!r}')
        if self.baud not in BAUD_RATES:
            raise ValueError(f'baud: {self.baud!r} is not a Sabertooth 2x32 baud rate; '
                             f'use one of {list(BAUD_RATES)}')
        if self.protocol not in PROTOCOLS:
            raise ValueError(f'protocol: unknown protocol {self.protocol!r}; '
                             f'use one of {list(PROTOCOLS)}')
        n = len(WHEEL_NAMES)
        for name in ('wheel_addresses', 'wheel_channels', 'wheel_signs'):
            seq = getattr(self, name)
            if len(seq) != n:
                raise ValueError(f'{name}: needs exactly {n} entries (wheels x, y, z), '
                                 f'got {len(seq)} ({list(seq)!r}); a wheel is missing')
        for i, a in enumerate(self.wheel_addresses):
            if not isinstance(a, int) or isinstance(a, bool) or not \
                    ADDRESS_MIN <= a <= ADDRESS_MAX:
                raise ValueError(f'wheel_addresses: entry {i} (wheel {WHEEL_NAMES[i]}) = {a!r} '
                                 f'is outside the packet-serial range '
                                 f'{ADDRESS_MIN}..{ADDRESS_MAX}')
        for i, c in enumerate(self.wheel_channels):
            if c not in (1, 2):
                raise ValueError(f'wheel_channels: entry {i} (wheel {WHEEL_NAMES[i]}) = {c!r}; '
                                 f'a channel is 1 or 2')
        for i, s in enumerate(self.wheel_signs):
            if s not in (1, -1):
                raise ValueError(f'wheel_signs: entry {i} (wheel {WHEEL_NAMES[i]}) = {s!r}; '
                                 f'a sign is +1 or -1')
        seen = {}
        for i, key in enumerate(zip(self.wheel_addresses, self.wheel_channels)):
            if key in seen:
                raise ValueError(f'wheel_channels: wheels {WHEEL_NAMES[seen[key]]} and '
                                 f'{WHEEL_NAMES[i]} are both mapped to address {key[0]} '
                                 f'channel {key[1]} (see also wheel_addresses)')
            seen[key] = i
        if self.compensation_mode not in COMPENSATION_MODES:
            raise ValueError(f'compensation_mode: {self.compensation_mode!r} unknown; '
                             f'use one of {list(COMPENSATION_MODES)}')
        if self.compensation_mode == 'battery' and self.protocol == 'legacy':
            raise ValueError("compensation_mode: 'battery' needs battery read-back, which "
                             "the legacy protocol cannot do; use 'fixed' with legacy")
        self._positive('voltage_limit_v', self.voltage_limit_v)
        self._positive('fixed_compensation_v', self.fixed_compensation_v)
        self._positive('rate_hz', self.rate_hz)
        self._positive('command_timeout_s', self.command_timeout_s)
        self._positive('serial_timeout_s', self.serial_timeout_s)
        self._positive('telemetry_period_s', self.telemetry_period_s)
        self._positive('reconnect_initial_s', self.reconnect_initial_s)
        self._positive('reconnect_max_s', self.reconnect_max_s)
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
        if self.protocol != 'legacy' and self.serial_timeout_s > 16.383:
            raise ValueError('serial_timeout_s: Set TIMEOUT allows at most 16.383 s')
        return self

    @staticmethod
    def _positive(name, value):
        if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise ValueError(f'{name}: must be a finite number > 0, got {value!r}')

    @property
    def use_crc(self):
        """True when the new packet protocol is CRC protected."""
        return self.protocol == 'packet_crc'

    @property
    def addresses(self):
        """Sorted distinct driver addresses on the line."""
        return sorted(set(self.wheel_addresses))
