"""Lint of the checkout's own files (test/, bench/, tools/, conftest.py) with the suite's rules
(:mod:`testbed_common.testing.lint`: ament_flake8's configuration plus flake8-quotes, and
ament_pep257's docstring checker); every package lints its own folder in its
``test/test_lint.py``. Nothing is skipped: every finding fails the test and is printed.
"""
import pathlib
import subprocess
import sys

from testbed_common.testing import lint

REPO = pathlib.Path(__file__).resolve().parents[1]
PATHS = ('test', 'bench', 'tools', 'conftest.py')


def test_flake8_with_quotes_plugin_is_installed():
    proc = subprocess.run([sys.executable, '-m', 'flake8', '--version'], capture_output=True,
                          text=True, timeout=lint.TIMEOUT_S)
    assert proc.returncode == 0, f'flake8 not runnable: {proc.stderr}'
    assert 'flake8-quotes' in proc.stdout, f'flake8-quotes plugin not loaded: {proc.stdout}'


def test_flake8_ament_style():
    lint.check_flake8(PATHS, REPO)


def test_docstrings_ament_pep257_style():
    lint.check_docstrings(PATHS, REPO)


def test_the_checkers_find_a_finding(tmp_path):
    # the lint can fail: a double-quoted string, a long line, a docstring's closing quotes
    bad = tmp_path / 'bad.py'
    bad.write_text('"""Doc.\n\nMore."""\nX = "x"\n' + f'Y = {"1 + " * 40}1\n')
    _, found, _ = lint.flake8_findings([bad.name], tmp_path)
    assert {f.split(': ')[1].split()[0] for f in found} >= {'Q000', 'E501'}, found
    _, found, _ = lint.docstring_findings([bad.name], tmp_path)
    assert any('D209' in f for f in found), found
