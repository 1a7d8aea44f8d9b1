"""The replay's advisories equal the node's advisor, sample by sample, within a stated tolerance.

:func:`bha_advisor.twin.rows.advise_rows` (the replay: the advisor's admission row by row,
its evaluation in columns) against the reference: every sample through the node's
``Advisor`` and the ``ChangeGate``, the advisories turned into columns. Flags, reasons,
strings, stamps and the publish decisions are identical; every float field equal within
:data:`REL_TOL` relative (numpy's sin, hypot and atan2 against math's differ in the last
bits), NaN where the reference has NaN. For generated sample streams with bad data in any
order (hypothesis), for every bundled bag with the calibration off and online, and for
generated bags replayed to advisories.mcap (whose messages decode to those columns).
"""

from __future__ import annotations

import dataclasses
import json
import math
import random
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from bha_advisor import cli
from bha_advisor.bag.bags import BagReadReport, BagWriter, read_messages
from bha_advisor.bag.bulk import read_input_columns
from bha_advisor.importers.plan import read_plan
from bha_advisor.jobs.fleet import params_for_bag, run_fleet
from bha_advisor.jobs.replay import calibrate, replay, score_columns
from bha_advisor.model.dimensional import StationaryModel
from bha_advisor.msgs.messages import INPUT_TOPICS, advisory_fields, sample_to_dict
from bha_advisor.params.table import build_from_params, params_from_yaml
from bha_advisor.twin.advisor import Advisor, SteeringSample, SurveySample, WobSample
from bha_advisor.twin.columns import (
    ADVISORY_BOOL,
    ADVISORY_FLOAT,
    ADVISORY_STAMPS,
    ADVISORY_STRINGS,
    ADVISORY_UINT8,
    ADVISORY_UINT32,
    AdvisoryColumns,
    AdvisoryRecord,
    InputColumns,
    advisory_columns,
    advisory_record,
)
from bha_advisor.twin.publish import ChangeGate
from bha_advisor.twin.rows import RowsResult, advise_rows
from bha_advisor.twin.samples_continuous import ContinuousInclinationSample
from bha_advisor.twin.settings import AdvisorSettings
from bha_advisor.twin.simulate import SimulationSpec, simulate
from bha_advisor.units import NS_PER_S

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
Sample = WobSample | SteeringSample | SurveySample
REL_TOL = 1e-12  # relative: the columns' floats against the advisor's
ABS_TOL = 1e-300  # below this two floats are equal (a value of 0 against a denormal)


# -- helpers ------------------------------------------------------------------------------------

def reference_columns(model: StationaryModel, settings_: AdvisorSettings, samples: list[Sample],
                      calibration: Any = None) -> tuple[AdvisoryColumns, np.ndarray, Advisor]:
    """The reference: every sample through the node's Advisor and the ChangeGate, as columns."""
    advisor = Advisor(model, settings_, calibration)
    gate = ChangeGate()
    records: list[AdvisoryRecord] = []
    has_pred: list[bool] = []
    for s in samples:
        if isinstance(s, WobSample):
            adv = advisor.on_wob(s)
        elif isinstance(s, SteeringSample):
            adv = advisor.on_steering(s)
        elif isinstance(s, ContinuousInclinationSample):
            c_adv = advisor.on_continuous(s)
            if c_adv is None:  # nothing an advisory shows changed: the node publishes nothing
                continue
            adv = c_adv
        else:
            adv = advisor.on_survey(s)
        if gate.changed(adv):
            records.append(advisory_record(adv))
            has_pred.append(adv.prediction is not None)
    return advisory_columns(records), np.array(has_pred, dtype=np.bool_), advisor


def floats_close(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Where two float columns agree: equal, both NaN, or within REL_TOL relative."""
    with np.errstate(invalid="ignore", over="ignore"):
        near = np.abs(a - b) <= REL_TOL * np.maximum(np.abs(a), np.abs(b)) + ABS_TOL
    out: np.ndarray = (a == b) | (np.isnan(a) & np.isnan(b)) | near
    return out


def assert_columns_equal(a: AdvisoryColumns, b: AdvisoryColumns) -> None:
    """Every column equal: floats within the tolerance, everything else exactly."""
    assert len(a) == len(b), (len(a), len(b))
    assert a.stamp_ns.tolist() == b.stamp_ns.tolist()
    assert set(a.numbers) == set(b.numbers)
    for name, col in a.numbers.items():
        other = b.numbers[name]
        assert col.dtype == other.dtype, name
        ok = floats_close(col, other) if col.dtype == np.float64 else col == other
        if not ok.all():
            k = int(np.argmin(ok))
            raise AssertionError(f"{name} differs first at advisory {k}: {col[k]!r} vs {other[k]!r}; "
                                 f"reasons {a.reasons[k]} / {b.reasons[k]}")
    assert a.strings == b.strings
    assert a.reasons == b.reasons


def check_rows(model: StationaryModel, settings_: AdvisorSettings, samples: list[Sample],
               calibration: Any = None) -> RowsResult:
    """advise_rows against the reference; returns advise_rows' result."""
    return check_rows_reference(model, settings_, samples, calibration)[0]


def check_rows_reference(model: StationaryModel, settings_: AdvisorSettings, samples: list[Sample],
                         calibration: Any = None) -> tuple[RowsResult, AdvisoryColumns, np.ndarray]:
    """advise_rows against the reference; returns advise_rows' result and the reference columns."""
    ref, ref_pred, advisor = reference_columns(model, settings_, samples, calibration)
    out = advise_rows(model, settings_, InputColumns.from_samples(samples), calibration)
    assert_columns_equal(out.advisories, ref)
    assert out.has_prediction.tolist() == ref_pred.tolist()
    assert out.counters == advisor.counters
    assert out.resyncs == advisor.resyncs
    assert_states_close(out.twin.state, advisor.twin.state)
    assert len(out.twin.hindcasts) == len(advisor.twin.hindcasts)
    for x, y in zip(out.twin.hindcasts, advisor.twin.hindcasts, strict=True):
        assert_close(x.to_json(), y.to_json())
    return out, ref, ref_pred


def assert_close(a: Any, b: Any) -> None:
    """Equal, floats (also inside tuples, lists, dicts and arrays) within the tolerance."""
    if isinstance(a, dict):
        assert list(a) == list(b)
        for k in a:
            assert_close(a[k], b[k])
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            assert_close(x, y)
    elif isinstance(a, np.ndarray):
        assert floats_close(a.astype(np.float64), np.asarray(b, np.float64)).all(), (a, b)
    elif isinstance(a, float):
        assert floats_close(np.array([a]), np.array([float(b)])).all(), (a, b)
    elif dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert_states_close(a, b)
    else:
        assert a == b, (a, b)


def assert_states_close(a: Any, b: Any) -> None:
    for f in dataclasses.fields(a):
        assert_close(getattr(a, f.name), getattr(b, f.name))


def decoded_columns(path: Path) -> tuple[list[int], list[dict[str, Any]]]:
    """The log times and the fields of every advisory written."""
    times, rows = [], []
    for m in read_messages(path):
        times.append(m.log_time_ns)
        msg = m.decode()
        rows.append({name: getattr(msg, name) for name in (*ADVISORY_FLOAT, *ADVISORY_UINT8, *ADVISORY_UINT32,
                                                            *ADVISORY_BOOL)})
    return times, rows


def replay_checked(bag: Path, tmp: Path, params: dict[str, Any] | None) -> dict[str, Any]:
    """Replay ``bag``: its advisories equal the reference (check_rows on its samples), the file
    holds exactly those, and the summary's counts and scores are the reference's; returns the summary."""
    model, settings_ = build_from_params(params or {})
    inputs, _ = read_input_columns(bag, BagReadReport(str(bag)))
    rows, ref, ref_pred = check_rows_reference(model, settings_, inputs.samples())
    out = tmp / "replay"
    state = tmp / "state.yaml"
    replay(bag, out, params, progress=False, state_out=state)
    summary = json.loads((out / "summary.json").read_text())
    times, written = decoded_columns(out / "advisories.mcap")
    assert times == rows.advisories.stamp_ns.tolist()
    for name in written[0] if written else ():
        col = np.array([w[name] for w in written])
        assert np.array_equal(col, rows.advisories.numbers[name], equal_nan=col.dtype.kind == "f"), name
    flags, status, intervals = score_columns(SimpleNamespace(advisories=ref, has_prediction=ref_pred))
    assert summary["flags"] == flags and list(summary["flags"]) == list(flags)
    assert summary["status"] == status
    assert_close([iv["predicted_deg_per_30m"] for iv in summary["intervals"]],
                 [iv.predicted for iv in intervals])
    assert summary["advisories"] == len(ref)
    assert state.exists()
    return dict(summary)


def write_bag(path: Path, samples: list[Sample]) -> None:
    with BagWriter(path) as w:
        for s in samples:
            type_name, d = sample_to_dict(s)
            w.write(INPUT_TOPICS[type_name], type_name, d, s.stamp_ns)


# -- the columns are advisory_fields ------------------------------------------------------------

def test_columns_carry_every_advisory_field() -> None:
    model, st_ = build_from_params({"calibration.mode": "online", "advisor.project_survey_to_bit": True})
    sim = simulate(model, SimulationSpec(length_m=90.0, sample_period_s=5.0, dropouts_s=()))
    cols, _, advisor = reference_columns(model, st_, sim.samples)
    assert advisor.last is not None
    d = advisory_fields(advisor.last)
    numeric = {k for k, v in d.items() if isinstance(v, (float, int, bool, dict)) and k != "header"}
    assert set(cols.numbers) == numeric
    assert [k for k in d if k in ADVISORY_FLOAT] == list(ADVISORY_FLOAT)
    assert set(cols.strings) == set(ADVISORY_STRINGS)
    last = len(cols) - 1
    for name in ADVISORY_FLOAT:
        assert cols.numbers[name][last:].tobytes() == np.array([d[name]]).tobytes(), name
    for name in (*ADVISORY_UINT8, *ADVISORY_UINT32, *ADVISORY_BOOL):
        assert cols.numbers[name][last] == d[name], name
    for name in ADVISORY_STAMPS:
        t = d[name]
        assert int(cols.numbers[name][last]) == t["sec"] * NS_PER_S + t["nanosec"]


# -- advise_rows against the reference, generated streams --------------------------------------

DEFAULT_PARAMS = REPO / "bha_advisor" / "config" / "advisor_params.yaml"
MODEL_PARAMS = params_from_yaml(DEFAULT_PARAMS)


def corrupt(samples: list[Sample], rng: random.Random, ops: list[str]) -> list[Sample]:
    """Bad data of the kinds a rig sends, at random places (seeded)."""
    out = list(samples)
    n = len(out)
    if n == 0:
        return out
    t_end = max(s.stamp_ns for s in out)
    for op in ops:
        k = rng.randrange(n)
        s = out[k]
        if op == "bad_wob":
            idx = [i for i, x in enumerate(out) if isinstance(x, WobSample)]
            for i in rng.sample(idx, min(3, len(idx))):
                w = out[i]
                assert isinstance(w, WobSample)
                out[i] = dataclasses.replace(w, wob_n=rng.choice([math.nan, math.inf, -5e3, -math.inf]))
        elif op == "bad_depth":
            idx = [i for i, x in enumerate(out) if isinstance(x, WobSample)]
            if idx:
                i = rng.choice(idx)
                w = out[i]
                assert isinstance(w, WobSample)
                out[i] = dataclasses.replace(w, bit_depth_m=rng.choice([math.inf, -3.0, math.nan]))
        elif op == "implausible_depth":
            idx = [i for i, x in enumerate(out) if isinstance(x, WobSample)]
            if idx:
                i = rng.choice(idx)
                w = out[i]
                assert isinstance(w, WobSample)
                jump = rng.choice([1e12, 25e3, 5e3, 49.0, 51.0])  # too deep, a jump, about half the slack
                out[i] = dataclasses.replace(w, bit_depth_m=(w.bit_depth_m if w.bit_depth_m == w.bit_depth_m
                                                             else 1000.0) + jump)
        elif op == "implausible_md":
            idx = [i for i, x in enumerate(out) if isinstance(x, SurveySample)]
            if len(idx) > 1:
                i = rng.choice(idx[1:])
                v = out[i]
                assert isinstance(v, SurveySample)
                out[i] = dataclasses.replace(v, md_m=rng.choice([1e308, 100e3, v.md_m + 5e3]))
        elif op == "bad_force":
            idx = [i for i, x in enumerate(out) if isinstance(x, SteeringSample)]
            if idx:
                i = rng.choice(idx)
                f = out[i]
                assert isinstance(f, SteeringSample)
                out[i] = dataclasses.replace(f, force_n=math.nan) if rng.random() < 0.5 else \
                    dataclasses.replace(f, toolface_rad=math.inf)
        elif op in ("degrees", "md_backwards", "bad_azimuth"):
            idx = [i for i, x in enumerate(out) if isinstance(x, SurveySample)]
            if len(idx) > 1:
                i = rng.choice(idx[1:])
                v = out[i]
                assert isinstance(v, SurveySample)
                if op == "degrees":
                    out[i] = dataclasses.replace(v, inclination_rad=math.degrees(v.inclination_rad))
                elif op == "bad_azimuth":
                    out[i] = dataclasses.replace(v, azimuth_rad=rng.choice([400.0, 7.0, math.nan]))
                else:
                    out[i] = dataclasses.replace(v, md_m=v.md_m - rng.choice([1.0, 40.0]))
        elif op == "stale_gap":
            t0 = s.stamp_ns
            span = rng.choice([15, 60, 400]) * NS_PER_S
            kind = rng.choice([WobSample, SteeringSample, None])
            out = [x for x in out
                   if not (t0 <= x.stamp_ns < t0 + span and (kind is None or isinstance(x, kind)))]
            n = len(out)
        elif op == "out_of_order":
            for _ in range(3):
                i = rng.randrange(n)
                out[i] = dataclasses.replace(out[i], stamp_ns=max(out[i].stamp_ns - rng.choice([1, 30, 500])
                                                                  * NS_PER_S, 0))
        elif op == "poison":
            lead = rng.choice([2 * 86400, 10**6]) * NS_PER_S
            kind = type(s)
            idx = [i for i, x in enumerate(out) if isinstance(x, kind)]
            start = rng.randrange(len(idx))
            for i in idx[start:start + rng.choice([1, 3, 12])]:
                out[i] = dataclasses.replace(out[i], stamp_ns=out[i].stamp_ns + lead)
        elif op == "burst":
            base = s.stamp_ns
            out[k + 1:k + 1] = [WobSample(base + j * 20_000, 150e3 + j, math.nan) for j in range(1, 25)]
            n = len(out)
        elif op == "burst_steering":
            base = s.stamp_ns
            out[k + 1:k + 1] = [SteeringSample(base + j * 10_000, 1e3, math.nan) for j in range(1, 12)]
            n = len(out)
        elif op == "drop_steering":
            out = [x for x in out if not isinstance(x, SteeringSample)]
            n = len(out)
        elif op == "drop_surveys":
            out = [x for x in out if not isinstance(x, SurveySample)]
            n = len(out)
        elif op == "late_wob":
            first = next((x.stamp_ns for x in out if isinstance(x, SurveySample)), 0)
            out = [x for x in out if not (isinstance(x, WobSample) and x.stamp_ns < first + 300 * NS_PER_S)]
            n = len(out)
        elif op == "negative_stamp":
            out[k] = dataclasses.replace(s, stamp_ns=-5)
        elif op == "stamp_problem":
            out[k] = dataclasses.replace(s, stamp_problem="x.header.stamp.nanosec=1000000001 >= 1e9")
        elif op == "repeat":
            out[k + 1:k + 1] = [s, s, dataclasses.replace(s, stamp_ns=s.stamp_ns + 1)]
            n = len(out)
        elif op == "far_future_end":
            out.append(WobSample(t_end + 3 * 10**18 // 2, 150e3, math.nan))
            n = len(out)
        if n == 0:
            break
    return out


OPS = ["bad_wob", "bad_depth", "implausible_depth", "implausible_md",
       "bad_force", "degrees", "md_backwards", "bad_azimuth", "stale_gap",
       "out_of_order", "poison", "burst", "burst_steering", "drop_steering", "drop_surveys", "late_wob",
       "negative_stamp", "stamp_problem", "repeat", "far_future_end"]


NO_SHRINK = (Phase.explicit, Phase.reuse, Phase.generate)  # a shrink of a replay takes minutes


@st.composite
def scenarios(draw: st.DrawFn) -> tuple[dict[str, Any], SimulationSpec, list[str], int, bool]:
    overrides: dict[str, Any] = {
        "calibration.mode": draw(st.sampled_from(["off", "online"])),
        "advisor.project_survey_to_bit": draw(st.booleans()),
    }
    if draw(st.booleans()):
        overrides.update({"target.mode": "attitude", "target.md_m": draw(st.sampled_from([1050.0, 1200.0])),
                          "target.inclination_deg": 35.0, "target.azimuth_deg": 60.0})
    if draw(st.booleans()):
        overrides["target.turn_rate_deg_per_30m"] = draw(st.sampled_from([0.5, -3.0, 25.0]))
    if draw(st.booleans()):
        overrides["advisor.target_build_rate_deg_per_30m"] = draw(st.sampled_from([-2.0, 25.0]))
    toolface = draw(st.sampled_from([math.nan, math.nan, 0.4, -2.0]))
    spec = SimulationSpec(seed=draw(st.integers(0, 1000)), length_m=draw(st.sampled_from([20.0, 45.0])),
                          survey_interval_m=draw(st.sampled_from([4.0, 10.0])),
                          sample_period_s=draw(st.sampled_from([2.0, 5.0])), dropouts_s=(),
                          toolface_rad=toolface,
                          schedule=draw(st.sampled_from([SimulationSpec().schedule, (
                              (0.0, 5e3, 9e3), (0.5, 400e3, -2e3))])))
    ops = draw(st.lists(st.sampled_from(OPS), max_size=5))
    return overrides, spec, ops, draw(st.integers(0, 2**31)), draw(st.booleans())


@settings(deadline=None, max_examples=25, suppress_health_check=[HealthCheck.too_slow],
          phases=NO_SHRINK)
@given(scenarios())
def test_advise_rows_equals_reference(
        case: tuple[dict[str, Any], SimulationSpec, list[str], int, bool]) -> None:
    overrides, spec, ops, seed, sort = case
    model, st_ = build_from_params({**MODEL_PARAMS, **overrides})
    samples = corrupt(simulate(model, spec).samples, random.Random(seed), ops)
    if sort:  # the replay's order; unsorted streams exercise the order checks
        samples.sort(key=lambda s: s.stamp_ns)
    check_rows(model, st_, samples)


@settings(deadline=None, max_examples=25, suppress_health_check=[HealthCheck.too_slow],
          phases=NO_SHRINK)
@given(scenarios())
def test_advise_rows_online_equals_reference(
        case: tuple[dict[str, Any], SimulationSpec, list[str], int, bool]) -> None:
    """The calibration online (regressor rows, bit path, projection, 3D advice) against the reference."""
    overrides, spec, ops, seed, sort = case
    model, st_ = build_from_params({**MODEL_PARAMS, **overrides, "calibration.mode": "online"})
    samples = corrupt(simulate(model, spec).samples, random.Random(seed), ops)
    if sort:
        samples.sort(key=lambda s: s.stamp_ns)
    check_rows(model, st_, samples)


def test_advise_rows_clean_stream_every_variant() -> None:
    """Long clean streams in every mode, deterministic."""
    online = {"calibration.mode": "online"}
    for overrides in ({}, {"advisor.project_survey_to_bit": True}, online,
                      {"target.turn_rate_deg_per_30m": 1.0}, {"advisor.target_build_rate_deg_per_30m": 25.0},
                      {**online, "advisor.project_survey_to_bit": True},
                      {**online, "target.turn_rate_deg_per_30m": 1.0},
                      {**online, "target.turn_rate_deg_per_30m": -3.0,
                       "advisor.target_build_rate_deg_per_30m": 25.0}):
        model, st_ = build_from_params({**MODEL_PARAMS, **overrides})
        for toolface in (math.nan, 0.7):
            samples = simulate(model, SimulationSpec(length_m=150.0, toolface_rad=toolface)).samples
            out = check_rows(model, st_, samples)
            assert len(out.advisories) > 0.5 * len(samples)


def test_advise_rows_online_row_pruning(monkeypatch: pytest.MonkeyPatch) -> None:
    """The twin's regressor rows are pruned at MAX_ROWS as the advisor's are."""
    monkeypatch.setattr("bha_advisor.twin.assimilation.MAX_ROWS", 40)
    model, st_ = build_from_params({**MODEL_PARAMS, "calibration.mode": "online"})
    samples = simulate(model, SimulationSpec(length_m=60.0, survey_interval_m=30.0)).samples
    out = check_rows(model, st_, samples)
    ref = Advisor(model, st_)
    for s in samples:
        ref.on_survey(s) if isinstance(s, SurveySample) else (
            ref.on_wob(s) if isinstance(s, WobSample) else ref.on_steering(s))
    assert 0 < len(out.twin.rows) <= 40
    assert_close(out.twin.rows, ref.twin.rows)
    assert out.twin.floor_m == ref.twin.floor_m


def test_advise_rows_empty_and_single() -> None:
    model, st_ = build_from_params(MODEL_PARAMS)
    check_rows(model, st_, [])
    check_rows(model, st_, [WobSample(5, 150e3)])
    check_rows(model, st_, [SurveySample(5, 1000.0, 0.5, 1.0)])


# -- whole replays: the bundled bags -----------------------------------------------------------

BUNDLED = [
    ("synthetic.mcap", None),
    ("damaged.mcap", None),
    ("volve_f9a_12in.mcap", "volve_f9a_12in_params.yaml"),
    ("volve_f9a_8in.mcap", "volve_f9a_8in_params.yaml"),
    ("volve_f9a_12in_rt.mcap", "volve_f9a_12in_params.yaml"),
    ("volve_f9a_8in_rt.mcap", "volve_f9a_8in_params.yaml"),
    ("volve_f10_17in.mcap", "volve_f10_17in_params.yaml"),
    ("volve_f10_8in.mcap", "volve_f10_8in_params.yaml"),
]


LARGE = ("volve_f10_17in.mcap", "volve_f10_8in.mcap")  # whole: slow; their slices run in the quick loop
SLICE_SURVEYS = 4  # a slice of a bag: its samples up to its fourth survey station


@pytest.mark.parametrize("calibration", ["off", "online"])
@pytest.mark.parametrize(("bag", "params_file"), [
    pytest.param(b, p, marks=pytest.mark.slow) if b in LARGE else (b, p) for b, p in BUNDLED])
def test_bundled_bags_equal(bag: str, params_file: str | None, calibration: str, tmp_path: Path) -> None:
    params = params_from_yaml(BAGS / params_file) if params_file else dict(MODEL_PARAMS)
    params["calibration.mode"] = calibration
    summary = replay_checked(BAGS / bag, tmp_path, params)
    assert summary["advisories"] > 100
    assert ("calibration" in summary) == (calibration == "online")
    if calibration == "online":
        assert summary["hindcast_intervals"]


@pytest.mark.parametrize("calibration", ["off", "online"])
@pytest.mark.parametrize(("bag", "params_file"), [(b, p) for b, p in BUNDLED if b in LARGE])
def test_bundled_bag_slices_equal(bag: str, params_file: str, calibration: str, tmp_path: Path) -> None:
    """The whole-bag check of test_bundled_bags_equal on the first SLICE_SURVEYS stations of a
    large bag, written as a bag of its own: the same real rows, a few intervals."""
    params = {**params_from_yaml(BAGS / params_file), "calibration.mode": calibration}
    inputs, _ = read_input_columns(BAGS / bag, BagReadReport(bag))
    samples = inputs.samples()
    stations = [i for i, s in enumerate(samples) if isinstance(s, SurveySample)]
    assert len(stations) > SLICE_SURVEYS
    write_bag(tmp_path / "slice.mcap", samples[: stations[SLICE_SURVEYS - 1] + 1])
    summary = replay_checked(tmp_path / "slice.mcap", tmp_path, params)
    assert summary["advisories"] > 100
    assert ("calibration" in summary) == (calibration == "online")
    if calibration == "online":
        assert summary["hindcast_intervals"]


# -- whole replays: generated bags with bad data ------------------------------------------------

@settings(deadline=None, max_examples=8, phases=NO_SHRINK,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(case=scenarios())
def test_generated_bags_equal(case: tuple[dict[str, Any], SimulationSpec, list[str], int, bool],
                              tmp_path_factory: pytest.TempPathFactory) -> None:
    overrides, spec, ops, seed, _sort = case
    model, _ = build_from_params({**MODEL_PARAMS, **overrides})
    samples = [s for s in corrupt(simulate(model, spec).samples, random.Random(seed), ops)
               if not s.stamp_problem and 0 <= s.stamp_ns < 2**31 * NS_PER_S]  # what a bag can hold
    tmp = tmp_path_factory.mktemp("gen")
    write_bag(tmp / "gen.mcap", samples)
    replay_checked(tmp / "gen.mcap", tmp, {**MODEL_PARAMS, **overrides})


# -- the calibration start state, the fleet and the command line ---------------------------------

def test_calibration_state_start_equal(tmp_path: Path) -> None:
    """A replay started from a fitted state (``--calibration-state``) of the same assembly, both
    modes, against the reference started from that state."""
    from bha_advisor.params.calibration_state import assembly_hash, load_state
    from bha_advisor.params.table import defaults

    params = params_from_yaml(BAGS / "volve_f9a_12in_params.yaml")
    bag = BAGS / "volve_f9a_12in.mcap"
    inputs, _ = read_input_columns(bag, BagReadReport(str(bag)))
    state = tmp_path / "fit.yaml"
    model, st_ = build_from_params({**params, "calibration.mode": "online"})
    half = inputs.samples()[: len(inputs) // 2]
    fit = tmp_path / "half.mcap"
    write_bag(fit, half)
    calibrate(fit, state, params)
    start = load_state(state, assembly_hash({**defaults(), **params}))
    rest = inputs.samples()[len(inputs) // 2:]
    for mode in ("off", "online"):
        model, st_ = build_from_params({**params, "calibration.mode": mode})
        check_rows(model, st_, rest, start if mode == "online" else None)


def test_fleet_equals_single_replays(tmp_path: Path) -> None:
    bags = [BAGS / "synthetic.mcap", BAGS / "volve_f9a_8in.mcap", tmp_path / "missing.mcap"]
    res = run_fleet(bags, tmp_path / "fleet", params=lambda b: params_for_bag(b, None, DEFAULT_PARAMS))
    assert [o.ok for o in res.outcomes] == [True, True, False]
    for bag, o in zip(bags[:2], res.outcomes[:2], strict=True):
        one = tmp_path / "one" / bag.stem
        replay(bag, one, params_from_yaml(params_for_bag(bag, None, DEFAULT_PARAMS)), progress=False)
        fleet_bag = tmp_path / "fleet" / bag.stem / "advisories.mcap"
        assert (one / "advisories.mcap").read_bytes() == fleet_bag.read_bytes()
        assert o.summary is not None and o.summary["advisories"] > 100


def test_cli_has_no_engine_option(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["replay", str(BAGS / "synthetic.mcap"), "--out", str(tmp_path / "a"), "--json"]) == 0
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        cli.main(["replay", str(BAGS / "synthetic.mcap"), "--out", str(tmp_path / "x"), "--engine", "batch"])
    assert exc.value.code == 2
    assert "--engine" in capsys.readouterr().err


# -- edges of the admission rules, deterministic ---------------------------------------------

def _steady(n: int, period_ns: int, t0: int = 10 * NS_PER_S) -> list[Sample]:
    """A survey, then WOB and steering alternating every ``period_ns``."""
    out: list[Sample] = [SurveySample(t0, 1000.0, 0.6, 1.0)]
    for k in range(n):
        t = t0 + (k + 1) * period_ns
        out.append(WobSample(t, 150e3 + 10.0 * (k % 7), 1000.0 + 0.01 * k) if k % 2 == 0
                   else SteeringSample(t, 2e3 + (k % 5), math.nan))
    return out


@pytest.mark.parametrize("spacing_ns", [100_000_000, 100_000_000 + 1, 99_999_999, 250_000_000])
def test_rate_window_edges(spacing_ns: int) -> None:
    """Six stamps of one input exactly RATE_WINDOW_NS apart, and one ns either side; a low rate limit."""
    model, st_ = build_from_params({**MODEL_PARAMS, "advisor.max_input_rate_hz": 4.0})
    check_rows(model, st_, _steady(400, spacing_ns))
    model, st_ = build_from_params(MODEL_PARAMS)
    check_rows(model, st_, _steady(400, spacing_ns))


@pytest.mark.parametrize("gap_s", [10.0, 10.000000001, 9.999999999, 86400.0, 86400.000000001])
def test_stale_and_lead_edges(gap_s: float) -> None:
    """A gap of exactly the staleness limit (10 s) or the stamp lead (86400 s), and 1 ns around."""
    model, st_ = build_from_params(MODEL_PARAMS)
    samples = _steady(300, 2 * NS_PER_S)
    gap = round(gap_s * NS_PER_S)
    cut = 150
    samples = samples[:cut] + [dataclasses.replace(s, stamp_ns=s.stamp_ns + gap) for s in samples[cut:]]
    check_rows(model, st_, samples)
    # only the steering lags: it goes stale while WOB goes on
    lagged = [s for s in samples if not (isinstance(s, SteeringSample) and cut < samples.index(s) < cut + 40)]
    check_rows(model, st_, lagged)


def test_resync_note_recency_edge() -> None:
    """Poisoned stamps on WOB until a resync, then WOB samples up to and past the note's limit."""
    model, st_ = build_from_params(MODEL_PARAMS)
    base = _steady(200, NS_PER_S)
    poison = [WobSample(base[-1].stamp_ns + 10**6 * NS_PER_S + k, 150e3, math.nan) for k in range(12)]
    after = [WobSample(base[-1].stamp_ns + 10**6 * NS_PER_S + 11 + k * NS_PER_S // 2, 150e3 + k, math.nan)
             for k in range(60)]
    after += [SteeringSample(after[-1].stamp_ns + 1, 1e3, math.nan)]
    check_rows(model, st_, base + poison + after)
    check_rows(model, st_, base + poison[:5] + base[-50:] + after)


def test_solve_point_columns_equal_the_scalar_predict() -> None:
    """The prediction's fields, flags and point reasons from columns against the scalar predict,
    over WOB from 0 to past buckling, forces beyond the actuator, inclinations 0..pi (both
    formulations and upper conditions, and a model with bit offsets): within REL_TOL."""
    rng = np.random.default_rng(5)
    for overrides in ({}, {"model.formulation": "thesis"}, {"model.upper": "free"},
                      {"bit.g0_n_m": 300.0, "bit.g2_n": -800.0}):
        model, _ = build_from_params({**MODEL_PARAMS, **overrides})
        n = 3000
        wob = np.concatenate([[0.0, model.bit.g1_n, 1e7], rng.uniform(0.0, 2e6, n)])
        force = np.concatenate([[0.0, -1e4, 7.5e3], rng.uniform(-2e4, 2e4, n)])
        inc = np.concatenate([[0.0, math.pi, 1e-9], rng.uniform(0.0, math.pi, n)])
        phi = force / model.w_ell_n
        sol = model.solve_point(wob, phi, np.sin(inc))
        tilt = np.abs(sol.beta)
        flags, dynamic = model.point_flags(sol.pi, sol.pi_c, tilt, force, phi)
        assert int(np.count_nonzero(dynamic)) > 100
        for k in range(wob.size):
            ref = model.predict(float(wob[k]), float(force[k]), float(inc[k]))
            got = np.array([sol.curvature_per_m[k], sol.curvature_per_newton_force[k], -sol.beta[k], phi[k]])
            want = np.array([ref.curvature_per_m, ref.curvature_per_newton_force, ref.bit_tilt_rad,
                             ref.dimensionless.phi])
            assert floats_close(got, want).all(), k
            assert int(flags[k]) == int(ref.flags), k
            reasons = model.point_reasons(float(wob[k]), float(sol.pi[k]), float(sol.pi_c[k]), float(tilt[k]),
                                          float(force[k]), float(phi[k]))
            assert (*model._static_reasons, *reasons) == ref.reasons, k


# -- the plan inside the advisor: the node's advisor and the replay agree ---------------------

PLANNED = [
    ("synthetic.mcap", None, "synthetic_plan.csv"),
    ("volve_f9a_12in.mcap", "volve_f9a_12in_params.yaml", "volve_f9a_plan_reconstructed.xml"),
    ("volve_f10_17in.mcap", "volve_f10_17in_params.yaml", "volve_f10_plan_reconstructed.xml"),
]


@pytest.mark.parametrize(("bag", "params_file", "plan_file"), PLANNED)
def test_bundled_bags_with_a_plan_equal(bag: str, params_file: str | None, plan_file: str,
                                        tmp_path: Path) -> None:
    """With advisor.plan_file the replay's advisories (file included) equal the node's advisor's,
    and the plan is their target wherever the projected bit is on the plan's md range."""
    params = params_from_yaml(BAGS / params_file) if params_file else dict(MODEL_PARAMS)
    params["calibration.mode"] = "online"
    params["advisor.plan_file"] = str(BAGS / plan_file)
    model, settings_ = build_from_params(params)
    settings_ = dataclasses.replace(settings_, plan=read_plan(BAGS / plan_file))
    inputs, _ = read_input_columns(BAGS / bag, BagReadReport(str(BAGS / bag)))
    rows = check_rows(model, settings_, inputs.samples())
    cols = rows.advisories
    on_plan = np.array([s == "plan" for s in cols.strings["target_source"]])
    assert on_plan.sum() > 0.5 * len(cols)
    assert np.isfinite(cols.numbers["plan_arc_dls_deg_per_30m"][on_plan]).all()
    error = cols.numbers["status"] == 2  # no advice: the line says why
    assert all(a.startswith("plan ") for a, p, e in zip(cols.strings["advice"], on_plan, error, strict=True)
               if p and not e)
    replay(BAGS / bag, tmp_path / "replay", params, progress=False)
    times, written = decoded_columns(tmp_path / "replay" / "advisories.mcap")
    assert times == cols.stamp_ns.tolist()
    for name in written[0]:
        col = np.array([w[name] for w in written])
        assert np.array_equal(col, cols.numbers[name], equal_nan=col.dtype.kind == "f"), name
