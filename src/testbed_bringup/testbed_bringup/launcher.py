"""``testbed-launch``: start the testbed graph from the virtual environment, no ROS install
needed; the same node set as ``ros2 launch testbed_bringup testbed.launch.py`` (both read the
one description of :mod:`testbed_bringup.graph`).

    testbed-launch plant:=sim|hardware|emulated [estimator:=true|false]
                   [time_mode:=realtime|lockstep] [namespace:=tb2]
                   [discovery:=auto|localhost|subnet|system_default]

``namespace`` holds a second testbed: every node in it, ``/clock`` remapped into it.

Discovery: the nodes get ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (this computer only) unless
the environment sets that variable (discovery:=auto, the default) or discovery:= names a range,
which wins over the environment; the range in effect is printed at start.

Ctrl-C stops every node (each sends its safe outputs first).
"""
import sys
import tempfile
import time

from .graph import graph_nodes
from .processes import DISCOVERY_AUTO, DISCOVERY_VARIABLE, node_environment, start_node


def parse(argv):
    """``key:=value`` arguments -> dict."""
    out = {'plant': 'sim', 'estimator': 'false', 'time_mode': 'realtime', 'namespace': '',
           'discovery': DISCOVERY_AUTO}
    for arg in argv:
        if ':=' not in arg:
            raise ValueError(f'argument {arg!r}: expected key:=value')
        k, v = arg.split(':=', 1)
        if k not in out:
            raise ValueError(f'unknown argument {k!r}; known: {", ".join(out)}')
        out[k] = v
    return out


def main(argv=None):
    """Entry point."""
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] in ('-h', '--help'):
        print(__doc__)
        return 0
    try:
        a = parse(argv)
        specs = graph_nodes(a['plant'], a['estimator'], a['time_mode'],
                            namespace=a['namespace'])
        env, discovery, why = node_environment(a['discovery'])
    except (ValueError, FileNotFoundError) as exc:     # a bad argument, no config folder
        print(f'testbed-launch: {exc}', file=sys.stderr)
        return 2
    print(f'discovery: {DISCOVERY_VARIABLE}={discovery} ({why})', flush=True)
    logdir = tempfile.mkdtemp(prefix='testbed_launch_')
    procs = []
    try:
        for spec in specs:
            procs.append(start_node(spec, logdir, env=env))
            print(f'started {spec.package}/{spec.executable} as {spec.fqn} '
                  f'(log {procs[-1].log_path})', flush=True)
        while all(p.alive() for p in procs):
            time.sleep(0.2)
        for p in procs:
            if not p.alive():
                print(f'{p.name} exited with code {p.proc.returncode}:\n{p.log_tail()}',
                      file=sys.stderr)
    except KeyboardInterrupt:
        pass
    finally:
        for p in procs:
            p.stop()
    return 0


if __name__ == '__main__':
    sys.exit(main())
