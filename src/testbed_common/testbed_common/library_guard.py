"""What the suite's guarded speed-ups share: which release of a library is installed, and one
warning per process when a speed-up steps aside for the library's stock path.

The LeanExecutor (:mod:`testbed_common.nodes.executor`) and the trimmed bag writer
(``testbed_bringup.bags.writer``) reach into rclpy's and rosbags' internals; each runs only on
the releases it was tested with, found by :func:`holding_version`, and otherwise prints why once
(:func:`warn_once`) and uses the library's own code.
"""
import importlib.metadata
from pathlib import Path
import sys

#: (component, text) of every warning printed so far in this process.
WARNED = set()


def holding_version(distribution, package_file, imported_file):
    """The version of installed ``distribution`` if its ``package_file`` (a path inside it,
    e.g. 'rclpy/__init__.py') is the file ``imported_file`` that Python imported; else None
    (not installed, or the imported package comes from elsewhere).
    """
    try:
        dist = importlib.metadata.distribution(distribution)
    except importlib.metadata.PackageNotFoundError:
        return None
    if Path(dist.locate_file(package_file)).resolve() != Path(imported_file).resolve():
        return None
    return dist.version


def warn_once(component, text):
    """``text`` as one ``[WARN] [component]`` line on stderr, once per process."""
    if (component, text) not in WARNED:
        WARNED.add((component, text))
        print(f'[WARN] [{component}]: {text}', file=sys.stderr, flush=True)
