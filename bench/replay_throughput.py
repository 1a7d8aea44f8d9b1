"""Offline replay throughput against rosbags' raw read + deserialize, same bag, same run.

Prints the offline replay rate (input messages per second, including decoding, the model
and writing the advisories) for a synthetic bag of >= 100k messages, rosbags' AnyReader
read + deserialize rate of the same bag, and their ratio (target >= 0.5). Best of 3.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from rosbags.highlevel import AnyReader

from bha_advisor.io.bags import BagWriter
from bha_advisor.io.messages import INPUT_TOPICS, sample_to_dict
from bha_advisor.io.params import build_from_params, params_from_yaml
from bha_advisor.io.simulate import SimulationSpec, simulate
from bha_advisor.jobs.replay import replay

REPO = Path(__file__).resolve().parents[1]
PARAMS = REPO / "bha_advisor" / "config" / "advisor_params.yaml"
REPEATS = 3
RATIO_TARGET = 0.5


def main() -> int:
    params = params_from_yaml(PARAMS)
    model, _ = build_from_params(params)
    spec = SimulationSpec(length_m=840.0, sample_period_s=1.0, dropouts_s=())  # ~100k messages
    sim = simulate(model, spec)
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "big.mcap"
        with BagWriter(bag) as w:
            for s in sim.samples:
                type_name, d = sample_to_dict(s)
                w.write(INPUT_TOPICS[type_name], type_name, d, s.stamp_ns)
        n = len(sim.samples)
        t_replay = []
        advisories = 0
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            r = replay(bag, Path(tmp) / "out", params, progress=False)
            t_replay.append(time.perf_counter() - t0)
            advisories = r.advisories
        t_rosbags = []
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            with AnyReader([bag]) as reader:
                count = 0
                for conn, _t, raw in reader.messages():
                    reader.deserialize(raw, conn.msgtype)
                    count += 1
            t_rosbags.append(time.perf_counter() - t0)
        assert count == n
    ours = n / min(t_replay)
    theirs = n / min(t_rosbags)
    ratio = ours / theirs
    print(f"bag: {n} input messages, {advisories} advisories written")
    print(f"offline replay (decode + model + write advisories): {ours:10.0f} msg/s ({min(t_replay):.2f} s)")
    print(f"rosbags AnyReader read + deserialize:              {theirs:10.0f} msg/s ({min(t_rosbags):.2f} s)")
    print(f"ratio replay / rosbags: {ratio:.3f} ({'meets' if ratio >= RATIO_TARGET else 'MISSES'} "
          f"target >= {RATIO_TARGET})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
