"""Offline batch replay: a bag read into columns, advised in blocks, scored and written in bulk.

The same outputs as the per-message replay of :mod:`bha_advisor.jobs.replay` (which owns the
folder handling, the shared set-up and the summary), byte for byte but ``elapsed_s``:
``advisories.mcap``, ``summary.json``, ``summary.txt`` and the calibration state. The
advisories come from :func:`bha_advisor.twin.batch.advise_batch`; the flag and status counts
and the interval scores are computed from its columns.
"""

from __future__ import annotations

import itertools
import sys
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from bha_advisor.bag.bags import BagReadReport, BagWriter
from bha_advisor.bag.bulk import encode_advisories, read_input_columns
from bha_advisor.jobs.replay import (
    _FLAG_BITS,
    ADVISORY_TOPIC,
    PROGRESS_MIN_MESSAGES,
    IntervalScore,
    ReplayResult,
    _Progress,
    _read_report,
    _setup,
    finish,
    load_inputs,
    section_of,
)
from bha_advisor.msgs.messages import ADVISORY_TYPE, header_dict, time_dict
from bha_advisor.twin.advisor import Status
from bha_advisor.twin.batch import ADVISORY_FLOAT, BatchResult, advise_batch
from bha_advisor.twin.columns import (
    ADVISORY_BOOL,
    ADVISORY_STAMPS,
    ADVISORY_UINT8,
    ADVISORY_UINT32,
    AdvisoryColumns,
    InputColumns,
)


def read_columns(bag: str | Path, report: BagReadReport) -> tuple[InputColumns, dict[str, int]]:
    """The bag's input samples as columns (replay order) and the message counts per topic.

    The bulk reader :func:`bha_advisor.bag.bulk.read_input_columns` (equal to
    ``jobs.replay.load_inputs``, tested there).
    """
    cols, counts = read_input_columns(bag, report)
    return cols, dict(counts)


def read_columns_per_message(bag: str | Path, report: BagReadReport) -> tuple[InputColumns, dict[str, int]]:
    """As :func:`read_columns`, by the per-message reader (for tests and the bench)."""
    samples, counts = load_inputs(bag, report)
    return InputColumns.from_samples(samples), dict(counts)


def _field_rows(cols: AdvisoryColumns) -> list[dict[str, Any]]:
    """Each advisory as the dict ``msgs/messages.advisory_fields`` gives (for the row encoder)."""
    lists: dict[str, list[Any]] = {n: cols.numbers[n].tolist() for n in
                                   (*ADVISORY_FLOAT, *ADVISORY_UINT8, *ADVISORY_UINT32, *ADVISORY_BOOL,
                                    *ADVISORY_STAMPS)}
    stamps = cols.stamp_ns.tolist()
    out = []
    for i, stamp in enumerate(stamps):
        d: dict[str, Any] = {
            "header": header_dict(stamp), "status": lists["status"][i],
            "validity_mask": lists["validity_mask"][i],
            "reasons": list(cols.reasons[i]), "formulation": cols.strings["formulation"][i],
            "upper_condition": cols.strings["upper_condition"][i],
        }
        for name in ADVISORY_FLOAT:
            d[name] = lists[name][i]
        d["tendency"] = cols.strings["tendency"][i]
        d["region"] = lists["region"][i]
        d["recommended_force_clamped"] = lists["recommended_force_clamped"][i]
        for name in ADVISORY_STAMPS:
            d[name] = time_dict(lists[name][i])
        d["calibration_mode"] = cols.strings["calibration_mode"][i]
        d["recommended_3d_clamped"] = lists["recommended_3d_clamped"][i]
        d["calibration_updates"] = lists["calibration_updates"][i]
        d["calibration_outliers"] = lists["calibration_outliers"][i]
        out.append(d)
    return out


def write_advisories(path: Path, cols: AdvisoryColumns) -> None:
    """Write the advisory columns as Advisory messages on ADVISORY_TOPIC (log time = stamp).

    Encoded in bulk by :func:`bha_advisor.bag.bulk.encode_advisories` (byte-identical to the
    per-message encoder) and laid out in bulk by ``BagWriter.write_raw_many`` (the
    file the per-message writer writes); tested in tests/test_bulk_io.py and, through whole
    replays, tests/test_batch_replay.py.
    """
    with BagWriter(path) as writer:
        writer.write_raw_many(ADVISORY_TOPIC, ADVISORY_TYPE, encode_advisories(cols), cols.stamp_ns)


def write_advisories_per_row(path: Path, cols: AdvisoryColumns) -> None:
    """As :func:`write_advisories`, each row encoded by the per-message encoder (reference)."""
    with BagWriter(path) as writer:
        for stamp, d in zip(cols.stamp_ns.tolist(), _field_rows(cols), strict=True):
            writer.write(ADVISORY_TOPIC, ADVISORY_TYPE, d, stamp)


def score_columns(br: BatchResult) -> tuple[dict[str, int], dict[str, int], list[IntervalScore]]:
    """Flag and status counts and the interval scores of the published advisories.

    The same as the per-message replay's, counted the same way: the dicts in the order of the
    first advisory raising each key, the interval means summed in order by ``sum``.
    """
    cols = br.advisories
    mask = cols.numbers["validity_mask"].astype(np.int64)
    first: list[tuple[int, int, str, int]] = []
    for pos, (name, bit) in enumerate(_FLAG_BITS):
        hit = (mask & bit) != 0
        n = int(np.count_nonzero(hit))
        if n:
            first.append((int(np.argmax(hit)), pos, name, n))
    flags = {name: n for _, _, name, n in sorted(first)}
    status_codes = cols.numbers["status"]
    st: list[tuple[int, str, int]] = []
    for s in Status:
        hit = status_codes == int(s)
        n = int(np.count_nonzero(hit))
        if n:
            st.append((int(np.argmax(hit)), s.name, n))
    status = {name: n for _, name, n in sorted(st)}
    md = cols.numbers["survey_md_m"]
    has_survey = ~np.isnan(md)  # a survey in use has a finite md (else it was rejected)
    rows = np.flatnonzero(has_survey)
    intervals: list[IntervalScore] = []
    if rows.size:
        smd = md[rows]
        change = np.ones(rows.size, dtype=np.bool_)
        change[1:] = smd[1:] != smd[:-1]
        starts = rows[change].tolist()
        used = br.has_prediction & has_survey
        rate = cols.numbers["build_rate_deg_per_30m"]
        force_n = cols.numbers["force_n"]
        force = np.where(np.isnan(force_n), 0.0, force_n)  # NaN: steering never received, 0 N
        measured = cols.numbers["measured_build_rate_deg_per_30m"].tolist()
        mdl = md.tolist()
        for a, b in itertools.pairwise(starts):
            sel = used[a:b]
            if not sel.any():
                continue
            rates = rate[a:b][sel].tolist()
            forces = force[a:b][sel].tolist()
            mean_f = sum(forces) / len(forces)
            intervals.append(IntervalScore(mdl[a], mdl[b], measured[b], sum(rates) / len(rates), mean_f,
                                           section_of(mean_f)))
    return flags, status, intervals


def replay_batch_into(
    bag: str | Path,
    out_dir: str | Path,
    params: dict[str, Any] | None = None,
    *,
    progress: bool | None = None,
    stream: TextIO = sys.stderr,
    advisories_name: str = "advisories.mcap",
    calibration_state: str | Path | None = None,
    state_out: str | Path | None = None,
    reader: Callable[[str | Path, BagReadReport], tuple[InputColumns, dict[str, int]]] = read_columns,
) -> ReplayResult:
    """The batch replay, writing into ``out_dir`` (the staging folder of ``jobs.replay.replay``).

    ``progress``: a progress bar of the rows advised, as the message engine's (None: on a
    terminal, for long bags).
    """
    setup = _setup(bag, out_dir, params, calibration_state, stream)
    report = BagReadReport(str(bag))
    t = time.perf_counter()
    inputs, counts = reader(bag, report)
    stage = {"read_s": time.perf_counter() - t}
    result = _read_report(bag, report, Counter(counts), len(inputs), stream)
    t = time.perf_counter()
    n = len(inputs)
    show = (n >= PROGRESS_MIN_MESSAGES and stream.isatty()) if progress is None else progress
    bar = _Progress(n, stream, show) if show else None
    br = advise_batch(setup.model, setup.settings, inputs, setup.start,
                      on_progress=bar.update if bar is not None else None)
    stage["advise_s"] = time.perf_counter() - t
    t = time.perf_counter()
    write_advisories(setup.out / advisories_name, br.advisories)
    stage["write_s"] = time.perf_counter() - t
    t = time.perf_counter()
    result.advisories = len(br.advisories)
    result.flags, result.status, result.intervals = score_columns(br)
    stage["score_s"] = time.perf_counter() - t
    br.stage_s.update(stage)
    return finish(result, setup, br.twin, state_out)
