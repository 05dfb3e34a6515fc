"""Benchmark: Sabertooth command rate vs. the serial line's limit (prints figures; not a test).

1. Theoretical limit: a command cycle writes one Set packet per wheel; 8N1 framing costs 10
   bits per byte, so ``rate_max = baud / (10 * frame_bytes * wheels)``.
2. Driver core CPU cost: volts -> values -> encoded frames, per 3-wheel cycle.
3. Achieved rate over a pseudo-terminal: the real driver core (SerialPort + streamer) steps as
   fast as it can against the virtual Sabertooth; (a) with the emulator consuming bytes no
   faster than the configured baud (line-rate pacing; a pty itself ignores baud), and (b)
   unpaced (CPU/pty bound). The rate is measured from what the emulator decoded, in steady
   state (after the pty buffer has filled).

No speed target is stated; bench/report.py's table shows (a) against the line limit as a
figure without a target (info).

Run: .venv/bin/python bench/bench_sabertooth.py
"""
import os
import sys
import tempfile
import time

import report

from testbed_drivers.emulators.virtual_sabertooth import VirtualSabertooth, VirtualSabertoothPty
from testbed_drivers.sabertooth import protocol as p
from testbed_drivers.sabertooth.bus import SabertoothBus, SabertoothDriverCore
from testbed_drivers.sabertooth.config import SabertoothConfig
from testbed_drivers.serial_port import SerialPort

BAUD = 115200
WHEELS = 3
BITS_PER_BYTE = 10  # start + 8 data + stop


def theoretical():
    rows = []
    for name, frame in (('packet_crc', p.SET_LENGTH[True]),
                        ('packet_checksum', p.SET_LENGTH[False]),
                        ('legacy', p.LEGACY_LENGTH)):
        bits = BITS_PER_BYTE * frame * WHEELS
        rows.append((name, frame, bits, BAUD / bits))
    return rows


def core_cpu(n=20000):
    bus = SabertoothBus(SabertoothConfig().validate())
    batt = {128: 24.0, 129: 24.0}
    t0 = time.perf_counter()
    for i in range(n):
        bus.motor_frames(bus.wheel_values([1.0 + i * 1e-6, -2.0, 3.0], batt))
    return n / (time.perf_counter() - t0)


def over_pty(paced, seconds=3.0, warmup_s=1.0):
    with tempfile.TemporaryDirectory() as tmp:
        link = os.path.join(tmp, 'ttyBENCH')
        emu = VirtualSabertoothPty(VirtualSabertooth(battery_v=24.0), link_path=link,
                                   baud=BAUD if paced else None).start()
        # rate_hz is only used for validation here: the loop below steps as fast as it can.
        cfg = SabertoothConfig(port=link, baud=BAUD, command_timeout_s=10.0,
                               serial_timeout_s=1.0, rate_hz=300.0)
        port = SerialPort(link, BAUD, cfg.reconnect_initial_s, cfg.reconnect_max_s,
                          write_timeout_s=2.0)
        core = SabertoothDriverCore(cfg, port=port)
        t0 = time.monotonic()
        marks = {}
        steps = 0
        while True:
            now = time.monotonic()
            if 'start' not in marks and now >= t0 + warmup_s:
                marks['start'] = (now, emu.core.motor_commands)
            if now >= t0 + warmup_s + seconds:
                marks['end'] = (now, emu.core.motor_commands)
                break
            core.set_command([1.0, -2.0, 3.0])
            core.step()
            steps += 1
        errors = port.io_errors
        core.shutdown()
        emu.stop()
    (ta, na), (tb, nb) = marks['start'], marks['end']
    return (nb - na) / WHEELS / (tb - ta), steps, errors


def main():
    rep = report.Report(__file__)
    print(f'Sabertooth 2x32 command-rate benchmark at {BAUD} baud, {WHEELS} wheels, 8N1 '
          f'({BITS_PER_BYTE} bits/byte)')
    print('\n1. Theoretical line limit (one Set packet per wheel per cycle):')
    rows = theoretical()
    for name, frame, bits, rate in rows:
        print(f'   {name:16s} {frame:2d} B/packet -> {bits:4d} bits/cycle -> '
              f'{rate:7.1f} cycles/s')
    limit = rows[0][3]
    tele = (2 * p.SET_LENGTH[True] + 10 * p.GET_LENGTH[True]) * BITS_PER_BYTE
    print(f'   telemetry/timeout overhead at the default 1 s period: {tele} bit/s '
          f'({100 * tele / BAUD:.2f} % of the line)')
    print(f'   default rate_hz = 100 uses {100 / limit * 100:.1f} % of the CRC line limit')
    cpu = core_cpu()
    print(f'\n2. Driver core CPU: {cpu:,.0f} cycles/s (volts -> values -> CRC frames, 3 wheels)'
          f' = {cpu / limit:.0f} x the line limit')
    print('\n3. Achieved over a pty (real SerialPort + driver core -> virtual Sabertooth):')
    rate, steps, errors = over_pty(paced=True)
    print(f'   (a) line-rate paced at {BAUD} baud: {rate:7.1f} cycles/s = '
          f'{rate / limit * 100:5.1f} % of the {limit:.0f} Hz limit '
          f'({steps} steps, {errors} serial errors)')
    rate_u, steps_u, errors_u = over_pty(paced=False)
    print(f'   (b) unpaced pty (CPU bound):        {rate_u:7.1f} cycles/s = '
          f'{rate_u / limit:5.1f} x the line limit ({steps_u} steps, {errors_u} errors)')
    print('\nReading: (a) close to 100 % means the driver core keeps the line saturated, i.e. '
          'the core is not the bottleneck at 115200 baud; the Get polling one packet per '
          'step also competes for the line in (a). A real rig runs at rate_hz (100 Hz '
          'default), well inside the limit.')
    rep.add(report.Target(
        'sabertooth.paced_rate', f'driver core -> virtual Sabertooth over a pty paced at {BAUD} '
        f'baud, {WHEELS} wheels, command cycles/s', rate, 'cycles/s', baseline=limit,
        baseline_what='line limit, computed',
        source='bench_sabertooth.py (figures only); docs/hardware-setup.md',
        details={'unpaced_cycles_per_s': rate_u, 'core_cpu_cycles_per_s': cpu,
                 'serial_errors': errors + errors_u}))
    return rep.finish()


if __name__ == '__main__':
    sys.exit(main())
