"""The names of the twin's four calibration parameters, in the order of the calibration state.

The one table of these names: the calibration filter, the saved calibration state, the
parameter table (``calibration.prior_*``, ``calibration.sigma_*``), the Advisory and
CalibrationState messages, the report and the Rerun view take them from here.
"""

from __future__ import annotations

PARAMETER_NAMES = ("steering_gain", "gravity_gain", "build_bias_deg_per_30m", "walk_bias_deg_per_30m")
N_PARAMETERS = len(PARAMETER_NAMES)
# The Advisory message's fields of the calibrated values (each with a ``_sigma`` sibling).
ADVISORY_FIELDS = tuple(f"calibration_{name}" for name in PARAMETER_NAMES)
# The CalibrationConfig fields (and parameters ``calibration.<field>``) of the prior.
PRIOR_FIELDS = tuple(f"prior_{name}" for name in PARAMETER_NAMES)
SIGMA_FIELDS = tuple(f"sigma_{name}" for name in PARAMETER_NAMES)
