"""How both views draw a steering force: its magnitude and its toolface (numpy only).

One convention for the report and Rerun: a force is drawn as its magnitude (N, >= 0) and its
toolface in degrees in [0, 360) from the high side, clockwise seen down the hole (0 high side,
90 right, 180 low side, 270 left). A signed force without a toolface (the planar advice, or a
command in the build plane) is a build force: > 0 toolface 0, < 0 toolface 180. A signed force
with a toolface ``γ`` has the components (F cos γ, F sin γ) of
:func:`bha_advisor.twin.advisor.force_components`, and is drawn as their magnitude and angle.

The recommended force is the twin's (magnitude and toolface, 3D) where the advisory carries
it, else the planar advice's signed build force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from bha_advisor.text import printable
from bha_advisor.twin.alarms import Severity
from bha_advisor.units import DEG_PER_RAD

FULL_TURN_DEG = 360.0
RATIO_FULL_PCT = 100.0  # the tool's rated curvature
# The flags' colours in both views, by severity (bha_advisor.twin.alarms.SEVERITY)
SEVERITY_RGB: dict[Severity, tuple[int, int, int]] = {
    Severity.ERROR: (214, 39, 40),  # red
    Severity.WARN: (218, 165, 32),  # gold
    Severity.INFO: (120, 120, 120),  # grey
}


def severity_hex(severity: Severity) -> str:
    """The severity's colour as #rrggbb (matplotlib, HTML)."""
    return "#" + "".join(f"{c:02x}" for c in SEVERITY_RGB[severity])


def toolface_deg(toolface_rad: Any) -> Any:
    """A toolface in degrees in [0, 360) (NaN stays NaN); float in, float out."""
    deg = np.mod(np.asarray(toolface_rad, dtype=float) * DEG_PER_RAD, FULL_TURN_DEG)
    deg = np.where(deg >= FULL_TURN_DEG, 0.0, deg)  # mod of a tiny negative rounds up to 360
    return float(deg) if np.ndim(deg) == 0 else deg


def force_polar(force_n: Any, toolface_rad: Any) -> tuple[Any, Any]:
    """(magnitude N, toolface deg in [0, 360)) of a signed force at a toolface (NaN: none).

    NaN force: NaN magnitude and toolface.
    """
    f = np.asarray(force_n, dtype=float)
    g = np.asarray(toolface_rad, dtype=float)
    g0 = np.where(np.isnan(g), 0.0, g)
    build, right = f * np.cos(g0), f * np.sin(g0)
    mag = np.abs(f)  # = hypot(build, right), without its rounding
    tf = np.where(np.isfinite(mag), toolface_deg(np.arctan2(right, build)), np.nan)
    if np.ndim(mag) == 0:
        return float(mag), float(tf)
    return mag, tf


def recommended_polar(planar_force_n: Any, magnitude_n: Any, toolface_rad: Any) -> tuple[Any, Any]:
    """The recommended force as drawn: the twin's ``magnitude_n`` at ``toolface_rad`` where both are
    finite, else the planar advice's signed ``planar_force_n`` (:func:`force_polar`)."""
    m = np.asarray(magnitude_n, dtype=float)
    g = np.asarray(toolface_rad, dtype=float)
    twin = np.isfinite(m) & np.isfinite(g)
    pm, pt = force_polar(planar_force_n, np.nan)
    tm, tt = force_polar(np.where(twin, m, np.nan), np.where(twin, g, np.nan))
    mag, tf = np.where(twin, tm, pm), np.where(twin, tt, pt)
    if np.ndim(mag) == 0:
        return float(mag), float(tf)
    return mag, tf


def _f(m: Any, name: str) -> float:
    """The field ``name`` of a message or record as a float (NaN when it does not carry it)."""
    v = getattr(m, name, None)
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan


def _s(m: Any, name: str) -> str:
    v = getattr(m, name, "")
    return printable(v) if isinstance(v, str) else ""


@dataclass(frozen=True, slots=True)
class AdviceSummary:
    """The latest advice as both views print it, from one advisory's fields (SI, angles in deg).

    Read by the names of ``Advisory.msg`` from a decoded message (the report) or an
    :class:`~bha_advisor.twin.columns.AdvisoryRecord` (Rerun), so the two print the same values.
    """

    md_m: float
    status: int
    advice: str  # the advisory's one-line summary in the driller's words ("" when it has none)
    ratio_pct: float  # the steering ratio to set (0-100 %)
    required_ratio_pct: float  # unclamped: > 100 beyond the tool
    toolface_deg: float  # of the recommended setting, [0, 360): 0 high side, 90 right
    force_n: float  # the recommended force's magnitude (>= 0) ...
    force_toolface_deg: float  # ... at this toolface
    force_max_n: float
    rated_dls_deg_per_30m: float
    target_source: str
    target_build_deg_per_30m: float
    target_turn_deg_per_30m: float
    projected_md_m: float
    projected_inclination_deg: float
    projected_inclination_sigma_deg: float
    projected_azimuth_deg: float
    projected_azimuth_sigma_deg: float
    plan_inclination_deg: float
    plan_azimuth_deg: float
    plan_high_m: float
    plan_right_m: float
    plan_sigma: float
    plan_arc_dls_deg_per_30m: float
    plan_arc_toolface_deg: float
    plan_arc_length_m: float


def advice_summary(m: Any) -> AdviceSummary:
    """The summary of one advisory (a decoded message or an AdvisoryRecord)."""
    md = _f(m, "bit_depth_m")
    if not math.isfinite(md):
        md = _f(m, "survey_md_m")
    force, force_tf = recommended_polar(_f(m, "recommended_force_n"), _f(m, "recommended_force_magnitude_n"),
                                        _f(m, "recommended_toolface_rad"))
    turn = _f(m, "target_turn_rate_deg_per_30m")
    status = getattr(m, "status", 0)
    return AdviceSummary(
        md, int(status) if isinstance(status, int) else 0, _s(m, "advice"),
        _f(m, "recommended_steering_ratio_pct"), _f(m, "required_steering_ratio_pct"),
        toolface_deg(_f(m, "recommended_toolface_rad")), force, force_tf, _f(m, "actuator_force_max_n"),
        _f(m, "tool_rated_dls_deg_per_30m"), _s(m, "target_source"),
        _f(m, "target_build_rate_deg_per_30m"), turn,
        _f(m, "projected_md_at_bit_m"),
        _f(m, "projected_inclination_at_bit_rad") * DEG_PER_RAD,
        _f(m, "projected_inclination_at_bit_sigma_rad") * DEG_PER_RAD,
        toolface_deg(_f(m, "projected_azimuth_at_bit_rad")),
        _f(m, "projected_azimuth_at_bit_sigma_rad") * DEG_PER_RAD,
        _f(m, "plan_inclination_at_bit_rad") * DEG_PER_RAD, toolface_deg(_f(m, "plan_azimuth_at_bit_rad")),
        _f(m, "plan_offset_high_m"), _f(m, "plan_offset_right_m"), _f(m, "plan_offset_sigma"),
        _f(m, "plan_arc_dls_deg_per_30m"), toolface_deg(_f(m, "plan_arc_toolface_rad")),
        _f(m, "plan_arc_length_m"))


def _num(v: float, fmt: str, unit: str = "") -> str:
    return f"{v:{fmt}}{unit}" if math.isfinite(v) else "n/a"


def _pm(value: float, sigma: float) -> str:
    return f"{_num(value, '.2f', '°')} ± {_num(sigma, '.2f', '°')}"


def side(value: float, plus: str, minus: str, unit: str = "m") -> str:
    """``2.10 m high`` / ``0.30 m left``: a signed offset in words."""
    if not math.isfinite(value):
        return "n/a"
    return f"{abs(value):.2f} {unit} {plus if value >= 0.0 else minus}"


def advice_rows(s: AdviceSummary, force_per_n: float = 1.0, force_unit: str = "N",
                depth_per_m: float = 1.0, depth_unit: str = "m") -> list[tuple[str, str]]:
    """(what, value) rows of the latest advice: the report's first box and the Rerun text panel."""
    beyond = math.isfinite(s.required_ratio_pct) and s.required_ratio_pct > RATIO_FULL_PCT
    d, fu = depth_per_m, f" {force_unit}"
    return [
        ("advice", s.advice or "n/a (the advisory carries no advice line)"),
        ("at md", _num(s.md_m * d, ".1f", f" {depth_unit}")),
        ("steering ratio", f"{_num(s.ratio_pct, '.0f', ' %')} at toolface {_num(s.toolface_deg, '.0f', '°')}"
         + (f" (required {s.required_ratio_pct:.0f} %: beyond the tool)" if beyond else "")),
        ("tool rating", _num(s.rated_dls_deg_per_30m, ".2f", " deg/30 m at 100 %")),
        ("force (force-controlled actuator)",
         f"{_num(s.force_n * force_per_n, '.2f', fu)} at toolface {_num(s.force_toolface_deg, '.0f', '°')} "
         f"(max {_num(s.force_max_n * force_per_n, '.2f', fu)})"),
        ("target", f"{s.target_source or 'n/a'}: build {_num(s.target_build_deg_per_30m, '+.2f')}, "
         f"turn {_num(s.target_turn_deg_per_30m, '+.2f')} deg/30 m"),
        ("projected at the bit",
         f"md {_num(s.projected_md_m * d, '.1f', f' {depth_unit}')}: inclination "
         f"{_pm(s.projected_inclination_deg, s.projected_inclination_sigma_deg)}, "
         f"azimuth {_pm(s.projected_azimuth_deg, s.projected_azimuth_sigma_deg)}"),
        ("against the plan",
         f"{side(s.plan_high_m * d, 'high', 'low', depth_unit)}, "
         f"{side(s.plan_right_m * d, 'right', 'left', depth_unit)} ({_num(s.plan_sigma, '.1f', ' σ')}); "
         f"plan {_num(s.plan_inclination_deg, '.2f', '°')} / {_num(s.plan_azimuth_deg, '.2f', '°')}"),
        ("arc back to the plan",
         f"{_num(s.plan_arc_dls_deg_per_30m, '.2f', ' deg/30 m')} at toolface "
         f"{_num(s.plan_arc_toolface_deg, '.0f', '°')} over "
         f"{_num(s.plan_arc_length_m * d, '.0f', f' {depth_unit}')}"),
    ]


def advice_markdown(s: AdviceSummary, status_name: str) -> str:
    """The Rerun advice panel: status and md, the advice line, then the rows of :func:`advice_rows`
    (SI, the force in kN) but the advice and md already said."""
    head = f"**{status_name}** at md {_num(s.md_m, '.1f', ' m')}: {s.advice or 'no advice line'}"
    body = [f"- **{what}**: {value}" for what, value in advice_rows(s, 1e-3, "kN")[2:]]
    return "\n".join([head, *body])
