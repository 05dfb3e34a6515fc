"""Virtual sensor microcontroller: the firmware's frames on a pseudo-terminal (no rclpy).

:class:`VirtualMcu` takes TRUE physical quantities in the BODY frame (``imu_link``), converts
them to what the firmware would send (register counts via the exact inverse of the driver's
conversion in :mod:`testbed_drivers.sensor_link.gy80`, with the chips' rounding and saturation,
the configured sensor->body axis maps, int32 wheel counts) and writes COBS frames on a pty
(:class:`testbed_drivers.emulators.pty_port.PtyPort`), exactly as
firmware/testbed_sensors/testbed_sensors.ino does: one 0x00 then a BOOT hello at boot, IMU and
encoder frames per sample, and a hello + status frame once per second of MCU time.

Example (a simulated plant drives it)::

    mcu = VirtualMcu(link_path='/tmp/testbed_sensors')   # driver: port:=/tmp/testbed_sensors
    mcu.boot()
    mcu.send_sample(t_s, gyro_rad_s=w, specific_force_m_s2=f, mag_t=b, wheel_angles_rad=q)

Fault injection: :meth:`corrupt_next`, :meth:`drop_next`, :meth:`spike_next_encoder`,
:meth:`set_stuck`, :meth:`pull_cable` / :meth:`plug_cable`.
"""
import dataclasses
import math
import random
from typing import Optional, Sequence, Tuple

import numpy as np

from testbed_drivers.emulators.pty_port import PtyPort
from testbed_drivers.sensor_link import messages as m
from testbed_drivers.sensor_link.gy80 import (ADXL_DEVID, Gy80Config, Gy80Converter, HMC_ID,
                                              L3G_WHO_AM_I, rotation_matrix)

FIRMWARE_VERSION = (1, 0, 0)  # keep in step with firmware/lib/sensor_link.h
L3G_STATUS_NEW_XYZ = 0x0F  # ZYXDA | ZDA | YDA | XDA


@dataclasses.dataclass
class VirtualMcuConfig:
    """What the emulated board is built and flashed with (defaults = firmware defaults)."""

    gy80: Gy80Config = dataclasses.field(default_factory=Gy80Config)
    gyro_axes: Sequence[float] = (1, 0, 0, 0, 1, 0, 0, 0, 1)  # R_body_chip, row-major
    accel_axes: Sequence[float] = (1, 0, 0, 0, 1, 0, 0, 0, 1)
    mag_axes: Sequence[float] = (1, 0, 0, 0, 1, 0, 0, 0, 1)
    counts_per_rev: int = 4096  # quadrature counts (x4) per wheel revolution
    imu_period_us: int = 5000
    encoder_period_us: int = 5000
    hw_quadrature: bool = True
    t0_us: int = 0  # MCU clock at t_s = 0 (set near 2**32 to test the micros() wrap)
    gyro_chip_bias_rad_s: Tuple[float, float, float] = (0.0, 0.0, 0.0)  # zero-rate level
    periodic_s: float = 1.0  # hello + status period (MCU time); 0 = never


class VirtualMcu:
    """Emulated sensor MCU writing frames to a pty (or to any object with ``write(bytes)``)."""

    def __init__(self, config: Optional[VirtualMcuConfig] = None, link_path: Optional[str] = None,
                 port=None, seed: int = 0):
        self.config = config or VirtualMcuConfig()
        c = self.config
        self.converter = Gy80Converter(
            c.gy80, rotation_matrix(c.gyro_axes, 'gyro_axes'),
            rotation_matrix(c.accel_axes, 'accel_axes'), rotation_matrix(c.mag_axes, 'mag_axes'))
        self.port = port if port is not None else PtyPort(link_path)
        self._rng = random.Random(seed)
        self.seq = 0
        self.frames_sent = 0
        self.bytes_sent = 0
        self._corrupt = 0
        self._drop = 0
        self._spike: Optional[Tuple[float, Optional[int]]] = None
        self._stuck = {'gyro': None, 'accel': None, 'mag': None}
        self._last_periodic_us: Optional[int] = None
        self._t_us = c.t0_us & 0xFFFFFFFF
        self.status = m.Status(0, 0, (0, 0, 0), 0, 800, 1200)

    # ---- plumbing ----
    @property
    def path(self) -> str:
        """Device path the driver opens (the pty symlink if one was given)."""
        return self.port.path

    def t_us(self, t_s: float) -> int:
        """MCU micros() at plant time ``t_s`` (u32, wraps)."""
        return (self.config.t0_us + int(round(t_s * 1e6))) & 0xFFFFFFFF

    def _next_seq(self) -> int:
        seq = self.seq
        self.seq = (seq + 1) & 0xFFFF
        return seq

    def encode(self, msg: m.Message, t_us: int) -> bytes:
        """Frame ``msg`` with the next sequence number (wire bytes, faults NOT applied)."""
        return m.encode_wire(msg, self._next_seq(), t_us)

    def _emit(self, wire: bytes) -> bytes:
        if self._drop > 0:
            self._drop -= 1
            return b''
        if self._corrupt > 0:
            self._corrupt -= 1
            buf = bytearray(wire)
            i = self._rng.randrange(len(buf) - 1)  # any byte but the delimiter
            buf[i] ^= self._rng.randrange(1, 256)
            wire = bytes(buf)
        self.write_raw(wire)
        self.frames_sent += 1
        return wire

    def write_raw(self, data: bytes) -> int:
        """Write bytes to the line unchanged (e.g. garbage); return the count accepted."""
        n = self.port.write(data) or 0
        self.bytes_sent += n
        return n

    # ---- firmware behaviour ----
    def hello(self, boot: bool = False) -> m.Hello:
        """The hello/configuration message this board sends."""
        c = self.config
        regs = c.gy80.registers()
        flags = (m.HELLO_FLAG_BOOT if boot else 0) | (
            m.HELLO_FLAG_HW_QUADRATURE if c.hw_quadrature else 0)
        return m.Hello(*FIRMWARE_VERSION, flags, L3G_WHO_AM_I, ADXL_DEVID, HMC_ID,
                       regs['l3g_ctrl_reg1'], regs['l3g_ctrl_reg4'], regs['adxl_bw_rate'],
                       regs['adxl_data_format'], regs['hmc_cra'], regs['hmc_crb'],
                       regs['hmc_mode'], c.counts_per_rev, c.imu_period_us,
                       c.encoder_period_us)

    def boot(self, t_s: float = 0.0) -> None:
        """Emulate a reset: sequence restarts at 0, one 0x00, then a BOOT hello."""
        self.seq = 0
        self._last_periodic_us = self.t_us(t_s)
        self.write_raw(b'\x00')
        self._emit(self.encode(self.hello(boot=True), self.t_us(t_s)))

    def send_hello(self, t_s: float) -> bytes:
        """Send a (periodic, non-boot) hello frame."""
        return self._emit(self.encode(self.hello(), self.t_us(t_s)))

    def send_status(self, t_s: float, **fields) -> bytes:
        """Send a status frame; keyword arguments update the cumulative counters."""
        if fields:
            self.status = self.status._replace(**fields)
        return self._emit(self.encode(self.status, self.t_us(t_s)))

    def imu_sample(self, gyro_rad_s, specific_force_m_s2, mag_t, mag_fresh=True) -> m.ImuSample:
        """Raw IMU message for true body-frame quantities (stuck sensors applied)."""
        conv = self.converter
        gyro = conv.gyro_counts(gyro_rad_s, self.config.gyro_chip_bias_rad_s)
        accel = conv.accel_counts(specific_force_m_s2)
        mag = conv.mag_counts(mag_t)
        status = L3G_STATUS_NEW_XYZ
        for name, value in (('gyro', gyro), ('accel', accel), ('mag', mag)):
            if self._stuck[name] is True:
                self._stuck[name] = value
        if isinstance(self._stuck['gyro'], tuple):
            gyro, status = self._stuck['gyro'], 0x00
        if isinstance(self._stuck['accel'], tuple):
            accel = self._stuck['accel']
        if isinstance(self._stuck['mag'], tuple):
            mag, mag_fresh = self._stuck['mag'], False
        return m.ImuSample(gyro, accel, mag, status, m.IMU_FLAG_MAG_FRESH if mag_fresh else 0)

    def wheel_counts(self, wheel_angles_rad) -> Tuple[int, int, int]:
        """int32 counter values for wheel angles relative to the body (0 rad = count 0)."""
        k = self.config.counts_per_rev / (2 * math.pi)
        return tuple(_int32(int(round(a * k))) for a in wheel_angles_rad)

    def send_sample(self, t_s: float, gyro_rad_s=(0.0, 0.0, 0.0),
                    specific_force_m_s2=(0.0, 0.0, 9.80665), mag_t=(2e-5, 0.0, -4e-5),
                    wheel_angles_rad=(0.0, 0.0, 0.0), imu: bool = True, encoders: bool = True,
                    mag_fresh: bool = True) -> bytes:
        """Send one sample (IMU and/or encoder frame at MCU time ``t_s``); return wire bytes."""
        t_us = self.t_us(t_s)
        out = b''
        if imu:
            out += self._emit(self.encode(
                self.imu_sample(gyro_rad_s, specific_force_m_s2, mag_t, mag_fresh), t_us))
        if encoders:
            counts = self.wheel_counts(wheel_angles_rad)
            if self._spike is not None:
                factor, wheel = self._spike
                self._spike = None
                counts = tuple(_int32(int(c * factor)) if wheel in (None, i) else c
                               for i, c in enumerate(counts))
            out += self._emit(self.encode(m.EncoderCounts(counts), t_us))
        period = self.config.periodic_s
        if period > 0 and self._last_periodic_us is not None:
            if (t_us - self._last_periodic_us) & 0xFFFFFFFF >= period * 1e6:
                self._last_periodic_us = t_us
                out += self.send_hello(t_s)
                out += self.send_status(t_s)
        return out

    # ---- fault injection ----
    def corrupt_next(self, n_frames: int = 1) -> None:
        """XOR one random byte of each of the next ``n_frames`` frames on the wire."""
        self._corrupt += n_frames

    def drop_next(self, n_frames: int = 1) -> None:
        """Do not send the next ``n_frames`` frames (their sequence numbers are skipped)."""
        self._drop += n_frames

    def spike_next_encoder(self, factor: float = 100.0, wheel: Optional[int] = None) -> None:
        """Multiply the next encoder frame's counts by ``factor`` (int32 wrap); None = all."""
        self._spike = (factor, wheel)

    def set_stuck(self, sensor: str, stuck: bool = True) -> None:
        """Freeze 'gyro', 'accel' or 'mag' at its next reading (registers stop changing)."""
        if sensor not in self._stuck:
            raise ValueError(f'unknown sensor {sensor!r}: choose gyro, accel or mag')
        self._stuck[sensor] = True if stuck else None

    def pull_cable(self) -> None:
        """Unplug: the pty disappears (driver reads fail, the symlink is gone)."""
        self.port.close()

    def plug_cable(self, t_s: float = 0.0, reboot: bool = True) -> None:
        """Plug back in under the same path; ``reboot`` emulates the Arduino auto-reset."""
        self.port.open()
        if reboot:
            self.boot(t_s)

    def close(self) -> None:
        """Release the pty."""
        self.port.close()


def _int32(v: int) -> int:
    return ((v + (1 << 31)) & 0xFFFFFFFF) - (1 << 31)


def body_to_chip(values, axes) -> np.ndarray:
    """Return ``R_body_chip^T @ values`` (helper for tests)."""
    return rotation_matrix(axes, 'axes').T @ np.asarray(values, float)


def main(argv=None):
    """Stream a slowly turning platform on a pty until Ctrl-C (manual testing of the driver).

    ``python -m testbed_drivers.emulators.virtual_mcu --link /tmp/testbed_sensors`` then run the
    driver with ``-p port:=/tmp/testbed_sensors``.
    """
    import argparse
    import time

    ap = argparse.ArgumentParser(description=main.__doc__.splitlines()[0])
    ap.add_argument('--link', default='/tmp/testbed_sensors', help='symlink to the pty slave')
    ap.add_argument('--rate-hz', type=float, default=200.0, help='sample rate')
    ap.add_argument('--duration-s', type=float, default=0.0, help='0 = until Ctrl-C')
    args = ap.parse_args(argv)
    mcu = VirtualMcu(VirtualMcuConfig(imu_period_us=int(1e6 / args.rate_hz),
                                      encoder_period_us=int(1e6 / args.rate_hz)),
                     link_path=args.link)
    print(f'virtual sensor MCU on {mcu.path} ({mcu.port.slave_path}), {args.rate_hz} Hz')
    mcu.boot()
    start = time.monotonic()
    i = 0
    try:
        while not args.duration_s or i / args.rate_hz < args.duration_s:
            t = i / args.rate_hz
            yaw_rate = 0.05 * math.sin(0.5 * t)
            mcu.send_sample(t, gyro_rad_s=(0.0, 0.0, yaw_rate),
                            wheel_angles_rad=(0.0, 0.0, 20.0 * t))
            i += 1
            time.sleep(max(0.0, start + i / args.rate_hz - time.monotonic()))
    except KeyboardInterrupt:
        pass
    finally:
        mcu.close()


if __name__ == '__main__':
    main()
