"""The five ament_python packages built, installed and tested by real colcon, as on a lab PC.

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
scripts parsed from each setup.cfg, never a stale list; a minimum known set is asserted too):

* each console script is ``lib/<pkg>/<exe>`` (the setup.cfg ``install_scripts`` rule that
  ``ros2 run`` relies on), a regular executable file whose interpreter exists;
* ``share/<pkg>/package.xml``, the ament index marker
  ``share/ament_index/resource_index/packages/<pkg>``, every ``launch/*`` file of the package
  under ``share/<pkg>/launch`` and every ``config/*.yaml`` under ``share/<pkg>/config``;
* after ``source install/setup.bash``: the argparse executables answer ``--help``, every
  console-script entry point imports and is callable, and ``testbed_common.quaternion``
  resolves to the install tree, not to src/ (the .venv holds the packages in editable mode,
  so this proves the PYTHONPATH colcon writes takes precedence).
"""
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

# Minimum console scripts each package must keep declaring (setup.cfg may add more).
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


def console_scripts(setup_cfg):
    """Return {script: (module, attr)} from the [options.entry_points] of setup.cfg."""
    import configparser
    cfg = configparser.ConfigParser(interpolation=None)
    cfg.read(setup_cfg)
    spec_text = cfg.get('options.entry_points', 'console_scripts', fallback='')
    scripts = {}
    for spec in filter(None, (s.strip() for s in spec_text.splitlines())):
        name, _, target = (s.strip() for s in spec.partition('='))
        module, _, attr = (s.strip() for s in target.partition(':'))
        assert name and module and attr, f'{setup_cfg}: malformed console script {spec!r}'
        scripts[name] = (module, attr)
    return scripts


def discover_packages():
    pkgs = {}
    for pkg_dir in sorted(p.parent for p in SRC.glob('*/package.xml')):
        name, build_type = read_package_xml(pkg_dir)
        pkgs[name] = {'dir': pkg_dir, 'build_type': build_type,
                      'scripts': console_scripts(pkg_dir / 'setup.cfg')}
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

    def run_sourced(self, command, stdin=None, timeout_s=RUN_TIMEOUT_S):
        """Run a bash command after ``source <install>/setup.bash``, as a user would."""
        script = f'source "{self.root / "setup.bash"}" && {command}'
        return subprocess.run(['bash', '-c', script], cwd=self.root.parent, env=self.env,
                              input=stdin, capture_output=True, text=True,
                              timeout=timeout_s)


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


def test_setup_cfg_declares_known_scripts(packages):
    for name, known in KNOWN_SCRIPTS.items():
        missing = known - set(packages[name]['scripts'])
        assert not missing, f'{name}/setup.cfg no longer declares {sorted(missing)}'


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
        f'"{PYTHON}" -c "import testbed_common.quaternion as m; print(m.__file__)"')
    assert proc.returncode == 0, proc.stderr
    path = pathlib.Path(proc.stdout.strip()).resolve()
    expected = install.prefix('testbed_common').resolve()
    assert path.is_relative_to(expected), f'imported from {path}, not from {expected}'
    assert not path.is_relative_to(SRC.resolve()), f'imported from src/: {path}'


#: The package whose whole test suite ``colcon test`` runs here (the others' suites take
#: minutes; each is run the same way by hand: README, "Tests").
COLCON_TESTED = 'testbed_common'
COLCON_TEST_TIMEOUT_S = 900         # a hang fails, a slow machine does not


def test_every_package_has_tests_colcon_finds(packages):
    # ament_python layout: tests in <pkg>/test, a pytest.ini there (colcon test runs pytest in
    # the package folder) and a conftest that isolates the run's ROS domain
    for name, info in packages.items():
        tests = sorted((info['dir'] / 'test').rglob('test_*.py'))
        assert tests, f'{name}: no tests under {info["dir"] / "test"}'
        ini = (info['dir'] / 'pytest.ini').read_text()
        assert 'testpaths = test' in ini, f'{name}/pytest.ini: {ini}'
        conftest = (info['dir'] / 'test' / 'conftest.py').read_text()
        assert 'import testbed_common.testing.isolation' in conftest, name


def _collected(install, pkg_dir):
    """Test ids pytest collects in a package folder, as colcon test runs it (sourced)."""
    proc = install.run_sourced(f'cd "{pkg_dir}" && "{PYTHON}" -m pytest --collect-only -q '
                               '-p no:cacheprovider')
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return [line for line in proc.stdout.splitlines() if '::' in line]


@pytest.mark.parametrize('install', ['isolated'], indirect=True)     # once, isolated layout
def test_colcon_test_runs_the_package_tests(install):
    ws = install.root.parent
    cmd = (f'"{COLCON}" --log-base "{ws / "log_test"}" test --base-paths "{ws / "ws" / "src"}" '
           f'--build-base "{ws / "build"}" --install-base "{install.root}" '
           f'--packages-select {COLCON_TESTED}')
    proc = install.run_sourced(cmd, timeout_s=COLCON_TEST_TIMEOUT_S)
    xml = ws / 'build' / COLCON_TESTED / 'pytest.xml'
    assert proc.returncode == 0 and xml.is_file(), f'{cmd}\n{proc.stdout}\n{proc.stderr}'
    junit = ET.parse(xml).getroot()
    suite = junit if junit.tag == 'testsuite' else junit.find('testsuite')
    ran = int(suite.get('tests'))
    assert int(suite.get('failures')) == 0 and int(suite.get('errors')) == 0, suite.attrib
    expected = _collected(install, ws / 'ws' / 'src' / COLCON_TESTED)
    assert ran == len(expected) > 0, (ran, len(expected))
