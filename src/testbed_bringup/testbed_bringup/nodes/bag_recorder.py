"""``testbed-record``: record topics of a running graph into a rosbag2 bag.

:class:`BagRecorder` attaches to any rclpy node (the graph runner uses it in its monitor node):
it subscribes in serialized form, so messages are stored byte for byte, stamped with the time
the middleware received them (rmw ``received_timestamp``, system clock) as rosbag2 does, and
each topic's connection records the QoS its publishers offer (queried from the graph at its
first message). By default the whole topic contract (:mod:`testbed_bringup.bags.contract`);
other topics are subscribed once a publisher shows their type.

    testbed-record [-o DIR] [--storage mcap|sqlite3] [--topics T ...] [--namespace NS]
                   [--duration S]
"""
import argparse
import importlib
import sys
import time

from testbed_bringup.bags import contract
from testbed_bringup.bags.qos import adapted, from_profile
from testbed_bringup.bags.writer import BagWriteError, BagWriter


def message_class(msgtype):
    """The rclpy message class of 'pkg/msg/Name'."""
    pkg, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def rclpy_qos(v, depth=None, lossless=False):
    """rclpy QoSProfile of :class:`~testbed_bringup.bags.qos.QosValues`; ``lossless``: reliable
    keep-all (a lockstep graph's writers are all reliable keep-all).
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    if lossless:
        return QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy[v.durability.upper()])
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth or v.depth,
                      reliability=ReliabilityPolicy[v.reliability.upper()],
                      durability=DurabilityPolicy[v.durability.upper()])


class BagRecorder:
    """Record ``topics`` (names; default the whole contract) seen by ``node`` into a new bag.

    Args:
        storage: 'mcap' or 'sqlite3'. custom_data: str -> str for metadata.yaml.
        namespace: resolves the contract's relative names (default: root).
        depth: subscription queue depth (deep, so a burst is not lost).
        lossless: subscribe reliable keep-all, so a recorder that falls behind holds keep-all
            writers back instead of losing samples (lockstep graphs, where every writer is
            reliable keep-all; a best-effort writer would not match).
    """

    def __init__(self, node, path, topics=None, storage='mcap', custom_data=None, namespace='',
                 depth=1000, lossless=False):
        self.node = node
        self.writer = BagWriter(path, storage=storage, custom_data=custom_data)
        self.path = self.writer.path
        self.depth = depth
        self.lossless = lossless
        self.namespace = namespace
        self.counts = {}           # topic (resolved name) -> messages written
        known = {contract.resolve(n, namespace): spec for n, spec in contract.TOPICS.items()}
        names = ([contract.resolve(t, namespace) for t in topics] if topics
                 else sorted(known))
        self.topics = set(names)   # what it was asked to record (resolved names)
        self.count = 0
        self.pending = []          # topics whose type is not known yet
        self._subs = {}
        for name in names:
            if name in known:
                self._subscribe(name, known[name][0], known[name][1])
            else:
                self.pending.append(name)
        if self.pending:
            self._timer = node.create_timer(0.2, self._discover)
            self._discover()

    def _subscribe(self, topic, msgtype, expected_qos):
        qos = rclpy_qos(expected_qos, self.depth, self.lossless)
        self._subs[topic] = self.node.create_subscription(
            message_class(msgtype), topic, self._callback(topic, msgtype, expected_qos), qos,
            raw=True)

    def _discover(self):
        types = dict(self.node.get_topic_names_and_types())
        for name in list(self.pending):
            if name in types and types[name]:
                self.pending.remove(name)
                try:
                    self._subscribe(name, types[name][0], adapted(self._offered(name)))
                except (ImportError, AttributeError, BagWriteError) as exc:
                    self.node.get_logger().error(f'not recording {name}: its type '
                                                 f'{types[name][0]} is not available ({exc})')

    def _offered(self, topic):
        infos = self.node.get_publishers_info_by_topic(topic)
        return [from_profile(i.qos_profile) for i in infos]

    def _callback(self, topic, msgtype, expected_qos):
        def on_message(raw, info):
            if not self.writer.has_topic(topic):
                offered = self._offered(topic) or [expected_qos]
                try:
                    self.writer.add_topic(topic, msgtype, offered)
                except BagWriteError as exc:          # e.g. a type Jazzy's store lacks
                    self.node.get_logger().error(f'not recording {topic}: {exc}')
                    self.node.destroy_subscription(self._subs.pop(topic))
                    return
            t = info.get('received_timestamp') or self.node.get_clock().now().nanoseconds
            self.writer.write(topic, t, raw)
            self.count += 1
            self.counts[topic] = self.counts.get(topic, 0) + 1
        return on_message

    def matched(self, topics):
        """Each of ``topics`` (contract names) that this recorder records is subscribed and
        matched to a publisher.
        """
        names = [contract.resolve(t, self.namespace) for t in topics]
        subs = [self._subs.get(n) for n in names if n in self.topics]
        return all(sub is not None and sub.get_publisher_count() >= 1 for sub in subs)

    def close(self):
        """Finish the bag (MCAP summary, metadata.yaml)."""
        for sub in self._subs.values():
            self.node.destroy_subscription(sub)
        self._subs = {}
        self.writer.close()


def main(argv=None):
    """Entry point (console script ``testbed-record``)."""
    ap = argparse.ArgumentParser(prog='testbed-record', description=__doc__.split('\n')[0])
    ap.add_argument('-o', '--output', default=None,
                    help='bag directory to create (default: bag_<date>_<time>)')
    ap.add_argument('-s', '--storage', choices=('mcap', 'sqlite3'), default='mcap')
    ap.add_argument('--topics', nargs='+', help='topics to record (default: the whole contract)')
    ap.add_argument('--namespace', default='', help="the testbed's namespace")
    ap.add_argument('--duration', type=float, default=None, help='stop after S seconds')
    args, ros_args = ap.parse_known_args(argv)
    out = args.output or time.strftime('bag_%Y_%m_%d-%H_%M_%S')
    import rclpy
    from testbed_common.nodes.runner import make_executor, note_signals
    signals = note_signals()
    rclpy.init(args=ros_args or None)
    node = rclpy.create_node('testbed_recorder')
    try:
        rec = BagRecorder(node, out, args.topics, args.storage, namespace=args.namespace)
    except BagWriteError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    executor = make_executor()
    executor.add_node(node)
    print(f'[record] {out}: {len(rec._subs) + len(rec.pending)} topics', file=sys.stderr,
          flush=True)
    t_end = None if args.duration is None else time.monotonic() + args.duration
    try:
        while rclpy.ok() and not signals.is_set() and (t_end is None or time.monotonic() < t_end):
            executor.spin_once(timeout_sec=0.1)
    except Exception:                              # noqa: B902 (shutdown race, see runner)
        if not signals.is_set():
            raise
    finally:
        rec.close()
        node.destroy_node()
        rclpy.try_shutdown()
    print(f'[record] {out}: {rec.count} messages', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
