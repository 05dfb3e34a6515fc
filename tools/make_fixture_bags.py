"""Write the replay fixture bags in src/testbed_bringup/test/data/ from the simulator (the
graph, lockstep, noise off): one per control law, each under 1 MB.

    .venv/bin/python tools/make_fixture_bags.py [--out src/testbed_bringup/test/data] \
        [--duration 8]

The bags hold the controller's inputs and outputs and what the evaluator needs; their
metadata.yaml carries the controller's parameters (custom data), so
src/testbed_bringup/test/test_replay.py replays them with nothing else. Run it again only
when the controller's behaviour is meant to change (then the replay tests fail until the
fixtures are remade, which is their purpose).
"""
import argparse
import os
import shutil
import sys

from testbed_bringup.bags.reader import open_bag
from testbed_common.config_files import config_dir
from testbed_bringup.run_on_graph import run_graph
from testbed_bringup.scenario_config import load_scenario

FIXTURES = {'smc_fig1': 'fig1.yaml', 'adaptive_fig6': 'fig6.yaml'}
TOPICS = ['imu/data', 'wheels/state', 'wheels/voltage_cmd', 'attitude/reference',
          'attitude/ground_truth', 'controller/voltage', 'controller/sliding_surface',
          'controller/inertia_estimate', 'controller/disturbance_estimate', '/clock']


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--out', default='src/testbed_bringup/test/data')
    ap.add_argument('--duration', type=float, default=8.0, help='simulated seconds')
    args = ap.parse_args(argv)
    for name, scenario in FIXTURES.items():
        sc = load_scenario(os.path.join(config_dir(), 'scenarios', scenario))
        sc.simulation.duration_s = args.duration
        sc.simulation.transient_s = min(sc.simulation.transient_s, args.duration / 2)
        path = os.path.join(args.out, f'{name}_bag')
        if os.path.exists(path):
            shutil.rmtree(path)
        res = run_graph(sc, record=False, progress=False, bag_path=path, bag_topics=TOPICS)
        size = sum(os.path.getsize(os.path.join(path, f)) for f in os.listdir(path))
        with open_bag(path) as bag:
            n = bag.message_count
        print(f'{path}: {n} messages, {size / 1024:.0f} KiB, {res.steps} periods, RMS after '
              f'{sc.simulation.transient_s:g} s: ' + ', '.join(
                  f'{a} {m["rms_after_transient_deg"]:.4f} deg'
                  for a, m in res.metrics['axes'].items()))
        if size >= 1_000_000:
            print(f'error: {path} is {size} bytes, over 1 MB', file=sys.stderr)
            return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
