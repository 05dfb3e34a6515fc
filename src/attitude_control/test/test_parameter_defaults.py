"""Defaults of the pure cores' dataclasses agree with the node schemas, the one description of
each parameter: a dataclass default that drifts from its parameter's (a second copy changed on
one side) fails here. The schemas take their defaults from RuntimeConfig, Bounds, ImuLimits and
the same-unit fields of MekfParams; the other dataclass defaults below are compared.
"""
import dataclasses

import pytest

from attitude_control.controller_config import controller_config
from attitude_control.controller_runtime import RuntimeConfig
from attitude_control.controller_schema import parameter_values, runtime_config
from attitude_control.controller_schema import SCHEMA as CONTROLLER
from attitude_control.estimation.estimator_schema import SCHEMA as ESTIMATOR
from attitude_control.estimation.estimator_schema import estimator_config
from attitude_control.estimation.imu_checks import ImuLimits
from attitude_control.estimation.mekf import MekfParams
from attitude_control.laws.actuator import ActuatorModel
from attitude_control.laws.adaptation import AdaptationParams
from attitude_control.laws.pd import PDGains
from attitude_control.laws.sliding_mode import SlidingGains

#: Dataclass defaults that are not the node's, and why.
NOT_THE_NODES = {
    (AdaptationParams, 'J_hat_max'): 'inf: the estimators without an upper bound; the node '
                                     'bounds the inertia estimate (controller.J_hat_max_kg_m2)',
    (MekfParams, 'gyro_max_rad_s'): "the filter alone; the node gives it the input check's "
                                    'limit (gyro_max_rad_s)',
}
LAB = {'controller.type': 'adaptive_sliding', 'controller.J_w_kg_m2': [0.00172] * 3,
       'controller.T_m_s': [5.9935] * 3, 'controller.K_G_rad_per_s_V': [28.053] * 3,
       'controller.e_max_V': 40.0, 'trajectory.type': 'hold',
       'controller.J_hat0_kg_m2': [0.4, 0.0, 0.0, 0.0, 3.3, 0.0, 0.0, 0.0, 3.4]}


def _defaults(cls):
    return {f.name: f.default for f in dataclasses.fields(cls)
            if f.default is not dataclasses.MISSING}


def test_law_dataclass_defaults_are_the_controller_nodes():
    cfg = controller_config(parameter_values(LAB))      # every optional key: the schema's
    built = {SlidingGains: cfg.gains, AdaptationParams: cfg.adaptation, PDGains: cfg.pd,
             ActuatorModel: cfg.actuator}
    compared = 0
    for cls, obj in built.items():
        for name, default in _defaults(cls).items():
            if (cls, name) in NOT_THE_NODES:
                assert getattr(obj, name) != default, (cls.__name__, name)   # (still differs)
                continue
            assert getattr(obj, name) == default, (cls.__name__, name)
            compared += 1
    assert compared >= 8


def test_runtime_config_defaults_are_the_controller_nodes():
    values = parameter_values(LAB)
    assert runtime_config(values, values['controller.lambda_per_s']) == RuntimeConfig()


def test_estimator_dataclass_defaults_are_the_estimator_nodes():
    """(A MekfParams field the node does not set keeps its default and passes trivially.)"""
    cfg = estimator_config(ESTIMATOR.defaults())
    assert cfg.limits == ImuLimits()
    for name, default in _defaults(MekfParams).items():
        got = getattr(cfg.mekf, name)
        if (MekfParams, name) in NOT_THE_NODES:
            assert got != default, name
        elif isinstance(default, float):             # (deg -> rad on the node's side)
            assert got == pytest.approx(default, rel=1e-15), name
        else:
            assert got == default, name


def test_the_controller_schema_takes_the_supervisor_defaults_from_runtime_config():
    for name, field in (('input_timeout_s', 'input_timeout_s'),
                        ('wheel_speed_limit_rad_s', 'wheel_speed_limit_rad_s'),
                        ('auto_arm', 'auto_arm'), ('controller.lambda_per_s', 'lam')):
        assert CONTROLLER[name].default == getattr(RuntimeConfig, field), name
