"""This package's lint (flake8 with the ament rules, docstrings): testbed_common.testing.lint."""
from testbed_common.testing.lint import lint_tests

test_flake8, test_docstrings = lint_tests(__file__)
