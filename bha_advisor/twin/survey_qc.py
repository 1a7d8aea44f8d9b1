"""Survey quality control: which stations the calibration may learn from, and why not.

Pure (docs/model.md §7). A blunder in a survey file is caught here, before the filter, by what
it is, not by how surprising it is (the filter has no innovation gate):

- a value out of range or not finite (:func:`bha_advisor.twin.limits.survey_problem`, the one
  home of the value rules);
- an md that does not increase beyond the last accepted station;
- a station that repeats the last accepted one: the same inclination and azimuth to
  :data:`REPEAT_TOLERANCE_RAD`, deeper. A measured station never repeats its neighbour to the
  last digit; a *projection* to TD (or a definitive survey carried to TD) does: the last
  Volve F-9 A 8 1/2 in station, at 1206 m, repeats 1181 m. In a near-vertical hole
  (inclination below :data:`VERTICAL_INCLINATION_RAD`) the azimuth means nothing, so
  stations there are never called repeats.

:func:`check_station` returns ``""`` for a station to use, else the reason, naming the md and
what is wrong.
"""

from __future__ import annotations

import math

from bha_advisor.twin.limits import fmt, survey_problem
from bha_advisor.units import DEG_PER_RAD, RAD_PER_DEG

REPEAT_TOLERANCE_RAD = 1e-9  # inclination and azimuth this close to the last station: a repeat
VERTICAL_INCLINATION_RAD = 0.5 * RAD_PER_DEG  # below: the azimuth is undefined, no repeat test


def check_station(
    md_m: float,
    inclination_rad: float,
    azimuth_rad: float,
    last: tuple[float, float, float] | None,
) -> str:
    """Why the calibration must not use a station (``""``: use it).

    Args:
        md_m, inclination_rad, azimuth_rad: The station.
        last: (md, inclination, azimuth) of the last accepted station, or None.
    """
    problem = survey_problem(md_m, inclination_rad, azimuth_rad)
    if problem:
        return f"survey station at md {fmt(md_m)} m rejected: {problem}"
    if last is None:
        return ""
    md0, inc0, azi0 = last
    if not md_m > md0:
        return (f"survey station at md {fmt(md_m)} m rejected: md does not increase beyond the last "
                f"accepted station at {fmt(md0)} m")
    same_inc = abs(inclination_rad - inc0) <= REPEAT_TOLERANCE_RAD
    d_azi = abs(math.remainder(azimuth_rad - azi0, 2.0 * math.pi))
    if same_inc and d_azi <= REPEAT_TOLERANCE_RAD and inclination_rad >= VERTICAL_INCLINATION_RAD:
        return (f"survey station at md {fmt(md_m)} m rejected: it repeats the station at md {fmt(md0)} m "
                f"(inclination {inclination_rad * DEG_PER_RAD:.2f} deg, azimuth "
                f"{azimuth_rad * DEG_PER_RAD:.2f} deg to the last digit): a projection, not a measurement")
    return ""
