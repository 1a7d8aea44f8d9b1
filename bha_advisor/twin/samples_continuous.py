"""The continuous inclination sample: one MWD reading while drilling (not a survey station).

MWD continuous inclination (and azimuth) arrives every 0.2-1 m of hole, much denser and
noisier than the surveys, and is read by a sensor some metres behind the bit: ``md_m`` is
the sensor's depth at the reading, never the bit's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class ContinuousInclinationSample:
    """Inclination (rad) and azimuth (rad, NaN when the reading has none) at the sensor's md (m)."""

    stamp_ns: int
    md_m: float
    inclination_rad: float
    azimuth_rad: float = math.nan
    stamp_problem: str = ""  # set by the conversion: a header stamp out of range (rejected)
