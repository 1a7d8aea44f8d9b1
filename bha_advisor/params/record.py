"""Which assembly a run used: the record a replay's ``summary.json`` keeps of its parameters.

The record names the params file and the SHA-256 of its bytes, lists the assembly (every
parameter of the assembly, actuator, bit and model sections, with its unit and whether the
file gave it), its hash (the one a calibration state is bound to), the calibration state
the run started from (or why it did not) and what the projected TVDs are measured from.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from bha_advisor.params.calibration_state import (
    HASHED_PREFIXES,
    CalibrationStateError,
    assembly_hash,
    load_state,
)
from bha_advisor.params.table import PARAMS, ParamsFile, defaults, tvd_datum_text
from bha_advisor.twin.calibration import CalibrationState

RECORD_KEY = "params"  # the block of summary.json holding the record


def full_values(params: Mapping[str, Any] | None) -> dict[str, Any]:
    """Every parameter: the given ones over the defaults."""
    return {**defaults(), **(params or {})}


def load_fitting_state(path: str | Path, params: Mapping[str, Any] | None) -> CalibrationState:
    """The calibration state at ``path`` if it belongs to the assembly of ``params``.

    Raises:
        CalibrationStateError: the file is of another assembly, corrupt or tampered (names it).
    """
    return load_state(path, assembly_hash(full_values(params)))


def params_record(params: Mapping[str, Any] | None, calibration_state: str | Path | None = None,
                  state_loaded: bool = False, calibration_mode: str = "off") -> dict[str, Any]:
    """The record of a run's parameters (JSON-ready).

    ``params`` is what the run was given: a :class:`~bha_advisor.params.table.ParamsFile`
    names its file and hash; a plain mapping is recorded as given in memory (``file`` null).
    ``state_loaded`` says whether ``calibration_state`` was loaded; it is used only with
    ``calibration_mode`` online.
    """
    state_used = state_loaded and calibration_mode == "online"
    values = full_values(params)
    given = set(params or {})
    state: dict[str, Any] | None = None
    if calibration_state is not None:
        state = {"path": str(calibration_state), "used": state_used}
        if not state_used:
            state["why_not"] = _why_not(calibration_state, params, calibration_mode)
    return {
        "file": params.path if isinstance(params, ParamsFile) else None,
        "sha256": params.sha256 if isinstance(params, ParamsFile) else None,
        "assembly_hash": assembly_hash(values),
        "assembly": {p.name: {"value": values[p.name], "unit": p.unit, "given": p.name in given}
                     for p in PARAMS if p.name.startswith(HASHED_PREFIXES)},
        "calibration_state": state,
        "tvd_datum": tvd_datum_text(str(values["projection.tvd_datum"]),
                                    float(values["projection.tie_in_tvd_m"])),
    }


def _why_not(path: str | Path, params: Mapping[str, Any] | None, mode: str) -> str:
    if mode != "online":
        return f"calibration.mode is {mode}: the advisories are the physics only"
    try:
        load_fitting_state(path, params)
    except CalibrationStateError as exc:
        return f"{exc.reason}: the prior was used"
    return "not loaded: the prior was used"


def describe(record: Mapping[str, Any]) -> str:
    """One line naming the params file of a record, its hash and the state used."""
    file = record.get("file") or "the built-in defaults (no file)"
    sha = record.get("sha256")
    line = f"params: {file}" + (f" (sha256 {str(sha)[:12]}...)" if sha else "")
    state = record.get("calibration_state")
    if isinstance(state, Mapping):
        line += f"; calibration state {state.get('path')}"
        line += "" if state.get("used") else f" not used ({state.get('why_not')})"
    return line


def assembly_rows(record: Mapping[str, Any] | None) -> list[tuple[str, str]]:
    """The record as table rows for a report: the file line, then each parameter with its unit
    (a default the file did not give is marked). Empty without a record."""
    if not isinstance(record, Mapping) or not isinstance(record.get("assembly"), Mapping):
        return []
    rows = [("params", _bounded(describe(record)))]
    for name, p in list(record["assembly"].items())[:MAX_ROWS]:  # a summary.json may be anyone's
        if not isinstance(p, Mapping):
            continue
        unit = "" if p.get("unit") in ("", "1", "bool") else f" {_bounded(p.get('unit'))}"
        value = p.get("value")
        shown = repr(value) if isinstance(value, (int, float)) else _bounded(value)
        rows.append((_bounded(name), f"{shown}{unit}" + ("" if p.get("given") else " (default)")))
    return rows


MAX_ROWS = 100  # rows of a record shown (the table has about 25)
MAX_TEXT = 200  # characters of one value shown


def _bounded(value: object) -> str:
    text = value if isinstance(value, str) else repr(value)
    return text if len(text) <= MAX_TEXT else text[:MAX_TEXT] + "..."
