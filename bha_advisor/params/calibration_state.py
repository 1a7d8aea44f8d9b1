"""The calibration state file: the twin's memory of a well, as YAML, bound to one assembly.

A state belongs to the assembly, bit and model options it was learnt with: the file stores a
SHA-256 of those parameters (:func:`assembly_hash`), and :func:`load_state` refuses a file
of another assembly, a corrupt one (not YAML, duplicate keys, missing or non-finite fields,
a covariance that is not symmetric positive semi-definite, a negative variance) or a
tampered one (parameters or sigmas beyond :data:`MAX_ABS_GAIN` /
:data:`MAX_ABS_BIAS_DEG_PER_30M`, counts beyond :data:`MAX_COUNT`, depths beyond the
deepest plausible well, a human-readable ``parameters`` block that disagrees with the
machine ``mean`` and ``covariance``) with a one-line :class:`CalibrationStateError` naming
the file and the field. The caller then starts from the prior: never silently use a state
that is not this assembly's.

The path is opened only if it is a regular file (:func:`bha_advisor.io.files.read_bounded`:
never blocking on a FIFO), and refused above :data:`MAX_STATE_BYTES` before a byte is read.
The file is read with the strict YAML reader of :mod:`bha_advisor.params.safeyaml` (safe_load;
no duplicate keys, aliases, deep nesting or huge integers). Writes are atomic (temp file
beside the target, then ``os.replace``), and :func:`write_state` replaces only what is
absent or already a calibration state (:func:`check_state_target`): never a bag, a folder
or anything else of the user's.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from bha_advisor.errors import BhaAdvisorError, ConfigError, bounded_repr
from bha_advisor.io.atomic import write_text
from bha_advisor.io.files import InputFileError, read_bounded
from bha_advisor.params.safeyaml import parse_yaml
from bha_advisor.twin.calibration import (
    LOG_SCORE_CAP,
    REPORT_SCALE,
    CalibrationState,
    FilterBank,
    Station,
)
from bha_advisor.twin.calibration_names import N_PARAMETERS, PARAMETER_NAMES
from bha_advisor.twin.limits import AZIMUTH_MAX_RAD, MAX_MD_M

FORMAT = "bha_advisor.calibration_state"
VERSION = 1
HASHED_PREFIXES = ("assembly.", "actuator.", "bit.", "model.")  # what makes "the same assembly"
PSD_TOLERANCE = 1e-9  # relative: eigenvalues above -tol * max are accepted as >= 0
MAX_STATE_BYTES = 1 << 20  # a state file is a few kB; refuse anything larger than 1 MiB
MAX_ABS_GAIN = 100.0  # |steering_gain|, |gravity_gain| and their sigmas: a model off by 100x is no model
MAX_ABS_BIAS_DEG_PER_30M = 100.0  # deg/30 m: |biases| and their sigmas (no assembly builds that)
MAX_COUNT = 2**32 - 1  # updates, outliers, ...: bha_advisor_msgs/CalibrationState carries them as uint32
MAX_STAMP_NS = (2**31) * 1_000_000_000 - 1  # the last builtin_interfaces/Time (sec is an int32)
PARAMETERS_RTOL = 1e-9  # the ``parameters`` block agrees with ``mean``/``covariance`` within this
_LIMITS = (MAX_ABS_GAIN, MAX_ABS_GAIN, MAX_ABS_BIAS_DEG_PER_30M, MAX_ABS_BIAS_DEG_PER_30M)  # reported units


class CalibrationStateError(BhaAdvisorError, ValueError):
    """A calibration state file cannot be used: names the file, why, and what happens instead."""

    def __init__(self, path: str | Path, reason: str, consequence: str = "starting from the prior") -> None:
        self.path = str(path)
        self.reason = reason
        super().__init__(f"calibration state {path}: {reason}; {consequence}")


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
        "rejected": state.rejected,
        "average_log_score": [float(v) for v in state.average_log_score],
        **({} if state.bank is None else {"estimator": _bank_to_dict(state.bank)}),
    }


def _bank_to_dict(bank: FilterBank) -> dict[str, Any]:
    return {
        "bias_noise_grid_deg_per_30m_per_sqrt_m": [float(v) for v in bank.q_deg_per_30m_per_sqrt_m],
        "selected": int(bank.selected),
        "filters": [
            {"mean": [float(v) for v in m], "covariance": [[float(v) for v in r] for r in c],
             "log_likelihood": float(ll)}
            for m, c, ll in zip(bank.means, bank.covariances, bank.log_likelihood, strict=True)
        ],
    }


def check_state_target(path: str | Path, assembly: str | None = None) -> None:
    """Raise CalibrationStateError unless ``path`` may be written: in a folder that exists and
    can be written, and absent or a regular file (not a symbolic link) that holds a calibration
    state (of ``assembly``, when given).

    Nothing is changed: the file is read (bounded, never blocking), not moved.
    """
    p = Path(path)
    keep = "not overwritten (nothing was moved)"
    folder = p.parent
    if not folder.is_dir():
        why = "does not exist" if not os.path.lexists(folder) else "is not a folder"
        raise CalibrationStateError(p, f"cannot be written: the folder {folder} {why}", "nothing written")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise CalibrationStateError(p, f"cannot be written: the folder {folder} is not writable",
                                    "nothing written")
    if not os.path.lexists(p):
        return
    if p.is_symlink():
        raise CalibrationStateError(p, "is a symbolic link, not a calibration state file of ours", keep)
    try:
        raw = read_bounded(p, "calibration state", MAX_STATE_BYTES)
        doc = parse_yaml(raw.decode("utf-8"), source=str(p))
    except InputFileError as exc:
        raise CalibrationStateError(p, exc.reason, keep) from None
    except (UnicodeDecodeError, ConfigError):
        raise CalibrationStateError(p, "exists and is not a calibration state (not YAML)", keep) from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise CalibrationStateError(p, f"exists and is not a calibration state (format is not '{FORMAT}')",
                                    keep)
    if assembly is not None and doc.get("assembly_hash") != assembly:
        raise CalibrationStateError(p, "holds the state of another assembly", keep)


def write_state(path: str | Path, state: CalibrationState, assembly: str, *,
                same_assembly: bool = False) -> None:
    """Write the state atomically (io/atomic.write_text: a temporary beside it, then renamed).

    Raises:
        CalibrationStateError: ``path`` exists and is not a calibration state file (of this
            assembly, with ``same_assembly``): it is left as it is (:func:`check_state_target`),
            or its folder is missing or not writable.
        OutputError: the file cannot be written (names ``path``).
    """
    target = Path(path)
    check_state_target(target, assembly if same_assembly else None)
    write_text(target, yaml.safe_dump(state_to_dict(state, assembly), sort_keys=False))


def _finite(path: str | Path, name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise CalibrationStateError(path, f"field '{name}' = {value!r} is not a finite number")
    return float(value)


def _count(path: str | Path, doc: dict[str, Any], name: str) -> int:
    v = doc.get(name)
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= MAX_COUNT:
        raise CalibrationStateError(path, f"field '{name}' = {bounded_repr(v)} is not a count in "
                                          f"[0, {MAX_COUNT}]")
    return v


def _depth(path: str | Path, name: str, value: Any) -> float:
    md = _finite(path, name, value)
    if not 0.0 <= md <= MAX_MD_M:
        raise CalibrationStateError(path, f"field '{name}' = {md!r} m is outside [0, "
                                          f"{MAX_MD_M:g}] m (deeper than any well)")
    return md


def _check_parameters(path: str | Path, doc: dict[str, Any], state: CalibrationState) -> None:
    """The human-readable ``parameters`` block (optional) must say what ``mean``/``covariance`` do."""
    block = doc.get("parameters")
    if block is None:
        return
    if not isinstance(block, dict) or set(block) != set(PARAMETER_NAMES):
        raise CalibrationStateError(path, f"field 'parameters' must map {', '.join(PARAMETER_NAMES)} "
                                          "to {value, sigma} (or be left out)")
    want = state.parameters()
    for name in PARAMETER_NAMES:
        entry = block[name]
        if not isinstance(entry, dict) or set(entry) != {"value", "sigma"}:
            raise CalibrationStateError(path, f"field 'parameters.{name}' must be {{value, sigma}}")
        for key in ("value", "sigma"):
            got = _finite(path, f"parameters.{name}.{key}", entry[key])
            ref = want[name][key]
            if not math.isclose(got, ref, rel_tol=PARAMETERS_RTOL, abs_tol=1e-12 * _LIMITS[0]):
                raise CalibrationStateError(
                    path, f"field 'parameters.{name}.{key}' = {got!r} disagrees with 'mean'/'covariance' "
                          f"({ref!r}): the human-readable block is not read; edit 'mean' and 'covariance', "
                          "or remove 'parameters'")


def _mean_covariance(path: str | Path, prefix: str, mean: Any, cov: Any) -> tuple[np.ndarray, np.ndarray]:
    """A mean and covariance (fields ``<prefix>mean``, ``<prefix>covariance``), checked: finite,
    plausible, a symmetric positive semi-definite covariance with no negative variance."""
    if not isinstance(mean, list) or len(mean) != N_PARAMETERS:
        raise CalibrationStateError(
            path,
            f"field '{prefix}mean' must be a list of {N_PARAMETERS} numbers ({', '.join(PARAMETER_NAMES)})",
        )
    if (
        not isinstance(cov, list)
        or len(cov) != N_PARAMETERS
        or not all(isinstance(r, list) and len(r) == N_PARAMETERS for r in cov)
    ):
        raise CalibrationStateError(
            path, f"field '{prefix}covariance' must be {N_PARAMETERS}x{N_PARAMETERS} numbers")
    x = np.array([_finite(path, f"{prefix}mean[{k}]", v) for k, v in enumerate(mean)])
    p = np.array([[_finite(path, f"{prefix}covariance[{i}][{j}]", v) for j, v in enumerate(r)]
                  for i, r in enumerate(cov)])
    scale = np.asarray(REPORT_SCALE, dtype=float)
    for k, name in enumerate(PARAMETER_NAMES):
        reported = float(x[k]) * float(scale[k])  # Python floats: an overflow is inf, not a warning
        if not abs(reported) <= _LIMITS[k]:
            raise CalibrationStateError(path, f"field '{prefix}mean[{k}]' ({name}) = {reported!r} is beyond "
                                              f"+/-{_LIMITS[k]:g} (not a plausible calibration)")
        var = float(p[k, k])
        if var < 0.0:
            raise CalibrationStateError(path, f"field '{prefix}covariance[{k}][{k}]' = {var!r} is a negative "
                                              "variance (not positive semi-definite)")
        if not math.sqrt(var) * float(scale[k]) <= _LIMITS[k]:
            raise CalibrationStateError(path, f"field '{prefix}covariance[{k}][{k}]' = {var!r}: the {name} "
                                              f"sigma is beyond {_LIMITS[k]:g} (not a plausible calibration)")
    if not np.allclose(p, p.T, rtol=1e-9, atol=0.0):
        raise CalibrationStateError(path, f"field '{prefix}covariance' is not symmetric")
    eig = np.linalg.eigvalsh(p)
    if eig[0] < -PSD_TOLERANCE * max(float(eig[-1]), 0.0) or eig[-1] <= 0.0:
        raise CalibrationStateError(
            path,
            f"field '{prefix}covariance' is not positive semi-definite (eigenvalue {float(eig[0]):.3g})",
        )
    return x, p


MAX_BANK_FILTERS = 64  # an adaptive estimator's bank holds 16: refuse anything much larger


def _bank(path: str | Path, doc: Any) -> FilterBank:
    """The adaptive estimator's bank (field ``estimator``), checked filter by filter."""
    if not isinstance(doc, dict):
        raise CalibrationStateError(path, "field 'estimator' must be a mapping")
    grid = doc.get("bias_noise_grid_deg_per_30m_per_sqrt_m")
    filters = doc.get("filters")
    if not isinstance(grid, list) or not 1 <= len(grid) <= MAX_BANK_FILTERS:
        raise CalibrationStateError(path, "field 'estimator.bias_noise_grid_deg_per_30m_per_sqrt_m' must "
                                          f"be a list of 1 to {MAX_BANK_FILTERS} numbers")
    q = np.array([_finite(path, f"estimator.bias_noise_grid_deg_per_30m_per_sqrt_m[{k}]", v)
                  for k, v in enumerate(grid)])
    if not (q > 0.0).all() or not (q <= _LIMITS[2]).all():
        raise CalibrationStateError(path, "field 'estimator.bias_noise_grid_deg_per_30m_per_sqrt_m' must be "
                                          f"in (0, {_LIMITS[2]:g}]")
    if not isinstance(filters, list) or len(filters) != q.size:
        raise CalibrationStateError(path, "field 'estimator.filters' must hold one filter per grid value")
    sel = doc.get("selected")
    if isinstance(sel, bool) or not isinstance(sel, int) or not 0 <= sel < q.size:
        raise CalibrationStateError(path, f"field 'estimator.selected' = {bounded_repr(sel)} is not an index "
                                          f"in [0, {q.size})")
    means, covs, ll = [], [], []
    for k, f in enumerate(filters):
        if not isinstance(f, dict):
            raise CalibrationStateError(path, f"field 'estimator.filters[{k}]' must be a mapping")
        m, c = _mean_covariance(path, f"estimator.filters[{k}].", f.get("mean"), f.get("covariance"))
        means.append(m)
        covs.append(c)
        ll.append(_finite(path, f"estimator.filters[{k}].log_likelihood", f.get("log_likelihood")))
    return FilterBank(q, np.array(means), np.array(covs), np.array(ll), sel)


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
    x, p = _mean_covariance(path, "", doc.get("mean"), doc.get("covariance"))
    md = doc.get("md_m")
    md_m = math.nan if md is None or (isinstance(md, float) and math.isnan(md)) else _depth(path, "md_m", md)
    st_doc = doc.get("last_station")
    station = None
    if st_doc is not None:
        if not isinstance(st_doc, dict):
            raise CalibrationStateError(path, "field 'last_station' must be a mapping or null")
        stamp = st_doc.get("stamp_ns")
        if isinstance(stamp, bool) or not isinstance(stamp, int) or not 0 <= stamp <= MAX_STAMP_NS:
            raise CalibrationStateError(path, f"field 'last_station.stamp_ns' = {bounded_repr(stamp)} is not "
                                              f"a stamp in [0, {MAX_STAMP_NS}] ns")
        inc = _finite(path, "last_station.inclination_rad", st_doc.get("inclination_rad"))
        if not 0.0 <= inc <= math.pi:
            raise CalibrationStateError(
                path, f"field 'last_station.inclination_rad' = {inc!r} outside [0, pi]"
            )
        azi = _finite(path, "last_station.azimuth_rad", st_doc.get("azimuth_rad"))
        if not 0.0 <= azi <= AZIMUTH_MAX_RAD:
            raise CalibrationStateError(path, f"field 'last_station.azimuth_rad' = {azi!r} outside [0, 2 pi]")
        station = Station(_depth(path, "last_station.md_m", st_doc.get("md_m")), inc, azi, stamp)
    bank = None if doc.get("estimator") is None else _bank(path, doc["estimator"])
    if bank is not None and not (np.array_equal(bank.means[bank.selected], x)
                                 and np.array_equal(bank.covariances[bank.selected], p)):
        raise CalibrationStateError(path, "field 'mean'/'covariance' disagrees with the selected filter of "
                                          "'estimator' (edited by hand?)")
    score = (0.0, 0.0)
    if doc.get("average_log_score") is not None:
        raw_score = doc["average_log_score"]
        if not isinstance(raw_score, list) or len(raw_score) != 2:
            raise CalibrationStateError(path, "field 'average_log_score' must be 2 numbers "
                                              "(twin, constant rate)")
        vals = [_finite(path, f"average_log_score[{k}]", v) for k, v in enumerate(raw_score)]
        if max(vals) > 0.0 or min(vals) < -LOG_SCORE_CAP:
            raise CalibrationStateError(path, f"field 'average_log_score' = {vals!r} must lie in "
                                              f"[-{LOG_SCORE_CAP:g}, 0]")
        score = (vals[0], vals[1])
    state = CalibrationState(
        x,
        p,
        md_m,
        station,
        _count(path, doc, "updates"),
        _count(path, doc, "outliers"),
        _count(path, doc, "approximate"),
        _count(path, doc, "skipped"),
        bank=bank,
        rejected=_count(path, doc, "rejected") if "rejected" in doc else 0,
        average_log_score=score,
    )
    _check_parameters(path, doc, state)
    return state


def load_state(path: str | Path, assembly: str) -> CalibrationState:
    """Read a state file of this assembly. Raises CalibrationStateError (never anything else).

    Only a regular file of at most MAX_STATE_BYTES is read (the size is checked before reading;
    a FIFO, a folder or a device is refused by name, never waited on).
    """
    try:
        raw = read_bounded(path, "calibration state", MAX_STATE_BYTES)
    except InputFileError as exc:
        raise CalibrationStateError(path, f"{exc.reason} (not a state)" if "limit" in exc.reason
                                    else exc.reason) from None
    try:
        doc = parse_yaml(raw.decode("utf-8"), source=str(path))
    except UnicodeDecodeError as exc:
        raise CalibrationStateError(path, f"is not valid YAML ({exc.reason} at byte {exc.start})") from None
    except ConfigError as exc:
        raise CalibrationStateError(path, f"is not valid YAML ({_yaml_problem(exc)})") from None
    return parse_state(doc, path, assembly)


def _yaml_problem(exc: ConfigError) -> str:
    """What :func:`~bha_advisor.params.safeyaml.parse_yaml` refused, without the file name again."""
    if exc.reason == "not valid YAML":  # a syntax error: the parser's problem and where
        return f"{bounded_repr(exc.value)} at {exc.key}"
    return f"{exc.reason}: key {bounded_repr(exc.key)} = {bounded_repr(exc.value)}"
