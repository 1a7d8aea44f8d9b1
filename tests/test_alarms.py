"""The flags' severities, the status they give, and the alarm texts (bha_advisor/twin/alarms.py)."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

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
