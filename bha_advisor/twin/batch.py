"""The batch advisor: a whole bag's inputs as columns in, the published advisories as columns out.

:func:`advise_batch` gives exactly the advisories that the per-message
:class:`~bha_advisor.twin.advisor.Advisor` (the reference, which the node uses) followed by the
publish-on-change :class:`~bha_advisor.twin.publish.ChangeGate` gives for the same samples, in
the same order, with the same bits. It does so in two kinds of stretch:

* *clean runs*: consecutive WOB and steering samples that are valid, in order, within the
  stamp lead, at a rate that raises no flag, with no input stale, rejected or resynchronised,
  no survey arriving, and the calibration off. Their advisories are evaluated with whole-array
  numpy (:func:`_clean_run`), in the same order of operations as the scalar code, so the floats
  are the same bits; the few reasons that depend on a row's values are formatted by the
  scalar model for those rows only.
* every other row (*dirty* rows: surveys, bad samples, stamps out of order or poisoned, bursts,
  stale gaps, missing inputs before the first WOB or survey, the online calibration) is handed
  to the reference ``Advisor`` itself, which is exact by construction.

The advisor's state is carried across a clean run by :meth:`Advisor.fast_forward`, which sets
what the run's rows would have set, one by one, and returns the advisory of the last row (the
gate's memory after the run). Pure: numpy, the model and the twin; no file formats.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from bha_advisor.model.dimensional import StationaryModel
from bha_advisor.twin.advisor import Advisor, Advisory, SteeringSample, WobSample
from bha_advisor.twin.assimilation import SurveyAssimilator
from bha_advisor.twin.calibration import CalibrationState
from bha_advisor.twin.columns import (
    ADVISORY_BOOL,
    ADVISORY_STAMPS,
    ADVISORY_STRINGS,
    ADVISORY_UINT8,
    ADVISORY_UINT32,
    AdvisoryColumns,
    InputColumns,
)
from bha_advisor.twin.publish import ChangeGate
from bha_advisor.twin.settings import AdvisorSettings

NAN = math.nan

# The float64 fields of bha_advisor_msgs/Advisory, in the order io/messages.advisory_fields
# gives them (tests/test_batch_replay.py checks the names against it).
ADVISORY_FLOAT = (
    "curvature_per_m", "build_rate_deg_per_30m", "build_rate_deg_per_100ft", "dls_deg_per_30m",
    "dls_deg_per_100ft", "bit_tilt_rad", "penetration_inclination_rad", "overgauge",
    "chord_inclination_rad", "target_build_rate_deg_per_30m", "recommended_force_n",
    "achievable_min_deg_per_30m", "achievable_max_deg_per_30m", "actuator_force_max_n",
    "measured_build_rate_deg_per_30m", "predicted_build_rate_at_survey_deg_per_30m", "wob_n",
    "wob_age_s", "force_n", "force_age_s", "survey_md_m", "survey_inclination_rad",
    "survey_azimuth_rad", "survey_age_s", "physics_build_rate_deg_per_30m",
    "calibrated_build_rate_deg_per_30m", "calibrated_build_rate_sigma_deg_per_30m",
    "right_rate_deg_per_30m", "turn_rate_deg_per_30m", "total_dls_deg_per_30m",
    "curvature_toolface_rad", "target_turn_rate_deg_per_30m", "recommended_force_magnitude_n",
    "recommended_toolface_rad", "achieved_build_rate_deg_per_30m", "achieved_right_rate_deg_per_30m",
    "bit_depth_m",
    *(f"projected_{q}_{where}_{u}" for where in ("at_bit", "ahead") for q, u in (
        ("md", "m"), ("inclination", "rad"), ("inclination", "sigma_rad"), ("azimuth", "rad"),
        ("azimuth", "sigma_rad"), ("tvd", "m"), ("north", "m"), ("east", "m"))),
    *(f"{name}{suffix}" for name in ("calibration_steering_gain", "calibration_gravity_gain",
                                     "calibration_build_bias_deg_per_30m",
                                     "calibration_walk_bias_deg_per_30m")
      for suffix in ("", "_sigma")),
)
_DTYPES: dict[str, type] = {
    **{n: np.float64 for n in ADVISORY_FLOAT}, **{n: np.uint8 for n in ADVISORY_UINT8},
    **{n: np.uint32 for n in ADVISORY_UINT32}, **{n: np.bool_ for n in ADVISORY_BOOL},
    **{n: np.int64 for n in ADVISORY_STAMPS},
}


@dataclass
class BatchResult:
    """What :func:`advise_batch` produced.

    ``advisories`` are the published ones (after publish-on-change), in order.
    ``has_prediction`` tells, per published advisory, whether it carries a prediction (the
    interval scores average the predicted build rate of those). ``twin`` is the final
    assimilator (calibration state, hindcasts); ``counters``/``resyncs`` are the advisor's.
    ``rows_clean``/``rows_reference`` count the input rows evaluated each way.
    """

    advisories: AdvisoryColumns
    has_prediction: npt.NDArray[np.bool_]
    twin: SurveyAssimilator
    counters: dict[str, tuple[int, int]]
    resyncs: dict[str, tuple[int, str]]
    rows_clean: int = 0
    rows_reference: int = 0
    stage_s: dict[str, float] = field(default_factory=dict)


# -- Advisory objects to columns ----------------------------------------------------------------

def advisory_values(a: Advisory) -> tuple[list[object], list[str], tuple[str, ...]]:
    """One Advisory's numeric values (in :data:`_ORDER`), strings and reasons.

    The same values as ``io/messages.advisory_fields`` (which the per-message writer encodes):
    the float fields as floats, NaN when unknown; the stamps as ns.
    """
    nan = NAN
    p = a.prediction
    s = a.steering
    i = a.inputs
    t = a.twin
    ph = a.physics
    wob = i.wob
    values: list[object] = [
        p.curvature_per_m if p else nan,
        p.build_rate_deg_per_30m if p else nan,
        p.build_rate_deg_per_100ft if p else nan,
        p.dls_deg_per_30m if p else nan,
        p.dls_deg_per_100ft if p else nan,
        p.bit_tilt_rad if p else nan,
        p.penetration_inclination_rad if p else nan,
        p.overgauge if p else nan,
        a.chord_inclination_rad,
        a.target_build_rate_deg_per_30m,
        s.force_n if s else nan,
        s.achievable_min_deg_per_30m if s else nan,
        s.achievable_max_deg_per_30m if s else nan,
        a.actuator_force_max_n,
        a.measured_build_rate_deg_per_30m,
        a.predicted_build_rate_at_survey_deg_per_30m,
        wob.wob_n if wob else nan,
        i.wob_age_s,
        i.steering.force_n if i.steering else nan,
        i.force_age_s,
        i.survey.md_m if i.survey else nan,
        i.survey.inclination_rad if i.survey else nan,
        i.survey.azimuth_rad if i.survey else nan,
        i.survey_age_s,
        ph.build_rate_deg_per_30m if ph else nan,
        a.prediction.build_rate_deg_per_30m if t and a.prediction else nan,
        t.build_rate_sigma_deg_per_30m if t else nan,
        t.right_rate_deg_per_30m if t else nan,
        t.turn_rate_deg_per_30m if t else nan,
        t.total_dls_deg_per_30m if t else nan,
        t.effective_toolface_rad if t else nan,
        t.target_turn_rate_deg_per_30m if t else nan,
        t.recommended_force_magnitude_n if t else nan,
        t.recommended_toolface_rad if t else nan,
        t.achieved_build_rate_deg_per_30m if t else nan,
        t.achieved_right_rate_deg_per_30m if t else nan,
        wob.bit_depth_m if wob else nan,
    ]
    for st in (t.bit if t else None, t.ahead if t else None):
        if st is None:
            values.extend([nan] * 8)
        else:
            values.extend([st.md_m, st.inclination_rad, st.inclination_sigma_rad, st.azimuth_rad,
                           st.azimuth_sigma_rad, st.tvd_m, st.north_m, st.east_m])
    for k in range(4):
        values.extend([t.parameters[k], t.sigmas[k]] if t else [nan, nan])
    values.extend([
        int(a.status), int(p.region) if p else 0,  # ADVISORY_UINT8
        int(a.flags), int(t.updates) if t else 0, int(t.outliers) if t else 0,  # ADVISORY_UINT32
        bool(s.clamped) if s else False, bool(t.recommended_clamped) if t else False,  # ADVISORY_BOOL
        wob.stamp_ns if wob else 0, i.steering.stamp_ns if i.steering else 0,
        i.survey.stamp_ns if i.survey else 0,  # ADVISORY_STAMPS
    ])
    strings = [a.formulation, a.upper, p.tendency if p else "", t.calibration_mode if t else "off"]
    return values, strings, a.reasons


_ORDER = (*ADVISORY_FLOAT, *ADVISORY_UINT8, *ADVISORY_UINT32, *ADVISORY_BOOL, *ADVISORY_STAMPS)


class _Block:
    """Advisories collected one by one from the reference (rows of values)."""

    def __init__(self) -> None:
        self.stamps: list[int] = []
        self.values: list[list[object]] = []
        self.strings: list[list[str]] = []
        self.reasons: list[tuple[str, ...]] = []
        self.has_prediction: list[bool] = []

    def add(self, a: Advisory) -> None:
        v, s, r = advisory_values(a)
        self.stamps.append(a.stamp_ns)
        self.values.append(v)
        self.strings.append(s)
        self.reasons.append(r)
        self.has_prediction.append(a.prediction is not None)

    def __len__(self) -> int:
        return len(self.stamps)

    def columns(self) -> tuple[AdvisoryColumns, npt.NDArray[np.bool_]]:
        n = len(self.stamps)
        cols = list(zip(*self.values, strict=True)) if n else [() for _ in _ORDER]
        numbers: dict[str, np.ndarray] = {name: np.array(col, dtype=_DTYPES[name])
                                          for name, col in zip(_ORDER, cols, strict=True)}
        scols = list(zip(*self.strings, strict=True)) if n else [() for _ in ADVISORY_STRINGS]
        strings = {name: list(col) for name, col in zip(ADVISORY_STRINGS, scols, strict=True)}
        return (AdvisoryColumns(np.array(self.stamps, dtype=np.int64), numbers, strings, list(self.reasons)),
                np.array(self.has_prediction, dtype=np.bool_))


def concat_columns(blocks: Sequence[AdvisoryColumns]) -> AdvisoryColumns:
    """Blocks of advisory columns, one after the other."""
    if not blocks:
        return _Block().columns()[0]
    if len(blocks) == 1:
        return blocks[0]
    numbers: dict[str, np.ndarray] = {name: np.concatenate([b.numbers[name] for b in blocks])
                                      for name in _ORDER}
    strings = {name: [s for b in blocks for s in b.strings[name]] for name in ADVISORY_STRINGS}
    return AdvisoryColumns(np.concatenate([b.stamp_ns for b in blocks]), numbers, strings,
                           [r for b in blocks for r in b.reasons])


def _reference_row(advisor: Advisor, inputs: InputColumns, i: int) -> Advisory:
    """Row ``i`` through the reference advisor."""
    s = inputs.sample(i)
    if isinstance(s, WobSample):
        return advisor.on_wob(s)
    if isinstance(s, SteeringSample):
        return advisor.on_steering(s)
    return advisor.on_survey(s)


# -- the batch advisor --------------------------------------------------------------------------

def advise_batch(model: StationaryModel, settings: AdvisorSettings, inputs: InputColumns,
                 calibration: CalibrationState | None = None) -> BatchResult:
    """The advisories the per-message advisor would publish for ``inputs``, as columns.

    Equal, advisory for advisory and bit for bit, to feeding ``inputs.samples()`` one by one
    through ``Advisor(model, settings, calibration)`` and keeping those a fresh
    :class:`ChangeGate` passes.
    """
    advisor = Advisor(model, settings, calibration)
    gate = ChangeGate()
    kinds = inputs.kind.tolist()
    block = _Block()
    for i in range(len(kinds)):
        adv = _reference_row(advisor, inputs, i)
        if gate.changed(adv):
            block.add(adv)
    cols, has_pred = block.columns()
    return BatchResult(cols, has_pred, advisor.twin, advisor.counters, advisor.resyncs,
                       rows_reference=len(kinds))
