"""The one configuration: both spellings of the table, strict YAML, ranges as the node's, errors bounded."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bha_advisor.errors import BhaAdvisorError, ConfigError
from bha_advisor.params.config import CASE_STUDY_CONFIG, load_config, parse_config
from bha_advisor.params.safeyaml import MAX_DEPTH, MAX_FILE_BYTES, parse_yaml, read_yaml
from bha_advisor.params.table import (
    PARAMS,
    SPECS,
    ParameterError,
    build_from_params,
    engineer_keys,
    params_from_document,
    params_from_yaml,
    to_engineer_form,
)
from bha_advisor.units import M_PER_FT, M_PER_IN

CLI = Path(sys.executable).with_name("bha-advisor")
SHIPPED = params_from_yaml(CASE_STUDY_CONFIG)
ROS_DOC = yaml.safe_load(CASE_STUDY_CONFIG.read_text(encoding="utf-8"))
MAX_MESSAGE_CHARS = 300  # an error message is one bounded line
ENGINEER_UNITS = ({"m": "_ft", "N": "_kn"}, {"m": "_in", "N": "_n"}, {"m": "_m", "N": "_kn"})


def engineer_doc(units: dict[str, str] | None = None) -> dict[str, Any]:
    return to_engineer_form(SHIPPED, units or {"m": "_in", "N": "_kn"})


def write(tmp_path: Path, doc: object, name: str = "cfg.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc, sort_keys=False) if not isinstance(doc, str) else doc, encoding="utf-8")
    return p


# -- the shipped case study and the two spellings ----------------------------------------------

def test_shipped_case_study_is_one_file_in_si() -> None:
    holding_an_assembly = [p.name for p in sorted(CASE_STUDY_CONFIG.parent.glob("*.yaml"))
                           if "assembly" in CASE_STUDY_CONFIG.parent.joinpath(p).read_text(encoding="utf-8")]
    assert holding_an_assembly == ["advisor_params.yaml"]  # the case study is stored once
    cfg = load_config(CASE_STUDY_CONFIG)
    assert cfg.assembly.length_m == pytest.approx(25 * M_PER_FT, rel=1e-12)
    assert cfg.assembly.od_m == pytest.approx(7.25 * M_PER_IN, rel=1e-12)
    # the actuator in the middle of lambda3: 3.75 + 13.75/2 = 10.625 ft from the upper stabilizer
    assert cfg.assembly.actuator_position_m == pytest.approx(10.625 * M_PER_FT, rel=1e-12)
    assert cfg.assembly.actuator_force_max_n == 7500.0 and cfg.bit.g1_n == 10e3
    assert (cfg.formulation, cfg.upper) == ("consistent", "blocked")
    assert cfg.settings.target_build_rate_deg_per_30m == 0.2


def test_engineer_keys_are_generated_from_every_parameter() -> None:
    keys = engineer_keys()
    assert {name for name, _ in keys.values()} == set(SPECS)
    assert keys["assembly.length_ft"] == ("assembly.length_m", M_PER_FT)
    assert keys["bit.radius_in"] == ("bit.radius_m", M_PER_IN)
    assert keys["bit.g1_kn"] == ("bit.g1_n", 1000.0)
    assert keys["bit.xi"] == ("bit.xi", 1.0)  # no unit to choose: as in the table


@pytest.mark.parametrize("units", ENGINEER_UNITS, ids=lambda u: u["m"] + u["N"])
def test_engineer_form_equals_ros_form(units: dict[str, str], tmp_path: Path) -> None:
    """Both spellings of the case study give the same parameters and the same predictions."""
    doc = engineer_doc(units)
    assert "bha_advisor" not in doc and "assembly" in doc
    back = params_from_document(doc)
    assert set(back) == set(SHIPPED) - {"executor"}
    for name, value in back.items():
        if isinstance(value, float):
            assert value == pytest.approx(SHIPPED[name], rel=1e-13, abs=1e-300), name
        else:
            assert value == SHIPPED[name], name
    ros, eng = load_config(CASE_STUDY_CONFIG), load_config(write(tmp_path, doc))
    for wob_n, force_n, inc in ((130e3, 0.0, 0.3), (150e3, 5e3, 0.4), (170e3, -7.5e3, 1.2)):
        a, b = ros.model.predict(wob_n, force_n, inc), eng.model.predict(wob_n, force_n, inc)
        assert b.curvature_per_m == pytest.approx(a.curvature_per_m, rel=1e-10)
        assert b.bit_tilt_rad == pytest.approx(a.bit_tilt_rad, rel=1e-10)
    a_set, b_set = _flat(ros.settings), _flat(eng.settings)
    assert [v for v in b_set if isinstance(v, str)] == [v for v in a_set if isinstance(v, str)]
    assert [v for v in b_set if not isinstance(v, str)] == pytest.approx(
        [v for v in a_set if not isinstance(v, str)], rel=1e-13)


def _flat(obj: object) -> tuple[object, ...]:
    """The fields of a (nested) settings dataclass as one flat tuple (a plan not read: left out)."""
    out: list[object] = []
    for f in dataclasses.fields(obj):  # type: ignore[arg-type]
        v = getattr(obj, f.name)
        if v is None:
            continue
        out.extend(_flat(v) if dataclasses.is_dataclass(v) else (v,))
    return tuple(out)


def test_engineer_form_in_feet_reads_as_written(tmp_path: Path) -> None:
    doc = {"assembly": {"length_ft": 25, "lambda1_ft": 3.75, "lambda2_ft": 3.75, "lambda3_ft": 13.75,
                        "lambda4_ft": 3.75, "actuator_fraction_of_lambda3": 0.5, "od_in": 7.25, "id_in": 2.25,
                        "first_stabilizer": True},
           "actuator": {"force_max_kn": 7.5},
           "bit": {"radius_in": 4.25, "gauge_height_in": 8.5, "xi": 75.0, "g1_kn": 10}}
    cfg = load_config(write(tmp_path, doc))
    # steel, no buoyancy, the zero bit offsets and the model options: the defaults, each named
    assert len(cfg.warnings()) == 9 and any("'assembly.mud_density_kg_m3'" in w for w in cfg.warnings())
    assert cfg.assembly.lambda3_m == pytest.approx(13.75 * M_PER_FT)
    assert cfg.assembly.actuator_force_max_n == pytest.approx(7500.0)
    assert cfg.model.predict(150e3, 5e3, 0.4).curvature_per_m == pytest.approx(
        load_config(CASE_STUDY_CONFIG).model.predict(150e3, 5e3, 0.4).curvature_per_m, rel=1e-10)


def test_model_options_override_keeps_the_rest() -> None:
    cfg = load_config(CASE_STUDY_CONFIG)
    thesis = cfg.build_model("thesis", "free")
    assert (thesis.formulation, thesis.upper) == ("thesis", "free")
    assert thesis.assembly == cfg.assembly and thesis.bit == cfg.bit
    assert cfg.build_model() is cfg.model


# -- errors name the file, key and value -------------------------------------------------------

@pytest.mark.parametrize(("key", "value", "reason"), [
    ("assembly.length_furlong", 1.0, "unknown key"),
    ("assembly.od_in", "seven", "must be a number"),
    ("assembly.od_in", True, "must be a number"),
    ("assembly.od_m", 0.2, "given twice"),
    ("assembly.first_stabilizer", "yes", "true or false"),
    ("bit.xi", -3.0, "outside [0, 10000]"),
    ("bit.overgauge0", 5.0, "outside [0, 1]"),  # the node refuses it: so does every command
    ("model.formulation", "printed", "must be one of"),
    ("model.frobnicate", 1, "unknown key"),
])
def test_bad_engineer_value_names_key_and_value(key: str, value: object, reason: str) -> None:
    doc = engineer_doc()
    section, name = key.split(".")
    doc[section][name] = value
    with pytest.raises(ConfigError) as info:
        parse_config(doc, source="rig.yaml")
    msg = str(info.value)
    assert msg.startswith("rig.yaml") and reason in msg, msg
    assert key in msg or SPECS.get(key.replace("_in", "_m"), None) is not None
    assert repr(value) in msg or str(value) in msg


def test_typo_gets_a_suggestion() -> None:
    doc = engineer_doc()
    doc["bit"]["radius_inch"] = doc["bit"].pop("radius_in")
    with pytest.raises(ConfigError, match=r"did you mean 'bit\.radius_in'"):
        parse_config(doc)


def test_geometry_error_is_reported_with_the_parameter() -> None:
    doc = engineer_doc()
    doc["assembly"]["lambda3_in"] = 20.0 * 12
    with pytest.raises(ConfigError, match=r"assembly\.lambda1_m\+lambda2_m\+lambda3_m\+lambda4_m"):
        parse_config(doc)


@pytest.mark.parametrize("spec", [s for s in PARAMS if s.low is not None], ids=lambda s: s.name)
def test_every_range_is_the_nodes(spec: Any) -> None:
    """A value just outside a parameter's range is refused by the config exactly as by the node's table."""
    assert spec.high is not None
    for outside in (spec.low - max(1.0, abs(spec.low)), spec.high + max(1.0, abs(spec.high))):
        value = int(outside) if isinstance(spec.default, int) else float(outside)
        with pytest.raises(ParameterError):
            build_from_params({spec.name: value})
        section, _, rest = spec.name.partition(".")
        doc = {"bha_advisor": {"ros__parameters": {section: {rest: value}}}}
        with pytest.raises(ConfigError, match="outside"):
            parse_config(doc)


def test_ros_form_needs_typed_floats() -> None:
    doc = {"bha_advisor": {"ros__parameters": {"actuator": {"force_max_n": 7500}}}}
    with pytest.raises(ConfigError, match=r"write 7500\.0"):
        parse_config(doc)
    doc["bha_advisor"]["ros__parameters"]["actuator"]["force_max_n"] = 7500.0
    assert parse_config(doc).assembly.actuator_force_max_n == 7500.0


# -- node sections as rcl reads them -----------------------------------------------------------

@pytest.mark.parametrize("section", ["bha_advisor", "/bha_advisor", "/**", "/*", "/**/bha_advisor"])
def test_sections_that_apply_to_the_node(section: str) -> None:
    doc = {section: {"ros__parameters": {"bit": {"xi": 12.0}}}}
    assert params_from_document(doc) == {"bit.xi": 12.0}


def test_node_section_wins_over_wildcard_and_others_are_ignored() -> None:
    doc = {"bha_advisor": {"ros__parameters": {"bit": {"xi": 12.0}}},
           "/**": {"ros__parameters": {"bit": {"xi": 3.0, "g1_n": 5.0}, "use_sim_time": False}},
           "other_node": {"ros__parameters": {"speed": 1.0}}}
    assert params_from_document(doc) == {"bit.xi": 12.0, "bit.g1_n": 5.0, "use_sim_time": False}


@pytest.mark.parametrize("section", ["other_node", "/ns/bha_advisor", "/bha_advisor/x", "bha_advisor_node"])
def test_a_file_for_another_node_is_refused(section: str) -> None:
    doc = {section: {"ros__parameters": {"bit": {"xi": 12.0}}}}
    with pytest.raises(ConfigError, match="no section applies to node /bha_advisor") as info:
        params_from_document(doc, source="p.yaml")
    assert section in str(info.value)


def test_section_without_ros_parameters_is_refused() -> None:
    doc = {"bha_advisor": {"ros__parameters": {}}, "other": {"parameters": {}}}
    with pytest.raises(ConfigError, match="must hold 'ros__parameters'"):
        params_from_document(doc)


# -- hostile files: exit 2, quickly, a bounded message -----------------------------------------

ALIAS_BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [" + ", ".join([f"*{p}"] * 9) + "]\n" for p, c in zip("abcdefgh", "bcdefghi", strict=True))
HOSTILE: dict[str, bytes] = {
    "non-utf8": b"bit:\n  xi: \xff\xfe75\n",
    "huge-int": b"bit:\n  xi: 1" + b"0" * 400 + b"\n",
    "nested": b"[" * 100_000,
    "alias-bomb": ALIAS_BOMB.encode(),
    "duplicate": b"bit:\n  xi: 75.0\n  xi: 10.0\n",
    "duplicate-section": b"bit:\n  xi: 75.0\nbit:\n  g1_n: 1.0\n",
    "merge": b"base: {xi: 1.0}\nbit:\n  <<: {xi: 2.0}\n",
    "huge-float": b"bit:\n  xi: 1.0e+400\n",
    "huge-string": b"bit:\n  xi: '" + b"x" * 100_000 + b"'\n",
    "python-tag": b"assembly: !!python/object/apply:os.system ['true']\n",
    "too-large": b"# " + b"x" * MAX_FILE_BYTES + b"\n",
    "empty": b"",
    "list": b"[1, 2, 3]\n",
}
HOSTILE_REASON = {
    "non-utf8": "not UTF-8", "huge-int": "longer than", "nested": f"deeper than {MAX_DEPTH}",
    "alias-bomb": "aliases are not accepted", "duplicate": "duplicate key",
    "duplicate-section": "duplicate key",
    "merge": "merge keys", "huge-float": "must be finite", "huge-string": "must be a number",
    "python-tag": "not valid YAML", "too-large": "too large", "empty": "must be a mapping",
    "list": "must be a mapping",
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_file_is_a_bounded_config_error(case: str, tmp_path: Path) -> None:
    path = tmp_path / f"{case}.yaml"
    path.write_bytes(HOSTILE[case])
    with pytest.raises(ConfigError) as info:
        load_config(path)
    msg = str(info.value)
    assert HOSTILE_REASON[case] in msg and str(path) in msg, msg
    assert len(msg) < MAX_MESSAGE_CHARS + len(str(path)) and "\n" not in msg, msg


def test_alias_bomb_is_refused_before_expansion() -> None:
    with pytest.raises(ConfigError, match="line 2"):  # at the first alias, before any expansion
        parse_yaml(ALIAS_BOMB, "bomb.yaml")
    # anchors without aliases are harmless and accepted
    assert parse_yaml("a: &x 1\nb: 2\n") == {"a": 1, "b": 2}


@pytest.mark.parametrize("command", [
    ["predict", "--wob-kn", "150", "--rss-force-kn", "5", "--inclination-deg", "22.5", "--config"],
    ["steer", "--wob-kn", "150", "--inclination-deg", "22.5", "--target-dls-deg-per-30m", "0.1", "--config"],
    ["case-study", "--config"],
    ["simulate", "--out", "{tmp}/s.mcap", "--params"],
    ["replay", "bags/synthetic.mcap", "--out", "{tmp}/r", "--params"],
])
@pytest.mark.parametrize("case", ["alias-bomb", "duplicate", "non-utf8", "nested", "huge-int"])
@pytest.mark.slow
def test_every_command_exits_2_on_a_hostile_file(command: list[str], case: str, tmp_path: Path) -> None:
    path = tmp_path / f"{case}.yaml"
    path.write_bytes(HOSTILE[case])
    repo = Path(__file__).resolve().parents[1]
    args = [a.replace("{tmp}", str(tmp_path)) for a in command] + [str(path)]
    res = subprocess.run([str(CLI), *args], capture_output=True, text=True, timeout=60, cwd=repo, check=False)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr and str(path) in lines[0], res.stderr
    assert len(lines[0]) < MAX_MESSAGE_CHARS + len(str(path))
    assert not (tmp_path / "s.mcap").exists() and not (tmp_path / "r").exists()


@pytest.mark.slow
def test_every_command_accepts_both_spellings(tmp_path: Path) -> None:
    """predict, steer, case-study and simulate give the same output for the ROS and the engineer file."""
    eng = write(tmp_path, engineer_doc({"m": "_in", "N": "_kn"}), "engineer.yaml")
    runs = {
        "predict": ["predict", "--wob-kn", "150", "--rss-force-kn", "5", "--inclination-deg", "22.5",
                    "--json"],
        "steer": ["steer", "--wob-kn", "150", "--inclination-deg", "22.5", "--target-dls-deg-per-30m", "0.1",
                  "--json"],
    }
    for name, args in runs.items():
        outs = [subprocess.run([str(CLI), *args, "--config", str(f)], capture_output=True, text=True,
                               timeout=60, check=True).stdout for f in (CASE_STUDY_CONFIG, eng)]
        a, b = (yaml.safe_load(o) for o in outs)
        for key, value in a.items():
            if isinstance(value, float):
                assert b[key] == pytest.approx(value, rel=1e-9, abs=1e-15), (name, key)
    bags = []
    for f in (CASE_STUDY_CONFIG, eng):
        out = tmp_path / f"sim_{f.stem}.mcap"
        subprocess.run([str(CLI), "simulate", "--out", str(out), "--params", str(f)], capture_output=True,
                       text=True, timeout=120, check=True)
        bags.append(out.read_bytes())
    assert bags[0] == bags[1]  # the same truth bag, byte for byte


# -- property tests of the reader --------------------------------------------------------------

@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=400))
def test_any_bytes_give_a_config_or_a_config_error(data: bytes) -> None:
    import tempfile

    with tempfile.NamedTemporaryFile(suffix=".yaml") as fh:
        fh.write(data)
        fh.flush()
        try:
            load_config(fh.name)
        except ConfigError as exc:
            assert len(str(exc)) < MAX_MESSAGE_CHARS + len(fh.name) and "\n" not in str(exc)


SHIPPED_TEXT = CASE_STUDY_CONFIG.read_text(encoding="utf-8")


@settings(max_examples=300, deadline=None)
@given(st.integers(0, len(SHIPPED_TEXT)), st.integers(0, 40), st.text(max_size=12))
def test_edited_shipped_file_gives_a_config_or_a_config_error(at: int, cut: int, insert: str) -> None:
    text = SHIPPED_TEXT[:at] + insert + SHIPPED_TEXT[at + cut:]
    try:
        doc = parse_yaml(text, "edited.yaml")
        cfg = parse_config(doc, "edited.yaml")
    except BhaAdvisorError as exc:
        assert isinstance(exc, ConfigError) and str(exc).startswith("edited.yaml")
        assert len(str(exc)) < MAX_MESSAGE_CHARS + 20 and "\n" not in str(exc)
        return
    assert cfg.model.length_m > 0  # a valid edit builds a model


SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-10**40, 10**40), st.floats(allow_nan=True),
                    st.text(max_size=20))


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(sorted(engineer_keys())), SCALARS)
def test_any_value_for_any_key_is_accepted_or_named(key: str, value: object) -> None:
    doc = engineer_doc()
    section, _, rest = key.partition(".")
    for k in [k for k in doc.get(section, {}) if engineer_keys().get(f"{section}.{k}", ("",))[0]
              == engineer_keys()[key][0]]:
        del doc[section][k]  # the same parameter in another unit
    doc.setdefault(section, {})[rest] = value
    try:
        cfg = parse_config(doc, "v.yaml")
    except ConfigError as exc:
        name = engineer_keys()[key][0]
        assert key in str(exc) or name in str(exc) or "lambda" in str(exc) or "id_m" in str(exc), str(exc)
        return
    spec = SPECS[engineer_keys()[key][0]]
    assert cfg.params[spec.name] is not None


@settings(max_examples=100, deadline=None)
@given(st.recursive(SCALARS, lambda kids: st.one_of(st.lists(kids, max_size=4),
                                                     st.dictionaries(st.text(max_size=8), kids, max_size=4)),
                    max_leaves=30))
def test_any_document_gives_a_config_or_a_config_error(doc: object) -> None:
    text = yaml.safe_dump(doc)
    try:
        parse_config(parse_yaml(text, "d.yaml"), "d.yaml")
    except ConfigError as exc:
        assert "\n" not in str(exc)


def test_read_yaml_reports_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot be read"):
        read_yaml(tmp_path / "absent.yaml")
