"""The compiled CDR encoder gives exactly mcap-ros2-support's bytes, for every shape used."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from bha_advisor.bag.bags import schema_text
from bha_advisor.msgs.cdr import compile_encoder
from bha_advisor.msgs.messages import ADVISORY_TYPE, advisory_fields, sample_to_dict
from bha_advisor.params.table import build_from_params
from bha_advisor.twin.advisor import Advisor, SteeringSample, SurveySample, WobSample


def both(type_name: str, text: str, value: object) -> tuple[bytes, bytes]:
    return compile_encoder(type_name, text)(value), serialize_dynamic(type_name, text)[type_name](value)


def test_input_messages() -> None:
    for s in (WobSample(-1_500_000_000, 1.5e5, math.nan), SteeringSample(7, -3e3, 0.25),
              SurveySample(2**40, 1234.5, 0.4, 5.9)):
        type_name, d = sample_to_dict(s)
        ours, ref = both(type_name, schema_text(type_name), d)
        assert ours == ref


def test_advisories_over_a_random_run() -> None:
    """Every advisory of a random run (reasons lists of varying length, NaNs, strings)."""
    model, settings = build_from_params({})
    a = Advisor(model, settings)
    rng = np.random.default_rng(1)
    text = schema_text(ADVISORY_TYPE)
    enc = compile_encoder(ADVISORY_TYPE, text)
    ref = serialize_dynamic(ADVISORY_TYPE, text)[ADVISORY_TYPE]
    for k in range(300):
        t = 1_000_000_000 + k * 10_000_000
        pick = rng.integers(0, 4)
        if pick == 0:
            adv = a.on_wob(WobSample(t, float(rng.choice([rng.uniform(-1e4, 3e5), math.nan]))))
        elif pick == 1:
            adv = a.on_steering(SteeringSample(t, float(rng.uniform(-9e3, 9e3))))
        elif pick == 2:
            adv = a.on_survey(SurveySample(t, 1000.0 + k, float(rng.uniform(-0.1, 3.5)), 1.0))
        else:
            adv = a.on_wob(WobSample(t, 1.5e5, float(rng.uniform(900, 1100))))
        d = advisory_fields(adv)
        assert enc(d) == ref(d), k


def test_arrays_nested_messages_and_bytes() -> None:
    """A schema with fixed, bounded and unbounded arrays of primitives, strings and messages."""
    text = "\n".join([
        "uint8 a", "float64[3] fixed", "int16[<=4] bounded", "string[] names", "string<=8 short",
        "demo_msgs/Item[] items", "bool flag", "=" * 80, "MSG: demo_msgs/Item", "byte level", "string key",
        "float32 x", "uint64 big",
    ])
    value = {"a": 7, "fixed": [1.0, -2.5, 3.25], "bounded": [-1, 2], "names": ["x", "", "yz"], "short": "ok",
             "items": [{"level": 2, "key": "k1", "x": 0.5, "big": 2**40}, {"level": 0, "key": "", "x": -1.0,
                                                                            "big": 3}], "flag": True}
    ours, ref = both("demo_msgs/msg/Demo", text, value)
    assert ours == ref
    decoded = generate_dynamic("demo_msgs/msg/Demo", text)["demo_msgs/msg/Demo"](ours)
    assert decoded.items[0].big == 2**40 and decoded.names == ["x", "", "yz"]


def test_a_ros_message_with_nested_arrays() -> None:
    share = Path(sys.prefix) / "share" / "diagnostic_msgs" / "msg"
    if not share.is_dir():
        pytest.fail("diagnostic_msgs is part of the declared dependencies and must be installed")
    from bha_advisor.bag.bags import schema_text as st

    text = st("diagnostic_msgs/msg/DiagnosticArray")
    value = {"header": {"stamp": {"sec": 5, "nanosec": 6}, "frame_id": "f"},
             "status": [{"level": 1, "name": "n", "message": "m", "hardware_id": "h",
                         "values": [{"key": "k", "value": "v"}, {"key": "k2", "value": ""}]}]}
    ours, ref = both("diagnostic_msgs/msg/DiagnosticArray", text, value)
    assert ours == ref
