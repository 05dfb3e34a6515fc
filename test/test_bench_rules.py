"""The benchmarks' bookkeeping (bench/report.py), without running a benchmark: the rules of the
speed targets are written once (``report.RULES``) and docs/benchmarks.md lists exactly those;
a rule is judged as it reads; the median round is the median.
"""
import pathlib
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'bench'))
import report  # noqa: E402

DOC = REPO / 'docs' / 'benchmarks.md'


def doc_rows():
    """{target: rule text} of the table in docs/benchmarks.md."""
    rows = {}
    for line in DOC.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip('|').split('|')]
        if len(cells) == 5 and cells[0].startswith('`') and cells[0].endswith('`'):
            rows[cells[0].strip('`')] = cells[3]
    return rows


def unit_free(required):
    """'figure - baseline <= 0.3 ms' -> 'figure - baseline <= 0.3' (the doc names units)."""
    words = required.split()
    return ' '.join(words[:words.index(next(w for w in words if w in report.OPS)) + 2])


def test_docs_table_lists_every_rule_as_written_in_report():
    rows = doc_rows()
    assert sorted(rows) == sorted(report.RULES), (
        f'{DOC.name} lists {sorted(rows)}; bench/report.py RULES has {sorted(report.RULES)}')
    for name in report.RULES:
        required = report.Target(name, '', 1.0, 'u', baseline=1.0).required
        assert unit_free(rows[name]) == unit_free(required), (
            f'{DOC.name}, {name}: rule {rows[name]!r}, bench/report.py: {required!r}')


def test_every_expected_target_has_a_script():
    for script in report.EXPECTED:
        assert (REPO / 'bench' / f'{script}.py').exists(), script


@pytest.mark.parametrize('name,figure,baseline,status', [
    ('graph.latency', 3.3, 3.0, report.PASS),          # adds 0.3 ms: on the limit
    ('graph.latency', 3.31, 3.0, report.FAIL),
    ('graph.jitter_400hz', 37.8, 49.6, report.PASS),   # below the bare loop's floor
    ('graph.jitter_400hz', 12.9, 2.95, report.PASS),   # 9.95 % of the period over it
    ('graph.jitter_400hz', 13.0, 2.95, report.FAIL),
    ('bags.replay', 186.0, 137.0, report.PASS),        # 1.36x the baseline
    ('bags.replay', 160.0, 137.0, report.FAIL),        # 1.168x
    ('graph.lockstep_fig6', 9.9, 1.0, report.FAIL),
    ('estimator.mekf_update', 100.0, 500.0, report.PASS),
])
def test_rules_are_judged_as_they_read(name, figure, baseline, status):
    assert report.Target(name, '', figure, 'u', baseline=baseline).status == status


def test_a_relative_rule_without_its_baseline_fails_and_says_why():
    t = report.Target('bags.replay', '', 186.0, 'x', baseline=None)
    assert t.status == report.FAIL
    assert 'baseline' in t.why_not_judged


def test_a_script_cannot_restate_a_rule_of_its_own():
    with pytest.raises(ValueError, match='RULES'):
        report.Target('bags.replay', '', 186.0, 'x', baseline=137.0, rule='>= 100')


def test_median_round_is_neither_the_best_nor_the_worst():
    # excess per round 1, 5, 100 (a burst in round 3): the median is round 2
    assert report.median_round([2.0, 6.0, 101.0], [1.0, 1.0, 1.0]) == 1
    # even: the worse of the two middle ones
    assert report.median_round([1.0, 2.0, 3.0, 4.0], [0.0] * 4) == 2
    assert report.median_round([1.0, 2.0, 3.0, 4.0], [0.0] * 4, smaller_is_better=False) == 1
    with pytest.raises(ValueError):
        report.median_round([1.0], [])


def _row(name, status, figure=1.5, baseline=1.0, note=''):
    return {'name': name, 'title': 'a | b', 'figure': figure, 'unit': 'ms', 'baseline': baseline,
            'baseline_what': 'echo', 'required': 'figure - baseline <= 1 ms', 'ratio': 1.5,
            'status': status, 'note': note}


FACTS = {'date_utc': '2026-01-01T00:00:00+00:00', 'git_commit': '0123456789abcdef',
         'git_dirty': False, 'cores': 2, 'cpu': 'x', 'python': '3.11', 'rclpy': '7.1.6',
         'load_average_start': 0.5, 'load_average_end': 1.25}


def test_the_readme_table_is_written_between_its_markers(tmp_path):
    import run_all
    readme = tmp_path / 'README.md'
    readme.write_text(f'# t\nbefore\n{run_all.BEGIN}\nold table 9.9 ms\n{run_all.END}\nafter\n')
    rows = [_row('graph.latency', report.PASS),
            _row('bags.replay', report.ERROR, None, None, 'not measured: boom')]
    run_all.write_readme(str(readme), rows, FACTS)
    text = readme.read_text()
    head, rest = text.split(run_all.BEGIN)
    block, tail = rest.split(run_all.END)
    assert head == '# t\nbefore\n' and tail == '\nafter\n' and 'old table' not in text
    lines = block.strip().splitlines()
    assert 'commit `0123456789`' in lines[0] and '1 of 1 targets pass' in lines[0]
    table = [ln for ln in lines if ln.startswith('| `')]
    assert len(table) == 2
    cells = [c.strip() for c in table[0].strip('|').split(' | ')]
    assert cells == ['`graph.latency`', 'a \\| b', '1.50 ms', '1.00 ms (echo)', '1.50',
                     'figure - baseline <= 1 ms', 'pass'], cells
    assert 'ERROR: not measured: boom' in table[1]
    # written twice: the same block again, not two blocks
    run_all.write_readme(str(readme), rows, FACTS)
    assert readme.read_text() == text


def test_the_readme_writer_refuses_a_file_without_its_markers(tmp_path):
    import run_all
    readme = tmp_path / 'README.md'
    readme.write_text(f'# t\n{run_all.END}\n{run_all.BEGIN}\n')
    with pytest.raises(SystemExit, match='needs one'):
        run_all.write_readme(str(readme), [], FACTS)
