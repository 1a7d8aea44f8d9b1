"""Bulk I/O (bag/bulk.py) against the per-message path and rosbags, side by side in one run.

For the synthetic bag of ~100k input messages that bench/replay_throughput.py builds, prints
the rates (messages per second, wall clock and this process's CPU time, best of 3,
interleaved) of:

- reading the inputs: ``jobs.replay.load_inputs`` (per message), ``bag.bulk.read_input_columns``
  (bulk), and rosbags' AnyReader read + deserialize;
- encoding and writing that bag's advisories (from a per-message replay of it):
  ``BagWriter.write`` per message against ``encode_advisories`` + ``BagWriter.write_raw_many``.
  The two files are checked to be byte-identical.

On a machine shared with other jobs the CPU-time figures are the stable ones.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from synthetic_bag import read_with_rosbags, write_synthetic_bag

from bha_advisor.bag.bags import BagReadReport, BagWriter, decode, read_messages
from bha_advisor.bag.bulk import encode_advisories, read_input_columns
from bha_advisor.jobs.replay import ADVISORY_TOPIC, load_inputs, replay
from bha_advisor.msgs.messages import ADVISORY_TYPE
from bha_advisor.params.table import build_from_params, params_from_yaml
from bha_advisor.twin.columns import (
    ADVISORY_BOOL,
    ADVISORY_STAMPS,
    ADVISORY_STRINGS,
    ADVISORY_UINT8,
    ADVISORY_UINT32,
    AdvisoryColumns,
    InputColumns,
)
from bha_advisor.units import NS_PER_S

REPO = Path(__file__).resolve().parents[1]
PARAMS = REPO / "bha_advisor" / "config" / "advisor_params.yaml"
REPEATS = 3


def _best(runs: dict[str, Callable[[], Any]]) -> dict[str, tuple[float, float]]:
    """{name: (best wall s, best CPU s)}, the runs interleaved REPEATS times."""
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in runs}
    for _ in range(REPEATS):
        for name, fn in runs.items():
            w0, c0 = time.perf_counter(), time.process_time()
            fn()
            times[name].append((time.perf_counter() - w0, time.process_time() - c0))
    return {k: (min(w for w, _ in v), min(c for _, c in v)) for k, v in times.items()}


def _columns(msgs: list[Any]) -> tuple[AdvisoryColumns, list[dict[str, Any]]]:
    """The advisories of a bag as AdvisoryColumns and as the field dicts the writer takes."""
    dicts: list[dict[str, Any]] = []
    for m in msgs:
        o = decode(ADVISORY_TYPE, m.data, m.schema)
        d = {k: getattr(o, k) for k in o.__slots__} if hasattr(o, "__slots__") else dict(vars(o))
        d = {k: v for k, v in d.items() if not k.startswith("_")}
        d["header"] = {"stamp": {"sec": o.header.stamp.sec, "nanosec": o.header.stamp.nanosec},
                       "frame_id": o.header.frame_id}
        for k in ADVISORY_STAMPS:
            d[k] = {"sec": getattr(o, k).sec, "nanosec": getattr(o, k).nanosec}
        d["reasons"] = list(o.reasons)
        dicts.append(d)
    skip = {"header", "reasons", *ADVISORY_STRINGS}
    numbers: dict[str, np.ndarray] = {}
    for k in dicts[0]:
        if k in skip:
            continue
        vals = [d[k] for d in dicts]
        if k in ADVISORY_STAMPS:
            numbers[k] = np.array([v["sec"] * NS_PER_S + v["nanosec"] for v in vals], np.int64)
        elif k in ADVISORY_UINT8:
            numbers[k] = np.array(vals, np.uint8)
        elif k in ADVISORY_UINT32:
            numbers[k] = np.array(vals, np.uint32)
        elif k in ADVISORY_BOOL:
            numbers[k] = np.array(vals, bool)
        else:
            numbers[k] = np.array(vals, np.float64)
    stamps = np.array([d["header"]["stamp"]["sec"] * NS_PER_S + d["header"]["stamp"]["nanosec"]
                       for d in dicts], np.int64)
    cols = AdvisoryColumns(stamps, numbers, {k: [d[k] for d in dicts] for k in ADVISORY_STRINGS},
                           [tuple(d["reasons"]) for d in dicts])
    return cols, dicts


def main() -> int:
    params = params_from_yaml(PARAMS)
    model, _ = build_from_params(params)
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "big.mcap"
        n = write_synthetic_bag(model, bag)

        def rosbags_read() -> int:
            return read_with_rosbags(bag)

        reads = _best({
            "load_inputs (per message)": lambda: load_inputs(bag, BagReadReport(str(bag))),
            "read_input_columns (bulk)": lambda: read_input_columns(bag, BagReadReport(str(bag))),
            "rosbags AnyReader read + deserialize": rosbags_read,
        })
        ref_rep, bulk_rep = BagReadReport(str(bag)), BagReadReport(str(bag))
        samples, _ = load_inputs(bag, ref_rep)
        cols_in, _ = read_input_columns(bag, bulk_rep)
        ref_cols = InputColumns.from_samples(samples)
        assert ref_rep == bulk_rep and all(  # the same columns, NaN-aware (bit for bit)
            np.array_equal(np.asarray(getattr(ref_cols, k)).view(np.uint8),
                           np.asarray(getattr(cols_in, k)).view(np.uint8))
            for k in ("kind", "stamp_ns", "value0", "value1", "value2"))

        replay(bag, Path(tmp) / "out", params, progress=False)
        msgs = list(read_messages(Path(tmp) / "out" / "advisories.mcap"))
        cols, dicts = _columns(msgs)
        logs = [m.log_time_ns for m in msgs]
        one, many = Path(tmp) / "one.mcap", Path(tmp) / "many.mcap"

        def per_message() -> None:
            with BagWriter(one) as w:
                for d, t in zip(dicts, logs, strict=True):
                    w.write(ADVISORY_TOPIC, ADVISORY_TYPE, d, t)

        def bulk() -> None:
            with BagWriter(many) as w:
                w.write_raw_many(ADVISORY_TOPIC, ADVISORY_TYPE, encode_advisories(cols), cols.stamp_ns)

        def encode_only() -> None:
            encode_advisories(cols)

        writes = _best({"BagWriter.write per message (encode + write)": per_message,
                        "encode_advisories + write_raw_many (bulk)": bulk,
                        "  of which encode_advisories": encode_only})
        assert one.read_bytes() == many.read_bytes() == (Path(tmp) / "out" / "advisories.mcap").read_bytes()

    print(f"bag: {n} input messages, {len(msgs)} advisories; load average {os.getloadavg()[0]:.1f}")
    print(f"{'':52}{'wall clock':>16}{'CPU time':>16}")
    for title, rows, count in (("read the inputs", reads, n),
                               ("encode + write the advisories", writes, len(msgs))):
        print(title)
        for name, (wall, cpu) in rows.items():
            print(f"  {name:<50}{count / wall:>12.0f}/s{count / cpu:>14.0f}/s")
    per_read, bulk_read, rosbags = (reads[k][1] for k in reads)
    print(f"CPU ratios: bulk read / per-message read {per_read / bulk_read:.1f}x, "
          f"bulk read / rosbags {rosbags / bulk_read:.2f}x")
    per_write, bulk_write, _ = (writes[k][1] for k in writes)
    print(f"CPU ratio: bulk encode + write / per message {per_write / bulk_write:.1f}x "
          "(files byte-identical)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
