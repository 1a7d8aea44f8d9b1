"""The ``plan`` block of a replay's summary: where each survey station stands against the plan.

Per survey station of the bag (in stamp order; a repeated or shallower md, or a non-finite
or out-of-range value, is left out and counted): its position by minimum curvature, tied to
the plan at the first station (that station is placed on the plan's point of the same md:
the bag carries no absolute position), the distance to the plan split high/low and
left/right (m, and σ of the station's position from the survey noise,
:func:`bha_advisor.well.plan.station_position_sigmas`), and the one arc from the station's
attitude back onto the plan's direction ``look_ahead_m`` further along it (DLS deg/30 m,
toolface deg in [0, 360): 0 high side, 90 right). docs/plan.md describes it.
"""

from __future__ import annotations

import contextlib
import math
from pathlib import Path
from typing import Any

import numpy as np

from bha_advisor.bag.bags import BagReadReport, read_messages
from bha_advisor.msgs.messages import ADVISORY_TYPE, SURVEY_TYPE, survey_from_msg
from bha_advisor.text import printable
from bha_advisor.units import DEG_PER_RAD, DLS_COURSE_30M_M
from bha_advisor.well.plan import (
    WellPlan,
    arc_back,
    high_right,
    offset_from_plan,
    point_at,
    sigma_along,
    station_position_sigmas,
)
from bha_advisor.well.survey import minimum_curvature

PLAN_KEY = "plan"  # the block's name in summary.json
FULL_TURN_DEG = 360.0


def bag_stations(bag: str | Path) -> tuple[list[tuple[float, float, float]], dict[str, int]]:
    """The usable survey stations (md m, inclination, azimuth rad) of a bag, and what was left out."""
    samples = []
    for m in read_messages(bag, BagReadReport(str(bag))):
        if m.type_name == SURVEY_TYPE:
            with contextlib.suppress(Exception):  # a crafted payload: the replay reports the bag's damage
                samples.append(survey_from_msg(m.decode()))
    samples.sort(key=lambda s: s.stamp_ns)
    out: list[tuple[float, float, float]] = []
    left: dict[str, int] = {}
    for s in samples:
        vals = (s.md_m, s.inclination_rad, s.azimuth_rad)
        finite = all(math.isfinite(v) for v in vals)
        if s.stamp_problem or not finite or not 0.0 <= s.inclination_rad < math.pi:
            left["invalid station"] = left.get("invalid station", 0) + 1
        elif out and s.md_m <= out[-1][0]:
            left["md not increasing (repeat)"] = left.get("md not increasing (repeat)", 0) + 1
        else:
            out.append(vals)
    return out, left


def bit_projections(advisories: Path) -> dict[float, Any]:
    """Per survey md, the first advisory of a replay that projects from it to the bit with a position."""
    out: dict[float, Any] = {}
    for m in read_messages(advisories, BagReadReport(str(advisories))):
        if m.type_name != ADVISORY_TYPE:
            continue
        with contextlib.suppress(Exception):  # the replay's own file: a record it cannot decode is left out
            a = m.decode()
            if a.survey_md_m not in out and all(math.isfinite(v) for v in (
                    a.projected_md_at_bit_m, a.projected_north_at_bit_m, a.projected_tvd_at_bit_m,
                    a.projected_inclination_at_bit_rad, a.projected_azimuth_at_bit_rad)):
                out[a.survey_md_m] = a
    return out


def _bit_entry(plan: WellPlan, a: Any, station_md_m: float, origin: np.ndarray, cov: np.ndarray,
               look_ahead_m: float) -> dict[str, Any]:
    """The projected bit against the plan: the twin's position moved into the plan's frame, its σ
    the station's plus the projected angle σ over the projected length (half of it, as a chord)."""
    q = origin + np.array([a.projected_north_at_bit_m, a.projected_east_at_bit_m, a.projected_tvd_at_bit_m])
    inc, azi = float(a.projected_inclination_at_bit_rad), float(a.projected_azimuth_at_bit_rad)
    bare = offset_from_plan(plan, q)
    h, r = high_right(bare.plan_inclination_rad, bare.plan_azimuth_rad)
    half = 0.5 * max(float(a.projected_md_at_bit_m) - station_md_m, 0.0)
    sh = math.sqrt(float(h @ cov @ h) + (half * float(a.projected_inclination_at_bit_sigma_rad)) ** 2)
    sr = math.sqrt(float(r @ cov @ r)
                   + (half * float(a.projected_azimuth_at_bit_sigma_rad) * math.sin(inc)) ** 2)
    off = offset_from_plan(plan, q, sh if sh > 0.0 else math.nan, sr if sr > 0.0 else math.nan)
    arc = arc_back(plan, off.plan_md_m, inc, azi, look_ahead_m)
    return {"md_m": float(a.projected_md_at_bit_m), "inclination_deg": inc * DEG_PER_RAD,
            "azimuth_deg": (azi * DEG_PER_RAD) % FULL_TURN_DEG, "plan_md_m": off.plan_md_m,
            "high_m": off.high_m, "right_m": off.right_m, "along_m": off.along_m,
            "distance_m": off.distance_m, "high_sigma": off.high_sigma, "right_sigma": off.right_sigma,
            "distance_sigma": off.distance_sigma,
            "arc_back_dls_deg_per_30m": arc.curvature_per_m * DEG_PER_RAD * DLS_COURSE_30M_M,
            "arc_back_toolface_deg": (arc.toolface_rad * DEG_PER_RAD) % FULL_TURN_DEG}


def plan_block(plan: WellPlan, plan_file: str, bag: str | Path, look_ahead_m: float,
               inclination_sigma_rad: float, cross_axial_sigma_rad: float,
               advisories: Path | None = None,
               twin_tie_in: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> dict[str, Any]:
    """The block: the plan file, the tie-in, and one entry per usable survey station.

    With the replay's ``advisories`` (the twin on: a projection to the bit with a position),
    each station's entry also has ``bit``: the bit projected from that survey when it arrived,
    against the plan. ``twin_tie_in`` is where the twin placed the first station (TVD, north,
    east; ``projection.tie_in_*``).
    """
    stations, left = bag_stations(bag)
    block: dict[str, Any] = {"file": plan_file, "source": plan.source,
                             "plan_md_m": [float(plan.md_m[0]), float(plan.md_m[-1])],
                             "look_ahead_m": look_ahead_m, "left_out": left, "stations": []}
    if not stations:
        block["tie_in"] = "no usable survey station"
        return block
    md = np.array([s[0] for s in stations])
    inc = np.array([s[1] for s in stations])
    azi = np.array([s[2] for s in stations])
    tie, _ = point_at(plan, float(md[0]))
    block["tie_in"] = (f"the first survey station (md {md[0]:.2f} m) on the plan's point of the same md "
                       f"(north {tie[0]:.2f}, east {tie[1]:.2f}, TVD {tie[2]:.2f} m below the plan's first "
                       "station)")
    path = minimum_curvature(md, inc, azi, (float(tie[2]), float(tie[0]), float(tie[1])))
    cov = station_position_sigmas(md, inc, azi, inclination_sigma_rad, cross_axial_sigma_rad)
    bits = bit_projections(advisories) if advisories is not None and advisories.exists() else {}
    origin = tie - np.array([twin_tie_in[1], twin_tie_in[2], twin_tie_in[0]])
    for k in range(md.size):
        q = np.array([path.north_m[k], path.east_m[k], path.tvd_m[k]])
        bare = offset_from_plan(plan, q)
        h, r = high_right(bare.plan_inclination_rad, bare.plan_azimuth_rad)
        off = offset_from_plan(plan, q, sigma_along(cov[k], h), sigma_along(cov[k], r))
        arc = arc_back(plan, off.plan_md_m, float(inc[k]), float(azi[k]), look_ahead_m)
        block["stations"].append({
            "md_m": float(md[k]),
            "inclination_deg": float(inc[k]) * DEG_PER_RAD,
            "azimuth_deg": float(azi[k]) * DEG_PER_RAD,
            "plan_md_m": off.plan_md_m,
            "plan_inclination_deg": off.plan_inclination_rad * DEG_PER_RAD,
            "plan_azimuth_deg": off.plan_azimuth_rad * DEG_PER_RAD,
            "high_m": off.high_m,
            "right_m": off.right_m,
            "along_m": off.along_m,
            "distance_m": off.distance_m,
            "high_sigma": off.high_sigma,
            "right_sigma": off.right_sigma,
            "distance_sigma": off.distance_sigma,
            "arc_back_dls_deg_per_30m": arc.curvature_per_m * DEG_PER_RAD * DLS_COURSE_30M_M,
            "arc_back_toolface_deg": (arc.toolface_rad * DEG_PER_RAD) % FULL_TURN_DEG,
            "arc_back_target_md_m": arc.target_md_m,
            **({"bit": _bit_entry(plan, bits[float(md[k])], float(md[k]), origin, cov[k], look_ahead_m)}
               if float(md[k]) in bits else {}),
        })
    return block


def _side(value_m: float, plus: str, minus: str) -> str:
    return f"{abs(value_m):.2f} m {plus if value_m >= 0.0 else minus}"


def _in_sigma(value: float) -> str:
    return f"{value:+.1f} σ" if math.isfinite(value) else "σ n/a"


def plan_table(block: dict[str, Any]) -> str:
    """Where the well stands against the plan at the last survey station (lines of text)."""
    lines = [f"plan: {printable(str(block['file']))} ({block['tie_in']})"]
    if not block["stations"]:
        return "\n".join(lines)
    s = block["stations"][-1]
    lines.append(
        f"  at the last survey, md {s['md_m']:.1f} m ({s['inclination_deg']:.2f}° / {s['azimuth_deg']:.2f}°; "
        f"plan {s['plan_inclination_deg']:.2f}° / {s['plan_azimuth_deg']:.2f}°): "
        f"{_side(s['high_m'], 'high', 'low')} ({_in_sigma(s['high_sigma'])}), "
        f"{_side(s['right_m'], 'right', 'left')} ({_in_sigma(s['right_sigma'])}), "
        f"{s['distance_m']:.2f} m from the plan"
        + (f", {s['along_m']:.1f} m beyond its end" if abs(s["along_m"]) > 0.01 else ""))
    lines.append(f"  arc back to the plan's direction in {block['look_ahead_m']:g} m: "
                 f"{s['arc_back_dls_deg_per_30m']:.2f}°/30 m at toolface {s['arc_back_toolface_deg']:.0f}°")
    b = s.get("bit")
    if b is not None:
        lines.append(
            f"  the bit projected from it, md {b['md_m']:.1f} m: {_side(b['high_m'], 'high', 'low')} "
            f"({_in_sigma(b['high_sigma'])}), {_side(b['right_m'], 'right', 'left')} "
            f"({_in_sigma(b['right_sigma'])}); arc back {b['arc_back_dls_deg_per_30m']:.2f}°/30 m "
            f"at toolface {b['arc_back_toolface_deg']:.0f}°")
    return "\n".join(lines)
