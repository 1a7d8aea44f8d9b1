"""The Rerun view of the advisor: depth tracks, well path and plan, alarms, tendency map, advice.

Advisories are buffered and sent in columns (``send_columns``) on :meth:`RerunSink.flush`,
so a replay of thousands of advisories costs a few calls, and the live node flushes from a
background thread (:class:`LiveRerun`) so that Rerun can never slow or stop it.

Depth. Rerun 0.41 timelines are integer sequences or times and carry no unit, so the depth
timeline is ``md_cm``: the bit's measured depth in **centimetres** (1234.56 m reads
``#123 456``); it is the x axis of every depth track. An advisory is placed at the bit depth
of its WOB sample, else at the latest survey md; an advisory with neither (before any depth
is known) is logged on the ``time`` timeline only, never at md 0. ``time`` (timestamp, the
advisory stamp) is the second timeline.

Panels (one quantity per axis, units in every title, each title short enough for its column:
:func:`title_widths`): WOB; RSS force magnitude with the actuator limit; steering ratio;
toolface (deg in [0, 360), 0 high side, 90 right: :mod:`bha_advisor.view.advice`, the
report's convention); build rate and turn rate; inclination and azimuth; bit tilt; overgauge;
the calibration parameters; an alarm strip with one row per raised flag, coloured by its
severity (:data:`bha_advisor.twin.alarms.SEVERITY`); vertical section and plan view with grid
and depth labels and the well plan; a 3D path (east, north, up) with the plan, a reference
grid and a north arrow; the tendency map with labelled axes, region legend and operating
point; the advice in words (a text panel that follows the md cursor); and a log with one
entry per change of status or flag set.

The view draws what the advisories carry and computes no physics. The projection is the
twin's (:class:`~bha_advisor.twin.advisor.TwinView`): the inclination and azimuth at the bit
and ahead of it with their 1 sigma, drawn at their own md, and in the well-path panels the
projected positions, the line from the bit to the station ahead and the sigma cone of
:mod:`bha_advisor.view.path_drawing`, on the md timeline for the last advisory of each metre
drilled. With calibration off the advisories carry no projection and none is drawn. The
surveyed path is the stations' minimum curvature from ``tie_in`` (the twin's
``projection.tie_in_*``), so that it and the twin's positions share one frame; the plan is
tied to the first survey station in that frame (:func:`~bha_advisor.view.path_drawing.drawn_plan`).
"""

from __future__ import annotations

import math
import queue
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from bha_advisor.model.dimensional import StationaryModel
from bha_advisor.model.tendency import operating_point
from bha_advisor.twin.advisor import Advisory, AdvisoryFlag, Status
from bha_advisor.twin.alarms import SEVERITY
from bha_advisor.twin.assimilation import TwinConfig
from bha_advisor.twin.calibration import PARAMETER_NAMES
from bha_advisor.twin.columns import AdvisoryRecord, advisory_record
from bha_advisor.twin.projection import ProjectedStation
from bha_advisor.twin.samples_continuous import ContinuousInclinationSample
from bha_advisor.units import DEG_PER_RAD, DLS_COURSE_30M_M, N_PER_KN, NS_PER_S
from bha_advisor.view.advice import (
    RATIO_FULL_PCT,
    SEVERITY_RGB,
    advice_markdown,
    advice_summary,
    force_polar,
    recommended_polar,
    toolface_deg,
)
from bha_advisor.view.path_drawing import (
    AZIMUTH_CONE,
    INCLINATION_CONE,
    DrawnPlan,
    DrawnProjection,
    DrawnStation,
    drawn_plan,
    enu,
    plan_xy,
    section_xy,
)
from bha_advisor.view.tendency_image import tendency_map
from bha_advisor.well.plan import WellPlan
from bha_advisor.well.survey import minimum_curvature

APP_ID = "bha_advisor"
MD_TIMELINE = "md_cm"
CM_PER_M = 100  # the md timeline counts centimetres

# Entity paths (one constant per thing drawn), grouped by panel (the group is the view origin).
WOB = "tracks/wob/wob_kn"
FORCE = "tracks/force/command_kn"  # magnitudes (>= 0); their toolfaces in the toolface track
FORCE_RECOMMENDED = "tracks/force/recommended_kn"
FORCE_MAX = "tracks/force/limit_kn"
RATIO_RECOMMENDED = "tracks/ratio/recommended_pct"  # the steering ratio to set (0-100 %)
RATIO_REQUIRED = "tracks/ratio/required_pct"  # unclamped: > 100 % beyond the tool
RATIO_FULL = "tracks/ratio/full_pct"  # 100 %: the tool's rated curvature
TOOLFACE_COMMANDED = "tracks/toolface/commanded_deg"
TOOLFACE_CURVATURE = "tracks/toolface/curvature_deg"
TOOLFACE_RECOMMENDED = "tracks/toolface/recommended_deg"
BUILD_PREDICTED = "tracks/build/predicted_deg_per_30m"
BUILD_PHYSICS = "tracks/build/physics_deg_per_30m"
BUILD_CAL_HI = "tracks/build/calibrated_plus_sigma_deg_per_30m"
BUILD_CAL_LO = "tracks/build/calibrated_minus_sigma_deg_per_30m"
BUILD_MEASURED = "tracks/build/measured_deg_per_30m"
BUILD_TARGET = "tracks/build/target_deg_per_30m"
TURN_PREDICTED = "tracks/turn/predicted_deg_per_30m"
TURN_MEASURED = "tracks/turn/measured_deg_per_30m"
TURN_TARGET = "tracks/turn/target_deg_per_30m"
INC_SURVEYED = "tracks/inclination/surveyed_deg"
INC_CONTINUOUS = "tracks/inclination/continuous_deg"  # MWD continuous inclination, at the sensor's md
INC_CHORD = "tracks/inclination/chord_deg"
INC_PROJECTED = "tracks/inclination/projected_at_bit_deg"
INC_PROJ_HI = "tracks/inclination/projected_plus_sigma_deg"
INC_PROJ_LO = "tracks/inclination/projected_minus_sigma_deg"
INC_AHEAD = "tracks/inclination/projected_ahead_deg"
INC_AHEAD_HI = "tracks/inclination/projected_ahead_plus_sigma_deg"
INC_AHEAD_LO = "tracks/inclination/projected_ahead_minus_sigma_deg"
AZI_SURVEYED = "tracks/azimuth/surveyed_deg"
AZI_PROJECTED = "tracks/azimuth/projected_at_bit_deg"
AZI_PROJ_HI = "tracks/azimuth/projected_plus_sigma_deg"
AZI_PROJ_LO = "tracks/azimuth/projected_minus_sigma_deg"
AZI_AHEAD = "tracks/azimuth/projected_ahead_deg"
AZI_AHEAD_HI = "tracks/azimuth/projected_ahead_plus_sigma_deg"
AZI_AHEAD_LO = "tracks/azimuth/projected_ahead_minus_sigma_deg"
TILT = "tracks/tilt/bit_tilt_deg"
OVERGAUGE = "tracks/overgauge/overgauge"
ALARMS = "alarms"
SECTION = "well/section"
PLAN = "well/plan"
PATH3D = "well/path3d"
SECTION_SURVEYED = f"{SECTION}/surveyed"
SECTION_AHEAD = f"{SECTION}/projected"  # per advisory: the line from the bit to the station ahead
SECTION_BAND = f"{SECTION}/band"  # per advisory: the inclination sigma cone
SECTION_STATIONS = f"{SECTION}/projected_stations"  # per advisory: the bit and the station ahead
PLAN_SURVEYED = f"{PLAN}/surveyed"
PLAN_AHEAD = f"{PLAN}/projected"
PLAN_BAND = f"{PLAN}/band"  # the azimuth sigma cone
PLAN_STATIONS = f"{PLAN}/projected_stations"
PATH_SURVEYED = f"{PATH3D}/surveyed"
PATH_AHEAD = f"{PATH3D}/projected"
PATH_BAND = f"{PATH3D}/band"  # both cones
PATH_STATIONS = f"{PATH3D}/projected_stations"
WELL_PLAN = "well_plan"  # the well plan's path (advisor.plan_file), in each well-path view
SECTION_WELL_PLAN = f"{SECTION}/{WELL_PLAN}"
PLAN_WELL_PLAN = f"{PLAN}/{WELL_PLAN}"
PATH_WELL_PLAN = f"{PATH3D}/{WELL_PLAN}"
SECTION_PLAN_STATIONS = f"{SECTION}/{WELL_PLAN}_stations"  # the plan file's stations
PLAN_PLAN_STATIONS = f"{PLAN}/{WELL_PLAN}_stations"
PATH_PLAN_STATIONS = f"{PATH3D}/{WELL_PLAN}_stations"
ADVICE = "advice/text"  # the advice in words, a text panel that follows the md timeline
MAP_IMAGE = "tendency/regions"
MAP_POINT = "tendency/operating_point"
LOG = "advisories/log"

# Advisory series: entity -> (legend name, colour, kind). Sent in columns at each flush.
BLUE, ORANGE, RED, GREEN, GREY, PURPLE, BROWN = (
    [31, 119, 180],
    [255, 127, 14],
    [214, 39, 40],
    [44, 160, 44],
    [150, 150, 150],
    [148, 103, 189],
    [140, 86, 75],
)
SERIES: dict[str, tuple[str, list[int]]] = {
    WOB: ("WOB", ORANGE),
    FORCE: ("commanded", BLUE),
    FORCE_RECOMMENDED: ("recommended", GREEN),
    FORCE_MAX: ("F max", GREY),
    RATIO_RECOMMENDED: ("recommended", GREEN),
    RATIO_REQUIRED: ("required (unclamped)", ORANGE),
    RATIO_FULL: ("100 % (tool rating)", GREY),
    TOOLFACE_COMMANDED: ("commanded", BLUE),
    TOOLFACE_CURVATURE: ("hole curvature", ORANGE),
    TOOLFACE_RECOMMENDED: ("recommended", GREEN),
    BUILD_PREDICTED: ("predicted", BLUE),
    BUILD_PHYSICS: ("physics only", GREY),
    BUILD_CAL_HI: ("calibrated +1 sigma", PURPLE),
    BUILD_CAL_LO: ("calibrated -1 sigma", PURPLE),
    BUILD_TARGET: ("target", GREEN),
    TURN_PREDICTED: ("predicted", BLUE),
    TURN_TARGET: ("target", GREEN),
    INC_CHORD: ("model chord theta_m", BLUE),
    INC_PROJECTED: ("projected at bit", ORANGE),
    INC_PROJ_HI: ("projected +1 sigma", GREY),
    INC_PROJ_LO: ("projected -1 sigma", GREY),
    AZI_PROJECTED: ("projected at bit", ORANGE),
    AZI_PROJ_HI: ("projected +1 sigma", GREY),
    AZI_PROJ_LO: ("projected -1 sigma", GREY),
    TILT: ("bit tilt", PURPLE),
    OVERGAUGE: ("overgauge", BROWN),
}
CALIBRATION = "tracks/calibration"
CAL_NAMES = PARAMETER_NAMES
CAL_COLORS = (BLUE, ORANGE, GREEN, PURPLE)
for _name, _color in zip(CAL_NAMES, CAL_COLORS, strict=True):
    SERIES[f"{CALIBRATION}/{_name}"] = (_name, _color)
    SERIES[f"{CALIBRATION}/{_name}_plus_sigma"] = (f"{_name} +1 sigma", GREY)
    SERIES[f"{CALIBRATION}/{_name}_minus_sigma"] = (f"{_name} -1 sigma", GREY)
SCALAR_ENTITIES = tuple(SERIES)
# Series drawn at the md of the station ahead of the bit (its own timeline position), for the
# advisories the well-path panels draw (the last of each metre drilled).
AHEAD_SERIES: dict[str, tuple[str, list[int]]] = {
    INC_AHEAD: ("projected ahead", PURPLE),
    INC_AHEAD_HI: ("projected ahead +1 sigma", GREY),
    INC_AHEAD_LO: ("projected ahead -1 sigma", GREY),
    AZI_AHEAD: ("projected ahead", PURPLE),
    AZI_AHEAD_HI: ("projected ahead +1 sigma", GREY),
    AZI_AHEAD_LO: ("projected ahead -1 sigma", GREY),
}
AHEAD_ENTITIES = tuple(AHEAD_SERIES)
# Survey-indexed points (one per station or interval).
POINT_SERIES: dict[str, tuple[str, list[int]]] = {
    BUILD_MEASURED: ("measured (surveys)", RED),
    TURN_MEASURED: ("measured (surveys)", RED),
    INC_SURVEYED: ("surveyed", RED),
    INC_CONTINUOUS: ("continuous (MWD)", GREEN),
    AZI_SURVEYED: ("surveyed", RED),
}
# One alarm-strip row per flag, in bit order.
ALARM_FLAGS = tuple(f for f in AdvisoryFlag if f.value and f.name)
ALARM_COLORS = {sev: list(rgb) for sev, rgb in SEVERITY_RGB.items()}  # by the flag's severity

DEPTH_LABEL_STEP_M = 100.0  # m: md labels on the well path at multiples of this (or more)
DEPTH_LABELS = 4  # about this many md labels along the path
UI_LINE, UI_THIN, UI_POINT = -1.5, -0.5, -3.0  # negative radii are UI points in Rerun
BAND = [255, 200, 150]  # colour of the projection band
PLAN_COLOR = [0, 200, 120]  # the well plan in the well-path panels (a green of its own)
PLAN_LINE = -3.5  # UI points: wider than the surveyed path, so it shows on both sides of it
PLAN_DRAW_ORDER = 15.0  # under the surveyed path and the projection (Rerun's default 2D line order: 20)
PLAN_AHEAD_SHOWN_M = 100.0  # m: the plan is drawn to this far beyond the newest station
GRID_LINES = 6  # about this many grid lines per axis of the section and plan views
STATION_RADIUS = -6.0  # UI points: the projected stations (visible at the scale of the whole well)
PROJECTION_ROW_STEP_CM = 100  # the well-path projection: the last advisory of each metre of md drilled
LEVEL: dict[Status, str] = {  # Rerun's TextLogLevel values
    Status.OK: "INFO",
    Status.WARN: "WARN",
    Status.ERROR: "ERROR",
}
RANGE_PERCENTILES = (1.0, 99.0)  # the track ranges cover these percentiles of the values drawn
LEGEND_HEADROOM = 0.45  # fraction of the data span kept free above the data for the legend


def _whole() -> list[rrb.VisibleTimeRange]:
    inf = rrb.TimeRangeBoundary.infinite
    return [
        rrb.VisibleTimeRange(MD_TIMELINE, start=inf(), end=inf()),
        rrb.VisibleTimeRange("time", start=inf(), end=inf()),
    ]


def _series(
    origin: str, name: str, y_range: tuple[float, float] | None = None, legend: bool = True
) -> rrb.TimeSeriesView:
    """A depth track over the whole recording; legend top-left, above the data when y_range leaves room."""
    inf = rrb.TimeRangeBoundary.infinite
    return rrb.TimeSeriesView(
        origin=origin,
        name=name,
        axis_x=rrb.TimeAxis(view_range=rrb.TimeRange(start=inf(), end=inf())),
        axis_y=rrb.ScalarAxis(range=y_range) if y_range is not None else None,
        plot_legend=rrb.PlotLegend(rrb.Corner2D.LeftTop, visible=legend),
        time_ranges=_whole(),
    )


RATIO = "tracks/ratio"
TRACK_TITLES = {  # view origin -> title (units in every one; short enough for its column)
    "tracks/wob": "WOB (kN)",
    "tracks/force": "RSS force (kN)",
    RATIO: "Steering ratio (%)",
    "tracks/toolface": "Toolface (°, 90 right)",
    "tracks/build": "Build (°/30 m)",
    "tracks/turn": "Turn (°/30 m, > 0 right)",
    "tracks/inclination": "Inclination (°)",
    "tracks/azimuth": "Azimuth (°)",
    "tracks/tilt": "Tilt (°)",
    "tracks/overgauge": "Overgauge",
    ALARMS: "Alarms by severity",
    CALIBRATION: "gΦ blue, gw orange, bb green, br purple ±1σ",
}
SINGLE_SERIES = {"tracks/wob", "tracks/tilt", "tracks/overgauge"}  # the title says it all: no legend
NO_LEGEND = SINGLE_SERIES | {CALIBRATION}  # the calibration title names its colours
SPATIAL_TITLES = {
    SECTION: "Section (m), TVD down",
    PLAN: "Plan (m), north up",
    PATH3D: "3D (m): east, north, up",
    "tendency": "Tendency: k1, ηΨ (log)",
    "advice": "Advice at the bit",
    "advisories": "Advisory log (changes)",
}
# The layout: rows of (view origin, column share); the last column of the bottom row holds the
# advice panel above the log. The x axis of every track is the md timeline (cm).
ROW1 = (("tracks/wob", 4), ("tracks/force", 4), (RATIO, 4), ("tracks/toolface", 5), ("tracks/build", 4),
        ("tracks/turn", 5))
ROW2 = (("tracks/inclination", 4), ("tracks/azimuth", 4), ("tracks/tilt", 3), ("tracks/overgauge", 3),
        (CALIBRATION, 7), (ALARMS, 5))
ROW3 = ((SECTION, 3), (PLAN, 3), (PATH3D, 3), ("tendency", 3), ("advice", 4), ("advisories", 4))
ROW_SHARES = (3, 3, 5)
TEXT_ROW_SHARES = (3, 2)  # advice above the log in the last column
VIEWER_WIDTH_PX = 1600  # the window the titles are fitted to (the browser test's)
TITLE_CHAR_PX = 7.0  # the viewer's title font: about this many pixels per character (measured)
TITLE_PAD_PX = 120.0  # the title bar's icon and buttons (measured on the 0.41 web viewer)


def title_widths() -> dict[str, tuple[str, float]]:
    """Every view's title and the width of its column (px) at VIEWER_WIDTH_PX."""
    titles = TRACK_TITLES | SPATIAL_TITLES
    out: dict[str, tuple[str, float]] = {}
    for row in (ROW1, ROW2, ROW3[:-1]):
        total = sum(share for _, share in row)
        for origin, share in row:
            out[origin] = (titles[origin], VIEWER_WIDTH_PX * share / total)
    total = sum(share for _, share in ROW3[:-1])
    out["advisories"] = (titles["advisories"], VIEWER_WIDTH_PX * ROW3[-2][1] / total)
    return out


def blueprint(y_ranges: dict[str, tuple[float, float]] | None = None) -> rrb.Blueprint:
    """The layout: two rows of depth tracks, then the well views, the map, the advice and the log.

    ``y_ranges`` (view origin -> (min, max)) fixes the vertical range of tracks so that the
    legend sits in free space above the data; without it, Rerun fits the data.
    """
    yr = y_ranges or {}

    def track(origin: str) -> rrb.TimeSeriesView:
        return _series(origin, TRACK_TITLES[origin], yr.get(origin), legend=origin not in NO_LEGEND)

    t = SPATIAL_TITLES
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(*(track(o) for o, _ in ROW1), column_shares=[s for _, s in ROW1]),
            rrb.Horizontal(*(track(o) for o, _ in ROW2), column_shares=[s for _, s in ROW2]),
            rrb.Horizontal(
                rrb.Spatial2DView(origin=SECTION, name=t[SECTION], time_ranges=None),
                rrb.Spatial2DView(origin=PLAN, name=t[PLAN]),
                rrb.Spatial3DView(origin=PATH3D, name=t[PATH3D], line_grid=rrb.LineGrid3D(visible=False)),
                rrb.Spatial2DView(origin="tendency", name=t["tendency"]),
                rrb.Vertical(
                    rrb.TextDocumentView(origin="advice", name=t["advice"]),
                    rrb.TextLogView(origin="advisories", name=t["advisories"]),
                    row_shares=list(TEXT_ROW_SHARES),
                ),
                column_shares=[s for _, s in ROW3[:-1]],
            ),
            row_shares=list(ROW_SHARES),
        ),
        rrb.TimePanel(timeline=MD_TIMELINE),
        collapse_panels=True,
    )


def md_of(a: Advisory) -> float:
    """The depth an advisory is drawn at (m): bit depth, else survey md, else NaN."""
    i = a.inputs
    if i.wob is not None and math.isfinite(i.wob.bit_depth_m):
        return i.wob.bit_depth_m
    return i.survey.md_m if i.survey is not None else math.nan


def nice_step(span: float, lines: int = GRID_LINES) -> float:
    """A 1-2-5 grid step giving about ``lines`` lines over ``span`` (m)."""
    raw = max(span, 1.0) / lines
    mag = 10 ** math.floor(math.log10(raw))
    return float(next(m * mag for m in (1, 2, 5, 10) if m * mag >= raw))


def grid_2d(
    x: np.ndarray, y: np.ndarray, y_sign: float = 1.0
) -> tuple[list[np.ndarray], np.ndarray, list[str]]:
    """Grid lines covering the points (x, y) with a 1-2-5 step, and their value labels.

    The x labels go below the grid (image y grows down), the y labels left of it; a y label
    shows ``y_sign * y`` (the plan view draws -north).
    """
    x0, x1, y0, y1 = float(np.min(x)), float(np.max(x)), float(np.min(y)), float(np.max(y))
    step = nice_step(max(x1 - x0, y1 - y0))
    xs = np.arange(math.floor(x0 / step), math.ceil(x1 / step) + 1) * step
    ys = np.arange(math.floor(y0 / step), math.ceil(y1 / step) + 1) * step
    lines = [np.array([[gx, ys[0]], [gx, ys[-1]]]) for gx in xs]
    lines += [np.array([[xs[0], gy], [xs[-1], gy]]) for gy in ys]
    pos = np.array([[gx, ys[-1] + 0.3 * step] for gx in xs] + [[xs[0] - 0.3 * step, gy] for gy in ys])
    labels = [f"{gx:.0f}" for gx in xs] + [f"{y_sign * gy:.0f}" for gy in ys]
    return lines, pos, labels


@dataclass
class _Buffer:
    md: list[float] = field(default_factory=list)  # cm, NaN without a depth
    t: list[float] = field(default_factory=list)
    values: dict[str, list[float]] = field(default_factory=lambda: {e: [] for e in SCALAR_ENTITIES})
    ahead_md: list[float] = field(default_factory=list)  # cm of the station ahead, NaN without one
    ahead: dict[str, list[float]] = field(default_factory=lambda: {e: [] for e in AHEAD_ENTITIES})
    alarms: dict[AdvisoryFlag, list[float]] = field(default_factory=lambda: {f: [] for f in ALARM_FLAGS})
    map_points: list[tuple[float, float]] = field(default_factory=list)
    projections: list[DrawnProjection | None] = field(default_factory=list)
    section_azimuth_rad: list[float] = field(default_factory=list)  # the VS azimuth in force
    records: list[AdvisoryRecord] = field(default_factory=list)  # the message records (advice panel)


@dataclass(frozen=True)
class _Station:
    md_m: float
    inclination_rad: float
    azimuth_rad: float
    t_s: float


def tie_in_of(twin: TwinConfig) -> tuple[float, float, float]:
    """(TVD, north, east) of the twin's first survey station (m): the frame of its positions."""
    return twin.tie_in_tvd_m, twin.tie_in_north_m, twin.tie_in_east_m


def wrap_angle(a: float) -> float:
    """An angle difference wrapped to (-pi, pi]."""
    return math.remainder(a, 2.0 * math.pi)


def _drawn(st: ProjectedStation) -> DrawnStation:
    return DrawnStation(st.md_m, st.inclination_rad, st.inclination_sigma_rad, st.azimuth_rad,
                        st.azimuth_sigma_rad, st.tvd_m, st.north_m, st.east_m)


def projection_of(a: Advisory) -> DrawnProjection | None:
    """The twin's projection an advisory carries, as drawn (None: it carries none it can draw)."""
    if a.twin is None:
        return None
    p = DrawnProjection(_drawn(a.twin.bit), _drawn(a.twin.ahead))
    return p if p.drawable() else None


def track_values(a: Advisory, record: AdvisoryRecord | None = None) -> dict[str, float]:
    """The value of every depth-track series at the advisory (units of the track titles).

    Each is a field of the advisory: the inputs used, the prediction, the steering advice and
    the twin's rates, toolfaces, projection and parameters (NaN where it carries none). The
    steering ratio is read from its message record (``record``, made when not given).
    """
    rec = record if record is not None else advisory_record(a)
    nan = math.nan
    p, s, i, tw = a.prediction, a.steering, a.inputs, a.twin
    fmax = a.actuator_force_max_n / N_PER_KN
    cal = a.calibrated_build_rate_deg_per_30m
    cal_sigma = a.calibrated_build_rate_sigma_deg_per_30m
    bit = tw.bit if tw is not None else None
    proj = bit.inclination_rad * DEG_PER_RAD if bit is not None else nan
    proj_sigma = bit.inclination_sigma_rad * DEG_PER_RAD if bit is not None else nan
    azi = bit.azimuth_rad * DEG_PER_RAD if bit is not None else nan
    azi_sigma = bit.azimuth_sigma_rad * DEG_PER_RAD if bit is not None else nan
    if tw is not None and math.isfinite(tw.target_turn_rate_deg_per_30m):
        turn_target = tw.target_turn_rate_deg_per_30m
    else:
        turn_target = s.target_turn_deg_per_30m if s is not None else nan
    # the message's fields: the planar advice's signed force, the twin's magnitude and toolface
    recommended_n, recommended_tf = recommended_polar(
        s.force_n if s is not None else nan,
        tw.recommended_force_magnitude_n if tw is not None else nan,
        tw.recommended_toolface_rad if tw is not None else nan)
    commanded_n, commanded_tf = (force_polar(i.steering.force_n, i.steering.toolface_rad)
                                 if i.steering else (nan, nan))
    if tw is not None:
        curvature_tf, turn = tw.effective_toolface_rad, tw.turn_rate_deg_per_30m
    else:
        curvature_tf = p.curvature_toolface_rad if p is not None else nan
        turn = p.turn_rate_deg_per_30m if p is not None else nan
    row = {
        WOB: i.wob.wob_n / N_PER_KN if i.wob else nan,
        FORCE: commanded_n / N_PER_KN,
        FORCE_RECOMMENDED: recommended_n / N_PER_KN,
        FORCE_MAX: fmax,
        RATIO_RECOMMENDED: _field(rec, "recommended_steering_ratio_pct"),
        RATIO_REQUIRED: _field(rec, "required_steering_ratio_pct"),
        RATIO_FULL: RATIO_FULL_PCT,
        TOOLFACE_COMMANDED: commanded_tf,
        TOOLFACE_CURVATURE: toolface_deg(curvature_tf),
        TOOLFACE_RECOMMENDED: recommended_tf,
        BUILD_PREDICTED: p.build_rate_deg_per_30m if p else nan,
        BUILD_PHYSICS: tw.physics_build_rate_deg_per_30m if tw is not None else nan,
        BUILD_CAL_HI: cal + cal_sigma,
        BUILD_CAL_LO: cal - cal_sigma,
        BUILD_TARGET: a.target_build_rate_deg_per_30m,
        TURN_PREDICTED: turn,
        TURN_TARGET: turn_target,
        INC_CHORD: a.chord_inclination_rad * DEG_PER_RAD,
        INC_PROJECTED: proj,
        INC_PROJ_HI: proj + proj_sigma,
        INC_PROJ_LO: proj - proj_sigma,
        AZI_PROJECTED: azi,
        AZI_PROJ_HI: azi + azi_sigma,
        AZI_PROJ_LO: azi - azi_sigma,
        TILT: p.bit_tilt_rad * DEG_PER_RAD if p else nan,
        OVERGAUGE: p.overgauge if p else nan,
    }
    for k, n in enumerate(CAL_NAMES):
        v, sd = (tw.parameters[k], tw.sigmas[k]) if tw is not None else (nan, nan)
        row[f"{CALIBRATION}/{n}"] = v
        row[f"{CALIBRATION}/{n}_plus_sigma"] = v + sd
        row[f"{CALIBRATION}/{n}_minus_sigma"] = v - sd
    return row


def _field(rec: AdvisoryRecord, name: str) -> float:
    """A float field of the message record (NaN when it has none of that name)."""
    v = getattr(rec, name, math.nan)
    return float(v) if isinstance(v, int | float) else math.nan


def ahead_values(a: Advisory) -> tuple[float, dict[str, float]]:
    """The md (m) of the station ahead and the values of its series there (deg; NaN: none)."""
    nan = math.nan
    ahead = a.twin.ahead if a.twin is not None else None
    if ahead is None:
        return nan, dict.fromkeys(AHEAD_ENTITIES, nan)
    inc, inc_s = ahead.inclination_rad * DEG_PER_RAD, ahead.inclination_sigma_rad * DEG_PER_RAD
    azi, azi_s = ahead.azimuth_rad * DEG_PER_RAD, ahead.azimuth_sigma_rad * DEG_PER_RAD
    return ahead.md_m, {
        INC_AHEAD: inc, INC_AHEAD_HI: inc + inc_s, INC_AHEAD_LO: inc - inc_s,
        AZI_AHEAD: azi, AZI_AHEAD_HI: azi + azi_s, AZI_AHEAD_LO: azi - azi_s,
    }  # fmt: skip


@dataclass(frozen=True)
class ProjectionColumns:
    """The well-path projection of a run of advisories as Rerun logs it: one row per advisory
    drawn (:func:`projection_columns`), in (row, point, coordinate) arrays."""

    rows: np.ndarray  # indices of those advisories in the run
    section_line: np.ndarray  # (n, 2, 2) VS, TVD of the bit and the station ahead
    section_band: np.ndarray  # (n, 2, 2, 2) the two inclination sigma lines
    plan_line: np.ndarray  # (n, 2, 2) east, -north
    plan_band: np.ndarray  # (n, 2, 2, 2) the two azimuth sigma lines
    path_line: np.ndarray  # (n, 2, 3) east, north, up
    path_band: np.ndarray  # (n, 4, 2, 3) all four sigma lines


def thinned_rows(md_cm: np.ndarray, step_cm: int = PROJECTION_ROW_STEP_CM) -> np.ndarray:
    """Indices of the last row of each run of consecutive rows in one ``step_cm`` bin of md
    (rows without an md are left out)."""
    ok = np.flatnonzero(np.isfinite(md_cm))
    if not len(ok):
        return ok
    bins = np.floor(md_cm[ok] / step_cm)
    last = np.append(bins[1:] != bins[:-1], True)
    return np.asarray(ok[last], dtype=np.int64)


def projection_columns(projections: list[DrawnProjection | None], section_azimuth_rad: list[float],
                       md_cm: np.ndarray | None = None) -> ProjectionColumns:
    """The arrays :class:`RerunSink` sends for the projections of a run of advisories.

    With ``md_cm`` (the advisories' md timeline), only the advisories that carry a projection
    and are the last of their metre of md (:func:`thinned_rows`) are drawn: the well-path panels
    show one projection per metre drilled, the depth tracks every advisory.
    """
    have = np.array([p is not None for p in projections], dtype=bool)
    if md_cm is not None:
        md = np.where(have, np.asarray(md_cm, dtype=float), np.nan)
        rows = thinned_rows(md)
    else:
        rows = np.flatnonzero(have)
    rows = rows.astype(np.int64)
    sec_l, sec_b, pl_l, pl_b, p3_l, p3_b = [], [], [], [], [], []
    for k in rows:
        p = projections[int(k)]
        assert p is not None
        az = section_azimuth_rad[int(k)]
        line = p.line()
        cone = p.sigma_lines()
        sec_l.append(section_xy(line, az))
        sec_b.append([section_xy(c, az) for c in cone[INCLINATION_CONE]])
        pl_l.append(plan_xy(line))
        pl_b.append([plan_xy(c) for c in cone[AZIMUTH_CONE]])
        p3_l.append(enu(line))
        p3_b.append([enu(c) for c in cone])
    n = len(rows)
    return ProjectionColumns(
        rows,
        np.asarray(sec_l, dtype=float).reshape(n, 2, 2),
        np.asarray(sec_b, dtype=float).reshape(n, 2, 2, 2),
        np.asarray(pl_l, dtype=float).reshape(n, 2, 2),
        np.asarray(pl_b, dtype=float).reshape(n, 2, 2, 2),
        np.asarray(p3_l, dtype=float).reshape(n, 2, 3),
        np.asarray(p3_b, dtype=float).reshape(n, 4, 2, 3),
    )


class RerunSink:
    """Turns advisories into a Rerun recording (file or viewer). Not thread-safe: one writer.

    Args:
        model: The model in use (limits, tendency map).
        recording: A RecordingStream already connected or saving.
        fit_legends: At close, send a blueprint whose track ranges leave room for the
            legends above the data (for recordings written to a file).
        tie_in: (TVD, north, east) of the first survey station (m): the twin's
            ``projection.tie_in_*``, so that the surveyed path and the projection share a frame.
        plan: The well plan (``advisor.plan_file``), drawn in the well-path panels from the
            first survey station on (:func:`~bha_advisor.view.path_drawing.drawn_plan`).
    """

    def __init__(
        self,
        model: StationaryModel,
        recording: rr.RecordingStream,
        fit_legends: bool = False,
        tie_in: tuple[float, float, float] = (0.0, 0.0, 0.0),
        plan: WellPlan | None = None,
    ) -> None:
        self.rec = recording
        self.model = model
        self.fit_legends = fit_legends
        self.tie_in = tie_in
        self.plan = plan
        self.drawn_plan: DrawnPlan | None = None  # once the first survey station ties it
        self._buf = _Buffer()
        self._last_state: tuple[Status, AdvisoryFlag] | None = None
        self._stations: list[_Station] = []
        self._seen_flags: set[AdvisoryFlag] = set()
        self._extent: dict[str, list[float]] = {}  # view origin -> finite values drawn (for the ranges)
        self.rows = 0
        self.log_entries = 0
        self._map = tendency_map(model)
        self._log_static()

    @classmethod
    def to_file(
        cls,
        model: StationaryModel,
        path: str | Path,
        recording_id: str = "replay",
        tie_in: tuple[float, float, float] = (0.0, 0.0, 0.0),
        plan: WellPlan | None = None,
    ) -> RerunSink:
        rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        rec.save(str(path), default_blueprint=blueprint())
        return cls(model, rec, fit_legends=True, tie_in=tie_in, plan=plan)

    def _log_static(self) -> None:
        r = self.rec
        for entity, (name, color) in (SERIES | AHEAD_SERIES).items():
            width = 1.0 if "sigma" in entity or "limit" in entity else 2.0
            r.log(entity, rr.SeriesLines(colors=[color], names=[name], widths=[width]), static=True)
        for entity, (name, color) in POINT_SERIES.items():
            r.log(entity, rr.SeriesPoints(colors=[color], names=[name], marker_sizes=[4.0]), static=True)
        r.log(MAP_IMAGE, rr.Image(self._map.image), static=True)
        r.log(PATH3D, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    def _alarm_style(self, f: AdvisoryFlag) -> None:
        """The flag's row: coloured by its severity, the legend naming both."""
        severity = SEVERITY[f]
        k = ALARM_FLAGS.index(f)
        self.rec.log(
            f"{ALARMS}/{f.name}",
            rr.SeriesLines(colors=[ALARM_COLORS[severity]], names=[f"{k}: {f.name} ({severity.name})"],
                           widths=[6.0]),
            static=True,
        )

    def add(self, a: Advisory) -> None:
        """Buffer one advisory (sent at the next flush)."""
        b = self._buf
        md_m = md_of(a)
        t = a.stamp_ns / NS_PER_S
        p, i = a.prediction, a.inputs
        nan = math.nan
        b.md.append(float(round(md_m * CM_PER_M)) if math.isfinite(md_m) else nan)
        b.t.append(t)
        record = advisory_record(a)
        b.records.append(record)
        for entity, v in track_values(a, record).items():
            b.values[entity].append(v)
            if math.isfinite(md_m) and "sigma" not in entity:  # bands may run off the range
                self._widen(entity, v)
        ahead_md_m, ahead = ahead_values(a)
        b.ahead_md.append(float(round(ahead_md_m * CM_PER_M)) if math.isfinite(ahead_md_m) else nan)
        for entity, v in ahead.items():
            b.ahead[entity].append(v)
            if math.isfinite(ahead_md_m) and "sigma" not in entity:
                self._widen(entity, v)
        for k, f in enumerate(ALARM_FLAGS):
            raised = f in a.flags
            b.alarms[f].append(float(k) if raised else nan)
            if raised and f not in self._seen_flags:
                self._seen_flags.add(f)
                self._alarm_style(f)
        b.map_points.append(
            self._map.pixel(*operating_point(self.model, p.dimensionless.pi_c)) if p else (nan, nan)
        )
        state = (a.status, a.flags)
        if state != self._last_state:
            self._log_change(a, md_m, t)
            self._last_state = state
        if i.survey is not None and (not self._stations or i.survey.md_m > self._stations[-1].md_m):
            self._on_survey(a, t)
        b.projections.append(projection_of(a))
        b.section_azimuth_rad.append(self._stations[-1].azimuth_rad if self._stations else nan)
        self.rows += 1

    def add_continuous(self, samples: list[ContinuousInclinationSample]) -> None:
        """The MWD continuous inclination readings as points on the inclination track, at the
        sensor's md (readings without a finite md or inclination are not drawn)."""
        rows = [(s.md_m, s.stamp_ns / NS_PER_S, s.inclination_rad * DEG_PER_RAD) for s in samples
                if math.isfinite(s.md_m) and math.isfinite(s.inclination_rad)]
        if not rows:
            return
        md, t, inc = (np.array(c, dtype=float) for c in zip(*rows, strict=True))
        self.rec.send_columns(INC_CONTINUOUS, indexes=[
            rr.TimeColumn(MD_TIMELINE, sequence=np.round(md * CM_PER_M).astype(np.int64)),
            rr.TimeColumn("time", timestamp=t)], columns=rr.Scalars.columns(scalars=inc))
        for v in inc.tolist():
            self._widen(INC_CONTINUOUS, v)

    def _widen(self, entity: str, v: float) -> None:
        if math.isfinite(v):
            self._extent.setdefault(entity.rsplit("/", 1)[0], []).append(v)

    def _log_change(self, a: Advisory, md_m: float, t: float) -> None:
        """One log entry for a change of status or flags: a short body, the details beside it."""
        before = self._last_state[1] if self._last_state else AdvisoryFlag.NONE
        raised = [f.name for f in ALARM_FLAGS if f in a.flags and f not in before]
        cleared = [f.name for f in ALARM_FLAGS if f in before and f not in a.flags]
        parts = [f"+{n}" for n in raised] + [f"-{n}" for n in cleared]
        body = f"{a.status.name}: " + (" ".join(parts) if parts else "status change")
        if not a.flags:
            body = f"{a.status.name}: all flags clear"
        s = a.steering
        details = "; ".join(a.reasons) or "all inputs valid"
        if s is not None:
            details = (
                f"command {s.force_n / N_PER_KN:+.2f} kN for {a.target_build_rate_deg_per_30m:+.2f} "
                f"deg/30 m ({'clamped' if s.clamped else 'reachable'}); " + details
            )
        r = self.rec
        if math.isfinite(md_m):
            r.set_time(MD_TIMELINE, sequence=round(md_m * CM_PER_M))
        else:
            r.reset_time()
        r.set_time("time", timestamp=t)
        r.log(LOG, rr.TextLog(body, level=LEVEL[a.status]), rr.AnyValues(details=details))
        self.log_entries += 1

    def _on_survey(self, a: Advisory, t: float) -> None:
        sv = a.inputs.survey
        assert sv is not None
        st = _Station(sv.md_m, sv.inclination_rad, sv.azimuth_rad, t)
        prev = self._stations[-1] if self._stations else None
        if prev is None and self.plan is not None:
            self.drawn_plan = drawn_plan(self.plan, st.md_m, self.tie_in)
        self._stations.append(st)
        r = self.rec
        r.set_time(MD_TIMELINE, sequence=round(st.md_m * CM_PER_M))
        r.set_time("time", timestamp=t)
        r.log(INC_SURVEYED, rr.Scalars(st.inclination_rad * DEG_PER_RAD))
        r.log(AZI_SURVEYED, rr.Scalars(st.azimuth_rad * DEG_PER_RAD))
        self._widen(INC_SURVEYED, st.inclination_rad * DEG_PER_RAD)
        self._widen(AZI_SURVEYED, st.azimuth_rad * DEG_PER_RAD)
        if prev is not None:
            dmd = st.md_m - prev.md_m
            measured = a.measured_build_rate_deg_per_30m
            if math.isfinite(measured):
                r.log(BUILD_MEASURED, rr.Scalars(measured))
                self._widen(BUILD_MEASURED, measured)
            turn = wrap_angle(st.azimuth_rad - prev.azimuth_rad) / dmd  # d(azimuth)/ds, as the model's
            r.log(TURN_MEASURED, rr.Scalars(turn * DEG_PER_RAD * DLS_COURSE_30M_M))
            self._widen(TURN_MEASURED, turn * DEG_PER_RAD * DLS_COURSE_30M_M)
        self._log_path(projection_of(a))

    def _log_path(self, projection: DrawnProjection | None) -> None:
        """The surveyed path with its grid and depth labels, at the newest station.

        The grid covers the path and the projection of the advisory that brought the station.
        """
        if len(self._stations) < 2:
            return
        mds = np.array([s.md_m for s in self._stations])
        incs = np.array([s.inclination_rad for s in self._stations])
        azis = np.array([s.azimuth_rad for s in self._stations])
        path = minimum_curvature(mds, incs, azis, tie_in=self.tie_in)
        tne = np.column_stack([path.tvd_m, path.north_m, path.east_m])
        extra = [projection.line(), *projection.sigma_lines()] if projection is not None else []
        last = self._stations[-1]
        plan = self.drawn_plan.until(last.md_m + PLAN_AHEAD_SHOWN_M) if self.drawn_plan is not None else None
        if plan is not None:
            extra.append(plan.line)
        az = float(azis[-1])  # vertical section along the current azimuth
        label_step = max(DEPTH_LABEL_STEP_M, nice_step(float(mds[-1] - mds[0]), DEPTH_LABELS))
        labels_at = np.searchsorted(
            mds, np.arange(math.ceil(mds[0] / label_step) * label_step, mds[-1] + 1e-9, label_step)
        )
        labels_at = np.unique(np.clip(labels_at, 0, len(mds) - 1))  # the projection is at the newest
        label_text = [f"md {mds[k]:.0f} m" for k in labels_at]
        r = self.rec
        r.set_time(MD_TIMELINE, sequence=round(last.md_m * CM_PER_M))
        r.set_time("time", timestamp=last.t_s)
        views: tuple[tuple[str, Callable[[np.ndarray], np.ndarray], float], ...] = (
            (SECTION, lambda x: section_xy(x, az), 1.0),
            (PLAN, plan_xy, -1.0),
        )
        for origin, proj, y_sign in views:
            allp = np.vstack([proj(tne), *(proj(x) for x in extra)])
            lines, gpos, glabels = grid_2d(allp[:, 0], allp[:, 1], y_sign)
            r.log(
                f"{origin}/grid",
                rr.LineStrips2D(lines, colors=[[70, 70, 70]], radii=[UI_THIN], draw_order=0.0),
            )
            r.log(
                f"{origin}/grid_labels",
                rr.Points2D(
                    gpos, labels=glabels, radii=[UI_THIN], colors=[[160, 160, 160]], show_labels=True
                ),
            )
            r.log(f"{origin}/surveyed", rr.LineStrips2D([proj(tne)], colors=[BLUE], radii=[UI_LINE]))
            if plan is not None:
                r.log(f"{origin}/{WELL_PLAN}", rr.LineStrips2D(
                    [proj(plan.line)], colors=[PLAN_COLOR], radii=[PLAN_LINE], labels=["plan"],
                    draw_order=PLAN_DRAW_ORDER))
                r.log(f"{origin}/{WELL_PLAN}_stations", rr.Points2D(
                    proj(plan.stations), colors=[PLAN_COLOR], radii=[UI_POINT], draw_order=PLAN_DRAW_ORDER))
            r.log(
                f"{origin}/depth_labels",
                rr.Points2D(
                    proj(tne)[labels_at],
                    labels=label_text,
                    radii=[UI_POINT],
                    colors=[BLUE],
                    show_labels=True,
                ),
            )
        p3 = enu(tne)
        r.log(PATH_SURVEYED, rr.LineStrips3D([p3], colors=[BLUE], radii=[UI_LINE]))
        if plan is not None:
            r.log(PATH_WELL_PLAN, rr.LineStrips3D([enu(plan.line)], colors=[PLAN_COLOR], radii=[PLAN_LINE],
                                                  labels=["plan"]))
            r.log(PATH_PLAN_STATIONS, rr.Points3D(enu(plan.stations), colors=[PLAN_COLOR], radii=[UI_POINT]))
        r.log(
            f"{PATH3D}/depth_labels",
            rr.Points3D(p3[labels_at], labels=label_text, radii=[UI_POINT], colors=[BLUE]),
        )
        allp = np.vstack([p3, *(enu(x) for x in extra)])
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        step = nice_step(float(max(hi[0] - lo[0], hi[1] - lo[1], 1.0)))
        xs = np.arange(math.floor(lo[0] / step), math.ceil(hi[0] / step) + 1) * step
        ys = np.arange(math.floor(lo[1] / step), math.ceil(hi[1] / step) + 1) * step
        z = float(lo[2])  # the reference grid lies at the deepest point drawn
        grid = [np.array([[x, ys[0], z], [x, ys[-1], z]]) for x in xs] + [
            np.array([[xs[0], y, z], [xs[-1], y, z]]) for y in ys
        ]
        r.log(f"{PATH3D}/grid", rr.LineStrips3D(grid, colors=[[90, 90, 90]], radii=[UI_THIN]))
        r.log(
            f"{PATH3D}/north",
            rr.Arrows3D(
                origins=[[xs[0], ys[0], z]],
                vectors=[[0.0, step, 0.0]],
                colors=[RED],
                labels=["N"],
                radii=[0.02 * step],
            ),
        )

    def flush(self) -> None:
        """Send everything buffered since the last flush."""
        b = self._buf
        if b.t:
            md = np.asarray(b.md, dtype=float)
            t = np.asarray(b.t, dtype=float)
            on_md = np.flatnonzero(np.isfinite(md))
            timeless = np.flatnonzero(~np.isfinite(md))
            if len(on_md):
                self._send(
                    b,
                    on_md,
                    [
                        rr.TimeColumn(MD_TIMELINE, sequence=md[on_md].astype(np.int64)),
                        rr.TimeColumn("time", timestamp=t[on_md]),
                    ],
                )
            if len(timeless):
                self._send(b, timeless, [rr.TimeColumn("time", timestamp=t[timeless])])
            self._send_projection(b, md, t)
            self._send_advice(b, md, t)
        self._buf = _Buffer()

    def _send_advice(self, b: _Buffer, md: np.ndarray, t: np.ndarray) -> None:
        """The advice panel: the advice of the last advisory of each metre drilled (and of the
        last advisory of the run), at its md, so that the panel follows the time cursor."""
        sel = thinned_rows(md)
        if not len(sel):
            return
        texts = [advice_markdown(advice_summary(b.records[int(k)]), Status(b.records[int(k)].status).name)
                 for k in sel]
        self.rec.send_columns(
            ADVICE,
            indexes=[rr.TimeColumn(MD_TIMELINE, sequence=md[sel].astype(np.int64)),
                     rr.TimeColumn("time", timestamp=t[sel])],
            columns=rr.TextDocument.columns(text=texts, media_type=[rr.MediaType.MARKDOWN] * len(texts)),
        )

    def _send_projection(self, b: _Buffer, md: np.ndarray, t: np.ndarray) -> None:
        """The twin's projection of the last advisory of each metre drilled that carries one: in
        the well-path panels, and the station ahead in the inclination and azimuth tracks (at
        its own md)."""
        pc = projection_columns(b.projections, b.section_azimuth_rad, md)
        sel = pc.rows
        if not len(sel):
            return
        ahead_md = np.asarray(b.ahead_md, dtype=float)[sel]
        ahead_idx = [
            rr.TimeColumn(MD_TIMELINE, sequence=ahead_md.astype(np.int64)),
            rr.TimeColumn("time", timestamp=t[sel]),
        ]
        for entity, values in b.ahead.items():
            col = np.asarray(values, dtype=float)[sel]
            self.rec.send_columns(entity, indexes=ahead_idx, columns=rr.Scalars.columns(scalars=col))
        idx = [
            rr.TimeColumn(MD_TIMELINE, sequence=md[sel].astype(np.int64)),
            rr.TimeColumn("time", timestamp=t[sel]),
        ]
        n = len(sel)

        def strips2d(entity: str, lines: np.ndarray, color: list[int], radius: float) -> None:
            per_row = lines.shape[1] if lines.ndim == 4 else 1
            flat = lines.reshape(n * per_row, 2, 2)
            cols = rr.LineStrips2D.columns(
                strips=list(flat), colors=np.tile(color, (n * per_row, 1)), radii=np.full(n * per_row, radius)
            ).partition(np.full(n, per_row))
            self.rec.send_columns(entity, indexes=idx, columns=cols)

        def strips3d(entity: str, lines: np.ndarray, color: list[int], radius: float) -> None:
            per_row = lines.shape[1] if lines.ndim == 4 else 1
            flat = lines.reshape(n * per_row, 2, 3)
            cols = rr.LineStrips3D.columns(
                strips=list(flat), colors=np.tile(color, (n * per_row, 1)), radii=np.full(n * per_row, radius)
            ).partition(np.full(n, per_row))
            self.rec.send_columns(entity, indexes=idx, columns=cols)

        strips2d(SECTION_AHEAD, pc.section_line, ORANGE, UI_LINE)
        strips2d(SECTION_BAND, pc.section_band, BAND, UI_THIN)
        strips2d(PLAN_AHEAD, pc.plan_line, ORANGE, UI_LINE)
        strips2d(PLAN_BAND, pc.plan_band, BAND, UI_THIN)
        strips3d(PATH_AHEAD, pc.path_line, ORANGE, UI_LINE)
        strips3d(PATH_BAND, pc.path_band, BAND, UI_THIN)
        for entity, pts in ((SECTION_STATIONS, pc.section_line), (PLAN_STATIONS, pc.plan_line)):
            self.rec.send_columns(
                entity,
                indexes=idx,
                columns=rr.Points2D.columns(
                    positions=pts.reshape(2 * n, 2), colors=np.tile(ORANGE, (2 * n, 1)),
                    radii=np.full(2 * n, STATION_RADIUS),
                ).partition(np.full(n, 2)),
            )
        self.rec.send_columns(
            PATH_STATIONS,
            indexes=idx,
            columns=rr.Points3D.columns(
                positions=pc.path_line.reshape(2 * n, 3), colors=np.tile(ORANGE, (2 * n, 1)),
                radii=np.full(2 * n, STATION_RADIUS),
            ).partition(np.full(n, 2)),
        )

    def _send(self, b: _Buffer, sel: np.ndarray, idx: list[rr.TimeColumn]) -> None:
        for entity, values in b.values.items():
            col = np.asarray(values, dtype=float)[sel]
            if np.isfinite(col).any():
                self.rec.send_columns(entity, indexes=idx, columns=rr.Scalars.columns(scalars=col))
        for f, values in b.alarms.items():
            col = np.asarray(values, dtype=float)[sel]
            if f in self._seen_flags:
                self.rec.send_columns(
                    f"{ALARMS}/{f.name}", indexes=idx, columns=rr.Scalars.columns(scalars=col)
                )
        pts = np.array(b.map_points, dtype=float)[sel]
        self.rec.send_columns(
            MAP_POINT,
            indexes=idx,
            columns=rr.Points2D.columns(
                positions=pts,
                radii=np.full(len(pts), 5.0),
                colors=np.tile([255, 255, 255], (len(pts), 1)),
            ),
        )

    def y_ranges(self) -> dict[str, tuple[float, float]]:
        """Track ranges over the central values drawn, with LEGEND_HEADROOM free above them
        where a legend sits (view origin -> range)."""
        out: dict[str, tuple[float, float]] = {}
        for origin, values in self._extent.items():
            if not values:
                continue
            # the central 98 % of what is drawn, so that a prior's broad sigma at the first
            # advisories does not flatten the rest of the track
            lo, hi = (float(x) for x in np.percentile(values, RANGE_PERCENTILES))
            span = max(hi - lo, 1e-9 + 0.1 * abs(hi))
            room = 0.05 if origin in NO_LEGEND else LEGEND_HEADROOM / (1.0 - LEGEND_HEADROOM)
            out[origin] = (lo - 0.05 * span, hi + room * span)
        if self._seen_flags:
            top = max(ALARM_FLAGS.index(f) for f in self._seen_flags)
            bottom = min(ALARM_FLAGS.index(f) for f in self._seen_flags)
            span = max(top - bottom, 1)
            out[ALARMS] = (bottom - 0.5, top + 0.5 + LEGEND_HEADROOM / (1.0 - LEGEND_HEADROOM) * (span + 1))
        return out

    def close(self) -> None:
        self.flush()
        if self.fit_legends:
            self.rec.send_blueprint(blueprint(self.y_ranges()), make_active=True, make_default=True)
        self.rec.flush()
        self.rec.disconnect()


VIEWER_PROBE_TIMEOUT_S = 2.0


def probe_viewer(url: str) -> None:
    """Raise ConnectionError unless something listens at the URL's host and port."""
    parsed = urlparse(url.replace("rerun+", "", 1))
    host, port = parsed.hostname or "127.0.0.1", parsed.port or 9876
    try:
        socket.create_connection((host, port), timeout=VIEWER_PROBE_TIMEOUT_S).close()
    except OSError as exc:
        raise ConnectionError(f"no Rerun viewer listening at {host}:{port} ({exc.strerror or exc})") from None


class LiveRerun:
    """Rerun for the live node: a bounded queue and a background thread.

    ``submit`` never blocks: when the queue is full the advisory is dropped and counted.
    Any Rerun failure is reported once through ``warn`` and disables the sink; the node
    carries on. In ``connect`` mode the viewer is probed every VIEWER_CHECK_PERIOD_S (the
    gRPC stream itself buffers silently when the viewer dies): a viewer gone is such a
    failure, and every advisory submitted after it counts as dropped (:meth:`status`).
    """

    QUEUE_DEPTH = 10000
    FLUSH_PERIOD_S = 0.5
    VIEWER_CHECK_PERIOD_S = 1.0  # s between probes of a connected viewer

    def __init__(self, model: StationaryModel, mode: str, target: str, warn: Callable[[str], None],
                 tie_in: tuple[float, float, float] = (0.0, 0.0, 0.0), plan: WellPlan | None = None) -> None:
        self._tie_in = tie_in
        self._plan = plan
        self._q: queue.Queue[Advisory | StationaryModel | None] = queue.Queue(self.QUEUE_DEPTH)
        self._warn = warn
        self.dropped = 0
        self.failed = False
        self.failure = ""
        self._sink: RerunSink | None = None
        self._thread = threading.Thread(
            target=self._run, args=(model, mode, target), daemon=True, name="rerun-sink"
        )
        self._thread.start()

    def status(self) -> str:
        """For /diagnostics: ``on (N dropped)`` or ``failed: why (N dropped)``."""
        if self.failed:
            return f"failed: {self.failure} ({self.dropped} dropped)"
        return f"on ({self.dropped} dropped)"

    def submit(self, item: Advisory | StationaryModel) -> None:
        if self.failed:
            if isinstance(item, Advisory):
                self.dropped += 1  # nothing reaches the view any more
            return
        try:
            self._q.put_nowait(item)
        except queue.Full:
            self.dropped += 1

    def _run(self, model: StationaryModel, mode: str, target: str) -> None:
        try:
            rec = rr.RecordingStream(APP_ID, recording_id="live")
            if mode == "connect":
                probe_viewer(target)
                rec.connect_grpc(target, default_blueprint=blueprint())
            else:
                Path(target).parent.mkdir(parents=True, exist_ok=True)
                rec.save(target, default_blueprint=blueprint())
            self._sink = RerunSink(model, rec, tie_in=self._tie_in, plan=self._plan)
            next_check = time.monotonic() + self.VIEWER_CHECK_PERIOD_S
            while True:
                if mode == "connect" and time.monotonic() >= next_check:
                    try:
                        probe_viewer(target)
                    except ConnectionError as exc:
                        raise ConnectionError(f"the viewer went away: {exc}") from None
                    next_check = time.monotonic() + self.VIEWER_CHECK_PERIOD_S
                try:
                    item = self._q.get(timeout=self.FLUSH_PERIOD_S)
                except queue.Empty:
                    self._sink.flush()
                    continue
                if item is None:
                    break
                if isinstance(item, StationaryModel):
                    self._sink.flush()
                    self._sink.model = item
                    continue
                self._sink.add(item)
                if self._q.empty():
                    self._sink.flush()
            self._sink.close()
        except Exception as exc:  # Rerun must never take the node down
            self.failure = f"{type(exc).__name__}: {exc}"
            self.failed = True
            self.dropped += self._q.qsize()  # queued, never to be shown
            self._warn(f"rerun {mode} {target!r} failed, live view disabled: {self.failure}")

    def close(self, timeout_s: float = 5.0) -> None:
        if self._thread.is_alive():
            try:
                self._q.put(None, timeout=timeout_s)
            except queue.Full:
                pass
            self._thread.join(timeout_s)
