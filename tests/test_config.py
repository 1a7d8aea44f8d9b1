"""Configuration files: safe_load, unit suffixes, and errors that name the key and value."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from bha_advisor.errors import ConfigError
from bha_advisor.io.config import CASE_STUDY_CONFIG, load_config, parse_config
from bha_advisor.units import M_PER_FT, M_PER_IN

BASE = yaml.safe_load(CASE_STUDY_CONFIG.read_text())


def with_change(section: str, key: str, value: object, drop: str | None = None) -> dict:
    doc = yaml.safe_load(CASE_STUDY_CONFIG.read_text())
    if drop:
        del doc[section][drop]
    doc[section][key] = value
    return doc


def test_shipped_config_converts_units() -> None:
    cfg = load_config(CASE_STUDY_CONFIG)
    assert cfg.assembly.length_m == pytest.approx(25 * M_PER_FT)
    assert cfg.assembly.od_m == pytest.approx(7.25 * M_PER_IN)
    assert cfg.assembly.actuator_force_max_n == pytest.approx(7500.0)
    assert cfg.bit.g1_n == pytest.approx(10e3)
    assert (cfg.formulation, cfg.upper) == ("consistent", "blocked")


def test_si_keys_are_accepted() -> None:
    doc = with_change("assembly", "length_m", 7.62, drop="length_ft")
    assert parse_config(doc).assembly.length_m == 7.62


@pytest.mark.parametrize(("section", "key", "value", "reason"), [
    ("assembly", "length_furlong", 1.0, "unknown key"),
    ("assembly", "od_in", "seven", "must be a number"),
    ("assembly", "od_in", True, "must be a number"),
    ("assembly", "od_in", float("nan"), "must be finite"),
    ("assembly", "first_stabilizer", "yes", "true or false"),
    ("assembly", "od_m", 0.2, "given twice"),
    ("bit", "xi", -3.0, "allowed >= 0"),
    ("model", "formulation", "printed", "must be one of"),
    ("model", "frobnicate", 1, "unknown key"),
])
def test_bad_value_names_key_and_value(section: str, key: str, value: object, reason: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_config(with_change(section, key, value), source="rig.yaml")
    msg = str(info.value)
    assert f"{section}.{key}" in msg and reason in msg and msg.startswith("rig.yaml")
    assert repr(value) in msg or str(value) in msg


def test_geometry_error_is_reported_with_key() -> None:
    with pytest.raises(ConfigError) as info:
        parse_config(with_change("assembly", "lambda3_ft", 20.0))
    assert "assembly.lambda1_m+lambda2_m+lambda3_m+lambda4_m" in str(info.value)


def test_missing_section_and_incomplete_section() -> None:
    with pytest.raises(ConfigError, match="'bit'"):
        parse_config({"assembly": BASE["assembly"]})
    doc = with_change("bit", "xi", 75.0, drop="radius_in")
    with pytest.raises(ConfigError, match="incomplete"):
        parse_config(doc)


def test_not_a_mapping_and_unknown_section() -> None:
    with pytest.raises(ConfigError, match="<document>"):
        parse_config([1, 2, 3])
    with pytest.raises(ConfigError, match="unknown section"):
        parse_config({**BASE, "rig": {}})


def test_yaml_syntax_error_and_missing_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("assembly: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML") as info:
        load_config(bad)
    assert str(bad) in str(info.value)
    with pytest.raises(ConfigError, match="cannot be read"):
        load_config(tmp_path / "absent.yaml")


def test_unsafe_yaml_tags_are_refused(tmp_path: Path) -> None:
    evil = tmp_path / "evil.yaml"
    evil.write_text("assembly: !!python/object/apply:os.system ['true']\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(evil)
