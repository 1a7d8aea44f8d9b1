"""Assembly/bit configuration files: YAML read with ``safe_load`` and validated.

Keys carry their unit: a length may be given as ``<name>_m``, ``<name>_ft`` or ``<name>_in``,
a force as ``<name>_n`` or ``<name>_kn``. Everything is converted to SI here, at the edge.
Every error names the file, the key and the value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from bha_advisor.errors import ConfigError, InvalidInputError
from bha_advisor.model.coefficients import FORMULATIONS, UPPER_CONDITIONS
from bha_advisor.model.dimensional import Assembly, Bit, StationaryModel
from bha_advisor.units import M_PER_FT, M_PER_IN, N_PER_KN

PACKAGE_CONFIG_DIR = Path(__file__).resolve().parents[1] / "config"
CASE_STUDY_CONFIG = PACKAGE_CONFIG_DIR / "well_guide_7_100.yaml"

_LENGTH_UNITS = {"_m": 1.0, "_ft": M_PER_FT, "_in": M_PER_IN}
_FORCE_UNITS = {"_n": 1.0, "_kn": N_PER_KN}

# field -> kind, for the two dataclasses; kinds: length, force, number, bool
_ASSEMBLY_FIELDS = {
    "length_m": "length", "lambda1_m": "length", "lambda2_m": "length",
    "lambda3_m": "length", "lambda4_m": "length",
    "actuator_from_upper_stabilizer_m": "length", "od_m": "length", "id_m": "length",
    "ei_n_m2": "number", "weight_n_per_m": "number", "youngs_modulus_pa": "number",
    "steel_density_kg_m3": "number", "mud_density_kg_m3": "number",
    "first_stabilizer": "bool", "actuator_force_max_n": "force",
}
_BIT_FIELDS = {
    "radius_m": "length", "gauge_height_m": "length", "xi": "number", "g1_n": "force",
    "g0_n_m": "number", "g2_n": "force", "overgauge0": "number",
}
_MODEL_KEYS = {"formulation": FORMULATIONS, "upper": UPPER_CONDITIONS}


@dataclass(frozen=True)
class AdvisorConfig:
    """A validated configuration: the assembly, the bit and the model options."""

    assembly: Assembly
    bit: Bit
    formulation: str = "consistent"
    upper: str = "blocked"
    source: str = "<memory>"

    def build_model(self, formulation: str | None = None, upper: str | None = None) -> StationaryModel:
        """A compiled :class:`StationaryModel`, optionally overriding the options."""
        return StationaryModel(self.assembly, self.bit, formulation=formulation or self.formulation,
                               upper=upper or self.upper)


def _field_for_key(key: str, fields: dict[str, str]) -> tuple[str, float]:
    """Map a unit-suffixed key to (dataclass field, factor to SI). Raises KeyError."""
    if key in fields:
        kind = fields[key]
        if kind in ("number", "bool"):
            return key, 1.0
    for suffix, factor in _LENGTH_UNITS.items():
        if key.endswith(suffix):
            name = key[: -len(suffix)] + "_m"
            if fields.get(name) == "length":
                return name, factor
    for suffix, factor in _FORCE_UNITS.items():
        if key.endswith(suffix):
            name = key[: -len(suffix)] + "_n"
            if fields.get(name) == "force":
                return name, factor
    raise KeyError(key)


def _section(raw: dict[str, Any], name: str, fields: dict[str, str], source: str) -> dict[str, Any]:
    sec = raw.get(name)
    if not isinstance(sec, dict):
        raise ConfigError(source, name, sec, "must be a mapping of keys to values")
    out: dict[str, Any] = {}
    for key, value in sec.items():
        path = f"{name}.{key}"
        try:
            field, factor = _field_for_key(str(key), fields)
        except KeyError:
            raise ConfigError(source, path, value, "unknown key; expected one of "
                              + ", ".join(sorted(fields))) from None
        if field in out:
            raise ConfigError(source, path, value, f"'{field}' given twice (in two units)")
        if fields[field] == "bool":
            if not isinstance(value, bool):
                raise ConfigError(source, path, value, "must be true or false")
            out[field] = value
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(source, path, value, "must be a number")
        if not math.isfinite(float(value)):
            raise ConfigError(source, path, value, "must be finite")
        out[field] = float(value) * factor
    return out


def parse_config(raw: Any, source: str = "<memory>") -> AdvisorConfig:
    """Validate a parsed YAML document into an :class:`AdvisorConfig`.

    Raises:
        ConfigError: naming the source, the key and the value.
    """
    if not isinstance(raw, dict):
        raise ConfigError(source, "<document>", type(raw).__name__, "must be a mapping with "
                          "'assembly' and 'bit' sections")
    unknown = set(raw) - {"assembly", "bit", "model"}
    if unknown:
        key = sorted(map(str, unknown))[0]
        raise ConfigError(source, key, raw[key], "unknown section; expected assembly, bit, model")
    asm = _section(raw, "assembly", _ASSEMBLY_FIELDS, source)
    bit = _section(raw, "bit", _BIT_FIELDS, source)
    options: dict[str, str] = {}
    model = raw.get("model", {}) or {}
    if not isinstance(model, dict):
        raise ConfigError(source, "model", model, "must be a mapping")
    for key, value in model.items():
        if key not in _MODEL_KEYS:
            raise ConfigError(source, f"model.{key}", value, "unknown key; expected formulation, upper")
        if value not in _MODEL_KEYS[key]:
            raise ConfigError(source, f"model.{key}", value, "must be one of " + ", ".join(_MODEL_KEYS[key]))
        options[key] = value
    try:
        assembly = Assembly(**asm)
    except TypeError as exc:  # a required field is missing
        raise ConfigError(source, "assembly", sorted(asm), f"incomplete: {exc}") from None
    except InvalidInputError as exc:
        raise ConfigError(source, f"assembly.{exc.field}", exc.value, f"allowed {exc.allowed}") from None
    try:
        bitobj = Bit(**bit)
    except TypeError as exc:
        raise ConfigError(source, "bit", sorted(bit), f"incomplete: {exc}") from None
    except InvalidInputError as exc:
        raise ConfigError(source, f"bit.{exc.field}", exc.value, f"allowed {exc.allowed}") from None
    return AdvisorConfig(assembly=assembly, bit=bitobj, source=source, **options)


def load_config(path: str | Path) -> AdvisorConfig:
    """Read and validate a YAML configuration file.

    Raises:
        ConfigError: unreadable file, YAML syntax error, or invalid content.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(str(p), "<file>", str(p), f"cannot be read: {exc.strerror}") from None
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(str(p), "<yaml>", getattr(exc, "problem", None), f"not valid YAML: {exc}") from None
    return parse_config(raw, source=str(p))
