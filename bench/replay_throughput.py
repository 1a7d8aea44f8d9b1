"""Offline replay throughput, both engines, against rosbags' raw read + deserialize, same bag, same run.

Prints, for a synthetic bag of >= 100k input messages, with the calibration off and online
(``calibration.mode``), the input messages per second of the
message engine (every sample through the per-message Advisor, as the node), of the batch
engine (the default: bulk read, ``twin/batch.advise_batch``, bulk encode) and of rosbags'
AnyReader read + deserialize of the same bag, and the ratios (target batch / rosbags >= 0.5).
Every replay includes decoding, the model, writing advisories.mcap and the summary. The
three run interleaved, best of 3 each, timed by the wall clock and by this process's CPU
time: on a machine shared with other jobs the CPU-time ratio is the stable one. Then the
batch engine's stages, timed one by one (best of 3): read, advise, encode, write, score.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from synthetic_bag import read_with_rosbags, write_synthetic_bag

from bha_advisor.bag.bags import BagReadReport, BagWriter
from bha_advisor.bag.bulk import encode_advisories
from bha_advisor.jobs.batch import read_columns, score_columns
from bha_advisor.jobs.replay import ADVISORY_TOPIC, replay
from bha_advisor.msgs.messages import ADVISORY_TYPE
from bha_advisor.params.table import build_from_params, params_from_yaml
from bha_advisor.twin.batch import advise_batch

REPO = Path(__file__).resolve().parents[1]
PARAMS = REPO / "bha_advisor" / "config" / "advisor_params.yaml"
REPEATS = 3
RATIO_TARGET = 0.5
ENGINES = ("message_off", "batch_off", "message_online", "batch_online")  # engine_calibration mode


def _timed(fn: Callable[[], Any]) -> tuple[float, float, Any]:
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - w0, time.process_time() - c0, out


def main() -> int:
    params = params_from_yaml(PARAMS)
    model, settings = build_from_params(params)
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "big.mcap"
        n = write_synthetic_bag(model, bag)

        def rosbags_read() -> int:
            return read_with_rosbags(bag)

        online = {**params, "calibration.mode": "online"}
        runs: dict[str, list[tuple[float, float]]] = {k: [] for k in (*ENGINES, "rosbags")}
        advisories: dict[str, int] = {}
        for _ in range(REPEATS):
            for key in ENGINES:
                engine, mode = key.split("_")
                ps = online if mode == "online" else params
                wall, cpu, r = _timed(lambda e=engine, ps=ps: replay(  # type: ignore[misc]
                    bag, Path(tmp) / e, ps, progress=False, engine=e))
                runs[key].append((wall, cpu))
                advisories[key] = r.advisories
            wall, cpu, count = _timed(rosbags_read)
            runs["rosbags"].append((wall, cpu))
            assert count == n
        assert advisories["message_off"] == advisories["batch_off"]
        assert advisories["message_online"] == advisories["batch_online"]
        online_model, online_settings = build_from_params(online)
        clean_online = advise_batch(online_model, online_settings,
                                    read_columns(bag, BagReadReport(str(bag)))[0]).rows_clean
        rate = {k: (n / min(w for w, _ in v), n / min(c for _, c in v)) for k, v in runs.items()}
        # the batch engine's stages, one by one
        stages: dict[str, list[float]] = {}
        for _ in range(REPEATS):
            wall, _c, (cols, _counts) = _timed(lambda: read_columns(bag, BagReadReport(str(bag))))
            stages.setdefault("read (bag/bulk.read_input_columns)", []).append(wall)
            wall, _c, br = _timed(lambda c=cols: advise_batch(model, settings, c))  # type: ignore[misc]
            stages.setdefault("advise (twin/batch.advise_batch)", []).append(wall)
            wall, _c, data = _timed(lambda b=br: encode_advisories(b.advisories))  # type: ignore[misc]
            stages.setdefault("encode (bag/bulk.encode_advisories)", []).append(wall)

            def write(b: Any = br, d: list[bytes] = data) -> None:
                with BagWriter(Path(tmp) / "stage.mcap") as bw:
                    bw.write_raw_many(ADVISORY_TOPIC, ADVISORY_TYPE, d, b.advisories.stamp_ns)

            wall, _c, _ = _timed(write)
            stages.setdefault("write (BagWriter bulk write_raw_many, zstd)", []).append(wall)
            wall, _c, _ = _timed(lambda b=br: score_columns(b))  # type: ignore[misc]
            stages.setdefault("score (jobs/batch.score_columns)", []).append(wall)
        clean = br.rows_clean
    print(f"bag: {n} input messages, {advisories['batch_off']} advisories written (calibration off), "
          f"{advisories['batch_online']} (online); "
          f"load average {os.getloadavg()[0]:.1f}")
    print(f"{'':52}{'wall clock':>16}{'CPU time':>16}")
    names = {"message_off": "calibration off: --engine message",
             "batch_off": "calibration off: --engine batch (the default)",
             "message_online": "calibration online: --engine message",
             "batch_online": "calibration online: --engine batch",
             "rosbags": "rosbags AnyReader read + deserialize"}
    for k, label in names.items():
        print(f"{label:<52}{rate[k][0]:>12.0f}/s{rate[k][1]:>14.0f}/s")
    for a, b in (("batch_off", "rosbags"), ("message_off", "rosbags"), ("batch_off", "message_off"),
                 ("batch_online", "rosbags"), ("message_online", "rosbags"),
                 ("batch_online", "message_online")):
        rw, rc = rate[a][0] / rate[b][0], rate[a][1] / rate[b][1]
        verdict = ""
        if b == "rosbags" and a.startswith("batch"):
            verdict = f" ({'meets' if rc >= RATIO_TARGET else 'MISSES'} target >= {RATIO_TARGET})"
        print(f"ratio {a} / {b}: wall {rw:.3f}, CPU {rc:.3f}{verdict}")
    print(f"online: {clean_online} of {n} rows in clean runs")
    print(f"batch engine stages, calibration off (best of {REPEATS}, wall; {clean} of {n} rows clean):")
    for name, ts in stages.items():
        best = min(ts)
        print(f"  {name:<46}{best * 1e3:>9.1f} ms {best / n * 1e6:>8.2f} us/input")
    return 0


if __name__ == "__main__":
    sys.exit(main())
