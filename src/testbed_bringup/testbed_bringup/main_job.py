"""``testbed-main``: the project's main job.

Starts the ROS 2 graph - the simulated-plant node and the controller node of the graph
description (testbed_bringup.graph) as separate processes over DDS, in lockstep - on the
paper's Fig. 6 conditions (adaptive-sliding, J_hat(0) = 10 J, harmonic disturbance, both
estimators; config/scenarios/fig6_gy80.yaml, tuned for sensor noise) with the GY-80 sensor
model (noise, bias, quantisation) and encoder quantisation on, and prints the same metrics
table as the scenario command, the JSON and the path of its plots.

    testbed-main [--scenario FILE] [--ideal-sensors] [--out DIR]
"""
import argparse
import json
import os
import shutil
import sys

from testbed_common.config_files import config_dir
from testbed_common.validation import ConfigError
from .run_on_graph import GraphError, run_graph
from .report import table
from .scenario_cli import result_record
from .scenario_config import load_scenario


#: What the default bag directory holds (rosbags names the storage file after the directory).
DEFAULT_BAG_FILES = {'metadata.yaml', 'bag.mcap', 'bag.db3'}


def main(argv=None):
    """Entry point."""
    ap = argparse.ArgumentParser(prog='testbed-main', description=__doc__.split('\n')[0])
    ap.add_argument('--scenario',
                    default=os.path.join(config_dir(), 'scenarios', 'fig6_gy80.yaml'),
                    help='scenario file (default: config/scenarios/fig6_gy80.yaml)')
    ap.add_argument('--ideal-sensors', action='store_true',
                    help='perfect measurements instead of the GY-80 and encoder models')
    ap.add_argument('--seed', type=int, default=1, help='seed of the sensor noise')
    ap.add_argument('--estimator', action='store_true',
                    help='estimate the attitude from the raw GY-80 topics (MEKF node) instead '
                         'of taking imu/data from the simulator')
    ap.add_argument('--out', default='out/main', help='output folder')
    ap.add_argument('--no-plots', action='store_true')
    ap.add_argument('--bag', metavar='DIR',
                    help='the rosbag2 bag the run is recorded into (default: OUT/bag, replaced '
                         'if it is the bag of an earlier run); play it with testbed-play or, on '
                         'the lab PC, ros2 bag play DIR; evaluate it with testbed-evaluate DIR')
    ap.add_argument('--bag-storage', choices=('mcap', 'sqlite3'), default='mcap')
    ap.add_argument('--no-bag', action='store_true', help='do not record a bag')
    args = ap.parse_args(argv)
    try:
        sc = load_scenario(args.scenario)
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    os.makedirs(args.out, exist_ok=True)
    bag = None if args.no_bag else (args.bag or os.path.join(args.out, 'bag'))
    if bag and os.path.exists(bag):
        if args.bag is None and set(os.listdir(bag)) <= DEFAULT_BAG_FILES:
            shutil.rmtree(bag)             # the default bag of an earlier (or an aborted) run
        else:
            print(f'error: {bag} exists already (a bag is never overwritten: choose another '
                  f'--bag)', file=sys.stderr)
            return 2
    noise = not args.ideal_sensors
    print(f'[graph] {sc.name}: {sc.description}; plant and controller nodes over DDS, '
          f'lockstep, {"GY-80 and encoder models" if noise else "ideal sensors"}'
          f'{", MEKF estimator node" if args.estimator else ""}',
          file=sys.stderr, flush=True)
    try:
        res = run_graph(sc, workdir=os.path.join(args.out, 'logs'), noise=noise,
                        seed=args.seed, record=not args.no_plots, estimator=args.estimator,
                        bag_path=bag, bag_storage=args.bag_storage)
    except (GraphError, ConfigError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    rec = result_record(sc, res)
    rec['sensors'] = 'gy80' if noise else 'ideal'
    if not args.no_plots:
        from .plots import plot_run
        rec['plot'] = plot_run(res, os.path.join(args.out, f'{sc.name}_graph.png'),
                               title=f'{sc.name} on the ROS graph: {sc.description}',
                               e_max_V=sc.plant.e_max)
    path = os.path.join(args.out, 'results.json')
    with open(path, 'w', encoding='utf-8') as f:
        json.dump([rec], f, indent=2)
    print(table([(f'{sc.name} (graph)', res.metrics)]))
    print(f'\n{res.steps} periods over DDS in {res.wall_s:.1f} s wall, '
          f'{sc.simulation.duration_s / res.wall_s:.1f}x real time')
    print(f'JSON: {path}' + ('' if args.no_plots else f'\nplots: {rec["plot"]}')
          + (f'\nbag: {bag}' if bag else ''))
    return 0 if res.metrics['finite'] else 1


if __name__ == '__main__':
    sys.exit(main())
