"""Run every benchmark of bench/ and print one table of the speed targets (``make bench``).

    .venv/bin/python bench/run_all.py [--only graph,bags] [--quick] [--out out/bench]

Each ``bench/bench_*.py`` runs in its own process (one crash does not hide the others) with
``BENCH_RESULTS`` naming the file its targets go to (bench/report.py). Their own output passes
through. At the end: one table (target, figure, baseline measured in the same run and what it
is, ratio figure / baseline, the rule, pass / FAIL / info / ERROR) and ``OUT/results.json``
(the records, with their details, the scripts' exit status and the machine: cores, Python,
date, git commit, load). The exit status is 1 when a target fails or a script fails (ERROR),
and every such target is named with its figure and baseline.

``--readme README.md`` also writes the table, in Markdown with the run's facts (date, commit,
cores, load), between the lines ``<!-- bench:results begin -->`` and
``<!-- bench:results end -->`` of that file (``make bench`` does): every measured figure the
README shows comes from one run of this command. A quick run never writes the README.

``--quick`` passes ``--quick`` to the scripts (shorter runs: the figures are then only a check
of the mechanics, and the JSON says so). ``--args graph='--sections 1'`` passes more options
to one script.
"""
import argparse
import collections
import datetime
import glob
import json
import os
import platform
import shlex
import signal
import subprocess
import sys
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, HERE)
import report  # noqa: E402

# Scripts that take --quick (every one but bench_sabertooth, which is short anyway).
NO_QUICK = {'bench_sabertooth'}


def scripts(only):
    found = {os.path.splitext(os.path.basename(p))[0][len('bench_'):]: p
             for p in sorted(glob.glob(os.path.join(HERE, 'bench_*.py')))}
    if not only:
        return found
    wanted = [x.strip().removeprefix('bench_').removesuffix('.py') for x in only.split(',')]
    unknown = [w for w in wanted if w not in found]
    if unknown:
        raise SystemExit(f'--only: no bench/bench_{unknown[0]}.py (there are: '
                         f'{", ".join(found)})')
    return {w: found[w] for w in wanted}


def pump(stream, out, tail):
    """Copy a child's stream to ours line by line, keeping the last lines."""
    for line in iter(stream.readline, ''):
        out.write(line)
        out.flush()
        tail.append(line.rstrip('\n'))
    stream.close()


def run_script(path, args, timeout_s):
    """(exit status, the JSON it wrote or None, the last lines of its output, seconds)."""
    with tempfile.NamedTemporaryFile(prefix='bench_', suffix='.json', delete=False) as f:
        results = f.name
    os.unlink(results)
    env = dict(os.environ, **{report.ENV: results, 'PYTHONUNBUFFERED': '1'})
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, path, *args], cwd=REPO, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)         # its own group: killed whole
    tail = collections.deque(maxlen=12)
    pumps = [threading.Thread(target=pump, args=(proc.stdout, sys.stdout, tail), daemon=True),
             threading.Thread(target=pump, args=(proc.stderr, sys.stderr, tail), daemon=True)]
    for t in pumps:
        t.start()
    timed_out = False
    try:
        code = proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        timed_out = True
        os.killpg(proc.pid, signal.SIGINT)
        try:
            code = proc.wait(15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            code = proc.wait()
    except KeyboardInterrupt:
        os.killpg(proc.pid, signal.SIGKILL)
        raise
    for t in pumps:
        t.join(5)
    data = None
    if os.path.exists(results):
        with open(results) as f:
            data = json.load(f)
        os.unlink(results)
    if timed_out:
        tail.append(f'timed out after {timeout_s:g} s: stopped')
    return code, data, list(tail), time.perf_counter() - t0


def error_row(name, why):
    return {'name': name, 'title': '', 'figure': None, 'unit': '', 'baseline': None,
            'baseline_what': '', 'required': '', 'ratio': None, 'status': report.ERROR,
            'note': why}


def last_words(tail):
    """The most telling line of a failed script's output (its error, usually last)."""
    lines = [x.strip() for x in tail if x.strip()]
    return lines[-1] if lines else 'no output'


def collect(name, code, data, tail):
    """The rows of one script: its targets, and ERROR rows for what it did not deliver."""
    script = f'bench_{name}'
    rows = list(data['targets']) if data else []
    if code == 0:
        return rows
    failed = any(r['status'] in (report.FAIL, report.ERROR) for r in rows)
    why = f'{script}.py exited with status {code}: {last_words(tail)}'
    if code == 3 and not rows:              # report.need(): a missing tool, named
        why = last_words(tail)
    got = {r['name'] for r in rows}
    missing = [t for t in report.EXPECTED.get(script, ()) if t not in got]
    rows += [error_row(t, f'not measured: {why}') for t in missing]
    if not missing and not failed:          # e.g. a check after the figures, or no targets
        rows.append(error_row(script, why))
    return rows


def git(*args):
    try:
        return subprocess.run(['git', '-C', REPO, *args], capture_output=True, text=True,
                              timeout=30).stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        return ''


def machine():
    try:
        from importlib.metadata import version
        rclpy_version = version('ros-rclpy')
    except Exception:                                    # not fatal: a fact left out
        rclpy_version = None
    commit = git('rev-parse', 'HEAD')
    return {
        'date_utc': datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds'),
        'cores': os.cpu_count(),
        'cores_usable': len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity')
        else None,
        'python': platform.python_version(),
        'implementation': platform.python_implementation(),
        'platform': platform.platform(),
        'cpu': cpu_model(),
        'git_commit': commit or None,
        'git_dirty': bool(git('status', '--porcelain', '--untracked-files=no')) if commit
        else None,
        'rclpy': rclpy_version,
        'load_average_start': os.getloadavg()[0],
    }


def cpu_model():
    try:
        with open('/proc/cpuinfo') as f:
            for line in f:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or None


BEGIN = '<!-- bench:results begin -->'
END = '<!-- bench:results end -->'


def readme_block(rows, facts):
    """The Markdown written between the README's markers: the run's facts and the table."""
    dirty = ' (modified tree)' if facts.get('git_dirty') else ''
    judged = [r for r in rows if r['status'] in (report.PASS, report.FAIL)]
    return '\n'.join([
        f'`make bench` of {facts["date_utc"]}, commit `{(facts.get("git_commit") or "?")[:10]}`'
        f'{dirty}: {facts["cores"]} cores ({facts.get("cpu") or "cpu unknown"}), Python '
        f'{facts["python"]}, rclpy {facts.get("rclpy") or "?"}, load average '
        f'{facts["load_average_start"]:.1f} at the start and '
        f'{facts["load_average_end"]:.1f} at the end; '
        f'{sum(r["status"] == report.PASS for r in rows)} of {len(judged)} targets pass.',
        '',
        report.markdown_table(rows)])


def write_readme(path, rows, facts):
    """Replace the text between :data:`BEGIN` and :data:`END` of ``path``; SystemExit naming the
    file when the markers are missing or doubled.
    """
    with open(path) as f:
        text = f.read()
    if text.count(BEGIN) != 1 or text.count(END) != 1 or text.index(BEGIN) > text.index(END):
        raise SystemExit(f'{path}: needs one "{BEGIN}" line and one "{END}" line after it')
    head, rest = text.split(BEGIN)
    _, tail = rest.split(END)
    with open(path, 'w') as f:
        f.write(f'{head}{BEGIN}\n{readme_block(rows, facts)}\n{END}{tail}')


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--only', help='comma-separated scripts, e.g. graph,bags (bench_graph.py, '
                    'bench_bags.py)')
    ap.add_argument('--quick', action='store_true', help='shorter runs (a check, not figures)')
    ap.add_argument('--args', action='append', default=[], metavar="NAME='OPTIONS'",
                    help="more options for one script, e.g. graph='--sections 1'")
    ap.add_argument('--out', default=os.path.join('out', 'bench'),
                    help='directory of results.json (default out/bench)')
    ap.add_argument('--readme', metavar='FILE',
                    help='write the table between the bench:results markers of FILE')
    ap.add_argument('--timeout', type=float, default=1800.0,
                    help='seconds per script before it is stopped (default 1800)')
    args = ap.parse_args()
    todo = scripts(args.only)
    extra = {}
    for item in args.args:
        name, _, opts = item.partition('=')
        extra[name.removeprefix('bench_')] = shlex.split(opts)
    facts = machine()
    runs, rows = [], []
    t_start = time.perf_counter()
    for name, path in todo.items():
        script_args = (['--quick'] if args.quick and f'bench_{name}' not in NO_QUICK else [])
        script_args += extra.get(name, [])
        print(f'\n== bench/bench_{name}.py {" ".join(script_args)}'.rstrip(), flush=True)
        code, data, tail, secs = run_script(path, script_args, args.timeout)
        got = collect(name, code, data, tail)
        rows += got
        runs.append({'script': f'bench_{name}', 'args': script_args, 'exit_status': code,
                     'seconds': round(secs, 1), 'targets': [r['name'] for r in got]})
    facts['load_average_end'] = os.getloadavg()[0]
    facts['total_seconds'] = round(time.perf_counter() - t_start, 1)

    failed = [r for r in rows if r['status'] in (report.FAIL, report.ERROR)]
    judged = [r for r in rows if r['status'] in (report.PASS, report.FAIL)]
    os.makedirs(args.out, exist_ok=True)
    out_json = os.path.join(args.out, 'results.json')
    with open(out_json, 'w') as f:
        json.dump({'machine': facts, 'quick': args.quick, 'runs': runs, 'targets': rows,
                   'passed': not failed}, f, indent=1)
        f.write('\n')

    dirty = ' (modified tree)' if facts['git_dirty'] else ''
    print(f'\n== speed targets ({facts["cores"]} cores, Python {facts["python"]}, '
          f'{facts["date_utc"]}, commit {(facts["git_commit"] or "?")[:10]}{dirty}, load '
          f'{facts["load_average_start"]:.1f} -> {facts["load_average_end"]:.1f}'
          f'{", QUICK RUN" if args.quick else ""})')
    print(report.table(rows))
    notes = [r for r in rows if r.get('note') and r['status'] != report.ERROR]
    for r in notes:
        print(f'   note {r["name"]}: {r["note"]}')
    print(f'{sum(r["status"] == report.PASS for r in rows)} of {len(judged)} targets pass; '
          f'{sum(r["status"] == report.INFO for r in rows)} figures without a stated target '
          f'(info); written {out_json}')
    if args.readme and not args.quick:
        write_readme(args.readme, rows, facts)
        print(f'table written to {args.readme}')
    if failed:
        print(f'\n{len(failed)} failed:', file=sys.stderr)
        for r in failed:
            print(f'  {r["status"]} {report.failure_line(r)}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
