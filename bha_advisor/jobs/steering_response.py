"""``bha-advisor steering-response``: is the tool responding to its recorded commands? (bag in, text out)

The bag's inputs go through :class:`bha_advisor.twin.response.ResponseMonitor` (the check an
advisor runs; :class:`bha_advisor.twin.response.ResponseTracker` inside): the steering
commands are read back as settings (the ratio is |force| / ``actuator.force_max_n``, the
inverse of the importers' conversion; a zero force with no toolface is a setting not
recorded, what the importers publish when the data have none), each held from the bit depth
(the deepest WOB ``bit_depth_m``) at its first message. At each survey the last window is
checked by :func:`bha_advisor.twin.response.check_response` against the
params' rating (``actuator.rated_dls_deg_per_30m``), with the assembly's own tendency from the
model at zero force (K_w at the last WOB and the station's inclination; no right-plane
tendency).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from bha_advisor.params.table import build_from_params, rated_curvature_per_m
from bha_advisor.rig.wits_sim import samples_from_bag
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample
from bha_advisor.twin.response import (
    DEFAULT_CONFIG,
    STEERING_NO_RESPONSE,
    ResponseConfig,
    ResponseMonitor,
)
from bha_advisor.units import curvature_to_dls_deg_per_30m


def check_bag(bag: str | Path, params: Mapping[str, Any], cfg: ResponseConfig = DEFAULT_CONFIG
              ) -> list[dict[str, Any]]:
    """One row per survey that ends a judged window (see the module docstring).

    Raises:
        ParameterError: a bad parameter, by name.
        BagError, ServeError: the bag cannot be read or holds no inputs.
    """
    model, _ = build_from_params(params)
    monitor = ResponseMonitor(model, rated_curvature_per_m(params), cfg)
    rows: list[dict[str, Any]] = []
    deg30 = curvature_to_dls_deg_per_30m
    for s in samples_from_bag(bag):
        if isinstance(s, WobSample):
            monitor.wob(s.wob_n, s.bit_depth_m)
        elif isinstance(s, SteeringSample):
            monitor.steering(s.force_n, s.toolface_rad)
        elif isinstance(s, SurveySample):
            v = monitor.survey(s.md_m, s.inclination_rad, s.azimuth_rad)
            if v is None:
                continue
            rows.append({"survey_md_m": s.md_m, "stamp_ns": s.stamp_ns, "window_from_m": v.window_from_m,
                         "window_to_m": v.md_m, "intervals": v.intervals,
                         "settings": [{"since_md_m": g.md_from_m,
                                       "ratio": None if g.command is None else g.command.ratio,
                                       "toolface_deg": None if g.command is None
                                       else math.degrees(g.command.toolface_rad)} for g in v.segments],
                         "expected_build_deg_per_30m": deg30(v.expected_per_m[0]),
                         "expected_right_deg_per_30m": deg30(v.expected_per_m[1]),
                         "measured_build_deg_per_30m": deg30(v.measured_per_m[0]),
                         "measured_right_deg_per_30m": deg30(v.measured_per_m[1]),
                         "sigma_build_deg_per_30m": deg30(v.measured_sigma_per_m[0]),
                         "sigma_right_deg_per_30m": deg30(v.measured_sigma_per_m[1]),
                         "z_short": v.z_short, "z_side": v.z_side,
                         "flag": STEERING_NO_RESPONSE if v.no_response else "", "reason": v.reason})
    return rows


def lines(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Human-readable lines: one per judged survey."""
    if not rows:
        return ["no recorded steering command with a surveyed interval (a zero force is not judged)"]
    return [f"survey {r['survey_md_m']:.1f} m: {r['flag'] or 'responding'}: {r['reason']}" for r in rows]
