"""The running node after one poisoned depth: it rejects it by name, keeps advising, stops on SIGINT.

A real bha_advisor_node subprocess on real DDS (tests/rosutil.py) with the calibration
online: one survey at md 1e308 and one WOB sample with a bit depth of 1e12 m, between good
data. Every wait is on a condition with a generous deadline.
"""

from __future__ import annotations

import math
import signal
from pathlib import Path

from bha_advisor_msgs.msg import Advisory
from rosutil import params_for_any_node, start_node, stop_node
from test_node_calibration import INC, WOB, CalHarness, _remaps

from bha_advisor.ros.profiles import LATCHED_QOS
from bha_advisor.twin.advisor import AdvisoryFlag

TAG = "poison"
WAIT_S = 30.0  # s: generous, for a loaded machine


def test_node_rejects_a_poisoned_survey_and_depth_then_keeps_advising(tmp_path: Path) -> None:
    proc = start_node(*_remaps(TAG), "-p", "calibration.mode:=online", "-p", "executor:=events",
                      params_file=params_for_any_node(tmp_path))
    h = CalHarness(TAG)
    h.node.create_subscription(Advisory, f"advisory_{TAG}", h.advisories.append, LATCHED_QOS)
    try:
        h.wait_subscribers(timeout_s=WAIT_S)
        h.send_survey(1.0, 1000.0, INC)
        h.drill(2.0, 1000.0, 35, 5e3)
        h.send_survey(40.0, 1030.0, INC + math.radians(1.5))
        h.wait_state(lambda s: s.updates == 1, timeout_s=WAIT_S)

        h.send_survey(41.0, 1e308, INC)
        bad = h.wait_advisory(lambda a: any("survey.md_m=1e+308 m is beyond 50000 m" in r
                                            for r in a.reasons), WAIT_S)
        assert bad.validity_mask & int(AdvisoryFlag.INPUT_REJECTED)
        assert bad.survey_md_m == 1030.0  # the last good station stays in use

        h.send_wob(42.0, WOB, 1e12)
        bad = h.wait_advisory(lambda a: any("bit_depth_m=1e+12 m is invalid" in r
                                            for r in a.reasons), WAIT_S)
        assert bad.validity_mask & int(AdvisoryFlag.INPUT_REJECTED)

        # Good data afterwards: accepted, advised on, learnt from (not "md backwards").
        h.drill(43.0, 1035.0, 30, 5e3)
        h.send_survey(80.0, 1060.0, INC + math.radians(3.0))
        h.send_wob(81.0, WOB, 1065.0)
        good = h.wait_advisory(lambda a: a.survey_md_m == 1060.0 and a.bit_depth_m == 1065.0, WAIT_S)
        assert not good.validity_mask & int(AdvisoryFlag.INPUT_REJECTED | AdvisoryFlag.SURVEY_MD_BACKWARDS), \
            list(good.reasons)
        st = h.wait_state(lambda s: s.updates == 2, timeout_s=WAIT_S)
        assert st.last_station_md_m == 1060.0
        assert proc.poll() is None
    finally:
        h.close()
        code, out = stop_node(proc, signal.SIGINT, timeout_s=60.0)
    assert code == 0 and "Traceback" not in out, out
    assert "shutting down" in out
