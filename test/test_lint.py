"""ament_flake8-style lint of src/, test/ and bench/, as a pytest test (ROS 2 Jazzy rules).

The configuration is Jazzy's ``ament_flake8.ini`` (ament/ament_lint, jazzy branch):
max-line-length 99 and its extend-ignore list. Those ignored codes belong to plugins that
ament's flake8 runs with (docstrings D, import order I, commas C8, bugbear B9); they are
kept so that adding one of those plugins later keeps ament's choices. Single quotes, the ROS 2
Python style, are checked by flake8-quotes (inline ' , docstrings and multi-line \"\"\").
flake8 runs with ``--isolated`` so no stray setup.cfg / tox.ini changes the rules, in a
subprocess with this interpreter (the .venv, pinned flake8 and flake8-quotes from
requirements.txt). Nothing is skipped: every finding fails the test and is printed.
"""
import collections
import pathlib
import subprocess
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]
PATHS = ('src', 'test', 'bench')
AMENT_EXTEND_IGNORE = ('B902', 'C816', 'D100', 'D101', 'D102', 'D103', 'D104', 'D105',
                       'D106', 'D107', 'D203', 'D212', 'D404', 'I202')
FLAKE8_ARGS = (
    '--isolated',
    '--max-line-length=99',
    '--extend-ignore=' + ','.join(AMENT_EXTEND_IGNORE),
    '--inline-quotes=single',
    '--multiline-quotes=double',
    '--docstring-quotes=double',
    '--extend-exclude=*.egg-info,build,install,log',
)
TIMEOUT_S = 300


def flake8(*args):
    return subprocess.run([sys.executable, '-m', 'flake8', *args], cwd=REPO,
                          capture_output=True, text=True, timeout=TIMEOUT_S)


def test_flake8_with_quotes_plugin_is_installed():
    proc = flake8('--version')
    assert proc.returncode == 0, f'flake8 not runnable: {proc.stderr}'
    assert 'flake8-quotes' in proc.stdout, f'flake8-quotes plugin not loaded: {proc.stdout}'


def test_flake8_ament_style():
    proc = flake8(*FLAKE8_ARGS, *PATHS)
    findings = [line for line in proc.stdout.splitlines() if line.strip()]
    per_file = collections.Counter(line.split(':', 1)[0] for line in findings)
    summary = '\n'.join(f'  {n:4d}  {path}' for path, n in sorted(per_file.items()))
    report = '\n'.join(findings)
    assert proc.returncode == 0 and not findings, (
        f'{len(findings)} flake8 finding(s) in {len(per_file)} file(s):\n{summary}\n\n'
        f'{report}\n{proc.stderr}')
