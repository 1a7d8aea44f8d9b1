"""Is the tool responding? The commanded steering response against the one the surveys show.

With a recorded command (a steering ratio r and toolface tau, :mod:`bha_advisor.model.rss_command`),
the twin expects the hole curvature K_e = K_0 + r K_rated (cos tau, sin tau) in the (build,
right) planes (MODEL.md §11): K_0 the assembly's own tendency at zero command, K_rated the
tool's rating. The surveys show the curvature over a window: the survey-to-survey build
Delta(theta)/L and right curvature Delta(alpha) sin(theta_mean)/L of the intervals drilled
under the command (at least ``min_overlap`` of each interval after the command's md, the last
``window_m`` of them), their mean K_m weighted by length, and its sigma.

**sigma.** Per component, the scatter of the interval rates about their mean, pooled with a
prior scatter q sqrt(L) of ``prior_weight`` pseudo-intervals (q = 0.14 deg/30 m per sqrt(m),
the random-walk rate noise MODEL.md §11 measured on Volve F-9 A; L the mean interval), over
the number of intervals; so one interval is judged with the prior scatter alone. The
expectation has its own sigma: the tool delivers its rating within ``rating_sd_fraction``
(1 sigma) of r K_rated.

**The decision.** Along the command, u = (cos tau, sin tau): the shortfall
s = (K_e - K_m) . u over its sigma is z. Across it, the sideways miss (K_m - K_e) . u_perp
over its sigma is z_side. ``STEERING_NO_RESPONSE`` when z > n_sigma (less than commanded)
or |z_side| > n_sigma (another direction). A ratio of 0 (neutral) commands nothing to miss:
no verdict. The reason says it in words: "commanded 342°/100 % since 1405 m: expected +2.9
deg/30 m build, -0.9 right; measured -0.6 ± 0.4 build, ...".
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

from ..model.rss_command import RssCommand, commanded_curvature_per_m
from ..units import DEG_PER_RAD, curvature_to_dls_deg_per_30m, dls_deg_per_30m_to_curvature

STEERING_NO_RESPONSE = "STEERING_NO_RESPONSE"
PRIOR_RATE_Q_DEG_PER_30M_PER_SQRT_M = 0.14  # MODEL.md §11: the random-walk q of the rates, Volve F-9 A
FULL_TURN_DEG = 360.0
PERCENT_PER_FRACTION = 100.0


@dataclass(frozen=True)
class ResponseConfig:
    """The tool-response check's settings (see the module docstring)."""

    n_sigma: float = 3.0
    window_m: float = 30.0  # m: the last intervals under the command, this much hole at most
    min_overlap: float = 0.6  # fraction of an interval drilled after the command's md (more than half)
    prior_rate_q_per_m_sqrt_m: float = dls_deg_per_30m_to_curvature(PRIOR_RATE_Q_DEG_PER_30M_PER_SQRT_M)
    prior_weight: float = 2.0  # pseudo-intervals of the prior scatter
    rating_sd_fraction: float = 0.25  # 1 sigma of the delivered curvature, as a fraction of r K_rated


@dataclass(frozen=True)
class Station:
    """A survey station: md (m), inclination and azimuth (rad)."""

    md_m: float
    inclination_rad: float
    azimuth_rad: float


@dataclass(frozen=True)
class ResponseVerdict:
    """The check at one survey: expected and measured curvature (1/m; build, right) and the decision."""

    md_m: float  # the last station used
    since_md_m: float  # the command's md
    command: RssCommand
    expected_per_m: tuple[float, float]
    measured_per_m: tuple[float, float]
    measured_sigma_per_m: tuple[float, float]
    intervals: int
    window_from_m: float
    z_short: float  # shortfall along the command, in sigma (> 0: less than commanded)
    z_side: float  # miss across the command, in sigma
    no_response: bool
    reason: str


def _interval_rates(stations: Sequence[Station], since_md_m: float, until_md_m: float, cfg: ResponseConfig
                    ) -> list[tuple[float, float, float, float]]:
    """(from md, length, build, right curvature) of the intervals drilled under the command."""
    out = []
    for a, b in itertools.pairwise(stations):
        length = b.md_m - a.md_m
        if not length > 0.0 or b.md_m > until_md_m:
            continue
        if (b.md_m - max(a.md_m, since_md_m)) / length < cfg.min_overlap:
            continue
        d_azi = math.remainder(b.azimuth_rad - a.azimuth_rad, 2.0 * math.pi)
        sin_mean = math.sin(0.5 * (a.inclination_rad + b.inclination_rad))
        build = (b.inclination_rad - a.inclination_rad) / length
        out.append((a.md_m, length, build, d_azi * sin_mean / length))
    kept: list[tuple[float, float, float, float]] = []
    for row in reversed(out):  # the last window_m of hole
        if kept and out[-1][0] + out[-1][1] - row[0] > cfg.window_m:
            break
        kept.append(row)
    return kept[::-1]


def _mean_sigma(values: Sequence[float], weights: Sequence[float], prior_sd: float, prior_weight: float
                ) -> tuple[float, float]:
    total = sum(weights)
    mean = sum(v * w for v, w in zip(values, weights, strict=True)) / total
    n = len(values)
    ss = sum((v - mean) ** 2 for v in values)
    pooled = (ss + prior_weight * prior_sd**2) / (n - 1 + prior_weight)
    return mean, math.sqrt(pooled / n)


def _deg30(k_per_m: float) -> float:
    return curvature_to_dls_deg_per_30m(k_per_m)


def command_text(command: RssCommand) -> str:
    """``342°/100 %``: the toolface in [0, 360) deg and the ratio in %, as the rig writes it."""
    tf = (command.toolface_rad * DEG_PER_RAD) % FULL_TURN_DEG
    return f"{tf:.0f}°/{command.ratio * PERCENT_PER_FRACTION:.0f} %"


def check_response(stations: Sequence[Station], command: RssCommand, since_md_m: float,
                   rated_curvature_per_m: float, base_per_m: tuple[float, float] = (0.0, 0.0),
                   until_md_m: float = math.inf, cfg: ResponseConfig = ResponseConfig()
                   ) -> ResponseVerdict | None:
    """The verdict on the intervals drilled under ``command`` from ``since_md_m`` (up to
    ``until_md_m``, the next command's md); None when no interval qualifies or the ratio is 0.

    Args:
        stations: The surveys so far, md increasing (quality-controlled).
        command: The setting in effect.
        since_md_m: The md from which it holds.
        rated_curvature_per_m: The tool's rated curvature at 100 % (1/m).
        base_per_m: The assembly's own (build, right) curvature at zero command (1/m).
    """
    if command.ratio <= 0.0:
        return None
    rows = _interval_rates(stations, since_md_m, until_md_m, cfg)
    if not rows:
        return None
    lengths = [r[1] for r in rows]
    prior_sd = cfg.prior_rate_q_per_m_sqrt_m * math.sqrt(sum(lengths) / len(lengths))
    mb, sb = _mean_sigma([r[2] for r in rows], lengths, prior_sd, cfg.prior_weight)
    mr, sr = _mean_sigma([r[3] for r in rows], lengths, prior_sd, cfg.prior_weight)
    cb, cr = commanded_curvature_per_m(command, rated_curvature_per_m)
    eb, er = base_per_m[0] + cb, base_per_m[1] + cr
    ub, ur = math.cos(command.toolface_rad), math.sin(command.toolface_rad)
    rating_sd = cfg.rating_sd_fraction * command.ratio * rated_curvature_per_m
    sd_along = math.sqrt((ub * sb) ** 2 + (ur * sr) ** 2 + rating_sd**2)
    sd_side = math.sqrt((ur * sb) ** 2 + (ub * sr) ** 2)
    z_short = ((eb - mb) * ub + (er - mr) * ur) / sd_along
    z_side = ((mb - eb) * -ur + (mr - er) * ub) / sd_side
    no_response = z_short > cfg.n_sigma or abs(z_side) > cfg.n_sigma
    window_from = rows[0][0]
    last_md = rows[-1][0] + rows[-1][1]
    words = ("the tool is not responding: " + ("less than commanded" if z_short > cfg.n_sigma
                                               else "another direction than commanded")
             if no_response else "the response agrees with the command")
    reason = (f"commanded {command_text(command)} since {since_md_m:.0f} m: "
              f"expected {_deg30(eb):+.1f} deg/30 m "
              f"build, {_deg30(er):+.1f} right; measured {_deg30(mb):+.1f} ± {_deg30(sb):.1f} build, "
              f"{_deg30(mr):+.1f} ± {_deg30(sr):.1f} right over {window_from:.0f}-{last_md:.0f} m "
              f"({len(rows)} intervals): {z_short:+.1f}σ short along the command, {z_side:+.1f}σ across; "
              f"{words} (at {cfg.n_sigma:g}σ)")
    return ResponseVerdict(last_md, since_md_m, command, (eb, er), (mb, mr), (sb, sr), len(rows), window_from,
                           z_short, z_side, no_response, reason)
