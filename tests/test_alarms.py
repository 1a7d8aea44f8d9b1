"""The flags' severities, the status they give, and the alarm texts (bha_advisor/twin/alarms.py)."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bha_advisor.model.dimensional import POINT_CHECKS
from bha_advisor.model.validity import FIELD_RANGES, ValidityFlag, out_of_range
from bha_advisor.params.table import build_from_params
from bha_advisor.twin import alarms
from bha_advisor.twin.alarms import ALARMS, SEVERITY, AdvisoryFlag, Severity, Status, status_column, status_of

FLAGS = [f for f in AdvisoryFlag if f.value]


def test_every_flag_has_a_severity_meaning_and_action() -> None:
    missing = [f.name for f in FLAGS if f not in SEVERITY]
    assert not missing, f"flags without a severity in twin/alarms.ALARMS: {missing}"
    assert set(SEVERITY) == set(FLAGS)
    for f, a in ALARMS.items():
        assert a.meaning and a.action, f.name


def test_severity_orders_by_gravity_and_the_brief_classes() -> None:
    assert Severity.INFO < Severity.WARN < Severity.ERROR
    for name in ("NO_PREDICTION", "WOB_AT_OR_BELOW_G1", "BUCKLING"):
        assert SEVERITY[AdvisoryFlag[name]] is Severity.ERROR
    for name in ("FORCE_BEYOND_LIMIT", "TARGET_UNREACHABLE", "INPUT_REJECTED", "INPUT_MISSING",
                 "INPUT_STALE", "STAMP_OUT_OF_ORDER", "SURVEY_MD_BACKWARDS"):
        assert SEVERITY[AdvisoryFlag[name]] is Severity.WARN
    for name in ("OUT_OF_FIELD_RANGE", "CALIBRATION_APPROXIMATE"):
        assert SEVERITY[AdvisoryFlag[name]] is Severity.INFO
    for name, sev in (("STEERING_NO_RESPONSE", Severity.WARN), ("OFF_PLAN", Severity.WARN),
                      ("SURVEY_REJECTED", Severity.WARN)):
        if name in AdvisoryFlag.__members__:  # the flags of the plan and the tool response
            assert SEVERITY[AdvisoryFlag[name]] is sev


def _worst_by_hand(flags: int) -> Status:
    """The status from the table, flag by flag (an independent reading of the rule)."""
    worst = 0
    for f in FLAGS:
        if flags & int(f):
            worst = max(worst, int(SEVERITY[f]))
    if worst == int(Severity.ERROR):
        return Status.ERROR
    if worst == int(Severity.WARN):
        return Status.WARN
    return Status.OK


@settings(deadline=None)
@given(st.lists(st.sampled_from(FLAGS), max_size=6))
def test_status_is_the_worst_raised_flag(chosen: list[AdvisoryFlag]) -> None:
    flags = 0
    for f in chosen:
        flags |= int(f)
    assert status_of(flags) is _worst_by_hand(flags)
    col = status_column(np.array([flags, 0, flags], dtype=np.int64))
    assert col.tolist() == [int(_worst_by_hand(flags)), 0, int(_worst_by_hand(flags))]


def test_info_flags_leave_the_status_ok_and_unknown_bits_warn() -> None:
    info = [f for f in FLAGS if SEVERITY[f] is Severity.INFO]
    assert info
    mask = 0
    for f in info:
        mask |= int(f)
    assert status_of(mask) is Status.OK
    assert status_of(0) is Status.OK
    unknown = 1 << 31
    assert not any(int(f) == unknown for f in FLAGS)
    assert status_of(unknown) is Status.WARN  # a bit nobody classified is never hidden as OK
    assert status_of(unknown | int(AdvisoryFlag.NO_PREDICTION)) is Status.ERROR
    assert alarms.worst_severity(0) is None
    assert alarms.worst_severity(mask | int(AdvisoryFlag.INPUT_STALE)) is Severity.WARN


# -- hysteresis -----------------------------------------------------------------------------------

HELD = alarms.HELD_FLAGS
BAND = alarms.HOLD_BAND_FRACTION
RUN_M = alarms.CLEAR_RUN_M
MODEL, SETTINGS = build_from_params({})
NS = 1_000_000_000  # ns per s
OUT_OF_FIELD = next(test for flag, _, test in POINT_CHECKS if flag == ValidityFlag.OUT_OF_FIELD_RANGE)


def _switches(on: list[bool]) -> int:
    return sum(a != b for a, b in itertools.pairwise([False, *on]))


@st.composite
def _streams(draw: st.DrawFn) -> tuple[list[int], list[dict[AdvisoryFlag, float] | None], list[float],
                                       list[int]]:
    """Rows of (raw flags, excess per held flag or None, bit depth) and the block cuts."""
    n = draw(st.integers(1, 60))
    share = st.one_of(st.sampled_from([-2 * BAND, -BAND, -BAND / 2, 0.0, BAND, math.nan]),
                      st.floats(-0.2, 0.2))
    flags, excess, md = [], [], []
    depth = draw(st.floats(0.0, 100.0))
    for _ in range(n):
        e = None if draw(st.integers(0, 9)) == 0 else {f: draw(share) for f in HELD}
        raw = 0
        for f in HELD:
            if e is not None and e[f] > 0.0 and draw(st.booleans()):
                raw |= int(f)  # the model raises a flag only beyond its limit
        flags.append(raw | draw(st.sampled_from([0, int(AdvisoryFlag.INPUT_STALE)])))
        excess.append(e)
        depth += draw(st.sampled_from([0.0, 0.1, 0.4, 1.0, -0.5]))
        md.append(math.nan if draw(st.integers(0, 9)) == 0 else depth)
    cuts = sorted(set(draw(st.lists(st.integers(1, n), max_size=8))) | {n})
    return flags, excess, md, cuts


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_streams())
def test_hold_one_row_at_a_time_equals_columns(stream: tuple[Any, ...]) -> None:
    """The node's step and the replay's columns (cut in blocks anywhere) hold the same flags."""
    flags, excess, md, cuts = stream
    one = alarms.AlarmHold()
    by_row = [one.step(f, e, d) for f, e, d in zip(flags, excess, md, strict=True)]
    cols = alarms.AlarmHold()
    by_col: list[int] = []
    a = 0
    for b in cuts:
        ex = {f: np.array([math.nan if e is None else e[f] for e in excess[a:b]]) for f in HELD}
        by_col += cols.columns(np.array(flags[a:b]), ex, np.array(md[a:b])).tolist()
        a = b
    assert by_col == by_row
    for f, h in zip(flags, by_row, strict=True):
        assert h & f == 0 and h & ~alarms.HELD_MASK == 0  # only held flags the model did not raise


def test_a_value_hovering_at_the_limit_switches_once() -> None:
    """Pi hovering at its field limit 4.5 (raw flag on every other sample) switches once; the
    flag clears when Pi has stayed beyond the band for CLEAR_RUN_M drilled."""
    low = FIELD_RANGES["pi"].low
    hold = alarms.AlarmHold()
    on: list[bool] = []
    raw_on: list[bool] = []
    md = 1000.0
    for k in range(400):
        pi = low * (1.0 + (0.02 if k % 2 else -0.02))  # +-2 %: inside the 5 % band
        e = alarms.point_excess(MODEL, pi, pi - MODEL.gamma1, 0.0, 0.0, 0.0)
        beyond = OUT_OF_FIELD(MODEL, pi, pi - MODEL.gamma1, 0.0, 0.0, 0.0)
        raw = int(AdvisoryFlag.OUT_OF_FIELD_RANGE) if beyond else 0
        raw_on.append(bool(raw))
        on.append(bool((raw | hold.step(raw, e, md)) & int(AdvisoryFlag.OUT_OF_FIELD_RANGE)))
        md += 0.05
    assert _switches(raw_on) == 400 and _switches(on) == 1 and all(on)
    # well inside (Pi 10 % above the limit): held for CLEAR_RUN_M drilled, then cleared
    start = md
    cleared_at = None
    while cleared_at is None and md < start + 10 * RUN_M:
        pi = low * 1.10
        e = alarms.point_excess(MODEL, pi, pi - MODEL.gamma1, 0.0, 0.0, 0.0)
        if not hold.step(0, e, md):
            cleared_at = md
        md += 0.05
    assert cleared_at is not None and RUN_M <= cleared_at - start < RUN_M + 0.05 + 1e-9


def test_without_a_bit_depth_the_band_alone_holds() -> None:
    hold = alarms.AlarmHold()
    g1 = MODEL.gamma1
    flag = int(AdvisoryFlag.WOB_AT_OR_BELOW_G1)
    assert hold.step(flag, alarms.point_excess(MODEL, g1 * 0.9, 0.0, 0.0, 0.0, 0.0), math.nan) == 0
    near = alarms.point_excess(MODEL, g1 * (1 + BAND / 2), 0.0, 0.0, 0.0, 0.0)
    assert hold.step(0, near, math.nan) == flag  # within the band: held
    far = alarms.point_excess(MODEL, g1 * (1 + 2 * BAND), 0.0, 0.0, 0.0, 0.0)
    assert hold.step(0, far, math.nan) == 0  # beyond it, no md to run over: cleared
    assert hold.step(flag, near, math.nan) == 0 and hold.step(0, None, math.nan) == 0  # no prediction


@settings(deadline=None)
@given(st.floats(0.0, 100.0), st.floats(0.0, 0.2), st.floats(-5e4, 5e4), st.floats(-5.0, 5.0))
def test_excess_is_beyond_the_limit_exactly_where_the_model_raises(pi: float, tilt: float, force: float,
                                                                      phi: float) -> None:
    pi_c = max(pi - MODEL.gamma1, 0.0)
    raw, _ = MODEL.point_flags(pi, pi_c, tilt, force, phi)
    raw &= ~int(MODEL.point_flags(1e9, 0.0, 0.0, 0.0, 0.0)[0] & ~alarms.HELD_MASK)  # the static flags
    for f, e in alarms.point_excess(MODEL, pi, pi_c, tilt, force, phi).items():
        if raw & int(f):
            assert e >= 0.0, f.name
        elif e > 0.0:
            raise AssertionError(f"{f.name}: excess {e} beyond the limit, the model did not raise it")


# -- reasons in words -------------------------------------------------------------------------------

def test_reasons_in_words_with_the_number_in_brackets() -> None:
    want = "light weight on bit for this assembly (Π = 0.63, field 4.5–63.5)"
    assert out_of_range({"pi": 0.6296}) == [want]
    assert out_of_range({"pi": 80.0})[0].startswith("heavy weight on bit")
    assert out_of_range({"pi": 10.0}) == []
    p = MODEL.predict(MODEL.bit.g1_n * 0.5, 0.0, 0.5)
    text = next(r for r in p.reasons if "G1" in r)
    assert f"{MODEL.bit.g1_n * 0.5 / 1e3:.4g} kN" in text and "not cutting" in text
    p = MODEL.predict(150e3, 2 * MODEL.force_max_n, 0.5)
    assert any(r.startswith("steering force ") and "kN beyond the tool's rating" in r for r in p.reasons)
    assert "held" in alarms.held_reasons(int(AdvisoryFlag.OUT_OF_FIELD_RANGE))[0]
    assert alarms.held_reasons(int(AdvisoryFlag.INPUT_STALE)) == []


def test_docs_limits_holds_the_severity_table() -> None:
    """docs/limits.md shows the table of twin/alarms.py as it is (one home: the code)."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "limits.md").read_text(encoding="utf-8")
    start = text.index("-->\n", text.index("<!-- severity table")) + len("-->\n")
    end = text.index("\n<!-- end of the severity table -->")
    assert text[start:end] == alarms.severity_table()
    for flag in FLAGS:
        assert f"| `{flag.name}` | {SEVERITY[flag].name} |" in text[start:end]
    assert f"`HOLD_BAND_FRACTION` = {alarms.HOLD_BAND_FRACTION * 100:g} %" in text
    assert f"`CLEAR_RUN_M` = {alarms.CLEAR_RUN_M:g} m" in text


# -- the alarm block of summary.json ------------------------------------------------------------------

def test_alarm_block_by_hand() -> None:
    oof, stale = int(AdvisoryFlag.OUT_OF_FIELD_RANGE), int(AdvisoryFlag.INPUT_STALE)
    flags = [0, oof, 0, oof | stale, oof]
    status = [int(status_of(f)) for f in flags]
    block = alarms.alarm_block(np.array(flags), np.array(status), np.array([0.0, 5.0, 10.0, 15.0, 20.0]))
    assert block["advisories"] == 5 and block["md_span_m"] == 20.0
    assert block["status_fraction"] == {"OK": 0.8, "WARN": 0.2, "ERROR": 0.0}
    assert block["drilled_m"] == 20.0
    assert block["status_fraction_of_drilled"] == {"OK": 0.75, "WARN": 0.25, "ERROR": 0.0}
    assert block["flags"]["OUT_OF_FIELD_RANGE"] == {"severity": "INFO", "fraction": 0.6, "switches": 3,
                                                     "switches_per_10m": 1.5}
    assert block["flags"]["INPUT_STALE"]["switches"] == 2 and "NO_PREDICTION" not in block["flags"]
    assert block["targets"]["warn_fraction_met"] and not block["targets"]["switches_met"]


def test_replay_summary_carries_the_alarm_block(tmp_path: Path) -> None:
    """The summary's block counts the advisories of advisories.mcap (read back, counted here)."""
    from bha_advisor.bag.bags import read_all
    from bha_advisor.jobs.replay import replay
    from bha_advisor.params.table import params_from_yaml

    repo = Path(__file__).resolve().parents[1]
    params = {**params_from_yaml(repo / "bha_advisor" / "config" / "advisor_params.yaml"),
              "calibration.mode": "off"}
    replay(repo / "bags" / "synthetic.mcap", tmp_path, params, progress=False)
    block = json.loads((tmp_path / "summary.json").read_text())["alarms"]
    msgs, _ = read_all(tmp_path / "advisories.mcap")
    decoded = [m.decode() for m in msgs if m.topic == "/advisory"]
    assert block["advisories"] == len(decoded) > 0
    for level in Status:
        share = sum(1 for d in decoded if d.status == int(level)) / len(decoded)
        assert block["status_fraction"][level.name] == pytest.approx(share, abs=1e-12)
    depth = [d.bit_depth_m if math.isfinite(d.bit_depth_m) else d.survey_md_m for d in decoded]
    known = [x for x in depth if math.isfinite(x)]
    span = max(known) - min(known)
    for flag in FLAGS:
        on = [bool(d.validity_mask & int(flag)) for d in decoded]
        if any(on):
            got = block["flags"][flag.name]
            assert got["switches"] == _switches(on)
            assert got["switches_per_10m"] == pytest.approx(_switches(on) / span * 10.0, rel=1e-12)
        else:
            assert flag.name not in block["flags"]


@pytest.mark.parametrize("mode", ["off", "online"])
def test_node_and_replay_hold_alike_at_the_field_limit(mode: str) -> None:
    """WOB hovering +-2 % about Pi's field limit, with a survey in between (a block boundary of the
    replay): the node's advisor and the replay's columns publish the same flags and reasons, and
    OUT_OF_FIELD_RANGE switches on once and off once (after the WOB rises clear of the band)."""
    from bha_advisor.jobs.replay import feed
    from bha_advisor.twin.advisor import Advisor, Advisory, SteeringSample, SurveySample, WobSample
    from bha_advisor.twin.columns import InputColumns
    from bha_advisor.twin.rows import advise_rows

    model, settings_ = build_from_params({"calibration.mode": mode})
    limit_n = FIELD_RANGES["pi"].low * model.w_ell_n
    samples: list[WobSample | SteeringSample | SurveySample] = [SurveySample(0, 1000.0, 0.5, 1.0),
                                                                 SteeringSample(1, 0.0)]
    md = 1015.0
    for k in range(300):
        wob = limit_n * ((1.0 + (0.02 if k % 2 else -0.02)) if k < 200 else 1.2)
        samples.append(WobSample((k + 2) * NS, wob, md))
        md += 0.1
        if k == 100:
            samples.append(SurveySample((k + 2) * NS + 1, 1010.0, 0.51, 1.0))
    node: list[Advisory] = []
    feed(Advisor(model, settings_), samples, node.append)
    cols = advise_rows(model, settings_, InputColumns.from_samples(samples)).advisories
    assert cols.numbers["validity_mask"].tolist() == [int(a.flags) for a in node]
    assert [tuple(r) for r in cols.reasons] == [a.reasons for a in node]
    bit = int(AdvisoryFlag.OUT_OF_FIELD_RANGE)
    on = [bool(int(a.flags) & bit) for a in node if a.prediction is not None]
    assert _switches(on) == 2 and on[0] and not on[-1]
    assert any("held" in r for a in node for r in a.reasons)
