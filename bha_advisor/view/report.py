"""The well report: a self-contained HTML page and its PNGs, from a replay's outputs.

``build_report(replay_dir)`` reads ``advisories.mcap`` and ``summary.json`` of a replay (and
the plan file its summary names) and writes ``report.html`` with a first box (the well, the
assembly, the latest advice, the projection against the plan, the scores), drilling-log depth
tracks (depth down: WOB, force magnitude, steering ratio, toolface, build and turn rate,
inclination, azimuth, flags coloured by severity), the vertical section and plan view with the
twin's projection and the plan, the offsets from the plan, the interval scores and the
hindcast, the calibration parameters over depth and a header (well, bag, assembly,
formulation, software version). matplotlib draws the PNGs (Agg, no display); the HTML has no
external resources and references the PNGs beside it.

Every curve is a field of the advisories, read by the names of ``Advisory.msg``
(:func:`advisory_number_fields`, from the field table of :mod:`bha_advisor.msgs.fields`): the
report computes no physics and does not open the input bag. Forces and toolfaces follow
:mod:`bha_advisor.view.advice` (magnitude, and toolface in [0, 360) deg), as Rerun draws them.
The projection is the twin's, as the advisories carry it: the inclination and azimuth at the
bit and ahead with their 1 sigma at their own md, and in the well path the projected positions
with the sigma cone of :mod:`bha_advisor.view.path_drawing`. With calibration off the
advisories carry no projection, and the report says so.

Whatever is missing (no summary, a corrupt one, a value of the wrong shape, an input that is
not a regular file, no advisories, a bag without surveys, no calibration) is said in the
report where the section would be: never a traceback. The summary is read within
:data:`MAX_SUMMARY_BYTES` and by shape (:func:`summary_number`, :func:`summary_object`,
:func:`summary_list` name the key path of a value they cannot use). The files are drawn in a
temporary folder beside the report folder and swapped in only when all are written
(:func:`~bha_advisor.io.atomic.atomic_dir`), so a report that cannot be written whole fails
(:class:`~bha_advisor.io.atomic.OutputError`) and leaves the earlier one.
"""

from __future__ import annotations

import html
import json
import math
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from functools import cache
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np

from bha_advisor.bag.bags import read_all
from bha_advisor.errors import BhaAdvisorError, bounded_repr
from bha_advisor.importers.plan import read_plan
from bha_advisor.io.atomic import OutputError, atomic_dir
from bha_advisor.io.files import InputFileError, check_regular, read_bounded
from bha_advisor.jobs.plan_block import PLAN_KEY
from bha_advisor.msgs.fields import SCALAR, top_level
from bha_advisor.msgs.messages import ADVISORY_TYPE
from bha_advisor.params.record import assembly_rows
from bha_advisor.text import printable
from bha_advisor.twin.advisor import AdvisoryFlag
from bha_advisor.twin.alarms import SEVERITY, Severity
from bha_advisor.twin.calibration import PARAMETER_NAMES
from bha_advisor.units import DEG_PER_RAD, DLS_COURSE_30M_M, UnitSystem, unit_system
from bha_advisor.view.advice import (
    FULL_TURN_DEG,
    RATIO_FULL_PCT,
    advice_rows,
    advice_summary,
    force_polar,
    recommended_polar,
    severity_hex,
    side,
    toolface_deg,
)
from bha_advisor.view.output import write_png, write_readable
from bha_advisor.view.path_drawing import (
    AZIMUTH_CONE,
    INCLINATION_CONE,
    DrawnProjection,
    DrawnStation,
    drawn_plan,
    plan_xy,
    section_xy,
)
from bha_advisor.well.plan import WellPlan
from bha_advisor.well.survey import minimum_curvature

REPORT_NAME = "report.html"
TRACKS_PNG = "tracks.png"
WELL_PATH_PNG = "well_path.png"
INTERVAL_ERRORS_PNG = "interval_errors.png"
HINDCAST_ERRORS_PNG = "hindcast_errors.png"
CALIBRATION_PNG = "calibration.png"
REPORT_FILES = (REPORT_NAME, TRACKS_PNG, WELL_PATH_PNG, INTERVAL_ERRORS_PNG, HINDCAST_ERRORS_PNG,
                CALIBRATION_PNG)  # what a report folder of ours holds
FOLDER_MODE = 0o755  # the report folder is for reading, as its files (FILE_MODE)
ADVISORIES_NAME = "advisories.mcap"
SUMMARY_NAME = "summary.json"
DPI = 110
TRACK_HEIGHT_IN = 8.0
CALIBRATION_PARAMETERS = PARAMETER_NAMES
NUMBER_TYPES = frozenset({"float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
                          "int64", "uint64"})
PROJECTED_LABEL = "projected (twin)"  # the line from the bit to the station ahead in the well path
SIGMA_LABEL = "±1σ direction ahead"  # the sigma cone in the well path
PLAN_LABEL = "plan"  # the well plan's path in the well path
PLAN_STATIONS_LABEL = "plan stations"
PLAN_COLOR = "#00c878"  # the plan's green (Rerun's PLAN_COLOR)
ASSEMBLY_HEADLINE = (  # params key, name, scale to the unit printed, unit: the first box's assembly line
    ("assembly.od_m", "collar OD", 1000.0, "mm"),
    ("bit.radius_m", "bit diameter", 2000.0, "mm"),
    ("assembly.length_m", "length", 1.0, "m"),
    ("actuator.force_max_n", "F max", 1e-3, "kN"),
    ("actuator.rated_dls_deg_per_30m", "rated", 1.0, "deg/30 m at 100 %"),
)
HINDCAST_HEADLINE = ("published", "calibrated", "constant_rate")
COMMANDED_LABEL = "commanded"  # the labels of both views' force, ratio and toolface series
RECOMMENDED_LABEL = "recommended"
TOOLFACE_TICKS_DEG = (0, 90, 180, 270, 360)
HINDCAST_PREDICTORS = ("calibrated", "uncalibrated", "constant_rate")
FLAG_NAMES = tuple(f.name for f in AdvisoryFlag if f.value and f.name)


MAX_SUMMARY_BYTES = 16 * 1024 * 1024  # a replay's summary is kilobytes; json.loads costs ~10x the text


class ReportError(BhaAdvisorError):
    """The report cannot be written at all (the replay folder does not exist)."""


class SummaryError(BhaAdvisorError, ValueError):
    """A value of summary.json has the wrong shape: names the key path and what it holds."""

    def __init__(self, key: str, value: object, expected: str) -> None:
        self.key = key
        super().__init__(f"{SUMMARY_NAME} key {key} = {bounded_repr(value)}: expected {expected}")


def summary_number(value: object, key: str) -> float:
    """A number of the summary as a float (null: NaN, the summary's spelling of a non-finite value).

    Raises:
        SummaryError: not a number (a string, a list, an object, a boolean), or an integer too
            large for a float (hundreds of digits).
    """
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise SummaryError(key, value, "a number")
    try:
        return float(value)
    except OverflowError:
        raise SummaryError(key, value, "a number a float can hold") from None


def summary_object(value: object, key: str) -> dict[str, Any]:
    """A JSON object of the summary (absent: empty). Raises SummaryError for anything else."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise SummaryError(key, value, "an object")
    return value


def summary_list(value: object, key: str) -> list[Any]:
    """A JSON array of the summary (absent: empty). Raises SummaryError for anything else."""
    if value is None:
        return []
    if not isinstance(value, list):
        raise SummaryError(key, value, "a list")
    return value


def _short(value: object) -> str:
    """A summary value as short text: a string cut, anything else as a bounded repr."""
    return value[:80] if isinstance(value, str) else bounded_repr(value)


def software_version() -> str:
    try:
        return version("bha_advisor")
    except PackageNotFoundError:
        from bha_advisor import __version__

        return __version__


@cache
def advisory_number_fields() -> tuple[str, ...]:
    """The names of the numeric scalar fields of ``Advisory.msg``, in file order (the field table
    of :mod:`bha_advisor.msgs.fields`, generated from msg_defs/)."""
    fields = top_level(ADVISORY_TYPE).values()
    return tuple(f.name for f in fields if f.array == SCALAR and f.type in NUMBER_TYPES)


def _num(m: Any, name: str) -> float:
    """The message field ``name`` as a float (NaN when the message does not carry it)."""
    v = getattr(m, name, None)
    if isinstance(v, int | float) and not isinstance(v, bool):
        return float(v)
    return math.nan


@dataclass
class Tracks:
    """The advisories as columns named as the message fields (SI, and the deg/30 m fields), with
    their depth."""

    md_m: np.ndarray
    depth_source: str
    columns: dict[str, np.ndarray]
    flags: np.ndarray  # uint32 validity masks
    formulation: str
    upper: str
    surveys: np.ndarray  # (n, 3): md (m), inclination (rad), azimuth (rad), unique increasing md
    latest: Any = None  # the last advisory with a depth, decoded (the first box's advice)

    def has(self, name: str) -> bool:
        c = self.columns.get(name)
        return c is not None and bool(np.isfinite(c).any())


def load_tracks(advisories: Path) -> Tracks:
    """Columns of every advisory in the MCAP; depth = the bit depth, else the latest survey md.

    Raises:
        BagError: the advisories file cannot be read.
        InputFileError: the advisories file is not a regular file (a FIFO is refused, not waited on).
    """
    check_regular(advisories, "advisories")
    msgs, _ = read_all(advisories)
    decoded = [m.decode() for m in msgs if m.type_name == ADVISORY_TYPE]
    cols = {
        name: np.array([_num(d, name) for d in decoded], dtype=float) for name in advisory_number_fields()
    }
    flags = np.array([int(getattr(d, "validity_mask", 0)) for d in decoded], dtype=np.uint32)
    md = cols["bit_depth_m"].copy()
    source = "bit depth (advisory)"
    if not np.isfinite(md).any():
        md = cols["survey_md_m"].copy()
        source = "latest survey md (no bit depth in the advisories)"
    else:
        md = np.where(np.isfinite(md), md, cols["survey_md_m"])
    seen: dict[float, tuple[float, float, float]] = {}
    for d in decoded:
        s = float(d.survey_md_m)
        if math.isfinite(s) and s not in seen:
            seen[s] = (s, float(d.survey_inclination_rad), float(d.survey_azimuth_rad))
    stations = sorted(seen.values())
    surveys = np.array(stations, dtype=float).reshape(-1, 3)
    if len(surveys) > 1:  # a survey md going backwards is not a station of the path
        keep = np.concatenate([[True], np.diff(surveys[:, 0]) > 0])
        surveys = surveys[keep]
    first = decoded[0] if decoded else None
    with_depth = np.flatnonzero(np.isfinite(md))
    return Tracks(
        md,
        source,
        cols,
        flags,
        str(getattr(first, "formulation", "")) if first else "",
        str(getattr(first, "upper_condition", "")) if first else "",
        surveys,
        decoded[int(with_depth[-1])] if len(with_depth) else None,
    )


def _station(t: Tracks, k: int, where: str) -> DrawnStation:
    c = t.columns
    return DrawnStation(*(float(c[f"projected_{q}_{where}{unit}"][k]) for q, unit in (
        ("md", "_m"), ("inclination", "_rad"), ("inclination", "_sigma_rad"), ("azimuth", "_rad"),
        ("azimuth", "_sigma_rad"), ("tvd", "_m"), ("north", "_m"), ("east", "_m"))))  # fmt: skip


def last_projection(t: Tracks) -> DrawnProjection | None:
    """The twin's projection of the last advisory that carries a drawable one (None: none does)."""
    for k in range(len(t.md_m) - 1, -1, -1):
        p = DrawnProjection(_station(t, k, "at_bit"), _station(t, k, "ahead"))
        if p.drawable():
            return p
    return None


@dataclass
class Section:
    """One part of the report: a title, HTML body and the PNGs it shows."""

    title: str
    body: str
    images: list[str] = field(default_factory=list)


def _save(fig: Any, path: Path) -> str:
    try:
        write_png(fig, path, DPI)
    except OSError as exc:
        raise OutputError(f"report figure {path.name}: cannot be written: {exc.strerror or exc}") from None
    return path.name


def _figure(w: float, h: float) -> Any:
    from matplotlib.figure import Figure

    return Figure(figsize=(w, h), layout="constrained")


def _na(what: str) -> str:
    return f'<p class="na">not available: {html.escape(what)}</p>'


def _table(header: Iterable[str], rows: Iterable[Iterable[object]], cls: str = "") -> str:
    def cell(v: object) -> str:
        if isinstance(v, float):
            return f"{v:.4g}" if math.isfinite(v) else "n/a"
        return html.escape(str(v))

    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{cell(v)}</td>" for v in r) + "</tr>" for r in rows)
    return f'<table class="{cls}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def _projected_track(ax: Any, t: Tracks, quantity: str, u: UnitSystem) -> bool:
    """The twin's projected ``quantity`` ("inclination" or "azimuth") ±1σ at the bit and ahead,
    each at its own md; False when the advisories carry none."""
    drawn = False
    for where, color, label in (("at_bit", "tab:orange", "projected at bit"),
                                ("ahead", "tab:purple", "projected ahead")):
        v = t.columns[f"projected_{quantity}_{where}_rad"]
        sd = t.columns[f"projected_{quantity}_{where}_sigma_rad"]
        md = t.columns[f"projected_md_{where}_m"]
        ok = np.isfinite(v) & np.isfinite(sd) & np.isfinite(md)
        if not ok.any():
            continue
        order = np.argsort(md[ok], kind="stable")
        y = md[ok][order] * u.depth_per_m
        x, s = v[ok][order] * DEG_PER_RAD, sd[ok][order] * DEG_PER_RAD
        ax.plot(x, y, color=color, lw=1, label=label)
        ax.fill_betweenx(y, x - s, x + s, color=color, alpha=0.25, label=f"{label} ±1σ")
        drawn = True
    return drawn


def depth_tracks(t: Tracks, u: UnitSystem, out: Path) -> Section:
    """WOB, force, ratio, toolface, build, turn, inclination, azimuth and flags side by side, depth down."""
    if not np.isfinite(t.md_m).any():
        return Section("Depth tracks", _na("no advisory has a depth (no WOB bit depth and no survey)"))
    fig, notes = depth_tracks_figure(t, u)
    name = _save(fig, out / TRACKS_PNG)
    body = f'<img src="{name}" alt="depth tracks">'
    body += f"<p>Depth: {html.escape(t.depth_source)}.</p>"
    body += "".join(_na(n) for n in notes)
    return Section("Depth tracks", body, [name])


def depth_tracks_figure(t: Tracks, u: UnitSystem) -> tuple[Any, list[str]]:
    """The depth tracks' figure (axes: WOB, force magnitude, steering ratio, toolface, build, turn,
    inclination, azimuth, flags) and what they could not draw. ``t`` has at least one advisory
    with a depth."""
    ok = np.isfinite(t.md_m)
    md = t.md_m[ok] * u.depth_per_m
    c = {k: v[ok] for k, v in t.columns.items()}
    okt = Tracks(t.md_m[ok], t.depth_source, c, t.flags[ok], t.formulation, t.upper, t.surveys)
    flags = t.flags[ok]
    fig = _figure(21.0, TRACK_HEIGHT_IN)
    axes = fig.subplots(1, 9, sharey=True)
    rate = u.rate_per_deg_per_30m
    notes: list[str] = []

    ax = axes[0]
    ax.plot(c["wob_n"] * u.force_per_n, md, color="tab:orange", lw=1)
    ax.set_xlabel(f"WOB ({u.force})")
    ax.set_ylabel(f"md ({u.depth}), bit depth")

    ax = axes[1]  # force magnitudes (>= 0); their toolfaces in the toolface track (view/advice.py)
    commanded, _ = force_polar(c["force_n"], np.nan)
    recommended, recommended_tf = recommended_polar(
        c["recommended_force_n"], c["recommended_force_magnitude_n"], c["recommended_toolface_rad"])
    ax.plot(commanded * u.steer_force_per_n, md, color="tab:blue", lw=1, label=COMMANDED_LABEL)
    ax.plot(recommended * u.steer_force_per_n, md, color="tab:green", lw=1, label=RECOMMENDED_LABEL)
    ax.plot(c["actuator_force_max_n"] * u.steer_force_per_n, md, color="grey", lw=0.8, ls="--",
            label="F max")
    ax.set_xlabel(f"RSS force ({u.steer_force})")
    _legend(ax)

    ax = axes[2]
    if t.has("recommended_steering_ratio_pct"):
        ax.plot(c["recommended_steering_ratio_pct"], md, color="tab:green", lw=1, label=RECOMMENDED_LABEL)
        if t.has("required_steering_ratio_pct"):
            ax.plot(c["required_steering_ratio_pct"], md, color="tab:orange", lw=0.8, ls=":",
                    label="required (unclamped)")
        ax.axvline(RATIO_FULL_PCT, color="grey", lw=0.8, ls="--", label="100 % (tool rating)")
        _legend(ax)
    else:
        ax.text(0.5, 0.5, "no steering ratio\nin the advisories", transform=ax.transAxes, ha="center",
                fontsize=8)
        notes.append("steering ratio: not in the advisories")
    ax.set_xlabel("steering ratio (%)")

    ax = axes[3]
    ax.plot(recommended_tf, md, ".", color="tab:green", ms=1.5, label=RECOMMENDED_LABEL)
    if t.has("curvature_toolface_rad"):
        ax.plot(toolface_deg(c["curvature_toolface_rad"]), md, ".", color="tab:purple", ms=1.5,
                label="hole curvature")
    else:
        notes.append("hole curvature toolface: not in the advisories (the twin's, calibration online)")
    if t.has("plan_arc_toolface_rad"):
        ax.plot(toolface_deg(c["plan_arc_toolface_rad"]), md, ".", color="black", ms=1.0,
                label="arc back to the plan")
    ax.set_xlim(0.0, FULL_TURN_DEG)
    ax.set_xticks(TOOLFACE_TICKS_DEG)
    ax.set_xlabel("toolface (deg, 0 high side, 90 right)")
    _legend(ax)

    ax = axes[4]
    ax.plot(c["build_rate_deg_per_30m"] * rate, md, color="tab:blue", lw=1, label="predicted")
    if t.has("physics_build_rate_deg_per_30m"):
        ax.plot(c["physics_build_rate_deg_per_30m"] * rate, md, color="grey", lw=1, label="physics only")
    if t.has("calibrated_build_rate_deg_per_30m") and t.has("calibrated_build_rate_sigma_deg_per_30m"):
        cal, sd = c["calibrated_build_rate_deg_per_30m"], c["calibrated_build_rate_sigma_deg_per_30m"]
        ax.fill_betweenx(md, (cal - sd) * rate, (cal + sd) * rate, color="tab:purple", alpha=0.25,
                         label="calibrated ±1σ")
    else:
        notes.append("calibrated build rate ±σ: not in the advisories (calibration off)")
    meas = _measured_points(c["measured_build_rate_deg_per_30m"], c["survey_md_m"] * u.depth_per_m)
    if meas is not None:
        ax.plot(meas[1] * rate, meas[0], "o", color="tab:red", ms=4, label="measured (surveys)")
    ax.plot(c["target_build_rate_deg_per_30m"] * rate, md, color="tab:green", lw=1, label="target")
    ax.set_xlabel(f"build rate ({u.rate})")
    _legend(ax)

    ax = axes[5]
    if t.has("turn_rate_deg_per_30m"):
        ax.plot(c["turn_rate_deg_per_30m"] * rate, md, color="tab:blue", lw=1, label="predicted")
    else:
        notes.append("predicted turn rate: not in the advisories (calibration off)")
    turn = measured_turn(t.surveys)
    if len(turn):
        ax.plot(turn[:, 1] * rate, turn[:, 0] * u.depth_per_m, "o", color="tab:red", ms=4, label="measured")
    ax.axvline(0.0, color="grey", lw=0.5)
    ax.set_xlabel(f"turn rate ({u.rate}, > 0 right)")
    _legend(ax)

    for ax, quantity, column in ((axes[6], "inclination", 1), (axes[7], "azimuth", 2)):
        if quantity == "inclination":
            chord = c["chord_inclination_rad"] * DEG_PER_RAD
            ax.plot(chord, md, color="tab:blue", lw=1, label="model chord θm")
        if not _projected_track(ax, okt, quantity, u):
            notes.append(f"projected {quantity}: not in the advisories (calibration off)")
        if len(t.surveys):
            ax.plot(t.surveys[:, column] * DEG_PER_RAD, t.surveys[:, 0] * u.depth_per_m, "o",
                    color="tab:red", ms=4, label="surveyed")
        ax.set_xlabel(f"{quantity} (deg)")
        _legend(ax)

    ax = axes[8]
    raised = [k for k, _ in enumerate(FLAG_NAMES) if np.any(flags & np.uint32(_flag_value(k)))]
    shown: set[Severity] = set()
    for row, k in enumerate(raised):
        on = (flags & np.uint32(_flag_value(k))) != 0
        severity = SEVERITY[AdvisoryFlag[FLAG_NAMES[k]]]
        ax.scatter(np.full(on.sum(), row), md[on], marker="s", s=6, color=severity_hex(severity),
                   label=severity.name if severity not in shown else None)
        shown.add(severity)
    ax.set_xticks(range(len(raised)), [FLAG_NAMES[k] for k in raised], rotation=90, fontsize=7)
    for tick, k in zip(ax.get_xticklabels(), raised, strict=True):
        tick.set_color(severity_hex(SEVERITY[AdvisoryFlag[FLAG_NAMES[k]]]))
    ax.set_xlim(-0.5, max(len(raised), 1) - 0.5)
    ax.set_xlabel("flags raised, by severity")
    _legend(ax)
    if not raised:
        ax.text(0.5, 0.5, "no flag raised", transform=ax.transAxes, ha="center")
    for a in axes:
        a.grid(True, alpha=0.3)
    axes[0].invert_yaxis()
    return fig, notes


def _legend(ax: Any) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=7)


def _flag_value(k: int) -> int:
    return int(AdvisoryFlag[FLAG_NAMES[k]].value)


def _measured_points(measured: np.ndarray, survey_md: np.ndarray) -> np.ndarray | None:
    """(survey md, measured build rate) at each new survey station among the advisories."""
    new = np.concatenate([[False], np.diff(survey_md) != 0]) & np.isfinite(measured)
    if not new.any():
        return None
    return np.vstack([survey_md[new], measured[new]])


def measured_turn(surveys: np.ndarray) -> np.ndarray:
    """(md at the interval's end, turn rate d(azimuth)/ds in deg/30 m) per survey interval."""
    if len(surveys) < 2:
        return np.zeros((0, 2))
    dmd = np.diff(surveys[:, 0])
    dazi = np.remainder(np.diff(surveys[:, 2]) + math.pi, 2 * math.pi) - math.pi
    rate = dazi / dmd * DEG_PER_RAD * DLS_COURSE_30M_M  # d(azimuth)/ds, as the model's turn rate
    return np.column_stack([surveys[1:, 0], rate])


def well_path_figure(t: Tracks, u: UnitSystem, plan: WellPlan | None = None,
                     plan_stations: list[dict[str, Any]] | None = None
                     ) -> tuple[Any, DrawnProjection | None]:
    """The vertical section and plan view: the surveyed path, the twin's last projection and the
    plan; with the plan block's stations, a third panel of the offsets from the plan over md.

    The projection drawn (label :data:`PROJECTED_LABEL`) is the line from the projected bit to
    the projected station ahead, at the positions the last advisory that carries them gives;
    the sigma cone (label :data:`SIGMA_LABEL`) is :meth:`DrawnProjection.sigma_lines`. The plan
    (label :data:`PLAN_LABEL`, its stations :data:`PLAN_STATIONS_LABEL`) is
    :func:`~bha_advisor.view.path_drawing.drawn_plan` tied at the first survey station.
    """
    s = t.surveys
    path = minimum_curvature(s[:, 0], s[:, 1], s[:, 2])
    surveyed = np.column_stack([path.tvd_m, path.north_m, path.east_m])
    proj = last_projection(t)
    az = float(s[-1, 2])  # the section runs along the newest station's azimuth
    f = u.depth_per_m
    drawn = drawn_plan(plan, float(s[0, 0])) if plan is not None else None
    offsets = bool(plan_stations)
    fig = _figure(16.5 if offsets else 11.0, 5.0)
    axes = fig.subplots(1, 3 if offsets else 2)
    a1, a2 = axes[0], axes[1]
    sec = section_xy(surveyed, az) * f
    a1.plot(sec[:, 0], sec[:, 1], color="tab:blue", label="surveyed")
    a1.plot(sec[:, 0], sec[:, 1], "o", color="tab:blue", ms=3)
    pl = plan_xy(surveyed) * f
    a2.plot(pl[:, 0], -pl[:, 1], color="tab:blue", label="surveyed")
    if drawn is not None:
        for ax, xy in ((a1, lambda p: section_xy(p, az) * f), (a2, lambda p: plan_xy(p) * [f, -f])):
            line, st = xy(drawn.line), xy(drawn.stations)
            ax.plot(line[:, 0], line[:, 1], color=PLAN_COLOR, lw=1.2, ls="--", label=PLAN_LABEL)
            ax.plot(st[:, 0], st[:, 1], "s", color=PLAN_COLOR, ms=2.5, label=PLAN_STATIONS_LABEL)
    if proj is not None:
        cone = proj.sigma_lines()
        for ax, lines, xy in ((a1, cone[INCLINATION_CONE], lambda p: section_xy(p, az) * f),
                              (a2, cone[AZIMUTH_CONE], lambda p: plan_xy(p) * [f, -f])):
            line = xy(proj.line())
            ax.plot(line[:, 0], line[:, 1], "o-", color="tab:orange", ms=3, label=PROJECTED_LABEL)
            for k, c in enumerate(lines):
                end = xy(c)
                ax.plot(end[:, 0], end[:, 1], color="tab:orange", lw=0.8, ls=":",
                        label=SIGMA_LABEL if k == 0 else None)
    a1.invert_yaxis()
    a1.set_xlabel(f"vertical section along {az * DEG_PER_RAD:.1f} deg ({u.depth})")
    a1.set_ylabel(f"TVD below the first station ({u.depth})")
    a1.set_title("Vertical section")
    a2.set_xlabel(f"east ({u.depth})")
    a2.set_ylabel(f"north ({u.depth})")
    a2.set_title("Plan view")
    a2.set_aspect("equal", adjustable="datalim")
    for a in (a1, a2):
        a.grid(True, alpha=0.3)
        a.legend(loc="best", fontsize=8)
    step = max(1, len(s) // 6)
    for i in range(0, len(s), step):
        a1.annotate(f"{s[i, 0] * f:.0f}", (sec[i, 0], sec[i, 1]), fontsize=7, xytext=(4, 0),
                    textcoords="offset points")
    if offsets:
        _plan_offsets(axes[2], plan_stations or [], u)
    return fig, proj


def _plan_offsets(ax: Any, stations: list[dict[str, Any]], u: UnitSystem) -> None:
    """High (> 0 above) and right (> 0 right) of the plan per survey station (the plan block),
    and of the bit projected from each survey where the block has it."""
    f = u.depth_per_m

    def col(rows: list[dict[str, Any]], key: str, where: str) -> np.ndarray:
        return np.array([summary_number(r.get(key), f"plan.stations[{i}].{where}{key}")
                         for i, r in enumerate(rows)], dtype=float)

    md = col(stations, "md_m", "") * f
    for key, color, label in (("high_m", "tab:red", "high of the plan"),
                              ("right_m", "tab:blue", "right of the plan")):
        ax.plot(col(stations, key, "") * f, md, "o-", color=color, ms=3, lw=1, label=f"survey: {label}")
    bits = [summary_object(r.get("bit"), f"plan.stations[{i}].bit") for i, r in enumerate(stations)]
    bits = [b for b in bits if b]
    if bits:
        bmd = col(bits, "md_m", "bit.") * f
        for key, color in (("high_m", "tab:red"), ("right_m", "tab:blue")):
            ax.plot(col(bits, key, "bit.") * f, bmd, "x", color=color, ms=5,
                    label=f"projected bit: {key.split('_')[0]}")
    ax.axvline(0.0, color=PLAN_COLOR, lw=1.2, ls="--", label=PLAN_LABEL)
    ax.invert_yaxis()
    ax.set_xlabel(f"offset from the plan ({u.depth}): > 0 high / right")
    ax.set_ylabel(f"md ({u.depth})")
    ax.set_title("Against the plan")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=7)


def well_path(t: Tracks, u: UnitSystem, out: Path, plan: WellPlan | None = None,
              plan_block: dict[str, Any] | None = None) -> Section:
    """Vertical section and plan view of the surveyed path, with the twin's projection and the plan."""
    if len(t.surveys) < 2:
        return Section(
            "Well path", _na(f"{len(t.surveys)} survey station(s) in the advisories: a path needs two")
        )
    s = t.surveys
    f = u.depth_per_m
    stations = summary_list((plan_block or {}).get("stations"), "plan.stations")
    stations = [summary_object(r, f"plan.stations[{i}]") for i, r in enumerate(stations)]
    fig, proj = well_path_figure(t, u, plan, stations)
    name = _save(fig, out / WELL_PATH_PNG)
    body = f'<img src="{name}" alt="vertical section and plan">'
    body += f"<p>{len(s)} stations, md {s[0, 0] * f:.1f} to {s[-1, 0] * f:.1f} {u.depth}.</p>"
    if proj is None:
        body += _na("the twin's projection: not in the advisories (calibration off)")
    else:
        rows = [
            (where, st.md_m * f, st.inclination_rad * DEG_PER_RAD, st.inclination_sigma_rad * DEG_PER_RAD,
             st.azimuth_rad * DEG_PER_RAD, st.azimuth_sigma_rad * DEG_PER_RAD, st.tvd_m * f, st.north_m * f,
             st.east_m * f)
            for where, st in (("bit", proj.bit), ("ahead", proj.ahead))
        ]
        body += "<p>The twin's projection in the last advisory that carries one:</p>"
        body += _table(["station", f"md ({u.depth})", "inclination (deg)", "σ", "azimuth (deg)", "σ",
                        f"TVD ({u.depth})", f"north ({u.depth})", f"east ({u.depth})"], rows, "projection")
    return Section("Well path", body, [name])


def scores(summary: dict[str, Any], u: UnitSystem, out: Path) -> Section:
    """The interval scores of the replay and the plot of the errors per interval."""
    rate = u.rate_per_deg_per_30m
    sc = summary_object(summary.get("scores"), "scores")
    body = ""
    if sc:
        rows = [
            (
                name,
                _short(s.get("intervals")),
                *(
                    summary_number(s.get(k), f"scores.{name}.{k}") * rate
                    for k in (
                        "mean_measured_deg_per_30m",
                        "mean_predicted_deg_per_30m",
                        "mae_deg_per_30m",
                        "rms_deg_per_30m",
                        "bias_deg_per_30m",
                    )
                ),
            )
            for name, s in sc.items()
            if isinstance(s, dict)
        ]
        body += _table(
            ["section", "intervals", f"measured ({u.rate})", f"predicted ({u.rate})", "MAE", "RMS", "bias"],
            rows,
            "scores",
        )
    else:
        body += _na("summary.json has no interval scores (no two surveys with predictions)")
    iv = summary_list(summary.get("intervals"), "intervals")
    pts = []
    for i, x in enumerate(iv):
        x = summary_object(x, f"intervals[{i}]")
        if all(k in x for k in ("md_to_m", "predicted_deg_per_30m", "measured_deg_per_30m")):
            where = f"intervals[{i}]"
            pts.append((summary_number(x["md_to_m"], f"{where}.md_to_m"),
                        summary_number(x["predicted_deg_per_30m"], f"{where}.predicted_deg_per_30m")
                        - summary_number(x["measured_deg_per_30m"], f"{where}.measured_deg_per_30m")))
    images = []
    pts = [p for p in pts if math.isfinite(p[0]) and math.isfinite(p[1])]
    if pts:
        arr = np.array(pts)
        fig = _figure(8.0, 3.2)
        ax = fig.subplots()
        ax.bar(
            arr[:, 0] * u.depth_per_m,
            arr[:, 1] * rate,
            width=max(np.ptp(arr[:, 0]) * u.depth_per_m / 60, 1.0),
            color="tab:blue",
        )
        ax.axhline(0.0, color="black", lw=0.6)
        ax.set_xlabel(f"survey interval end md ({u.depth})")
        ax.set_ylabel(f"predicted − measured ({u.rate})")
        ax.set_title("Build-rate error per survey interval")
        ax.grid(True, alpha=0.3)
        images.append(_save(fig, out / INTERVAL_ERRORS_PNG))
        body += f'<img src="{images[0]}" alt="errors per interval">'
    return Section("Scores per survey interval", body, images)


def hindcast(summary: dict[str, Any], u: UnitSystem, out: Path) -> Section:
    """The hindcast block of summary.json (RMS errors of three predictors, 2σ coverage) and
    the inclination and azimuth errors per interval (``hindcast_intervals``) with the ±2σ band."""
    h = summary.get("hindcast")
    if not isinstance(h, dict):
        return Section("Hindcast", _na("summary.json has no hindcast block (calibration not in this replay)"))
    inc = summary_object(h.get("rms_inclination_error_deg"), "hindcast.rms_inclination_error_deg")
    azi = summary_object(h.get("rms_azimuth_error_deg"), "hindcast.rms_azimuth_error_deg")
    rows = [
        (
            p,
            summary_number(inc.get(p), f"hindcast.rms_inclination_error_deg.{p}"),
            summary_number(azi.get(p), f"hindcast.rms_azimuth_error_deg.{p}"),
        )
        for p in HINDCAST_PREDICTORS
    ]
    body = _table(["predictor", "RMS inclination error (deg)", "RMS azimuth error (deg)"], rows, "hindcast")
    body += f"<p>intervals: {html.escape(_short(h.get('intervals', 'n/a')))}; 2σ coverage: "
    body += f"{html.escape(_short(h.get('coverage_2sigma', 'n/a')))}</p>"
    recs = [
        (i, summary_object(r, f"hindcast_intervals[{i}]"))
        for i, r in enumerate(summary_list(summary.get("hindcast_intervals"), "hindcast_intervals"))
    ]
    recs = [(i, r) for i, r in recs if "md_to_m" in r]
    images: list[str] = []
    if recs:
        md = np.array([summary_number(r["md_to_m"], f"hindcast_intervals[{i}].md_to_m") for i, r in recs]
                      ) * u.depth_per_m
        fig = _figure(11.0, 3.6)
        axes = fig.subplots(1, 2)
        for ax, key, sig, title in (
            (axes[0], "inclination_error_deg", "inclination_sigma_deg", "inclination"),
            (axes[1], "azimuth_error_deg", "azimuth_sigma_deg", "azimuth"),
        ):
            two = 2.0 * np.array([summary_number(r.get(sig), f"hindcast_intervals[{i}].{sig}")
                                  for i, r in recs])
            ax.fill_between(md, -two, two, color="tab:purple", alpha=0.2, label="±2σ (calibrated)")
            for p, style in zip(HINDCAST_PREDICTORS, ("o-", "s--", "^:"), strict=True):
                e = [
                    summary_number(
                        summary_object(r.get(key), f"hindcast_intervals[{i}].{key}").get(p),
                        f"hindcast_intervals[{i}].{key}.{p}",
                    )
                    for i, r in recs
                ]
                ax.plot(md, e, style, ms=3, lw=1, label=p)
            ax.axhline(0.0, color="black", lw=0.6)
            ax.set_xlabel(f"survey md ({u.depth})")
            ax.set_ylabel(f"{title} error (deg)")
            ax.set_title(f"Hindcast {title} error per interval (projected − measured)", fontsize=9)
            ax.grid(True, alpha=0.3)
            _legend(ax)
        images.append(_save(fig, out / HINDCAST_ERRORS_PNG))
        body += f'<img src="{images[0]}" alt="hindcast errors per interval">'
    else:
        body += _na("summary.json has no hindcast_intervals (no survey interval scored)")
    return Section("Hindcast", body, images)


def calibration(summary: dict[str, Any], t: Tracks | None, u: UnitSystem, out: Path) -> Section:
    """The final calibration parameters (summary.json) and their course over depth (advisories)."""
    cal = summary.get("calibration")
    body = ""
    if isinstance(cal, dict) and isinstance(cal.get("parameters"), dict):
        params = cal["parameters"]
        rows = []
        for p in CALIBRATION_PARAMETERS:
            entry = summary_object(params.get(p), f"calibration.parameters.{p}")
            rows.append((p, summary_number(entry.get("value"), f"calibration.parameters.{p}.value"),
                         summary_number(entry.get("sigma"), f"calibration.parameters.{p}.sigma")))
        body += _table(["parameter", "value", "σ"], rows, "calibration")
        body += f"<p>updates: {html.escape(_short(cal.get('updates', 'n/a')))}; outliers: "
        body += f"{html.escape(_short(cal.get('outliers', 'n/a')))}</p>"
    else:
        body += _na("summary.json has no calibration block (calibration off or not available)")
    images = []
    have = [p for p in CALIBRATION_PARAMETERS if t is not None and t.has(f"calibration_{p}")]
    if t is not None and have:
        md = t.md_m * u.depth_per_m
        fig = _figure(3.0 * len(have), TRACK_HEIGHT_IN * 0.7)
        axes = np.atleast_1d(fig.subplots(1, len(have), sharey=True))
        for ax, p in zip(axes, have, strict=True):
            v = t.columns[f"calibration_{p}"]
            ax.plot(v, md, color="tab:purple")
            if t.has(f"calibration_{p}_sigma"):
                s = t.columns[f"calibration_{p}_sigma"]
                ax.fill_betweenx(md, v - s, v + s, color="tab:purple", alpha=0.25)
            ax.set_xlabel(p)
            ax.grid(True, alpha=0.3)
        axes[0].invert_yaxis()
        axes[0].set_ylabel(f"md ({u.depth})")
        images.append(_save(fig, out / CALIBRATION_PNG))
        body += f'<img src="{images[0]}" alt="calibration over depth">'
    elif t is not None:
        body += _na("the advisories carry no calibration parameters over depth")
    return Section("Calibration", body, images)


def load_plan(summary: dict[str, Any],
              plan_file: str | Path | None) -> tuple[WellPlan | None, str, str | None]:
    """The plan to draw: ``plan_file`` if given, else the file the replay's plan block names
    (read from the current folder when relative, as the replay read it).

    Returns (plan or None, its file name or "", what went wrong or None); no plan anywhere is
    not a problem.
    """
    name = str(plan_file) if plan_file is not None else ""
    if not name:
        block = summary.get(PLAN_KEY)
        value = block.get("file") if isinstance(block, dict) else None
        if value is None:
            return None, "", None
        if not isinstance(value, str) or "\x00" in value or not value:
            return None, "", f"{SUMMARY_NAME} key {PLAN_KEY}.file = {bounded_repr(value)}: expected a path"
        name = value
    try:
        return read_plan(name), name, None
    except (BhaAdvisorError, OSError, ValueError) as exc:
        return None, name, f"the plan {printable(name)} cannot be drawn: {exc}"


def _number_row(block: dict[str, Any], key: str, where: str) -> float:
    return summary_number(block.get(key), f"{where}.{key}")


def _offset_text(entry: dict[str, Any], where: str, u: UnitSystem, arc: bool) -> str:
    """One plan-block entry in words: md, high/low, right/left, σ and the arc back."""
    f = u.depth_per_m

    def n(key: str) -> float:
        return _number_row(entry, key, where)

    text = (f"md {n('md_m') * f:.1f} {u.depth}: {side(n('high_m') * f, 'high', 'low', u.depth)}, "
            f"{side(n('right_m') * f, 'right', 'left', u.depth)} ({n('distance_sigma'):.1f} σ)")
    if arc:
        text += (f"; arc back {n('arc_back_dls_deg_per_30m') * u.rate_per_deg_per_30m:.2f} {u.rate} "
                 f"at toolface {n('arc_back_toolface_deg'):.0f}°")
    return text


def first_box(summary: dict[str, Any], t: Tracks | None, u: UnitSystem, well: str, plan_name: str,
              plan_block: dict[str, Any]) -> Section:
    """The first box: the well, the assembly, the latest advice, the projection against the plan
    and the scores, each row from summary.json or the last advisory with a depth."""
    rows: list[tuple[str, str]] = [("well", well)]
    params = summary_object(summary.get("params"), "params")
    given = summary_object(params.get("assembly"), "params.assembly")
    named = assembly_rows(params) if params else []  # its first row names the file and its hash
    assembly = named[0][1] if named else "not recorded in summary.json"
    parts = []
    for key, what, scale, unit in ASSEMBLY_HEADLINE:
        entry = summary_object(given.get(key), f"params.assembly.{key}")
        v = summary_number(entry.get("value"), f"params.assembly.{key}.value") if entry else math.nan
        if math.isfinite(v):
            parts.append(f"{what} {v * scale:.4g} {unit}")
    rows.append(("assembly", assembly + (f": {', '.join(parts)}" if parts else "")))
    state = params.get("calibration_state")
    rows.append(("calibration state", printable(str(state)) if state else "none (the prior)"))
    if t is not None and t.latest is not None:
        adv = advice_summary(t.latest)
        rows += [("latest advice" if what == "advice" else what, value) for what, value in advice_rows(
            adv, u.steer_force_per_n, u.steer_force, u.depth_per_m, u.depth)]
    else:
        rows.append(("latest advice", "not available: no advisory with a depth"))
    if plan_block:
        rows.append(("plan", f"{printable(plan_name or str(plan_block.get('file', '')))} "
                              f"({_short(plan_block.get('source', ''))})"))
        stations = summary_list(plan_block.get("stations"), f"{PLAN_KEY}.stations")
        if stations:
            k = len(stations) - 1
            last = summary_object(stations[k], f"{PLAN_KEY}.stations[{k}]")
            where = f"{PLAN_KEY}.stations[{k}]"
            rows.append(("against the plan at the last survey", _offset_text(last, where, u, arc=True)))
            bit = summary_object(last.get("bit"), f"{where}.bit")
            if bit:
                rows.append(("the bit projected from it", _offset_text(bit, f"{where}.bit", u, arc=True)))
    else:
        rows.append(("plan", "none (the replay ran without advisor.plan_file)"))
    sc = summary_object(summary_object(summary.get("scores"), "scores").get("all"), "scores.all")
    if sc:
        r = u.rate_per_deg_per_30m
        rows.append(("build-rate score (all intervals)",
                     f"{_short(sc.get('intervals'))} intervals: MAE "
                     f"{_number_row(sc, 'mae_deg_per_30m', 'scores.all') * r:.3f}, RMS "
                     f"{_number_row(sc, 'rms_deg_per_30m', 'scores.all') * r:.3f}, bias "
                     f"{_number_row(sc, 'bias_deg_per_30m', 'scores.all') * r:+.3f} {u.rate}"))
    h = summary_object(summary.get("hindcast"), "hindcast")
    if h:
        inc = summary_object(h.get("rms_inclination_error_deg"), "hindcast.rms_inclination_error_deg")
        got = [(p, summary_number(inc.get(p), f"hindcast.rms_inclination_error_deg.{p}"))
               for p in HINDCAST_HEADLINE if p in inc]
        rows.append(("hindcast RMS inclination error", ", ".join(f"{p} {v:.3f}°" for p, v in got)
                     + f"; 2σ coverage {_short(h.get('coverage_2sigma', 'n/a'))}"))
    status = summary_object(summary.get("status"), "status")
    if status:
        n = sum(summary_number(v, f"status.{k}") for k, v in status.items())
        rows.append(("status", ", ".join(
            f"{k} {summary_number(v, f'status.{k}'):.0f}"
            + (f" ({100.0 * summary_number(v, f'status.{k}') / n:.1f} %)" if n > 0 else "")
            for k, v in status.items())))
    body = _table(["", ""], rows, "first")
    return Section("At a glance", body)


CSS = """body{font-family:sans-serif;margin:1.5em;max-width:1400px}img{max-width:100%;border:1px solid #ccc}
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;padding:.2em .6em;text-align:right}
th{background:#eee}.na{color:#a05a00}.missing{color:#b00;font-weight:bold}"""


@dataclass
class ReportResult:
    """Where the report went and what it had to leave out."""

    html_path: Path
    images: list[Path]
    missing: list[str]


def load_summary(path: Path) -> tuple[dict[str, Any], str | None]:
    """The summary as a dict, or an empty dict and what is wrong with it.

    Only a regular file of at most :data:`MAX_SUMMARY_BYTES` is read (a FIFO is refused, not
    waited on).
    """
    if not path.exists():
        return {}, f"{path.name} is missing"
    try:
        data = json.loads(read_bounded(path, "replay summary", MAX_SUMMARY_BYTES).decode("utf-8"))
    except InputFileError as exc:
        return {}, f"{path.name} is unreadable: {exc.reason}"
    except (ValueError, RecursionError) as exc:  # ValueError: bad JSON or UTF-8, a 5000-digit number
        return {}, f"{path.name} is unreadable ({type(exc).__name__}: {str(exc)[:200]})"
    if not isinstance(data, dict):
        return {}, f"{path.name} is not a JSON object"
    return data, None


def _guarded(missing: list[str], title: str, make: Callable[[], Section]) -> Section:
    try:
        return make()
    except OutputError:
        raise  # a figure that cannot be written fails the report: it is not an input problem
    except (BhaAdvisorError, ValueError, KeyError, TypeError, IndexError, OSError) as exc:
        missing.append(f"{title}: {type(exc).__name__}: {exc}")
        return Section(
            title,
            f'<p class="missing">could not be drawn: {html.escape(type(exc).__name__)}: '
            f"{html.escape(str(exc))}</p>",
        )


def build_report(
    replay_dir: str | Path, out_dir: str | Path | None = None, units: str = "si",
    plan_file: str | Path | None = None,
) -> ReportResult:
    """Write ``report.html`` and its PNGs for a replay folder; returns where and what is missing.

    The report is drawn in a temporary folder beside the report folder and swapped in
    (:func:`~bha_advisor.io.atomic.atomic_dir`, ``report.html`` last) only once every file is
    written: a report that cannot be written whole (a full disk) leaves the earlier report as
    it was, and what a killed run left is removed by the next.

    Raises:
        ReportError: ``replay_dir`` is not a folder.
        InvalidInputError: an unknown unit system.
        OutputError: the report cannot be written (names the file and the cause).
    """
    src = Path(replay_dir)
    if not src.is_dir():
        raise ReportError(f"{src}: not a replay folder (expected {ADVISORIES_NAME} and {SUMMARY_NAME})")
    u = unit_system(units)
    out = Path(out_dir) if out_dir is not None else src / "report"
    with atomic_dir(out, REPORT_FILES, commit_last=REPORT_NAME, reclaim_killed=True) as stage:
        try:
            os.chmod(stage, FOLDER_MODE)
        except OSError as exc:
            raise OutputError(f"report folder {out}: cannot be written: {exc.strerror or exc}") from None
        result = _build_in(src, out, stage, u, plan_file)
    return result


def _build_in(src: Path, out: Path, stage: Path, u: UnitSystem,
              plan_file: str | Path | None = None) -> ReportResult:
    """The report of ``src`` drawn in ``stage`` (which :func:`atomic_dir` moves onto ``out``)."""
    missing: list[str] = []
    summary, problem = load_summary(src / SUMMARY_NAME)
    if problem:
        missing.append(problem)
    plan, plan_name, plan_problem = load_plan(summary, plan_file)
    if plan_problem:
        missing.append(plan_problem)
    try:
        plan_block = summary_object(summary.get(PLAN_KEY), PLAN_KEY)
    except SummaryError as exc:
        missing.append(str(exc))
        plan_block = {}
    bag_value = summary.get("bag", "")
    bag_text = bag_value if isinstance(bag_value, str) and "\x00" not in bag_value else ""
    if bag_value and not bag_text:
        missing.append(f"{SUMMARY_NAME} key bag = {bounded_repr(bag_value)}: expected a path")
    tracks: Tracks | None = None
    adv = src / ADVISORIES_NAME
    if not adv.exists():
        missing.append(f"{ADVISORIES_NAME} is missing")
    else:
        try:
            tracks = load_tracks(adv)
        except (BhaAdvisorError, ValueError, OSError) as exc:
            missing.append(f"{ADVISORIES_NAME} is unreadable ({exc})")
    if tracks is not None and not len(tracks.md_m):
        missing.append(f"{ADVISORIES_NAME} holds no advisory")
        tracks = None
    if tracks is not None and len(tracks.surveys) == 0:
        missing.append("the advisories carry no survey station: no well path, no measured build or turn rate")
    sections: list[Section] = []
    if tracks is not None:
        tk = tracks
        sections.append(_guarded(missing, "Depth tracks", lambda: depth_tracks(tk, u, stage)))
        sections.append(_guarded(missing, "Well path", lambda: well_path(tk, u, stage, plan, plan_block)))
    else:
        sections.append(Section("Depth tracks and well path", _na("no advisories to draw")))
    sections.append(_guarded(missing, "Scores", lambda: scores(summary, u, stage)))
    sections.append(_guarded(missing, "Hindcast", lambda: hindcast(summary, u, stage)))
    sections.append(_guarded(missing, "Calibration", lambda: calibration(summary, tracks, u, stage)))
    well = Path(bag_text).stem if bag_text else src.name
    assembly = assembly_rows(summary.get("params"))  # the params record: file, hash, every parameter
    if assembly:
        sections.insert(0, Section("Assembly", _table(["parameter", "value"], assembly)))
    sections.insert(0, _guarded(missing, "At a glance", lambda: first_box(
        summary, tracks, u, Path(bag_text).stem if bag_text else src.name, plan_name, plan_block)))
    header = [
        ("well", well),
        ("bag", bag_text or "unknown (no summary)"),
        ("assembly", assembly[0][1] if assembly else "not recorded in summary.json"),
        (
            "formulation / upper stabilizer",
            f"{tracks.formulation} / {tracks.upper}" if tracks is not None else "unknown (no advisories)",
        ),
        ("advisories", _short(summary.get("advisories", len(tracks.md_m) if tracks is not None else "n/a"))),
        ("units", u.name),
        ("software", f"bha_advisor {software_version()}"),
    ]
    parts = [
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>Well report: {html.escape(well)}</title>",
        f"<style>{CSS}</style></head><body><h1>Well report: {html.escape(well)}</h1>",
        _table(["", ""], header, "header"),
    ]
    if missing:
        parts.append('<div class="missing"><p>Missing from this report:</p><ul>')
        parts += [f"<li>{html.escape(m)}</li>" for m in missing]
        parts.append("</ul></div>")
    for s in sections:
        parts.append(f"<h2>{html.escape(s.title)}</h2>{s.body}")
    parts.append("</body></html>")
    images = [i for s in sections for i in s.images]
    try:
        write_readable(stage / REPORT_NAME, "\n".join(parts).encode("utf-8"))
    except OSError as exc:
        raise OutputError(f"report {out / REPORT_NAME}: cannot be written: {exc.strerror or exc}") from None
    return ReportResult(out / REPORT_NAME, [out / i for i in images], missing)
