"""The suite's lint rules, written once: ROS 2 Jazzy's ament_flake8 and ament_pep257 choices.

Each package's ``test/test_lint.py`` runs both on its own folder (so ``colcon test`` lints
every package, as ament_lint_auto does on the lab PC); the checkout's ``test/test_lint.py``
runs them on ``test/``, ``bench/``, ``tools/`` and ``conftest.py``.

* flake8: Jazzy's ``ament_flake8.ini`` (ament/ament_lint, jazzy branch): max-line-length 99
  and its extend-ignore list (codes of the plugins ament's flake8 runs with: docstrings D,
  import order I, commas C8, bugbear B9), plus flake8-quotes for the ROS 2 Python style
  (single quotes inline, double-quoted docstrings). ``--isolated``: no stray setup.cfg or
  tox.ini changes the rules.
* docstrings: pydocstyle, the checker ament_pep257 wraps, with ament_pep257's default ignore
  list (no missing-docstring errors D100-D107; D203, D212, D404) and five more: D205 and
  D400 (this suite's summary sentence may run onto a second line; the first line then ends
  without a period and the blank line follows the sentence), D401 (summaries describe --
  "The plant's ..." -- rather than command), D402 (pydocstyle flags any use of the function's
  own name with a parenthesis on the first line, e.g. the identity ``skew(a) @ b == a x b``)
  and D403 (a summary may begin with an identifier in its code case: ``rclpy``, ``dq``,
  ``CdrError``). Every other pep257 rule holds: quotes, blank lines, indentation, one-line
  docstrings on one line, closing quotes of a multi-line docstring on their own line.
"""
import collections
import pathlib
import subprocess
import sys

AMENT_FLAKE8_EXTEND_IGNORE = ('B902', 'C816', 'D100', 'D101', 'D102', 'D103', 'D104', 'D105',
                              'D106', 'D107', 'D203', 'D212', 'D404', 'I202')
FLAKE8_ARGS = (
    '--isolated',
    '--max-line-length=99',
    '--extend-ignore=' + ','.join(AMENT_FLAKE8_EXTEND_IGNORE),
    '--inline-quotes=single',
    '--multiline-quotes=double',
    '--docstring-quotes=double',
    '--extend-exclude=*.egg-info,build,install,log',
)
AMENT_PEP257_IGNORE = ('D100', 'D101', 'D102', 'D103', 'D104', 'D105', 'D106', 'D107', 'D203',
                       'D212', 'D404')
HOUSE_PEP257_IGNORE = ('D205', 'D400', 'D401', 'D402', 'D403')
PYDOCSTYLE_ARGS = ('--convention=pep257',
                   '--add-ignore=' + ','.join(AMENT_PEP257_IGNORE + HOUSE_PEP257_IGNORE),
                   r'--match=(?!\.).*\.py')
TIMEOUT_S = 300


def _run(module, args, cwd):
    return subprocess.run([sys.executable, '-m', module, *args], cwd=cwd, capture_output=True,
                          text=True, timeout=TIMEOUT_S)


def _report(tool, proc, findings_of):
    findings = findings_of(proc.stdout)
    per_file = collections.Counter(f.split(':', 1)[0] for f in findings)
    summary = '\n'.join(f'  {n:4d}  {path}' for path, n in sorted(per_file.items()))
    return (f'{len(findings)} {tool} finding(s) in {len(per_file)} file(s):\n{summary}\n\n'
            + '\n'.join(findings) + f'\n{proc.stderr}')


def flake8_findings(paths, cwd):
    """(exit status, findings as 'file:line:col: code text', the process) for ``paths``."""
    proc = _run('flake8', (*FLAKE8_ARGS, *map(str, paths)), cwd)
    return proc.returncode, [x for x in proc.stdout.splitlines() if x.strip()], proc


def docstring_findings(paths, cwd):
    """(exit status, findings as 'file:line ...: code: text', the process) for ``paths``."""
    proc = _run('pydocstyle', (*PYDOCSTYLE_ARGS, *map(str, paths)), cwd)
    lines = proc.stdout.splitlines()
    findings = [f'{a.strip()}: {b.strip()}' for a, b in zip(lines[::2], lines[1::2])]
    return proc.returncode, findings, proc


def check_flake8(paths, cwd):
    """AssertionError listing every flake8 finding in ``paths``."""
    code, findings, proc = flake8_findings(paths, cwd)
    assert code == 0 and not findings, _report('flake8', proc, lambda _: findings)


def check_docstrings(paths, cwd):
    """AssertionError listing every docstring finding in ``paths``."""
    code, findings, proc = docstring_findings(paths, cwd)
    assert code == 0 and not findings, _report('pydocstyle', proc, lambda _: findings)


def lint_tests(test_file):
    """The two lint tests of the package whose ``test/test_lint.py`` is ``test_file``."""
    package = pathlib.Path(test_file).resolve().parents[1]

    def test_flake8():
        check_flake8(['.'], package)

    def test_docstrings():
        check_docstrings(['.'], package)
    return test_flake8, test_docstrings
