"""The calibration state file: the twin's memory of a well, as YAML, bound to one assembly.

A state belongs to the assembly, bit and model options it was learnt with: the file stores a
SHA-256 of those parameters (:func:`assembly_hash`), and :func:`load_state` refuses a file
of another assembly, a corrupt one (not YAML, duplicate keys, missing or non-finite fields,
a covariance that is not symmetric positive semi-definite) with a one-line
:class:`CalibrationStateError`. The caller then starts from the prior: never silently use
a state that is not this assembly's. The file is read with the strict YAML reader of
:mod:`bha_advisor.io.safeyaml` (safe_load; no duplicate keys, aliases, deep nesting or huge
integers). Writes are atomic (temp file beside the target, then ``os.replace``).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from bha_advisor.errors import BhaAdvisorError, ConfigError, bounded_repr
from bha_advisor.io.safeyaml import parse_yaml
from bha_advisor.twin.calibration import N_PARAMETERS, PARAMETER_NAMES, CalibrationState, Station

FORMAT = "bha_advisor.calibration_state"
VERSION = 1
HASHED_PREFIXES = ("assembly.", "actuator.", "bit.", "model.")  # what makes "the same assembly"
PSD_TOLERANCE = 1e-9  # relative: eigenvalues above -tol * max are accepted as >= 0
MAX_STATE_BYTES = 1 << 20  # a state file is a few kB; refuse anything larger than 1 MiB


class CalibrationStateError(BhaAdvisorError, ValueError):
    """A calibration state file cannot be used: names the file and why."""

    def __init__(self, path: str | Path, reason: str) -> None:
        self.path = str(path)
        self.reason = reason
        super().__init__(f"calibration state {path}: {reason}; starting from the prior")


def assembly_hash(values: Mapping[str, Any]) -> str:
    """SHA-256 of the assembly, actuator, bit and model parameters (hex)."""
    def norm(v: Any) -> Any:  # 25 and 25.0 are the same length, whoever read the file
        return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v

    chosen = {k: norm(values[k]) for k in sorted(values) if k.startswith(HASHED_PREFIXES)}
    return hashlib.sha256(json.dumps(chosen, sort_keys=True).encode()).hexdigest()


def state_to_dict(state: CalibrationState, assembly: str) -> dict[str, Any]:
    """The YAML document of a state (reported parameters for people, internal ones to load)."""
    st = state.last_station
    return {
        "format": FORMAT,
        "version": VERSION,
        "assembly_hash": assembly,
        "parameters": state.parameters(),
        "mean": [float(v) for v in state.mean],
        "covariance": [[float(v) for v in row] for row in state.covariance],
        "md_m": float(state.md_m),
        "last_station": None
        if st is None
        else {
            "md_m": st.md_m,
            "inclination_rad": st.inclination_rad,
            "azimuth_rad": st.azimuth_rad,
            "stamp_ns": int(st.stamp_ns),
        },
        "updates": state.updates,
        "outliers": state.outliers,
        "approximate": state.approximate,
        "skipped": state.skipped,
    }


def write_state(path: str | Path, state: CalibrationState, assembly: str) -> None:
    """Write the state atomically (temp file in the same folder, then os.replace)."""
    target = Path(path)
    text = yaml.safe_dump(state_to_dict(state, assembly), sort_keys=False)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent or Path("."))
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _finite(path: str | Path, name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise CalibrationStateError(path, f"field '{name}' = {value!r} is not a finite number")
    return float(value)


def _count(path: str | Path, doc: dict[str, Any], name: str) -> int:
    v = doc.get(name)
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise CalibrationStateError(path, f"field '{name}' = {v!r} is not a count >= 0")
    return v


def parse_state(doc: Any, path: str | Path, assembly: str) -> CalibrationState:
    """A state from a loaded document. Raises CalibrationStateError."""
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise CalibrationStateError(path, f"not a calibration state (format must be '{FORMAT}')")
    if doc.get("version") != VERSION:
        raise CalibrationStateError(path, f"version {doc.get('version')!r} is not {VERSION}")
    if doc.get("assembly_hash") != assembly:
        raise CalibrationStateError(
            path,
            f"belongs to another assembly (hash {str(doc.get('assembly_hash'))[:12]}"
            f"... is not this assembly's {assembly[:12]}...)",
        )
    mean = doc.get("mean")
    cov = doc.get("covariance")
    if not isinstance(mean, list) or len(mean) != N_PARAMETERS:
        raise CalibrationStateError(
            path, f"field 'mean' must be a list of {N_PARAMETERS} numbers ({', '.join(PARAMETER_NAMES)})"
        )
    if (
        not isinstance(cov, list)
        or len(cov) != N_PARAMETERS
        or not all(isinstance(r, list) and len(r) == N_PARAMETERS for r in cov)
    ):
        raise CalibrationStateError(path, f"field 'covariance' must be {N_PARAMETERS}x{N_PARAMETERS} numbers")
    x = np.array([_finite(path, f"mean[{k}]", v) for k, v in enumerate(mean)])
    p = np.array(
        [[_finite(path, f"covariance[{i}][{j}]", v) for j, v in enumerate(r)] for i, r in enumerate(cov)]
    )
    if not np.allclose(p, p.T, rtol=1e-9, atol=0.0):
        raise CalibrationStateError(path, "field 'covariance' is not symmetric")
    eig = np.linalg.eigvalsh(p)
    if eig[0] < -PSD_TOLERANCE * max(float(eig[-1]), 0.0) or eig[-1] <= 0.0:
        raise CalibrationStateError(
            path, f"field 'covariance' is not positive semi-definite (eigenvalue {float(eig[0]):.3g})"
        )
    md = doc.get("md_m")
    md_m = math.nan if md is None or (isinstance(md, float) and math.isnan(md)) else _finite(path, "md_m", md)
    st_doc = doc.get("last_station")
    station = None
    if st_doc is not None:
        if not isinstance(st_doc, dict):
            raise CalibrationStateError(path, "field 'last_station' must be a mapping or null")
        stamp = st_doc.get("stamp_ns")
        if isinstance(stamp, bool) or not isinstance(stamp, int):
            raise CalibrationStateError(path, f"field 'last_station.stamp_ns' = {stamp!r} is not an integer")
        inc = _finite(path, "last_station.inclination_rad", st_doc.get("inclination_rad"))
        if not 0.0 <= inc <= math.pi:
            raise CalibrationStateError(
                path, f"field 'last_station.inclination_rad' = {inc!r} outside [0, pi]"
            )
        station = Station(
            _finite(path, "last_station.md_m", st_doc.get("md_m")),
            inc,
            _finite(path, "last_station.azimuth_rad", st_doc.get("azimuth_rad")),
            stamp,
        )
    return CalibrationState(
        x,
        p,
        md_m,
        station,
        _count(path, doc, "updates"),
        _count(path, doc, "outliers"),
        _count(path, doc, "approximate"),
        _count(path, doc, "skipped"),
    )


def load_state(path: str | Path, assembly: str) -> CalibrationState:
    """Read a state file of this assembly. Raises CalibrationStateError (never anything else)."""
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise CalibrationStateError(path, f"cannot be read ({exc.strerror or exc})") from None
    if len(raw) > MAX_STATE_BYTES:
        raise CalibrationStateError(path, f"{len(raw)} bytes is larger than {MAX_STATE_BYTES} (not a state)")
    try:
        doc = parse_yaml(raw.decode("utf-8"), source=str(path))
    except UnicodeDecodeError as exc:
        raise CalibrationStateError(path, f"is not valid YAML ({exc.reason} at byte {exc.start})") from None
    except ConfigError as exc:
        raise CalibrationStateError(path, f"is not valid YAML ({_yaml_problem(exc)})") from None
    return parse_state(doc, path, assembly)


def _yaml_problem(exc: ConfigError) -> str:
    """What :func:`~bha_advisor.io.safeyaml.parse_yaml` refused, without the file name again."""
    if exc.reason == "not valid YAML":  # a syntax error: the parser's problem and where
        return f"{bounded_repr(exc.value)} at {exc.key}"
    return f"{exc.reason}: key {bounded_repr(exc.key)} = {bounded_repr(exc.value)}"
