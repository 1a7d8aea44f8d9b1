"""The batch replay equals the per-message one: same advisories.mcap bytes, summary and state.

Two levels. ``advise_batch`` against the reference (every sample through ``Advisor`` and the
``ChangeGate``, the advisories turned into columns the same way), bit for bit on every
column, for generated sample streams with bad data in any order (hypothesis). And the whole
replay, ``--engine batch`` against ``--engine message``: every message of advisories.mcap
(topic, log time, CDR bytes, in order), summary.json (all but ``elapsed_s``) and the state
file, for every bundled bag with the calibration off and online, and for generated bags.
"""

from __future__ import annotations

import dataclasses
import json
import math
import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from bha_advisor import cli
from bha_advisor.bag.bags import BagReadReport, BagWriter
from bha_advisor.jobs.batch import read_columns
from bha_advisor.jobs.fleet import params_for_bag, run_fleet
from bha_advisor.jobs.replay import calibrate, replay
from bha_advisor.model.dimensional import StationaryModel, dynamic_reasons, predict_arrays, static_reasons
from bha_advisor.msgs.messages import INPUT_TOPICS, advisory_fields, sample_to_dict
from bha_advisor.params.table import build_from_params, params_from_yaml
from bha_advisor.twin.advisor import Advisor, SteeringSample, SurveySample, WobSample
from bha_advisor.twin.batch import ADVISORY_FLOAT, BatchResult, _Block, advise_batch
from bha_advisor.twin.columns import (
    ADVISORY_BOOL,
    ADVISORY_STAMPS,
    ADVISORY_STRINGS,
    ADVISORY_UINT8,
    ADVISORY_UINT32,
    AdvisoryColumns,
    InputColumns,
)
from bha_advisor.twin.publish import ChangeGate
from bha_advisor.twin.settings import AdvisorSettings
from bha_advisor.twin.simulate import SimulationSpec, simulate
from bha_advisor.units import NS_PER_S

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
Sample = WobSample | SteeringSample | SurveySample


# -- helpers ------------------------------------------------------------------------------------

def reference_columns(model: StationaryModel, settings_: AdvisorSettings, samples: list[Sample],
                      calibration: Any = None) -> tuple[AdvisoryColumns, np.ndarray, Advisor]:
    """The per-message reference: every sample through Advisor and the ChangeGate, as columns."""
    advisor = Advisor(model, settings_, calibration)
    gate = ChangeGate()
    block = _Block()
    for s in samples:
        if isinstance(s, WobSample):
            adv = advisor.on_wob(s)
        elif isinstance(s, SteeringSample):
            adv = advisor.on_steering(s)
        else:
            adv = advisor.on_survey(s)
        if gate.changed(adv):
            block.add(adv)
    cols, has_pred = block.columns()
    return cols, has_pred, advisor


def assert_columns_equal(a: AdvisoryColumns, b: AdvisoryColumns) -> None:
    """Every column equal, floats bit for bit (NaN payloads and signed zeros included)."""
    assert len(a) == len(b)
    assert a.stamp_ns.tolist() == b.stamp_ns.tolist()
    assert set(a.numbers) == set(b.numbers)
    for name, col in a.numbers.items():
        other = b.numbers[name]
        assert col.dtype == other.dtype, name
        if col.tobytes() != other.tobytes():
            k = next(i for i in range(len(col)) if col[i:i + 1].tobytes() != other[i:i + 1].tobytes())
            raise AssertionError(f"{name} differs first at advisory {k}: {col[k]!r} vs {other[k]!r}; "
                                 f"reasons {a.reasons[k]} / {b.reasons[k]}")
    assert a.strings == b.strings
    assert a.reasons == b.reasons


def check_batch(model: StationaryModel, settings_: AdvisorSettings, samples: list[Sample],
                calibration: Any = None) -> BatchResult:
    ref, ref_pred, advisor = reference_columns(model, settings_, samples, calibration)
    out = advise_batch(model, settings_, InputColumns.from_samples(samples), calibration)
    assert_columns_equal(out.advisories, ref)
    assert out.has_prediction.tolist() == ref_pred.tolist()
    assert out.counters == advisor.counters
    assert out.resyncs == advisor.resyncs
    assert _states_equal(out.twin.state, advisor.twin.state)
    assert repr(out.twin.hindcasts) == repr(advisor.twin.hindcasts)  # exact, NaN included
    assert out.rows_clean + out.rows_reference == len(samples)
    return out


def _states_equal(a: Any, b: Any) -> bool:
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            if x.tobytes() != y.tobytes():
                return False
        elif repr(x) != repr(y):  # exact for floats (NaN included), stations and tuples
            return False
    return True


def bag_messages(path: Path) -> list[tuple[str, int, bytes]]:
    with open(path, "rb") as fh:
        return [(c.topic, m.log_time, m.data) for _s, c, m in make_reader(fh).iter_messages()]


def replay_both(bag: Path, tmp: Path, params: dict[str, Any] | None) -> dict[str, Any]:
    """Replay with both engines; assert the outputs equal; return the batch summary."""
    outs = {}
    for engine in ("message", "batch"):
        out = tmp / engine
        state = tmp / f"{engine}_state.yaml"
        replay(bag, out, params, progress=False, engine=engine, state_out=state)
        summary = json.loads((out / "summary.json").read_text())
        summary.pop("elapsed_s")
        outs[engine] = (bag_messages(out / "advisories.mcap"), summary, state.read_text(),
                        (out / "summary.txt").read_text())
    msg, bat = outs["message"], outs["batch"]
    assert len(bat[0]) == len(msg[0])
    for k, (x, y) in enumerate(zip(msg[0], bat[0], strict=True)):
        assert x == y, f"advisory {k} differs (log time {x[1]} / {y[1]})"
    assert bat[1] == msg[1]
    assert list(bat[1]) == list(msg[1])  # the same keys in the same order
    assert json.dumps(bat[1]) == json.dumps(msg[1])  # and the same nested order and numbers
    assert bat[2] == msg[2]
    assert bat[3] == msg[3]
    return bat[1]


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


# -- advise_batch against the reference, generated streams --------------------------------------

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
def test_advise_batch_equals_reference(
        case: tuple[dict[str, Any], SimulationSpec, list[str], int, bool]) -> None:
    overrides, spec, ops, seed, sort = case
    model, st_ = build_from_params({**MODEL_PARAMS, **overrides})
    samples = corrupt(simulate(model, spec).samples, random.Random(seed), ops)
    if sort:  # the replay's order; unsorted streams exercise the order checks
        samples.sort(key=lambda s: s.stamp_ns)
    check_batch(model, st_, samples)


@settings(deadline=None, max_examples=25, suppress_health_check=[HealthCheck.too_slow],
          phases=NO_SHRINK)
@given(scenarios())
def test_advise_batch_online_equals_reference(
        case: tuple[dict[str, Any], SimulationSpec, list[str], int, bool]) -> None:
    """The online clean-run path (its rows, bit path, projection, 3D advice) against the reference."""
    overrides, spec, ops, seed, sort = case
    model, st_ = build_from_params({**MODEL_PARAMS, **overrides, "calibration.mode": "online"})
    samples = corrupt(simulate(model, spec).samples, random.Random(seed), ops)
    if sort:
        samples.sort(key=lambda s: s.stamp_ns)
    check_batch(model, st_, samples)


def test_advise_batch_clean_stream_every_variant() -> None:
    """Long clean streams (the fast path's case) in every mode, deterministic."""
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
            out = check_batch(model, st_, samples)
            # the clean-run path carries almost every row, calibration off and online
            assert out.rows_clean > 0.95 * len(samples), (overrides, out.rows_clean)


def test_advise_batch_online_row_pruning(monkeypatch: pytest.MonkeyPatch) -> None:
    """The rows a clean online run adds are pruned at MAX_ROWS as add_row prunes them."""
    monkeypatch.setattr("bha_advisor.twin.assimilation.MAX_ROWS", 40)
    model, st_ = build_from_params({**MODEL_PARAMS, "calibration.mode": "online"})
    samples = simulate(model, SimulationSpec(length_m=60.0, survey_interval_m=30.0)).samples
    out = check_batch(model, st_, samples)
    assert out.rows_clean > 0.9 * len(samples)
    ref = Advisor(model, st_)
    for s in samples:
        ref.on_survey(s) if isinstance(s, SurveySample) else (
            ref.on_wob(s) if isinstance(s, WobSample) else ref.on_steering(s))
    assert 0 < len(out.twin.rows) <= 40
    assert out.twin.rows == ref.twin.rows
    assert out.twin.floor_m == ref.twin.floor_m


def test_advise_batch_empty_and_single() -> None:
    model, st_ = build_from_params(MODEL_PARAMS)
    check_batch(model, st_, [])
    check_batch(model, st_, [WobSample(5, 150e3)])
    check_batch(model, st_, [SurveySample(5, 1000.0, 0.5, 1.0)])


# -- whole replays: the bundled bags -----------------------------------------------------------

BUNDLED = [
    ("synthetic.mcap", None),
    ("damaged.mcap", None),
    ("volve_f9a_12in.mcap", "volve_f9a_12in_params.yaml"),
    ("volve_f9a_8in.mcap", "volve_f9a_8in_params.yaml"),
]


@pytest.mark.parametrize("calibration", ["off", "online"])
@pytest.mark.parametrize(("bag", "params_file"), BUNDLED)
def test_bundled_bags_equal(bag: str, params_file: str | None, calibration: str, tmp_path: Path) -> None:
    params = params_from_yaml(BAGS / params_file) if params_file else dict(MODEL_PARAMS)
    params["calibration.mode"] = calibration
    summary = replay_both(BAGS / bag, tmp_path, params)
    assert summary["advisories"] > 100
    assert ("calibration" in summary) == (calibration == "online")
    if calibration == "online":
        assert summary["hindcast_intervals"]


@pytest.mark.parametrize(("bag", "params_file", "share"), [
    ("synthetic.mcap", None, 0.95), ("damaged.mcap", None, 0.95),
    ("volve_f9a_12in.mcap", "volve_f9a_12in_params.yaml", 0.95),
    ("volve_f9a_8in.mcap", "volve_f9a_8in_params.yaml", 0.95)])
def test_bundled_bags_online_clean_path(bag: str, params_file: str | None, share: float) -> None:
    """With the calibration online the clean-run path carries most rows, equal to the reference.

    (Measured when this was written: 0.997 of the rows of the synthetic and the damaged bag,
    0.999 of both Volve bags; the rest are surveys, bad samples and the rows just after them,
    which the reference takes.)
    """
    params = params_from_yaml(BAGS / params_file) if params_file else dict(MODEL_PARAMS)
    params["calibration.mode"] = "online"
    model, st_ = build_from_params(params)
    cols, _ = read_columns(BAGS / bag, BagReadReport(str(BAGS / bag)))
    out = check_batch(model, st_, list(cols.samples()))
    assert out.rows_clean > share * len(cols), (out.rows_clean, len(cols))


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
    replay_both(tmp / "gen.mcap", tmp, {**MODEL_PARAMS, **overrides})


# -- the calibration start state, the fleet and the command line ---------------------------------

def test_calibration_state_start_equal(tmp_path: Path) -> None:
    """A replay started from a fitted state (``--calibration-state``), both modes, both engines."""
    params = params_from_yaml(BAGS / "volve_f9a_8in_params.yaml")
    state = tmp_path / "fit.yaml"
    calibrate(BAGS / "volve_f9a_12in.mcap", state, params_from_yaml(BAGS / "volve_f9a_12in_params.yaml"))
    for mode in ("off", "online"):
        outs = {}
        for engine in ("message", "batch"):
            out = tmp_path / f"{mode}-{engine}"
            replay(BAGS / "volve_f9a_8in.mcap", out, {**params, "calibration.mode": mode}, progress=False,
                   engine=engine, calibration_state=state, state_out=out.with_suffix(".yaml"))
            summary = json.loads((out / "summary.json").read_text())
            summary.pop("elapsed_s")
            outs[engine] = (bag_messages(out / "advisories.mcap"), summary,
                            out.with_suffix(".yaml").read_text())
        assert outs["batch"] == outs["message"]


def test_fleet_engines_equal(tmp_path: Path) -> None:
    bags = [BAGS / "synthetic.mcap", BAGS / "volve_f9a_8in.mcap", tmp_path / "missing.mcap"]
    tables = {}
    for engine in ("message", "batch"):
        res = run_fleet(bags, tmp_path / engine, params=lambda b: params_for_bag(b, None, DEFAULT_PARAMS),
                        replay_engine=engine)
        assert [o.ok for o in res.outcomes] == [True, True, False]
        for o in res.outcomes[:2]:
            assert o.summary is not None
            o.summary.pop("elapsed_s")
        tables[engine] = [o.summary for o in res.outcomes]
        for stem in ("synthetic", "volve_f9a_8in"):
            tables[engine].append(bag_messages(tmp_path / engine / stem / "advisories.mcap"))
    assert tables["batch"] == tables["message"]


def test_cli_engine_option(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for engine in ("message", "batch"):
        assert cli.main(["replay", str(BAGS / "synthetic.mcap"), "--out", str(tmp_path / engine),
                         "--engine", engine, "--json"]) == 0
    assert bag_messages(tmp_path / "batch" / "advisories.mcap") == bag_messages(
        tmp_path / "message" / "advisories.mcap")
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        cli.main(["replay", str(BAGS / "synthetic.mcap"), "--out", str(tmp_path / "x"), "--engine", "fast"])
    assert exc.value.code == 2
    assert "--engine" in capsys.readouterr().err
    with pytest.raises(ValueError, match="engine='fast'"):
        replay(BAGS / "synthetic.mcap", tmp_path / "y", {}, engine="fast")


# -- edges of the clean-run conditions, deterministic ---------------------------------------------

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
    check_batch(model, st_, _steady(400, spacing_ns))
    model, st_ = build_from_params(MODEL_PARAMS)
    out = check_batch(model, st_, _steady(400, spacing_ns))
    assert out.rows_clean > 300  # the clean-run path, from the first steering command on


@pytest.mark.parametrize("gap_s", [10.0, 10.000000001, 9.999999999, 86400.0, 86400.000000001])
def test_stale_and_lead_edges(gap_s: float) -> None:
    """A gap of exactly the staleness limit (10 s) or the stamp lead (86400 s), and 1 ns around."""
    model, st_ = build_from_params(MODEL_PARAMS)
    samples = _steady(300, 2 * NS_PER_S)
    gap = round(gap_s * NS_PER_S)
    cut = 150
    samples = samples[:cut] + [dataclasses.replace(s, stamp_ns=s.stamp_ns + gap) for s in samples[cut:]]
    check_batch(model, st_, samples)
    # only the steering lags: it goes stale while WOB goes on
    lagged = [s for s in samples if not (isinstance(s, SteeringSample) and cut < samples.index(s) < cut + 40)]
    check_batch(model, st_, lagged)


def test_resync_note_recency_edge() -> None:
    """Poisoned stamps on WOB until a resync, then WOB samples up to and past the note's limit."""
    model, st_ = build_from_params(MODEL_PARAMS)
    base = _steady(200, NS_PER_S)
    poison = [WobSample(base[-1].stamp_ns + 10**6 * NS_PER_S + k, 150e3, math.nan) for k in range(12)]
    after = [WobSample(base[-1].stamp_ns + 10**6 * NS_PER_S + 11 + k * NS_PER_S // 2, 150e3 + k, math.nan)
             for k in range(60)]
    after += [SteeringSample(after[-1].stamp_ns + 1, 1e3, math.nan)]
    check_batch(model, st_, base + poison + after)
    check_batch(model, st_, base + poison[:5] + base[-50:] + after)


def test_predict_arrays_equal_the_scalar_predict() -> None:
    """Every field and reason of the vectorised planar predict against the scalar one, bit for bit,
    over WOB from 0 to past buckling, forces beyond the actuator, inclinations 0..pi (both
    formulations and upper conditions, and a model with bit offsets)."""
    rng = np.random.default_rng(5)
    for overrides in ({}, {"model.formulation": "thesis"}, {"model.upper": "free"},
                      {"bit.g0_n_m": 300.0, "bit.g2_n": -800.0}):
        model, _ = build_from_params({**MODEL_PARAMS, **overrides})
        n = 3000
        wob = np.concatenate([[0.0, model.bit.g1_n, 1e7], rng.uniform(0.0, 2e6, n)])
        force = np.concatenate([[0.0, -1e4, 7.5e3], rng.uniform(-2e4, 2e4, n)])
        inc = np.concatenate([[0.0, math.pi, 1e-9], rng.uniform(0.0, math.pi, n)])
        p = predict_arrays(model, wob, force, inc)
        rows = np.flatnonzero(p.dynamic)
        assert rows.size > 100
        dyn = dict(zip(rows.tolist(), dynamic_reasons(model, p, wob, force, rows), strict=True))
        for k in range(wob.size):
            ref = model.predict(float(wob[k]), float(force[k]), float(inc[k]))
            got = (p.curvature_per_m[k], p.build_rate_deg_per_30m[k], p.build_rate_deg_per_100ft[k],
                   p.dls_deg_per_30m[k], p.dls_deg_per_100ft[k], p.bit_tilt_rad[k],
                   p.penetration_inclination_rad[k], p.overgauge[k], p.curvature_per_newton_force[k],
                   p.phi[k])
            want = (ref.curvature_per_m, ref.build_rate_deg_per_30m, ref.build_rate_deg_per_100ft,
                    ref.dls_deg_per_30m, ref.dls_deg_per_100ft, ref.bit_tilt_rad,
                    ref.penetration_inclination_rad, ref.overgauge, ref.curvature_per_newton_force,
                    ref.dimensionless.phi)
            assert np.array(got).tobytes() == np.array(want).tobytes(), k
            assert int(p.region[k]) == ref.region and int(p.flags[k]) == int(ref.flags), k
            assert dyn.get(k, static_reasons(model)) == ref.reasons, k
