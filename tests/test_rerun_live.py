"""The live Rerun sink notices a dead viewer: /diagnostics says failed, with the drops.

A real ``rerun --save`` gRPC server on 127.0.0.1, SIGKILLed while the real node streams to it.
"""

from __future__ import annotations

import signal
from pathlib import Path

from browser import free_port, kill_group
from rosutil import Harness, start_node, stop_node
from test_rerun import _start_sink


def _diag(h: Harness, key: str) -> str | None:
    for arr in reversed(h.diagnostics):
        for st in arr.status:
            for kv in st.values:
                if kv.key == key:
                    return str(kv.value)
    return None


def test_a_killed_viewer_is_reported_with_the_dropped_count(tmp_path: Path) -> None:
    port = free_port()
    sink = _start_sink(tmp_path / "live.rrd", port, tmp_path)
    node = start_node("-p", "rerun.mode:=connect", "-p", f"rerun.url:=rerun+http://127.0.0.1:{port}/proxy")
    h = Harness("rerun_dead")
    try:
        h.wait_subscribers(120.0)
        h.send_survey(5.0, 1200.0, 0.4)
        for k in range(5):
            h.send_wob(10.0 + k, 140e3 + k)
            h.spin_for(0.05)
        h.assert_node_received_all({"wob": 5, "steering": 0, "survey": 1})
        assert h.wait_for(lambda: (_diag(h, "rerun") or "").startswith("on ("), 10.0), _diag(h, "rerun")
        kill_group(sink, signal.SIGKILL)
        sink.wait(10)
        k = 0

        def reported() -> bool:
            nonlocal k
            k += 1
            h.send_wob(20.0 + k, 150e3 + k)  # keep advisories coming while the viewer is gone
            return (_diag(h, "rerun") or "").startswith("failed")

        assert h.wait_for(reported, 15.0), _diag(h, "rerun")
        for j in range(20):  # advisories after the failure: each one counted as dropped
            h.send_wob(100.0 + j, 160e3 + j)
            h.spin_for(0.02)
        h.spin_for(1.5)  # the 1 Hz diagnostics heartbeat
        h.assert_node_received_all({"wob": 5 + k + 20, "steering": 0, "survey": 1})
        status = _diag(h, "rerun") or ""
        assert "went away" in status and "dropped)" in status, status
        dropped = int(status.rsplit("(", 1)[1].split()[0])
        assert dropped >= 20, status
    finally:
        h.close()
        code, out = stop_node(node, signal.SIGINT)
        if sink.poll() is None:
            kill_group(sink, signal.SIGKILL)
    assert code == 0 and "Traceback" not in out, out
    assert out.count("went away") == 1, out  # warned once
