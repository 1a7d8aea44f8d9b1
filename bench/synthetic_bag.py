"""The 100k-message synthetic bag that the replay and bulk I/O benchmarks share, and
rosbags' read + deserialize of a bag (the reference rate both compare against)."""

from __future__ import annotations

from pathlib import Path

from rosbags.highlevel import AnyReader

from bha_advisor.bag.bags import BagWriter
from bha_advisor.model.dimensional import StationaryModel
from bha_advisor.msgs.messages import INPUT_TOPICS, sample_to_dict
from bha_advisor.twin.simulate import SimulationSpec, simulate

SPEC = SimulationSpec(length_m=840.0, sample_period_s=1.0, dropouts_s=())  # ~100k messages


def write_synthetic_bag(model: StationaryModel, bag: Path) -> int:
    """Simulate :data:`SPEC` with ``model`` into ``bag``; returns the number of input messages."""
    sim = simulate(model, SPEC)
    with BagWriter(bag) as w:
        for s in sim.samples:
            type_name, d = sample_to_dict(s)
            w.write(INPUT_TOPICS[type_name], type_name, d, s.stamp_ns)
    return len(sim.samples)


def read_with_rosbags(bag: Path) -> int:
    """Read and deserialize every message of ``bag`` with rosbags' AnyReader; returns the count."""
    count = 0
    with AnyReader([bag]) as reader:
        for conn, _t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            count += 1
    return count
