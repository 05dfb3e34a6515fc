"""The four ament_python packages built and installed by real colcon, as on a lab PC.

``colcon build`` (colcon-core, colcon-ros, colcon-python-setup-py from requirements.txt, the
.venv's ``colcon``) runs over a copy of ``src/`` in a temporary workspace, once with the
default isolated layout (``install/<pkg>/...``) and once with ``--merge-install``
(``install/...``). No ROS installation is needed or used: a fresh lab shell without a sourced
ROS or workspace is modelled by removing AMENT_PREFIX_PATH, CMAKE_PREFIX_PATH, PYTHONPATH and
COLCON_* from the environment, and COLCON_HOME points at an empty folder so no user defaults
or mixins apply. colcon-ros then identifies the packages from package.xml
(``<build_type>ament_python``) and installs them with ``setup.py install`` plus its ament
environment hooks.

Checked on the result, for every package found under src/ (names from package.xml, console
scripts parsed from each setup.py, never a stale list; a minimum known set is asserted too):

* each console script is ``lib/<pkg>/<exe>`` (the setup.cfg ``install_scripts`` rule that
  ``ros2 run`` relies on), a regular executable file whose interpreter exists;
* ``share/<pkg>/package.xml``, the ament index marker
  ``share/ament_index/resource_index/packages/<pkg>``, every ``launch/*`` file of the package
  under ``share/<pkg>/launch`` and every ``config/*.yaml`` under ``share/<pkg>/config``;
* after ``source install/setup.bash``: the argparse executables answer ``--help``, every
  console-script entry point imports and is callable, and ``attitude_control.quaternion``
  resolves to the install tree, not to src/ (the .venv holds the packages in editable mode,
  so this proves the PYTHONPATH colcon writes takes precedence).
"""
import ast
import os
import pathlib
import shutil
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET

import pytest

pytestmark = pytest.mark.slow

REPO = pathlib.Path(__file__).resolve().parents[2]
SRC = REPO / 'src'
PYTHON = sys.executable
COLCON = pathlib.Path(PYTHON).parent / 'colcon'

# Minimum console scripts each package must keep declaring (setup.py may add more).
KNOWN_SCRIPTS = {
    'attitude_control': {'controller', 'estimator'},
    'sim_plant': {'plant'},
    'testbed_drivers': {'sabertooth_driver', 'sensor_link_driver', 'virtual_sabertooth',
                        'virtual_sensor_mcu'},
    'testbed_bringup': {'testbed-scenario', 'testbed-main'},
}
# argparse command lines that must answer --help with exit 0 (the others are ROS nodes).
HELP_SCRIPTS = {'testbed-scenario', 'testbed-main'}
LAYOUTS = ('isolated', 'merged')
BUILD_TIMEOUT_S = 300
RUN_TIMEOUT_S = 120
# What a sourced ROS or colcon workspace leaves in a shell; a fresh lab shell has none of it.
OVERLAY_VARS = ('AMENT_PREFIX_PATH', 'CMAKE_PREFIX_PATH', 'PYTHONPATH')


def read_package_xml(pkg_dir):
    root = ET.parse(pkg_dir / 'package.xml').getroot()
    build_type = root.findtext('export/build_type', default='').strip()
    return root.findtext('name').strip(), build_type


def console_scripts(setup_py):
    """Return {script: (module, attr)} from the entry_points literal of setup.py's setup()."""
    tree = ast.parse(setup_py.read_text(), str(setup_py))
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
             and getattr(n.func, 'id', getattr(n.func, 'attr', None)) == 'setup']
    assert len(calls) == 1, f'{setup_py}: expected exactly one setup() call'
    kwargs = {kw.arg: kw.value for kw in calls[0].keywords}
    if 'entry_points' not in kwargs:
        return {}
    try:
        entry_points = ast.literal_eval(kwargs['entry_points'])
    except ValueError as exc:
        raise AssertionError(f'{setup_py}: entry_points is not a literal ({exc})') from exc
    scripts = {}
    for spec in entry_points.get('console_scripts', []):
        name, _, target = (s.strip() for s in spec.partition('='))
        module, _, attr = (s.strip() for s in target.partition(':'))
        assert name and module and attr, f'{setup_py}: malformed console script {spec!r}'
        scripts[name] = (module, attr)
    return scripts


def discover_packages():
    pkgs = {}
    for pkg_dir in sorted(p.parent for p in SRC.glob('*/package.xml')):
        name, build_type = read_package_xml(pkg_dir)
        pkgs[name] = {'dir': pkg_dir, 'build_type': build_type,
                      'scripts': console_scripts(pkg_dir / 'setup.py')}
    return pkgs


@pytest.fixture(scope='module')
def packages():
    """Package name -> source folder, build type, console scripts (read at test time)."""
    return discover_packages()


def copy_workspace(ws):
    """Copy src/ to ws/src as a fresh clone would have it (no egg-info, no caches).

    Symlinks are kept; a symlink leaving src/ (testbed_bringup/config -> ../../config) gets
    its target copied to the same place relative to the workspace, so it resolves there too.
    """
    ignore = shutil.ignore_patterns('*.egg-info', '__pycache__', '*.pyc')
    shutil.copytree(SRC, ws / 'src', symlinks=True, ignore=ignore)
    for link in sorted(p for p in (ws / 'src').rglob('*') if p.is_symlink()):
        target = (SRC / link.relative_to(ws / 'src')).resolve()
        if target.is_relative_to(SRC):
            continue
        assert target.is_relative_to(REPO), f'{link} points outside the repository'
        dest = ws / target.relative_to(REPO)
        if not dest.exists():
            if target.is_dir():
                shutil.copytree(target, dest, symlinks=True, ignore=ignore)
            else:
                dest.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(target, dest)


def clean_env(home):
    env = {k: v for k, v in os.environ.items()
           if k not in OVERLAY_VARS and not k.startswith('COLCON_')}
    env['COLCON_HOME'] = str(home)
    return env


class Install:
    def __init__(self, layout, root, env, build_output):
        self.layout = layout
        self.root = root
        self.env = env
        self.build_output = build_output

    def prefix(self, pkg):
        return self.root if self.layout == 'merged' else self.root / pkg

    def run_sourced(self, command, stdin=None):
        """Run a bash command after ``source <install>/setup.bash``, as a user would."""
        script = f'source "{self.root / "setup.bash"}" && {command}'
        return subprocess.run(['bash', '-c', script], cwd=self.root.parent, env=self.env,
                              input=stdin, capture_output=True, text=True,
                              timeout=RUN_TIMEOUT_S)


@pytest.fixture(scope='module', params=LAYOUTS)
def install(request, tmp_path_factory):
    assert COLCON.exists(), (f'{COLCON} missing: install the pinned colcon packages '
                             '(make venv / pip install -r requirements.txt)')
    tmp = tmp_path_factory.mktemp(f'colcon_{request.param}')
    copy_workspace(tmp / 'ws')
    (tmp / 'colcon_home').mkdir()
    env = clean_env(tmp / 'colcon_home')
    cmd = [str(COLCON), '--log-base', str(tmp / 'log'), 'build',
           '--base-paths', str(tmp / 'ws' / 'src'),
           '--build-base', str(tmp / 'build'), '--install-base', str(tmp / 'install')]
    if request.param == 'merged':
        cmd.append('--merge-install')
    proc = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True,
                          timeout=BUILD_TIMEOUT_S)
    output = f'$ {" ".join(cmd)}\n--- stdout\n{proc.stdout}\n--- stderr\n{proc.stderr}'
    assert proc.returncode == 0, f'colcon build failed ({proc.returncode}):\n{output}'
    return Install(request.param, tmp / 'install', env, output)


def test_packages_are_ament_python(packages):
    assert set(packages) >= set(KNOWN_SCRIPTS), f'packages under src/: {sorted(packages)}'
    for name, pkg in packages.items():
        assert pkg['dir'].name == name, f'{pkg["dir"]}: folder and package name differ'
        assert pkg['build_type'] == 'ament_python', f'{name}: build_type {pkg["build_type"]!r}'


def test_setup_py_declares_known_scripts(packages):
    for name, known in KNOWN_SCRIPTS.items():
        missing = known - set(packages[name]['scripts'])
        assert not missing, f'{name}/setup.py no longer declares {sorted(missing)}'


def test_colcon_built_every_package_as_ament_python(install, packages):
    for pkg in packages:
        assert f'Finished <<< {pkg} ' in install.build_output, install.build_output
        prefix = install.prefix(pkg)
        assert (prefix / 'share' / 'colcon-core' / 'packages' / pkg).is_file(), pkg
        # Written only by colcon-ros's ament_python build task, not by plain Python builds.
        hook = prefix / 'share' / pkg / 'hook' / 'ament_prefix_path.dsv'
        assert hook.is_file(), f'{pkg} was not built as ament_python: no {hook}'
    assert (install.root / 'setup.bash').is_file()
    assert (install.root / 'setup.sh').is_file()


def test_console_scripts_in_lib_pkg(install, packages):
    for pkg, info in packages.items():
        prefix = install.prefix(pkg)
        for script in info['scripts']:
            exe = prefix / 'lib' / pkg / script
            assert exe.is_file(), f'{pkg}: {script} not at {exe}'
            assert os.access(exe, os.X_OK), f'{exe} is not executable'
            shebang = exe.read_text().splitlines()[0]
            assert shebang.startswith('#!'), f'{exe}: no shebang'
            interpreter = shebang[2:].split()[0]
            assert os.access(interpreter, os.X_OK), f'{exe}: interpreter {interpreter} missing'
            assert not (prefix / 'bin' / script).exists(), \
                f'{script} also in bin/: setup.cfg install_scripts not honoured'


def test_share_files(install, packages):
    for pkg, info in packages.items():
        prefix = install.prefix(pkg)
        share = prefix / 'share' / pkg
        assert (share / 'package.xml').read_bytes() == (info['dir'] / 'package.xml').read_bytes()
        marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / pkg
        assert marker.is_file(), f'{pkg}: no ament index marker {marker}'
        launch = sorted(p.name for p in (info['dir'] / 'launch').glob('*') if p.is_file())
        config = sorted(p.name for p in (info['dir'] / 'config').glob('*.yaml'))
        for sub, names in (('launch', launch), ('config', config)):
            missing = [n for n in names if not (share / sub / n).is_file()]
            assert not missing, f'{pkg}: {missing} not installed under {share / sub}'


def test_argparse_executables_answer_help(install, packages):
    found = set()
    for pkg, info in packages.items():
        for script in sorted(HELP_SCRIPTS & set(info['scripts'])):
            found.add(script)
            exe = install.prefix(pkg) / 'lib' / pkg / script
            proc = install.run_sourced(f'"{exe}" --help')
            assert proc.returncode == 0, f'{exe} --help: {proc.returncode}\n{proc.stderr}'
            assert 'usage:' in proc.stdout, proc.stdout
    assert found == HELP_SCRIPTS


def test_entry_points_import_from_install(install, packages):
    """Every console script's module imports from the install tree and has its callable."""
    targets = sorted({t for info in packages.values() for t in info['scripts'].values()})
    code = textwrap.dedent(f"""
        import importlib
        for module, attr in {targets!r}:
            m = importlib.import_module(module)
            assert callable(getattr(m, attr)), (module, attr)
            print(module, m.__file__)
        """)
    proc = install.run_sourced(f'"{PYTHON}" -', stdin=code)
    assert proc.returncode == 0, f'{proc.stdout}\n{proc.stderr}'
    files = dict(line.split(' ', 1) for line in proc.stdout.splitlines() if line.strip())
    assert set(files) == {m for m, _ in targets}, proc.stdout
    for module, path in files.items():
        assert pathlib.Path(path).resolve().is_relative_to(install.root.resolve()), \
            f'{module} imported from {path}, not from {install.root}'


def test_quaternion_resolves_to_install(install):
    proc = install.run_sourced(
        f'"{PYTHON}" -c "import attitude_control.quaternion as m; print(m.__file__)"')
    assert proc.returncode == 0, proc.stderr
    path = pathlib.Path(proc.stdout.strip()).resolve()
    expected = install.prefix('attitude_control').resolve()
    assert path.is_relative_to(expected), f'imported from {path}, not from {expected}'
    assert not path.is_relative_to(SRC.resolve()), f'imported from src/: {path}'
