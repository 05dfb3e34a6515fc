"""``testbed-play``: publish a bag's messages on the graph, as ``ros2 bag play`` does.

Messages go out as recorded (serialized bytes, no re-encoding) with their original timing
scaled by ``--rate``, or as fast as possible (``--fast``); ``--topics`` selects, ``--remap
FROM:=TO`` renames, ``--clock HZ`` publishes the playback position in bag time on ``/clock``.
Each topic is published with the QoS its publishers offered when it was recorded (adapted as
rosbag2 does), so best-effort and latched topics stay so. Bags written by ``ros2 bag record``
play too (a bag directory, or a single .mcap or .db3), also when metadata.yaml's QoS differs
from the storage file's (:mod:`testbed_bringup.bags.reader`).

Timing: each message is due at ``(t_log - t_first) / rate`` after the start; the player sleeps
to just before it and publishes. It prints the lateness (publication time minus due time),
p50 / p99 / max.

    testbed-play BAG [--rate R | --fast] [--topics T ...] [--remap FROM:=TO ...] [--clock HZ]
"""
import argparse
import math
import sys
import time

from testbed_bringup.bags import schedule as sched
from testbed_bringup.bags.qos import adapted
from testbed_bringup.bags.reader import BagError, open_bag
from .bag_recorder import message_class, rclpy_qos

SPIN_S = 0.0002          # the last 200 us before a due time are waited by polling the clock


class Player:
    """Plays a :class:`~testbed_bringup.bags.schedule.Schedule` from ``node``.

    Args:
        bag: the opened bag (topic types and offered QoS).
        clock_hz: publish /clock in bag time at this rate (0: no).
    """

    def __init__(self, node, bag, schedule, clock_hz=0.0):
        self.node = node
        self.schedule = schedule
        self.pubs = {}
        for _, out, topic, _ in schedule.items:
            if out not in self.pubs:
                info = bag.topics[topic]
                self.pubs[out] = node.create_publisher(message_class(info.msgtype), out,
                                                       rclpy_qos(adapted(info.qos)))
        self.clock_hz = clock_hz
        if clock_hz:
            from rosgraph_msgs.msg import Clock
            self._clock_msg = Clock
            self.pub_clock = node.create_publisher(Clock, '/clock', 10)
        self.lateness_s = []

    def wait_for_subscribers(self, timeout_s):
        """Wait until every topic has a subscriber (or the timeout passes); returns the topics
        still without one.
        """
        deadline = time.monotonic() + timeout_s
        while True:
            missing = [t for t, p in self.pubs.items() if p.get_subscription_count() == 0]
            if not missing or time.monotonic() > deadline:
                return missing
            time.sleep(0.05)

    def _publish_clock(self, bag_ns):
        msg = self._clock_msg()
        msg.clock.sec, msg.clock.nanosec = divmod(int(bag_ns), 1_000_000_000)
        self.pub_clock.publish(msg)

    def play(self, stop=lambda: False):
        """Publish everything on time; returns the number of messages published."""
        items = self.schedule.items
        rate = self.schedule.rate
        t0 = time.perf_counter() + 0.01
        next_clock = 0.0
        clock_period = 1.0 / self.clock_hz if self.clock_hz else math.inf
        n = 0
        for due, out, _, data in items:
            if stop():
                break
            target = t0 + due
            while self.clock_hz and next_clock <= due:      # /clock ticks before this message
                self._sleep_until(t0 + next_clock)
                self._publish_clock(self.schedule.t0_ns + next_clock * (rate or 1.0) * 1e9)
                next_clock += clock_period
            self._sleep_until(target)
            self.pubs[out].publish(data)
            self.lateness_s.append(time.perf_counter() - target)
            n += 1
        return n

    @staticmethod
    def _sleep_until(target):
        while True:
            left = target - time.perf_counter()
            if left <= 0.0:
                return
            if left > SPIN_S:
                time.sleep(left - SPIN_S)


def percentile_ms(values, p):
    if not values:
        return float('nan')
    s = sorted(values)
    return 1e3 * s[min(len(s) - 1, int(math.ceil(p / 100.0 * len(s))) - 1)]


def main(argv=None):
    """Entry point (console script ``testbed-play``)."""
    ap = argparse.ArgumentParser(prog='testbed-play', description=__doc__.split('\n')[0])
    ap.add_argument('bag', help='bag directory, .mcap or .db3 file')
    g = ap.add_mutually_exclusive_group()
    g.add_argument('-r', '--rate', type=float, default=1.0, help='rate factor (default 1)')
    g.add_argument('--fast', action='store_true', help='as fast as possible')
    ap.add_argument('--topics', nargs='+', help='bag topics to play (default: all)')
    ap.add_argument('--remap', nargs='+', default=[], metavar='FROM:=TO')
    ap.add_argument('--clock', type=float, default=0.0, metavar='HZ',
                    help='publish /clock in bag time at HZ (default: no)')
    ap.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='S',
                    help='wait up to S seconds for a subscriber on every topic first')
    ap.add_argument('--partial', action='store_true',
                    help='play what a damaged bag still holds (the damage is reported)')
    args, ros_args = ap.parse_known_args(argv)
    try:
        bag = open_bag(args.bag)
        topics = [t if t.startswith('/') else '/' + t for t in args.topics or []] or None
        messages = bag.read(topics, decode=False, partial_ok=args.partial)
        remaps = sched.parse_remaps(args.remap, bag.topics)
        schedule = sched.build(messages, None if args.fast else args.rate, topics, remaps)
    except (BagError, sched.ScheduleError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    for p in bag.problems:
        print(f'warning: {args.bag}: {p}', file=sys.stderr)
    import rclpy
    from testbed_common.nodes.runner import note_signals, tune_process_for_latency
    tune_process_for_latency()
    signals = note_signals()
    rclpy.init(args=ros_args or None)
    node = rclpy.create_node('testbed_player')
    player = Player(node, bag, schedule, args.clock)
    try:
        if args.wait_for_subscribers:
            player.wait_for_subscribers(args.wait_for_subscribers)
        print(f'[play] {args.bag}: {len(schedule.items)} messages, {schedule.duration_s:.3f} s'
              f' at {"full speed" if args.fast else f"rate {args.rate:g}"}', file=sys.stderr,
              flush=True)
        n = player.play(stop=lambda: signals.is_set() or not rclpy.ok())
        time.sleep(0.2)                          # let reliable writers deliver the tail
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    late = player.lateness_s
    print(f'[play] {n} messages published; lateness p50 {percentile_ms(late, 50):.3f} ms, '
          f'p99 {percentile_ms(late, 99):.3f} ms, max {1e3 * max(late, default=0.0):.3f} ms',
          file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
