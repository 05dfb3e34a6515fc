"""Compile the firmware's portable framing code on the host and run its vector test."""
import pathlib
import shutil
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
FIRMWARE = REPO / 'firmware'


@pytest.mark.skipif(shutil.which('gcc') is None, reason='gcc not installed: cannot build the '
                    'firmware host test (firmware/test/test_vectors.c); install it with '
                    '`sudo apt install gcc`')
def test_firmware_c_vectors(tmp_path):
    exe = tmp_path / 'test_vectors'
    build = subprocess.run(
        ['gcc', '-std=c99', '-Wall', '-Wextra', '-Werror', '-pedantic', '-O2',
         f'-I{FIRMWARE / "lib"}', str(FIRMWARE / 'lib' / 'sensor_link.c'),
         str(FIRMWARE / 'test' / 'test_vectors.c'), '-o', str(exe)],
        capture_output=True, text=True, timeout=60)
    assert build.returncode == 0, build.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=10)
    assert run.returncode == 0, run.stdout
    assert 'ALL PASSED' in run.stdout


def test_firmware_defaults_match_python():
    """The register defaults in sensor_link.h are the ones the driver expects by default."""
    from testbed_drivers.emulators.virtual_mcu import FIRMWARE_VERSION
    from testbed_drivers.sensor_link.gy80 import Gy80Config
    header = (FIRMWARE / 'lib' / 'sensor_link.h').read_text()
    defines = {}
    for line in header.splitlines():
        parts = line.split()
        if len(parts) >= 3 and parts[0] == '#define':
            defines[parts[1]] = parts[2]

    def num(name):
        return int(defines[name].rstrip('u'), 0)

    regs = Gy80Config().registers()
    for key, macro in [('l3g_ctrl_reg1', 'SL_L3G_CTRL_REG1'),
                       ('l3g_ctrl_reg4', 'SL_L3G_CTRL_REG4'), ('adxl_bw_rate', 'SL_ADXL_BW_RATE'),
                       ('adxl_data_format', 'SL_ADXL_DATA_FORMAT'), ('hmc_cra', 'SL_HMC_CRA'),
                       ('hmc_crb', 'SL_HMC_CRB'), ('hmc_mode', 'SL_HMC_MODE')]:
        assert num(macro) == regs[key], macro
    assert (num('SL_FW_MAJOR'), num('SL_FW_MINOR'), num('SL_FW_PATCH')) == FIRMWARE_VERSION
    assert num('SL_COUNTS_PER_REV') == 4096


@pytest.mark.skipif(shutil.which('g++') is None, reason='g++ not installed: cannot syntax-check '
                    'the Arduino sketch; install it with `sudo apt install g++`')
@pytest.mark.parametrize('backend', [1, 2], ids=['pcint', 'ls7366r'])
def test_sketch_syntax_against_arduino_stubs(backend):
    """No AVR toolchain here: check the sketch's C++ against declarations of the Arduino API."""
    res = subprocess.run(
        ['g++', '-fsyntax-only', '-Wall', '-Wextra', '-Werror', '-D__AVR_ATmega2560__',
         f'-DSL_ENCODER_BACKEND={backend}', f'-I{FIRMWARE / "test" / "arduino_stubs"}',
         f'-I{FIRMWARE / "lib"}', '-x', 'c++',
         str(FIRMWARE / 'testbed_sensors' / 'testbed_sensors.ino')],
        capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
