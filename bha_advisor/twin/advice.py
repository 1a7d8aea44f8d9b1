"""The advice in the driller's words: one line built from an advisory's fields.

:func:`advice_line` reads the fields of ``bha_advisor_msgs/Advisory`` by name from any object
that has them as attributes (an :class:`~bha_advisor.twin.columns.AdvisoryRecord`, a decoded
message, a row of advisory columns), so the message's ``advice``, the replay summary, the CLI
and the node's log say the same thing. Angles in degrees, toolface from the high side,
clockwise (90 = right), in [0, 360); rates in deg/30 m. Examples::

    hold 59.1° / 192°: set 35 % at 95° (right); tool rated 6.0°/30 m; projection at bit 59.4° ± 0.6°
    plan 59.1° / 192° at 2,310 m: bit 1.2 m high, 0.4 m left (0.8 σ): set 35 % at 95° (right); ...
    build +2.0°/30 m from 58.3° / 191°: set 100 % at 0° (high side), beyond the tool: needs 140 %; ...
"""

from __future__ import annotations

import math
from typing import Any

from bha_advisor.units import DEG_PER_RAD

FULL_TURN_DEG = 360.0
SECTOR_DEG = 45.0  # the toolface's direction word: the nearest of eight sectors
DIRECTIONS = ("high side", "high right", "right", "low right", "low side", "low left", "left", "high left")
HOLD_RATE_DEG_PER_30M = 0.05  # a target rate within this of zero (deg/30 m) reads "hold"
STATUS_ERROR = 2  # bha_advisor_msgs/Advisory STATUS_ERROR


def toolface_deg(toolface_rad: float) -> float:
    """A toolface in degrees in [0, 360)."""
    return (toolface_rad * DEG_PER_RAD) % FULL_TURN_DEG


def direction_word(toolface_rad: float) -> str:
    """"high side", "right", "low left", ... the nearest of eight sectors of a toolface."""
    k = math.floor(toolface_deg(toolface_rad) / SECTOR_DEG + 0.5) % len(DIRECTIONS)
    return DIRECTIONS[k]


def _attitude(inc_rad: float, azi_rad: float) -> str:
    return f"{inc_rad * DEG_PER_RAD:.1f}° / {(azi_rad * DEG_PER_RAD) % FULL_TURN_DEG:.0f}°"


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _target(a: Any) -> str:
    """The target in words: the plan, the attitude, or the rates from the current attitude."""
    inc = a.projected_inclination_at_bit_rad
    azi = a.projected_azimuth_at_bit_rad
    if not _finite(inc, azi):
        inc, azi = a.survey_inclination_rad, a.survey_azimuth_rad
    here = _attitude(inc, azi) if _finite(inc, azi) else "the current attitude"
    source = a.target_source
    if source == "plan":
        text = f"plan {_attitude(a.plan_inclination_at_bit_rad, a.plan_azimuth_at_bit_rad)}"
        if math.isfinite(a.projected_md_at_bit_m):
            text += f" at {a.projected_md_at_bit_m:,.0f} m"
        high, right = a.plan_offset_high_m, a.plan_offset_right_m
        if _finite(high, right):
            text += (f": bit {abs(high):.1f} m {'high' if high >= 0.0 else 'low'}, "
                     f"{abs(right):.1f} m {'right' if right >= 0.0 else 'left'}")
            if math.isfinite(a.plan_offset_sigma):
                text += f" ({a.plan_offset_sigma:.1f} σ)"
        return text
    build = a.target_build_rate_deg_per_30m
    turn = a.target_turn_rate_deg_per_30m
    if source == "attitude":
        return f"steer from {here} at {build:+.1f}°/30 m build, {turn:+.1f}°/30 m turn"
    turn_ok = math.isfinite(turn)
    if abs(build) < HOLD_RATE_DEG_PER_30M and (not turn_ok or abs(turn) < HOLD_RATE_DEG_PER_30M):
        return f"hold {here}"
    rates = f"build {build:+.1f}°/30 m" + (f", turn {turn:+.1f}°/30 m" if turn_ok and turn != 0.0 else "")
    return f"{rates} from {here}"


def advice_line(a: Any) -> str:
    """The one line a driller reads, from an advisory's fields (attributes named as the message's)."""
    ratio = a.recommended_steering_ratio_pct
    if int(a.status) == STATUS_ERROR or not math.isfinite(a.target_build_rate_deg_per_30m):
        why = a.reasons[0] if len(a.reasons) else "no prediction"
        return f"no advice: {why}"
    if not math.isfinite(ratio):
        return f"{_target(a)}: no setting (no tool rating, actuator.rated_dls_deg_per_30m)"
    tf = a.recommended_toolface_rad
    setting = f"set {ratio:.0f} %"
    if ratio > 0.0 and math.isfinite(tf):
        setting += f" at {toolface_deg(tf):.0f}° ({direction_word(tf)})"
    need = a.required_steering_ratio_pct
    if need > 100.0:
        setting += f", beyond the tool: needs {need:.0f} %"
    parts = [f"{_target(a)}: {setting}", f"tool rated {a.tool_rated_dls_deg_per_30m:.1f}°/30 m"]
    inc, sig = a.projected_inclination_at_bit_rad, a.projected_inclination_at_bit_sigma_rad
    if _finite(inc, sig):
        parts.append(f"projection at bit {inc * DEG_PER_RAD:.1f}° ± {sig * DEG_PER_RAD:.1f}°")
    return "; ".join(parts)


ADVICE_KEY = "advice"  # the block's name in a replay's summary.json


def advice_block(survey_md_m: list[float], advice: list[str]) -> dict[str, Any]:
    """The advice of a replay: the last advisory's line, and the first line after each new survey.

    ``survey_md_m``/``advice`` are the published advisories' survey md (NaN: none yet) and lines.
    """
    at: list[dict[str, Any]] = []
    seen = math.nan
    for md, line in zip(survey_md_m, advice, strict=True):
        if math.isfinite(md) and md != seen:
            seen = md
            at.append({"survey_md_m": md, "advice": line})
    return {"last": advice[-1] if advice else "", "at_surveys": at}


def advice_table(block: dict[str, Any]) -> str:
    """The block as text: one line per survey, then the last advisory's."""
    lines = ["advice at each survey (the first advisory after it):"]
    lines += [f"  {e['survey_md_m']:>9.1f} m  {e['advice']}" for e in block["at_surveys"]]
    lines.append(f"advice (last advisory): {block['last']}")
    return "\n".join(lines)
