"""Offline replay throughput against rosbags' raw read + deserialize, same bag, same run.

Prints, for a synthetic bag of >= 100k input messages, with the calibration off and online
(``calibration.mode``), the input messages per second of ``bha-advisor replay`` (bulk read,
:func:`bha_advisor.twin.rows.advise_rows`, bulk encode and write, the summary) and of
rosbags' AnyReader read + deserialize of the same bag, and the ratios (target >= 0.5), and,
for scale, the node's advisor fed one sample at a time (``Advisor.on_*``, the live path).
The runs are interleaved, best of 3 each, timed by the wall clock and by this process's CPU
time: on a machine shared with other jobs the CPU-time ratio is the stable one. Then the
replay's stages, timed one by one (best of 3): read, advise, encode, write, score.
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from synthetic_bag import read_with_rosbags, write_synthetic_bag

from bha_advisor.bag.bags import BagReadReport, BagWriter
from bha_advisor.bag.bulk import encode_advisories, read_input_columns
from bha_advisor.jobs.replay import ADVISORY_TOPIC, feed, replay, score_columns
from bha_advisor.msgs.messages import ADVISORY_TYPE
from bha_advisor.params.table import build_from_params, params_from_yaml
from bha_advisor.twin.advisor import Advisor
from bha_advisor.twin.rows import advise_rows

REPO = Path(__file__).resolve().parents[1]
PARAMS = REPO / "bha_advisor" / "config" / "advisor_params.yaml"
REPEATS = 3
RATIO_TARGET = 0.5
MODES = ("off", "online")


def _timed(fn: Callable[[], Any]) -> tuple[float, float, Any]:
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - w0, time.process_time() - c0, out


def main() -> int:
    params = params_from_yaml(PARAMS)
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "big.mcap"
        n = write_synthetic_bag(build_from_params(params)[0], bag)
        by_mode = {mode: {**params, "calibration.mode": mode} for mode in MODES}
        runs: dict[str, list[tuple[float, float]]] = {k: [] for k in (*MODES, "rosbags")}
        advisories: dict[str, int] = {}
        for _ in range(REPEATS):
            for mode in MODES:
                wall, cpu, r = _timed(lambda m=mode: replay(  # type: ignore[misc]
                    bag, Path(tmp) / m, by_mode[m], progress=False))
                runs[mode].append((wall, cpu))
                advisories[mode] = r.advisories
            wall, cpu, count = _timed(lambda: read_with_rosbags(bag))
            runs["rosbags"].append((wall, cpu))
            assert count == n
        rate = {k: (n / min(w for w, _ in v), n / min(c for _, c in v)) for k, v in runs.items()}
        cols, _counts = read_input_columns(bag, BagReadReport(str(bag)))
        samples = cols.samples()
        node: dict[str, float] = {}
        for mode in MODES:
            model, settings = build_from_params(by_mode[mode])
            _w, cpu, _ = _timed(lambda m=model, s=settings: feed(  # type: ignore[misc]
                Advisor(m, s), samples, lambda _a: None))
            node[mode] = n / cpu
        # the stages, one by one
        stages: dict[str, dict[str, list[float]]] = {}
        for mode in MODES:
            model, settings = build_from_params(by_mode[mode])
            st = stages.setdefault(mode, {})
            for _ in range(REPEATS):
                _w, cpu, (cols, _counts) = _timed(lambda: read_input_columns(bag, BagReadReport(str(bag))))
                st.setdefault("read (bag/bulk.read_input_columns)", []).append(cpu)
                _w, cpu, rows = _timed(lambda c=cols, m=model, s=settings: advise_rows(  # type: ignore[misc]
                    m, s, c))
                st.setdefault("advise (twin/rows.advise_rows)", []).append(cpu)
                _w, cpu, data = _timed(lambda r=rows: encode_advisories(r.advisories))  # type: ignore[misc]
                st.setdefault("encode (bag/bulk.encode_advisories)", []).append(cpu)

                def write(r: Any = rows, d: list[bytes] = data) -> None:
                    with BagWriter(Path(tmp) / "stage.mcap") as bw:
                        bw.write_raw_many(ADVISORY_TOPIC, ADVISORY_TYPE, d, r.advisories.stamp_ns)

                _w, cpu, _ = _timed(write)
                st.setdefault("write (BagWriter bulk write_raw_many, zstd)", []).append(cpu)
                _w, cpu, _ = _timed(lambda r=rows: score_columns(r))  # type: ignore[misc]
                st.setdefault("score (jobs/replay.score_columns)", []).append(cpu)
    print(f"bag: {n} input messages, {advisories['off']} advisories written (calibration off), "
          f"{advisories['online']} (online)")
    print(f"{'':52}{'wall clock':>16}{'CPU time':>16}")
    names = {"off": "replay, calibration off", "online": "replay, calibration online",
             "rosbags": "rosbags AnyReader read + deserialize"}
    for k, label in names.items():
        print(f"{label:<52}{rate[k][0]:>12.0f}/s{rate[k][1]:>14.0f}/s")
    for mode in MODES:
        print(f"{'the node advisor, one sample at a time, ' + mode:<52}{'':>16}{node[mode]:>14.0f}/s")
    for mode in MODES:
        rw, rc = rate[mode][0] / rate["rosbags"][0], rate[mode][1] / rate["rosbags"][1]
        verdict = f" ({'meets' if rc >= RATIO_TARGET else 'MISSES'} target >= {RATIO_TARGET})"
        print(f"ratio replay {mode} / rosbags: wall {rw:.3f}, CPU {rc:.3f}{verdict}")
    for mode in MODES:
        print(f"replay stages, calibration {mode} (best of {REPEATS}, CPU time):")
        for name, ts in stages[mode].items():
            best = min(ts)
            print(f"  {name:<46}{best * 1e3:>9.1f} ms {best / n * 1e6:>8.2f} us/input")
    return 0


if __name__ == "__main__":
    sys.exit(main())
