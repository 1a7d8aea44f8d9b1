"""Offline replay: a bag's inputs, in stamp order, through the same pure advisor as the node.

The bag is read into columns (:func:`bha_advisor.bag.bulk.read_input_columns`), advised by
:func:`bha_advisor.twin.rows.advise_rows` (the node's admission, row by row, and its
evaluation, in columns), and the advisories are encoded and written in bulk. Deterministic
and as fast as the reader allows. Writes ``advisories.mcap`` (Advisory
messages on ``/advisory``) with its rosbag2 ``metadata.yaml`` (the folder opens as a bag in
rosbag2 and rosbags), ``summary.json`` and a readable table:
message counts, advisories, flags, and the predicted build rate against the build rate
measured between consecutive surveys (MAE, RMS and bias, by steering section). The
``calibration`` and ``hindcast`` blocks (names fixed: other tools read them) hold the learnt
parameters with their sigma and the honest score of the twin (docs/model.md §7).
"""

from __future__ import annotations

import contextlib
import itertools
import json
import math
import struct
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from bha_advisor.bag.bags import BagReadReport, BagWriter, read_messages
from bha_advisor.bag.bags import why as _why
from bha_advisor.bag.bulk import encode_advisories, read_input_columns
from bha_advisor.bag.rosbag2 import METADATA_NAME, write_metadata
from bha_advisor.importers.plan import read_plan
from bha_advisor.io.atomic import atomic_dir, refuse_same_file, staged_path
from bha_advisor.jobs.plan_block import PLAN_KEY, plan_block, plan_table
from bha_advisor.model.dimensional import StationaryModel
from bha_advisor.msgs.messages import (
    ADVISORY_TYPE,
    CONTINUOUS_TYPE,
    STEERING_TYPE,
    SURVEY_TYPE,
    WOB_TYPE,
    continuous_from_msg,
    sample_decoder,
    steering_from_msg,
    survey_from_msg,
    wob_from_msg,
)
from bha_advisor.params.calibration_state import (
    CalibrationStateError,
    assembly_hash,
    check_state_target,
    load_state,
    write_state,
)
from bha_advisor.params.record import RECORD_KEY, params_record
from bha_advisor.params.table import build_from_params, defaults
from bha_advisor.text import printable
from bha_advisor.twin import hindcast
from bha_advisor.twin.advice import ADVICE_KEY, advice_block, advice_table
from bha_advisor.twin.advisor import (
    Advisor,
    Advisory,
    AdvisoryFlag,
    Status,
    SteeringSample,
    SurveySample,
    WobSample,
)
from bha_advisor.twin.alarms import alarm_block
from bha_advisor.twin.assimilation import SurveyAssimilator
from bha_advisor.twin.calibration import CalibrationState
from bha_advisor.twin.columns import KIND_CONTINUOUS, AdvisoryColumns, InputColumns
from bha_advisor.twin.publish import ChangeGate
from bha_advisor.twin.rows import RowsResult, advise_rows
from bha_advisor.twin.samples_continuous import ContinuousInclinationSample
from bha_advisor.twin.settings import AdvisorSettings
from bha_advisor.well.plan import WellPlan

ADVISORY_TOPIC = "/advisory"
InputSample = WobSample | SteeringSample | SurveySample | ContinuousInclinationSample
INPUT_TYPES: dict[str, Callable[[Any], InputSample]] = {
    WOB_TYPE: wob_from_msg,
    STEERING_TYPE: steering_from_msg,
    SURVEY_TYPE: survey_from_msg,
    CONTINUOUS_TYPE: continuous_from_msg,
}
SECTION_FORCE_N = 100.0  # N: |mean force| below this is the "neutral" steering section
PROGRESS_MIN_MESSAGES = 20000  # show a progress bar for bags at least this long
_FLAG_BITS = tuple((f.name, int(f)) for f in AdvisoryFlag if f.value and f.name)  # in enum order


@dataclass
class IntervalScore:
    """Predicted vs measured build rate over one survey interval (deg/30 m)."""

    md_from_m: float
    md_to_m: float
    measured: float
    predicted: float
    mean_force_n: float
    section: str

    @property
    def error(self) -> float:
        return self.predicted - self.measured


@dataclass
class ReplayResult:
    """Everything a replay produced (the advisories themselves are in the MCAP)."""

    bag: str
    messages: dict[str, int] = field(default_factory=dict)
    advisories: int = 0
    flags: dict[str, int] = field(default_factory=dict)
    status: dict[str, int] = field(default_factory=dict)
    intervals: list[IntervalScore] = field(default_factory=list)
    damage: str | None = None
    skipped: int = 0  # messages left out: unknown channel/schema, not CDR, or not decodable
    warnings: list[str] = field(default_factory=list)  # damages and skipped messages (bounded)
    elapsed_s: float = 0.0
    inputs: int = 0
    calibration: dict[str, Any] = field(default_factory=dict)
    hindcast: dict[str, Any] = field(default_factory=dict)
    hindcast_intervals: list[dict[str, Any]] = field(default_factory=list)
    params: dict[str, Any] = field(default_factory=dict)  # params_record: file, hash, assembly, state
    plan: dict[str, Any] = field(default_factory=dict)  # with advisor.plan_file: jobs/plan_block.py
    # With continuous readings assimilated: the twin's account of them, and the hindcast of
    # the same bag replayed without them (the survey-to-survey scores, comparable).
    continuous: dict[str, Any] = field(default_factory=dict)
    hindcast_without_continuous: dict[str, Any] = field(default_factory=dict)
    alarms: dict[str, Any] = field(default_factory=dict)  # twin/alarms.alarm_block of the advisories
    advice: dict[str, Any] = field(default_factory=dict)  # twin/advice.advice_block

    def scores(self) -> dict[str, dict[str, float]]:
        out: dict[str, dict[str, float]] = {}
        groups: dict[str, list[IntervalScore]] = {"all": []}
        for iv in self.intervals:
            if math.isfinite(iv.predicted):
                groups["all"].append(iv)
                groups.setdefault(iv.section, []).append(iv)
        for name, ivs in groups.items():
            if not ivs:
                continue
            e = [iv.error for iv in ivs]
            out[name] = {
                "intervals": len(ivs),
                "mean_measured_deg_per_30m": sum(iv.measured for iv in ivs) / len(ivs),
                "mean_predicted_deg_per_30m": sum(iv.predicted for iv in ivs) / len(ivs),
                "mae_deg_per_30m": sum(abs(x) for x in e) / len(e),
                "rms_deg_per_30m": math.sqrt(sum(x * x for x in e) / len(e)),
                "bias_deg_per_30m": sum(e) / len(e),
            }
        return out

    def to_json(self) -> dict[str, Any]:
        return {
            "bag": self.bag,
            "messages": self.messages,
            "inputs": self.inputs,
            "advisories": self.advisories,
            "flags": self.flags,
            "status": self.status,
            "damage": self.damage,
            "skipped_messages": self.skipped,
            "warnings": self.warnings,
            "scores": self.scores(),
            "intervals": [
                {
                    "md_from_m": iv.md_from_m,
                    "md_to_m": iv.md_to_m,
                    "measured_deg_per_30m": iv.measured,
                    "predicted_deg_per_30m": iv.predicted,
                    "mean_force_n": iv.mean_force_n,
                    "section": iv.section,
                }
                for iv in self.intervals
            ],
            **({"calibration": self.calibration, "hindcast": self.hindcast,
                "hindcast_intervals": self.hindcast_intervals} if self.calibration else {}),
            **({"continuous": self.continuous} if self.continuous else {}),
            **({"hindcast_without_continuous": self.hindcast_without_continuous}
               if self.hindcast_without_continuous else {}),
            **({RECORD_KEY: self.params} if self.params else {}),
            **({PLAN_KEY: self.plan} if self.plan else {}),
            **({"alarms": self.alarms} if self.alarms else {}),
            **({ADVICE_KEY: self.advice} if self.advice else {}),
            "elapsed_s": self.elapsed_s,
        }

    def table(self) -> str:
        lines = [f"bag: {printable(self.bag)}"]
        lines.append(
            "messages: "
            + ", ".join(f"{t} {n}" for t, n in sorted(self.messages.items()))
            + f"; advisories written: {self.advisories}"
        )
        if self.damage:
            lines.append(f"WARNING: {printable(self.damage)}; replay continued from the readable part")
        if self.skipped:
            lines.append(f"WARNING: {self.skipped} messages skipped (unusable records; see summary.json)")
        if self.flags:
            lines.append(
                "flags (advisories raising each): "
                + ", ".join(f"{k} {v}" for k, v in sorted(self.flags.items()))
            )
        lines.append(
            f"{'section':<12}{'n':>4}{'measured':>11}{'predicted':>11}{'MAE':>9}{'RMS':>9}"
            f"{'bias':>9}   (build rate, deg/30 m)"
        )
        for name, s in self.scores().items():
            lines.append(
                f"{name:<12}{s['intervals']:>4}{s['mean_measured_deg_per_30m']:>11.3f}"
                f"{s['mean_predicted_deg_per_30m']:>11.3f}{s['mae_deg_per_30m']:>9.3f}"
                f"{s['rms_deg_per_30m']:>9.3f}{s['bias_deg_per_30m']:>+9.3f}"
            )
        if self.calibration:
            c = self.calibration
            lines.append(f"calibration ({c['mode']}): {c['updates']} updates, {c['outliers']} outliers")
            for name, pv in c["parameters"].items():
                lines.append(f"  {name:<26}{pv['value']:>+10.4f} +/- {pv['sigma']:.4f}")
        if self.hindcast:
            lines.append(hindcast.table(self.hindcast))
        if self.hindcast_without_continuous:
            lines.append("without the continuous inclination:")
            lines.append(hindcast.table(self.hindcast_without_continuous))
        if self.plan:
            lines.append(plan_table(self.plan))
        if self.advice:
            lines.append(advice_table(self.advice))
        return "\n".join(lines)


class _Progress:
    def __init__(self, total: int, stream: TextIO, enabled: bool) -> None:
        self.total, self.stream, self.enabled = max(total, 1), stream, enabled
        self.last = -1

    def update(self, k: int) -> None:
        if not self.enabled:
            return
        pct = 100 * k // self.total
        if pct != self.last:
            self.last = pct
            bar = "#" * (pct // 4)
            self.stream.write(f"\rreplay [{bar:<25}] {pct:3d}% ({k}/{self.total})")
            if k >= self.total:
                self.stream.write("\n")
            self.stream.flush()


def load_inputs(bag: str | Path, report: BagReadReport) -> tuple[list[InputSample], Counter[str]]:
    """Decode the input messages of a bag (tolerating damage), sorted by stamp (stable)."""
    samples: list[InputSample] = []
    counts: Counter[str] = Counter()
    fast: dict[tuple[str, str], Callable[[bytes], Any] | None] = {}
    for m in read_messages(bag, report):
        counts[m.topic] += 1
        conv = INPUT_TYPES.get(m.type_name)
        if conv is not None:
            key = (m.type_name, m.schema)
            if key not in fast:
                fast[key] = sample_decoder(*key)
            dec = fast[key]
            try:
                try:  # bulk-friendly struct decode of the known layouts; else the generic decoder
                    samples.append(dec(m.data) if dec is not None else conv(m.decode()))
                except (struct.error, UnicodeDecodeError):
                    samples.append(conv(m.decode()))
            except Exception as exc:  # a crafted payload or schema: whatever the decoder raises
                report.skip(m.offset, m.topic, f"cannot be decoded as {m.type_name}: {_why(exc)}")
    samples.sort(key=lambda s: s.stamp_ns)
    return samples, counts


def continuous_samples(bag: str | Path) -> list[ContinuousInclinationSample]:
    """The continuous inclination readings of a bag, sorted by stamp (undecodable ones left out:
    :func:`load_inputs` reports the bag's damage)."""
    out = []
    for m in read_messages(bag, BagReadReport(str(bag))):
        if m.type_name == CONTINUOUS_TYPE:
            with contextlib.suppress(Exception):  # a crafted payload: whatever the decoder raises
                out.append(continuous_from_msg(m.decode()))
    return sorted(out, key=lambda s: s.stamp_ns)


def feed(
    advisor: Advisor,
    samples: list[InputSample],
    on_advisory: Callable[[Advisory], None],
    progress: _Progress | None = None,
) -> None:
    """Feed samples through the advisor; call back on every advisory that changed (as the node)."""
    gate = ChangeGate()
    handlers = {
        WobSample: advisor.on_wob,
        SteeringSample: advisor.on_steering,
        SurveySample: advisor.on_survey,
        ContinuousInclinationSample: advisor.on_continuous,  # None: nothing an advisory shows changed
    }
    for k, s in enumerate(samples, 1):
        adv = handlers[type(s)](s)  # type: ignore[operator]
        if adv is not None and gate.changed(adv):
            on_advisory(adv)
        if progress is not None and k % 1000 == 0:
            progress.update(k)
    if progress is not None:
        progress.update(len(samples))


def calibration_blocks(twin: SurveyAssimilator, mode: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """The ``calibration`` and ``hindcast`` blocks of summary.json (the names are fixed)."""
    st = twin.state
    return ({"mode": mode, "parameters": st.parameters(), "updates": st.updates, "outliers": st.outliers,
             "approximate": st.approximate, "skipped": st.skipped, **twin.estimator_block()},
            hindcast.summarize(twin.hindcasts))


def write_advisories(path: Path, cols: AdvisoryColumns) -> None:
    """Write the advisory columns as Advisory messages on ADVISORY_TOPIC (log time = stamp).

    Encoded in bulk by :func:`bha_advisor.bag.bulk.encode_advisories` (byte-identical to the
    per-message encoder) and laid out in bulk by ``BagWriter.write_raw_many``.
    """
    with BagWriter(path) as writer:
        writer.write_raw_many(ADVISORY_TOPIC, ADVISORY_TYPE, encode_advisories(cols), cols.stamp_ns)


SUMMARY_NAME = "summary.json"  # written last: its presence marks a complete replay folder
ADVISORIES_NAME = "advisories.mcap"
SUMMARY_TEXT = "summary.txt"
# the files a replay writes in its folder (with metadata.yaml it is a rosbag2 bag)
OUTPUT_NAMES = (ADVISORIES_NAME, SUMMARY_NAME, SUMMARY_TEXT, METADATA_NAME)


def replay(
    bag: str | Path,
    out_dir: str | Path,
    params: dict[str, Any] | None = None,
    *,
    progress: bool | None = None,
    stream: TextIO = sys.stderr,
    advisories_name: str = ADVISORIES_NAME,
    rerun_path: str | Path | None = None,
    calibration_state: str | Path | None = None,
    state_out: str | Path | None = None,
) -> ReplayResult:
    """Replay a bag offline; write the advisories and the summary into ``out_dir``.

    With ``rerun_path``, also write a Rerun recording (with its blueprint) of the replay.
    With ``calibration_state``, start the calibration from that state file (refused, with
    a warning on ``stream``, when corrupt, tampered or of another assembly: the prior is used;
    with the calibration off it is not used, and a warning says so); with ``state_out``,
    write the final calibration state there (only over nothing or a calibration state).

    Everything is written into a temporary folder beside ``out_dir`` and swapped in when the
    replay has succeeded (:func:`bha_advisor.io.atomic.atomic_dir`), so a replay that fails
    halfway leaves the previous results as they were; the Rerun recording is renamed into
    place likewise. The bag is never overwritten.

    Raises:
        BagError: the bag cannot be opened or is not MCAP at all.
        ParameterError: a bad parameter set.
        OutputError: an output would be the bag, or cannot be written.
        CalibrationStateError: ``state_out`` exists and is not a calibration state.
    """
    out = Path(out_dir)
    owned = [advisories_name, SUMMARY_NAME, SUMMARY_TEXT, METADATA_NAME]
    extra = [p for p in (rerun_path, state_out) if p is not None]
    refuse_same_file((bag,), *(out / n for n in owned), *extra)
    if state_out is not None:
        check_state_target(state_out)
    rerun_inside = rerun_path is not None and Path(rerun_path).resolve().parent == out.resolve()
    if rerun_inside:
        owned.append(Path(str(rerun_path)).name)
    with contextlib.ExitStack() as stack:
        tmp = stack.enter_context(atomic_dir(out, owned, commit_last=SUMMARY_NAME, reclaim_killed=True))
        rr: Path | None = None
        if rerun_path is not None:
            rr = tmp / Path(rerun_path).name if rerun_inside else stack.enter_context(staged_path(rerun_path))
        result = _replay_into(bag, tmp, params, progress=progress, stream=stream,
                              advisories_name=advisories_name, rerun_path=rr,
                              calibration_state=calibration_state, state_out=state_out)
        write_metadata(tmp, [advisories_name])  # the folder is a rosbag2 bag of the advisories
        return result
    raise AssertionError("unreachable")  # pragma: no cover  (mypy: ExitStack may swallow)


@dataclass
class _Setup:
    """What a replay starts from: the model, settings, calibration start and the output folder."""

    model: StationaryModel
    settings: AdvisorSettings
    key: str
    start: CalibrationState | None
    out: Path
    t0: float
    record: dict[str, Any] = field(default_factory=dict)
    plan: WellPlan | None = None  # advisor.plan_file, read before anything runs
    plan_file: str = ""
    look_ahead_m: float = math.nan


def _setup(bag: str | Path, out_dir: str | Path, params: dict[str, Any] | None,
           calibration_state: str | Path | None, stream: TextIO) -> _Setup:
    """Parameters, the calibration start state and the output folder."""
    t0 = time.perf_counter()
    values = {**defaults(), **(params or {})}
    model, settings = build_from_params(params or {})
    key = assembly_hash(values)
    start = None
    if calibration_state is not None:
        try:
            start = load_state(calibration_state, key)
        except CalibrationStateError as exc:
            stream.write(f"bha-advisor replay: warning: {printable(str(exc))}\n")
        if settings.calibration_mode != "online":
            state = printable(str(calibration_state))
            stream.write(f"bha-advisor replay: warning: calibration state {state} is not used: "
                         f"calibration.mode is {settings.calibration_mode} (the advisories are the physics "
                         "only; set calibration.mode online to start from it)\n")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    record = params_record(params, calibration_state, start is not None, settings.calibration_mode)
    plan_file = str(values["advisor.plan_file"])
    plan = read_plan(plan_file) if plan_file else None
    if plan is not None:
        settings = replace(settings, plan=plan)
    return _Setup(model, settings, key, start, out, t0, record, plan, plan_file,
                  float(values["advisor.plan_look_ahead_m"]))


def _read_report(bag: str | Path, report: BagReadReport, counts: Counter[str], inputs: int,
                 stream: TextIO) -> ReplayResult:
    """The result's bag part (messages, damage, skipped records); warnings go to ``stream``."""
    result = ReplayResult(bag=str(bag), messages=dict(counts), inputs=inputs)
    result.skipped = report.skipped
    result.warnings = report.warnings()
    for w in result.warnings:
        if report.damage is None or w != str(report.damage):
            stream.write(f"bha-advisor replay: warning: {printable(w)}\n")
    if report.damage is not None:
        result.damage = str(report.damage)
        stream.write(
            f"bha-advisor replay: warning: {printable(str(report.damage))}; "
            f"continuing with the {report.messages} messages read\n"
        )
    return result


def section_of(mean_force_n: float) -> str:
    """The steering section of an interval by its mean force."""
    if abs(mean_force_n) < SECTION_FORCE_N:
        return "neutral"
    return "force +" if mean_force_n > 0 else "force -"


def score_columns(br: RowsResult) -> tuple[dict[str, int], dict[str, int], list[IntervalScore]]:
    """Flag and status counts and the interval scores of the published advisories.

    The same as the per-message replay's, counted the same way: the dicts in the order of the
    first advisory raising each key, the interval means summed in order by ``sum``.
    """
    cols = br.advisories
    mask = cols.numbers["validity_mask"].astype(np.int64)
    first: list[tuple[int, int, str, int]] = []
    for pos, (name, bit) in enumerate(_FLAG_BITS):
        hit = (mask & bit) != 0
        n = int(np.count_nonzero(hit))
        if n:
            first.append((int(np.argmax(hit)), pos, name, n))
    flags = {name: n for _, _, name, n in sorted(first)}
    status_codes = cols.numbers["status"]
    st: list[tuple[int, str, int]] = []
    for s in Status:
        hit = status_codes == int(s)
        n = int(np.count_nonzero(hit))
        if n:
            st.append((int(np.argmax(hit)), s.name, n))
    status = {name: n for _, name, n in sorted(st)}
    md = cols.numbers["survey_md_m"]
    has_survey = ~np.isnan(md)  # a survey in use has a finite md (else it was rejected)
    rows = np.flatnonzero(has_survey)
    intervals: list[IntervalScore] = []
    if rows.size:
        smd = md[rows]
        change = np.ones(rows.size, dtype=np.bool_)
        change[1:] = smd[1:] != smd[:-1]
        starts = rows[change].tolist()
        used = br.has_prediction & has_survey
        rate = cols.numbers["build_rate_deg_per_30m"]
        force_n = cols.numbers["force_n"]
        force = np.where(np.isnan(force_n), 0.0, force_n)  # NaN: steering never received, 0 N
        measured = cols.numbers["measured_build_rate_deg_per_30m"].tolist()
        mdl = md.tolist()
        for a, b in itertools.pairwise(starts):
            sel = used[a:b]
            if not sel.any():
                continue
            rates = rate[a:b][sel].tolist()
            forces = force[a:b][sel].tolist()
            mean_f = sum(forces) / len(forces)
            intervals.append(IntervalScore(mdl[a], mdl[b], measured[b], sum(rates) / len(rates), mean_f,
                                           section_of(mean_f)))
    return flags, status, intervals


def alarm_figures(cols: AdvisoryColumns) -> dict[str, Any]:
    """The alarm block of the summary (:func:`bha_advisor.twin.alarms.alarm_block`): the md of
    an advisory is its bit depth, else its survey md."""
    n = cols.numbers
    md = np.where(np.isfinite(n["bit_depth_m"]), n["bit_depth_m"], n["survey_md_m"])
    return alarm_block(n["validity_mask"], n["status"], md)


def finish(result: ReplayResult, setup: _Setup, twin: SurveyAssimilator,
           state_out: str | Path | None) -> ReplayResult:
    """The calibration blocks, the state file and the summary (written last)."""
    settings = setup.settings
    if settings.calibration_mode == "online":  # the blocks are the twin's: none with calibration off
        result.calibration, result.hindcast = calibration_blocks(twin, settings.calibration_mode)
        result.hindcast_intervals = [r.to_json() for r in twin.hindcasts]
    if state_out is not None:
        write_state(state_out, twin.state, setup.key)
    result.elapsed_s = time.perf_counter() - setup.t0
    result.params = setup.record
    if setup.plan is not None:
        cal = settings.twin.calibration
        twin_cfg = settings.twin
        result.plan = plan_block(setup.plan, setup.plan_file, result.bag, setup.look_ahead_m,
                                 cal.inclination_sigma_rad, cal.cross_axial_sigma_rad,
                                 setup.out / ADVISORIES_NAME,  # the bit's projections, with the twin on
                                 (twin_cfg.tie_in_tvd_m, twin_cfg.tie_in_north_m, twin_cfg.tie_in_east_m))
    (setup.out / SUMMARY_NAME).write_text(json.dumps(result.to_json(), indent=2, allow_nan=True))
    (setup.out / SUMMARY_TEXT).write_text(result.table() + "\n")
    return result


def _replay_into(
    bag: str | Path,
    out_dir: str | Path,
    params: dict[str, Any] | None = None,
    *,
    progress: bool | None = None,
    stream: TextIO = sys.stderr,
    advisories_name: str = ADVISORIES_NAME,
    rerun_path: str | Path | None = None,
    calibration_state: str | Path | None = None,
    state_out: str | Path | None = None,
) -> ReplayResult:
    """The replay, writing into ``out_dir`` (the staging folder of :func:`replay`)."""
    setup = _setup(bag, out_dir, params, calibration_state, stream)
    report = BagReadReport(str(bag))
    inputs, counts = read_input_columns(bag, report)
    result = _read_report(bag, report, counts, len(inputs), stream)
    n = len(inputs)
    show = (n >= PROGRESS_MIN_MESSAGES and stream.isatty()) if progress is None else progress
    bar = _Progress(n, stream, show) if show else None
    rows = advise_rows(setup.model, setup.settings, inputs, setup.start,
                       on_progress=bar.update if bar is not None else None)
    write_advisories(setup.out / advisories_name, rows.advisories)
    result.advisories = len(rows.advisories)
    result.flags, result.status, result.intervals = score_columns(rows)
    if setup.settings.calibration_mode == "online" and bool((inputs.kind == KIND_CONTINUOUS).any()):
        result.continuous = rows.twin.continuous_block()
        if setup.settings.twin.continuous.mode == "assimilate":
            surveys_only = advise_rows(setup.model, setup.settings, without_kind(inputs, KIND_CONTINUOUS),
                                       setup.start).twin
            result.hindcast_without_continuous = hindcast.summarize(surveys_only.hindcasts)
    result.alarms = alarm_figures(rows.advisories)
    result.advice = advice_block(rows.advisories.numbers["survey_md_m"].tolist(),
                                 rows.advisories.strings["advice"])
    if rerun_path is not None:
        _record_rerun(setup, inputs, rerun_path, bag)
    return finish(result, setup, rows.twin, state_out)


def without_kind(inputs: InputColumns, kind: int) -> InputColumns:
    """The rows of ``inputs`` of every other kind, in their order (stamp problems kept)."""
    keep = inputs.kind != kind
    index = np.cumsum(keep) - 1
    problems = {int(index[i]): t for i, t in inputs.stamp_problems.items() if keep[i]}
    return InputColumns(inputs.kind[keep], inputs.stamp_ns[keep], inputs.value0[keep], inputs.value1[keep],
                        inputs.value2[keep], problems)


def _record_rerun(setup: _Setup, inputs: InputColumns, path: str | Path, bag: str | Path) -> None:
    """A Rerun recording of the advisories (the sink draws Advisory objects: the advisor's, per row)."""
    from bha_advisor.view.rerun_sink import RerunSink, tie_in_of  # rerun-sdk is heavy: only when asked

    sink = RerunSink.to_file(setup.model, path, recording_id=Path(bag).stem,
                             tie_in=tie_in_of(setup.settings.twin), plan=setup.plan)
    sink.add_continuous(continuous_samples(bag))  # every reading drawn, the kept ones and the others
    feed(Advisor(setup.model, setup.settings, setup.start), inputs.samples(), sink.add)
    sink.close()


def calibrate(bag: str | Path, out: str | Path, params: dict[str, Any] | None = None,
              stream: TextIO = sys.stderr) -> ReplayResult:
    """Batch fit: run the online calibration over a whole bag and write the final state.

    The same filter as the live twin, one update per survey, in stamp order; no advisories
    are written. Returns a result whose ``calibration`` and ``hindcast`` blocks are filled.

    Raises:
        BagError: the bag cannot be opened or is not MCAP at all.
        ParameterError: a bad parameter set.
        OutputError: ``out`` is the bag, or cannot be written.
        CalibrationStateError: ``out`` exists and is not a calibration state (it is left as it is).
    """
    refuse_same_file((bag,), out)
    check_state_target(out)
    t0 = time.perf_counter()
    merged = {**(params or {}), "calibration.mode": "online"}
    values = {**defaults(), **merged}
    model, settings = build_from_params(merged)
    report = BagReadReport(str(bag))
    inputs, counts = read_input_columns(bag, report)
    if report.damage is not None:
        stream.write(f"bha-advisor calibrate: warning: {report.damage}; "
                     f"continuing with the {report.messages} messages read\n")
    twin = advise_rows(model, settings, inputs).twin
    result = ReplayResult(bag=str(bag), messages=dict(counts), inputs=len(inputs),
                          damage=None if report.damage is None else str(report.damage))
    result.calibration, result.hindcast = calibration_blocks(twin, "online")
    result.hindcast_intervals = [r.to_json() for r in twin.hindcasts]
    write_state(out, twin.state, assembly_hash(values))
    result.elapsed_s = time.perf_counter() - t0
    return result
