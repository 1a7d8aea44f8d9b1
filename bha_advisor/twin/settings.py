"""The pure advisor's settings: thresholds and targets (SI units, stamp-based times).

The ROS parameter table (:mod:`bha_advisor.io.params`) maps its parameters onto these fields;
the settings know nothing of parameters or files.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class AdvisorSettings:
    """Settings of the pure advisor (SI units, stamp-based times)."""

    target_build_rate_deg_per_30m: float = 0.0
    project_survey_to_bit: bool = False
    sensor_to_bit_m: float = 15.0
    wob_stale_s: float = 10.0
    force_stale_s: float = 10.0
    survey_stale_s: float = 7200.0
    max_input_rate_hz: float = 5000.0
