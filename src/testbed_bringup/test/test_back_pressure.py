"""Lockstep QoS loses nothing: a reliable keep-all reader that stops taking samples (here a
process stopped with SIGSTOP, as a starved monitor or recorder would be) fills the keep-all
writer's history; ``topics.publish_held`` then waits instead of failing or dropping, and once
the reader runs again it receives every sample, in order.
"""
import os
import signal
import subprocess
import sys
import textwrap
import threading

import rclpy
from std_msgs.msg import Int64

from testbed_common.nodes import topics
from testbed_common.testing.ros_helpers import wait_until

N = 6000            # more than Fast DDS's 5000-sample keep-all history

READER = textwrap.dedent("""
    import sys, rclpy
    from std_msgs.msg import Int64
    from testbed_common.nodes import topics
    rclpy.init()
    node = rclpy.create_node('back_pressure_reader')
    got = []
    node.create_subscription(Int64, 'back_pressure', lambda m: got.append(m.data),
                             topics.LOCKSTEP_QOS)
    print('ready', flush=True)
    while len(got) < int(sys.argv[1]):
        rclpy.spin_once(node, timeout_sec=0.1)
    print('in order' if got == list(range(len(got))) else 'out of order', len(got), flush=True)
""")


def test_a_stopped_reader_holds_the_writer_back_and_loses_nothing():
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('back_pressure_writer', context=ctx)
    pub = node.create_publisher(Int64, 'back_pressure', topics.LOCKSTEP_QOS)
    reader = subprocess.Popen([sys.executable, '-c', READER, str(N)], stdout=subprocess.PIPE,
                              text=True)
    refused = threading.Event()
    try:
        assert reader.stdout.readline().strip() == 'ready'
        wait_until(lambda: pub.get_subscription_count() >= 1, 30.0, what='the reader')
        os.kill(reader.pid, signal.SIGSTOP)
        real_publish = pub.publish

        def publish(msg):                        # note the first refusal, then resume it
            try:
                real_publish(msg)
            except Exception:
                if not refused.is_set():
                    refused.set()
                    os.kill(reader.pid, signal.SIGCONT)
                raise
        pub.publish = publish
        for k in range(N):
            topics.publish_held(pub, Int64(data=k), give_up_s=60.0)
        out, _ = reader.communicate(timeout=60)
    finally:
        if reader.poll() is None:
            os.kill(reader.pid, signal.SIGCONT)
            reader.kill()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    assert refused.is_set(), 'the keep-all history never filled: the test proved nothing'
    assert out.split() == ['in', 'order', str(N)], out
