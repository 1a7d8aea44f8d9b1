"""Is the tool responding? The commanded steering response against the one the surveys show.

A recorded command is a steering ratio r and toolface tau
(:mod:`bha_advisor.model.rss_command`) holding over an md segment. Over a survey interval the
twin expects the hole curvature K_e = K_0 + K_c in the (build, right) planes (MODEL.md §11):
K_0 the assembly's own tendency at zero command, K_c the length-weighted mean over the
interval of r K_rated (cos tau, sin tau) of the settings that held along it, K_rated the
tool's rating. The surveys show K_m: the interval's build Delta(theta)/L and right curvature
Delta(alpha) sin(theta_mean)/L. An interval is judged when at least ``min_overlap`` of it
has a recorded setting (a segment whose setting is not recorded is unknown, not zero) and
its commanded curvature is not zero; the window is the last run of such intervals ending at
the last station, ``window_m`` of hole at most.

**The decision.** Per interval, along its command u = K_c / |K_c|, the shortfall
(K_e - K_m) . u, and across it, the miss (K_m - K_e) . u_perp (u_perp = u turned 90 deg
clockwise looking down the hole: to the right of u). Their length-weighted means over the
window, over their sigma, are z_short and z_side. ``STEERING_NO_RESPONSE`` when z_short >
n_sigma (less than commanded) or |z_side| > n_sigma (another direction).

**sigma.** Of each mean: the scatter of the interval values about it, pooled with a prior
scatter q sqrt(L) of ``prior_weight`` pseudo-intervals (q = 0.14 deg/30 m per sqrt(m), the
random-walk rate noise MODEL.md §11 measured on Volve F-9 A; L the mean interval), over the
number of intervals, so one interval is judged with the prior scatter alone; along the
command, also the tool's delivery: its rating within ``rating_sd_fraction`` (1 sigma) of |K_c|.
The reason says it in words: "commanded 342°/100 % since 1405 m: expected +2.9 deg/30 m
build, -0.9 right; measured -0.6 ± 0.4 build, ...".

**In the advisor.** :class:`ResponseMonitor` is the check an advisor runs on the inputs it
admits (the bit depth of each WOB sample, each steering command, each survey station), with
the assembly's own tendency from the model at zero force (:func:`assembly_tendency_per_m`);
its verdict at a survey holds until the next survey, or until a new setting is downlinked (the
verdict was on the one before). ``bha-advisor steering-response`` runs
the same monitor over a bag, so the command and the advisories say the same.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

from ..model.dimensional import StationaryModel
from ..model.rss_command import RssCommand, command_ratio, commanded_curvature_per_m, wrap_toolface_rad
from ..units import DEG_PER_RAD, RAD_PER_DEG, curvature_to_dls_deg_per_30m, dls_deg_per_30m_to_curvature

STEERING_NO_RESPONSE = "STEERING_NO_RESPONSE"
PRIOR_RATE_Q_DEG_PER_30M_PER_SQRT_M = 0.14  # MODEL.md §11: the random-walk q of the rates, Volve F-9 A
FULL_TURN_DEG = 360.0
MIN_OVERLAP_M = 0.01  # m: a setting over less of an interval than this (md round-off) is not in it
# A downlinked setting changes in steps of 10 % and several degrees; a force that wanders less
# than this (sensor noise on a force reading) is the same setting, held from its first message.
SETTING_TOLERANCE_RATIO = 0.05
SETTING_TOLERANCE_RAD = 5.0 * RAD_PER_DEG
KEEP_WINDOWS = 2.0  # stations and settings older than this many windows above the last station are dropped
PERCENT_PER_FRACTION = 100.0


@dataclass(frozen=True)
class ResponseConfig:
    """The tool-response check's settings (see the module docstring)."""

    n_sigma: float = 3.0
    window_m: float = 30.0  # m: the last judged intervals, this much hole at most
    min_overlap: float = 0.6  # fraction of an interval with a recorded setting (more than half)
    prior_rate_q_per_m_sqrt_m: float = dls_deg_per_30m_to_curvature(PRIOR_RATE_Q_DEG_PER_30M_PER_SQRT_M)
    prior_weight: float = 2.0  # pseudo-intervals of the prior scatter
    rating_sd_fraction: float = 0.25  # 1 sigma of the delivered curvature, as a fraction of r K_rated


DEFAULT_CONFIG = ResponseConfig()


@dataclass(frozen=True)
class Station:
    """A survey station: md (m), inclination and azimuth (rad)."""

    md_m: float
    inclination_rad: float
    azimuth_rad: float


@dataclass(frozen=True)
class Segment:
    """A setting holding from ``md_from_m`` to ``md_to_m`` (inf: open); None: not recorded."""

    md_from_m: float
    md_to_m: float
    command: RssCommand | None


@dataclass(frozen=True)
class ResponseVerdict:
    """The check of one window (see the module docstring); curvatures in 1/m (build, right)."""

    md_m: float  # the last station
    window_from_m: float
    intervals: int
    segments: tuple[Segment, ...]  # the settings that held over the window
    expected_per_m: tuple[float, float]  # length-weighted means over the window
    measured_per_m: tuple[float, float]
    measured_sigma_per_m: tuple[float, float]
    z_short: float  # shortfall along the command, in sigma (> 0: less than commanded)
    z_side: float  # miss across the command, in sigma (> 0: to the right of it)
    no_response: bool
    reason: str


@dataclass(frozen=True)
class _Interval:
    md_from_m: float
    length_m: float
    measured: tuple[float, float]
    commanded: tuple[float, float]
    segments: tuple[Segment, ...]


def _commanded(a_m: float, b_m: float, segments: Sequence[Segment], rated_per_m: float
               ) -> tuple[float, tuple[float, float], tuple[Segment, ...]]:
    """(recorded share, mean commanded curvature over the recorded part, the segments) of [a, b]."""
    known = kb = kr = 0.0
    used = []
    for seg in segments:
        overlap = min(b_m, seg.md_to_m) - max(a_m, seg.md_from_m)
        if overlap <= MIN_OVERLAP_M:
            continue
        used.append(seg)
        if seg.command is not None:
            cb, cr = commanded_curvature_per_m(seg.command, rated_per_m)
            known += overlap
            kb += cb * overlap
            kr += cr * overlap
    if known <= 0.0:
        return 0.0, (0.0, 0.0), tuple(used)
    return known / (b_m - a_m), (kb / known, kr / known), tuple(used)


def _window(stations: Sequence[Station], segments: Sequence[Segment], rated_per_m: float,
            cfg: ResponseConfig) -> list[_Interval]:
    """The last run of judged intervals ending at the last station, window_m at most."""
    kept: list[_Interval] = []
    pairs = list(itertools.pairwise(stations))
    for a, b in reversed(pairs):
        length = b.md_m - a.md_m
        if not length > 0.0:
            break
        share, commanded, used = _commanded(a.md_m, b.md_m, segments, rated_per_m)
        if share < cfg.min_overlap or commanded == (0.0, 0.0):
            break
        if kept and pairs[-1][1].md_m - a.md_m > cfg.window_m:
            break
        d_azi = math.remainder(b.azimuth_rad - a.azimuth_rad, 2.0 * math.pi)
        sin_mean = math.sin(0.5 * (a.inclination_rad + b.inclination_rad))
        measured = ((b.inclination_rad - a.inclination_rad) / length, d_azi * sin_mean / length)
        kept.insert(0, _Interval(a.md_m, length, measured, commanded, used))
    return kept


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


def _segments_text(segments: Sequence[Segment]) -> str:
    parts = []
    for seg in segments:
        what = command_text(seg.command) if seg.command is not None else "not recorded"
        parts.append(f"{what} since {seg.md_from_m:.0f} m")
    return ", then ".join(parts)


def check_response(stations: Sequence[Station], segments: Sequence[Segment], rated_curvature_per_m: float,
                   base_per_m: tuple[float, float] = (0.0, 0.0), cfg: ResponseConfig = DEFAULT_CONFIG
                   ) -> ResponseVerdict | None:
    """The verdict on the last window of intervals with a recorded, non-zero command (see the
    module docstring); None when the last interval is not one (no command, neutral, not
    recorded, or not yet surveyed).

    Args:
        stations: The surveys so far, md increasing (quality-controlled).
        segments: The settings over md, in md order.
        rated_curvature_per_m: The tool's rated curvature at 100 % (1/m).
        base_per_m: The assembly's own (build, right) curvature at zero command (1/m).
    """
    rows = _window(stations, segments, rated_curvature_per_m, cfg)
    if not rows:
        return None
    lengths = [r.length_m for r in rows]
    prior_sd = cfg.prior_rate_q_per_m_sqrt_m * math.sqrt(sum(lengths) / len(lengths))
    short, side, rating = [], [], []
    for r in rows:
        magnitude = math.hypot(*r.commanded)
        ub, ur = r.commanded[0] / magnitude, r.commanded[1] / magnitude
        eb, er = base_per_m[0] + r.commanded[0], base_per_m[1] + r.commanded[1]
        mb, mr = r.measured
        short.append((eb - mb) * ub + (er - mr) * ur)
        side.append((mb - eb) * -ur + (mr - er) * ub)
        rating.append(cfg.rating_sd_fraction * magnitude)
    total = sum(lengths)
    s_mean, s_sd = _mean_sigma(short, lengths, prior_sd, cfg.prior_weight)
    d_mean, d_sd = _mean_sigma(side, lengths, prior_sd, cfg.prior_weight)
    rating_sd = sum(x * w for x, w in zip(rating, lengths, strict=True)) / total
    z_short = s_mean / math.hypot(s_sd, rating_sd)
    z_side = d_mean / d_sd
    mb, sb = _mean_sigma([r.measured[0] for r in rows], lengths, prior_sd, cfg.prior_weight)
    mr, sr = _mean_sigma([r.measured[1] for r in rows], lengths, prior_sd, cfg.prior_weight)
    eb = base_per_m[0] + sum(r.commanded[0] * r.length_m for r in rows) / total
    er = base_per_m[1] + sum(r.commanded[1] * r.length_m for r in rows) / total
    used: list[Segment] = []
    for r in rows:
        used.extend(seg for seg in r.segments if seg not in used)
    no_response = z_short > cfg.n_sigma or abs(z_side) > cfg.n_sigma
    words = ("the tool is not responding: " + ("less than commanded" if z_short > cfg.n_sigma
                                               else "another direction than commanded")
             if no_response else "the response agrees with the command")
    last_md = rows[-1].md_from_m + rows[-1].length_m
    reason = (f"commanded {_segments_text(used)}: expected {_deg30(eb):+.1f} deg/30 m build, "
              f"{_deg30(er):+.1f} right; measured {_deg30(mb):+.1f} ± {_deg30(sb):.1f} build, "
              f"{_deg30(mr):+.1f} ± {_deg30(sr):.1f} right over {rows[0].md_from_m:.0f}-{last_md:.0f} m "
              f"({len(rows)} intervals): {z_short:+.1f}σ short along the command, {z_side:+.1f}σ across; "
              f"{words} (at {cfg.n_sigma:g}σ)")
    return ResponseVerdict(last_md, rows[0].md_from_m, len(rows), tuple(used), (eb, er), (mb, mr), (sb, sr),
                           z_short, z_side, no_response, reason)


def setting_of(force_n: float, toolface_rad: float, force_max_n: float) -> RssCommand | None:
    """The setting a steering command carries: ratio |F| / force_max_n (at most 1) at the
    toolface (a NaN toolface with a non-zero force: the build plane, 0 for F > 0, pi for F < 0).
    A zero force with no toolface is a setting not recorded (None); at a toolface it is neutral."""
    if force_n == 0.0 and math.isnan(toolface_rad):
        return None
    # A force beyond the actuator's (the advisory says so) asks no more of the tool than 100 %.
    ratio = min(command_ratio(force_n, force_max_n), 1.0)
    if math.isnan(toolface_rad):
        return RssCommand(ratio, 0.0 if force_n >= 0.0 else math.pi)
    return RssCommand(ratio, wrap_toolface_rad(toolface_rad if force_n >= 0.0 else toolface_rad + math.pi))


def same_setting(a: RssCommand | None, b: RssCommand | None) -> bool:
    """Within SETTING_TOLERANCE_RATIO and SETTING_TOLERANCE_RAD (both about neutral, or both not
    recorded, are the same)."""
    if a is None or b is None:
        return a is b
    if max(a.ratio, b.ratio) <= SETTING_TOLERANCE_RATIO:
        return True  # about neutral: the toolface of a near-zero force is noise
    turn = abs(math.remainder(a.toolface_rad - b.toolface_rad, 2.0 * math.pi))
    return abs(a.ratio - b.ratio) <= SETTING_TOLERANCE_RATIO and turn <= SETTING_TOLERANCE_RAD


class ResponseTracker:
    """The check over a stream of inputs: bit depth, steering commands, survey stations.

    A setting holds from the bit depth (the deepest seen) at its first command until the next
    setting's; commands within the tolerances of the setting in effect are that setting.
    Stations and settings more than KEEP_WINDOWS windows above the last station are dropped,
    so the cost per survey is bounded.
    """

    def __init__(self, force_max_n: float, rated_curvature_per_m: float,
                 cfg: ResponseConfig = DEFAULT_CONFIG) -> None:
        self.force_max_n = force_max_n
        self.rated_curvature_per_m = rated_curvature_per_m
        self.cfg = cfg
        self.deepest_m = -math.inf
        self.stations: list[Station] = []
        self.segments: list[Segment] = []

    def bit_depth(self, md_m: float) -> None:
        """The bit's depth (m); a non-finite one is ignored."""
        if math.isfinite(md_m):
            self.deepest_m = max(self.deepest_m, md_m)

    def steering(self, force_n: float, toolface_rad: float) -> None:
        """A steering command (N, rad); a non-finite force or an infinite toolface is ignored."""
        if not math.isfinite(force_n) or math.isinf(toolface_rad):
            return
        setting = setting_of(force_n, toolface_rad, self.force_max_n)
        if self.segments and same_setting(self.segments[-1].command, setting):
            return
        if self.segments:
            prev = self.segments[-1]
            self.segments[-1] = Segment(prev.md_from_m, self.deepest_m, prev.command)
        self.segments.append(Segment(self.deepest_m, math.inf, setting))

    def survey(self, station: Station, base_per_m: tuple[float, float] = (0.0, 0.0)
               ) -> ResponseVerdict | None:
        """The verdict after a station (None: no judged window); one not below the last is ignored."""
        if self.stations and not station.md_m > self.stations[-1].md_m:
            return None
        self.stations.append(station)
        keep_from = station.md_m - KEEP_WINDOWS * self.cfg.window_m
        while len(self.stations) > 2 and self.stations[1].md_m < keep_from:
            self.stations.pop(0)
        while len(self.segments) > 1 and self.segments[0].md_to_m < keep_from:
            self.segments.pop(0)
        return check_response(self.stations, self.segments, self.rated_curvature_per_m, base_per_m, self.cfg)


def assembly_tendency_per_m(model: StationaryModel, wob_n: float, inclination_rad: float
                            ) -> tuple[float, float]:
    """The assembly's own (build, right) curvature at zero command (1/m): the model's weight
    curvature K_w at ``wob_n`` and the station's inclination, no right-plane tendency; (0, 0)
    when the WOB is not known (NaN, negative) or the inclination is outside [0, pi]."""
    if not (math.isfinite(wob_n) and wob_n >= 0.0 and 0.0 <= inclination_rad <= math.pi):
        return 0.0, 0.0
    k_w = float(model.curvature_terms(wob_n, inclination_rad).weight_per_m)
    return (k_w if math.isfinite(k_w) else 0.0), 0.0


class ResponseMonitor:
    """The tool-response check of one advisor (see the module docstring).

    Fed the admitted inputs: :meth:`wob` (the WOB and bit depth of each WOB sample),
    :meth:`steering` (each command), :meth:`survey` (each station). ``verdict`` is the one
    of the last survey (None: no judged window), ``no_response`` and ``reason`` what the
    advisory carries. Without a rating (``rated_curvature_per_m`` not a finite positive
    number) nothing is judged.
    """

    def __init__(self, model: StationaryModel, rated_curvature_per_m: float,
                 cfg: ResponseConfig = DEFAULT_CONFIG) -> None:
        self.model = model
        self.tracker = ResponseTracker(model.force_max_n, rated_curvature_per_m, cfg)
        self.wob_n = math.nan
        self.verdict: ResponseVerdict | None = None
        self.holds = False  # the verdict's setting is still the one in force
        self.verdicts = 0  # surveys that ended a judged window
        self.flagged = 0  # of which the tool was not responding

    @property
    def active(self) -> bool:
        """Whether the tool has a rating to judge its response by."""
        rated = self.tracker.rated_curvature_per_m
        return math.isfinite(rated) and rated > 0.0

    def reconfigure(self, model: StationaryModel, rated_curvature_per_m: float) -> None:
        """A new model or rating; the stations and settings seen are kept."""
        self.model = model
        self.tracker.force_max_n = model.force_max_n
        self.tracker.rated_curvature_per_m = rated_curvature_per_m
        if not self.active:
            self.verdict = None

    def wob(self, wob_n: float, bit_depth_m: float) -> None:
        """An admitted WOB sample (N) with its bit depth (m; NaN: unknown)."""
        if math.isfinite(wob_n):
            self.wob_n = wob_n
        self.tracker.bit_depth(bit_depth_m)

    def steering(self, force_n: float, toolface_rad: float) -> None:
        """An admitted steering command (N, rad); a new setting ends the verdict's hold."""
        before = len(self.tracker.segments)
        self.tracker.steering(force_n, toolface_rad)
        if len(self.tracker.segments) != before:
            self.holds = False

    def survey(self, md_m: float, inclination_rad: float, azimuth_rad: float) -> ResponseVerdict | None:
        """An admitted station: the verdict on the window it ends (None: none, or no rating)."""
        if not self.active:
            self.verdict = None
            return None
        base = assembly_tendency_per_m(self.model, self.wob_n, inclination_rad)
        self.verdict = self.tracker.survey(Station(md_m, inclination_rad, azimuth_rad), base)
        self.holds = self.verdict is not None
        if self.verdict is not None:
            self.verdicts += 1
            self.flagged += int(self.verdict.no_response)
        return self.verdict

    @property
    def no_response(self) -> bool:
        """The last survey's window says the tool is not responding, and its setting still holds."""
        return self.holds and self.verdict is not None and self.verdict.no_response

    @property
    def reason(self) -> str:
        """The reason in words of the last survey's window when it is not responding (``""``
        otherwise), whether or not its setting still holds."""
        return self.verdict.reason if self.verdict is not None and self.verdict.no_response else ""
