"""The simulated testbed: dynamics + disturbance + integrator, stepped one control period.

:class:`Plant` is what the scenario runner and the plant node both drive: ``step(e_a)`` holds
the voltages (clipped to the drivers' limit, as the hardware does) for one period.
"""
import numpy as np

from .disturbances import NoTorque
from .dynamics import from_flat, make_period_stepper, to_flat


class Plant:
    """Rigid body + reaction wheels advanced with RK4 and zero-order-hold voltages.

    Args:
        params: :class:`~sim_plant.dynamics.PlantParams`.
        state: initial :class:`~sim_plant.dynamics.PlantState`.
        period_s: control period (ZOH interval), s.
        substeps: RK4 sub-steps per period.
        disturbance: torque callable ``(t, q) -> tau`` (N m, body axes).
        t0: initial time, s.
    """

    def __init__(self, params, state, period_s=0.01, substeps=5, disturbance=None, t0=0.0):
        self.params = params
        self._step = make_period_stepper(params)
        self.period_s = float(period_s)
        self.substeps = int(substeps)
        self.disturbance = disturbance if disturbance is not None else NoTorque()
        self.t0 = float(t0)
        self.steps = 0
        self._x = to_flat(state)
        self.last_e_a = (0.0, 0.0, 0.0)

    @property
    def t(self):
        """Current simulated time, s (t0 + steps * period, free of summation drift)."""
        return self.t0 + self.steps * self.period_s

    @property
    def state(self):
        """Current :class:`~sim_plant.dynamics.PlantState` (a copy)."""
        return from_flat(self._x)

    @property
    def flat(self):
        """Current flat state [q, omega, Omega] (a copy)."""
        return list(self._x)

    @property
    def wheel_speeds(self):
        """Current wheel speeds relative to the body (Omega_x, Omega_y, Omega_z), rad/s."""
        x = self._x
        return x[7], x[8], x[9]

    def step(self, e_a):
        """Hold the voltages ``e_a`` (V, clipped to +-e_max) for one period and advance."""
        e_max = self.params.e_max
        held = tuple([min(e_max, max(-e_max, float(v))) for v in e_a])
        self._x = self._step(self._x, held, self.t, self.period_s, self.substeps,
                             self.disturbance)
        self.steps += 1
        self.last_e_a = held
        return self.state

    def wheel_torque(self, e_a):
        """Motor torque on the wheels u = c_e e_a - c_d Omega_rel (N m) at the current state."""
        p = self.params
        s = self.state
        W_rel = s.Omega + s.omega if p.damping == 'absolute' else s.Omega
        return p.c_e * np.clip(np.asarray(e_a, dtype=float), -p.e_max, p.e_max) - p.c_d * W_rel
