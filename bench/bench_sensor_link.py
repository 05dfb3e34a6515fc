"""Sensor-link benchmarks (prints figures; not a test).

1. Parsing rate of :class:`FrameParser` in frames/s (target >= 50,000 frames/s), beside two
   baselines measured in the same run so the machine's speed is visible: the naive
   ``bytes.split`` + per-frame ``cobs_decode`` only (no CRC, no decoding), and ``bytes.split``
   + ``cobs_decode`` + ``decode_frame`` (the same work without the streaming buffer).
2. Latency from the last byte of an encoder frame written on the pty to the ``wheels/state``
   message arriving at a subscriber, p50/p99 (target: at most 1 ms at p99 over the ROS-only
   baseline of the same round, in the median of 3 interleaved rounds; once p99 <= 1 ms
   absolute, which the raw pty read alone misses on a day a shared virtual machine's pty tail
   exceeds 1 ms), beside
   the raw pty read latency (a thread blocked in select on the slave side, no ROS) and the
   ROS-only latency (a Python JointState publisher process to the same kind of subscriber, no
   serial): on a shared virtual machine the DDS tail dominates the p99. The write time is taken
   just before the (non-blocking) write syscall of the whole frame, so a reader that
   wins the race is still measured; both ends read CLOCK_MONOTONIC in the bench process.

The two targets go to bench/report.py's table, judged against the COBS-only baseline and the
ROS-only baseline; the exit status is 1 when one fails.

Run: .venv/bin/python bench/bench_sensor_link.py [--samples N] [--rounds N] [--skip-latency]
     [--quick]
"""
import argparse
import math
import os
import select
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

from testbed_drivers.emulators.virtual_mcu import VirtualMcu
from testbed_drivers.sensor_link import messages as m
from testbed_drivers.sensor_link.cobs import cobs_decode
from testbed_drivers.sensor_link.parser import FrameParser

import report

os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 101))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def make_stream(n_samples):
    out = bytearray(b'\x00')
    seq = 0
    for i in range(n_samples):
        t = i * 5000
        imu = m.ImuSample((i % 2000 - 1000, 17, -300), (12, -40, 256), (200, -35, -400), 0x0F,
                          m.IMU_FLAG_MAG_FRESH)
        out += m.encode_wire(imu, seq & 0xFFFF, t)
        out += m.encode_wire(m.EncoderCounts((i * 7, -i * 3, i)), (seq + 1) & 0xFFFF, t)
        seq += 2
    return bytes(out), 2 * n_samples


def best_rate(fn, n_frames, repeat=5):
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        got = fn()
        best = min(best, time.perf_counter() - t0)
        assert got == n_frames, (got, n_frames)
    return n_frames / best


def bench_parsing(n_samples=10000):
    stream, n_frames = make_stream(n_samples)
    chunk = 4096

    def parser_chunks():
        p = FrameParser()
        n = 0
        for i in range(0, len(stream), chunk):
            n += len(p.feed(stream[i:i + chunk]))
        return n

    def split_cobs_only():
        return sum(1 for part in stream.split(b'\x00') if part and cobs_decode(part))

    def split_cobs_decode():
        return sum(1 for part in stream.split(b'\x00') if part
                   and m.decode_frame(cobs_decode(part)))

    print(f'Parsing {n_frames} frames ({len(stream)} bytes, IMU + encoder mix), best of 5:')
    base1 = best_rate(split_cobs_only, n_frames)
    base2 = best_rate(split_cobs_decode, n_frames)
    rate = best_rate(parser_chunks, n_frames)
    print(f'  baseline split + cobs_decode only (no CRC): {base1:12,.0f} frames/s')
    print(f'  baseline split + cobs_decode + decode_frame: {base2:11,.0f} frames/s')
    print(f'  FrameParser.feed, 4 KiB chunks (full checks): {rate:10,.0f} frames/s '
          f'(target >= 50,000; {rate / base1:.2f} x the COBS-only baseline)')
    return report.Target(
        'sensor_link.parsing', f'FrameParser.feed, 4 KiB chunks, {n_frames} IMU + encoder '
        'frames, best of 5', rate, 'frames/s', baseline=base1,
        baseline_what='split + cobs_decode only',
        source='bench_sensor_link.py', details={'split_cobs_decode_frame_per_s': base2})


def percentiles(lat_ns):
    a = np.asarray(lat_ns) / 1e6
    return np.percentile(a, 50), np.percentile(a, 99), a.max()


def bench_raw_pty(n):
    """Raw pty latency: write a frame, a thread blocked in select reads it (no ROS)."""
    import serial
    mcu = VirtualMcu()
    ser = serial.Serial(mcu.path, 250000, timeout=0)
    lat = []
    written = {}
    done = threading.Event()

    def reader():
        p = FrameParser()
        while not done.is_set():
            r, _, _ = select.select([ser.fileno()], [], [], 0.1)
            if not r:
                continue
            data = ser.read(4096)
            now = time.monotonic_ns()
            for f in p.feed(data):
                if f.msg_type == m.ENCODERS and f.msg.counts[2] in written:
                    lat.append(now - written[f.msg.counts[2]])

    th = threading.Thread(target=reader, daemon=True)
    th.start()
    mcu.boot()
    time.sleep(0.1)
    for i in range(1, n + 1):
        wire = m.encode_wire(m.EncoderCounts((0, 0, i)), i, i * 5000)
        written[i] = time.monotonic_ns()  # before the write: the reader may win the race
        mcu.write_raw(wire)
        time.sleep(0.005)
    time.sleep(0.2)
    done.set()
    th.join(1.0)
    ser.close()
    mcu.close()
    return lat


PUBLISHER = """
import sys, time, rclpy
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node('bench_sensor_link_probe_pub')
pub = node.create_publisher(JointState, 'bench_probe', qos_profile_sensor_data)
t_end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < t_end:
    msg = JointState()
    msg.name = ['wheel_x', 'wheel_y', 'wheel_z']
    msg.position = [float(time.monotonic_ns()), 0.0, 0.0]
    msg.velocity = [0.0, 0.0, 0.0]
    pub.publish(msg)
    time.sleep(0.005)
"""


def bench_ros_baseline(n):
    """ROS alone: JointState from a Python publisher process to a subscriber here, 200 Hz."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    warmup_s = 5.0
    proc = subprocess.Popen([sys.executable, '-c', PUBLISHER, str(warmup_s + n * 0.0055 + 1)])
    rclpy.init()
    node = rclpy.create_node('bench_sensor_link_probe_sub')
    lat = []
    node.create_subscription(
        JointState, 'bench_probe',
        lambda msg: lat.append(time.monotonic_ns() - int(msg.position[0])),
        qos_profile_sensor_data)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    th = threading.Thread(target=ex.spin, daemon=True)
    th.start()
    try:
        time.sleep(warmup_s)
        lat.clear()
        deadline = time.monotonic() + n * 0.0055 + 10
        while len(lat) < n and time.monotonic() < deadline:
            time.sleep(0.05)
        return list(lat[:n])
    finally:
        proc.wait(30)
        ex.shutdown(timeout_sec=1.0)
        th.join(2.0)
        node.destroy_node()
        rclpy.try_shutdown()


def bench_ros(n):
    """Latency pty last byte -> wheels/state at a subscriber, driver in its own process."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    link = os.path.join(tempfile.mkdtemp(), 'testbed_sensors')
    mcu = VirtualMcu(link_path=link)
    cpr = mcu.config.counts_per_rev
    proc = subprocess.Popen(
        [sys.executable, '-m', 'testbed_drivers.nodes.sensor_link_driver', '--ros-args',
         '-p', f'port:={link}', '-p', 'gyro_bias_at_startup:=false',
         '-p', 'wheel_directions:=[1, 1, 1]',                # (required: the wiring)
         '-p', f'counts_per_revolution:={cpr}'],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    node = rclpy.create_node('bench_sensor_link_listener')
    written = {}
    lat = []

    def on_state(msg):
        now = time.monotonic_ns()
        i = int(round(msg.position[2] * cpr / (2 * math.pi)))
        if i in written:
            lat.append(now - written[i])

    node.create_subscription(JointState, 'wheels/state', on_state, qos_profile_sensor_data)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    th = threading.Thread(target=ex.spin, daemon=True)
    th.start()
    try:
        mcu.boot()
        i = 0
        deadline = time.monotonic() + 30.0
        # Warm-up until the driver is streaming and discovery is complete.
        while not lat and time.monotonic() < deadline:
            i += 1
            written[i] = time.monotonic_ns()  # just before the write syscall
            mcu.send_sample(i * 0.005, wheel_angles_rad=(0.0, 0.0, i * 2 * math.pi / cpr),
                            imu=False)
            time.sleep(0.005)
        if not lat:
            print('  driver did not start streaming within 30 s')
            return []
        time.sleep(0.2)
        lat.clear()
        for _ in range(n):
            i += 1
            written[i] = time.monotonic_ns()  # just before the write syscall
            mcu.send_sample(i * 0.005, wheel_angles_rad=(0.0, 0.0, i * 2 * math.pi / cpr),
                            imu=False)
            time.sleep(0.005)
        time.sleep(0.3)
        return list(lat)
    finally:
        proc.send_signal(2)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
        ex.shutdown(timeout_sec=1.0)
        th.join(2.0)
        node.destroy_node()
        rclpy.try_shutdown()
        mcu.close()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--samples', type=int, default=2000, help='latency samples (200 Hz)')
    ap.add_argument('--skip-latency', action='store_true')
    ap.add_argument('--rounds', type=int, default=3,
                    help='interleaved rounds of the latency runs (default 3; the median round '
                    'is judged)')
    ap.add_argument('--quick', action='store_true', help='300 latency samples, 1 round')
    args = ap.parse_args()
    if args.rounds < 1:
        ap.error(f'--rounds {args.rounds}: at least 1')
    if args.quick:
        args.samples = min(args.samples, 300)
        args.rounds = 1
    rep = report.Report(__file__, quick=args.quick)
    print(f'CPU count {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}')
    rep.add(bench_parsing())
    if args.skip_latency:
        return rep.finish()
    report.need('serial', 'pyserial (the raw pty baseline)', report.pip('pyserial==3.5'))
    print(f'Latency, {args.samples} frames at 200 Hz per run, {args.rounds} interleaved rounds '
          '(ms):')
    rounds = []
    for r in range(args.rounds):
        s0 = report.cpu_times()
        row = {}
        for key, label, measure in (
                ('raw', 'baseline raw pty read (select + read + parse, same process)',
                 bench_raw_pty),
                ('base', 'baseline ROS only (Python JointState publisher process -> '
                 'subscriber)', bench_ros_baseline),
                ('driver', 'pty last byte -> driver process -> wheels/state subscriber',
                 bench_ros)):
            lat = measure(args.samples)
            row[key] = percentiles(lat) if lat else (float('nan'),) * 3
            row[key + '_n'] = len(lat)
            p50, p99, mx = row[key]
            print(f'  round {r + 1} {label}: p50 {p50:.3f}  p99 {p99:.3f}  max {mx:.3f}  '
                  f'(n={len(lat)})')
        row['steal'] = report.steal_percent(s0)
        print(f'  round {r + 1}: the driver adds {row["driver"][1] - row["base"][1]:.3f} ms at '
              f'p99 over ROS only (target <= 1 ms); CPU steal {row["steal"]:.1f} %')
        rounds.append(row)
    p99 = [x['driver'][1] for x in rounds]
    base_p99 = [x['base'][1] for x in rounds]
    k = report.median_round([x if x == x else float('inf') for x in p99], base_p99)
    missing = [i + 1 for i, x in enumerate(rounds) if not x['driver_n']]
    rep.add(report.Target(
        'sensor_link.latency', f'pty last byte -> driver process -> wheels/state subscriber, '
        f'p99 of {args.samples} frames at 200 Hz; median of {args.rounds} rounds (round '
        f'{k + 1})', float(p99[k]), 'ms', baseline=float(base_p99[k]),
        baseline_what='ROS only, no serial, same round', source='docs/benchmarks.md',
        note=(f'the driver did not start streaming within 30 s in rounds {missing}'
              if missing else ''),
        details={'p99_ms_per_round': p99, 'baseline_p99_ms_per_round': base_p99,
                 'p50_ms_per_round': [x['driver'][0] for x in rounds],
                 'raw_pty_p99_ms_per_round': [x['raw'][1] for x in rounds],
                 'steal_percent_per_round': [x['steal'] for x in rounds],
                 'samples': args.samples}))
    return rep.finish()


if __name__ == '__main__':
    sys.exit(main())
