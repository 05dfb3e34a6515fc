"""``testbed-evaluate``: the metrics table and plots of recorded runs (rosbag2 bags), the same
as the scenario command's, and several bags side by side as in the paper's Table 1.

    testbed-evaluate BAG [BAG ...] [--out DIR] [--no-plots] [--attitude auto|truth|imu]
                     [--period S] [--transient S] [--e-max V] [--partial]
"""
import argparse
import json
import os
import sys

from .bags.evaluate import evaluate
from .bags.reader import BagError, open_bag
from .report import table, table1


def main(argv=None):
    """Entry point."""
    ap = argparse.ArgumentParser(prog='testbed-evaluate', description=__doc__.split('\n')[0])
    ap.add_argument('bags', nargs='+', help='bag directories or .mcap / .db3 files')
    ap.add_argument('--out', default='out/evaluate', help='output folder (JSON, PNG)')
    ap.add_argument('--no-plots', action='store_true')
    ap.add_argument('--attitude', choices=('auto', 'truth', 'imu'), default='auto',
                    help='attitude from the ground truth (simulator) or imu/data (hardware); '
                         'auto: the truth when the bag has it')
    ap.add_argument('--period', type=float, help='control period, s (default: recorded)')
    ap.add_argument('--transient', type=float, help='transient, s (default: recorded, or 20)')
    ap.add_argument('--e-max', type=float, help='voltage limit, V (default: recorded)')
    ap.add_argument('--partial', action='store_true',
                    help='evaluate what a damaged bag still holds (the damage is reported)')
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    rows, records = [], []
    for path in args.bags:
        try:
            with open_bag(path) as bag:
                res = evaluate(bag, args.period, args.transient, args.e_max, args.attitude,
                               record=not args.no_plots, partial_ok=args.partial)
        except BagError as exc:
            print(f'error: {exc}', file=sys.stderr)
            return 2
        for p in res.metrics['bag']['problems']:
            print(f'warning: {path}: {p}', file=sys.stderr)
        label = f'{res.name} ({os.path.basename(os.path.normpath(path))})'
        rec = {'bag': path, 'scenario': res.name, 'metrics': res.metrics}
        if not args.no_plots:
            from .plots import plot_run
            stem = os.path.basename(os.path.normpath(path)).replace('.', '_')
            rec['plot'] = plot_run(res, os.path.join(args.out, f'{stem}.png'),
                                   title=f'{label}: from the bag',
                                   e_max_V=res.metrics['bag']['e_max_V'])
        rows.append((label, res.metrics))
        records.append(rec)
    out = os.path.join(args.out, 'results.json')
    with open(out, 'w', encoding='utf-8') as f:
        json.dump(records, f, indent=2)
    print(table(rows))
    if len(rows) > 1:
        print('\n' + table1(rows))
    print(f'\nJSON: {out}' + ('' if args.no_plots else f'\nplots: {args.out}/<bag>.png'))
    return 0 if all(r['metrics']['finite'] for r in records) else 1


if __name__ == '__main__':
    sys.exit(main())
