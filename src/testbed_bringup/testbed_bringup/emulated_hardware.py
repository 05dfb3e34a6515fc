"""Hardware in the loop without the hardware: the simulated plant behind serial-level emulators.

Pure logic of the ``emulated_hardware`` node (no rclpy): the wheel voltages the virtual
Sabertooth applies drive the sim_plant :class:`~sim_plant.plant.Plant`; the GY-80 model
(:class:`~sim_plant.sensors.GY80Model`) and the true wheel angles go out through the virtual
sensor microcontroller as the firmware's frames. The real driver nodes read and write the two
pseudo-terminals exactly as they do the USB serial devices on the lab PC.

Timing (:meth:`EmulatedHardware.tick`, called on a steady-clock timer with the time since start):

* the MCU clock is the emulated hardware's steady time since start; one sample per IMU period
  ``dt = 1 / imu_rate_hz`` (the sensor-link configuration: IMU and encoder frame of a sample
  carry the same ``t_us``);
* causal zero-order hold: at the first tick at or after ``t_n`` the state at ``t_n`` (computed
  one period ahead) is sent and published, then the voltages the Sabertooth applies *now* are
  read and held for ``[t_n, t_n + dt]`` to compute the state at ``t_{n+1}``; a late tick catches
  up period by period (at most ``max_catch_up_s``; beyond that the plant pauses and the slip
  is counted), so plant time follows the wall clock;
* the platform is clamped at the initial state (``hold_until_command``) until the Sabertooth
  applies a non-zero voltage for the first time, as in the lab bring-up: the sensor-link driver
  estimates the gyro bias at rest and the estimator initialises before anything moves. Plant
  time (disturbance phase) starts at the release.

The emulated Sabertooth's serial timeout (set by the driver, and the DEScribe value) stops the
wheels on its own when the driver goes silent; the emulated hardware only reads the outputs.
"""
from dataclasses import dataclass
import math

import numpy as np

from sim_plant.plant import Plant
from sim_plant.sensors import GY80Model, GY80Params
from testbed_drivers.emulators.virtual_mcu import VirtualMcuConfig
from testbed_drivers.sensor_link.gy80 import Gy80Config


def sabertooth_wiring(params):
    """``[(address, channel, polarity), ...]`` in wheel order x, y, z from the driver's map
    (``params``: the Sabertooth driver's values, :func:`testbed_bringup.graph.driver_parameters`;
    the wiring has no defaults, its files must give it).

    The polarity is the driver's ``wheel_signs`` entry: a motor the driver drives with a flipped
    sign is wired the other way round, so the voltage across it is the channel voltage times the
    sign (both flips cancel for a command).
    """
    a, c, s = params['wheel_addresses'], params['wheel_channels'], params['wheel_signs']
    if not len(a) == len(c) == len(s) == 3:
        raise ValueError('sabertooth wheel map: wheel_addresses, wheel_channels and wheel_signs '
                         'need 3 entries each')
    return [(int(ai), int(ci), float(si)) for ai, ci, si in zip(a, c, s)]


def mcu_config(params, imu_rate_hz):
    """The :class:`VirtualMcuConfig` of a board flashed to match the driver's parameters."""
    if any(float(x) != 0.0 for x in params['mag_hard_iron_t']) or \
            [float(x) for x in params['mag_soft_iron']] != [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0]:
        raise ValueError('sensor_link: the emulated magnetometer has no iron effects; set '
                         'mag_hard_iron_t to zero and mag_soft_iron to identity')
    period_us = int(round(1e6 / imu_rate_hz))
    gy80 = Gy80Config(gyro_full_scale_dps=int(params['gyro_full_scale_dps']),
                      accel_range_g=int(params['accel_range_g']),
                      accel_full_resolution=bool(params['accel_full_resolution']),
                      mag_gain_lsb_per_gauss=int(params['mag_gain_lsb_per_gauss']))
    return VirtualMcuConfig(gy80=gy80, gyro_axes=tuple(float(x) for x in params['gyro_axes']),
                            accel_axes=tuple(float(x) for x in params['accel_axes']),
                            mag_axes=tuple(float(x) for x in params['mag_axes']),
                            counts_per_rev=int(params['counts_per_revolution']),
                            imu_period_us=period_us, encoder_period_us=period_us)


def gy80_params(cfg, mag_motor_field_scale=1.0):
    """The sim plant's GY-80 parameters, the motors' field on the magnetometer scaled."""
    p = GY80Params(noise=cfg.noise)
    p.mag_wheel_coupling_T_per_V = tuple(
        tuple(float(mag_motor_field_scale) * c for c in row)
        for row in p.mag_wheel_coupling_T_per_V)
    return p


def warm_up(cfg):
    """Step a throwaway plant once, so the compiled kernel is loaded before real time starts
    (loading or compiling it takes seconds: an emulator starved that long looks unplugged).
    """
    m = cfg.imu_per_period
    plant = Plant(cfg.plant, cfg.initial_state.copy(), period_s=cfg.period_s / m,
                  substeps=max(1, cfg.substeps // m), disturbance=cfg.disturbance)
    plant.step((1.0, -1.0, 1.0))
    GY80Model(GY80Params(noise=cfg.noise), seed=cfg.seed).sample(0.0, plant.state.q,
                                                                 plant.state.omega)


@dataclass
class TruthSample:
    """The true state at MCU time ``t_s`` (what ``attitude/ground_truth`` carries)."""

    t_s: float                 # MCU (emulated hardware) time, s since start
    plant_t_s: float           # plant time (disturbance phase), s since the release
    q: np.ndarray              # paper quaternion (wxyz), body in lab
    omega_rad_s: np.ndarray    # body rate, body axes
    Omega_rad_s: np.ndarray    # wheel speeds relative to the body
    wheel_angle_rad: np.ndarray
    e_V: tuple                 # voltages held over the period that ended at t_s


class EmulatedHardware:
    """Plant + GY-80 model between a virtual Sabertooth and a virtual MCU (module docstring).

    Args:
        cfg: :class:`sim_plant.plant_config.SimConfig` (plant, initial state, disturbance,
            substeps per control period, noise, seed, IMU samples per control period).
        sabertooth: object with ``wheel_voltages(wiring)`` (a ``VirtualSabertoothPty``).
        mcu: a :class:`~testbed_drivers.emulators.virtual_mcu.VirtualMcu` (already booted).
        wiring: ``[(address, channel, polarity)] `` of wheels x, y, z.
        wheel_directions: encoder count sign per wheel (driver's ``wheel_directions``).
        hold_until_command: clamp the platform until the first non-zero voltage.
        mag_motor_field_scale: factor on the model's motor field at the magnetometer (1: the
            sim plant's GY-80 model; 0: magnetometer far from the motors).
        max_catch_up_s: largest lag the plant catches up in one tick, s.
    """

    def __init__(self, cfg, sabertooth, mcu, wiring, wheel_directions=(1, 1, 1),
                 hold_until_command=True, max_catch_up_s=0.25, mag_motor_field_scale=1.0):
        self.cfg = cfg
        m = cfg.imu_per_period
        self.dt = cfg.period_s / m
        self.plant = Plant(cfg.plant, cfg.initial_state.copy(), period_s=self.dt,
                           substeps=max(1, cfg.substeps // m), disturbance=cfg.disturbance)
        self.gy80 = GY80Model(gy80_params(cfg, mag_motor_field_scale), seed=cfg.seed)
        self.sabertooth = sabertooth
        self.mcu = mcu
        self.wiring = list(wiring)
        self.directions = np.asarray(wheel_directions, dtype=float)
        self.held = bool(hold_until_command)
        self.max_catch_up = max(1, int(math.ceil(max_catch_up_s / self.dt)))
        self.n = 0                          # index of the next sample to send (t = n dt)
        self.wheel_angle = np.zeros(3)
        self.e_V = (0.0, 0.0, 0.0)
        self.released_at_s = None if self.held else 0.0
        self.samples_sent = 0
        self.slips = 0                      # ticks that could not catch up
        self.slipped_s = 0.0
        self.max_lag_s = 0.0
        self.sensor_link_up = True
        self._pending = self._sample(0.0)

    # ------------------------------------------------------------------ time
    @property
    def t_s(self):
        """MCU time of the next sample to send, s."""
        return self.n * self.dt + self.slipped_s

    def _sample(self, t_s):
        s = self.plant.state
        imu = self.gy80.sample(t_s, s.q, s.omega, self.e_V)
        truth = TruthSample(t_s=t_s, plant_t_s=self.plant.t, q=np.array(s.q),
                            omega_rad_s=np.array(s.omega), Omega_rad_s=np.array(s.Omega),
                            wheel_angle_rad=self.wheel_angle.copy(), e_V=self.e_V)
        return truth, imu

    def tick(self, now_s):
        """Send every sample due at steady time ``now_s`` (s since start); their truths."""
        out = []
        lag = now_s - self.t_s
        if lag > self.max_catch_up * self.dt:
            skip = int(math.floor(lag / self.dt)) - self.max_catch_up + 1
            self.slips += 1
            self.slipped_s += skip * self.dt
            lag = now_s - self.t_s
        self.max_lag_s = max(self.max_lag_s, lag)
        while self.t_s <= now_s + 1e-9:
            truth, imu = self._pending
            truth.t_s = self.t_s
            self._send(truth, imu)
            out.append(truth)
            self._advance()
            self.n += 1
            self._pending = self._sample(self.t_s)
        return out

    def _send(self, truth, imu):
        if not self.sensor_link_up:
            return
        self.mcu.send_sample(truth.t_s, gyro_rad_s=imu.gyro_rad_s,
                             specific_force_m_s2=imu.accel_m_s2, mag_t=imu.mag_T,
                             wheel_angles_rad=self.directions * truth.wheel_angle_rad,
                             mag_fresh=imu.mag_new)
        self.samples_sent += 1

    def _advance(self):
        """Read the applied voltages now and hold them for one IMU period."""
        e = tuple(float(v) for v in self.sabertooth.wheel_voltages(self.wiring))
        if self.held and any(v != 0.0 for v in e):
            self.held = False
            self.released_at_s = self.t_s
        if self.held:
            self.e_V = (0.0, 0.0, 0.0)
            return
        before = np.asarray(self.plant.flat[7:10])
        s = self.plant.step(e)
        self.e_V = self.plant.last_e_a
        self.wheel_angle = self.wheel_angle + self.dt * 0.5 * (before + s.Omega)

    # ------------------------------------------------------------------ status
    def status(self):
        """``{name: value}`` for /diagnostics."""
        s = self.plant.state
        return {
            'mcu_time_s': self.t_s,
            'plant_time_s': self.plant.t,
            'platform': ('clamped (waiting for the first non-zero voltage)' if self.held
                         else 'free'),
            'released_at_mcu_time_s': ('not yet' if self.released_at_s is None
                                       else self.released_at_s),
            'applied_voltage_V': [round(v, 4) for v in self.e_V],
            'wheel_speed_rad_s': [round(float(w), 3) for w in s.Omega],
            'body_rate_rad_s': [round(float(w), 5) for w in s.omega],
            'samples_sent': self.samples_sent,
            'max_lag_ms': 1e3 * self.max_lag_s,
            'realtime_slips': self.slips,
        }
