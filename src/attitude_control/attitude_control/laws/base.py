"""The one interface every control law implements.

A law receives the measured state and the reference and returns wheel voltages plus telemetry:

    out = law.compute(t, measurement, reference)   # out.e_a: volts, clipped to +-e_max
    law.reset()                                    # back to the initial estimates
"""
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


@dataclass
class Measurement:
    """Measured state: attitude q (paper quaternion), body rate omega (rad/s, body axes) and
    wheel speeds Omega (rad/s, relative to the body, about body x, y, z).
    """

    q: np.ndarray
    omega: np.ndarray
    Omega: np.ndarray


@dataclass
class LawTelemetry:
    """What a law reports besides its voltages.

    Attributes:
        s: sliding variable (rad/s); for PD the same combination d_omega + lambda sigma eps.
        dq: error quaternion q (x) q_d^-1.
        error_angle_rad: rotation angle of dq, rad.
        T_body: torque the law asks the wheels to apply to the body, N m.
        J_hat: inertia estimate (total inertia), 3x3 kg m^2.
        tau_hat: disturbance-torque estimate, body axes, N m.
        saturated: True where the voltage was clipped.
        adapting: True when the estimators were updated this step.
    """

    s: np.ndarray
    dq: np.ndarray
    error_angle_rad: float
    T_body: np.ndarray
    J_hat: np.ndarray
    tau_hat: np.ndarray
    saturated: np.ndarray
    adapting: bool = False
    extra: dict = field(default_factory=dict)


@dataclass
class ControlOutput:
    """Voltages (V, after the limit) and telemetry."""

    e_a: np.ndarray
    telemetry: LawTelemetry


class AttitudeController(Protocol):
    """Interface of every control law."""

    name: str
    period_s: float

    def compute(self, t, measurement, reference) -> ControlOutput:
        """Voltages for this control period (held until the next call)."""

    def reset(self) -> None:
        """Restore the initial estimates (J_hat, tau_hat)."""
