"""``testbed-replay``: feed a bag's controller inputs through the controller core (no DDS) and
compare the commands with the recorded ones (:mod:`.bags.replay`).

    testbed-replay BAG [--params FILE] [-p NAME:=VALUE ...] [--tolerance V] [--namespace NS]

Exit code 0 when every recorded command is reproduced within the tolerance, 1 when not, 2 on a
bag or parameter error.
"""
import argparse
import sys

import yaml

from testbed_common.validation import ConfigError
from .bags.reader import BagError, open_bag
from .bags.replay import replay
from .node_parameters_from_scenario import read_params_file


def _override(text):
    if ':=' not in text:
        raise argparse.ArgumentTypeError(f'{text!r}: expected NAME:=VALUE')
    name, value = text.split(':=', 1)
    return name.strip(), yaml.safe_load(value)


def main(argv=None):
    """Entry point."""
    ap = argparse.ArgumentParser(prog='testbed-replay', description=__doc__.split('\n')[0])
    ap.add_argument('bag')
    ap.add_argument('--params', help="controller parameter file (default: the bag's own)")
    ap.add_argument('-p', '--param', type=_override, action='append', default=[],
                    metavar='NAME:=VALUE', help='change a controller parameter')
    ap.add_argument('--tolerance', type=float, default=1e-9, help='V (default 1e-9)')
    ap.add_argument('--namespace', default='')
    args = ap.parse_args(argv)
    try:
        with open_bag(args.bag) as bag:
            params = (read_params_file(args.params, 'attitude_controller') if args.params
                      else None)
            res = replay(bag, params, dict(args.param), args.namespace, args.tolerance)
    except (BagError, ConfigError, OSError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    print(f'{args.bag}: {res.summary()}')
    for topic, n in sorted(res.rejected.items()):
        print(f"  {topic}: {n} messages rejected by the controller's input checks")
    print('reproduced' if res.ok else 'NOT reproduced')
    return 0 if res.ok else 1


if __name__ == '__main__':
    sys.exit(main())
