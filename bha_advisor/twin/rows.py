"""The advisor over a whole bag: every row admitted in order, the advisories evaluated in columns.

:func:`advise_rows` gives the advisories that the :class:`~bha_advisor.twin.advisor.Advisor`
(the node's) followed by the publish-on-change :class:`~bha_advisor.twin.publish.ChangeGate`
gives for the same samples, as :class:`~bha_advisor.twin.columns.AdvisoryColumns`. It runs
the same code in two passes:

* the admission, one row at a time: :meth:`Advisor.take_wob` / ``take_steering`` /
  ``take_survey`` (stamps, order, rate, resynchronisation, depth rules, rejections). Per row
  it records which sample of each input is in force, "now", and a revision number of the
  inputs' notes (rejections, resync notes, high rates), which change rarely;
* the evaluation, in blocks of rows between two surveys (the calibration is constant there):
  the prediction, calibration, projection and inverse are the functions the advisor calls
  with floats (:mod:`bha_advisor.twin.advisor`, :meth:`StationaryModel.solve_point`), called
  with columns. The twin's regressor rows and its projection from the last station are added
  row by row, as the advisor adds them.

The floats equal the advisor's to round-off (numpy's sin, hypot and atan2 against math's;
tests/test_batch_replay.py states the tolerance); flags, reasons and the publish decisions
are the advisor's. Publish-on-change compares what the advisory's
:meth:`~bha_advisor.twin.advisor.Advisory.content_key` holds, NaN equal to NaN.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np
import numpy.typing as npt

from bha_advisor.errors import InvalidInputError
from bha_advisor.model.dimensional import (
    StationaryModel,
    clamp_reason,
    planar_inverse,
    region_of,
)
from bha_advisor.twin.advice import advice_line
from bha_advisor.twin.advisor import (
    REASONS,
    TO30,
    Advisor,
    AdvisoryFlag,
    InputNote,
    SteeringSample,
    SurveySample,
    TwinFields,
    WobSample,
    beyond_actuator_reason,
    calibrated_curvature,
    chord_inclination,
    force_components,
    input_note,
    input_reasons,
    off_plan_reason,
    planar_setting,
    target_source,
    twin_fields,
    weight_terms,
)
from bha_advisor.twin.alarms import Excess, block_excess, held_reasons, status_column
from bha_advisor.twin.assimilation import SurveyAssimilator
from bha_advisor.twin.calibration import CalibrationState
from bha_advisor.twin.columns import (
    ADVISORY_FLOAT,
    ADVISORY_STRINGS,
    KIND_CONTINUOUS,
    KIND_STEERING,
    KIND_WOB,
    PERCENT,
    AdvisoryColumns,
    InputColumns,
    concat_columns,
    empty_advisory_columns,
)
from bha_advisor.twin.plan_target import PlanFields, plan_fields
from bha_advisor.twin.projection import Row, station_fields
from bha_advisor.twin.samples_continuous import ContinuousInclinationSample
from bha_advisor.twin.settings import AdvisorSettings
from bha_advisor.units import DEG_PER_RAD, DLS_COURSE_30M_M, DLS_COURSE_100FT_M, NS_PER_S
from bha_advisor.well.geometry import march

NAN = math.nan
PROGRESS_ROWS = 1000  # rows admitted between two progress calls
_TU = int(AdvisoryFlag.TARGET_UNREACHABLE)
_NOPRED = int(AdvisoryFlag.NO_PREDICTION)
_STATION = ("md_m", "inclination_rad", "inclination_sigma_rad", "azimuth_rad", "azimuth_sigma_rad",
            "tvd_m", "north_m", "east_m")
_STATION_FIELDS = tuple(f"projected_{q}_{where}_{u}" for where in ("at_bit", "ahead") for q, u in (
    ("md", "m"), ("inclination", "rad"), ("inclination", "sigma_rad"), ("azimuth", "rad"),
    ("azimuth", "sigma_rad"), ("tvd", "m"), ("north", "m"), ("east", "m")))
_CONTINUOUS_FIELDS = ("continuous_md_m", "continuous_inclination_rad", "continuous_azimuth_rad")
_PARAMETER_FIELDS = ("calibration_steering_gain", "calibration_gravity_gain",
                     "calibration_build_bias_deg_per_30m", "calibration_walk_bias_deg_per_30m")
# The recipe bits of a row's reasons (beside the revision of the input notes and the stale ages).
_R_RESYNC = (1, 2, 4)
_R_MISSING = (8, 16, 32)
_R_SINGULAR = 64
_R_PREDICTION = 128
_R_CLAMP = 256
_R_NO_TARGET = 512
_R_BEYOND = 1024
_R_POINT = 2048  # point-dependent model reasons
_R_BAD_THETA = 4096  # the chord inclination is not a number: the prediction refuses it
_R_BAD_TARGET = 8192  # the target is not a number: the inverse refuses it
_R_NO_RESPONSE = 16384  # the tool is not responding to the setting in force (twin/response.py)
_R_HELD = 32768  # flags held by the hysteresis (twin/alarms.AlarmHold)
_R_OFF_PLAN = 65536  # the projected bit is off the plan
RECIPE_BITS = 20  # the recipe bits above (< 2**RECIPE_BITS) beside the revision in a row's key
_VALUE_BITS = (_R_SINGULAR | _R_CLAMP | _R_NO_TARGET | _R_BEYOND | _R_POINT  # texts with values in them
               | _R_BAD_THETA | _R_BAD_TARGET | _R_OFF_PLAN)
_OFF_PLAN = int(AdvisoryFlag.OFF_PLAN)
_TWIN_FLOATS = 14  # the leading fields of TwinFields that are numbers (the reason of one row takes them)
_REJECTED = int(AdvisoryFlag.NO_PREDICTION | AdvisoryFlag.INPUT_REJECTED)


@dataclass
class RowsResult:
    """What :func:`advise_rows` produced.

    ``advisories`` are the published ones, in order; ``has_prediction`` tells, per published
    advisory, whether it carries a prediction. ``twin`` is the final assimilator (calibration
    state, hindcasts); ``counters``/``resyncs`` are the advisor's.
    """

    advisories: AdvisoryColumns
    has_prediction: npt.NDArray[np.bool_]
    twin: SurveyAssimilator
    counters: dict[str, tuple[int, int]]
    resyncs: dict[str, tuple[int, str]]


class _Publisher:
    """Publish-on-change across blocks: the content of the last row evaluated."""

    def __init__(self) -> None:
        self.last: list[float] | None = None
        # one id per stale-age text across blocks: the first row of a block compares with the
        # last row of the one before (a block may end without a change of content)
        self.stale_texts: dict[str, int] = {}
        self.blocks: list[AdvisoryColumns] = []
        self.has_prediction: list[np.ndarray] = []


def advise_rows(model: StationaryModel, settings: AdvisorSettings, inputs: InputColumns,
                calibration: CalibrationState | None = None,
                on_progress: Callable[[int], None] | None = None) -> RowsResult:
    """The advisories the advisor publishes for ``inputs`` (in their order), as columns.

    ``on_progress`` is called with the rows done so far (every :data:`PROGRESS_ROWS` rows
    and at the end).
    """
    advisor = Advisor(model, settings, calibration)
    w_inp, s_inp, v_inp = advisor.inputs
    max_hz = settings.max_input_rate_hz
    kinds = inputs.kind.tolist()
    stamps = inputs.stamp_ns.tolist()
    a0 = inputs.value0.tolist()
    a1 = inputs.value1.tolist()
    a2 = inputs.value2.tolist()
    problems = inputs.stamp_problems
    notes = [input_note(i, max_hz) for i in (w_inp, s_inp, v_inp)]
    sigs: list[tuple[object, ...]] = [(), (), ()]
    revisions: list[tuple[InputNote, ...]] = [tuple(notes)]
    pub = _Publisher()
    block: list[tuple[int, int, int, int, int, int]] = []
    cur_w = cur_s = cur_v = -1
    last_rate = NAN  # the predicted build rate of the last advisory (NaN: none)
    n = len(kinds)
    for i in range(n):
        k = kinds[i]
        t = stamps[i]
        problem = problems.get(i, "") if problems else ""
        if k == KIND_WOB:
            ws = WobSample(t, a0[i], a1[i], problem)
            advisor.take_wob(ws)
            inp: Any = w_inp
            if w_inp.sample is ws:
                cur_w = i
        elif k == KIND_STEERING:
            ss = SteeringSample(t, a0[i], a1[i], problem)
            advisor.take_steering(ss)
            inp = s_inp
            if s_inp.sample is ss:
                cur_s = i
        elif k == KIND_CONTINUOUS:  # the twin's: a row only when an advisory changes (as the node)
            cs = ContinuousInclinationSample(t, a0[i], a1[i], a2[i], problem)
            verdict = advisor.twin.judge_continuous(cs)
            visible = advisor.twin.continuous_visible(verdict)
            if visible and block:
                last_rate = _evaluate(advisor, inputs, block, revisions, pub)
                block = []
            advisor.twin.take_continuous(verdict)
            if visible:
                block.append((cur_w, cur_s, cur_v, advisor.now_ns or 0, len(revisions) - 1,
                              int(advisor.response.no_response)))
            if on_progress is not None and (i + 1) % PROGRESS_ROWS == 0:
                on_progress(i + 1)
            continue
        else:
            if block:
                last_rate = _evaluate(advisor, inputs, block, revisions, pub)
                block = []
            vs = SurveySample(t, a0[i], a1[i], a2[i], problem)
            advisor.take_survey(vs, last_rate)
            inp = v_inp
            if v_inp.sample is vs:
                cur_v = i
        rate = inp.rate
        sig = (inp.rejection, inp.rejection_flag, inp.depth_note, inp.resyncs,
               rate.high(max_hz) and rate.rate_hz())
        if sig != sigs[k]:
            sigs[k] = sig
            note = input_note(inp, max_hz)
            if note != notes[k]:
                notes[k] = note
                revisions.append(tuple(notes))
        block.append((cur_w, cur_s, cur_v, advisor.now_ns or 0, len(revisions) - 1,
                      int(advisor.response.no_response)))
        if on_progress is not None and (i + 1) % PROGRESS_ROWS == 0:
            on_progress(i + 1)
    if block:
        _evaluate(advisor, inputs, block, revisions, pub)
    if on_progress is not None:
        on_progress(n)
    cols = concat_columns(pub.blocks) if pub.blocks else empty_advisory_columns()
    has = np.concatenate(pub.has_prediction) if pub.has_prediction else np.zeros(0, np.bool_)
    return RowsResult(cols, has, advisor.twin, advisor.counters, advisor.resyncs)


def _take(a: np.ndarray, idx: np.ndarray, have: np.ndarray, missing: float) -> np.ndarray:
    """``a[idx]`` where ``have``, else ``missing``."""
    out: np.ndarray = np.where(have, a[np.where(have, idx, 0)], missing)
    return out


def _evaluate(advisor: Advisor, inputs: InputColumns, block: list[tuple[int, int, int, int, int, int]],
              revisions: list[tuple[InputNote, ...]], pub: _Publisher) -> float:
    """Evaluate one block of admitted rows; publish the changed ones. Returns the last row's
    predicted build rate (NaN: no prediction)."""
    model = advisor.model
    st = advisor.settings
    twin = advisor.twin
    online = twin.config.online
    rows = np.array(block, dtype=np.int64)
    m = rows.shape[0]
    iw, i_s, iv, now, rev = rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4]
    no_response = rows[:, 5] != 0
    have_w, have_s, have_v = iw >= 0, i_s >= 0, iv >= 0
    stamp = inputs.stamp_ns
    v0, v1, v2 = inputs.value0, inputs.value1, inputs.value2
    w_stamp = _take(stamp, iw, have_w, 0).astype(np.int64)
    s_stamp = _take(stamp, i_s, have_s, 0).astype(np.int64)
    v_stamp = _take(stamp, iv, have_v, 0).astype(np.int64)
    wob_all = _take(v0, iw, have_w, NAN)
    depth_all = _take(v1, iw, have_w, NAN)
    force_all = _take(v0, i_s, have_s, NAN)
    tf_all = _take(v1, i_s, have_s, NAN)
    md_all = _take(v0, iv, have_v, NAN)
    inc_all = _take(v1, iv, have_v, NAN)
    az_all = _take(v2, iv, have_v, NAN)
    ages = [np.where(h, (now - s).astype(np.float64) / NS_PER_S, NAN)
            for h, s in ((have_w, w_stamp), (have_s, s_stamp), (have_v, v_stamp))]
    limits = (st.wob_stale_s, st.force_stale_s, st.survey_stale_s)
    measured, predicted_at_survey = advisor.survey_rates
    fmax = model.force_max_n

    # the inputs' part of each row: notes (by revision), resyncs, missing and stale inputs
    revs, rev_of = np.unique(rev, return_inverse=True)
    note_flags = np.array([[int(n.state_flag) | (int(AdvisoryFlag.INPUT_RATE_HIGH) if n.rate else 0)
                            for n in revisions[r]] for r in revs.tolist()], dtype=np.int64)
    flags = np.zeros(m, np.int64)
    recipe = np.zeros(m, np.int64)
    stale_ids = np.zeros((m, 3), np.int64)
    stale_texts = pub.stale_texts
    for j, (have, smp, limit) in enumerate(zip((have_w, have_s, have_v), (w_stamp, s_stamp, v_stamp), limits,
                                               strict=True)):
        flags |= note_flags[rev_of, j]
        resync_at = np.array([revisions[r][j].resync_at_ns if revisions[r][j].resync else -1
                              for r in revs.tolist()], dtype=np.int64)[rev_of]
        recent = have & (resync_at >= 0) & (smp - resync_at <= math.floor(limit * NS_PER_S))
        recent &= np.array([bool(revisions[r][j].resync) for r in revs.tolist()])[rev_of]
        flags |= np.where(recent, int(AdvisoryFlag.STAMP_OUT_OF_ORDER), 0)
        recipe |= np.where(recent, _R_RESYNC[j], 0)
        flags |= np.where(~have, int(AdvisoryFlag.INPUT_MISSING), 0)
        recipe |= np.where(~have, _R_MISSING[j], 0)
        stale = have & (ages[j] > limit)
        if stale.any():
            flags |= np.where(stale, int(AdvisoryFlag.INPUT_STALE), 0)
            for r in np.flatnonzero(stale).tolist():
                text = f"{ages[j][r]:.3f}"
                stale_ids[r, j] = stale_texts.setdefault(text, len(stale_texts) + 1)

    # the prediction where WOB and survey are known (the survey is the same on every row)
    sel = np.flatnonzero(have_w & have_v)
    x = twin.x
    w_ell = model.w_ell_n
    p = _Prediction(len(sel))
    tw: Any = None
    if sel.size:
        wob, depth = wob_all[sel], depth_all[sel]
        force_b, force_r = force_components(np.where(have_s[sel], force_all[sel], 0.0), tf_all[sel])
        md, inc = float(md_all[sel[0]]), float(inc_all[sel[0]])
        phi = force_b / w_ell
        sol = model.solve_point(wob, phi, np.full(sel.size, math.sin(inc)))
        singular = sol.matrix.det == 0.0
        theta = np.full(sel.size, inc)
        if st.project_survey_to_bit:
            k_first = sol.curvature_per_m
            if online:
                k_first = calibrated_curvature(x, k_first, sol.curvature_per_newton_force, force_b)
            theta = chord_inclination(model, st, md, inc, depth, k_first)
            sol = model.solve_point(wob, phi, np.sin(theta))
        p.fill(model, sol, wob, force_b, phi, theta, singular)
        k_b, kfc = p.curvature, p.k_f
        if online:
            k_b = calibrated_curvature(x, p.curvature, p.k_f, force_b)
            kfc = x[0] * p.k_f
        bad_theta = ~singular & ~np.isfinite(theta)
        ok = ~singular & ~bad_theta
        target: Any = st.target_build_rate_deg_per_30m
        if online:
            k_w = p.curvature - p.k_f * force_b
            kw0, ks = weight_terms(model, wob, k_w, theta)
            kw0 = np.broadcast_to(kw0, k_w.shape)
            bit_md = np.where(np.isfinite(depth), depth, md + st.sensor_to_bit_m)
            proj = _project(twin, now[sel], depth, kw0, ks, p.k_f * force_b, p.k_f * force_r, bit_md, ok)
            pp, qq = twin.quad_matrices()
            frame = advisor.plan_frame()
            plan_per_m = None
            if frame is not None:
                start_md = twin.stations[-1].md_m if twin.stations else NAN
                p.plan = plan_fields(frame, st.plan_look_ahead_m, start_md, proj[0], proj[6], proj[7],
                                     proj[5], proj[1], proj[3], proj[2], proj[4])
                plan_per_m = (p.plan.build_per_m, p.plan.right_per_m)
            tw = twin_fields(st, fmax, x, pp, qq, twin.state.md_m, k_b, p.k_f, force_b, force_r, k_w, theta,
                             bit_md, proj[0], proj[1], proj[3], plan_per_m)
            p.tool = tw.tool
            p.on_plan = np.broadcast_to(tw.on_plan, k_b.shape)
            known = np.isfinite(proj[0])
            proj[:8] = np.where(known, proj[:8], NAN)
            target = tw.target_build_rate_deg_per_30m
        p.calibrated(model, k_b, kfc)
        if online:
            p.twin(tw, proj, bit_md)
        else:
            p.tool = planar_setting(st, k_b, kfc, force_b, st.target_build_rate_deg_per_30m)
        p.numbers.update(recommended_steering_ratio_pct=p.tool.ratio * PERCENT,
                         required_steering_ratio_pct=p.tool.required_ratio * PERCENT,
                         recommended_toolface_rad=p.tool.toolface_rad)
        bad_target = ok & ~np.isfinite(target)
        p.bad_target = bad_target
        ok = ok & ~bad_target
        p.singular = ~ok  # no prediction on these rows
        p.chord = np.where(singular | bad_theta, NAN, theta)
        adv = planar_inverse(k_b - kfc * phi * w_ell, kfc, fmax, target)
        p.advice(adv, target)
        pf = p.flags | np.where(adv.clamped, _TU, 0)
        rb = np.where(p.dynamic, _R_POINT, 0) | np.where(adv.clamped, _R_CLAMP, 0) | _R_PREDICTION
        if online:
            pf |= np.where(tw.clamped & (tw.no_target | tw.beyond_actuator), _TU, 0)
            rb |= np.where(tw.no_target, _R_NO_TARGET, 0) | np.where(tw.beyond_actuator, _R_BEYOND, 0)
            if p.plan is not None:
                off = p.plan.sigma > st.off_plan_sigma
                pf |= np.where(off, _OFF_PLAN, 0)
                rb |= np.where(off, _R_OFF_PLAN, 0)
        pf = np.where(ok, pf, np.where(singular, _NOPRED, _REJECTED))
        why = np.where(singular, _R_SINGULAR, np.where(bad_theta, _R_BAD_THETA, _R_BAD_TARGET))
        rb = np.where(ok, rb, why)
        flags[sel] |= pf
        recipe[sel] |= rb
    flags[~(have_w & have_v)] |= _NOPRED
    rep = twin.last_report
    tail: tuple[tuple[int, str], ...] = ()  # (recipe bit, 0: every row; the reason)
    if online and rep is not None and rep.reason:
        flags |= ((int(AdvisoryFlag.CALIBRATION_OUTLIER) if rep.status == "outlier" else 0)
                  | (int(AdvisoryFlag.SURVEY_REJECTED) if rep.status == "rejected" else 0)
                  | (int(AdvisoryFlag.CALIBRATION_APPROXIMATE) if rep.approximate else 0))
        tail = ((0, rep.reason),)
    if no_response.any():
        flags |= np.where(no_response, int(AdvisoryFlag.STEERING_NO_RESPONSE), 0)
        recipe |= np.where(no_response, _R_NO_RESPONSE, 0)
        tail = (*tail, (_R_NO_RESPONSE, advisor.response.reason))
    c_kind, c_text = twin.continuous_note
    if c_text:
        flags |= int(AdvisoryFlag.INPUT_RATE_HIGH if c_kind == "rate" else AdvisoryFlag.INPUT_REJECTED)
        tail = (*tail, (0, c_text))
    excess: Excess = None  # evaluated only when a flag is held
    if sel.size:
        excess = partial(block_excess, model, m, sel, ~p.singular, p.pi, p.pi_c, p.tilt, p.force_b, p.phi)
    held = advisor.alarms.columns(flags, excess, depth_all)
    flags |= held
    recipe |= np.where(held != 0, _R_HELD, 0)
    status = status_column(flags)

    # the numbers of every row (NaN where unknown)
    nan_col = np.full(m, NAN)
    num: dict[str, np.ndarray] = {name: nan_col for name in ADVISORY_FLOAT}

    def put(name: str, values: Any) -> None:
        col = np.full(m, NAN)
        col[sel] = values
        num[name] = col

    has_pred = np.zeros(m, np.bool_)
    if sel.size:
        has_pred[sel] = ~p.singular
        ok = ~p.singular

        def okv(v: Any) -> np.ndarray:
            return np.where(ok, v, NAN)

        for name, v in p.numbers.items():
            put(name, okv(v))
        num["chord_inclination_rad"] = nan_col.copy()
        num["chord_inclination_rad"][sel] = p.chord
        tb = np.full(m, float(st.target_build_rate_deg_per_30m))
        tb[sel] = np.where(ok | p.bad_target, p.target, st.target_build_rate_deg_per_30m)
        num["target_build_rate_deg_per_30m"] = tb
        if online:
            values, sigmas = twin.reported
            for kk, name in enumerate(_PARAMETER_FIELDS):
                put(name, okv(np.full(sel.size, values[kk])))
                put(f"{name}_sigma", okv(np.full(sel.size, sigmas[kk])))
            put("published_twin_weight", okv(np.full(sel.size, twin.twin_weight)))
            put("bias_noise_deg_per_30m_per_sqrt_m", okv(np.full(sel.size, twin.adapted_bias_noise)))
            used = twin.continuous_used
            if used is not None:
                c_values = (used.md_m, used.inclination_rad, used.azimuth_rad)
                for name, value in zip(_CONTINUOUS_FIELDS, c_values, strict=True):
                    put(name, okv(np.full(sel.size, value)))
    else:
        num["target_build_rate_deg_per_30m"] = np.full(m, float(st.target_build_rate_deg_per_30m))
    num["actuator_force_max_n"] = np.full(m, fmax)
    num["tool_rated_dls_deg_per_30m"] = np.full(m, st.twin.rated_curvature_per_m * TO30)
    num["measured_build_rate_deg_per_30m"] = np.full(m, measured)
    num["predicted_build_rate_at_survey_deg_per_30m"] = np.full(m, predicted_at_survey)
    num["wob_n"], num["wob_age_s"], num["bit_depth_m"] = wob_all, ages[0], depth_all
    num["force_n"], num["force_age_s"] = force_all, ages[1]
    num["survey_md_m"], num["survey_inclination_rad"], num["survey_azimuth_rad"] = md_all, inc_all, az_all
    num["survey_age_s"] = ages[2]
    twin_on = np.zeros(m, np.bool_)
    if online and sel.size:
        twin_on[sel] = ~p.singular
    ints: dict[str, np.ndarray] = {
        "status": status.astype(np.uint8), "validity_mask": flags.astype(np.uint32),
        "region": np.zeros(m, np.uint8),
        "calibration_updates": np.where(twin_on, twin.state.updates, 0).astype(np.uint32),
        "calibration_outliers": np.where(twin_on, twin.state.outliers, 0).astype(np.uint32),
        "continuous_updates": np.where(twin_on, twin.continuous_updates, 0).astype(np.uint32),
        "recommended_force_clamped": np.zeros(m, np.bool_), "recommended_3d_clamped": np.zeros(m, np.bool_),
        "wob_stamp": w_stamp, "force_stamp": s_stamp, "survey_stamp": v_stamp,
    }
    if sel.size:
        ints["region"][sel] = np.where(ok, p.region, 0)
        ints["recommended_force_clamped"][sel] = ok & p.clamped
        if online:
            ints["recommended_3d_clamped"][sel] = ok & tw.clamped

    # publish on change: what content_key holds, NaN equal to NaN
    recipe_key = rev * (1 << RECIPE_BITS) + recipe
    content: list[np.ndarray] = [flags.astype(np.float64), recipe_key.astype(np.float64),
                                 *(stale_ids[:, j].astype(np.float64) for j in range(3)),
                                 num["wob_n"], have_s.astype(np.float64), np.where(have_s, force_all, 0.0),
                                 num["chord_inclination_rad"], num["target_build_rate_deg_per_30m"],
                                 num["measured_build_rate_deg_per_30m"], md_all, inc_all, az_all,
                                 held.astype(np.float64)]
    for name in ("curvature_per_m", "build_rate_deg_per_30m", "bit_tilt_rad", "overgauge",
                 "recommended_force_n", "achievable_min_deg_per_30m", "achievable_max_deg_per_30m"):
        content.append(num[name])
    phi_col = np.full(m, NAN)
    kfc_col = np.full(m, NAN)
    if sel.size:
        phi_col[sel] = np.where(ok, p.phi, NAN)
        kfc_col[sel] = np.where(ok, p.kfc, NAN)
    content += [phi_col, kfc_col, twin_on.astype(np.float64)]
    if online:
        for name in ("calibrated_build_rate_sigma_deg_per_30m", "right_rate_deg_per_30m",
                     "turn_rate_deg_per_30m", "total_dls_deg_per_30m", "curvature_toolface_rad",
                     "target_turn_rate_deg_per_30m", "recommended_force_magnitude_n",
                     "recommended_toolface_rad", "achieved_build_rate_deg_per_30m",
                     "achieved_right_rate_deg_per_30m",
                     "physics_build_rate_deg_per_30m", "published_twin_weight",
                     "bias_noise_deg_per_30m_per_sqrt_m", *_STATION_FIELDS,
                     *(f"{n}{s}" for n in _PARAMETER_FIELDS for s in ("", "_sigma"))):
            content.append(num[name])
        content += [np.full(m, float(twin.continuous_note_revision)),
                    *(num[name] for name in _CONTINUOUS_FIELDS),
                    ints["continuous_updates"].astype(np.float64),
                    ints["calibration_updates"].astype(np.float64),
                    ints["calibration_outliers"].astype(np.float64),
                    ints["recommended_3d_clamped"].astype(np.float64)]
        if st.target_mode == "attitude":
            col = np.zeros(m)
            if sel.size:
                col[sel] = np.where(ok & tw.no_target, p.bit_md, 0.0)
            content.append(col)
    stack = np.vstack(content)
    same = np.zeros(m, np.bool_)
    if m > 1:
        a, b = stack[:, 1:], stack[:, :-1]
        same[1:] = ((a == b) | (np.isnan(a) & np.isnan(b))).all(axis=0)
    first = stack[:, 0].tolist()
    if pub.last is not None and len(pub.last) == len(first):
        same[0] = all(u == v or (u != u and v != v) for u, v in zip(first, pub.last, strict=True))
    pub.last = stack[:, -1].tolist()
    out = np.flatnonzero(~same)

    # the reasons of the published rows, from the recipes: the same recipe without values in its
    # texts gives the same reasons (formatted once); the others are formatted row by row
    pos_in_sel = np.full(m, -1, np.int64)
    pos_in_sel[sel] = np.arange(sel.size)
    reasons: list[tuple[str, ...]] = [()] * out.size
    plain = (recipe[out] & _VALUE_BITS) == 0
    keys = np.column_stack([recipe_key[out], stale_ids[out], held[out]])
    if plain.any():
        _, first_of, inverse = np.unique(keys[plain], axis=0, return_index=True, return_inverse=True)
        rows_plain = out[plain]
        table = [_reasons(int(rows_plain[k]), recipe, rev, revisions, ages, limits, p, pos_in_sel, tw, tail,
                          model, st, held) for k in first_of.tolist()]
        for slot, u in zip(np.flatnonzero(plain).tolist(), inverse.reshape(-1).tolist(), strict=True):
            reasons[slot] = table[u]
    for slot in np.flatnonzero(~plain).tolist():
        reasons[slot] = _reasons(int(out[slot]), recipe, rev, revisions, ages, limits, p, pos_in_sel, tw,
                                 tail, model, st, held)
    strings: dict[str, list[str]] = {"formulation": [model.formulation] * out.size,
                                     "upper_condition": [model.upper] * out.size}
    codes = np.full(m, 3, np.int64)  # "" where no prediction
    if sel.size:
        codes[sel] = np.where(p.singular, 3, p.tendency_codes)
    names = ("build", "drop", "hold", "")
    strings["tendency"] = [names[c] for c in codes[out].tolist()]
    mode = ["online" if t else "off" for t in twin_on[out].tolist()]
    strings["calibration_mode"] = mode
    sources = np.full(m, 0, np.int64)  # "" where no prediction
    if sel.size:
        sources[sel] = np.where(p.singular, 0, np.where(p.on_plan, 1, 2))
    source_names = ("", "plan", target_source(st, False))
    strings["target_source"] = [source_names[c] for c in sources[out].tolist()]
    strings["tvd_datum"] = [st.tvd_datum if t else "" for t in twin_on[out].tolist()]
    numbers = {name: col[out] for name, col in num.items()}
    numbers.update({name: col[out] for name, col in ints.items()})
    strings["advice"] = [""] * out.size
    strings["advice"] = [advice_line(_RowView(numbers, strings, reasons, k)) for k in range(out.size)]
    assert set(strings) == set(ADVISORY_STRINGS)
    pub.blocks.append(AdvisoryColumns(now[out], numbers, strings, reasons))
    pub.has_prediction.append(has_pred[out])
    rate_last = num["build_rate_deg_per_30m"][-1]
    return float(rate_last) if has_pred[-1] else NAN


def _reasons(r: int, recipe: np.ndarray, rev: np.ndarray, revisions: list[tuple[InputNote, ...]],
             ages: list[np.ndarray], limits: tuple[float, float, float], p: _Prediction,
             pos_in_sel: np.ndarray, tw: Any, tail: tuple[tuple[int, str], ...], model: StationaryModel,
             st: AdvisorSettings, held: np.ndarray) -> tuple[str, ...]:
    """The reasons of row ``r`` of a block, in the advisor's order, from its recipe."""
    bits = int(recipe[r])
    parts: list[str] = []
    notes_r = revisions[int(rev[r])]
    for j in range(3):
        parts.extend(input_reasons(notes_r[j], bool(bits & _R_RESYNC[j]), bool(bits & _R_MISSING[j]),
                                   float(ages[j][r]), limits[j])[1])
    q = int(pos_in_sel[r])
    fmax = model.force_max_n
    if bits & _R_SINGULAR:
        parts.append(str(model.singular_error(float(p.wob[q]), float(p.pi_c[q]))))
    elif bits & _R_BAD_THETA:
        parts.append(str(InvalidInputError("inclination_rad", float(p.theta[q]), "a finite number")))
    elif bits & _R_BAD_TARGET:
        target_q = float(np.broadcast_to(p.target, p.wob.shape)[q])
        parts.append(str(InvalidInputError("target_dls_deg_per_30m", target_q, "a finite number")))
    elif bits & _R_PREDICTION:
        parts.extend(model._static_reasons)
        if bits & _R_POINT:
            parts.extend(model.point_reasons(float(p.wob[q]), float(p.pi[q]), float(p.pi_c[q]),
                                             float(p.tilt[q]), float(p.force_b[q]), float(p.phi[q])))
        if bits & _R_CLAMP:
            parts.append(clamp_reason(float(np.broadcast_to(p.target, p.wob.shape)[q]), float(p.lo30[q]),
                                      float(p.hi30[q]), fmax))
        if bits & _R_NO_TARGET:
            parts.append(REASONS["no_target"].format(target=st.target_md_m, md=float(p.bit_md[q])))
        if bits & _R_BEYOND:
            one = [np.broadcast_to(v, p.wob.shape)[q].item() for v in tw[:_TWIN_FLOATS]]
            parts.append(beyond_actuator_reason(TwinFields._make([*one, tw.tool, False]), fmax))
        if bits & _R_OFF_PLAN and p.plan is not None:
            plan_q = PlanFields(*(float(v[q]) for v in p.plan))
            parts.append(off_plan_reason(plan_q, float(p.proj_md[q]), st.off_plan_sigma))
    parts.extend(text for bit, text in tail if not bit or bits & bit)
    if bits & _R_HELD:
        parts.extend(held_reasons(int(held[r])))
    return tuple(parts)


def _project(twin: SurveyAssimilator, stamp_ns: np.ndarray, depth: np.ndarray, kw0: np.ndarray,
             ks: np.ndarray, kfb: np.ndarray, kfr: np.ndarray, bit_md: np.ndarray,
             ok: np.ndarray) -> np.ndarray:
    """Add each row's regressor row to the twin; its projection to the bit and ahead (16 x n).

    What :meth:`SurveyAssimilator.add_row` then :meth:`SurveyAssimilator.project` give row by
    row: the bit path of each row from :meth:`SurveyAssimilator.track_rows` (the recurrence,
    row by row), the stations and the look-ahead in columns.
    """
    out = np.full((16, depth.shape[0]), NAN)
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return out
    cols = [a[idx].tolist() for a in (stamp_ns, depth, kw0, ks, kfb, kfr)]
    rows = [tuple.__new__(Row, v) for v in zip(*cols, strict=True)]
    if not twin.has_bit_path():  # no station yet: no projection
        for row in rows:
            twin.add_row(row)
        return out
    tracked, after = twin.track_rows(rows, bit_md[idx].tolist())
    twin.commit_rows(rows[:-1], after)
    twin.add_row(rows[-1])
    path = np.array(tracked, dtype=np.float64)  # md, inc, azi, s_fb, s_w, s_len, s_fr, s_inv
    st0, sig_i0, sig_a0, pos0, state_md = twin.projection_start()
    pp, qq = twin.quad_matrices()
    x = twin.x
    bit = _station(path, st0.md_m, sig_i0, sig_a0, state_md, pp, qq, pos0,
                   None if pos0 is None else (st0.md_m, st0.inclination_rad, st0.azimuth_rad))
    k0, k1, f_b, f_r = kw0[idx], ks[idx], kfb[idx], kfr[idx]
    md = path[0]
    length = (md + twin.config.ahead_m) - md
    th, az, i_sin, i_inv = march(path[1], path[2], length, x[1] * k0 + x[0] * f_b + x[2], x[1] * k1,
                                 x[0] * f_r + x[3])
    ahead = np.vstack([md + length, th, az, path[3] + f_b * length, path[4] + (k0 * length + k1 * i_sin),
                       path[5] + length, path[6] + f_r * i_inv, path[7] + i_inv])
    start = None if pos0 is None else (bit[5], bit[6], bit[7])
    out[:8, idx] = bit
    out[8:, idx] = _station(ahead, st0.md_m, sig_i0, sig_a0, state_md, pp, qq, start,
                            None if pos0 is None else (md, path[1], path[2]))
    return out


def _station(path: np.ndarray, st0_md_m: float, sig_i0: float, sig_a0: float, state_md_m: float,
             pp: list[list[float]], qq: list[float], pos: Any, start: Any) -> np.ndarray:
    """Projected stations (8 x n) at the ends of paths, positions by minimum curvature from ``pos``
    at ``start`` = (md, inclination, azimuth) (None: no position)."""
    origin = None if pos is None or start is None else (*pos, *start)
    return np.vstack(station_fields(tuple(path), st0_md_m, state_md_m, sig_i0, sig_a0, pp, qq, origin))


class _RowView:
    """One published row of a block's columns, its fields as attributes (what advice_line reads)."""

    def __init__(self, numbers: dict[str, np.ndarray], strings: dict[str, list[str]],
                 reasons: list[tuple[str, ...]], k: int) -> None:
        self._numbers, self._strings, self._k = numbers, strings, k
        self.reasons = reasons[k]

    def __getattr__(self, name: str) -> Any:
        if name in self._numbers:
            return self._numbers[name][self._k].item()
        return self._strings[name][self._k]


class _Prediction:
    """The columns of a block's predictions (rows with WOB and survey), filled step by step."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.numbers: dict[str, Any] = {}
        self.bad_target: Any = False
        self.chord: Any = None
        self.plan: PlanFields | None = None
        self.on_plan: Any = np.zeros(n, np.bool_)
        self.tool: Any = None
        self.proj_md: Any = None

    def fill(self, model: StationaryModel, sol: Any, wob: np.ndarray, force_b: np.ndarray, phi: np.ndarray,
             theta: np.ndarray, singular: np.ndarray) -> None:
        self.wob = wob
        self.pi, self.pi_c, self.phi, self.theta, self.force_b = sol.pi, sol.pi_c, phi, theta, force_b
        self.singular = singular | (sol.matrix.det == 0.0)
        self.curvature = sol.curvature_per_m
        self.k_f = np.broadcast_to(sol.curvature_per_newton_force, phi.shape)
        beta = sol.beta
        self.tilt = np.abs(beta)
        self.flags, self.dynamic = model.point_flags(sol.pi, sol.pi_c, self.tilt, force_b, phi)
        self.flags = np.broadcast_to(self.flags, phi.shape)
        self.dynamic = np.broadcast_to(self.dynamic, phi.shape)
        self.region = np.broadcast_to(region_of(sol.kappa_phi, sol.kappa_sin), phi.shape)
        rate30 = self.curvature * DEG_PER_RAD * DLS_COURSE_30M_M
        self.numbers.update(
            bit_tilt_rad=-beta, penetration_inclination_rad=beta,
            overgauge=model.bit.overgauge0 + (2.0 / math.pi) * model.nu * self.tilt,
            physics_build_rate_deg_per_30m=rate30)

    def calibrated(self, model: StationaryModel, k_b: np.ndarray, kfc: np.ndarray) -> None:
        self.kfc = np.broadcast_to(kfc, k_b.shape)
        rate30 = k_b * DEG_PER_RAD * DLS_COURSE_30M_M
        rate100 = k_b * DEG_PER_RAD * DLS_COURSE_100FT_M
        hold = model.hold_band_deg_per_30m  # tendency_of: build above the band, drop below, else hold
        self.tendency_codes = np.where(rate30 > hold, 0, np.where(rate30 < -hold, 1, 2))
        self.numbers.update(curvature_per_m=k_b, build_rate_deg_per_30m=rate30,
                            build_rate_deg_per_100ft=rate100, dls_deg_per_30m=np.abs(rate30),
                            dls_deg_per_100ft=np.abs(rate100))

    def advice(self, adv: Any, target: Any) -> None:
        self.target = target
        self.lo30, self.hi30 = adv.achievable_min_deg_per_30m, adv.achievable_max_deg_per_30m
        self.clamped = adv.clamped
        self.numbers.update(recommended_force_n=adv.force_n, achievable_min_deg_per_30m=self.lo30,
                            achievable_max_deg_per_30m=self.hi30)

    def twin(self, tw: Any, proj: np.ndarray, bit_md: np.ndarray) -> None:
        self.bit_md = bit_md
        self.proj_md = proj[0]
        if self.plan is not None:
            pl = self.plan
            self.numbers.update(
                plan_inclination_at_bit_rad=pl.inclination_rad, plan_azimuth_at_bit_rad=pl.azimuth_rad,
                plan_offset_high_m=pl.high_m, plan_offset_right_m=pl.right_m, plan_offset_sigma=pl.sigma,
                plan_arc_dls_deg_per_30m=pl.arc_dls_deg_per_30m, plan_arc_toolface_rad=pl.arc_toolface_rad,
                plan_arc_length_m=pl.arc_length_m)
        self.numbers["calibrated_build_rate_deg_per_30m"] = self.numbers["build_rate_deg_per_30m"]
        self.numbers.update(
            calibrated_build_rate_sigma_deg_per_30m=tw.build_rate_sigma_deg_per_30m,
            right_rate_deg_per_30m=tw.right_rate_deg_per_30m, turn_rate_deg_per_30m=tw.turn_rate_deg_per_30m,
            total_dls_deg_per_30m=tw.total_dls_deg_per_30m, curvature_toolface_rad=tw.effective_toolface_rad,
            target_turn_rate_deg_per_30m=tw.target_turn_rate_deg_per_30m,
            recommended_force_magnitude_n=tw.recommended_force_magnitude_n,
            recommended_toolface_rad=tw.recommended_toolface_rad,
            achieved_build_rate_deg_per_30m=tw.achieved_build_rate_deg_per_30m,
            achieved_right_rate_deg_per_30m=tw.achieved_right_rate_deg_per_30m,
            **dict(zip(_STATION_FIELDS, proj, strict=True)))
