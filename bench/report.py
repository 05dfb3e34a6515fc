"""The speed targets of bench/: one record per target and the table they print in.

Every benchmark script builds :class:`Target` records (the figure, the baseline measured in the
same run and what it is, the rule, pass or fail) and hands them to a :class:`Report`. The
report prints the script's part of the table and the failed targets (figure and baseline), and
``finish()`` gives the script's exit status: 1 when a target fails. When the environment
variable ``BENCH_RESULTS`` names a file (``bench/run_all.py`` sets it), the records are also
written there as JSON after each target, so a crash later in the script keeps what was
measured. ``run_all.py`` collects those files into one table and ``out/bench/results.json``.

A rule is ``figure OP limit`` or, with ``over_baseline``, ``figure - baseline OP limit``
(OP one of <=, <, >=, >). A record without a rule is a figure with its baseline but no stated
target (``info``): it is in the table and never fails the run.
"""
import dataclasses
import importlib
import json
import math
import operator
import os
import sys
import traceback

ENV = 'BENCH_RESULTS'
OPS = {'<=': operator.le, '<': operator.lt, '>=': operator.ge, '>': operator.gt}
PASS, FAIL, INFO, ERROR = 'pass', 'FAIL', 'info', 'ERROR'

# The targets each script reports (run_all.py names those a crashed script did not reach).
EXPECTED = {
    'bench_graph': ('graph.latency', 'graph.jitter_400hz', 'graph.lockstep_fig6'),
    'bench_bags': ('bags.replay', 'bags.player_lateness', 'bags.player_timing'),
    'bench_scenario': ('scenario.fig6_in_process',),
    'bench_sensor_link': ('sensor_link.parsing', 'sensor_link.latency'),
    'bench_estimator': ('estimator.mekf_update',),
}


@dataclasses.dataclass
class Target:
    """One speed target (or, without ``rule``, one figure with its baseline)."""

    name: str                    # 'graph.latency'
    title: str                   # what the figure is
    figure: float                # None or nan: not measured (a target then fails)
    unit: str                    # 'ms', '%', 'x real time', 'frames/s', 'us', ...
    baseline: float = None       # the same measurement on the baseline, same run
    baseline_what: str = ''      # what the baseline is, or why there is none
    rule: str = None             # '<= 0.3' (OP limit, in ``unit``); None: no stated target
    over_baseline: bool = False  # the rule applies to figure - baseline
    source: str = ''             # where the target is stated
    note: str = ''               # anything the reader must know about this figure
    details: dict = dataclasses.field(default_factory=dict)   # more figures, JSON-able

    def __post_init__(self):
        if self.rule is not None:
            op, limit = self.rule.split()
            if op not in OPS:
                raise ValueError(f'{self.name}: rule {self.rule!r}: operator not in {list(OPS)}')
            float(limit)

    @property
    def required(self):
        if self.rule is None:
            return 'none stated'
        lhs = 'figure - baseline' if self.over_baseline else 'figure'
        return f'{lhs} {self.rule} {self.unit}'

    @property
    def ratio(self):
        if not (finite(self.figure) and finite(self.baseline)) or self.baseline == 0:
            return None
        return self.figure / self.baseline

    @property
    def why_not_judged(self):
        if not finite(self.figure):
            return 'the figure was not measured'
        if self.over_baseline and not finite(self.baseline):
            return 'the rule needs the baseline, which was not measured'
        return ''

    @property
    def status(self):
        if self.rule is None:
            return INFO
        if self.why_not_judged:
            return FAIL
        op, limit = self.rule.split()
        value = self.figure - self.baseline if self.over_baseline else self.figure
        return PASS if OPS[op](value, float(limit)) else FAIL

    def as_dict(self):
        d = dataclasses.asdict(self)
        for key in ('figure', 'baseline'):
            d[key] = d[key] if finite(d[key]) else None
        d.update(required=self.required, ratio=self.ratio, status=self.status)
        if self.why_not_judged and self.rule is not None:
            d['note'] = '; '.join(x for x in (self.why_not_judged, self.note) if x)
        return d


def finite(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def num(x):
    """A figure, 3-4 significant digits."""
    if not finite(x):
        return '-'
    a = abs(x)
    if a >= 1000:
        return f'{x:,.0f}'
    if a >= 100:
        return f'{x:.0f}'
    if a >= 10:
        return f'{x:.1f}'
    if a >= 0.01 or a == 0:
        return f'{x:.3f}'.rstrip('0').rstrip('.') if a < 1 else f'{x:.2f}'
    return f'{x:.2g}'


def with_unit(x, unit):
    return '-' if not finite(x) else f'{num(x)} {unit}'


def failure_line(d):
    """Why a target (a dict of :meth:`Target.as_dict` or a run_all error row) failed."""
    if d['status'] == ERROR:
        return f'{d["name"]}: {d.get("note", "")}'
    base = (f'baseline {with_unit(d["baseline"], d["unit"])} ({d["baseline_what"]})'
            if finite(d['baseline']) else f'no baseline ({d["baseline_what"] or "none"})')
    why = f' - {d["note"]}' if d.get('note') else ''
    return (f'{d["name"]}: figure {with_unit(d["figure"], d["unit"])}, {base}; '
            f'required {d["required"]}{why}')


def table(rows):
    """The text table of target dicts (Target.as_dict, or run_all's error rows)."""
    head = ('target', 'figure', 'baseline, same run (what)', 'ratio', 'required', 'result')
    lines = []
    for d in rows:
        if d['status'] == ERROR:
            base = '-'
        elif finite(d.get('baseline')):
            base = f'{with_unit(d["baseline"], d["unit"])} ({d["baseline_what"]})'
        else:
            base = f'absent: {d["baseline_what"]}' if d.get('baseline_what') else 'absent'
        ratio = f'{d["ratio"]:.2f}' if finite(d.get('ratio')) else '-'
        lines.append((d['name'], with_unit(d.get('figure'), d.get('unit', '')), base, ratio,
                      d.get('required', ''), d['status']))
    widths = [max(len(r[i]) for r in [head] + lines) for i in range(len(head))]
    fmt = '  '.join(f'{{:{w}s}}' for w in widths)
    out = [fmt.format(*head), fmt.format(*('-' * w for w in widths))]
    out += [fmt.format(*r) for r in lines]
    return '\n'.join(x.rstrip() for x in out)


class Report:
    """The targets of one benchmark script."""

    def __init__(self, script, quick=False):
        self.script = os.path.splitext(os.path.basename(script))[0]
        self.quick = quick
        self.targets = []
        self.errors = []
        self.path = os.environ.get(ENV)
        self._write()

    def add(self, target):
        self.targets.append(target)
        d = target.as_dict()
        print(f'   -> {d["name"]}: {with_unit(d["figure"], d["unit"])}, required '
              f'{d["required"]}: {d["status"]}', flush=True)
        self._write()
        return target

    def attempt(self, names, measure):
        """Run ``measure()`` (a Target or a list of them) and add what it gives; when it raises,
        print the traceback and add an ERROR row for each of ``names`` (a name or a tuple), so
        that the script goes on with its other sections."""
        try:
            got = measure()
        except Exception as exc:                     # a crash of one section, reported
            traceback.print_exc()
            why = f'not measured: {type(exc).__name__}: {exc}'.splitlines()[0]
            for name in (names,) if isinstance(names, str) else names:
                self.errors.append({'name': name, 'title': '', 'figure': None, 'unit': '',
                                    'baseline': None, 'baseline_what': '', 'required': '',
                                    'ratio': None, 'status': ERROR, 'note': why})
                print(f'   -> {name}: {why}', flush=True)
            self._write()
            return None
        for target in got if isinstance(got, list) else [got]:
            self.add(target)
        return got

    def rows(self):
        return [t.as_dict() for t in self.targets] + self.errors

    def _write(self):
        if not self.path:
            return
        data = {'script': self.script, 'argv': sys.argv[1:], 'quick': self.quick,
                'targets': self.rows()}
        tmp = self.path + '.tmp'
        with open(tmp, 'w') as f:
            json.dump(data, f, indent=1)
        os.replace(tmp, self.path)

    def finish(self):
        """Print this script's part of the table and its failures; the exit status."""
        rows = self.rows()
        print(f'\n{self.script}: targets{" (quick run)" if self.quick else ""}')
        print(table(rows) if rows else '   (none)')
        failed = [d for d in rows if d['status'] in (FAIL, ERROR)]
        for d in failed:
            print(f'FAILED {failure_line(d)}')
        sys.stdout.flush()
        return 1 if failed else 0


def need(module, what, install):
    """Import ``module`` or exit naming what to install (``install``: the command)."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        script = os.path.basename(sys.argv[0])
        msg = (f'{script} cannot run: it needs {what} (Python module {module!r}: {exc}). '
               f'Install it with: {install}')
        print(msg, file=sys.stderr)
        raise SystemExit(3)


def pip(requirement):
    """The install command of a pinned requirement (as requirements.txt pins it)."""
    return f'.venv/bin/python -m pip install {requirement}  (or make venv)'
