"""Sensor-microcontroller link: pure protocol and conversion core (no rclpy).

Modules: :mod:`cobs` (framing), :mod:`crc16` (CRC-16/CCITT-FALSE), :mod:`messages` (versioned
frame layouts), :mod:`parser` (streaming parser with resync), :mod:`gy80` (register -> SI
conversion, axis maps, calibration), :mod:`encoders` (wheel angle/speed with spike rejection),
:mod:`clock_sync` (MCU clock -> host clock), and :mod:`core`, the driver's core built on them
(link state, hello checks, stuck sensors, gyro bias, covariances, diagnostics values, reader
thread). The specification is docs/sensor-link-protocol.md.
"""
