"""``testbed-main``: the project's main job.

Until the ROS 2 graph exists this is the scenario command on the paper's Fig. 6 conditions
(adaptive-sliding, J_hat(0) = 10 J, harmonic disturbance, both estimators).
"""
import argparse
import os
import sys

from . import scenario_cli

DEFAULT_SCENARIO = os.path.join('config', 'scenarios', 'fig6.yaml')


def main(argv=None):
    """Entry point."""
    ap = argparse.ArgumentParser(prog='testbed-main', description=__doc__.split('\n')[0])
    ap.add_argument('--scenario', default=DEFAULT_SCENARIO, help='scenario file')
    ap.add_argument('--out', default='out/main', help='output folder')
    args = ap.parse_args(argv)
    return scenario_cli.main([args.scenario, '--out', args.out])


if __name__ == '__main__':
    sys.exit(main())
