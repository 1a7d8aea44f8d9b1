"""Survey quality control: which stations the calibration may learn from, and why not.

Pure (docs/model.md §7). A blunder in a survey file is caught here, before the filter, by what
it is, not by how surprising it is (the filter has no innovation gate):

- a value out of range or not finite (:func:`bha_advisor.twin.limits.survey_problem`, the one
  home of the value rules);
- a station that repeats the last accepted one where the hole was curving: the same
  inclination and azimuth to :data:`REPEAT_TOLERANCE_RAD`, deeper, after an interval that
  changed the attitude. A measured station does not repeat its neighbour to the last digit
  in a curve; a *projection* to TD (or a definitive survey carried to TD) does: the last
  Volve F-9 A 8 1/2 in station, at 1206 m, repeats 1181 m after a turn. In a straight hold
  (the interval before repeats too) a repeat is what the hole does, and in a near-vertical
  hole (inclination below :data:`VERTICAL_INCLINATION_RAD`) the azimuth means nothing: neither
  is called a repeat.

An md that does not increase is named where the order is known: the advisor refuses it
against its last station (``SURVEY_MD_BACKWARDS``), or takes it as a new reference after
repeated refusals, and the filter then re-anchors there and says so
(:func:`bha_advisor.twin.calibration.update`).

:func:`check_station` returns ``""`` for a station to use, else the reason, naming the md and
what is wrong.
"""

from __future__ import annotations

import math

from bha_advisor.twin.limits import fmt, survey_problem
from bha_advisor.units import DEG_PER_RAD, RAD_PER_DEG

REPEAT_TOLERANCE_RAD = 1e-9  # inclination and azimuth this close to the last station: a repeat
VERTICAL_INCLINATION_RAD = 0.5 * RAD_PER_DEG  # below: the azimuth is undefined, no repeat test


def _same_attitude(a: tuple[float, float, float], b: tuple[float, float, float]) -> bool:
    return (abs(a[1] - b[1]) <= REPEAT_TOLERANCE_RAD
            and abs(math.remainder(a[2] - b[2], 2.0 * math.pi)) <= REPEAT_TOLERANCE_RAD)


def check_station(
    md_m: float,
    inclination_rad: float,
    azimuth_rad: float,
    last: tuple[float, float, float] | None,
    before: tuple[float, float, float] | None = None,
) -> str:
    """Why the calibration must not use a station (``""``: use it).

    Args:
        md_m, inclination_rad, azimuth_rad: The station.
        last: (md, inclination, azimuth) of the last accepted station, or None.
        before: The accepted station before ``last``, or None.
    """
    problem = survey_problem(md_m, inclination_rad, azimuth_rad)
    if problem:
        return f"survey station at md {fmt(md_m)} m rejected: {problem}"
    if last is None or before is None or not md_m > last[0]:
        return ""
    new = (md_m, inclination_rad, azimuth_rad)
    if (_same_attitude(new, last) and not _same_attitude(last, before)
            and inclination_rad >= VERTICAL_INCLINATION_RAD):
        return (f"survey station at md {fmt(md_m)} m rejected: it repeats the station at md {fmt(last[0])} m "
                f"(inclination {inclination_rad * DEG_PER_RAD:.2f} deg, azimuth "
                f"{azimuth_rad * DEG_PER_RAD:.2f} deg to the last digit) after a curve: a projection, not a "
                "measurement")
    return ""
