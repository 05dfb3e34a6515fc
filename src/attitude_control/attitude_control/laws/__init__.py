"""Attitude control laws behind one interface (:class:`~.base.AttitudeController`).

* :mod:`.sliding_mode` - SMC with actuator dynamics (corrected Eqs. 34-35), optionally with
  disturbance estimation (Eq. 40b) and inertia adaptation (corrected Eqs. 36-40);
* :mod:`.sliding_law` - that family's arithmetic of one period, written once: run by the
  interpreter (the readable path) or compiled with numba (the fast path), bit for bit the same;
* :mod:`.adaptation` - the estimators' state, safeguards and inertia set;
* :mod:`.pd` - quaternion PD with gyroscopic and feed-forward terms, the baseline;
* :mod:`.actuator` - the motor-model inversion torque -> voltage shared by all laws;
* :mod:`.factory` - build a law from validated parameters by name.
"""
from .base import AttitudeController, ControlOutput, LawTelemetry, Measurement  # noqa: F401
from .factory import CONTROLLER_NAMES, make_controller  # noqa: F401
