"""Build a control law by name from a validated
:class:`~attitude_control.controller_config.ControllerConfig`.
"""
from .pd import QuaternionPDController
from .sliding_mode import SlidingModeController

CONTROLLER_NAMES = ('smc', 'smc_disturbance', 'adaptive_sliding', 'pd')


def make_controller(cfg):
    """The law named ``cfg.type``.

    * ``smc``: SMC with actuator dynamics, J_hat fixed at J_hat0, no estimator (Figs. 1, 2, 4);
    * ``smc_disturbance``: SMC + disturbance estimation tau_hat (Fig. 3);
    * ``adaptive_sliding``: inertia adaptation + disturbance estimation (Figs. 5, 6; the
      disturbance estimator can be switched off with Gamma1 -> see the scenario files);
    * ``pd``: quaternion PD baseline.
    """
    if cfg.type == 'pd':
        return QuaternionPDController('pd', cfg.actuator, cfg.J_hat0, cfg.pd, cfg.period_s)
    if cfg.type not in CONTROLLER_NAMES:
        raise ValueError(f'unknown controller {cfg.type!r}; expected one of '
                         f'{", ".join(CONTROLLER_NAMES)}')
    return SlidingModeController(
        cfg.type, cfg.actuator, cfg.J_hat0, cfg.gains, cfg.period_s, adaptation=cfg.adaptation,
        adapt_inertia=cfg.type == 'adaptive_sliding',
        adapt_disturbance=cfg.type in ('smc_disturbance', 'adaptive_sliding')
        and getattr(cfg, 'disturbance_estimation', True))
