"""``testbed-launch``: start the testbed graph from the virtual environment, no ROS install
needed; the same node set as ``ros2 launch testbed_bringup testbed.launch.py``.

    testbed-launch plant:=sim [estimator:=true] [time_mode:=lockstep] [namespace:=tb2]
                   [discovery:=auto|localhost|subnet|system_default]

Discovery: the nodes get ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (this computer only) unless
the environment sets that variable (discovery:=auto, the default) or discovery:= names a range,
which wins over the environment; the range in effect is printed at start.

Ctrl-C stops every node (each sends its safe outputs first).
"""
import os
import sys
import tempfile
import time

from .graph import graph_nodes
from .graph_params import write_params_file
from .processes import DISCOVERY_AUTO, DISCOVERY_VARIABLE, node_environment, NodeProcess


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
        specs = graph_nodes(a['plant'], a['estimator'].lower() in ('1', 'true'), a['time_mode'])
        env, discovery, why = node_environment(a['discovery'])
    except ValueError as exc:
        print(f'testbed-launch: {exc}', file=sys.stderr)
        return 2
    print(f'discovery: {DISCOVERY_VARIABLE}={discovery} ({why})', flush=True)
    logdir = tempfile.mkdtemp(prefix='testbed_launch_')
    procs = []
    for spec in specs:
        files = list(spec.params_files)
        if spec.params:
            files.append(write_params_file(os.path.join(logdir, f'{spec.name}.overrides.yaml'),
                                           spec.name, spec.params))
        ros_args = ['-r', f'__ns:=/{a["namespace"]}'] if a['namespace'] else []
        procs.append(NodeProcess(spec.package, spec.executable, files, ros_args=ros_args,
                                 log_path=os.path.join(logdir, f'{spec.name}.log'), env=env))
        print(f'started {spec.package}/{spec.executable} as {spec.name} '
              f'(log {logdir}/{spec.name}.log)', flush=True)
    try:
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
