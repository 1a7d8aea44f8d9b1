"""Parameter specs and their validation (pure)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from bha_advisor.model.coefficients import FORMULATIONS, UPPER_CONDITIONS
from bha_advisor.model.dimensional import (
    HOLD_BAND_DEG_PER_30M,
    STEEL_DENSITY_KG_M3,
    STEEL_YOUNGS_MODULUS_PA,
    Assembly,
    Bit,
)
from bha_advisor.params.config import CASE_STUDY_CONFIG
from bha_advisor.params.table import (
    ADVISOR_FLOAT_FIELDS,
    BIT_FIELDS,
    CALIBRATION_FIELDS,
    PARAMS,
    SETTING_PARAMS,
    SPECS,
    ParameterError,
    build_from_params,
    check_value,
    params_from_yaml,
    section_floats,
    tvd_datum_text,
)
from bha_advisor.twin.assimilation import TwinConfig
from bha_advisor.twin.calibration import CalibrationConfig
from bha_advisor.twin.settings import AdvisorSettings

# Parameters that are not SI-unit-suffixed by nature: strings, booleans and pure numbers.
UNITLESS = {"1", "bool", "", "messages"}


def test_defaults_build_the_case_study() -> None:
    model, settings = build_from_params({})
    assert model.upsilon == pytest.approx(14.05, abs=0.005) and model.eta == pytest.approx(75.0)
    assert (model.k1, model.lam) == pytest.approx((0.15, 0.425))
    assert settings.target_build_rate_deg_per_30m == 0.2  # the case study's target


def test_every_spec_has_description_unit_and_range() -> None:
    for spec in PARAMS:
        assert spec.description, spec.name
        if isinstance(spec.default, float):
            assert spec.low is not None and spec.high is not None and spec.low <= spec.default <= spec.high
            assert spec.unit not in ("",), spec.name
        if spec.unit not in UNITLESS:
            suffixes = ("_m", "_n", "_pa", "_kg_m3", "_s", "_hz", "_deg_per_30m", "_n_m", "_deg",
                        "_per_sqrt_m")
            assert spec.name.endswith(suffixes), spec.name


@pytest.mark.parametrize(("name", "value", "reason"), [
    ("assembly.length_m", "long", "must be a number"),
    ("assembly.length_m", math.nan, "must be finite"),
    ("assembly.length_m", 1000.0, "outside [0.5, 100] m"),
    ("assembly.first_stabilizer", 1, "true or false"),
    ("model.formulation", "printed", "must be one of"),
    ("qos.input_depth", 2.5, "must be an integer"),
    ("topics.wob", "", "must not be empty"),
    ("assembly.lambda3_m", 2.0, "k1+k2+k3+k4 must equal 1"),
    ("assembly.id_m", 0.5, "id_m"),
    ("no.such_param", 1.0, "unknown parameter"),
])
def test_invalid_parameters_are_named(name: str, value: object, reason: str) -> None:
    with pytest.raises(ParameterError) as info:
        build_from_params({name: value})
    assert reason in str(info.value)
    assert info.value.name.startswith(name.split(".")[0])


def test_specs_and_defaults_agree() -> None:
    """The table's defaults are the pure layer's defaults, each inside its own range."""
    assert len(SPECS) == len(PARAMS)  # no name declared twice
    for spec in PARAMS:
        check_value(spec, spec.default)  # raises if a default is outside its range or choices
    _, settings = build_from_params({})
    for f in dataclasses.fields(AdvisorSettings):
        if f.name == "twin":  # built from calibration.* and projection.*: checked below
            continue
        if f.name == "tvd_datum":  # words built from projection.tvd_datum and the tie-in TVD
            words = tvd_datum_text(str(SPECS["projection.tvd_datum"].default),
                                   float(SPECS["projection.tie_in_tvd_m"].default))
            assert words == f.default == settings.tvd_datum
            continue
        if f.name == "plan":  # the plan read from advisor.plan_file by the replay and the node (None: "")
            assert f.default is None and SPECS["advisor.plan_file"].default == ""
            continue
        name, factor = SETTING_PARAMS.get(f.name, (f"advisor.{f.name}", 1.0))
        spec = SPECS[name]  # every setting has its parameter
        default = spec.default * factor if factor != 1.0 else spec.default  # type: ignore[operator]
        assert default == f.default == getattr(settings, f.name), f.name
    cal = CalibrationConfig()
    for f in dataclasses.fields(CalibrationConfig):
        assert SPECS[f"calibration.{f.name}"].default == getattr(cal, f.name), f.name
        assert getattr(settings.twin.calibration, f.name) == getattr(cal, f.name), f.name
    twin = TwinConfig()
    assert (twin.ahead_m, twin.tie_in_tvd_m) == (SPECS["projection.ahead_m"].default,
                                                 SPECS["projection.tie_in_tvd_m"].default)
    model, _ = build_from_params({})
    hold_band = SPECS["model.hold_band_deg_per_30m"].default
    assert hold_band == HOLD_BAND_DEG_PER_30M == model.hold_band_deg_per_30m
    assert SPECS["assembly.youngs_modulus_pa"].default == STEEL_YOUNGS_MODULUS_PA
    assert SPECS["assembly.steel_density_kg_m3"].default == STEEL_DENSITY_KG_M3
    assert SPECS["model.formulation"].choices == FORMULATIONS
    assert SPECS["model.upper"].choices == UPPER_CONDITIONS
    for name, value in (("bit.g0_n_m", "g0_n_m"), ("bit.g2_n", "g2_n"), ("bit.overgauge0", "overgauge0"),
                        ("assembly.first_stabilizer", "first_stabilizer")):
        owner = Bit if name.startswith("bit.") else Assembly
        default = {f.name: f.default for f in dataclasses.fields(owner)}[value]
        assert SPECS[name].default == default, name


def test_shipped_file_is_the_table_at_its_defaults() -> None:
    """The shipped case study gives every parameter of the table, at exactly its default."""
    shipped = params_from_yaml(CASE_STUDY_CONFIG)
    changed = {k: (v, SPECS[k].default) for k, v in shipped.items()
               if k in SPECS and (v != SPECS[k].default or type(v) is not type(SPECS[k].default))}
    assert not changed
    assert set(shipped) - set(SPECS) == {"executor"} and set(SPECS) <= set(shipped)


def test_section_field_lists_cover_their_dataclasses_and_reach_them() -> None:
    """Each float field of Bit, CalibrationConfig and the advisor.* settings is read from its parameter."""
    assert BIT_FIELDS == tuple(f.name for f in dataclasses.fields(Bit))
    assert CALIBRATION_FIELDS == tuple(f.name for f in dataclasses.fields(CalibrationConfig))
    advisor_floats = {f.name for f in dataclasses.fields(AdvisorSettings)
                      if f.type == "float" and f"advisor.{f.name}" in SPECS}
    assert set(ADVISOR_FLOAT_FIELDS) == advisor_floats
    values = {"bit.radius_m": 0.2, "advisor.wob_stale_s": 7.5, "calibration.gate_sigma": 4.25}
    model, settings = build_from_params(values)
    got = (model.bit.radius_m, settings.wob_stale_s, settings.twin.calibration.gate_sigma)
    assert got == (0.2, 7.5, 4.25)
    assert section_floats({"s.a": 1, "s.b": "2.5"}, "s", ("a", "b")) == {"a": 1.0, "b": 2.5}
