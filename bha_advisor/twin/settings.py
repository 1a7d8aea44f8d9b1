"""The pure advisor's settings: thresholds and targets (SI units, stamp-based times).

The ROS parameter table (:mod:`bha_advisor.params.table`) maps its parameters onto these fields;
the settings know nothing of parameters or files.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from bha_advisor.twin.assimilation import TwinConfig
from bha_advisor.well.plan import WellPlan

CALIBRATION_MODES = ("off", "online")  # off: physics-only advisories, no twin
TARGET_MODES = ("rate", "attitude")  # rate: build + turn rate; attitude: inclination + azimuth at an md
TVD_BELOW_FIRST_STATION = "TVD below the first station"  # the twin's TVDs without a datum
DEFAULT_PLAN_LOOK_AHEAD_M = 30.0  # m: the arc back reaches the plan's direction this far along it
DEFAULT_OFF_PLAN_SIGMA = 3.0  # the projected bit is off the plan beyond this many sigma of its position


@dataclass(frozen=True)
class AdvisorSettings:
    """Settings of the pure advisor (SI units, stamp-based times)."""

    target_build_rate_deg_per_30m: float = 0.2  # the thesis case study's target (deg/30 m)
    project_survey_to_bit: bool = False
    sensor_to_bit_m: float = 15.0
    wob_stale_s: float = 10.0
    force_stale_s: float = 10.0
    survey_stale_s: float = 7200.0
    max_input_rate_hz: float = 5000.0
    max_stamp_lead_s: float = 86400.0  # a stamp further ahead of "now" is implausible
    max_wall_clock_lead_s: float = 31_622_400.0  # live only: ahead of the wall clock (366 d; 0 off)
    stamp_resync_after: int = 10  # consecutive order/lead rejections on one input before a resync
    # The twin (docs/model.md §7-8): calibration mode, its configuration, and the target.
    calibration_mode: str = "off"
    twin: TwinConfig = field(default_factory=TwinConfig)
    target_mode: str = "rate"
    target_turn_rate_deg_per_30m: float = 0.0
    target_md_m: float = 0.0
    target_inclination_rad: float = 0.0
    target_azimuth_rad: float = 0.0
    tvd_datum: str = TVD_BELOW_FIRST_STATION  # what the projected TVDs are measured from, in words
    # The well plan (None: none): with the twin on, the target is the plan (docs/plan.md).
    plan: WellPlan | None = field(default=None, compare=False)
    plan_look_ahead_m: float = DEFAULT_PLAN_LOOK_AHEAD_M
    off_plan_sigma: float = DEFAULT_OFF_PLAN_SIGMA
