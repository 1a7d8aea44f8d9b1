"""Column (struct-of-arrays) forms of the advisor's inputs and advisories, for batch work.

The per-message :class:`~bha_advisor.twin.advisor.Advisor` takes one sample object at a time
and returns one :class:`~bha_advisor.twin.advisor.Advisory`; the node needs that. An offline
replay of a long bag works on whole arrays instead: :class:`InputColumns` holds every input
sample of a bag in replay order (stably sorted by stamp), :class:`AdvisoryColumns` every
advisory to be written, one array per field of ``bha_advisor_msgs/Advisory``.

These two classes are the contract between the bulk reader and writer (``io/bulk.py``) and the
batch advisor (``twin/batch.py``). They hold no logic beyond the conversions to and from the
sample objects, which define their meaning.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample

KIND_WOB = 0
KIND_STEERING = 1
KIND_SURVEY = 2
INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1

Sample = WobSample | SteeringSample | SurveySample


@dataclass(frozen=True)
class InputColumns:
    """Every input sample of a bag, in replay order, as columns.

    ``value0``/``value1``/``value2`` are, by ``kind``:
    WOB ``(wob_n, bit_depth_m, NaN)``; steering ``(force_n, toolface_rad, NaN)``;
    survey ``(md_m, inclination_rad, azimuth_rad)``.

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
            else:
                kind[i], v0[i], v1[i], v2[i] = KIND_SURVEY, s.md_m, s.inclination_rad, s.azimuth_rad
        return cls(kind, stamp, v0, v1, v2, problems)


# The numeric fields of bha_advisor_msgs/Advisory that AdvisoryColumns.numbers holds, by
# dtype. The three input stamps are int64 ns (the encoder splits them into sec/nanosec as
# bha_advisor.msgs.messages.time_dict does); the header stamp is AdvisoryColumns.stamp_ns.
ADVISORY_UINT8 = ("status", "region")
ADVISORY_UINT32 = ("validity_mask", "calibration_updates", "calibration_outliers")
ADVISORY_BOOL = ("recommended_force_clamped", "recommended_3d_clamped")
ADVISORY_STAMPS = ("wob_stamp", "force_stamp", "survey_stamp")
ADVISORY_STRINGS = ("formulation", "upper_condition", "tendency", "calibration_mode")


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
