"""Parameter specs and their validation (pure)."""

from __future__ import annotations

import math

import pytest

from bha_advisor.io.params import PARAMS, SPECS, ParameterError, build_from_params, defaults

# Parameters that are not SI-unit-suffixed by nature: strings, booleans and pure numbers.
UNITLESS = {"1", "bool", "", "messages"}


def test_defaults_build_the_case_study() -> None:
    model, settings = build_from_params({})
    assert model.upsilon == pytest.approx(14.05, abs=0.005) and model.eta == pytest.approx(75.0)
    assert (model.k1, model.lam) == pytest.approx((0.15, 0.425))
    assert settings.target_build_rate_deg_per_30m == 0.0


def test_every_spec_has_description_unit_and_range() -> None:
    for spec in PARAMS:
        assert spec.description, spec.name
        if isinstance(spec.default, float):
            assert spec.low is not None and spec.high is not None and spec.low <= spec.default <= spec.high
            assert spec.unit not in ("",), spec.name
        if spec.unit not in UNITLESS:
            suffixes = ("_m", "_n", "_pa", "_kg_m3", "_s", "_hz", "_deg_per_30m", "_n_m")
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
    assert set(defaults()) == set(SPECS) and len(SPECS) == len(PARAMS)
