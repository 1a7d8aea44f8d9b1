"""The configuration file of every command: one schema (the parameter table), two spellings.

There is one schema, :data:`bha_advisor.params.table.PARAMS`, and one field-to-parameter map,
:func:`bha_advisor.params.table.build_from_params`. A configuration file is either

- the ROS params form that ``bha_advisor_node --ros-args --params-file`` reads
  (``bha_advisor: ros__parameters: ...``, SI units, typed values), or
- the engineer form: the same nested keys without the node section, with a length in
  ``_m``, ``_ft`` or ``_in`` and a force in ``_n`` or ``_kn`` (keys generated from the table).

A file gives the assembly in full: a missing length, diameter or bit parameter is refused by
name; the parameters whose default is intended (steel, no buoyancy, zero bit offsets, the
model options) are named in a warning with the value used; an empty section is refused.

``predict``, ``steer``, ``case-study``, ``simulate`` and ``replay`` accept either; the node
accepts the ROS form. Both are read by :mod:`bha_advisor.params.safeyaml` (no aliases, no
duplicate keys, bounded size) and checked against the same ranges. Every error names the
file, the key and the value.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bha_advisor.errors import ConfigError
from bha_advisor.model.dimensional import Assembly, Bit, StationaryModel
from bha_advisor.params.table import (
    ParameterError,
    ParamsFile,
    build_from_params,
    params_from_document,
    read_params_file,
)
from bha_advisor.twin.settings import AdvisorSettings

PACKAGE_CONFIG_DIR = Path(__file__).resolve().parents[1] / "config"
# The thesis case study (Gyrodata Well-Guide 7-100, docs/model.md): the one shipped file.
CASE_STUDY_CONFIG = PACKAGE_CONFIG_DIR / "advisor_params.yaml"


@dataclass(frozen=True)
class AdvisorConfig:
    """A validated configuration: the model, the advisor settings and the parameters they came from."""

    model: StationaryModel
    settings: AdvisorSettings
    params: Mapping[str, Any] = field(default_factory=dict)
    source: str = "<memory>"

    def warnings(self) -> list[str]:
        """The parameters of the assembly the file left out, each with the default used."""
        return self.params.warnings() if isinstance(self.params, ParamsFile) else []

    @property
    def assembly(self) -> Assembly:
        """The assembly (SI)."""
        return self.model.assembly

    @property
    def bit(self) -> Bit:
        """The bit (SI)."""
        return self.model.bit

    @property
    def formulation(self) -> str:
        """The configured end-rotation formulation."""
        return self.model.formulation

    @property
    def upper(self) -> str:
        """The configured upper-stabilizer condition."""
        return self.model.upper

    def build_model(self, formulation: str | None = None, upper: str | None = None) -> StationaryModel:
        """The configured :class:`StationaryModel`, optionally with other model options."""
        if formulation in (None, self.model.formulation) and upper in (None, self.model.upper):
            return self.model
        options = {"model.formulation": formulation or self.model.formulation,
                   "model.upper": upper or self.model.upper}
        return _build({**self.params, **options}, self.source)[0]


def _build(params: Mapping[str, Any], source: str) -> tuple[StationaryModel, AdvisorSettings]:
    try:
        return build_from_params(params)
    except ParameterError as exc:
        raise ConfigError(source, exc.name, exc.value, exc.reason) from None


def parse_config(doc: Any, source: str = "<memory>") -> AdvisorConfig:
    """Validate a parsed document (either form) into an :class:`AdvisorConfig`.

    Raises:
        ConfigError: naming the source, the key and the value.
    """
    params = params_from_document(doc, source)
    model, settings = _build(params, source)
    return AdvisorConfig(model=model, settings=settings, params=params, source=source)


def load_config(path: str | Path) -> AdvisorConfig:
    """Read and validate a configuration file (either form, the assembly in full:
    :func:`~bha_advisor.params.table.read_params_file`).

    Raises:
        ConfigError: unreadable file, unacceptable YAML, a parameter of the assembly missing,
            or invalid content.
    """
    params = read_params_file(path)
    model, settings = _build(params, str(path))
    return AdvisorConfig(model=model, settings=settings, params=params, source=str(path))
