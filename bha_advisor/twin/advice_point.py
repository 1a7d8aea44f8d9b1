"""The advice line for one operating point (the CLI's predict and steer), from the node's advisor.

One WOB sample, one steering command and one survey station through an
:class:`~bha_advisor.twin.advisor.Advisor` with the calibration off (the physics, as predict
and steer print it), and the advisory's ``advice`` (:func:`bha_advisor.twin.advice.advice_line`):
the same words the node and the replay write.
"""

from __future__ import annotations

import math
from dataclasses import replace

from bha_advisor.model.dimensional import StationaryModel
from bha_advisor.twin.advisor import Advisor, SteeringSample, SurveySample, WobSample
from bha_advisor.twin.columns import advisory_record
from bha_advisor.twin.settings import AdvisorSettings

POINT_STAMP_NS = 1  # the three samples share one stamp
POINT_MD_M = 1000.0  # m: the survey station's md (the physics does not depend on it)


def point_advice(model: StationaryModel, settings: AdvisorSettings, wob_n: float, force_n: float,
                 toolface_rad: float, inclination_rad: float, azimuth_rad: float = 0.0) -> str:
    """The advice line at one operating point (the settings' target; calibration off)."""
    advisor = Advisor(model, replace(settings, calibration_mode="off"))
    advisor.take_wob(WobSample(POINT_STAMP_NS, wob_n, math.nan))
    advisor.take_steering(SteeringSample(POINT_STAMP_NS, force_n, toolface_rad))
    return advisory_record(advisor.on_survey(SurveySample(POINT_STAMP_NS, POINT_MD_M, inclination_rad,
                                                          azimuth_rad))).advice
