"""Run a scenario in process: the plant core and a control law, period by period.

The loop is the same as the ROS graph's, minus DDS: measure (perfect state; docs/model.md,
section Parameters), compute the voltages, hold them for one period (RK4 sub-steps), record.
"""
from dataclasses import dataclass
import time

import numpy as np

from attitude_control.error_kinematics import euler_errors_321
from attitude_control.laws import make_controller, Measurement
from sim_plant.plant import Plant
from .metrics import MetricsAccumulator
from testbed_bringup.plot_history import DecimatingRecorder

CHANNELS = {'t': 1, 'q': 4, 'q_d': 4, 'euler_err': 3, 'omega': 3, 'Omega': 3, 'e_a': 3,
            's': 3, 'J_hat': 6, 'tau_hat': 3, 'tau_d': 3, 'error_angle': 1}


@dataclass
class RunResult:
    """Metrics, the decimated history and run statistics of one scenario."""

    name: str
    metrics: dict
    history: dict
    wall_s: float
    steps: int

    @property
    def steps_per_s(self):
        """Control periods per wall-clock second."""
        return self.steps / self.wall_s if self.wall_s > 0 else float('inf')


def run_scenario(scenario, record=True, capacity=4096):
    """Run a validated :class:`~testbed_bringup.scenario_config.Scenario` to its end."""
    sim = scenario.simulation
    law = make_controller(scenario.controller)
    plant = Plant(scenario.plant, scenario.initial_state.copy(), period_s=sim.period_s,
                  substeps=sim.substeps, disturbance=scenario.disturbance)
    traj = scenario.trajectory
    metrics = MetricsAccumulator(sim.transient_s, scenario.plant.e_max)
    rec = DecimatingRecorder(CHANNELS, capacity) if record else None
    t0 = time.perf_counter()
    n = sim.n_steps
    for k in range(n + 1):
        t = plant.t
        x = plant.flat
        q = np.array(x[0:4])
        meas = Measurement(q=q, omega=np.array(x[4:7]), Omega=np.array(x[7:10]))
        ref = traj.reference(t)
        out = law.compute(t, meas, ref)
        err = euler_errors_321(q, ref.q_d)
        tele = out.telemetry
        metrics.add(t, err, tele.error_angle_rad, out.e_a, meas.Omega)
        if rec is not None:
            J = tele.J_hat
            rec.add(t=t, q=q, q_d=ref.q_d, euler_err=err, omega=meas.omega, Omega=meas.Omega,
                    e_a=out.e_a, s=tele.s,
                    J_hat=(J[0, 0], J[0, 1], J[0, 2], J[1, 1], J[1, 2], J[2, 2]),
                    tau_hat=tele.tau_hat, tau_d=scenario.disturbance(t, x[0:4]),
                    error_angle=tele.error_angle_rad)
        if k < n:
            plant.step(out.e_a)
    wall = time.perf_counter() - t0
    return RunResult(scenario.name, metrics.result(), rec.arrays() if rec else {}, wall, n)
