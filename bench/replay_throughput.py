"""Offline replay throughput against rosbags' raw read + deserialize, same bag, same run.

Prints the offline replay rate (input messages per second, including decoding, the model
and writing the advisories) for a synthetic bag of >= 100k messages, rosbags' AnyReader
read + deserialize rate of the same bag, and their ratio (target >= 0.5). The two run
interleaved, best of 3 each, timed by the wall clock and by this process's CPU time: on a
machine shared with other jobs the CPU-time ratio is the stable one (the wall-clock ratio
moves with the load between the runs).
"""

from __future__ import annotations

import os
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
        t_replay: list[tuple[float, float]] = []
        t_rosbags: list[tuple[float, float]] = []
        advisories = count = 0
        for _ in range(REPEATS):
            w0, c0 = time.perf_counter(), time.process_time()
            r = replay(bag, Path(tmp) / "out", params, progress=False)
            t_replay.append((time.perf_counter() - w0, time.process_time() - c0))
            advisories = r.advisories
            w0, c0 = time.perf_counter(), time.process_time()
            with AnyReader([bag]) as reader:
                count = 0
                for conn, _t, raw in reader.messages():
                    reader.deserialize(raw, conn.msgtype)
                    count += 1
            t_rosbags.append((time.perf_counter() - w0, time.process_time() - c0))
            assert count == n
    ours = n / min(t for t, _ in t_replay)
    theirs = n / min(t for t, _ in t_rosbags)
    ours_cpu = n / min(c for _, c in t_replay)
    theirs_cpu = n / min(c for _, c in t_rosbags)
    ratio, ratio_cpu = ours / theirs, ours_cpu / theirs_cpu
    print(f"bag: {n} input messages, {advisories} advisories written; load average {os.getloadavg()[0]:.1f}")
    print(f"{'':52}{'wall clock':>16}{'CPU time':>16}")
    print(f"{'offline replay (decode + model + write advisories)':<52}{ours:>12.0f}/s{ours_cpu:>14.0f}/s")
    print(f"{'rosbags AnyReader read + deserialize':<52}{theirs:>12.0f}/s{theirs_cpu:>14.0f}/s")
    verdict = "meets" if ratio_cpu >= RATIO_TARGET else "MISSES"
    print(f"ratio replay / rosbags: wall {ratio:.3f}, CPU {ratio_cpu:.3f} "
          f"({verdict} target >= {RATIO_TARGET})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
