"""The calibration state file and the summary blocks other tools read (exact names)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bha_advisor.io.calibration_state import CalibrationStateError, assembly_hash, load_state, write_state
from bha_advisor.io.params import defaults, params_from_yaml
from bha_advisor.jobs.replay import replay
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
        assert set(hc[key]) == {"calibrated", "uncalibrated", "constant_rate"}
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
    # The shipped (other) assembly's replay refuses the state with a warning and uses the prior.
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
        res.returncode == 0 and "belongs to another assembly" in res.stderr and "Traceback" not in res.stderr
    )
