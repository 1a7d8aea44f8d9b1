"""The advisor's parameters (pure: no rclpy), with descriptions, ranges and units.

The node declares every parameter from :data:`PARAMS` and builds its model and settings
with :func:`build_from_params`, which is also what validates a runtime change.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from bha_advisor.errors import BhaAdvisorError, ConfigError, InvalidInputError, bounded_repr
from bha_advisor.model.coefficients import FORMULATIONS, UPPER_CONDITIONS
from bha_advisor.model.dimensional import Assembly, Bit, StationaryModel
from bha_advisor.params.safeyaml import read_yaml, read_yaml_bytes
from bha_advisor.twin.assimilation import TwinConfig
from bha_advisor.twin.calibration import ESTIMATORS, CalibrationConfig, full_force_curvature_per_m
from bha_advisor.twin.calibration_names import PRIOR_FIELDS, SIGMA_FIELDS
from bha_advisor.twin.samples_continuous import CONTINUOUS_MODES, ContinuousConfig
from bha_advisor.twin.settings import (
    CALIBRATION_MODES,
    TARGET_MODES,
    TVD_BELOW_FIRST_STATION,
    AdvisorSettings,
)
from bha_advisor.units import M_PER_FT, M_PER_IN, N_PER_KN, RAD_PER_DEG, dls_deg_per_30m_to_curvature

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
    may_be_empty: bool = False
    in_file: str = "optional"  # when a params file leaves it out: one of IN_FILE_RULES


# What a params file that leaves a parameter out gets: refused by name (the assembly: a
# missing length or diameter would silently be the case study's), the default with a warning
# naming it and the value used, or the default silently (settings, not the assembly).
IN_FILE_REQUIRED = "required"
IN_FILE_WARNED = "warned"
IN_FILE_OPTIONAL = "optional"
IN_FILE_RULES = (IN_FILE_REQUIRED, IN_FILE_WARNED, IN_FILE_OPTIONAL)


class ParameterError(BhaAdvisorError, ValueError):
    """A parameter value is invalid: names the parameter, the value and the reason."""

    def __init__(self, name: str, value: object, reason: str) -> None:
        self.name = name
        self.value = value
        self.reason = reason
        super().__init__(f"parameter {bounded_repr(name)} = {bounded_repr(value)}: {reason}")


_CASE_FT = 3.75 * M_PER_FT  # m, lambda1 = lambda2 = lambda4 of the thesis case study
LENGTH_DECIMALS = 9  # a length default in m to the nm: the decimal the shipped params file writes


def _inches(inches: float) -> float:
    """A length given in inches, in m rounded to LENGTH_DECIMALS (7.25 in -> 0.18415, not 0.18414999...)."""
    return round(inches * M_PER_IN, LENGTH_DECIMALS)


PARAMS: tuple[ParamSpec, ...] = (
    # The assembly (defaults: the thesis case study, Gyrodata Well-Guide 7-100, docs/model.md §5).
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
    ParamSpec("assembly.od_m", _inches(7.25), "m", "equivalent collar outer diameter", 0.01, 1.0),
    ParamSpec("assembly.id_m", _inches(2.25), "m", "equivalent collar inner diameter (< od)", 0.0, 1.0),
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
    ParamSpec(
        "actuator.rated_dls_deg_per_30m",
        6.0,
        "deg/30 m",
        "the RSS tool's rated curvature (DLS) at 100 % steering ratio, from its data sheet; point-the-bit "
        "tools are rated about 5-8 deg/100 ft = 4.6-7.3 deg/30 m (MODEL.md §11). A ratio r commands "
        "r times this (bha_advisor/model/rss_command.py). With calibration.estimator adaptive it sets the "
        "steering gain's prior: this over the model's curvature at full force",
        0.01,
        60.0,
    ),
    ParamSpec("bit.radius_m", _inches(4.25), "m", "bit radius a", 0.01, 1.0),
    ParamSpec("bit.gauge_height_m", _inches(8.5), "m", "gauge height b (docs/model.md §5)", 0.0, 1.0),
    ParamSpec("bit.xi", 75.0, "1", "xi_r = zeta/zeta' (O(10) active, O(100) passive gauge)", 0.0, 1e4),
    ParamSpec("bit.g1_n", 10e3, "N", "frictional threshold G1", 0.0, 1e6),
    ParamSpec("bit.g0_n_m", 0.0, "N m", "bit-rock moment offset G0 (0 in the thesis)", -1e6, 1e6),
    ParamSpec("bit.g2_n", 0.0, "N", "bit-rock lateral offset G2 (0 in the thesis)", -1e6, 1e6),
    ParamSpec("bit.overgauge0", 0.0, "1", "baseline overgauge Xi0", 0.0, 1.0),
    ParamSpec(
        "model.formulation", "consistent", "", "end-rotation formulation (docs/model.md §3)",
        choices=FORMULATIONS
    ),
    ParamSpec("model.upper", "blocked", "", "upper-stabilizer rotation", choices=UPPER_CONDITIONS),
    ParamSpec(
        "model.hold_band_deg_per_30m", 0.01, "deg/30 m", "|build rate| below this is 'hold'", 0.0, 10.0
    ),
    # The advisor.
    ParamSpec(
        "advisor.target_build_rate_deg_per_30m",
        0.2,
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
    # Stamp plausibility: a poisoned stamp must not freeze the advisor.
    ParamSpec("advisor.max_stamp_lead_s", 86400.0, "s",
              "a stamp further ahead of the newest input is rejected as implausible", 1.0, 1e9),
    ParamSpec("advisor.max_wall_clock_lead_s", 31_622_400.0, "s",
              "live node only: a stamp further ahead of the wall clock is rejected (0: no check)", 0.0, 1e10),
    ParamSpec("advisor.stamp_resync_after", 10, "messages",
              "consecutive out-of-order or too-far-ahead stamps on one input before 'now' is "
              "resynchronised to that input's stamps", 1, 1000000),
    ParamSpec("advisor.plan_file", "", "", "well plan: a WITSML 1.4.1 trajectory or a CSV of md, "
              "inclination, azimuth ('' = none); with the twin on it is the target (the arc back to it), "
              "and replay reports the distance to it (docs/plan.md)",
              read_only=True, may_be_empty=True),
    ParamSpec("advisor.plan_look_ahead_m", 30.0, "m", "the arc back to the plan reaches the plan's direction "
              "this far ahead along the plan", 1.0, 1000.0),
    ParamSpec("advisor.off_plan_sigma", 3.0, "1", "FLAG_OFF_PLAN when the projected bit is further from the "
              "plan than this many sigma of its position", 0.1, 100.0),
    # Topics and QoS: fixed at start-up.
    ParamSpec("topics.wob", "wob", "", "input: bha_advisor_msgs/WeightOnBit", read_only=True),
    ParamSpec(
        "topics.steering", "rss_command", "", "input: bha_advisor_msgs/SteeringCommand", read_only=True
    ),
    ParamSpec("topics.survey", "survey", "", "input: bha_advisor_msgs/SurveyStation", read_only=True),
    ParamSpec("topics.continuous_inclination", "continuous_inclination", "",
              "input: bha_advisor_msgs/ContinuousInclination", read_only=True),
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
        "queue depth of the continuous inclination subscription (WOB and steering keep all)",
        1,
        100000,
        read_only=True,
    ),
)
# The twin (docs/model.md §7-8): calibration against surveys, projection ahead of the bit, target.
# The priors are physical (see CalibrationConfig), not fitted to any well.
TWIN_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("calibration.mode", "off", "", "online: learn from every survey; off: physics only "
              "(today's advisories)", choices=CALIBRATION_MODES),
    ParamSpec("calibration.state_path", "", "", "calibration state file, loaded at start and saved after "
              "each update and at shutdown ('' = none); only a state of this assembly (or nothing, in a "
              "folder that can be written) may be there: anything else is an error at start-up, left "
              "untouched",
              read_only=True, may_be_empty=True),
    ParamSpec("calibration.prior_steering_gain", 1.0, "1", "prior steering gain g_Phi (tool yield)",
              -10.0, 10.0),
    ParamSpec("calibration.prior_gravity_gain", 1.0, "1", "prior gravity gain g_w", -10.0, 10.0),
    ParamSpec("calibration.prior_build_bias_deg_per_30m", 0.0, "deg/30 m", "prior build bias (formation)",
              -30.0, 30.0),
    ParamSpec("calibration.prior_walk_bias_deg_per_30m", 0.0, "deg/30 m", "prior walk bias (> 0 right)",
              -30.0, 30.0),
    ParamSpec("calibration.sigma_steering_gain", 1.0, "1", "prior 1 sigma of the steering gain", 1e-6, 10.0),
    ParamSpec("calibration.sigma_gravity_gain", 1.0, "1", "prior 1 sigma of the gravity gain", 1e-6, 10.0),
    ParamSpec("calibration.sigma_build_bias_deg_per_30m", 2.0, "deg/30 m", "prior 1 sigma of the build bias",
              1e-6, 30.0),
    ParamSpec("calibration.sigma_walk_bias_deg_per_30m", 2.0, "deg/30 m", "prior 1 sigma of the walk bias",
              1e-6, 30.0),
    ParamSpec("calibration.process_gain_per_sqrt_m", 0.005, "1/sqrt(m)", "random walk of the gains per metre "
              "drilled (1 sigma after 1 m)", 0.0, 1.0),
    ParamSpec("calibration.process_bias_deg_per_30m_per_sqrt_m", 0.02, "deg/30 m/sqrt(m)",
              "random walk of the biases per metre drilled (formations change)", 0.0, 10.0),
    ParamSpec("calibration.survey_inclination_sigma_deg", 0.1, "deg", "survey inclination noise (ISCWSA MWD "
              "order)", 1e-4, 10.0),
    ParamSpec("calibration.survey_azimuth_sigma_deg", 0.1, "deg", "survey cross-axial direction noise (the "
              "azimuth sigma is this / sin(inclination))", 1e-4, 10.0),
    ParamSpec("calibration.gate_sigma", 4.0, "1", "innovations beyond this many sigma are outliers "
              "(fixed estimator)", 1.0, 100.0),
    ParamSpec("calibration.estimator", "adaptive", "", "fixed: the bias noise above and the gate; "
              "adaptive: the bias noise estimated online (a bank of filters, grid maximum likelihood), "
              "interval-mean update, no gate, gravity gain kept in [0, 2.5]", choices=ESTIMATORS),
    ParamSpec("calibration.bias_noise_prior_deg_per_30m_per_sqrt_m", 0.3, "deg/30 m/sqrt(m)",
              "adaptive estimator: centre of the log-normal hyperprior of the bias noise (tuned on the Volve "
              "F-9 A 12 1/4 in alone)", 1e-3, 10.0),
    ParamSpec("calibration.bias_noise_prior_decades", 0.5, "1", "adaptive estimator: spread of that "
              "hyperprior, in decades (log10) of the bias noise", 0.01, 10.0),
    ParamSpec("continuous.mode", "assimilate", "", "assimilate: MWD continuous inclination/azimuth moves the "
              "calibration between surveys (with calibration.mode online); off: the readings are not used",
              choices=CONTINUOUS_MODES),
    ParamSpec("continuous.inclination_sigma_deg", 0.5, "deg", "continuous inclination noise (noisier than a "
              "survey: 0.2-0.3 by tool specifications, 0.5 on the Volve F-9 A readings)", 1e-4, 10.0),
    ParamSpec("continuous.azimuth_sigma_deg", 3.0, "deg", "continuous cross-axial direction noise (the "
              "azimuth sigma is this / sin(inclination); 3 on the Volve F-9 A readings)", 1e-4, 30.0),
    ParamSpec("continuous.interval_m", 10.0, "m", "sensor depth one continuous observation spans at least "
              "(its two readings)", 0.5, 1000.0),
    ParamSpec("continuous.min_spacing_m", 0.1, "m", "readings closer than this in sensor depth to the last "
              "kept one are dropped (the rate limit)", 1e-3, 100.0),
    ParamSpec("continuous.spike_deg", 5.0, "deg", "a reading further than this (plus 10 deg/30 m over the "
              "distance) from the last kept reading or survey is a spike, not assimilated", 0.1, 180.0),
    ParamSpec("projection.ahead_m", 30.0, "m", "projection length ahead of the bit", 0.0, 1000.0),
    ParamSpec("projection.tie_in_tvd_m", 0.0, "m", "TVD of the first survey station received", -1e5, 1e5),
    ParamSpec("projection.tie_in_north_m", 0.0, "m", "north of the first survey station received", -1e6, 1e6),
    ParamSpec("projection.tie_in_east_m", 0.0, "m", "east of the first survey station received", -1e6, 1e6),
    ParamSpec("projection.tvd_datum", "", "", "the datum projection.tie_in_tvd_m and so every projected "
              "TVD is measured from, e.g. 'RKB' or 'MSL' ('' = none: the TVDs are below the first survey "
              "station, and projection.tie_in_tvd_m must be 0); the advisory's tvd_datum says which",
              may_be_empty=True),
    ParamSpec("target.mode", "rate", "", "rate: the build and turn rates; attitude: inclination and azimuth "
              "at target.md_m", choices=TARGET_MODES),
    ParamSpec("target.turn_rate_deg_per_30m", 0.0, "deg/30 m", "target turn rate (> 0 turns right)",
              -30.0, 30.0),
    ParamSpec("target.md_m", 0.0, "m", "md of the attitude target", 0.0, 1e5),
    ParamSpec("target.inclination_deg", 0.0, "deg", "inclination of the attitude target", 0.0, 180.0),
    ParamSpec("target.azimuth_deg", 0.0, "deg", "azimuth of the attitude target", 0.0, 360.0),
)
PARAMS = PARAMS + TWIN_PARAMS
# The assembly a params file must give in full, and the parameters whose default is intended
# (steel, no buoyancy, the thesis's zero offsets, the model options) but named when used.
ASSEMBLY_REQUIRED = (
    "assembly.length_m", "assembly.lambda1_m", "assembly.lambda2_m", "assembly.lambda3_m",
    "assembly.lambda4_m", "assembly.actuator_fraction_of_lambda3", "assembly.od_m", "assembly.id_m",
    "assembly.first_stabilizer", "actuator.force_max_n", "bit.radius_m", "bit.gauge_height_m", "bit.xi",
    "bit.g1_n",
)
ASSEMBLY_WARNED = (
    "assembly.youngs_modulus_pa", "assembly.steel_density_kg_m3", "assembly.mud_density_kg_m3",
    "bit.g0_n_m", "bit.g2_n", "bit.overgauge0", "model.formulation", "model.upper",
    "model.hold_band_deg_per_30m",
)
PARAMS = tuple(
    replace(p, in_file=IN_FILE_REQUIRED if p.name in ASSEMBLY_REQUIRED
            else IN_FILE_WARNED if p.name in ASSEMBLY_WARNED else IN_FILE_OPTIONAL)
    for p in PARAMS
)
# AdvisorSettings fields set by a parameter outside advisor.*: field -> (parameter, factor to SI).
# The field ``twin`` is built from calibration.* and projection.* (see _twin_settings).
SETTING_PARAMS: dict[str, tuple[str, float]] = {
    "calibration_mode": ("calibration.mode", 1.0),
    "target_mode": ("target.mode", 1.0),
    "target_turn_rate_deg_per_30m": ("target.turn_rate_deg_per_30m", 1.0),
    "target_md_m": ("target.md_m", 1.0),
    "target_inclination_rad": ("target.inclination_deg", RAD_PER_DEG),
    "target_azimuth_rad": ("target.azimuth_deg", RAD_PER_DEG),
}
SPECS: dict[str, ParamSpec] = {p.name: p for p in PARAMS}
# Process settings, not the advisor's: the node's executor and the parameters rclpy declares.
NODE_ONLY_PARAMS = frozenset({"executor", "use_sim_time", "start_type_description_service"})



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
        if not spec.choices and not value and not spec.may_be_empty:
            raise ParameterError(spec.name, value, "must not be empty")
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(spec.name, value, f"must be a number ({spec.unit})")
    if isinstance(d, int) and not isinstance(value, int):
        raise ParameterError(spec.name, value, "must be an integer")
    try:
        finite = math.isfinite(float(value))
    except OverflowError:  # an integer beyond the float range
        raise ParameterError(spec.name, value, "too large for a number") from None
    if not finite:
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


NODE_NAME = "bha_advisor"  # the node's name, and the section a params file gives it
_ROS_KEY = "ros__parameters"

# The engineer-friendly form: the same table, with a length in m, ft or in and a force in N or kN.
# The key suffix replaces the SI suffix of the parameter name (``bit.radius_m`` -> ``bit.radius_in``).
UNIT_ALTERNATIVES: dict[str, dict[str, float]] = {
    "m": {"_m": 1.0, "_ft": M_PER_FT, "_in": M_PER_IN},
    "N": {"_n": 1.0, "_kn": N_PER_KN},
}


def engineer_keys() -> dict[str, tuple[str, float]]:
    """Every key of the engineer form -> (parameter name, factor to SI), generated from PARAMS."""
    keys: dict[str, tuple[str, float]] = {}
    for spec in PARAMS:
        alternatives = UNIT_ALTERNATIVES.get(spec.unit, {})
        si_suffix = next((s for s in alternatives if spec.name.endswith(s) and alternatives[s] == 1.0), None)
        if si_suffix is None:
            keys[spec.name] = (spec.name, 1.0)
            continue
        stem = spec.name[: -len(si_suffix)]
        for suffix, factor in alternatives.items():
            keys[stem + suffix] = (spec.name, factor)
    return keys


def to_engineer_form(values: Mapping[str, Any], units: Mapping[str, str]) -> dict[str, Any]:
    """A nested engineer-form document of ``values``, with the unit of each kind chosen by ``units``.

    ``units`` maps a table unit to a key suffix, e.g. ``{"m": "_ft", "N": "_kn"}``; this is the
    inverse of :func:`params_from_document` on that form.
    """
    doc: dict[str, Any] = {}
    for spec in PARAMS:
        if spec.name not in values:
            continue
        value = values[spec.name]
        key = spec.name
        suffix = units.get(spec.unit)
        alternatives = UNIT_ALTERNATIVES.get(spec.unit, {})
        if suffix is not None and suffix in alternatives:
            si_suffix = next(s for s in alternatives if alternatives[s] == 1.0)
            key = spec.name[: -len(si_suffix)] + suffix
            value = float(value) / alternatives[suffix]
        section, _, rest = key.partition(".")
        doc.setdefault(section, {})[rest] = value
    return doc


def _is_section(name: str) -> bool:
    """Whether ``name`` is a section of the table (``bit``, ``assembly``), not a parameter."""
    return name not in SPECS and any(p.startswith(name + ".") for p in SPECS)


def _flatten(prefix: str, d: Mapping[Any, Any], out: dict[str, Any], source: str) -> None:
    for k, v in d.items():
        if not isinstance(k, str):
            raise ConfigError(source, f"{prefix}{k!r}", k, "a parameter name must be a string")
        name = f"{prefix}{k}"
        if (v is None or v == {}) and _is_section(name):
            needed = [p.name for p in PARAMS
                      if p.name.startswith(name + ".") and p.in_file == IN_FILE_REQUIRED]
            what = f" ({', '.join(needed)} must be given)" if needed else " or leave the section out"
            raise ConfigError(source, name, v, f"empty section: give its parameters{what}")
        if isinstance(v, dict):
            _flatten(name + ".", v, out, source)
        elif name in out:
            raise ConfigError(source, name, v, "given twice")
        else:
            out[name] = v


def _section_matches(key: str, node_fqn: str) -> bool:
    """Whether a params-file section key applies to the node, by rcl's rules.

    A key without a leading ``/`` is taken from the root namespace; ``*`` matches one name
    token and ``**`` any number of tokens (``/**`` is every node).
    """
    pattern = [t for t in (key if key.startswith("/") else "/" + key).split("/") if t]
    tokens = [t for t in node_fqn.split("/") if t]

    def match(i: int, j: int) -> bool:
        if i == len(pattern):
            return j == len(tokens)
        if pattern[i] == "**":
            return any(match(i + 1, k) for k in range(j, len(tokens) + 1))
        if j < len(tokens) and pattern[i] in ("*", tokens[j]):
            return match(i + 1, j + 1)
        return False

    return match(0, 0)


def ros_sections(doc: Any, node_fqn: str, source: str) -> list[tuple[str, dict[str, Any]]]:
    """The ``ros__parameters`` sections of a ROS params document that apply to the node.

    In the order rcl applies them: wildcard sections first, then the node's own, each in file
    order (a later value wins).

    Raises:
        ConfigError: the document is not a params file, or no section applies to the node.
    """
    if not isinstance(doc, dict):
        raise ConfigError(source, "<document>", type(doc).__name__, "must be a mapping of node names")
    found: list[tuple[str, dict[str, Any]]] = []
    for key, section in doc.items():
        if not (isinstance(section, dict) and _ROS_KEY in section):
            raise ConfigError(source, str(key), type(section).__name__,
                              f"a node section must hold '{_ROS_KEY}'")
        extra = sorted(map(str, set(section) - {_ROS_KEY}))
        if extra:
            raise ConfigError(source, f"{key}.{extra[0]}", section[extra[0]],
                              f"unexpected beside '{_ROS_KEY}'")
        params = section[_ROS_KEY]
        if not isinstance(params, dict):
            raise ConfigError(source, f"{key}.{_ROS_KEY}", params, "must be a mapping of parameters")
        if _section_matches(str(key), node_fqn):
            found.append((str(key), params))
    if not found:
        names = ", ".join(map(str, doc)) or "none"
        raise ConfigError(source, "<sections>", names, f"no section applies to node {node_fqn} "
                          f"(give '{node_fqn.rsplit('/', 1)[-1]}:', '{node_fqn}:' or '/**:')")
    for key, params in found:
        if not params:
            raise ConfigError(source, f"{key}.{_ROS_KEY}", params, "empty section: give the parameters")
    found.sort(key=lambda kv: "*" not in kv[0])  # stable: wildcards first, then the node's own
    return found


def _check_ros_type(name: str, value: Any, source: str) -> None:
    """ROS parameters are typed: a float parameter written as ``7500`` is an integer to rcl."""
    spec = SPECS.get(name)
    if spec is None or isinstance(spec.default, (bool, str)):
        return
    if isinstance(spec.default, float) and isinstance(value, int) and not isinstance(value, bool):
        raise ConfigError(source, name, value, f"write {value}.0: a ROS parameter of type double "
                          "needs a decimal point (the node would refuse an integer)")


def refuse_empty_sections(doc: Any, source: str) -> None:
    """Refuse an empty section in any node's ``ros__parameters`` of a ROS params document.

    What can be checked before the node has its name: rcl refuses a section without a value
    with a parser message and takes an empty mapping as nothing given; this names the file and
    the section either way, as :func:`ros_sections` does for the node's own sections.

    Raises:
        ConfigError: naming the file and the empty section.
    """
    if not is_ros_document(doc):
        return
    for key, section in doc.items():
        params = section.get(_ROS_KEY) if isinstance(section, dict) else None
        if isinstance(params, dict) and not params:
            raise ConfigError(source, f"{key}.{_ROS_KEY}", params, "empty section: give the parameters")
        if isinstance(params, dict):
            _flatten("", params, {}, source)


def is_ros_document(doc: Any) -> bool:
    """Whether a parsed document is in the ROS params form (node -> ros__parameters)."""
    return isinstance(doc, dict) and any(isinstance(v, dict) and _ROS_KEY in v for v in doc.values())


def params_from_document(doc: Any, source: str = "<memory>", node_name: str = NODE_NAME) -> dict[str, Any]:
    """The node's parameters, flattened to dotted names, from either form of the configuration.

    - ROS form: ``bha_advisor:`` (or ``/bha_advisor:``, ``/**:``) -> ``ros__parameters:`` ->
      the parameters, nested by their dotted names, SI units, as the node reads it.
    - Engineer form: the same nesting without the node section, lengths and forces in any of
      the units of :data:`UNIT_ALTERNATIVES` (``length_ft``, ``g1_kn``).

    Names are checked against the table; values are checked by :func:`build_from_params`.

    Raises:
        ConfigError: an unknown key, a key given twice (in two units), a mistyped value.
    """
    node_fqn = node_name if node_name.startswith("/") else "/" + node_name
    flat: dict[str, Any] = {}
    if is_ros_document(doc):
        for _, params in ros_sections(doc, node_fqn, source):
            section: dict[str, Any] = {}
            _flatten("", params, section, source)
            for name, value in section.items():
                _check_ros_type(name, value, source)
            flat.update(section)
        return flat
    if not isinstance(doc, dict):
        raise ConfigError(source, "<document>", type(doc).__name__,
                          f"must be a mapping: '{node_name}: {_ROS_KEY}: ...' or the engineer form")
    raw: dict[str, Any] = {}
    _flatten("", doc, raw, source)
    keys = engineer_keys()
    for key, value in raw.items():
        if key not in keys:
            if key in NODE_ONLY_PARAMS:
                flat[key] = value
                continue
            raise ConfigError(source, key, value, "unknown key" + _suggest(key, keys))
        name, factor = keys[key]
        if name in flat:
            raise ConfigError(source, key, value, f"'{name}' given twice (in two units)")
        if factor != 1.0:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(source, key, value, f"must be a number ({key.rsplit('_', 1)[-1]})")
            try:
                value = float(value) * factor
            except OverflowError:
                raise ConfigError(source, key, value, "too large") from None
        flat[name] = value
    return flat


def _suggest(key: str, keys: Mapping[str, object]) -> str:
    import difflib

    close = difflib.get_close_matches(key, list(keys), n=1)
    return f"; did you mean '{close[0]}'?" if close else ""


def params_from_yaml(path: str | Path, node_name: str = NODE_NAME) -> dict[str, Any]:
    """The node's parameters from a configuration file (either form), flattened to dotted names.

    The file is read by :func:`bha_advisor.params.safeyaml.read_yaml` (UTF-8, no aliases, no
    duplicate keys, bounded size and depth).

    Raises:
        ConfigError: the file cannot be read, is not acceptable YAML, or has no section for the node.
    """
    return params_from_document(read_yaml(path), str(path), node_name)


def rated_curvature_per_m(values: Mapping[str, Any]) -> float:
    """The RSS tool's rated curvature at 100 % steering ratio (1/m), from
    ``actuator.rated_dls_deg_per_30m`` (the default when not given).

    Raises:
        ParameterError: the value is not a number in its range.
    """
    spec = SPECS["actuator.rated_dls_deg_per_30m"]
    value = values.get(spec.name, spec.default)
    check_value(spec, value)
    return dls_deg_per_30m_to_curvature(float(value))


class ParamsFile(dict[str, Any]):
    """The parameters read from one params file (dotted names, SI), with where they came from.

    ``path`` and ``sha256`` (of the bytes parsed) name the file; ``defaulted`` lists the
    parameters of :data:`ASSEMBLY_WARNED` the file left out, with the default used.
    """

    def __init__(self, values: Mapping[str, Any], path: str, sha256: str,
                 defaulted: tuple[tuple[str, ParamValue], ...] = ()) -> None:
        super().__init__(values)
        self.path = path
        self.sha256 = sha256
        self.defaulted = defaulted

    def warnings(self) -> list[str]:
        """One line per defaulted parameter: its name, the value used and the unit."""
        return default_warnings(self.path, self.defaulted)


def default_warnings(source: str, defaulted: tuple[tuple[str, ParamValue], ...]) -> list[str]:
    """One line per parameter a params file left out and took the default of: the file, the
    name, the value used and the unit."""
    return [f"{source}: '{name}' not given: using {value!r} {SPECS[name].unit}".rstrip()
            for name, value in defaulted]


MISSING_SHOWN = 6  # missing parameters named in one error line (the rest are counted)


def check_complete(values: Mapping[str, Any], source: str) -> tuple[tuple[str, ParamValue], ...]:
    """Refuse a params file that leaves out a parameter of :data:`ASSEMBLY_REQUIRED`.

    Returns the parameters of :data:`ASSEMBLY_WARNED` it leaves out, with the default used.

    Raises:
        ConfigError: naming the file and every missing parameter.
    """
    for name, value in values.items():  # a value given but wrong is named before what is missing
        if name in SPECS:
            try:
                check_value(SPECS[name], value)
            except ParameterError as exc:
                raise ConfigError(source, name, value, exc.reason) from None
    missing = [p.name for p in PARAMS if p.in_file == IN_FILE_REQUIRED and p.name not in values]
    if missing:
        shown = ", ".join(missing[:MISSING_SHOWN])
        more = f" and {len(missing) - MISSING_SHOWN} more" if len(missing) > MISSING_SHOWN else ""
        raise ConfigError(source, missing[0], "<missing>",
                          f"the assembly must be given in full: missing {shown}{more}")
    return tuple((p.name, p.default) for p in PARAMS if p.in_file == IN_FILE_WARNED and p.name not in values)


def read_params_file(path: str | Path, node_name: str = NODE_NAME) -> ParamsFile:
    """A params file (either form) as the commands read it: :func:`params_from_yaml`, and the
    assembly given in full (:func:`check_complete`), with the file's SHA-256.

    Raises:
        ConfigError: as :func:`params_from_yaml`, or a parameter of the assembly is missing.
    """
    doc, data = read_yaml_bytes(path)
    values = params_from_document(doc, str(path), node_name)
    defaulted = check_complete(values, str(path))
    return ParamsFile(values, str(path), hashlib.sha256(data).hexdigest(), defaulted)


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
        bit = Bit(**section_floats(v, "bit", BIT_FIELDS))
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
        project_survey_to_bit=bool(v["advisor.project_survey_to_bit"]),
        stamp_resync_after=int(v["advisor.stamp_resync_after"]),
        **section_floats(v, "advisor", ADVISOR_FLOAT_FIELDS),
        **_twin_settings(v, model),
    )
    return model, settings


BIT_FIELDS = ("radius_m", "gauge_height_m", "xi", "g1_n", "g0_n_m", "g2_n", "overgauge0")
ADVISOR_FLOAT_FIELDS = ("target_build_rate_deg_per_30m", "sensor_to_bit_m", "wob_stale_s", "force_stale_s",
                        "survey_stale_s", "max_input_rate_hz", "max_stamp_lead_s", "max_wall_clock_lead_s",
                        "plan_look_ahead_m", "off_plan_sigma")
CALIBRATION_FIELDS = (*PRIOR_FIELDS, *SIGMA_FIELDS, "process_gain_per_sqrt_m",
                      "process_bias_deg_per_30m_per_sqrt_m", "survey_inclination_sigma_deg",
                      "survey_azimuth_sigma_deg", "gate_sigma", "estimator",
                      "bias_noise_prior_deg_per_30m_per_sqrt_m", "bias_noise_prior_decades")
CONTINUOUS_FLOAT_FIELDS = ("inclination_sigma_deg", "azimuth_sigma_deg", "interval_m", "min_spacing_m",
                           "spike_deg")  # the ContinuousConfig fields after its mode
CALIBRATION_CHOICE_FIELDS = ("estimator",)  # read as text, the others as floats


def section_floats(v: Mapping[str, Any], section: str, fields: tuple[str, ...]) -> dict[str, Any]:
    """The floats of one section: ``{field: float(v["<section>.<field>"])}`` for each of ``fields``.

    The one home of the rule that parameter ``section.field`` is the dataclass field ``field`` of
    that section's object (Bit, AdvisorSettings, CalibrationConfig).
    """
    return {f: float(v[f"{section}.{f}"]) for f in fields}


def calibration_config(v: Mapping[str, Any]) -> CalibrationConfig:
    """The filter's configuration from a full, checked parameter set."""
    floats = tuple(f for f in CALIBRATION_FIELDS if f not in CALIBRATION_CHOICE_FIELDS)
    choices: dict[str, Any] = {f: str(v[f"calibration.{f}"]) for f in CALIBRATION_CHOICE_FIELDS}
    return CalibrationConfig(**choices, **section_floats(v, "calibration", floats))


def rated_steering_gain(v: Mapping[str, Any], model: StationaryModel) -> float:
    """The steering gain the tool's rating implies: ``actuator.rated_dls_deg_per_30m`` over the
    model's curvature at full force (:func:`~bha_advisor.twin.calibration.full_force_curvature_per_m`;
    NaN when that is not > 0)."""
    k_full = full_force_curvature_per_m(model)
    rated = dls_deg_per_30m_to_curvature(float(v["actuator.rated_dls_deg_per_30m"]))
    return rated / k_full if k_full > 0.0 and math.isfinite(k_full) else math.nan


def tvd_datum_text(datum: str, tie_in_tvd_m: float) -> str:
    """What the projected TVDs are measured from, in words: ``TVD below RKB (first station at
    491.20 m)`` for a named datum, :data:`TVD_BELOW_FIRST_STATION` without one.

    Raises:
        ParameterError: a tie-in TVD other than 0 with no datum named (below what?), or a datum
            name that is only blanks.
    """
    if datum and not datum.strip():
        raise ParameterError("projection.tvd_datum", datum, "must name the datum (e.g. RKB, MSL) or be ''")
    if not datum:
        if tie_in_tvd_m != 0.0:
            raise ParameterError("projection.tvd_datum", datum, f"name the datum projection.tie_in_tvd_m = "
                                 f"{tie_in_tvd_m:g} m is measured from (e.g. RKB, MSL)")
        return TVD_BELOW_FIRST_STATION
    return f"TVD below {datum.strip()} (first station at {tie_in_tvd_m:.2f} m)"


def _twin_settings(v: Mapping[str, Any], model: StationaryModel | None = None) -> dict[str, Any]:
    twin = TwinConfig(
        online=v["calibration.mode"] == "online", ahead_m=float(v["projection.ahead_m"]),
        tie_in_tvd_m=float(v["projection.tie_in_tvd_m"]),
        tie_in_north_m=float(v["projection.tie_in_north_m"]),
        tie_in_east_m=float(v["projection.tie_in_east_m"]), calibration=calibration_config(v),
        rated_steering_gain=math.nan if model is None else rated_steering_gain(v, model),
        rated_curvature_per_m=rated_curvature_per_m(v),
        continuous=ContinuousConfig(str(v["continuous.mode"]),
                                    **section_floats(v, "continuous", CONTINUOUS_FLOAT_FIELDS)))
    mode = str(v["target.mode"])
    datum = tvd_datum_text(str(v["projection.tvd_datum"]), float(v["projection.tie_in_tvd_m"]))
    if mode == "attitude" and float(v["target.md_m"]) <= 0.0:
        raise ParameterError("target.md_m", v["target.md_m"], "must be > 0 m with target.mode attitude")
    return {
        "calibration_mode": str(v["calibration.mode"]), "twin": twin, "target_mode": mode, "tvd_datum": datum,
        "target_turn_rate_deg_per_30m": float(v["target.turn_rate_deg_per_30m"]),
        "target_md_m": float(v["target.md_m"]),
        "target_inclination_rad": float(v["target.inclination_deg"]) * RAD_PER_DEG,
        "target_azimuth_rad": float(v["target.azimuth_deg"]) * RAD_PER_DEG,
    }
