"""The repository's text stands alone: nothing points at files a user who clones it does not have.

Scanned: README.md, docs/*.md, config/**/*.yaml, every text file under firmware/, tools/*.py,
bench/*.py, and every .py, .md, .xml, .yaml and .cfg file under src/ and test/ (this file
excepted: it names the patterns). A match fails the test with file:line and the text:

* ``shared/``, ``DERIVATION``, ``CONVENTIONS`` or ``NOTES.md``: the team's reference shelf, which
  is not part of the product (docs/model.md states the model and the errata instead);
* an absolute path of a development machine (``/work/``, ``/home/``) anywhere, and ``/tmp/``
  except ``/tmp/testbed_...``: those are real defaults in code and docs (the emulators' pty link
  names, e.g. ``/tmp/testbed_sensors``), while any other ``/tmp/`` path in the text is a
  leftover of someone's session;
* ``issue`` followed by a number: tracker numbers mean nothing to a reader of the repository;
* ``this machine`` or ``this 2-core``: a figure or a behaviour of the author's machine. In Python
  files these two are looked for only in comments and docstrings, because in a runtime string
  (a printed message, a skip reason) "this machine" is the machine the program runs on, which
  is what it should say.
"""
import ast
import io
import pathlib
import re
import tokenize

REPO = pathlib.Path(__file__).resolve().parents[1]
SELF = pathlib.Path(__file__).resolve()

ALWAYS = [
    ('the reference shelf', re.compile(r'shared/')),
    ('DERIVATION', re.compile(r'DERIVATION')),
    ('CONVENTIONS', re.compile(r'CONVENTIONS')),
    ('NOTES.md', re.compile(r'NOTES\.md')),
    ('an absolute machine path', re.compile(r'/(?:work|home)/')),
    ('a /tmp path', re.compile(r'/tmp/(?!testbed_)')),
    ('an issue number', re.compile(r'\bissues?\s+#?\d', re.IGNORECASE)),
]
PROSE_ONLY = [
    ('this machine', re.compile(r'\bthis\s+machine', re.IGNORECASE)),
    ('this 2-core', re.compile(r'\bthis\s+2-core', re.IGNORECASE)),
]
SOURCE_SUFFIXES = {'.py', '.md', '.xml', '.yaml', '.cfg'}
SKIP_DIRS = {'__pycache__', '.pytest_cache', 'build', 'install', 'log'}


def prose_of_python(text):
    """``text`` with every line blanked that is neither a comment nor part of a bare string
    expression (a docstring); line numbers are kept. None if the file does not parse.
    """
    try:
        tree = ast.parse(text)
        comments = [tok.start[0] for tok in tokenize.generate_tokens(io.StringIO(text).readline)
                    if tok.type == tokenize.COMMENT]
    except (SyntaxError, tokenize.TokenError):
        return None
    keep = set(comments)
    for node in ast.walk(tree):
        if (isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)
                and isinstance(node.value.value, str)):
            keep.update(range(node.lineno, node.end_lineno + 1))
    lines = text.split('\n')
    return '\n'.join(line if k in keep else '' for k, line in enumerate(lines, start=1))


def _matches(text, patterns):
    for what, pattern in patterns:
        for m in pattern.finditer(text):
            line = text.count('\n', 0, m.start()) + 1
            yield line, what, text.split('\n')[line - 1].strip()


def problems(text, name, python=False):
    """['name:line: what: the line'] of every forbidden reference in ``text``."""
    found = list(_matches(text, ALWAYS))
    prose = prose_of_python(text) if python else text
    found += _matches(text if prose is None else prose, PROSE_ONLY)
    return [f'{name}:{line}: {what}: {snippet}' for line, what, snippet in sorted(found)]


def _walk(root, suffixes=None):
    for path in sorted(root.rglob('*')):
        if not path.is_file() or SKIP_DIRS.intersection(path.relative_to(REPO).parts):
            continue
        if any(part.endswith('.egg-info') for part in path.parts):
            continue
        if suffixes is None or path.suffix in suffixes:
            yield path


def scanned_files():
    """Every file the test reads (see the module docstring)."""
    files = [REPO / 'README.md']
    files += sorted((REPO / 'docs').glob('*.md'))
    files += sorted((REPO / 'config').rglob('*.yaml'))
    files += list(_walk(REPO / 'firmware'))
    files += sorted((REPO / 'tools').glob('*.py'))
    files += sorted((REPO / 'bench').glob('*.py'))
    files += list(_walk(REPO / 'src', SOURCE_SUFFIXES))
    files += list(_walk(REPO / 'test', SOURCE_SUFFIXES))
    return [f for f in files if f.resolve() != SELF]


def read_text(path):
    """The file's text, or None for a binary file."""
    data = path.read_bytes()
    if b'\0' in data:
        return None
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError:
        return None


def test_the_scan_finds_each_kind_of_reference():
    bad = '\n'.join([
        'See ../shared/paper/ for the text.',
        'as DERIVATION.md section 4 shows',
        'the ROS CONVENTIONS file',
        'the hardware NOTES.md',
        'written to /work/main/out',
        'the home directory /home/someone/x',
        'a scratch file /tmp/scratch.bin',
        'the target of Issue 6',
        'measured on this\n2-core box',
        'on this machine it took',
    ])
    found = problems(bad, 'x.md')
    assert [f.split(':')[1] for f in found] == ['1', '2', '3', '4', '5', '6', '7', '8', '9',
                                                '11'], found
    for what in ('reference shelf', 'DERIVATION', 'CONVENTIONS', 'NOTES.md', 'absolute',
                 '/tmp', 'issue number', 'this 2-core', 'this machine'):
        assert any(what in f for f in found), (what, found)


def test_the_scan_passes_what_is_allowed():
    fine = ('docs/model.md, section Errata; the ROS conventions; symlink /tmp/testbed_sensors;\n'
            'a known issue of rclpy; issues are counted; the machine it runs on\n')
    assert problems(fine, 'y.md') == []


def test_python_runtime_strings_may_name_the_machine_but_prose_may_not():
    code = ('"""Module docstring."""\n'
            'MSG = "cannot reproduce this machine\'s BLAS"\n'
            'X = 1  # measured on this machine\n'
            'def f():\n'
            '    """On this 2-core box."""\n'
            '    return "issue 3"\n')
    found = problems(code, 'z.py', python=True)
    assert [f.split(':')[1] for f in found] == ['3', '5', '6'], found
    # the runtime string on line 2 is not flagged; an issue number is, even in code
    assert 'issue number' in found[-1]


def test_no_file_points_outside_the_repository():
    files = scanned_files()
    names = {f.relative_to(REPO).as_posix() for f in files}
    assert {'README.md', 'docs/model.md', 'bench/report.py'} <= names
    assert any(n.startswith('src/') and n.endswith('.py') for n in names)
    assert any(n.startswith('firmware/') for n in names)
    found = []
    for path in files:
        text = read_text(path)
        if text is not None:
            found += problems(text, path.relative_to(REPO).as_posix(),
                              python=path.suffix == '.py')
    assert not found, ('references to files outside the repository, machine paths, issue '
                       'numbers or machine-specific figures:\n' + '\n'.join(found))
