"""The twin assimilates MWD continuous inclination: against a synthetic truth it was not given,
the hindcast kept survey to survey, the replay both ways, and every bad reading named.

The truth is tests' own: the simulator's well (twin/simulate.py) read by a continuous sensor
at the bit every metre with Gaussian noise of a known sigma; the twin sees the noisy readings,
never the truth.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_batch_replay import check_rows, write_bag

from bha_advisor.bag.bags import BagReadReport
from bha_advisor.bag.bulk import read_input_columns
from bha_advisor.jobs.replay import load_inputs, replay
from bha_advisor.params.table import build_from_params, params_from_yaml
from bha_advisor.twin.advisor import Advisor, AdvisoryFlag, SurveySample, WobSample
from bha_advisor.twin.columns import InputColumns
from bha_advisor.twin.rows import advise_rows
from bha_advisor.twin.samples_continuous import (
    CONTINUOUS_RESYNC_AFTER,
    LEFT_BACK,
    LEFT_DENSE,
    LEFT_JUMP,
    LEFT_ORDER,
    LEFT_SPIKE,
    LEFT_VALUE,
    RESYNC,
    USED,
    ContinuousInclinationSample,
)
from bha_advisor.twin.simulate import SimulationSpec, simulate
from bha_advisor.units import DEG_PER_RAD, NS_PER_S, RAD_PER_DEG

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
ONLINE = {"calibration.mode": "online", "calibration.estimator": "adaptive",
          "advisor.project_survey_to_bit": True}
READ_SIGMA_DEG = 0.1  # the synthetic sensor's noise (the twin is told it)
TOLD = {"continuous.inclination_sigma_deg": READ_SIGMA_DEG, "continuous.azimuth_sigma_deg": READ_SIGMA_DEG}
FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

Sample = Any


def with_readings(spec: SimulationSpec, every: int, sigma_deg: float, seed: int = 3,
                  params: dict[str, Any] | None = None) -> tuple[Any, list[Sample], list[dict[str, float]]]:
    """The simulator's samples with a continuous reading at the bit every ``every`` truth
    samples (true inclination and azimuth plus noise), 3 ms after that sample's WOB."""
    model, _ = build_from_params({**ONLINE, **(params or {})})
    sim = simulate(model, spec)
    rng = np.random.default_rng(seed)
    readings = [ContinuousInclinationSample(
        int(t["stamp_ns"]) + 3_000_000, float(t["md_m"]),
        float(t["inclination_deg"] + rng.normal(0.0, sigma_deg)) * RAD_PER_DEG,
        float((t["azimuth_deg"] + rng.normal(0.0, sigma_deg) / math.sin(t["inclination_deg"] * RAD_PER_DEG))
              % 360.0) * RAD_PER_DEG)
        for t in sim.truth[::every] if not t["dropout"]]
    samples = sorted([*sim.samples, *readings], key=lambda s: s.stamp_ns)
    return model, samples, sim.truth


def run(samples: list[Sample], params: dict[str, Any]) -> Any:
    model, settings_ = build_from_params({**ONLINE, **params})
    return advise_rows(model, settings_, InputColumns.from_samples(samples))


# -- against a truth ------------------------------------------------------------------------------

WALKING = SimulationSpec(length_m=300.0, survey_interval_m=30.0, sample_period_s=10.0, dropouts_s=(),
                         build_bias_deg_per_30m=1.0, bias_walk_deg_per_30m_per_sqrt_m=0.15, seed=11)


def bit_errors_deg(result: Any, truth: list[dict[str, float]]) -> np.ndarray:
    """Projected inclination at the bit minus the truth at that md, over the published advisories."""
    cols = result.advisories
    md = cols.numbers["projected_md_at_bit_m"]
    inc = cols.numbers["projected_inclination_at_bit_rad"] * DEG_PER_RAD
    t_md = np.array([t["md_m"] for t in truth])
    t_inc = np.array([t["inclination_deg"] for t in truth])
    ok = np.isfinite(md) & np.isfinite(inc) & (md >= t_md[0] + 60.0)
    return inc[ok] - np.interp(md[ok], t_md, t_inc)


def test_continuous_readings_bring_the_bit_projection_closer_to_a_walking_truth() -> None:
    """A build bias that walks (0.15 deg/30 m per sqrt(m)): between surveys 30 m apart the bit
    projection from the survey alone lags; readings every metre with sigma 0.1 deg pull it in."""
    _, samples, truth = with_readings(WALKING, every=6, sigma_deg=READ_SIGMA_DEG)
    params = {**TOLD, "continuous.interval_m": 5.0}
    on = run(samples, params)
    off = run(samples, {**params, "continuous.mode": "off"})
    e_on, e_off = bit_errors_deg(on, truth), bit_errors_deg(off, truth)
    assert e_on.size > 100 and e_off.size > 100
    rms_on, rms_off = float(np.sqrt(np.mean(e_on**2))), float(np.sqrt(np.mean(e_off**2)))
    assert on.twin.continuous_updates > 40 and off.twin.continuous_updates == 0
    assert rms_on < 0.75 * rms_off, (rms_on, rms_off)
    # the normalised innovations of the readings are of order one when told the true noise
    z = on.twin.continuous_block()["innovation_z_rms"]
    assert 0.5 < z < 2.0, z


def test_a_steady_build_bias_is_recovered_within_3_sigma_from_readings_alone() -> None:
    """Two surveys (anchor and one interval) and readings every metre: the build bias the
    truth has (1.5 deg/30 m, no walk) is found within 3 sigma, and tighter than the survey alone."""
    spec = SimulationSpec(length_m=120.0, survey_interval_m=200.0, sample_period_s=10.0, dropouts_s=(),
                          build_bias_deg_per_30m=1.5, seed=5)
    _, samples, _ = with_readings(spec, every=6, sigma_deg=READ_SIGMA_DEG)
    params = {**TOLD, "calibration.estimator": "fixed",
              "calibration.process_bias_deg_per_30m_per_sqrt_m": 0.001}
    twin = run(samples, params).twin
    values, sigmas = twin.state.values(), twin.state.sigmas()
    assert twin.continuous_updates >= 8 and twin.state.updates == 0  # one survey: no survey interval
    assert abs(values[2] - 1.5) <= 3.0 * sigmas[2], (values[2], sigmas[2])
    assert sigmas[2] < 0.5


def test_the_hindcast_stays_survey_to_survey() -> None:
    """The same survey intervals with and without the readings; with continuous.mode off the
    hindcast is the one of the stream without readings, exactly."""
    _, samples, _ = with_readings(WALKING, every=6, sigma_deg=READ_SIGMA_DEG)
    bare = [s for s in samples if not isinstance(s, ContinuousInclinationSample)]
    on = run(samples, {}).twin
    off = run(samples, {"continuous.mode": "off"}).twin
    none = run(bare, {}).twin
    spans = [(h.md_from_m, h.md_to_m) for h in none.hindcasts]
    assert len(spans) >= 8
    assert [(h.md_from_m, h.md_to_m) for h in on.hindcasts] == spans
    assert [h.to_json() for h in off.hindcasts] == [h.to_json() for h in none.hindcasts]
    assert [h.to_json() for h in on.hindcasts] != [h.to_json() for h in none.hindcasts]


def test_the_node_path_equals_the_replay_path_with_readings_and_bad_ones() -> None:
    """advise_rows (the replay) against the node's Advisor fed one sample at a time, with good
    readings, spikes, NaN, out-of-order stamps and a 1 kHz burst among them."""
    spec = SimulationSpec(length_m=90.0, survey_interval_m=10.0, sample_period_s=5.0, dropouts_s=())
    model, samples, _ = with_readings(spec, every=3, sigma_deg=0.2)
    readings = [i for i, s in enumerate(samples) if isinstance(s, ContinuousInclinationSample)]
    bad = list(samples)
    for n, i in enumerate(readings[5::7]):
        r = bad[i]
        bad[i] = [dataclasses.replace(r, inclination_rad=r.inclination_rad + 30.0 * RAD_PER_DEG),
                  dataclasses.replace(r, inclination_rad=math.nan), dataclasses.replace(r, md_m=math.inf),
                  dataclasses.replace(r, stamp_ns=r.stamp_ns - 400 * NS_PER_S),
                  dataclasses.replace(r, azimuth_rad=1e9)][n % 5]
    at = readings[len(readings) // 2]
    r0 = bad[at]
    burst = [dataclasses.replace(r0, stamp_ns=r0.stamp_ns + k * 1_000_000, md_m=r0.md_m + k * 1e-5)
             for k in range(1, 400)]  # 1 kHz, the sensor barely moving
    bad[at + 1:at + 1] = burst
    bad.sort(key=lambda s: s.stamp_ns)
    for params in ({**ONLINE, "continuous.interval_m": 2.0}, {**ONLINE, "calibration.estimator": "fixed"},
                   {"calibration.mode": "off"}):
        m, st_ = build_from_params(params)
        out = check_rows(m, st_, bad)
        assert all(math.isfinite(v) for v in out.twin.state.mean)
    assert model is not None


BAD_READINGS = ("spike", "nan", "inf_md", "older", "azimuth", "burst", "jump", "negative", "drop_wob")


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 1000), st.sampled_from([1, 3]), st.lists(st.sampled_from(BAD_READINGS), max_size=6),
       st.sampled_from([1.0, 4.0]), st.booleans(), st.randoms(use_true_random=False))
def test_the_replay_path_equals_the_node_path_for_any_stream_of_readings(
        seed: int, every: int, ops: list[str], interval_m: float, fixed: bool, rnd: Any) -> None:
    spec = SimulationSpec(length_m=30.0, survey_interval_m=10.0, sample_period_s=5.0, dropouts_s=(),
                          seed=seed)
    _, samples, _ = with_readings(spec, every=every, sigma_deg=0.2, seed=seed)
    out = list(samples)
    idx = [i for i, x in enumerate(out) if isinstance(x, ContinuousInclinationSample)]
    for op in ops:
        i = rnd.choice(idx)
        r = out[i]
        if op == "drop_wob":
            gap = (r.stamp_ns, r.stamp_ns + 60 * NS_PER_S)
            out = [x for x in out if not (isinstance(x, WobSample) and gap[0] < x.stamp_ns < gap[1])]
            idx = [i for i, x in enumerate(out) if isinstance(x, ContinuousInclinationSample)]
            continue
        out[i] = {"spike": dataclasses.replace(r, inclination_rad=r.inclination_rad + 30.0 * RAD_PER_DEG),
                  "nan": dataclasses.replace(r, inclination_rad=math.nan),
                  "inf_md": dataclasses.replace(r, md_m=math.inf),
                  "older": dataclasses.replace(r, stamp_ns=max(r.stamp_ns - 100 * NS_PER_S, 0)),
                  "azimuth": dataclasses.replace(r, azimuth_rad=rnd.choice([1e9, -1.0, math.nan])),
                  "jump": dataclasses.replace(r, md_m=r.md_m + 5e3),
                  "negative": dataclasses.replace(r, stamp_ns=-7),
                  "burst": r}[op]
        if op == "burst":
            out[i + 1:i + 1] = [dataclasses.replace(r, stamp_ns=r.stamp_ns + k * 1_000_000,
                                                    md_m=r.md_m + k * 1e-3) for k in range(1, 150)]
            idx = [i for i, x in enumerate(out) if isinstance(x, ContinuousInclinationSample)]
    out.sort(key=lambda x: x.stamp_ns)
    params = {**ONLINE, "continuous.interval_m": interval_m,
              **({"calibration.estimator": "fixed"} if fixed else {})}
    m, st_ = build_from_params(params)
    result = check_rows(m, st_, out)
    assert np.isfinite(result.twin.state.mean).all() and np.isfinite(result.twin.state.covariance).all()


# -- bad input --------------------------------------------------------------------------------------

def fed_advisor(params: dict[str, Any] | None = None) -> Advisor:
    """An online advisor with WOB along 1000-1100 m and one survey at 1000 m (30 deg)."""
    model, settings_ = build_from_params({**ONLINE, **(params or {})})
    adv = Advisor(model, settings_)
    adv.on_wob(WobSample(1 * NS_PER_S, 150e3, 1000.0))
    adv.on_survey(SurveySample(2 * NS_PER_S, 1000.0, 30.0 * RAD_PER_DEG, 1.0))
    for k in range(1, 101):
        adv.on_wob(WobSample((2 + k) * NS_PER_S, 150e3, 1000.0 + k))
    return adv


def reading(t_s: float, md: float, inc_deg: float, azi: float = 1.0) -> ContinuousInclinationSample:
    return ContinuousInclinationSample(round(t_s * NS_PER_S), md, inc_deg * RAD_PER_DEG, azi)


def test_a_30_degree_spike_is_named_and_not_assimilated() -> None:
    adv = fed_advisor({"continuous.interval_m": 2.0})
    for k in range(6):
        adv.on_continuous(reading(200 + k, 1001.0 + k, 30.0 + 0.1 * k))
    before = adv.twin.state
    used = adv.twin.continuous_used
    a = adv.on_continuous(reading(210, 1010.0, 60.5))
    assert a is not None and a.flags & AdvisoryFlag.INPUT_REJECTED
    spike = [r for r in a.reasons if "spike, not assimilated" in r]
    assert len(spike) == 1 and "continuous_inclination.inclination_rad" in spike[0] and "60.5 deg" in spike[0]
    assert adv.twin.state is before and adv.twin.continuous_used == used
    assert adv.twin.continuous_counts[LEFT_SPIKE] == 1
    good = adv.on_continuous(reading(211, 1010.5, 30.6))  # the next good one clears the note
    assert good is not None and not any("spike" in r for r in good.reasons)


def test_a_1_khz_stream_is_rate_limited_in_bounded_memory_with_a_named_reason() -> None:
    adv = fed_advisor()
    held = {k: len(v) for k, v in vars(adv.twin).items() if isinstance(v, (list, dict))}
    n = 100_000  # 100 s at 1 kHz while drilling 60 m/h: 1.67 m of sensor depth
    published = 0
    t0 = 300 * NS_PER_S
    reasons: set[str] = set()
    flags = AdvisoryFlag.NONE
    for k in range(n):
        s = ContinuousInclinationSample(t0 + k * 1_000_000, 1001.0 + k * (60.0 / 3600.0 / 1000.0),
                                        30.0 * RAD_PER_DEG, 1.0)
        a = adv.on_continuous(s)
        if a is not None:
            published += 1
            reasons.update(a.reasons)
            flags |= a.flags
    counts = adv.twin.continuous_counts
    kept = counts[USED]
    assert kept + counts[LEFT_DENSE] == n
    assert kept == pytest.approx(1.67 / 0.1, abs=2)  # one per continuous.min_spacing_m
    assert published <= 2 * kept + 2  # an advisory when the note comes and goes, not per reading
    assert flags & AdvisoryFlag.INPUT_RATE_HIGH
    assert any("rate limit" in r and "continuous.min_spacing_m = 0.1 m" in r for r in reasons)
    after = {k: len(v) for k, v in vars(adv.twin).items() if isinstance(v, (list, dict))}
    # nothing grows with the stream: the twin's regressor rows by one per advisory (as for every input)
    assert after.pop("rows") - held.pop("rows") <= published
    assert {k: v for k, v in after.items() if k != "continuous_counts"} == \
        {k: v for k, v in held.items() if k != "continuous_counts"}
    assert len(counts) == 2  # kept and dropped: one counter per verdict


NANOSEC = "continuous_inclination.header.stamp.nanosec=1000000001 is outside [0, 999999999]"


@pytest.mark.parametrize(("sample", "outcome", "words"), [
    (reading(300, math.nan, 30.0), LEFT_VALUE, "continuous_inclination.md_m=nan"),
    (reading(300, math.inf, 30.0), LEFT_VALUE, "continuous_inclination.md_m=inf"),
    (reading(300, 1002.0, math.nan), LEFT_VALUE, "continuous_inclination.inclination_rad=nan"),
    (reading(300, 1002.0, math.inf), LEFT_VALUE, "continuous_inclination.inclination_rad=inf"),
    (reading(300, 1002.0, 200.0), LEFT_VALUE, "is not in [0, pi]"),
    (reading(100, 1002.0, 30.0), LEFT_ORDER, "out of order"),
    (ContinuousInclinationSample(-5, 1002.0, 0.5), "left out: stamp invalid", "is negative"),
    (ContinuousInclinationSample(300 * NS_PER_S, 1002.0, 0.5, 1.0, NANOSEC), "left out: stamp invalid",
     "nanosec"),
])
def test_bad_readings_are_named_and_never_reach_the_state(sample: ContinuousInclinationSample, outcome: str,
                                                          words: str) -> None:
    adv = fed_advisor()
    adv.on_continuous(reading(250, 1001.0, 30.0))
    before = adv.twin.state
    a = adv.on_continuous(sample)
    assert a is not None and a.flags & AdvisoryFlag.INPUT_REJECTED
    assert any(words in r for r in a.reasons), a.reasons
    assert adv.twin.continuous_counts[outcome] == 1 and adv.twin.state is before


def test_a_depth_jump_is_left_out_and_a_run_behind_the_reference_resynchronises() -> None:
    adv = fed_advisor({"continuous.interval_m": 2.0})
    adv.on_continuous(reading(250, 1001.0, 30.0))
    a = adv.on_continuous(reading(251, 41001.0, 30.0))  # 40 km in 1 s
    assert a is not None and a.flags & AdvisoryFlag.INPUT_REJECTED
    assert any("implausible depth jump" in r and "41001 m" in r for r in a.reasons)
    assert adv.twin.continuous_counts[LEFT_JUMP] == 1
    kept = adv.on_continuous(reading(252, 1001.5, 30.05))  # the readings carry on
    assert kept is not None and adv.twin.continuous_counts[USED] == 2
    # a wrong reference far ahead (reached at a plausible pace), then readings far behind it
    adv.on_continuous(reading(4000, 1900.0, 30.0))
    for k in range(CONTINUOUS_RESYNC_AFTER):
        last = adv.on_continuous(reading(4001 + k, 1002.0 + 0.5 * k, 30.1))
    assert adv.twin.continuous_counts[LEFT_BACK] == CONTINUOUS_RESYNC_AFTER - 1
    assert adv.twin.continuous_counts[RESYNC] == 1
    assert last is not None and any("taken as the new depth reference" in r for r in last.reasons)
    nxt = adv.on_continuous(reading(4100, 1009.0, 30.2))
    assert nxt is not None and not nxt.flags & AdvisoryFlag.INPUT_REJECTED
    assert adv.twin.continuous_used is not None and adv.twin.continuous_used.md_m == 1009.0


def test_an_azimuth_out_of_range_keeps_the_inclination_only() -> None:
    adv = fed_advisor({"continuous.interval_m": 2.0})
    adv.on_continuous(reading(250, 1001.0, 30.0))
    a = adv.on_continuous(reading(251, 1003.5, 30.2, azi=math.inf))
    assert a is not None and adv.twin.continuous_updates == 1
    assert math.isnan(adv.twin.continuous_used.azimuth_rad)  # type: ignore[union-attr]
    assert not a.flags & AdvisoryFlag.INPUT_REJECTED


finite_or_not = st.floats(allow_nan=True, allow_infinity=True, width=64)


@FAST
@given(st.lists(st.tuples(st.integers(-10**10, 10**12), finite_or_not, finite_or_not, finite_or_not,
                          st.sampled_from(["", "continuous_inclination.header.stamp.sec=9e9 is outside"])),
                max_size=40))
def test_any_stream_of_readings_leaves_a_finite_state_and_every_reading_counted(
        rows: list[tuple[int, float, float, float, str]]) -> None:
    adv = fed_advisor({"continuous.interval_m": 1.0})
    base = 200 * NS_PER_S
    for dt, md, inc, azi, problem in rows:
        a = adv.on_continuous(ContinuousInclinationSample(base + dt, 1000.0 + md % 200.0 if math.isfinite(md)
                                                          else md, inc, azi, problem))
        if a is not None:
            assert all("Traceback" not in r for r in a.reasons)
    st_ = adv.twin.state
    assert np.isfinite(st_.mean).all() and np.isfinite(st_.covariance).all()
    assert np.allclose(st_.covariance, st_.covariance.T)
    counted = sum(v for k, v in adv.twin.continuous_counts.items() if not k.startswith(("azimuth", "kept, ")))
    assert counted == len(rows)
    u = adv.twin.continuous_used
    if u is not None:
        assert 0.0 <= u.inclination_rad <= math.pi and math.isfinite(u.md_m)


# -- the readers ------------------------------------------------------------------------------------

@FAST
@given(st.lists(st.tuples(st.integers(0, 2**31 - 1), st.integers(0, 10**9 - 1), finite_or_not, finite_or_not,
                          finite_or_not), min_size=1, max_size=30))
def test_both_bag_readers_give_the_continuous_readings_written(
        tmp_path_factory: pytest.TempPathFactory, rows: list[tuple[int, int, float, float, float]]) -> None:
    """The replay's bulk reader and the per-message reader read back every reading written,
    bit for bit (NaN and inf too), in stamp order (stable)."""
    path = tmp_path_factory.mktemp("bag") / "c.mcap"
    written = [ContinuousInclinationSample(sec * NS_PER_S + ns, md, inc, azi)
               for sec, ns, md, inc, azi in rows]
    write_bag(path, written)
    cols, _ = read_input_columns(path, BagReadReport(str(path)))
    samples, _ = load_inputs(path, BagReadReport(str(path)))
    expect = sorted(written, key=lambda s: s.stamp_ns)
    assert [repr(s) for s in cols.samples()] == [repr(s) for s in samples] == [repr(s) for s in expect]


# -- the bundled real-time bags ---------------------------------------------------------------------

@pytest.mark.parametrize("section", ["12in", "8in"])
def test_replay_reports_the_hindcast_both_ways_on_the_real_time_bags(section: str, tmp_path: Path) -> None:
    bag = BAGS / f"volve_f9a_{section}_rt.mcap"
    params = params_from_yaml(BAGS / f"volve_f9a_{section}_params.yaml")
    params["calibration.mode"] = "online"
    replay(bag, tmp_path / "with", params, progress=False)
    s = json.loads((tmp_path / "with" / "summary.json").read_text())
    c = s["continuous"]
    assert c["updates"] > 10 and c["readings"][USED] > 100
    without = s["hindcast_without_continuous"]
    assert without["intervals"] == s["hindcast"]["intervals"] > 3
    replay(bag, tmp_path / "off", {**params, "continuous.mode": "off"}, progress=False)
    off = json.loads((tmp_path / "off" / "summary.json").read_text())
    assert json.dumps(off["hindcast"]) == json.dumps(without)  # the second run: the replay without them
    assert "hindcast_without_continuous" not in off and off["continuous"]["updates"] == 0
    assert s["hindcast"] != without
