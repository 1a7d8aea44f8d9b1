"""``bha-advisor steering-response``: is the tool responding to its recorded commands? (bag in, text out)

The bag's steering commands are read back as settings: the ratio is |force| /
``actuator.force_max_n`` (:func:`bha_advisor.model.rss_command.command_ratio`, the inverse of
the importers' conversion) at the message's toolface (a NaN toolface with a non-zero force:
the build plane, 0 for a positive force and 180 deg for a negative one). A zero force with no
toolface is a setting not recorded (what the importers publish when the data have none); a
zero force at a toolface is neutral. A setting holds from the bit depth (the deepest WOB
``bit_depth_m`` so far) at its first message until the next setting's; messages within
SETTING_TOLERANCE_RATIO and SETTING_TOLERANCE_RAD of the setting in effect are the same one.
At each survey the last window is checked by :func:`bha_advisor.twin.response.check_response` against the
params' rating (``actuator.rated_dls_deg_per_30m``), with the assembly's own tendency from the
model at zero force (K_w at the last WOB and the station's inclination; no right-plane
tendency).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from bha_advisor.model.rss_command import RssCommand, command_ratio, wrap_toolface_rad
from bha_advisor.params.table import build_from_params, rated_curvature_per_m
from bha_advisor.rig.wits_sim import samples_from_bag
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample
from bha_advisor.twin.response import (
    DEFAULT_CONFIG,
    STEERING_NO_RESPONSE,
    ResponseConfig,
    Segment,
    Station,
    check_response,
)
from bha_advisor.units import RAD_PER_DEG, curvature_to_dls_deg_per_30m

# A downlinked setting changes in steps of 10 % and several degrees; a force that wanders less
# than this (sensor noise on a force reading) is the same setting, held from its first message.
SETTING_TOLERANCE_RATIO = 0.05
SETTING_TOLERANCE_RAD = 5.0 * RAD_PER_DEG


def setting_of(s: SteeringSample, force_max_n: float) -> RssCommand | None:
    """The setting a steering message carries (None: not recorded; see the module docstring)."""
    if s.force_n == 0.0 and math.isnan(s.toolface_rad):
        return None
    ratio = command_ratio(s.force_n, force_max_n)
    if math.isnan(s.toolface_rad):
        toolface = 0.0 if s.force_n >= 0.0 else math.pi
    else:
        toolface = wrap_toolface_rad(s.toolface_rad if s.force_n >= 0.0 else s.toolface_rad + math.pi)
    return RssCommand(ratio, toolface)


def _same_setting(a: RssCommand | None, b: RssCommand | None) -> bool:
    """Within SETTING_TOLERANCE_RATIO and SETTING_TOLERANCE_RAD (or both not recorded)."""
    if a is None or b is None:
        return a is b
    if max(a.ratio, b.ratio) <= SETTING_TOLERANCE_RATIO:
        return True  # about neutral: the toolface of a near-zero force is noise
    turn = abs(math.remainder(a.toolface_rad - b.toolface_rad, 2.0 * math.pi))
    return abs(a.ratio - b.ratio) <= SETTING_TOLERANCE_RATIO and turn <= SETTING_TOLERANCE_RAD


def check_bag(bag: str | Path, params: Mapping[str, Any], cfg: ResponseConfig = DEFAULT_CONFIG
              ) -> list[dict[str, Any]]:
    """One row per survey that ends a judged window (see the module docstring).

    Raises:
        ParameterError: a bad parameter, by name.
        BagError, ServeError: the bag cannot be read or holds no inputs.
    """
    model, _ = build_from_params(params)
    rated = rated_curvature_per_m(params)
    force_max_n = model.force_max_n
    stations: list[Station] = []
    segments: list[Segment] = []
    deepest = -math.inf
    wob_n = math.nan
    rows: list[dict[str, Any]] = []
    deg30 = curvature_to_dls_deg_per_30m
    for s in samples_from_bag(bag):
        if isinstance(s, WobSample):
            if math.isfinite(s.bit_depth_m):
                deepest = max(deepest, s.bit_depth_m)
            if math.isfinite(s.wob_n):
                wob_n = s.wob_n
        elif isinstance(s, SteeringSample):
            if not math.isfinite(s.force_n) or math.isinf(s.toolface_rad):
                continue
            setting = setting_of(s, force_max_n)
            if segments and _same_setting(segments[-1].command, setting):
                continue
            if segments:
                prev = segments[-1]
                segments[-1] = Segment(prev.md_from_m, deepest, prev.command)
            segments.append(Segment(deepest, math.inf, setting))
        elif isinstance(s, SurveySample):
            if stations and not s.md_m > stations[-1].md_m:
                continue  # survey QC is the twin's; a station not below the last adds no interval
            stations.append(Station(s.md_m, s.inclination_rad, s.azimuth_rad))
            base = 0.0
            if math.isfinite(wob_n):
                base = float(model.curvature_terms(wob_n, s.inclination_rad).weight_per_m)
            v = check_response(stations, segments, rated, (base, 0.0), cfg)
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
