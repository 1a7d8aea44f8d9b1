"""Golden advisories: every field of every advisory of a replay, flattened to a JSON row.

Shared by ``tools/make_bags.py --golden`` (which writes tests/golden/synthetic_advisories.json.gz)
and ``tests/test_replay.py`` (which compares a fresh replay with it, advisory by advisory).
Stamps become integer nanoseconds; the header becomes ``header.stamp_ns`` and
``header.frame_id``; the reasons are kept as a list of strings.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path
from typing import Any

from bha_advisor.units import NS_PER_S

GOLDEN_FILE = Path(__file__).resolve().parent / "golden" / "synthetic_advisories.json.gz"


def _stamp_ns(t: Any) -> int:
    return int(t.sec) * NS_PER_S + int(t.nanosec)


def advisory_row(log_time_ns: int, d: Any) -> dict[str, Any]:
    """One decoded Advisory (any object with its fields as attributes) as a flat dict."""
    row: dict[str, Any] = {"log_time_ns": log_time_ns}
    for name in sorted(getattr(type(d), "__slots__", ())):
        value = getattr(d, name)
        if name == "header":
            row["header.stamp_ns"] = _stamp_ns(value.stamp)
            row["header.frame_id"] = value.frame_id
        elif hasattr(value, "sec") and hasattr(value, "nanosec"):
            row[f"{name}_ns"] = _stamp_ns(value)
        elif isinstance(value, (list, tuple)):
            row[name] = [str(v) for v in value]
        else:
            row[name] = value
    return row


def write_golden(rows: list[dict[str, Any]], path: Path = GOLDEN_FILE) -> None:
    """Write the rows column-wise (one list of field names, then one list of values per row)."""
    fields = sorted({k for r in rows for k in r})
    doc = {"advisories": len(rows), "fields": fields, "rows": [[r.get(f) for f in fields] for r in rows]}
    path.parent.mkdir(parents=True, exist_ok=True)
    with gzip.open(path, "wt", encoding="utf-8", compresslevel=9) as fh:
        fh.write(json.dumps(doc, separators=(",", ":")))  # NaN stays NaN (Python's JSON)


def read_golden(path: Path = GOLDEN_FILE) -> list[dict[str, Any]]:
    """The golden rows as dicts."""
    with gzip.open(path, "rt", encoding="utf-8") as fh:
        doc = json.load(fh)
    fields = doc["fields"]
    rows = [dict(zip(fields, values, strict=True)) for values in doc["rows"]]
    assert len(rows) == doc["advisories"]
    return rows
