"""Column (struct-of-arrays) forms of the advisor's inputs and advisories, for batch work.

The per-message :class:`~bha_advisor.twin.advisor.Advisor` takes one sample object at a time
and returns one :class:`~bha_advisor.twin.advisor.Advisory`; the node needs that. An offline
replay of a long bag works on whole arrays instead: :class:`InputColumns` holds every input
sample of a bag in replay order (stably sorted by stamp), :class:`AdvisoryColumns` every
advisory to be written, one array per field of ``bha_advisor_msgs/Advisory``.

These classes are the contract between the bulk reader and encoder (``bag/bulk.py``) and
:func:`bha_advisor.twin.rows.advise_rows`. :class:`AdvisoryRecord` is one advisory as the
message's flat record; the advisory columns are its fields.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NewType

import numpy as np
import numpy.typing as npt

from bha_advisor.twin.advice import advice_line
from bha_advisor.twin.advisor import Advisory, SteeringSample, SurveySample, WobSample
from bha_advisor.twin.calibration_names import N_PARAMETERS
from bha_advisor.twin.projection import NAN_STATION
from bha_advisor.twin.samples_continuous import ContinuousInclinationSample

KIND_WOB = 0
KIND_STEERING = 1
KIND_SURVEY = 2
KIND_CONTINUOUS = 3
INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1
PERCENT = 100.0  # a ratio (fraction) in %

Sample = WobSample | SteeringSample | SurveySample | ContinuousInclinationSample


@dataclass(frozen=True)
class InputColumns:
    """Every input sample of a bag, in replay order, as columns.

    ``value0``/``value1``/``value2`` are, by ``kind``:
    WOB ``(wob_n, bit_depth_m, NaN)``; steering ``(force_n, toolface_rad, NaN)``;
    survey and continuous inclination ``(md_m, inclination_rad, azimuth_rad)``.

    ``stamp_problems`` maps a row to its sample's ``stamp_problem`` text (rows without one are
    absent). A stamp with a problem is never used by the advisor (the sample is rejected on
    that text), so such a stamp is kept clipped to the int64 range; every other stamp fits
    int64 exactly (its ``sec`` is an int32).
    """

    kind: npt.NDArray[np.int8]
    stamp_ns: npt.NDArray[np.int64]
    value0: npt.NDArray[np.float64]
    value1: npt.NDArray[np.float64]
    value2: npt.NDArray[np.float64]
    stamp_problems: dict[int, str] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.kind.shape[0])

    def sample(self, i: int) -> Sample:
        """Row ``i`` as the sample object the per-message advisor takes."""
        k = int(self.kind[i])
        t = int(self.stamp_ns[i])
        problem = self.stamp_problems.get(i, "")
        a, b = float(self.value0[i]), float(self.value1[i])
        if k == KIND_WOB:
            return WobSample(t, a, b, problem)
        if k == KIND_STEERING:
            return SteeringSample(t, a, b, problem)
        if k == KIND_CONTINUOUS:
            return ContinuousInclinationSample(t, a, b, float(self.value2[i]), problem)
        return SurveySample(t, a, b, float(self.value2[i]), problem)

    def samples(self) -> list[Sample]:
        """Every row as a sample object (for tests and for the per-message reference)."""
        return [self.sample(i) for i in range(len(self))]

    @classmethod
    def from_samples(cls, samples: Sequence[Sample]) -> InputColumns:
        """Columns of sample objects, in the order given."""
        n = len(samples)
        kind = np.empty(n, np.int8)
        stamp = np.empty(n, np.int64)
        v0 = np.empty(n, np.float64)
        v1 = np.empty(n, np.float64)
        v2 = np.full(n, math.nan)
        problems: dict[int, str] = {}
        for i, s in enumerate(samples):
            stamp[i] = min(max(s.stamp_ns, INT64_MIN), INT64_MAX)
            if s.stamp_problem:
                problems[i] = s.stamp_problem
            if isinstance(s, WobSample):
                kind[i], v0[i], v1[i] = KIND_WOB, s.wob_n, s.bit_depth_m
            elif isinstance(s, SteeringSample):
                kind[i], v0[i], v1[i] = KIND_STEERING, s.force_n, s.toolface_rad
            elif isinstance(s, ContinuousInclinationSample):
                kind[i], v0[i], v1[i], v2[i] = KIND_CONTINUOUS, s.md_m, s.inclination_rad, s.azimuth_rad
            else:
                kind[i], v0[i], v1[i], v2[i] = KIND_SURVEY, s.md_m, s.inclination_rad, s.azimuth_rad
        return cls(kind, stamp, v0, v1, v2, problems)


UInt8 = NewType("UInt8", int)
UInt32 = NewType("UInt32", int)
StampNs = NewType("StampNs", int)  # a builtin_interfaces/Time as integer nanoseconds


@dataclass(slots=True)
class AdvisoryRecord:
    """One advisory as the flat record of ``bha_advisor_msgs/Advisory``: one attribute per field.

    The attributes are the message's fields in .msg order, with the header as ``stamp_ns``
    (its frame_id is empty) and each builtin_interfaces/Time as integer ns; the types say the
    field types (float: float64, :data:`UInt8`, :data:`UInt32`, bool, str, tuple[str, ...]:
    string[]). ``tests/test_msg_fields.py`` checks them, name by name and type by type,
    against ``Advisory.msg``. :func:`advisory_record` makes one from an
    :class:`~bha_advisor.twin.advisor.Advisory`; the column names below are its fields.
    """

    stamp_ns: StampNs
    status: UInt8
    validity_mask: UInt32
    reasons: tuple[str, ...]
    formulation: str
    upper_condition: str
    curvature_per_m: float
    build_rate_deg_per_30m: float
    build_rate_deg_per_100ft: float
    dls_deg_per_30m: float
    dls_deg_per_100ft: float
    tendency: str
    region: UInt8
    bit_tilt_rad: float
    penetration_inclination_rad: float
    overgauge: float
    chord_inclination_rad: float
    target_build_rate_deg_per_30m: float
    recommended_force_n: float
    recommended_force_clamped: bool
    achievable_min_deg_per_30m: float
    achievable_max_deg_per_30m: float
    actuator_force_max_n: float
    measured_build_rate_deg_per_30m: float
    predicted_build_rate_at_survey_deg_per_30m: float
    wob_n: float
    wob_stamp: StampNs
    wob_age_s: float
    force_n: float
    force_stamp: StampNs
    force_age_s: float
    survey_md_m: float
    survey_inclination_rad: float
    survey_azimuth_rad: float
    survey_stamp: StampNs
    survey_age_s: float
    calibration_mode: str
    physics_build_rate_deg_per_30m: float
    calibrated_build_rate_deg_per_30m: float
    calibrated_build_rate_sigma_deg_per_30m: float
    right_rate_deg_per_30m: float
    turn_rate_deg_per_30m: float
    total_dls_deg_per_30m: float
    curvature_toolface_rad: float
    target_turn_rate_deg_per_30m: float
    recommended_force_magnitude_n: float
    recommended_toolface_rad: float
    recommended_3d_clamped: bool
    achieved_build_rate_deg_per_30m: float
    achieved_right_rate_deg_per_30m: float
    bit_depth_m: float
    projected_md_at_bit_m: float
    projected_inclination_at_bit_rad: float
    projected_inclination_at_bit_sigma_rad: float
    projected_azimuth_at_bit_rad: float
    projected_azimuth_at_bit_sigma_rad: float
    projected_tvd_at_bit_m: float
    projected_north_at_bit_m: float
    projected_east_at_bit_m: float
    projected_md_ahead_m: float
    projected_inclination_ahead_rad: float
    projected_inclination_ahead_sigma_rad: float
    projected_azimuth_ahead_rad: float
    projected_azimuth_ahead_sigma_rad: float
    projected_tvd_ahead_m: float
    projected_north_ahead_m: float
    projected_east_ahead_m: float
    calibration_steering_gain: float
    calibration_steering_gain_sigma: float
    calibration_gravity_gain: float
    calibration_gravity_gain_sigma: float
    calibration_build_bias_deg_per_30m: float
    calibration_build_bias_deg_per_30m_sigma: float
    calibration_walk_bias_deg_per_30m: float
    calibration_walk_bias_deg_per_30m_sigma: float
    calibration_updates: UInt32
    calibration_outliers: UInt32
    advice: str
    target_source: str
    tool_rated_dls_deg_per_30m: float
    recommended_steering_ratio_pct: float
    required_steering_ratio_pct: float
    plan_inclination_at_bit_rad: float
    plan_azimuth_at_bit_rad: float
    plan_offset_high_m: float
    plan_offset_right_m: float
    plan_offset_sigma: float
    plan_arc_dls_deg_per_30m: float
    plan_arc_toolface_rad: float
    plan_arc_length_m: float
    tvd_datum: str
    published_twin_weight: float
    bias_noise_deg_per_30m_per_sqrt_m: float
    continuous_md_m: float
    continuous_inclination_rad: float
    continuous_azimuth_rad: float
    continuous_updates: UInt32


def advisory_record(a: Advisory) -> AdvisoryRecord:
    """The flat record of an advisory: every float a float (NaN when unknown), stamps in ns."""
    nan = math.nan
    p = a.prediction
    s = a.steering
    i = a.inputs
    t = a.twin
    ph = a.physics
    wob = i.wob
    bit = t.bit if t else NAN_STATION
    ahead = t.ahead if t else NAN_STATION
    par = [float(v) for v in t.parameters] if t else [nan] * N_PARAMETERS
    sig = [float(v) for v in t.sigmas] if t else [nan] * N_PARAMETERS
    tool = a.tool
    pl = a.plan
    record = AdvisoryRecord(
        stamp_ns=StampNs(a.stamp_ns),
        status=UInt8(int(a.status)),
        validity_mask=UInt32(int(a.flags)),
        reasons=tuple(a.reasons),
        formulation=a.formulation,
        upper_condition=a.upper,
        curvature_per_m=float(p.curvature_per_m) if p else nan,
        build_rate_deg_per_30m=float(p.build_rate_deg_per_30m) if p else nan,
        build_rate_deg_per_100ft=float(p.build_rate_deg_per_100ft) if p else nan,
        dls_deg_per_30m=float(p.dls_deg_per_30m) if p else nan,
        dls_deg_per_100ft=float(p.dls_deg_per_100ft) if p else nan,
        tendency=p.tendency if p else "",
        region=UInt8(int(p.region) if p else 0),
        bit_tilt_rad=float(p.bit_tilt_rad) if p else nan,
        penetration_inclination_rad=float(p.penetration_inclination_rad) if p else nan,
        overgauge=float(p.overgauge) if p else nan,
        chord_inclination_rad=float(a.chord_inclination_rad),
        target_build_rate_deg_per_30m=float(a.target_build_rate_deg_per_30m),
        recommended_force_n=float(s.force_n) if s else nan,
        recommended_force_clamped=bool(s.clamped) if s else False,
        achievable_min_deg_per_30m=float(s.achievable_min_deg_per_30m) if s else nan,
        achievable_max_deg_per_30m=float(s.achievable_max_deg_per_30m) if s else nan,
        actuator_force_max_n=float(a.actuator_force_max_n),
        measured_build_rate_deg_per_30m=float(a.measured_build_rate_deg_per_30m),
        predicted_build_rate_at_survey_deg_per_30m=float(a.predicted_build_rate_at_survey_deg_per_30m),
        wob_n=float(wob.wob_n) if wob else nan,
        wob_stamp=StampNs(wob.stamp_ns if wob else 0),
        wob_age_s=float(i.wob_age_s),
        force_n=float(i.steering.force_n) if i.steering else nan,
        force_stamp=StampNs(i.steering.stamp_ns if i.steering else 0),
        force_age_s=float(i.force_age_s),
        survey_md_m=float(i.survey.md_m) if i.survey else nan,
        survey_inclination_rad=float(i.survey.inclination_rad) if i.survey else nan,
        survey_azimuth_rad=float(i.survey.azimuth_rad) if i.survey else nan,
        survey_stamp=StampNs(i.survey.stamp_ns if i.survey else 0),
        survey_age_s=float(i.survey_age_s),
        calibration_mode=t.calibration_mode if t else "off",
        physics_build_rate_deg_per_30m=float(ph.build_rate_deg_per_30m) if ph else nan,
        calibrated_build_rate_deg_per_30m=float(p.build_rate_deg_per_30m) if t and p else nan,
        calibrated_build_rate_sigma_deg_per_30m=float(t.build_rate_sigma_deg_per_30m) if t else nan,
        right_rate_deg_per_30m=float(t.right_rate_deg_per_30m) if t else nan,
        turn_rate_deg_per_30m=float(t.turn_rate_deg_per_30m) if t else nan,
        total_dls_deg_per_30m=float(t.total_dls_deg_per_30m) if t else nan,
        curvature_toolface_rad=float(t.effective_toolface_rad) if t else nan,
        target_turn_rate_deg_per_30m=float(t.target_turn_rate_deg_per_30m) if t else nan,
        recommended_force_magnitude_n=float(t.recommended_force_magnitude_n) if t else nan,
        recommended_toolface_rad=float(tool.toolface_rad) if tool else nan,
        recommended_3d_clamped=bool(t.recommended_clamped) if t else False,
        achieved_build_rate_deg_per_30m=float(t.achieved_build_rate_deg_per_30m) if t else nan,
        achieved_right_rate_deg_per_30m=float(t.achieved_right_rate_deg_per_30m) if t else nan,
        bit_depth_m=float(wob.bit_depth_m) if wob else nan,
        projected_md_at_bit_m=float(bit.md_m),
        projected_inclination_at_bit_rad=float(bit.inclination_rad),
        projected_inclination_at_bit_sigma_rad=float(bit.inclination_sigma_rad),
        projected_azimuth_at_bit_rad=float(bit.azimuth_rad),
        projected_azimuth_at_bit_sigma_rad=float(bit.azimuth_sigma_rad),
        projected_tvd_at_bit_m=float(bit.tvd_m),
        projected_north_at_bit_m=float(bit.north_m),
        projected_east_at_bit_m=float(bit.east_m),
        projected_md_ahead_m=float(ahead.md_m),
        projected_inclination_ahead_rad=float(ahead.inclination_rad),
        projected_inclination_ahead_sigma_rad=float(ahead.inclination_sigma_rad),
        projected_azimuth_ahead_rad=float(ahead.azimuth_rad),
        projected_azimuth_ahead_sigma_rad=float(ahead.azimuth_sigma_rad),
        projected_tvd_ahead_m=float(ahead.tvd_m),
        projected_north_ahead_m=float(ahead.north_m),
        projected_east_ahead_m=float(ahead.east_m),
        calibration_steering_gain=par[0],
        calibration_steering_gain_sigma=sig[0],
        calibration_gravity_gain=par[1],
        calibration_gravity_gain_sigma=sig[1],
        calibration_build_bias_deg_per_30m=par[2],
        calibration_build_bias_deg_per_30m_sigma=sig[2],
        calibration_walk_bias_deg_per_30m=par[3],
        calibration_walk_bias_deg_per_30m_sigma=sig[3],
        calibration_updates=UInt32(int(t.updates) if t else 0),
        calibration_outliers=UInt32(int(t.outliers) if t else 0),
        advice="",
        target_source=a.target_source,
        tool_rated_dls_deg_per_30m=float(a.tool_rated_dls_deg_per_30m),
        recommended_steering_ratio_pct=float(tool.ratio) * PERCENT if tool else nan,
        required_steering_ratio_pct=float(tool.required_ratio) * PERCENT if tool else nan,
        plan_inclination_at_bit_rad=float(pl.inclination_rad) if pl else nan,
        plan_azimuth_at_bit_rad=float(pl.azimuth_rad) if pl else nan,
        plan_offset_high_m=float(pl.high_m) if pl else nan,
        plan_offset_right_m=float(pl.right_m) if pl else nan,
        plan_offset_sigma=float(pl.sigma) if pl else nan,
        plan_arc_dls_deg_per_30m=float(pl.arc_dls_deg_per_30m) if pl else nan,
        plan_arc_toolface_rad=float(pl.arc_toolface_rad) if pl else nan,
        plan_arc_length_m=float(pl.arc_length_m) if pl else nan,
        tvd_datum=t.tvd_datum if t else "",
        published_twin_weight=t.published_twin_weight if t else nan,
        bias_noise_deg_per_30m_per_sqrt_m=t.bias_noise_deg_per_30m_per_sqrt_m if t else nan,
        continuous_md_m=t.continuous_md_m if t else nan,
        continuous_inclination_rad=t.continuous_inclination_rad if t else nan,
        continuous_azimuth_rad=t.continuous_azimuth_rad if t else nan,
        continuous_updates=UInt32(t.continuous_updates if t else 0),
    )
    record.advice = advice_line(record)
    return record


def _fields_of(kind: str) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(AdvisoryRecord)[1:] if f.type == kind)


# The fields of AdvisoryRecord (the message's, but the header) by type: the columns of
# AdvisoryColumns. The header stamp is AdvisoryColumns.stamp_ns; the three input stamps are
# int64 ns columns.
ADVISORY_FLOAT = _fields_of("float")
ADVISORY_UINT8 = _fields_of("UInt8")
ADVISORY_UINT32 = _fields_of("UInt32")
ADVISORY_BOOL = _fields_of("bool")
ADVISORY_STAMPS = _fields_of("StampNs")
ADVISORY_STRINGS = _fields_of("str")


@dataclass(frozen=True)
class AdvisoryColumns:
    """Advisories as columns: one entry per field of ``bha_advisor_msgs/Advisory``.

    ``numbers`` maps every numeric field name of the message (as
    :func:`bha_advisor.msgs.messages.advisory_fields` names them) to an array of length n:
    float64 for the float64 fields, uint8 for :data:`ADVISORY_UINT8`, uint32 for
    :data:`ADVISORY_UINT32`, bool for :data:`ADVISORY_BOOL`, int64 ns for
    :data:`ADVISORY_STAMPS`. ``strings`` maps each of :data:`ADVISORY_STRINGS` to n strings;
    ``reasons`` holds each advisory's reasons. The header stamp (and the MCAP log time) is
    ``stamp_ns``; the header frame_id is empty, as for the per-message writer.
    """

    stamp_ns: npt.NDArray[np.int64]
    numbers: dict[str, np.ndarray]
    strings: dict[str, list[str]]
    reasons: list[tuple[str, ...]]

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])


_DTYPES: dict[str, type] = {
    **{n: np.float64 for n in ADVISORY_FLOAT}, **{n: np.uint8 for n in ADVISORY_UINT8},
    **{n: np.uint32 for n in ADVISORY_UINT32}, **{n: np.bool_ for n in ADVISORY_BOOL},
    **{n: np.int64 for n in ADVISORY_STAMPS},
}
_ORDER = tuple(_DTYPES)


def empty_advisory_columns() -> AdvisoryColumns:
    """No advisories."""
    return AdvisoryColumns(np.zeros(0, np.int64), {name: np.zeros(0, _DTYPES[name]) for name in _ORDER},
                           {name: [] for name in ADVISORY_STRINGS}, [])


def advisory_columns(records: Sequence[AdvisoryRecord]) -> AdvisoryColumns:
    """Advisory records as columns."""
    if not records:
        return empty_advisory_columns()
    return AdvisoryColumns(
        np.array([r.stamp_ns for r in records], dtype=np.int64),
        {name: np.array([getattr(r, name) for r in records], dtype=_DTYPES[name]) for name in _ORDER},
        {name: [getattr(r, name) for r in records] for name in ADVISORY_STRINGS},
        [r.reasons for r in records])


def concat_columns(blocks: Sequence[AdvisoryColumns]) -> AdvisoryColumns:
    """Blocks of advisory columns, one after the other."""
    if not blocks:
        return empty_advisory_columns()
    if len(blocks) == 1:
        return blocks[0]
    numbers: dict[str, np.ndarray] = {name: np.concatenate([b.numbers[name] for b in blocks])
                                      for name in _ORDER}
    strings = {name: [s for b in blocks for s in b.strings[name]] for name in ADVISORY_STRINGS}
    return AdvisoryColumns(np.concatenate([b.stamp_ns for b in blocks]), numbers, strings,
                           [r for b in blocks for r in b.reasons])
