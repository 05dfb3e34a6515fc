"""``testbed-scenario``: run scenario files in process, print the table, write JSON and plots.

    testbed-scenario config/scenarios/fig6.yaml [more.yaml ...] --out out/scenarios

Every file is validated before any runs (a bad file stops the command with a message naming the
file, the key and the rule). Progress goes to stderr, the table to stdout.
"""
import argparse
import json
import os
import sys

from testbed_common.validation import ConfigError
from .report import table
from testbed_bringup.run_in_process import run_scenario
from .scenario_config import load_scenario


def result_record(scenario, result):
    """JSON-ready summary of one run."""
    return {'name': scenario.name, 'description': scenario.description,
            'source': scenario.source, 'controller': scenario.controller.type,
            'duration_s': scenario.simulation.duration_s,
            'control_rate_hz': scenario.simulation.control_rate_hz,
            'substeps': scenario.simulation.substeps, 'metrics': result.metrics,
            'wall_s': result.wall_s, 'steps_per_s': result.steps_per_s,
            'real_time_factor': scenario.simulation.duration_s / result.wall_s}


def main(argv=None):
    """Entry point."""
    ap = argparse.ArgumentParser(prog='testbed-scenario', description=__doc__.split('\n')[0])
    ap.add_argument('files', nargs='+', help='scenario YAML files')
    ap.add_argument('--out', default='out/scenarios', help='output folder (JSON, PNG)')
    ap.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    args = ap.parse_args(argv)
    try:
        scenarios = [load_scenario(f) for f in args.files]
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    os.makedirs(args.out, exist_ok=True)
    records, rows = [], []
    for i, sc in enumerate(scenarios, 1):
        print(f'[{i}/{len(scenarios)}] {sc.name}: {sc.description} ...', file=sys.stderr,
              flush=True)
        res = run_scenario(sc, record=not args.no_plots)
        rec = result_record(sc, res)
        if not args.no_plots:
            from .plots import plot_run
            rec['plot'] = plot_run(res, os.path.join(args.out, f'{sc.name}.png'),
                                   title=f'{sc.name}: {sc.description}', e_max_V=sc.plant.e_max)
        records.append(rec)
        rows.append((sc.name, res.metrics))
        print(f'[{i}/{len(scenarios)}] {sc.name}: done, {res.wall_s:.2f} s wall, '
              f'{rec["real_time_factor"]:.0f}x real time', file=sys.stderr, flush=True)
    path = os.path.join(args.out, 'results.json')
    with open(path, 'w', encoding='utf-8') as f:
        json.dump(records, f, indent=2)
    print(table(rows))
    print(f'\nJSON: {path}' + ('' if args.no_plots else f'\nplots: {args.out}/<scenario>.png'))
    return 0 if all(r['metrics']['finite'] for r in records) else 1


if __name__ == '__main__':
    sys.exit(main())
