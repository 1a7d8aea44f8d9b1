"""The calibration state file and the summary blocks other tools read (exact names)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bha_advisor.jobs.replay import replay
from bha_advisor.params.calibration_state import (
    CalibrationStateError,
    assembly_hash,
    check_state_target,
    load_state,
    state_to_dict,
    write_state,
)
from bha_advisor.params.table import defaults, params_from_yaml
from bha_advisor.twin.calibration import CalibrationConfig, Station, prior_state

REPO = Path(__file__).resolve().parents[1]
CLI = Path(sys.executable).with_name("bha-advisor")
KEY = assembly_hash(defaults())
VOLVE = params_from_yaml(REPO / "bags" / "volve_f9a_12in_params.yaml")


def _state():  # a state with something learnt in it
    s = prior_state(CalibrationConfig())
    return type(s)(
        s.mean + np.array([0.3, -0.2, 1e-4, -2e-4]),
        s.covariance * 0.5,
        1234.5,
        Station(1234.5, 0.7, 3.3, 42),
        7,
        1,
        0,
        2,
    )


def test_state_round_trips(tmp_path: Path) -> None:
    path = tmp_path / "state.yaml"
    s = _state()
    write_state(path, s, KEY)
    back = load_state(path, KEY)
    np.testing.assert_array_equal(back.mean, s.mean)
    np.testing.assert_array_equal(back.covariance, s.covariance)
    assert (back.md_m, back.last_station, back.updates, back.outliers, back.skipped) == (
        s.md_m,
        s.last_station,
        7,
        1,
        2,
    )
    assert not list(tmp_path.glob(".state.yaml.*"))  # no temp file left behind


def test_state_of_another_assembly_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "state.yaml"
    write_state(path, _state(), KEY)
    other = assembly_hash({**defaults(), "assembly.od_m": 0.2})
    with pytest.raises(CalibrationStateError, match="belongs to another assembly"):
        load_state(path, other)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("format: [", "is not valid YAML"),
        ("format: x\nformat: y\n", "is not valid YAML (duplicate key"),
        ("- 1\n- 2\n", "not a calibration state"),
        ("format: bha_advisor.calibration_state\nversion: 9\n", "version 9 is not 1"),
    ],
)
def test_corrupt_state_is_refused_with_one_line(tmp_path: Path, text: str, needle: str) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(text)
    with pytest.raises(CalibrationStateError) as info:
        load_state(path, KEY)
    assert (
        needle in str(info.value)
        and "\n" not in str(info.value)
        and "starting from the prior" in str(info.value)
    )


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda d: d.__setitem__("mean", [1.0, 2.0]), "field 'mean'"),
        (lambda d: d["mean"].__setitem__(0, float("nan")), "mean[0]"),
        (lambda d: d["covariance"][0].__setitem__(1, 5.0), "not symmetric"),
        (lambda d: d["covariance"][0].__setitem__(0, -1.0), "not positive semi-definite"),
        (lambda d: d.__setitem__("updates", -1), "field 'updates'"),
        (lambda d: d["last_station"].__setitem__("inclination_rad", 7.0), "outside [0, pi]"),
    ],
)
def test_damaged_fields_are_named(tmp_path: Path, edit, needle: str) -> None:  # type: ignore[no-untyped-def]
    import yaml

    path = tmp_path / "s.yaml"
    write_state(path, _state(), KEY)
    doc = yaml.safe_load(path.read_text())
    edit(doc)
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(CalibrationStateError, match=None) as info:
        load_state(path, KEY)
    assert needle in str(info.value)


@settings(max_examples=80, deadline=None)
@given(st.binary(max_size=400))
def test_random_bytes_never_raise_anything_else(
    tmp_path_factory: pytest.TempPathFactory, data: bytes
) -> None:
    path = tmp_path_factory.mktemp("rb") / "s.yaml"
    path.write_bytes(data)
    with pytest.raises(CalibrationStateError):
        load_state(path, KEY)


YAML_SCALARS = st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=False, allow_infinity=False),
                         st.text(alphabet="abcxyz", min_size=1, max_size=8), st.just("null"))


@settings(max_examples=60, deadline=None)
@given(key=st.sampled_from(["format", "version", "assembly_hash", "mean", "covariance", "md_m",
                            "last_station", "updates", "outliers", "approximate", "skipped"]),
       value=YAML_SCALARS)
def test_a_duplicate_key_in_a_written_state_is_refused(
    tmp_path_factory: pytest.TempPathFactory, key: str, value: object
) -> None:
    """A good state file with one top-level key given again (any value) is refused, naming the key."""
    path = tmp_path_factory.mktemp("dup") / "s.yaml"
    write_state(path, _state(), KEY)
    load_state(path, KEY)  # the file itself is good
    path.write_text(path.read_text() + f"{key}: {value}\n")
    with pytest.raises(CalibrationStateError) as info:
        load_state(path, KEY)
    msg = str(info.value)
    assert "is not valid YAML (duplicate key" in msg and repr(key) in msg and "\n" not in msg, msg


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_a_truncated_state_is_refused_and_a_garbled_one_never_raises_anything_else(
    tmp_path_factory: pytest.TempPathFactory, data: st.DataObject
) -> None:
    """A good state cut anywhere loads only as the same state (the cut lost only the last newline),
    else a one-line refusal; with one byte overwritten as well, nothing but that refusal is raised."""
    path = tmp_path_factory.mktemp("cut") / "s.yaml"
    s = _state()
    write_state(path, s, KEY)
    good = path.read_bytes()
    cut = data.draw(st.integers(0, len(good) - 1))
    garble = data.draw(st.booleans())
    damaged = good[:cut] + bytes([data.draw(st.integers(0, 255))]) + good[cut + 1:] if garble else good[:cut]
    path.write_bytes(damaged)
    try:
        back = load_state(path, KEY)
    except CalibrationStateError as exc:
        assert "\n" not in str(exc) and "starting from the prior" in str(exc)
        return
    if not garble:  # a YAML file carries no checksum: a changed digit may load; a cut one may not
        np.testing.assert_array_equal(back.mean, s.mean)
        np.testing.assert_array_equal(back.covariance, s.covariance)
        names = ("md_m", "last_station", "updates", "outliers", "approximate", "skipped")
        assert [getattr(back, n) for n in names] == [getattr(s, n) for n in names]


def test_summary_blocks_have_the_exact_names(tmp_path: Path) -> None:
    res = replay(
        REPO / "bags" / "volve_f9a_12in.mcap",
        tmp_path,
        {**VOLVE, "calibration.mode": "online"},
        progress=False,
    )
    summary = json.loads((tmp_path / "summary.json").read_text())
    cal, hc = summary["calibration"], summary["hindcast"]
    assert set(cal["parameters"]) == {
        "steering_gain",
        "gravity_gain",
        "build_bias_deg_per_30m",
        "walk_bias_deg_per_30m",
    }
    assert all(set(v) == {"value", "sigma"} for v in cal["parameters"].values())
    assert cal["updates"] == res.calibration["updates"] > 0 and cal["outliers"] >= 0
    assert hc["intervals"] > 0 and 0.0 <= hc["coverage_2sigma"] <= 1.0
    for key in ("rms_inclination_error_deg", "rms_azimuth_error_deg"):
        assert set(hc[key]) == {"calibrated", "uncalibrated", "constant_rate", "published"}
    text = (tmp_path / "summary.txt").read_text()
    assert "hindcast over" in text and "constant_rate" in text and "steering_gain" in text


def test_calibrate_cli_writes_a_state_that_replay_takes(tmp_path: Path) -> None:
    bag, params = REPO / "bags" / "volve_f9a_12in.mcap", REPO / "bags" / "volve_f9a_12in_params.yaml"
    state = tmp_path / "state.yaml"
    res = subprocess.run(
        [str(CLI), "calibrate", str(bag), "--params", str(params), "--out", str(state)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    assert "state written to" in res.stdout and state.exists()
    res = subprocess.run(
        [
            str(CLI),
            "replay",
            str(bag),
            "--params",
            str(params),
            "--out",
            str(tmp_path / "r"),
            "--calibration",
            "online",
            "--calibration-state",
            str(state),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert res.returncode == 0 and "warning" not in res.stderr, res.stderr
    summary = json.loads(res.stdout)
    # Re-anchored at the first station (before the state's last one), then learning on from it.
    assert summary["calibration"]["updates"] > 7 and summary["hindcast"]["intervals"] > 0
    # The shipped (other) assembly's replay refuses the state: exit 2 (prior only when asked).
    res = subprocess.run(
        [
            str(CLI),
            "replay",
            str(bag),
            "--params",
            str(REPO / "bha_advisor" / "config" / "advisor_params.yaml"),  # another assembly
            "--out",
            str(tmp_path / "o"),
            "--calibration",
            "online",
            "--calibration-state",
            str(state),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert (
        res.returncode == 2 and "belongs to another assembly" in res.stderr and "Traceback" not in res.stderr
    )
    assert not (tmp_path / "o").exists()


# -- tampered states: refused by name (the twin starts from the prior), or finite everywhere --------

def _doc() -> dict:  # type: ignore[type-arg]
    import yaml

    return dict(yaml.safe_load(yaml.safe_dump(state_to_dict(_state(), KEY), sort_keys=False)))


def _write_doc(path: Path, doc: object) -> None:
    import yaml

    path.write_text(yaml.safe_dump(doc, sort_keys=False))


@pytest.mark.parametrize(("edit", "needle"), [
    (lambda d: d["mean"].__setitem__(0, 1e308), "field 'mean[0]' (steering_gain) = 1e+308 is beyond"),
    (lambda d: d["mean"].__setitem__(3, -1e308), "field 'mean[3]' (walk_bias_deg_per_30m) = -inf is beyond"),
    (lambda d: d.__setitem__("updates", 10**29), "field 'updates' = 100000000000000000000000000000"),
    (lambda d: d.__setitem__("outliers", 2**32), "field 'outliers'"),
    (lambda d: d["covariance"][1].__setitem__(1, 1e308), "field 'covariance[1][1]' = 1e+308"),
    (lambda d: d["covariance"][2].__setitem__(2, float("nan")), "covariance[2][2]"),
    (lambda d: d["covariance"][2].__setitem__(2, -1e-9), "is a negative variance"),
    (lambda d: d["covariance"][0].__setitem__(3, 1e-3), "not symmetric"),
    (lambda d: d["parameters"]["steering_gain"].__setitem__("value", 2.5),
     "field 'parameters.steering_gain.value' = 2.5 disagrees with 'mean'"),
    (lambda d: d["parameters"]["walk_bias_deg_per_30m"].__setitem__("sigma", 0.01),
     "field 'parameters.walk_bias_deg_per_30m.sigma'"),
    (lambda d: d["parameters"].pop("gravity_gain"), "field 'parameters' must map"),
    (lambda d: d.__setitem__("md_m", 1e308), "field 'md_m' = 1e+308 m is outside"),
    (lambda d: d["last_station"].__setitem__("md_m", 100e3), "field 'last_station.md_m' = 100000.0 m"),
    (lambda d: d["last_station"].__setitem__("azimuth_rad", 1e308), "field 'last_station.azimuth_rad'"),
    (lambda d: d["last_station"].__setitem__("stamp_ns", 10**25), "field 'last_station.stamp_ns'"),
])
def test_tampered_fields_are_refused_by_name(tmp_path: Path, edit, needle: str) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "s.yaml"
    doc = _doc()
    edit(doc)
    _write_doc(path, doc)
    with pytest.raises(CalibrationStateError) as info:
        load_state(path, KEY)
    msg = str(info.value)
    assert needle in msg and str(path) in msg and "\n" not in msg and "starting from the prior" in msg, msg


def test_the_parameters_block_may_be_left_out(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    doc = _doc()
    del doc["parameters"]
    _write_doc(path, doc)
    np.testing.assert_array_equal(load_state(path, KEY).mean, _state().mean)


LEAVES = [("mean", 0), ("mean", 1), ("mean", 2), ("mean", 3), ("covariance", 0, 0), ("covariance", 1, 2),
          ("covariance", 3, 3), ("md_m",), ("updates",), ("outliers",), ("approximate",), ("skipped",),
          ("last_station", "md_m"), ("last_station", "inclination_rad"), ("last_station", "azimuth_rad"),
          ("last_station", "stamp_ns"), ("parameters", "steering_gain", "value"),
          ("parameters", "build_bias_deg_per_30m", "sigma")]
TAMPER = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-1e308, max_value=1e308).map(lambda v: v * 1e10),  # beyond any plausible value
    st.integers(-(10**40), 10**40), st.sampled_from([None, "x", True, [], {}, 1e308, -1e308, 0.0, -0.0]),
)


@settings(max_examples=150, deadline=None)
@given(edits=st.lists(st.tuples(st.sampled_from(LEAVES), TAMPER), min_size=1, max_size=3))
def test_generated_tampered_states_are_refused_or_give_finite_values(
        tmp_path_factory: pytest.TempPathFactory, edits: list[tuple[tuple[object, ...], object]]) -> None:
    """Any tampering: a one-line CalibrationStateError naming the file, or a state whose
    parameters, sigmas and twin projection are all finite (never another exception)."""
    from bha_advisor.twin.assimilation import SurveyAssimilator, TwinConfig
    from bha_advisor.twin.projection import Row

    path = tmp_path_factory.mktemp("tamper") / "s.yaml"
    doc = _doc()
    for leaf, value in edits:
        node = doc
        for k in leaf[:-1]:
            node = node[k]
        node[leaf[-1]] = value
    _write_doc(path, doc)
    try:
        state = load_state(path, KEY)
    except CalibrationStateError as exc:
        assert str(path) in str(exc) and "\n" not in str(exc)
        return
    twin = SurveyAssimilator(TwinConfig(), state)
    values, sigmas = twin.reported
    assert all(math.isfinite(v) for v in (*values, *sigmas))
    row = Row(0, state.md_m + 5.0 if math.isfinite(state.md_m) else 5.0, 1e-5, 1e-5, 1e-6, 1e-6)
    twin.add_row(row)
    proj = twin.project(row, row.bit_depth_m)
    for st_ in (proj.bit, proj.ahead):
        if st_.md_m == st_.md_m:  # a projection at all (a state with a station)
            assert all(math.isfinite(v) for v in (st_.inclination_rad, st_.inclination_sigma_rad,
                                                   st_.azimuth_rad, st_.azimuth_sigma_rad))


def test_replay_warns_of_a_state_not_used_and_refuses_a_tampered_one(tmp_path: Path) -> None:
    import io

    from test_batch_replay import write_bag

    from bha_advisor.params.table import build_from_params
    from bha_advisor.twin.simulate import SimulationSpec, simulate

    model, _ = build_from_params({})
    bag = tmp_path / "b.mcap"
    write_bag(bag, simulate(model, SimulationSpec(length_m=20.0, survey_interval_m=5.0, sample_period_s=5.0,
                                                  dropouts_s=())).samples)
    good = tmp_path / "good.yaml"
    write_state(good, _state(), KEY)
    err = io.StringIO()
    replay(bag, tmp_path / "off", {"calibration.mode": "off"}, progress=False, stream=err,
           calibration_state=good)
    lines = err.getvalue().splitlines()
    assert len(lines) == 1 and f"calibration state {good} is not used: calibration.mode is off" in lines[0]
    bad = tmp_path / "bad.yaml"
    doc = _doc()
    doc["mean"][1] = 1e308
    _write_doc(bad, doc)
    err = io.StringIO()
    res = replay(bag, tmp_path / "on", {"calibration.mode": "online"}, progress=False, stream=err,
                 calibration_state=bad)
    lines = err.getvalue().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and "mean[1]" in lines[0], lines
    assert "starting from the prior" in lines[0]
    summary = json.loads((tmp_path / "on" / "summary.json").read_text())
    assert summary["calibration"] == res.calibration
    assert all(math.isfinite(v["value"]) and math.isfinite(v["sigma"])
               for v in summary["calibration"]["parameters"].values())


def test_write_state_never_replaces_what_is_not_a_state(tmp_path: Path) -> None:
    bag = tmp_path / "b.mcap"
    bag.write_bytes(b"\x89MCAP0\r\n")
    folder = tmp_path / "d"
    folder.mkdir()
    other = tmp_path / "other.yaml"
    write_state(other, _state(), assembly_hash({**defaults(), "assembly.od_m": 0.2}))
    for target, needle in ((bag, "not a calibration state"), (folder, "is a directory")):
        before = target.read_bytes() if target.is_file() else None
        with pytest.raises(CalibrationStateError, match=needle):
            write_state(target, _state(), KEY)
        assert (target.read_bytes() if target.is_file() else None) == before
    before = other.read_bytes()
    with pytest.raises(CalibrationStateError, match="another assembly"):
        write_state(other, _state(), KEY, same_assembly=True)
    assert other.read_bytes() == before
    write_state(other, _state(), KEY)  # replay's --state-out: any state of ours may be replaced
    assert load_state(other, KEY).updates == 7


def test_a_fifo_a_folder_and_a_huge_file_are_refused_before_reading(tmp_path: Path) -> None:
    """Regular files only (a FIFO with no writer is never waited on), and the size bound is
    checked before a byte is read: a 1 GiB (sparse) state allocates nothing like its size."""
    import os
    import tracemalloc

    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    with pytest.raises(CalibrationStateError, match="is a FIFO"):
        load_state(fifo, KEY)
    with pytest.raises(CalibrationStateError, match="is a directory"):
        load_state(tmp_path, KEY)
    huge = tmp_path / "huge.yaml"
    with open(huge, "wb") as fh:
        fh.truncate(1 << 30)
    tracemalloc.start()
    try:
        with pytest.raises(CalibrationStateError, match="more than the limit") as info:
            load_state(huge, KEY)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert str(huge) in str(info.value) and str(1 << 30) in str(info.value)
    assert peak < 8 << 20, peak  # bytes: far below the file's 1 GiB


def test_a_state_whose_folder_is_missing_or_a_file_is_refused_before_writing(tmp_path: Path) -> None:
    notes = tmp_path / "notes.txt"
    notes.write_text("the user's")
    for target, needle in ((tmp_path / "missing" / "s.yaml", "folder .*missing does not exist"),
                           (notes / "s.yaml", "folder .*notes.txt is not a folder")):
        with pytest.raises(CalibrationStateError, match=needle):
            check_state_target(target)
        with pytest.raises(CalibrationStateError, match=needle):
            write_state(target, _state(), KEY)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"] and notes.read_text() == "the user's"
    write_state(tmp_path / "s.yaml", _state(), KEY)  # through io/atomic: no temporary left beside it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt", "s.yaml"]
