"""The batch advisor: a whole bag's inputs as columns in, the published advisories as columns out.

:func:`advise_batch` gives exactly the advisories that the per-message
:class:`~bha_advisor.twin.advisor.Advisor` (the reference, which the node uses) followed by the
publish-on-change :class:`~bha_advisor.twin.publish.ChangeGate` gives for the same samples, in
the same order, with the same bits. It does so in two kinds of stretch:

* *clean runs*: consecutive WOB and steering samples that are valid, in order, within the
  stamp lead, at a rate that surely raises no flag, with no input stale, rejected or resynchronised,
  and no survey arriving. Their advisories are evaluated with whole-array
  numpy (:func:`_clean_run`), in the same order of operations as the scalar code, so the floats
  are the same bits; the few reasons that depend on a row's values are formatted for those
  rows only (``model/dimensional.dynamic_reasons``, the scalar method's texts). With the
  calibration online (:func:`_online_run`) the twin's parameters, covariance and stations are
  constant between two surveys: the regressor rows each advisory adds and the bit path they
  advance are a recurrence walked in plain floats (``SurveyAssimilator.track_rows``), the
  projection to the bit and ahead, the target and the 3D inverse are whole arrays again (math's
  hypot, atan2, asin, tan and ``**`` element by element: numpy's differ in the last bit). Not
  covered online (the reference's rows): the attitude target, a twin without a station, a
  look-ahead of one integration step or less, and a run where a twin value would be NaN.
* every other row (*dirty* rows: surveys, bad samples, stamps out of order or poisoned, bursts,
  stale gaps, missing inputs before the first WOB or survey) is handed
  to the reference ``Advisor`` itself, which is exact by construction.

The advisor's state is carried across a clean run by :meth:`Advisor.fast_forward`, which sets
what the run's rows would have set, one by one, and returns the advisory of the last row (the
gate's memory after the run). Pure: numpy, the model and the twin; no file formats.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from bha_advisor.model.dimensional import (
    StationaryModel,
    dynamic_reasons,
    predict_arrays,
    singular_rows,
    static_reasons,
    tendency_arrays,
)
from bha_advisor.twin.advisor import (
    RATE_MIN_INTERVALS,
    RATE_SAMPLES,
    RATE_WINDOW_NS,
    SIN_EXACT_SPLIT,
    STAMP_MAX_NS,
    STAMP_MIN_NS,
    Advisor,
    Advisory,
    AdvisoryFlag,
    RunState,
    Status,
    SteeringSample,
    WobSample,
)
from bha_advisor.twin.assimilation import SurveyAssimilator
from bha_advisor.twin.calibration import CalibrationState
from bha_advisor.twin.columns import (
    ADVISORY_BOOL,
    ADVISORY_STAMPS,
    ADVISORY_STRINGS,
    ADVISORY_UINT8,
    ADVISORY_UINT32,
    KIND_STEERING,
    KIND_WOB,
    AdvisoryColumns,
    InputColumns,
)
from bha_advisor.twin.limits import DEPTH_JUMP_SLACK_M, MAX_MD_M
from bha_advisor.twin.projection import Row
from bha_advisor.twin.publish import ChangeGate
from bha_advisor.twin.settings import AdvisorSettings
from bha_advisor.units import (
    DEG_PER_RAD,
    DLS_COURSE_30M_M,
    DLS_COURSE_100FT_M,
    NS_PER_S,
    dls_deg_per_30m_to_curvature,
)
from bha_advisor.well.geometry import MAX_MARCH_STEPS, MAX_STEP_M, MIN_SIN_INCLINATION, SMALL_DOGLEG_RAD

NAN = math.nan

# The float64 fields of bha_advisor_msgs/Advisory, in the order io/messages.advisory_fields
# gives them (tests/test_batch_replay.py checks the names against it).
ADVISORY_FLOAT = (
    "curvature_per_m", "build_rate_deg_per_30m", "build_rate_deg_per_100ft", "dls_deg_per_30m",
    "dls_deg_per_100ft", "bit_tilt_rad", "penetration_inclination_rad", "overgauge",
    "chord_inclination_rad", "target_build_rate_deg_per_30m", "recommended_force_n",
    "achievable_min_deg_per_30m", "achievable_max_deg_per_30m", "actuator_force_max_n",
    "measured_build_rate_deg_per_30m", "predicted_build_rate_at_survey_deg_per_30m", "wob_n",
    "wob_age_s", "force_n", "force_age_s", "survey_md_m", "survey_inclination_rad",
    "survey_azimuth_rad", "survey_age_s", "physics_build_rate_deg_per_30m",
    "calibrated_build_rate_deg_per_30m", "calibrated_build_rate_sigma_deg_per_30m",
    "right_rate_deg_per_30m", "turn_rate_deg_per_30m", "total_dls_deg_per_30m",
    "curvature_toolface_rad", "target_turn_rate_deg_per_30m", "recommended_force_magnitude_n",
    "recommended_toolface_rad", "achieved_build_rate_deg_per_30m", "achieved_right_rate_deg_per_30m",
    "bit_depth_m",
    *(f"projected_{q}_{where}_{u}" for where in ("at_bit", "ahead") for q, u in (
        ("md", "m"), ("inclination", "rad"), ("inclination", "sigma_rad"), ("azimuth", "rad"),
        ("azimuth", "sigma_rad"), ("tvd", "m"), ("north", "m"), ("east", "m"))),
    *(f"{name}{suffix}" for name in ("calibration_steering_gain", "calibration_gravity_gain",
                                     "calibration_build_bias_deg_per_30m",
                                     "calibration_walk_bias_deg_per_30m")
      for suffix in ("", "_sigma")),
)
_DTYPES: dict[str, type] = {
    **{n: np.float64 for n in ADVISORY_FLOAT}, **{n: np.uint8 for n in ADVISORY_UINT8},
    **{n: np.uint32 for n in ADVISORY_UINT32}, **{n: np.bool_ for n in ADVISORY_BOOL},
    **{n: np.int64 for n in ADVISORY_STAMPS},
}


@dataclass
class BatchResult:
    """What :func:`advise_batch` produced.

    ``advisories`` are the published ones (after publish-on-change), in order.
    ``has_prediction`` tells, per published advisory, whether it carries a prediction (the
    interval scores average the predicted build rate of those). ``twin`` is the final
    assimilator (calibration state, hindcasts); ``counters``/``resyncs`` are the advisor's.
    ``rows_clean``/``rows_reference`` count the input rows evaluated each way.
    """

    advisories: AdvisoryColumns
    has_prediction: npt.NDArray[np.bool_]
    twin: SurveyAssimilator
    counters: dict[str, tuple[int, int]]
    resyncs: dict[str, tuple[int, str]]
    rows_clean: int = 0
    rows_reference: int = 0
    stage_s: dict[str, float] = field(default_factory=dict)


# -- Advisory objects to columns ----------------------------------------------------------------

def advisory_values(a: Advisory) -> tuple[list[object], list[str], tuple[str, ...]]:
    """One Advisory's numeric values (in :data:`_ORDER`), strings and reasons.

    The same values as ``io/messages.advisory_fields`` (which the per-message writer encodes):
    the float fields as floats, NaN when unknown; the stamps as ns.
    """
    nan = NAN
    p = a.prediction
    s = a.steering
    i = a.inputs
    t = a.twin
    ph = a.physics
    wob = i.wob
    values: list[object] = [
        p.curvature_per_m if p else nan,
        p.build_rate_deg_per_30m if p else nan,
        p.build_rate_deg_per_100ft if p else nan,
        p.dls_deg_per_30m if p else nan,
        p.dls_deg_per_100ft if p else nan,
        p.bit_tilt_rad if p else nan,
        p.penetration_inclination_rad if p else nan,
        p.overgauge if p else nan,
        a.chord_inclination_rad,
        a.target_build_rate_deg_per_30m,
        s.force_n if s else nan,
        s.achievable_min_deg_per_30m if s else nan,
        s.achievable_max_deg_per_30m if s else nan,
        a.actuator_force_max_n,
        a.measured_build_rate_deg_per_30m,
        a.predicted_build_rate_at_survey_deg_per_30m,
        wob.wob_n if wob else nan,
        i.wob_age_s,
        i.steering.force_n if i.steering else nan,
        i.force_age_s,
        i.survey.md_m if i.survey else nan,
        i.survey.inclination_rad if i.survey else nan,
        i.survey.azimuth_rad if i.survey else nan,
        i.survey_age_s,
        ph.build_rate_deg_per_30m if ph else nan,
        a.prediction.build_rate_deg_per_30m if t and a.prediction else nan,
        t.build_rate_sigma_deg_per_30m if t else nan,
        t.right_rate_deg_per_30m if t else nan,
        t.turn_rate_deg_per_30m if t else nan,
        t.total_dls_deg_per_30m if t else nan,
        t.effective_toolface_rad if t else nan,
        t.target_turn_rate_deg_per_30m if t else nan,
        t.recommended_force_magnitude_n if t else nan,
        t.recommended_toolface_rad if t else nan,
        t.achieved_build_rate_deg_per_30m if t else nan,
        t.achieved_right_rate_deg_per_30m if t else nan,
        wob.bit_depth_m if wob else nan,
    ]
    for st in (t.bit if t else None, t.ahead if t else None):
        if st is None:
            values.extend([nan] * 8)
        else:
            values.extend([st.md_m, st.inclination_rad, st.inclination_sigma_rad, st.azimuth_rad,
                           st.azimuth_sigma_rad, st.tvd_m, st.north_m, st.east_m])
    for k in range(4):
        values.extend([t.parameters[k], t.sigmas[k]] if t else [nan, nan])
    values.extend([
        int(a.status), int(p.region) if p else 0,  # ADVISORY_UINT8
        int(a.flags), int(t.updates) if t else 0, int(t.outliers) if t else 0,  # ADVISORY_UINT32
        bool(s.clamped) if s else False, bool(t.recommended_clamped) if t else False,  # ADVISORY_BOOL
        wob.stamp_ns if wob else 0, i.steering.stamp_ns if i.steering else 0,
        i.survey.stamp_ns if i.survey else 0,  # ADVISORY_STAMPS
    ])
    strings = [a.formulation, a.upper, p.tendency if p else "", t.calibration_mode if t else "off"]
    return values, strings, a.reasons


_ORDER = (*ADVISORY_FLOAT, *ADVISORY_UINT8, *ADVISORY_UINT32, *ADVISORY_BOOL, *ADVISORY_STAMPS)


class _Block:
    """Advisories collected one by one from the reference (rows of values)."""

    def __init__(self) -> None:
        self.stamps: list[int] = []
        self.values: list[list[object]] = []
        self.strings: list[list[str]] = []
        self.reasons: list[tuple[str, ...]] = []
        self.has_prediction: list[bool] = []

    def add(self, a: Advisory) -> None:
        v, s, r = advisory_values(a)
        self.stamps.append(a.stamp_ns)
        self.values.append(v)
        self.strings.append(s)
        self.reasons.append(r)
        self.has_prediction.append(a.prediction is not None)

    def __len__(self) -> int:
        return len(self.stamps)

    def columns(self) -> tuple[AdvisoryColumns, npt.NDArray[np.bool_]]:
        n = len(self.stamps)
        cols = list(zip(*self.values, strict=True)) if n else [() for _ in _ORDER]
        numbers: dict[str, np.ndarray] = {name: np.array(col, dtype=_DTYPES[name])
                                          for name, col in zip(_ORDER, cols, strict=True)}
        scols = list(zip(*self.strings, strict=True)) if n else [() for _ in ADVISORY_STRINGS]
        strings = {name: list(col) for name, col in zip(ADVISORY_STRINGS, scols, strict=True)}
        return (AdvisoryColumns(np.array(self.stamps, dtype=np.int64), numbers, strings, list(self.reasons)),
                np.array(self.has_prediction, dtype=np.bool_))


def concat_columns(blocks: Sequence[AdvisoryColumns]) -> AdvisoryColumns:
    """Blocks of advisory columns, one after the other."""
    if not blocks:
        return _Block().columns()[0]
    if len(blocks) == 1:
        return blocks[0]
    numbers: dict[str, np.ndarray] = {name: np.concatenate([b.numbers[name] for b in blocks])
                                      for name in _ORDER}
    strings = {name: [s for b in blocks for s in b.strings[name]] for name in ADVISORY_STRINGS}
    return AdvisoryColumns(np.concatenate([b.stamp_ns for b in blocks]), numbers, strings,
                           [r for b in blocks for r in b.reasons])


def _reference_row(advisor: Advisor, inputs: InputColumns, i: int) -> Advisory:
    """Row ``i`` through the reference advisor."""
    s = inputs.sample(i)
    if isinstance(s, WobSample):
        return advisor.on_wob(s)
    if isinstance(s, SteeringSample):
        return advisor.on_steering(s)
    return advisor.on_survey(s)


# -- clean runs ---------------------------------------------------------------------------------

PROGRESS_ROWS = 1000  # reference rows between two progress calls
_MIN_WINDOW = 256  # rows a clean-run attempt looks at first; doubled after each full run
_MAX_WINDOW = 1 << 20
_EXACT_NS = 2**53  # |stamp difference| up to which float64(ns) / 1e9 is the exact ages' division
_TO30 = DEG_PER_RAD * DLS_COURSE_30M_M
_ERROR = int(AdvisoryFlag.NO_PREDICTION | AdvisoryFlag.WOB_AT_OR_BELOW_G1 | AdvisoryFlag.BUCKLING)
_STEER_MISSING = "steering never received, 0 N assumed"


def _screen(inputs: InputColumns) -> npt.NDArray[np.bool_]:
    """Rows that are never part of a clean run, whatever the state: surveys, bad values (a bit
    depth beyond the deepest plausible well among them), bad stamps."""
    k, t, v0, v1 = inputs.kind, inputs.stamp_ns, inputs.value0, inputs.value1
    wob = k == KIND_WOB
    steer = k == KIND_STEERING
    with np.errstate(invalid="ignore"):
        bad_w = (~np.isfinite(v0) | (v0 < 0.0) | np.isinf(v1) | (np.isfinite(v1) & (v1 < 0.0))
                 | (v1 > MAX_MD_M))
        bad_s = ~np.isfinite(v0) | np.isinf(v1)
    bad: npt.NDArray[np.bool_] = ~(wob | steer) | (wob & bad_w) | (steer & bad_s)
    bad |= (t < STAMP_MIN_NS) | (t > STAMP_MAX_NS)
    if inputs.stamp_problems:
        bad[np.fromiter(inputs.stamp_problems, np.int64, len(inputs.stamp_problems))] = True
    return bad


def _ffill(mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.intp]:
    """For each row, the index of the last row at or before it where ``mask`` holds (-1: none)."""
    idx = np.where(mask, np.arange(mask.shape[0]), -1)
    out: npt.NDArray[np.intp] = np.maximum.accumulate(idx) if idx.size else idx
    return out


def _ages(now: npt.NDArray[np.int64], stamp: npt.NDArray[np.int64]) -> tuple[np.ndarray, np.ndarray]:
    """(now - stamp) / NS_PER_S as the advisor divides (ints), and the rows where float64 is exact."""
    d = now - stamp
    return d.astype(np.float64) / NS_PER_S, np.abs(d) <= _EXACT_NS


def _where(cond: np.ndarray, a: Any, b: Any) -> np.ndarray:
    out: np.ndarray = np.where(cond, a, b)
    return out


def _rate_within(hist: npt.NDArray[np.int64], pos: npt.NDArray[np.int64],
                 max_rate_hz: float) -> npt.NDArray[np.bool_]:
    """Whether the rate after the stamp at each ``pos`` of ``hist`` (an input's accepted stamps,
    in order) surely raises no flag.

    The tracker's rate is NS_PER_S / (the median interval of its recent stamps), all among
    the last RATE_SAMPLES - 1 intervals; the smallest of those bounds the median from below,
    and the division is monotone, so NS_PER_S / smallest <= the limit is enough (conservative:
    a row it does not clear is left to the reference).
    """
    gaps = np.diff(hist)
    width = RATE_SAMPLES - 1
    padded = np.concatenate([np.full(width - 1, np.iinfo(np.int64).max, np.int64), gaps])
    smallest = np.lib.stride_tricks.sliding_window_view(padded, width).min(axis=1)  # ends at gap k
    low = smallest[pos - 1]  # the intervals ending at pos
    with np.errstate(divide="ignore"):
        rate = np.where(low > 0, NS_PER_S / np.maximum(low, 1).astype(np.float64), math.inf)
    out: npt.NDArray[np.bool_] = rate <= max_rate_hz
    return out


def _steer_planar(model: StationaryModel, curvature_per_m: np.ndarray, k_f: np.ndarray, phi: np.ndarray,
                  target: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:meth:`StationaryModel.steer_from` (planar) as arrays, the same operations in the same
    order: (achievable min, max in deg/30 m, the clamped force in N, whether it was clamped)."""
    k_w = curvature_per_m - k_f * phi * model.w_ell_n
    fmax = model.force_max_n
    lo_a = (k_w - k_f * fmax) * _TO30
    hi_a = (k_w + k_f * fmax) * _TO30
    swap = hi_a < lo_a
    lo30 = _where(swap, hi_a, lo_a)
    hi30 = _where(swap, lo_a, hi_a)
    k_target = dls_deg_per_30m_to_curvature(target)
    with np.errstate(divide="ignore", invalid="ignore"):
        raw = _where(k_f == 0.0, _where(k_target == k_w, 0.0, np.copysign(math.inf, k_target - k_w)),
                     (k_target - k_w) / k_f)
    force = _where(-fmax > raw, -fmax, raw)
    force = _where(fmax < force, fmax, force)
    return lo30, hi30, force, force != raw


def _input_reasons(settings: AdvisorSettings, cols: dict[str, list[Any]], k: int) -> list[str]:
    """The stale and missing-input reasons of row ``k`` of a run, as ``Advisor._advise`` words them
    (``cols``: the run's special rows; "sw"/"ss"/"sv" stale flags, "sp" steering present,
    "wa"/"fa"/"va" ages in s)."""
    parts: list[str] = []
    if cols["sw"][k]:
        parts.append(f"wob stale: stamp {cols['wa'][k]:.3f} s older than the newest input "
                     f"(limit {settings.wob_stale_s:g} s)")
    if not cols["sp"][k]:
        parts.append(_STEER_MISSING)
    elif cols["ss"][k]:
        parts.append(f"steering stale: stamp {cols['fa'][k]:.3f} s older than the newest input "
                     f"(limit {settings.force_stale_s:g} s)")
    if cols["sv"][k]:
        parts.append(f"survey stale: stamp {cols['va'][k]:.3f} s older than the newest input "
                     f"(limit {settings.survey_stale_s:g} s)")
    return parts


def _clamp_reason(target: float, lo30: float, hi30: float, fmax: float) -> str:
    """The planar inverse's clamp reason, as ``StationaryModel.steer_from`` words it."""
    return (f"target_dls_deg_per_30m={target:.4g} outside achievable [{lo30:.4g}, {hi30:.4g}] at "
            f"+/-{fmax:.6g} N: force clamped")


def _clean_run(advisor: Advisor, model: StationaryModel, settings: AdvisorSettings, inputs: InputColumns,
               lo: int, hi: int) -> tuple[int, AdvisoryColumns | None, Advisory | None]:
    """The longest clean run from row ``lo`` (rows before ``hi`` are screened clean), evaluated.

    Returns (rows taken, the published advisories among them, the advisory of the run's last
    row); (0, None, None) when row ``lo`` is not clean in the advisor's state.
    """
    rs = advisor.run_state()
    if (rs.wall_clock or rs.rejected or rs.wob is None or rs.survey is None
            or rs.now_ns is None or max(rs.rates_hz) > settings.max_input_rate_hz):
        return 0, None, None
    if rs.online and not _online_ready(advisor, settings):
        return 0, None, None
    kind = inputs.kind[lo:hi]
    t = inputs.stamp_ns[lo:hi]
    n = hi - lo
    is_w = kind == KIND_WOB
    is_s = ~is_w
    rows_w = np.flatnonzero(is_w)
    rows_s = np.flatnonzero(is_s)
    # "now" before and after each row; the stamp lead
    run_max = np.maximum.accumulate(t)
    prev_now = np.empty(n, np.int64)
    prev_now[0] = rs.now_ns
    np.maximum(run_max[:-1], rs.now_ns, out=prev_now[1:])
    now = np.maximum(prev_now, t)
    cut = (t - prev_now) > int(settings.max_stamp_lead_s * NS_PER_S)
    # each input's order and rate (its accepted stamps are in order, so the rate is 0 unless
    # RATE_MIN_INTERVALS + 1 of them lie within RATE_WINDOW_NS)
    for rows, prev, tracked in ((rows_w, rs.wob, rs.rate_stamps[0]),
                                (rows_s, rs.steering, rs.rate_stamps[1])):
        if rows.size == 0:
            continue
        mine = t[rows]
        older = np.zeros(rows.size, np.bool_)  # older than the input's last accepted stamp
        older[1:] = mine[1:] < mine[:-1]
        if prev is not None:
            older[0] = mine[0] < prev.stamp_ns
        cut[rows[older]] = True
        hist = np.concatenate([np.array(tracked, np.int64), mine])
        pos = len(tracked) + np.arange(rows.size)
        ok = pos >= RATE_MIN_INTERVALS
        lag = np.where(ok, pos - RATE_MIN_INTERVALS, 0)
        rated = ok & (hist[pos] - hist[lag] <= RATE_WINDOW_NS)  # a rate is estimated (else 0)
        if rated.any():
            cut[rows[rated & ~_rate_within(hist, pos, settings.max_input_rate_hz)]] = True
    # a bit depth ahead of the deepest one before it: the reference judges the jump (conservative:
    # within half the slack it is accepted whatever the time elapsed)
    depth_w = inputs.value1[lo:hi][rows_w]
    known_w = np.where(np.isfinite(depth_w), depth_w, -math.inf)
    hole_before = np.full(rows_w.size, rs.hole_m)
    if rows_w.size > 1:
        hole_before[1:] = np.maximum.accumulate(np.maximum(known_w[:-1], rs.hole_m))
    cut[rows_w[np.isfinite(hole_before) & (known_w > hole_before + 0.5 * DEPTH_JUMP_SLACK_M)]] = True
    # the samples in force at each row
    iw = _ffill(is_w)
    i_s = _ffill(is_s)
    w_stamp = _where(iw >= 0, t[iw], rs.wob.stamp_ns)
    have_s = i_s >= 0
    s_present = have_s | (rs.steering is not None)
    s_stamp = _where(have_s, t[i_s], rs.steering.stamp_ns if rs.steering is not None else 0)
    survey = rs.survey
    # resynchronisation notes while recent (by the input's own stamps): not a clean row
    for j, stamp in ((0, w_stamp), (1, s_stamp), (2, None)):
        note, at_ns = rs.resync[j]
        if not note:
            continue
        limit = (settings.wob_stale_s, settings.force_stale_s, settings.survey_stale_s)[j]
        if stamp is None:
            if survey.stamp_ns - at_ns <= limit * NS_PER_S:
                return 0, None, None
            continue
        floor_ns = math.floor(limit * NS_PER_S)  # int d <= float L  <=>  d <= floor(L)
        recent = (stamp - at_ns) <= floor_ns
        cut |= recent & (s_present if j == 1 else True)
    # a WOB at which the system is singular has no prediction: the reference's rows
    cut |= singular_rows(model, _where(iw >= 0, inputs.value0[lo:hi][iw], rs.wob.wob_n))
    wob_age, ex_w = _ages(now, w_stamp)
    force_age, ex_s = _ages(now, s_stamp)
    survey_age, ex_v = _ages(now, np.full(n, survey.stamp_ns, np.int64))
    cut |= ~ex_w | (s_present & ~ex_s) | ~ex_v
    m = int(np.argmax(cut)) if cut.any() else n
    if m == 0:
        return 0, None, None
    if m < n:
        sl = slice(0, m)
        t, now, is_w, is_s = t[sl], now[sl], is_w[sl], is_s[sl]
        iw, i_s, have_s, s_present = iw[sl], i_s[sl], have_s[sl], s_present[sl]
        w_stamp, s_stamp = w_stamp[sl], s_stamp[sl]
        wob_age, force_age, survey_age = wob_age[sl], force_age[sl], survey_age[sl]
        rows_w, rows_s = rows_w[rows_w < m], rows_s[rows_s < m]
    known = np.flatnonzero(np.isfinite(depth_w[:rows_w.size]))
    hole = (None if known.size == 0 else
            (float(depth_w[known].max()), int(t[rows_w[int(known[-1])]])))
    v0 = inputs.value0[lo:lo + m]
    v1 = inputs.value1[lo:lo + m]
    wob_n = _where(iw >= 0, v0[iw], rs.wob.wob_n)
    bit_depth = _where(iw >= 0, v1[iw], rs.wob.bit_depth_m)
    st0 = rs.steering
    force = _where(have_s, v0[i_s], st0.force_n if st0 is not None else 0.0)
    toolface = _where(have_s, v1[i_s], st0.toolface_rad if st0 is not None else NAN)
    planar = np.isnan(toolface)
    force_b = _where(planar, force, force * np.cos(toolface))
    force_age = _where(s_present, force_age, NAN)
    if rs.online:
        return _online_run(advisor, model, settings, inputs, lo, rs, _Run(
            t, now, is_w, is_s, rows_w, rows_s, wob_n, bit_depth, force, toolface, s_present, w_stamp,
            s_stamp, wob_age, force_age, survey_age, hole))
    # the prediction (and the chord inclination projected to the bit)
    theta = np.full(m, survey.inclination_rad)
    p = predict_arrays(model, wob_n, force_b, theta)
    if settings.project_survey_to_bit:
        dist = _where(np.isfinite(bit_depth) & (bit_depth >= survey.md_m), bit_depth - survey.md_m,
                      settings.sensor_to_bit_m)
        th = survey.inclination_rad + p.curvature_per_m * (dist - 0.5 * model.length_m)
        th = _where(0.0 > th, 0.0, th)  # min(max(th, 0), pi) as Python evaluates it
        theta = _where(math.pi < th, math.pi, th)
        p = predict_arrays(model, wob_n, force_b, theta)
    # the planar steering advice (StationaryModel.steer_from)
    target = float(settings.target_build_rate_deg_per_30m)
    fmax = model.force_max_n
    lo30, hi30, adv_force, clamped = _steer_planar(model, p.curvature_per_m, p.curvature_per_newton_force,
                                                   p.phi, target)
    # flags, status and reasons
    stale_w = wob_age > settings.wob_stale_s
    stale_s = s_present & (force_age > settings.force_stale_s)
    stale_v = survey_age > settings.survey_stale_s
    flags = p.flags | _where(clamped, int(AdvisoryFlag.TARGET_UNREACHABLE), 0)
    flags |= _where(~s_present, int(AdvisoryFlag.INPUT_MISSING), 0)
    flags |= _where(stale_w | stale_s | stale_v, int(AdvisoryFlag.INPUT_STALE), 0)
    status = _where((flags & _ERROR) != 0, int(Status.ERROR),
                    _where(flags != 0, int(Status.WARN), int(Status.OK)))
    static = static_reasons(model)
    reasons_of: dict[tuple[str, ...], int] = {static: 0}
    table: list[tuple[str, ...]] = [static]
    rid = np.zeros(m, np.int64)
    special = np.flatnonzero(~s_present | stale_w | stale_s | stale_v | p.dynamic | clamped)
    if special.size:
        sp = special.tolist()
        cols_l = {name: arr[special].tolist() for name, arr in (
            ("sp", s_present), ("sw", stale_w), ("ss", stale_s), ("sv", stale_v), ("dyn", p.dynamic),
            ("cl", clamped), ("wa", wob_age), ("fa", force_age), ("va", survey_age),
            ("lo", lo30), ("hi", hi30))}
        dyn_rows = special[p.dynamic[special]]
        dyn = iter(dynamic_reasons(model, p, wob_n, force_b, dyn_rows))
        for k, r in enumerate(sp):
            parts = _input_reasons(settings, cols_l, k)
            if cols_l["dyn"][k]:
                parts.extend(next(dyn))
            else:
                parts.extend(static)
            if cols_l["cl"][k]:
                parts.append(_clamp_reason(target, cols_l["lo"][k], cols_l["hi"][k], fmax))
            key = tuple(parts)
            got = reasons_of.get(key)
            if got is None:
                got = reasons_of[key] = len(table)
                table.append(key)
            rid[r] = got
    # publish on change: against the previous row, the first against the advisor's last
    changed = np.empty(m, np.bool_)
    changed[1:] = ((flags[1:] != flags[:-1]) | (rid[1:] != rid[:-1]) | (wob_n[1:] != wob_n[:-1])
                   | (s_present[1:] != s_present[:-1]) | (s_present[1:] & (force[1:] != force[:-1]))
                   | (p.phi[1:] != p.phi[:-1]) | (theta[1:] != theta[:-1]))
    changed[0] = not _same_as_last(advisor.last, rs, int(flags[0]), table[int(rid[0])], float(wob_n[0]),
                                   bool(s_present[0]), float(force[0]), float(p.phi[0]), float(theta[0]),
                                   target)
    # the state after the run, and its advisory (the gate's memory), checked against the arrays
    last_w = inputs.sample(lo + int(rows_w[-1])) if rows_w.size else None
    last_s = inputs.sample(lo + int(rows_s[-1])) if rows_s.size else None
    assert last_w is None or isinstance(last_w, WobSample)
    assert last_s is None or isinstance(last_s, SteeringSample)
    last = advisor.fast_forward(last_w, last_s, (t[is_w].tolist(), t[is_s].tolist()), int(now[-1]), hole)
    if (int(last.flags) != int(flags[-1]) or last.reasons != table[int(rid[-1])] or last.prediction is None
            or last.prediction.curvature_per_m != float(p.curvature_per_m[-1])
            or last.stamp_ns != int(now[-1])):
        raise AssertionError(f"batch advisor: clean run at row {lo + m - 1} differs from the reference "
                             f"({last.reasons} / {table[int(rid[-1])]})")
    pub = np.flatnonzero(changed)
    nan = np.full(pub.size, NAN)
    numbers: dict[str, np.ndarray] = {name: nan for name in ADVISORY_FLOAT}
    numbers.update({
        "curvature_per_m": p.curvature_per_m[pub], "build_rate_deg_per_30m": p.build_rate_deg_per_30m[pub],
        "build_rate_deg_per_100ft": p.build_rate_deg_per_100ft[pub],
        "dls_deg_per_30m": p.dls_deg_per_30m[pub],
        "dls_deg_per_100ft": p.dls_deg_per_100ft[pub], "bit_tilt_rad": p.bit_tilt_rad[pub],
        "penetration_inclination_rad": p.penetration_inclination_rad[pub], "overgauge": p.overgauge[pub],
        "chord_inclination_rad": theta[pub], "target_build_rate_deg_per_30m": np.full(pub.size, target),
        "recommended_force_n": adv_force[pub], "achievable_min_deg_per_30m": lo30[pub],
        "achievable_max_deg_per_30m": hi30[pub], "actuator_force_max_n": np.full(pub.size, fmax),
        "measured_build_rate_deg_per_30m": np.full(pub.size, rs.measured_build_rate_deg_per_30m),
        "predicted_build_rate_at_survey_deg_per_30m":
            np.full(pub.size, rs.predicted_build_rate_at_survey_deg_per_30m),
        "wob_n": wob_n[pub], "wob_age_s": wob_age[pub],
        "force_n": _where(s_present[pub], force[pub], NAN), "force_age_s": force_age[pub],
        "survey_md_m": np.full(pub.size, survey.md_m), "survey_inclination_rad": np.full(pub.size,
                                                                                        survey.inclination_rad),
        "survey_azimuth_rad": np.full(pub.size, survey.azimuth_rad), "survey_age_s": survey_age[pub],
        "physics_build_rate_deg_per_30m": p.build_rate_deg_per_30m[pub], "bit_depth_m": bit_depth[pub],
    })
    numbers["status"] = status[pub].astype(np.uint8)
    numbers["region"] = p.region[pub].astype(np.uint8)
    numbers["validity_mask"] = flags[pub].astype(np.uint32)
    zeros32 = np.zeros(pub.size, np.uint32)
    numbers["calibration_updates"] = zeros32
    numbers["calibration_outliers"] = zeros32
    numbers["recommended_force_clamped"] = clamped[pub]
    numbers["recommended_3d_clamped"] = np.zeros(pub.size, np.bool_)
    numbers["wob_stamp"] = w_stamp[pub]
    numbers["force_stamp"] = s_stamp[pub]
    numbers["survey_stamp"] = np.full(pub.size, survey.stamp_ns, np.int64)
    k = pub.size
    strings: dict[str, list[str]] = {"formulation": [model.formulation] * k,
                                     "upper_condition": [model.upper] * k,
               "tendency": tendency_arrays(p.build_rate_deg_per_30m[pub], model.hold_band_deg_per_30m),
               "calibration_mode": ["off"] * k}
    reasons = [table[r] for r in rid[pub].tolist()]
    return m, AdvisoryColumns(now[pub], numbers, strings, reasons), last


def _same_as_last(last: Advisory | None, rs: RunState, flags: int, reasons: tuple[str, ...], wob_n: float,
                  steering: bool, force_n: float, phi: float, theta: float, target: float) -> bool:
    """Whether a clean run's first advisory has the content of the advisor's last one.

    Within a clean run (calibration off) an advisory's content is fixed by its flags, reasons,
    WOB, steering force, dimensionless force (the prediction is a function of WOB, force and
    chord inclination) and chord inclination, the survey and the measured rate being the
    state's; the comparisons are the ones ``content_key`` makes (``is`` then ``==``).
    """
    if last is None or last.twin is not None or last.prediction is None or last.inputs.wob is None:
        return False
    i = last.inputs
    s = rs.survey
    if i.survey is None or s is None or i.wob is None:
        return False

    def same(a: float, b: float) -> bool:
        return a is b or a == b

    return (int(last.flags) == flags and last.reasons == reasons and same(i.wob.wob_n, wob_n)
            and (i.steering is not None) == steering
            and (i.steering is None or same(i.steering.force_n, force_n))
            and same(last.prediction.dimensionless.phi, phi) and same(last.chord_inclination_rad, theta)
            and (i.survey.md_m, i.survey.inclination_rad, i.survey.azimuth_rad) == (s.md_m, s.inclination_rad,
                                                                                    s.azimuth_rad)
            and same(last.measured_build_rate_deg_per_30m, rs.measured_build_rate_deg_per_30m)
            and same(last.target_build_rate_deg_per_30m, target))


# -- clean runs with the calibration online ------------------------------------------------------

@dataclass(frozen=True)
class _Run:
    """The arrays of a clean run that both calibration modes share (rows ``lo`` to ``lo + m``)."""

    t: np.ndarray
    now: np.ndarray
    is_w: np.ndarray
    is_s: np.ndarray
    rows_w: np.ndarray
    rows_s: np.ndarray
    wob_n: np.ndarray
    bit_depth: np.ndarray
    force: np.ndarray
    toolface: np.ndarray
    s_present: np.ndarray
    w_stamp: np.ndarray
    s_stamp: np.ndarray
    wob_age: np.ndarray
    force_age: np.ndarray
    survey_age: np.ndarray
    hole: tuple[float, int] | None  # the run's deepest bit depth and last stamp with one (None: none)


def _online_ready(advisor: Advisor, settings: AdvisorSettings) -> bool:
    """Whether the online twin is in the state the clean-run path covers (else: the reference).

    A rate target (the attitude target's reasons depend on the bit's md), a twin with a
    station and a bit path, and a look-ahead longer than one integration step.
    """
    twin = advisor.twin
    return (settings.target_mode == "rate" and twin.has_bit_path() and twin.config.ahead_m > MAX_STEP_M)


def _py(fn: Callable[..., float], *arrays: np.ndarray) -> np.ndarray:
    """``fn`` of Python floats element by element (math's hypot, atan2, asin, tan, pow are not numpy's)."""
    return np.fromiter(map(fn, *(a.tolist() for a in arrays)), np.float64, arrays[0].shape[0])


def _pow(a: np.ndarray, y: float) -> np.ndarray:
    """``a ** y`` element by element as Python computes it (libm's pow; ``a * a`` differs in the last bit)."""
    return np.fromiter(map(math.pow, a.tolist(), itertools.repeat(y)), np.float64, a.shape[0])


def _sq(a: np.ndarray) -> np.ndarray:
    return _pow(a, 2.0)


def _pymax0(a: np.ndarray) -> np.ndarray:
    """max(a, 0.0) as Python evaluates it (a, unless 0.0 > a)."""
    return _where(0.0 > a, 0.0, a)


def _quad(twin: SurveyAssimilator, j: tuple[Any, Any, Any, Any], extra: Any, n: int) -> np.ndarray:
    """:meth:`SurveyAssimilator.quad` element by element, the same operations in the same order."""
    p, q = twin.quad_matrices()
    js = [np.broadcast_to(np.asarray(v, np.float64), (n,)) for v in j]
    s = np.zeros(n)
    for a in range(4):
        row = p[a]
        term = js[a] * (row[0] * js[0] + row[1] * js[1] + row[2] * js[2] + row[3] * js[3])
        s = _where(js[a] != 0.0, s + term, s)
    extra_a = np.broadcast_to(np.asarray(extra, np.float64), (n,))
    grow = np.flatnonzero(extra_a > 0.0)
    if grow.size == 0:
        return s
    sq = [v ** 2 if isinstance(v, float) else _sq(v[grow]) for v in j]  # a scalar squared by Python
    s[grow] = s[grow] + extra_a[grow] * (q[0] * sq[0] + q[1] * sq[1] + q[2] * sq[2] + q[3] * sq[3])
    return s


def _min_curvature(tvd: Any, north: Any, east: Any, md1: Any, i1: Any, a1: Any, md2: np.ndarray,
                   i2: np.ndarray, a2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`bha_advisor.well.geometry.min_curvature_step` element by element."""
    n = md2.shape[0]
    md1, i1, a1 = (np.broadcast_to(np.asarray(v, np.float64), (n,)) for v in (md1, i1, a1))
    h = _sq(np.sin(0.5 * (i2 - i1))) + np.sin(i1) * np.sin(i2) * _sq(np.sin(0.5 * (a2 - a1)))
    h = _pymax0(h)
    h = _where(1.0 < h, 1.0, h)
    dog = 2.0 * _py(math.asin, np.sqrt(h))
    small = dog < SMALL_DOGLEG_RAD
    with np.errstate(divide="ignore", invalid="ignore"):
        big = 2.0 / dog * _py(math.tan, 0.5 * dog)
    rf = _where(small, 1.0 + dog * dog / 12.0 + _pow(dog, 4.0) / 120.0, big)
    half = 0.5 * (md2 - md1) * rf
    s1, s2 = np.sin(i1), np.sin(i2)
    return (tvd + half * (np.cos(i1) + np.cos(i2)), north + half * (s1 * np.cos(a1) + s2 * np.cos(a2)),
            east + half * (s1 * np.sin(a1) + s2 * np.sin(a2)))


def _march(th: np.ndarray, az: np.ndarray, length: np.ndarray, a: np.ndarray, b: np.ndarray,
           c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`bha_advisor.well.geometry.march` element by element, for lengths > MAX_STEP_M."""
    n = np.minimum(np.maximum(1, np.ceil(length / MAX_STEP_M - 1e-9)), MAX_MARCH_STEPS).astype(np.int64)
    h = length / n
    ha, hb, half_a, half_b = h * a, h * b, 0.5 * h * a, 0.5 * h * b
    int_sin = np.zeros(th.shape[0])
    int_inv = np.zeros(th.shape[0])
    for k in range(int(n.max()) if n.size else 0):
        on = k < n
        s = np.sin(th + half_a + half_b * np.sin(th))
        t2 = th + (ha + hb * s)
        t2 = _where(t2 < 0.0, 0.0, _where(t2 > math.pi, math.pi, t2))
        th = _where(on, t2, th)
        int_sin = _where(on, int_sin + s, int_sin)
        int_inv = _where(on, int_inv + 1.0 / _where(s > MIN_SIN_INCLINATION, s, MIN_SIN_INCLINATION), int_inv)
    int_sin = int_sin * h
    int_inv = int_inv * h
    return th, az + c * int_inv, int_sin, int_inv


def _online_run(advisor: Advisor, model: StationaryModel, settings: AdvisorSettings, inputs: InputColumns,
                lo: int, rs: RunState, r: _Run) -> tuple[int, AdvisoryColumns | None, Advisory | None]:
    """A clean run with the calibration online: ``Advisor._advise`` and ``_twin_view`` row by row.

    Between two surveys the twin's parameters, covariance and stations are constant; each
    row adds a regressor row (:meth:`SurveyAssimilator.track_rows` walks the bit path's
    recurrence in plain floats) and projects to the bit and ahead (whole arrays, the scalar
    operations in their order; math's hypot, atan2, asin, tan and pow element by element).
    Returns (0, None, None), changing nothing, when a row's twin value is NaN (the reference's
    NaN objects decide publish-on-change then).
    """
    twin = advisor.twin
    survey = rs.survey
    assert survey is not None and rs.wob is not None
    m = r.now.shape[0]
    g_f, g_w, b_b, b_r = twin.x
    wob_n, force = r.wob_n, r.force
    planar = np.isnan(r.toolface)
    force_b = _where(planar, force, force * np.cos(r.toolface))
    force_r = _where(planar, 0.0, force * np.sin(r.toolface))

    def calibrated(pa: Any) -> np.ndarray:
        kf = pa.curvature_per_newton_force
        kw = pa.curvature_per_m - kf * force_b
        out: np.ndarray = pa.curvature_per_m + (g_w - 1.0) * kw + (g_f - 1.0) * kf * force_b + b_b
        return out

    theta = np.full(m, survey.inclination_rad)
    p = predict_arrays(model, wob_n, force_b, theta)
    if settings.project_survey_to_bit:
        dist = _where(np.isfinite(r.bit_depth) & (r.bit_depth >= survey.md_m), r.bit_depth - survey.md_m,
                      settings.sensor_to_bit_m)
        th = survey.inclination_rad + calibrated(p) * (dist - 0.5 * model.length_m)
        th = _where(0.0 > th, 0.0, th)
        theta = _where(math.pi < th, math.pi, th)
        p = predict_arrays(model, wob_n, force_b, theta)
    # Advisor._terms
    k_f = p.curvature_per_newton_force
    k_w = p.curvature_per_m - k_f * force_b
    zeros = np.zeros(m)
    kw0 = (predict_arrays(model, wob_n, zeros, zeros).curvature_per_m
           if model.gamma0 != 0.0 or model.gamma2 != 0.0 else zeros)
    sin_t = np.sin(theta)
    exact = sin_t > SIN_EXACT_SPLIT
    with np.errstate(divide="ignore", invalid="ignore"):
        ks = (k_w - kw0) / sin_t
    if not exact.all():
        low = np.flatnonzero(~exact)
        upright = predict_arrays(model, wob_n[low], zeros[low], np.full(low.size, 0.5 * math.pi))
        ks[low] = upright.curvature_per_m - kw0[low]
    kfb = k_f * force_b
    kfr = k_f * force_r
    # Advisor._calibrated
    k_b = calibrated(p)
    kfc = g_f * k_f
    same = (k_b == p.curvature_per_m) & (g_f == 1.0)
    rate30 = _where(same, p.build_rate_deg_per_30m, k_b * DEG_PER_RAD * DLS_COURSE_30M_M)
    rate100 = _where(same, p.build_rate_deg_per_100ft, k_b * DEG_PER_RAD * DLS_COURSE_100FT_M)
    kfc = _where(same, k_f, kfc)
    # the rows and the bit path
    cfg = twin.config
    bit_md = _where(np.isfinite(r.bit_depth), r.bit_depth, survey.md_m + settings.sensor_to_bit_m)
    rows = [Row(*v) for v in zip(r.now.tolist(), r.bit_depth.tolist(), kw0.tolist(), ks.tolist(),
                                 kfb.tolist(), kfr.tolist(), strict=True)]
    tracked, after = twin.track_rows(rows, bit_md.tolist())
    pth = np.array(tracked, np.float64).reshape(m, 8)
    md, inc, az, s_fb, s_w, s_len, s_fr, s_inv = (pth[:, k].copy() for k in range(8))
    st0, sig_i0, sig_a0, pos0, state_md = twin.projection_start()
    two_pi = 2.0 * math.pi

    def station(md_: np.ndarray, az_: np.ndarray, sfb: np.ndarray, sw: np.ndarray, slen: np.ndarray,
                sfr: np.ndarray, sinv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """SurveyAssimilator._station's sigmas and wrapped azimuth (the position apart)."""
        third = _pymax0(md_ - st0.md_m) / 3.0 + max(st0.md_m - state_md, 0.0)
        var_i = _quad(twin, (sfb, sw, slen, 0.0), third, m) + sig_i0 * sig_i0
        var_a = _quad(twin, (sfr, 0.0, 0.0, sinv), third, m) + sig_a0 * sig_a0
        return np.sqrt(_pymax0(var_i)), np.mod(az_, two_pi), np.sqrt(_pymax0(var_a))

    bit_si, bit_az, bit_sa = station(md, az, s_fb, s_w, s_len, s_fr, s_inv)
    nan_m = np.full(m, NAN)
    if pos0 is not None:
        bit_pos = _min_curvature(*pos0, st0.md_m, st0.inclination_rad, st0.azimuth_rad, md, inc, az)
    else:
        bit_pos = (nan_m, nan_m, nan_m)
    # ahead: Path.advance from the bit path under the row's terms
    a_md = md + cfg.ahead_m
    length = a_md - md
    if not (length > MAX_STEP_M).all():
        return 0, None, None
    a_coef = g_w * kw0 + g_f * kfb + b_b
    a_inc, a_az, i_sin, i_inv = _march(inc, az, length, a_coef, g_w * ks, g_f * kfr + b_r)
    a_sfb = s_fb + kfb * length
    a_sw = s_w + (kw0 * length + ks * i_sin)
    a_slen = s_len + length
    a_sfr = s_fr + kfr * i_inv
    a_sinv = s_inv + i_inv
    ah_si, ah_az, ah_sa = station(a_md, a_az, a_sfb, a_sw, a_slen, a_sfr, a_sinv)
    if pos0 is not None:
        ah_pos = _min_curvature(bit_pos[0], bit_pos[1], bit_pos[2], md, inc, az, a_md, a_inc, a_az)
    else:
        ah_pos = (nan_m, nan_m, nan_m)
    # the rest of Advisor._twin_view
    extra = _pymax0(bit_md - state_md) if math.isfinite(state_md) else 0.0
    var_b = _quad(twin, (kfb, k_w, 1.0, 0.0), extra, m)
    to30 = DEG_PER_RAD * DLS_COURSE_30M_M
    k_r = g_f * k_f * force_r + b_r
    theta_bit = _where(np.isfinite(inc), inc, theta)
    sin_bit = np.sin(theta_bit)
    with np.errstate(divide="ignore", invalid="ignore"):
        turn = _where(sin_bit > MIN_SIN_INCLINATION, k_r / sin_bit * to30, NAN)
    target_build = float(settings.target_build_rate_deg_per_30m)
    target_turn = float(settings.target_turn_rate_deg_per_30m)
    kb_t = target_build / to30
    kr_t = target_turn / to30 * sin_bit
    k_wc = k_b - kfc * force_b
    fmax = model.force_max_n
    with np.errstate(divide="ignore", invalid="ignore"):
        f_b = _where(kfc != 0.0, (kb_t - k_wc) / kfc, math.inf)
        f_r = _where(kfc != 0.0, (kr_t - b_r) / kfc, math.inf)
    mag = _py(math.hypot, f_b, f_r)
    clamped3 = ~(mag <= fmax)
    fin = clamped3 & np.isfinite(mag)
    with np.errstate(divide="ignore", invalid="ignore"):
        f_b, f_r = (_where(fin, f_b * fmax / mag, _where(clamped3, fmax, f_b)),
                    _where(fin, f_r * fmax / mag, _where(clamped3, 0.0, f_r)))
    ach_b = (k_wc + kfc * f_b) * to30
    ach_r = (b_r + kfc * f_r) * to30
    reason3 = clamped3 & (f_r != 0.0)
    sigma = np.sqrt(_pymax0(var_b)) * to30
    right = k_r * to30
    total = _py(math.hypot, k_b, k_r) * to30
    eff = _py(math.atan2, k_r, k_b)
    rec_mag = _py(math.hypot, f_b, f_r)
    rec_tf = _py(math.atan2, f_r, f_b)
    twin_f = {
        "physics_build_rate_deg_per_30m": p.build_rate_deg_per_30m,
        "calibrated_build_rate_deg_per_30m": rate30,
        "calibrated_build_rate_sigma_deg_per_30m": sigma, "right_rate_deg_per_30m": right,
        "turn_rate_deg_per_30m": turn, "total_dls_deg_per_30m": total, "curvature_toolface_rad": eff,
        "target_turn_rate_deg_per_30m": np.full(m, target_turn), "recommended_force_magnitude_n": rec_mag,
        "recommended_toolface_rad": rec_tf, "achieved_build_rate_deg_per_30m": ach_b,
        "achieved_right_rate_deg_per_30m": ach_r,
    }
    for where, vals in (("at_bit", (md, inc, bit_si, bit_az, bit_sa, *bit_pos)),
                        ("ahead", (a_md, a_inc, ah_si, ah_az, ah_sa, *ah_pos))):
        for (q, u), v in zip((("md", "m"), ("inclination", "rad"), ("inclination", "sigma_rad"),
                              ("azimuth", "rad"), ("azimuth", "sigma_rad"), ("tvd", "m"), ("north", "m"),
                              ("east", "m")), vals, strict=True):
            twin_f[f"projected_{q}_{where}_{u}"] = v
    # NaN is equal to itself in publish-on-change only as the same object: only the constants
    # (the turn rate near the vertical, positions without a tie-in) are NaN on this path
    const_nan = {"turn_rate_deg_per_30m", *(f"projected_{q}_{w}_m" for q in ("tvd", "north", "east")
                                           for w in ("at_bit", "ahead"))}
    for name, v in twin_f.items():
        if name in const_nan:
            if name == "turn_rate_deg_per_30m":
                if np.isnan(v[sin_bit > MIN_SIN_INCLINATION]).any():
                    return 0, None, None
            elif pos0 is not None and np.isnan(v).any():
                return 0, None, None
        elif np.isnan(v).any():
            return 0, None, None
    # the planar steering advice from the calibrated prediction (StationaryModel.steer_from)
    lo30, hi30, adv_force, clamped = _steer_planar(model, k_b, kfc, p.phi, target_build)
    # flags, status and reasons
    s_present = r.s_present
    stale_w = r.wob_age > settings.wob_stale_s
    stale_s = s_present & (r.force_age > settings.force_stale_s)
    stale_v = r.survey_age > settings.survey_stale_s
    flags = p.flags | _where(clamped | reason3, int(AdvisoryFlag.TARGET_UNREACHABLE), 0)
    flags |= _where(~s_present, int(AdvisoryFlag.INPUT_MISSING), 0)
    flags |= _where(stale_w | stale_s | stale_v, int(AdvisoryFlag.INPUT_STALE), 0)
    rep = twin.last_report
    tail: tuple[str, ...] = ()
    if rep is not None and rep.reason:
        tail = (rep.reason,)
        flags |= ((int(AdvisoryFlag.CALIBRATION_OUTLIER) if rep.status == "outlier" else 0)
                  | (int(AdvisoryFlag.CALIBRATION_APPROXIMATE) if rep.approximate else 0))
    status = _where((flags & _ERROR) != 0, int(Status.ERROR),
                    _where(flags != 0, int(Status.WARN), int(Status.OK)))
    static = static_reasons(model)
    reasons_of: dict[tuple[str, ...], int] = {(*static, *tail): 0}
    table: list[tuple[str, ...]] = [(*static, *tail)]
    rid = np.zeros(m, np.int64)
    special = np.flatnonzero(~s_present | stale_w | stale_s | stale_v | p.dynamic | clamped | reason3)
    if special.size:
        cols_l = {name: arr[special].tolist() for name, arr in (
            ("sp", s_present), ("sw", stale_w), ("ss", stale_s), ("sv", stale_v), ("dyn", p.dynamic),
            ("cl", clamped), ("wa", r.wob_age), ("fa", r.force_age), ("va", r.survey_age),
            ("lo", lo30), ("hi", hi30), ("r3", reason3), ("ab", ach_b), ("ar", ach_r), ("fb", f_b),
            ("fr", f_r))}
        dyn = iter(dynamic_reasons(model, p, wob_n, force_b, special[p.dynamic[special]]))
        for k, row_k in enumerate(special.tolist()):
            parts = _input_reasons(settings, cols_l, k)
            parts.extend(next(dyn) if cols_l["dyn"][k] else static)
            if cols_l["cl"][k]:
                parts.append(_clamp_reason(target_build, cols_l["lo"][k], cols_l["hi"][k], fmax))
            if cols_l["r3"][k]:
                parts.append(f"target build {target_build:+.4g}, turn {target_turn:+.4g} deg/30 m beyond the "
                             f"actuator at {fmax:.6g} N: closest achievable build {cols_l['ab'][k]:+.4g}, "
                             f"right {cols_l['ar'][k]:+.4g} deg/30 m at toolface "
                             f"{math.degrees(math.atan2(cols_l['fr'][k], cols_l['fb'][k])):.1f} deg")
            parts.extend(tail)
            key = tuple(parts)
            got = reasons_of.get(key)
            if got is None:
                got = reasons_of[key] = len(table)
                table.append(key)
            rid[row_k] = got
    # publish on change: against the previous row, the first against the advisor's last
    content = [flags, rid, wob_n, s_present.astype(np.float64), _where(s_present, force, 0.0), p.phi, theta,
               k_b, kfc, *twin_f.values(), clamped3.astype(np.float64)]
    changed = np.zeros(m, np.bool_)
    for v in content:
        a, b = v[1:], v[:-1]
        if v.dtype == np.float64:
            changed[1:] |= (a != b) & ~(np.isnan(a) & np.isnan(b))
        else:
            changed[1:] |= a != b
    numbers: dict[str, np.ndarray] = {
        "curvature_per_m": k_b, "build_rate_deg_per_30m": rate30, "build_rate_deg_per_100ft": rate100,
        "dls_deg_per_30m": np.abs(rate30), "dls_deg_per_100ft": np.abs(rate100),
        "bit_tilt_rad": p.bit_tilt_rad,
        "penetration_inclination_rad": p.penetration_inclination_rad, "overgauge": p.overgauge,
        "chord_inclination_rad": theta, "target_build_rate_deg_per_30m": np.full(m, target_build),
        "recommended_force_n": adv_force, "achievable_min_deg_per_30m": lo30,
        "achievable_max_deg_per_30m": hi30, "actuator_force_max_n": np.full(m, fmax),
        "measured_build_rate_deg_per_30m": np.full(m, rs.measured_build_rate_deg_per_30m),
        "predicted_build_rate_at_survey_deg_per_30m":
            np.full(m, rs.predicted_build_rate_at_survey_deg_per_30m),
        "wob_n": wob_n, "wob_age_s": r.wob_age, "force_n": _where(s_present, force, NAN),
        "force_age_s": r.force_age, "survey_md_m": np.full(m, survey.md_m),
        "survey_inclination_rad": np.full(m, survey.inclination_rad),
        "survey_azimuth_rad": np.full(m, survey.azimuth_rad), "survey_age_s": r.survey_age,
        "bit_depth_m": r.bit_depth, **twin_f,
    }
    values, sigmas = twin.reported
    for k, name in enumerate(("calibration_steering_gain", "calibration_gravity_gain",
                              "calibration_build_bias_deg_per_30m", "calibration_walk_bias_deg_per_30m")):
        numbers[name] = np.full(m, values[k])
        numbers[f"{name}_sigma"] = np.full(m, sigmas[k])
    assert set(numbers) == set(ADVISORY_FLOAT)
    numbers["status"] = status.astype(np.uint8)
    numbers["region"] = p.region.astype(np.uint8)
    numbers["validity_mask"] = flags.astype(np.uint32)
    numbers["calibration_updates"] = np.full(m, twin.state.updates, np.uint32)
    numbers["calibration_outliers"] = np.full(m, twin.state.outliers, np.uint32)
    numbers["recommended_force_clamped"] = clamped
    numbers["recommended_3d_clamped"] = clamped3
    numbers["wob_stamp"] = r.w_stamp
    numbers["force_stamp"] = r.s_stamp
    numbers["survey_stamp"] = np.full(m, survey.stamp_ns, np.int64)
    tendency = tendency_arrays(rate30, model.hold_band_deg_per_30m)
    last_adv = advisor.last
    changed[0] = last_adv is None or not _same_content(last_adv, _row_values(numbers, 0), tendency[0],
                                                       table[int(rid[0])], float(p.phi[0]), float(kfc[0]))
    # the state after the run: the rows but the last, then the reference's advisory of the last
    twin.commit_rows(rows[:-1], after)
    last_w = inputs.sample(lo + int(r.rows_w[-1])) if r.rows_w.size else None
    last_s = inputs.sample(lo + int(r.rows_s[-1])) if r.rows_s.size else None
    assert last_w is None or isinstance(last_w, WobSample)
    assert last_s is None or isinstance(last_s, SteeringSample)
    last = advisor.fast_forward(last_w, last_s, (r.t[r.is_w].tolist(), r.t[r.is_s].tolist()), int(r.now[-1]),
                                r.hole)
    got_v, got_s, got_r = advisory_values(last)
    want = _row_values(numbers, m - 1)
    if (np.array(got_v[:len(ADVISORY_FLOAT)], np.float64).tobytes() != np.array(
            want[:len(ADVISORY_FLOAT)], np.float64).tobytes() or got_v[len(ADVISORY_FLOAT):-3] != want[
            len(ADVISORY_FLOAT):-3] or got_r != table[int(rid[-1])] or got_s[2] != tendency[-1]
            or last.stamp_ns != int(r.now[-1])):
        raise AssertionError(f"batch advisor: online clean run at row {lo + m - 1} differs from the "
                             f"reference ({got_r} / {table[int(rid[-1])]})")
    pub = np.flatnonzero(changed)
    out_numbers = {name: arr[pub] for name, arr in numbers.items()}
    k = pub.size
    strings: dict[str, list[str]] = {"formulation": [model.formulation] * k,
                                     "upper_condition": [model.upper] * k,
                                     "tendency": [tendency[i] for i in pub.tolist()],
                                     "calibration_mode": ["online"] * k}
    reasons = [table[i] for i in rid[pub].tolist()]
    return m, AdvisoryColumns(r.now[pub], out_numbers, strings, reasons), last


def _row_values(numbers: dict[str, np.ndarray], i: int) -> list[object]:
    """Row ``i`` of the columns in :data:`_ORDER` (as :func:`advisory_values` lists them)."""
    return [numbers[name][i].item() for name in _ORDER]


_CONTENT_SKIP = frozenset({"wob_age_s", "force_age_s", "survey_age_s", "wob_stamp", "force_stamp",
                           "survey_stamp", "status", "bit_depth_m",
                           "predicted_build_rate_at_survey_deg_per_30m", "actuator_force_max_n"})


def _same_content(last: Advisory, row: list[object], tendency: str, reasons: tuple[str, ...], phi: float,
                  kfc: float) -> bool:
    """Whether an online clean run's first row has the content (``content_key``) of ``last``.

    Conservative: the row's fields against :func:`advisory_values` of ``last`` (equal, or both
    NaN where the row's NaN is one of the constants and the last's is the same constant), and
    the prediction's dK/dF and phi are compared through the values they determine.
    """
    if last.twin is None or last.prediction is None or last.reasons != reasons:
        return False
    pr = last.prediction
    if pr.tendency != tendency or not (pr.dimensionless.phi == phi and pr.curvature_per_newton_force == kfc):
        return False
    got, _, _ = advisory_values(last)
    for name, a, b in zip(_ORDER, got, row, strict=True):
        if name in _CONTENT_SKIP:
            continue
        if a is b or a == b:
            continue
        if isinstance(a, float) and isinstance(b, float) and a != a and b != b and a is NAN:
            continue
        return False
    return True


# -- the batch advisor --------------------------------------------------------------------------

def advise_batch(model: StationaryModel, settings: AdvisorSettings, inputs: InputColumns,
                 calibration: CalibrationState | None = None,
                 on_progress: Callable[[int], None] | None = None) -> BatchResult:
    """The advisories the per-message advisor would publish for ``inputs``, as columns.

    Equal, advisory for advisory and bit for bit, to feeding ``inputs.samples()`` one by one
    through ``Advisor(model, settings, calibration)`` and keeping those a fresh
    :class:`ChangeGate` passes. ``on_progress`` is called with the rows done so far (after
    each clean run and every :data:`PROGRESS_ROWS` reference rows, and at the end).
    """
    advisor = Advisor(model, settings, calibration)
    gate = ChangeGate()
    n = len(inputs)
    bad = _screen(inputs)
    bad_rows = np.flatnonzero(bad)
    blocks: list[AdvisoryColumns] = []
    preds: list[np.ndarray] = []
    block = _Block()
    clean = 0
    window = _MIN_WINDOW
    wait = 0  # reference rows to go before the next clean-run attempt (after a failed one)
    backoff = 1
    fast = True
    i = 0
    while i < n:
        if fast and wait == 0 and not bad[i]:
            nxt = int(bad_rows[np.searchsorted(bad_rows, i)]) if bad_rows.size and bad_rows[-1] > i else n
            hi = min(nxt, i + window)
            m, cols, last = _clean_run(advisor, model, settings, inputs, i, hi)
            if m:
                if len(block):
                    c, hp = block.columns()
                    blocks.append(c)
                    preds.append(hp)
                    block = _Block()
                assert cols is not None and last is not None
                blocks.append(cols)
                preds.append(np.ones(len(cols), np.bool_))
                gate.remember(last)
                clean += m
                i += m
                window = min(window * 2, _MAX_WINDOW) if i == hi else _MIN_WINDOW
                backoff = 1
                if on_progress is not None:
                    on_progress(i)
                continue
            wait = backoff
            backoff = min(backoff * 2, 64)
        adv = _reference_row(advisor, inputs, i)
        if gate.changed(adv):
            block.add(adv)
        i += 1
        if wait:
            wait -= 1
        if on_progress is not None and i % PROGRESS_ROWS == 0:
            on_progress(i)
    if on_progress is not None:
        on_progress(n)
    if len(block) or not blocks:
        c, hp = block.columns()
        blocks.append(c)
        preds.append(hp)
    return BatchResult(concat_columns(blocks), np.concatenate(preds), advisor.twin, advisor.counters,
                       advisor.resyncs, rows_clean=clean, rows_reference=n - clean)
