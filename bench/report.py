"""The speed targets of bench/: one record per target and the table they print in.

Every benchmark script builds :class:`Target` records (the figure, the baseline measured in the
same run and what it is, the rule, pass or fail) and hands them to a :class:`Report`. The
report prints the script's part of the table and the failed targets (figure and baseline), and
``finish()`` gives the script's exit status: 1 when a target fails. When the environment
variable ``BENCH_RESULTS`` names a file (``bench/run_all.py`` sets it), the records are also
written there as JSON after each target, so a crash later in the script keeps what was
measured. ``run_all.py`` collects those files into one table and ``out/bench/results.json``.

A rule is ``figure OP limit``, or with ``over_baseline`` ``figure - baseline OP limit``, or with
``per_baseline`` ``figure / baseline OP limit`` (OP one of <=, <, >=, >). A record without a
rule is a figure with its baseline but no stated target (``info``): it is in the table and
never fails the run.

On a shared virtual machine the timer floor and the CPU steal come in bursts, so a figure that
is measured in several interleaved rounds, each round with its own baseline, is judged on the
median round (:func:`median_round`), not on the luckiest or the unluckiest one; every round's
figures go to the details.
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

# Every speed target: its rule, written here once (the scripts measure, docs/benchmarks.md
# explains, and a test checks that its table lists these rules). basis: 'figure' (figure OP
# limit), 'excess' (figure - baseline OP limit) or 'ratio' (figure / baseline OP limit).
RULES = {
    'graph.latency': ('excess', '<= 0.3', 'the controller adds at most 0.3 ms at p99 to the '
                      'imu/data -> command path'),
    'graph.jitter_400hz': ('excess', '<= 10', 'a 400 Hz timer within 10 % of the period at p99 '
                           '(judged over the bare loop, the floor no code can beat)'),
    'graph.lockstep_fig6': ('figure', '>= 10', 'the lockstep Fig. 6 run over DDS at least 10x '
                            'faster than real time'),
    'bags.replay': ('ratio', '>= 1.17', 'the replay harness at least 1.17x the generic '
                    'decoding (200x real time, restated over its baseline)'),
    'bags.player_lateness': ('excess', '<= 1', 'the player within 1 ms of each due time at p99'),
    'bags.player_timing': ('excess', '<= 1', 'the recorded timing kept within 1 ms at p99 at '
                           'another process'),
    'scenario.fig6_in_process': ('figure', '>= 100', '100 s of Fig. 6 in at most 1 s of wall '
                                 'time'),
    'sensor_link.parsing': ('figure', '>= 50000', 'the frame parser keeps up with 50000 '
                            'frames/s'),
    'sensor_link.latency': ('excess', '<= 1', 'serial byte to wheels/state within 1 ms at p99 '
                            '(restated over a ROS-only hop)'),
    'estimator.mekf_update': ('figure', '<= 100', 'one MEKF update within 100 us'),
    'flood.command_period': ('excess', '<= 10', 'under a 10 kHz input flood the command period '
                             'stays within 10 % at p99 (judged over the 100 Hz baseline of the '
                             'same round pair)'),
    'flood.memory_growth': ('figure', '<= 5', 'the flood adds no memory'),
    'flood.newest_sample': ('figure', '<= 10', 'under the flood the controller acts on the '
                            'newest sample'),
    'flood.armed': ('figure', '>= 100', 'under the flood the controller keeps controlling, '
                    "or says 'input flood' and sends 0 V"),
}
BASES = ('figure', 'excess', 'ratio')

# The targets each script reports (run_all.py names those a crashed script did not reach).
EXPECTED = {}
for _name in RULES:
    EXPECTED.setdefault('bench_' + _name.split('.')[0], []).append(_name)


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
    per_baseline: bool = False   # the rule applies to figure / baseline (a pure number)
    source: str = ''             # where the target is stated
    note: str = ''               # anything the reader must know about this figure
    details: dict = dataclasses.field(default_factory=dict)   # more figures, JSON-able

    def __post_init__(self):
        if self.name in RULES:
            if self.rule is not None or self.over_baseline or self.per_baseline:
                raise ValueError(f"{self.name}: its rule is report.RULES's, not the caller's")
            basis, self.rule, origin = RULES[self.name]
            if basis not in BASES:
                raise ValueError(f'{self.name}: basis {basis!r} not in {BASES}')
            self.over_baseline, self.per_baseline = basis == 'excess', basis == 'ratio'
            self.source = '; '.join(x for x in (self.source, origin) if x)
        if self.rule is not None:
            op, limit = self.rule.split()
            if op not in OPS:
                raise ValueError(f'{self.name}: rule {self.rule!r}: operator not in {list(OPS)}')
            float(limit)
        if self.over_baseline and self.per_baseline:
            raise ValueError(f'{self.name}: a rule on figure - baseline or on figure / '
                             'baseline, not both')

    @property
    def required(self):
        if self.rule is None:
            return 'none stated'
        if self.per_baseline:
            return f'figure / baseline {self.rule}'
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
        if (self.over_baseline or self.per_baseline) and not finite(self.baseline):
            return 'the rule needs the baseline, which was not measured'
        if self.per_baseline and self.baseline == 0:
            return 'the rule divides by the baseline, which is 0'
        return ''

    @property
    def status(self):
        if self.rule is None:
            return INFO
        if self.why_not_judged:
            return FAIL
        op, limit = self.rule.split()
        value = (self.figure - self.baseline if self.over_baseline
                 else self.figure / self.baseline if self.per_baseline else self.figure)
        return PASS if OPS[op](value, float(limit)) else FAIL

    def as_dict(self):
        d = dataclasses.asdict(self)
        for key in ('figure', 'baseline'):
            d[key] = d[key] if finite(d[key]) else None
        d.update(required=self.required, ratio=self.ratio, status=self.status)
        if self.why_not_judged and self.rule is not None:
            d['note'] = '; '.join(x for x in (self.why_not_judged, self.note) if x)
        return d


def median_round(figures, baselines, per_baseline=False, smaller_is_better=True):
    """The index of the median round: the one whose figure - baseline (figure / baseline with
    ``per_baseline``) is the median of the rounds'. Of an even number of rounds, the worse of
    the two middle ones (the larger value when ``smaller_is_better``, else the smaller).
    """
    if not figures or len(figures) != len(baselines):
        raise ValueError('median_round: one baseline per round, at least one round')
    rel = [(f / b if per_baseline else f - b) for f, b in zip(figures, baselines)]
    order = sorted(range(len(rel)), key=lambda i: rel[i], reverse=not smaller_is_better)
    return order[len(order) // 2]


def cpu_times():
    """The machine's CPU time counters (``/proc/stat``, all CPUs, clock ticks), or None where
    there is no such file.
    """
    try:
        with open('/proc/stat') as f:
            return [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None


def steal_percent(since):
    """The share of the CPU time since ``since`` (a :func:`cpu_times`) that the hypervisor
    gave to other guests (the 8th counter, steal), %; nan where unknown. On a shared virtual
    machine a burst of steal explains a burst of timer jitter.
    """
    now = cpu_times()
    if not since or not now or len(now) < 8:
        return float('nan')
    d = [b - a for a, b in zip(since, now)]
    total = sum(d[:8])          # guest time is counted in user time already
    return 100.0 * d[7] / total if total > 0 else float('nan')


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


def markdown_table(rows):
    """The same table as :func:`table`, in Markdown (README's "Measured figures")."""
    head = ('target', 'what', 'figure', 'baseline, same run (what)', 'ratio', 'required',
            'result')

    def cell(text):
        return str(text).replace('|', '\\|').replace('\n', ' ')
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for d in rows:
        if d['status'] == ERROR:
            base = '-'
        elif finite(d.get('baseline')):
            base = f'{with_unit(d["baseline"], d["unit"])} ({d["baseline_what"]})'
        else:
            base = f'absent: {d["baseline_what"]}' if d.get('baseline_what') else 'absent'
        ratio = f'{d["ratio"]:.2f}' if finite(d.get('ratio')) else '-'
        status = d['status'] if d['status'] != ERROR else f'ERROR: {d.get("note", "")}'
        lines.append('| ' + ' | '.join(cell(x) for x in (
            f'`{d["name"]}`', d.get('title', ''), with_unit(d.get('figure'), d.get('unit', '')),
            base, ratio, d.get('required', '') or '-', status)) + ' |')
    return '\n'.join(lines)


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
        that the script goes on with its other sections.
        """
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
