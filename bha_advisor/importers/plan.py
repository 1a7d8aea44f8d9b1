"""A well plan file: a WITSML 1.4.1 trajectory or a CSV of md, inclination and azimuth.

The same readers, limits and named errors as a survey listing
(:func:`bha_advisor.importers.importer.read_surveys`); a plan needs at least two stations
and no station at 180° (minimum curvature is not defined there).
"""

from __future__ import annotations

from pathlib import Path

from bha_advisor.importers.common import SurveyList
from bha_advisor.importers.importer import read_surveys
from bha_advisor.well.plan import WellPlan, plan_from_stations


def plan_from_surveys(surveys: SurveyList) -> WellPlan:
    """The plan through a parsed station list, tied in at (0, 0, 0) at its first station.

    Raises:
        InvalidInputError: fewer than two stations, or a station minimum curvature refuses.
    """
    st = surveys.stations
    return plan_from_stations([s.md_m for s in st], [s.inclination_rad for s in st],
                              [s.azimuth_rad for s in st], source=f"{surveys.source} (plan)")


def read_plan(path: str | Path, fmt: str = "auto") -> WellPlan:
    """Read a plan file (``auto``, ``witsml`` or ``csv``).

    Raises:
        InputFileError: not a regular file, unreadable or too large.
        InvalidInputError: anything wrong inside, naming the file and the field.
    """
    return plan_from_surveys(read_surveys(path, fmt, "plan file"))
