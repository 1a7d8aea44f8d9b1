"""``bha-advisor steering-response``: is the tool responding to its recorded commands? (bag in, text out)

The bag's steering commands are read back as settings: the ratio is |force| /
``actuator.force_max_n`` (:func:`bha_advisor.model.rss_command.command_ratio`, the inverse of
the importers' conversion) at the message's toolface (a NaN toolface: the build plane, 0 for a
positive force and 180 deg for a negative one). A setting holds from the bit depth (the
deepest WOB ``bit_depth_m`` so far) at its first message until the next setting's. At each
survey, every setting whose hole has been surveyed is checked by
:func:`bha_advisor.twin.response.check_response` against the params' rating
(``actuator.rated_dls_deg_per_30m``), with the assembly's own tendency taken from the model
at zero force (K_w at the last WOB and the station's inclination; no right-plane tendency). A
zero force (no setting, or neutral) commands nothing and is not judged.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bha_advisor.model.rss_command import RssCommand, command_ratio, wrap_toolface_rad
from bha_advisor.params.table import build_from_params, rated_curvature_per_m
from bha_advisor.rig.wits_sim import samples_from_bag
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample
from bha_advisor.twin.response import STEERING_NO_RESPONSE, ResponseConfig, Station, check_response
from bha_advisor.units import curvature_to_dls_deg_per_30m


@dataclass
class _Span:
    command: RssCommand
    since_md_m: float
    until_md_m: float = math.inf
    judged_to_md_m: float = -math.inf  # the last station of its last verdict


def _command(s: SteeringSample, force_max_n: float) -> RssCommand:
    ratio = command_ratio(s.force_n, force_max_n)
    if math.isnan(s.toolface_rad):
        toolface = 0.0 if s.force_n >= 0.0 else math.pi
    else:
        toolface = wrap_toolface_rad(s.toolface_rad if s.force_n >= 0.0 else s.toolface_rad + math.pi)
    return RssCommand(ratio, toolface)


DEFAULT_CONFIG = ResponseConfig()


def check_bag(bag: str | Path, params: Mapping[str, Any], cfg: ResponseConfig = DEFAULT_CONFIG
              ) -> list[dict[str, Any]]:
    """One row per survey that adds an interval to a judged setting (see the module docstring).

    Raises:
        ParameterError: a bad parameter, by name.
        BagError, ServeError: the bag cannot be read or holds no inputs.
    """
    model, _ = build_from_params(params)
    rated = rated_curvature_per_m(params)
    force_max_n = model.force_max_n
    stations: list[Station] = []
    spans: list[_Span] = []
    deepest = -math.inf
    wob_n = math.nan
    last: tuple[float, float] | None = None
    rows: list[dict[str, Any]] = []
    for s in samples_from_bag(bag):
        if isinstance(s, WobSample):
            if math.isfinite(s.bit_depth_m):
                deepest = max(deepest, s.bit_depth_m)
            if math.isfinite(s.wob_n):
                wob_n = s.wob_n
        elif isinstance(s, SteeringSample):
            if not math.isfinite(s.force_n):
                continue
            key = (s.force_n, s.toolface_rad)
            if last is not None and (key == last or (math.isnan(key[1]) and math.isnan(last[1])
                                                     and key[0] == last[0])):
                continue
            last = key
            if spans:
                spans[-1].until_md_m = deepest
            spans.append(_Span(_command(s, force_max_n), deepest))
        elif isinstance(s, SurveySample):
            if stations and not s.md_m > stations[-1].md_m:
                continue  # survey QC is the twin's; a station not below the last adds no interval
            stations.append(Station(s.md_m, s.inclination_rad, s.azimuth_rad))
            base = 0.0
            if math.isfinite(wob_n):
                base = float(model.curvature_terms(wob_n, s.inclination_rad).weight_per_m)
            for span in spans:
                v = check_response(stations, span.command, span.since_md_m, rated, (base, 0.0),
                                   span.until_md_m, cfg)
                if v is None or v.md_m == span.judged_to_md_m:
                    continue  # no new interval under this setting
                span.judged_to_md_m = v.md_m
                deg30 = curvature_to_dls_deg_per_30m
                rows.append({"survey_md_m": s.md_m, "stamp_ns": s.stamp_ns, "since_md_m": span.since_md_m,
                             "last_station_md_m": v.md_m, "window_from_m": v.window_from_m,
                             "intervals": v.intervals,
                             "ratio": v.command.ratio, "toolface_deg": math.degrees(v.command.toolface_rad),
                             "expected_build_deg_per_30m": deg30(v.expected_per_m[0]),
                             "expected_right_deg_per_30m": deg30(v.expected_per_m[1]),
                             "measured_build_deg_per_30m": deg30(v.measured_per_m[0]),
                             "measured_right_deg_per_30m": deg30(v.measured_per_m[1]),
                             "sigma_build_deg_per_30m": deg30(v.measured_sigma_per_m[0]),
                             "sigma_right_deg_per_30m": deg30(v.measured_sigma_per_m[1]),
                             "z_short": v.z_short, "z_side": v.z_side,
                             "flag": STEERING_NO_RESPONSE if v.no_response else "",
                             "reason": v.reason})
    return rows


def lines(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Human-readable lines: one per judged survey."""
    if not rows:
        return ["no recorded steering command with a surveyed interval (a zero force is not judged)"]
    return [f"survey {r['survey_md_m']:.1f} m: {r['flag'] or 'responding'}: {r['reason']}" for r in rows]
