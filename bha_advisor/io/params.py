"""The advisor's parameters (pure: no rclpy), with descriptions, ranges and units.

The node declares every parameter from :data:`PARAMS` and builds its model and settings
with :func:`build_from_params`, which is also what validates a runtime change.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from bha_advisor.errors import BhaAdvisorError, InvalidInputError
from bha_advisor.model.coefficients import FORMULATIONS, UPPER_CONDITIONS
from bha_advisor.model.dimensional import Assembly, Bit, StationaryModel
from bha_advisor.twin.settings import AdvisorSettings
from bha_advisor.units import M_PER_FT, M_PER_IN

ParamValue = float | int | bool | str


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: name, default, unit, range (or choices) and description."""

    name: str
    default: ParamValue
    unit: str
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False


class ParameterError(BhaAdvisorError, ValueError):
    """A parameter value is invalid: names the parameter, the value and the reason."""

    def __init__(self, name: str, value: object, reason: str) -> None:
        self.name = name
        self.value = value
        self.reason = reason
        super().__init__(f"parameter '{name}' = {value!r}: {reason}")


_CASE_FT = 3.75 * M_PER_FT  # m, lambda1 = lambda2 = lambda4 of the thesis case study
PARAMS: tuple[ParamSpec, ...] = (
    # The assembly (defaults: the thesis case study, Gyrodata Well-Guide 7-100, MODEL.md §7).
    ParamSpec("assembly.length_m", 25 * M_PER_FT, "m", "ell: bit to upper (second) stabilizer", 0.5, 100.0),
    ParamSpec("assembly.lambda1_m", _CASE_FT, "m", "bit to first stabilizer", 0.0, 100.0),
    ParamSpec("assembly.lambda2_m", _CASE_FT, "m", "first stabilizer to lower housing bearing", 0.0, 100.0),
    ParamSpec(
        "assembly.lambda3_m",
        25 * M_PER_FT - 3 * _CASE_FT,
        "m",
        "between the housing bearings (carries the actuator)",
        0.0,
        100.0,
    ),
    ParamSpec("assembly.lambda4_m", _CASE_FT, "m", "upper housing bearing to upper stabilizer", 0.0, 100.0),
    ParamSpec(
        "assembly.actuator_fraction_of_lambda3",
        0.5,
        "1",
        "actuator position inside lambda3, from the upper bearing (0) to the lower (1)",
        0.0,
        1.0,
    ),
    ParamSpec("assembly.od_m", 7.25 * M_PER_IN, "m", "equivalent collar outer diameter", 0.01, 1.0),
    ParamSpec("assembly.id_m", 2.25 * M_PER_IN, "m", "equivalent collar inner diameter (< od)", 0.0, 1.0),
    ParamSpec("assembly.youngs_modulus_pa", 210e9, "Pa", "Young's modulus E", 1e9, 1e12),
    ParamSpec("assembly.steel_density_kg_m3", 8000.0, "kg/m^3", "collar density", 1000.0, 20000.0),
    ParamSpec(
        "assembly.mud_density_kg_m3",
        0.0,
        "kg/m^3",
        "mud density for buoyancy (0: no buoyancy, as in the thesis tables)",
        0.0,
        3000.0,
    ),
    ParamSpec("assembly.first_stabilizer", True, "bool", "whether the near-bit stabilizer exists"),
    ParamSpec("actuator.force_max_n", 7.5e3, "N", "actuator limit |F| (Table 7: 7.5 kN)", 1.0, 1e6),
    ParamSpec("bit.radius_m", 4.25 * M_PER_IN, "m", "bit radius a", 0.01, 1.0),
    ParamSpec("bit.gauge_height_m", 8.5 * M_PER_IN, "m", "gauge height b (MODEL.md §7 reading)", 0.0, 1.0),
    ParamSpec("bit.xi", 75.0, "1", "xi_r = zeta/zeta' (O(10) active, O(100) passive gauge)", 0.0, 1e4),
    ParamSpec("bit.g1_n", 10e3, "N", "frictional threshold G1", 0.0, 1e6),
    ParamSpec("bit.g0_n_m", 0.0, "N m", "bit-rock moment offset G0 (0 in the thesis)", -1e6, 1e6),
    ParamSpec("bit.g2_n", 0.0, "N", "bit-rock lateral offset G2 (0 in the thesis)", -1e6, 1e6),
    ParamSpec("bit.overgauge0", 0.0, "1", "baseline overgauge Xi0", 0.0, 1.0),
    ParamSpec(
        "model.formulation", "consistent", "", "end-rotation formulation (MODEL.md §4)", choices=FORMULATIONS
    ),
    ParamSpec("model.upper", "blocked", "", "upper-stabilizer rotation", choices=UPPER_CONDITIONS),
    ParamSpec(
        "model.hold_band_deg_per_30m", 0.01, "deg/30 m", "|build rate| below this is 'hold'", 0.0, 10.0
    ),
    # The advisor.
    ParamSpec(
        "advisor.target_build_rate_deg_per_30m",
        0.0,
        "deg/30 m",
        "target signed build rate for the recommended force (> 0 builds)",
        -30.0,
        30.0,
    ),
    ParamSpec(
        "advisor.project_survey_to_bit",
        False,
        "bool",
        "project the survey to the BHA chord with the predicted curvature",
    ),
    ParamSpec(
        "advisor.sensor_to_bit_m",
        15.0,
        "m",
        "survey sensor to bit distance, used when the bit depth is unknown",
        0.0,
        200.0,
    ),
    ParamSpec("advisor.wob_stale_s", 10.0, "s", "WOB older than this (by stamps) is stale", 0.001, 1e6),
    ParamSpec("advisor.force_stale_s", 10.0, "s", "steering command older than this is stale", 0.001, 1e6),
    ParamSpec("advisor.survey_stale_s", 7200.0, "s", "survey older than this is stale", 0.001, 1e7),
    ParamSpec(
        "advisor.max_input_rate_hz",
        5000.0,
        "Hz",
        "input rate (by stamps) above which INPUT_RATE_HIGH is flagged",
        1.0,
        1e7,
    ),
    # Topics and QoS: fixed at start-up.
    ParamSpec("topics.wob", "wob", "", "input: bha_advisor_msgs/WeightOnBit", read_only=True),
    ParamSpec(
        "topics.steering", "rss_command", "", "input: bha_advisor_msgs/SteeringCommand", read_only=True
    ),
    ParamSpec("topics.survey", "survey", "", "input: bha_advisor_msgs/SurveyStation", read_only=True),
    ParamSpec("topics.advisory", "advisory", "", "output: bha_advisor_msgs/Advisory", read_only=True),
    ParamSpec(
        "rerun.mode",
        "off",
        "",
        "live Rerun view: off, connect (stream to a running viewer at rerun.url) or save (to rerun.path)",
        choices=("off", "connect", "save"),
        read_only=True,
    ),
    ParamSpec("rerun.url", "rerun+http://127.0.0.1:9876/proxy", "", "viewer gRPC URL for rerun.mode connect",
              read_only=True),
    ParamSpec("rerun.path", "bha_advisor_live.rrd", "", "recording file for rerun.mode save", read_only=True),
    ParamSpec(
        "qos.advisory_depth",
        1,
        "messages",
        "advisory history depth (1: the newest is latched for late joiners)",
        1,
        100000,
        read_only=True,
    ),
    ParamSpec(
        "qos.input_depth",
        100,
        "messages",
        "queue depth of the WOB and steering subscriptions",
        1,
        100000,
        read_only=True,
    ),
)
SPECS: dict[str, ParamSpec] = {p.name: p for p in PARAMS}
NODE_ONLY_PARAMS = frozenset({"executor", "use_sim_time"})  # process settings, not the advisor's



def defaults() -> dict[str, ParamValue]:
    """Every parameter at its default."""
    return {p.name: p.default for p in PARAMS}


def check_value(spec: ParamSpec, value: Any) -> None:
    """Type, finiteness, range and choices of one value. Raises ParameterError."""
    d = spec.default
    if isinstance(d, bool):
        if not isinstance(value, bool):
            raise ParameterError(spec.name, value, "must be true or false")
        return
    if isinstance(d, str):
        if not isinstance(value, str):
            raise ParameterError(spec.name, value, "must be a string")
        if spec.choices and value not in spec.choices:
            raise ParameterError(spec.name, value, "must be one of " + ", ".join(spec.choices))
        if not spec.choices and not value:
            raise ParameterError(spec.name, value, "must not be empty")
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(spec.name, value, f"must be a number ({spec.unit})")
    if isinstance(d, int) and not isinstance(value, int):
        raise ParameterError(spec.name, value, "must be an integer")
    if not math.isfinite(float(value)):
        raise ParameterError(spec.name, value, "must be finite")
    if spec.low is not None and spec.high is not None and not spec.low <= value <= spec.high:
        raise ParameterError(spec.name, value, f"outside [{spec.low:g}, {spec.high:g}] {spec.unit}")


_FIELD_TO_PARAM = {
    "length_m": "assembly.length_m",
    "lambda1_m": "assembly.lambda1_m",
    "lambda2_m": "assembly.lambda2_m",
    "lambda3_m": "assembly.lambda3_m",
    "lambda4_m": "assembly.lambda4_m",
    "lambda1_m+lambda2_m+lambda3_m+lambda4_m": "assembly.lambda1_m+lambda2_m+lambda3_m+lambda4_m",
    "od_m": "assembly.od_m",
    "id_m": "assembly.id_m",
    "youngs_modulus_pa": "assembly.youngs_modulus_pa",
    "steel_density_kg_m3": "assembly.steel_density_kg_m3",
    "mud_density_kg_m3": "assembly.mud_density_kg_m3",
    "actuator_force_max_n": "actuator.force_max_n",
    "radius_m": "bit.radius_m",
    "gauge_height_m": "bit.gauge_height_m",
    "xi": "bit.xi",
    "g1_n": "bit.g1_n",
    "g0_n_m": "bit.g0_n_m",
    "g2_n": "bit.g2_n",
    "overgauge0": "bit.overgauge0",
}


def params_from_yaml(path: str | Path, node_name: str = "bha_advisor") -> dict[str, Any]:
    """The parameters of one node in a ROS params file, flattened to dotted names.

    Raises:
        ParameterError: the file cannot be read, is not YAML, or has no section for the node.
    """
    try:
        doc = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise ParameterError(str(path), None, f"cannot read the params file: {exc}") from None
    section = doc.get(node_name, {}) if isinstance(doc, dict) else None
    params = section.get("ros__parameters") if isinstance(section, dict) else None
    if not isinstance(params, dict):
        raise ParameterError(f"{node_name}.ros__parameters", None, f"missing in {path}")
    flat: dict[str, Any] = {}

    def walk(prefix: str, d: dict[str, Any]) -> None:
        for k, v in d.items():
            name = f"{prefix}{k}"
            if isinstance(v, dict):
                walk(name + ".", v)
            else:
                flat[name] = v

    walk("", params)
    return flat


def build_from_params(values: Mapping[str, Any]) -> tuple[StationaryModel, AdvisorSettings]:
    """Validate a full parameter set and build the model and the advisor settings.

    Raises:
        ParameterError: naming the parameter, the value and the reason.
    """
    unknown = set(values) - set(SPECS) - NODE_ONLY_PARAMS
    if unknown:
        name = sorted(unknown)[0]
        raise ParameterError(name, values[name], "unknown parameter")
    v = {**defaults(), **{k: x for k, x in values.items() if k in SPECS}}
    for spec in PARAMS:
        check_value(spec, v[spec.name])
    lam3 = float(v["assembly.lambda3_m"])
    try:
        assembly = Assembly(
            length_m=float(v["assembly.length_m"]),
            lambda1_m=float(v["assembly.lambda1_m"]),
            lambda2_m=float(v["assembly.lambda2_m"]),
            lambda3_m=lam3,
            lambda4_m=float(v["assembly.lambda4_m"]),
            actuator_from_upper_stabilizer_m=float(v["assembly.lambda4_m"])
            + float(v["assembly.actuator_fraction_of_lambda3"]) * lam3,
            od_m=float(v["assembly.od_m"]),
            id_m=float(v["assembly.id_m"]),
            youngs_modulus_pa=float(v["assembly.youngs_modulus_pa"]),
            steel_density_kg_m3=float(v["assembly.steel_density_kg_m3"]),
            mud_density_kg_m3=float(v["assembly.mud_density_kg_m3"]) or None,
            first_stabilizer=bool(v["assembly.first_stabilizer"]),
            actuator_force_max_n=float(v["actuator.force_max_n"]),
        )
        bit = Bit(
            radius_m=float(v["bit.radius_m"]),
            gauge_height_m=float(v["bit.gauge_height_m"]),
            xi=float(v["bit.xi"]),
            g1_n=float(v["bit.g1_n"]),
            g0_n_m=float(v["bit.g0_n_m"]),
            g2_n=float(v["bit.g2_n"]),
            overgauge0=float(v["bit.overgauge0"]),
        )
        model = StationaryModel(
            assembly,
            bit,
            formulation=str(v["model.formulation"]),
            upper=str(v["model.upper"]),
            hold_band_deg_per_30m=float(v["model.hold_band_deg_per_30m"]),
        )
    except InvalidInputError as exc:
        name = _FIELD_TO_PARAM.get(exc.field, exc.field)
        raise ParameterError(name, exc.value, str(exc)) from None
    settings = AdvisorSettings(
        target_build_rate_deg_per_30m=float(v["advisor.target_build_rate_deg_per_30m"]),
        project_survey_to_bit=bool(v["advisor.project_survey_to_bit"]),
        sensor_to_bit_m=float(v["advisor.sensor_to_bit_m"]),
        wob_stale_s=float(v["advisor.wob_stale_s"]),
        force_stale_s=float(v["advisor.force_stale_s"]),
        survey_stale_s=float(v["advisor.survey_stale_s"]),
        max_input_rate_hz=float(v["advisor.max_input_rate_hz"]),
    )
    return model, settings
