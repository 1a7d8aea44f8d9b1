"""Hindcast: the honest score of the twin, one survey interval at a time (docs/model.md §7).

At each new survey, *before* the calibration update, the inclination and azimuth projected
from the previous survey are compared with the measured ones, for three predictors on the
same intervals:

- ``calibrated``: the twin with the parameters it had learnt so far;
- ``uncalibrated``: the same projection with the prior parameters (physics only);
- ``constant_rate``: the previous interval's measured build and turn held (a driller's hand
  projection, welleng's ``project_ahead``).

The 2 sigma coverage is the fraction of the calibrated errors (inclination and azimuth
counted separately) inside twice their predicted sigma; near 0.95 when the sigmas are
honest. The predicted sigma includes the noise of both stations.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from bha_advisor.units import DEG_PER_RAD
from bha_advisor.well.geometry import wrap_angle

PREDICTORS = ("calibrated", "uncalibrated", "constant_rate")
COVERAGE_SIGMAS = 2.0


@dataclass(frozen=True)
class HindcastRecord:
    """One interval: measured and projected attitudes at md_to (rad), calibrated sigmas (rad)."""

    md_from_m: float
    md_to_m: float
    measured_inclination_rad: float
    measured_azimuth_rad: float
    inclination_rad: tuple[float, float, float]  # calibrated, uncalibrated, constant rate
    azimuth_rad: tuple[float, float, float]
    inclination_sigma_rad: float
    azimuth_sigma_rad: float

    def inclination_errors_deg(self) -> tuple[float, ...]:
        return tuple((p - self.measured_inclination_rad) * DEG_PER_RAD for p in self.inclination_rad)

    def azimuth_errors_deg(self) -> tuple[float, ...]:
        """Azimuth errors wrapped across north (deg)."""
        return tuple(wrap_angle(p - self.measured_azimuth_rad) * DEG_PER_RAD for p in self.azimuth_rad)

    def to_json(self) -> dict[str, Any]:
        return {
            "md_from_m": self.md_from_m,
            "md_to_m": self.md_to_m,
            "inclination_error_deg": dict(zip(PREDICTORS, self.inclination_errors_deg(), strict=True)),
            "azimuth_error_deg": dict(zip(PREDICTORS, self.azimuth_errors_deg(), strict=True)),
            "inclination_sigma_deg": self.inclination_sigma_rad * DEG_PER_RAD,
            "azimuth_sigma_deg": self.azimuth_sigma_rad * DEG_PER_RAD,
        }


def _rms(values: Sequence[float]) -> float:
    return math.sqrt(sum(v * v for v in values) / len(values)) if values else math.nan


def summarize(records: Sequence[HindcastRecord]) -> dict[str, Any]:
    """The ``hindcast`` block of summary.json (exact names; NaN without intervals)."""
    inc = [r.inclination_errors_deg() for r in records]
    azi = [r.azimuth_errors_deg() for r in records]
    inside = 0
    for r, ei, ea in zip(records, inc, azi, strict=True):
        inside += abs(ei[0]) <= COVERAGE_SIGMAS * r.inclination_sigma_rad * DEG_PER_RAD
        inside += abs(ea[0]) <= COVERAGE_SIGMAS * r.azimuth_sigma_rad * DEG_PER_RAD
    return {
        "intervals": len(records),
        "rms_inclination_error_deg": {name: _rms([e[k] for e in inc]) for k, name in enumerate(PREDICTORS)},
        "rms_azimuth_error_deg": {name: _rms([e[k] for e in azi]) for k, name in enumerate(PREDICTORS)},
        "coverage_2sigma": inside / (2 * len(records)) if records else math.nan,
    }


def table(block: dict[str, Any]) -> str:
    """The hindcast block as a small table (deg)."""
    lines = [
        f"hindcast over {block['intervals']} survey intervals (RMS error of the next-survey projection, deg)",
        f"{'predictor':<16}{'inclination':>12}{'azimuth':>10}",
    ]
    for name in PREDICTORS:
        lines.append(
            f"{name:<16}{block['rms_inclination_error_deg'][name]:>12.4f}"
            f"{block['rms_azimuth_error_deg'][name]:>10.4f}"
        )
    lines.append(f"2 sigma coverage (calibrated): {block['coverage_2sigma']:.3f}")
    return "\n".join(lines)
