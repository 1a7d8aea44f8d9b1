"""The stationary model of a BHA with a point-the-bit RSS: the beam coefficients, the
stationary solve, predictions and steering, the toolface superposition, validity flags.

See ``docs/model.md`` (the verified statement) for every equation used here.

Layer rule: numpy and ``bha_advisor.errors``/``units`` only; no ROS, no file formats, nothing
from the other layers.
"""

from __future__ import annotations

from .coefficients import (
    FORMULATIONS,
    UPPER_CONDITIONS,
    BeamCoefficients,
    MatrixTerms,
    generic_matrix_terms,
    matrix_terms,
    table1,
    table_c1,
)
from .dimensional import (
    Assembly,
    Bit,
    CurvatureTerms,
    DimensionlessNumbers,
    Prediction,
    StationaryModel,
    SteeringAdvice,
    region_of,
    tendency_of,
)
from .stationary import StationarySolution, solve_core, solve_dimensionless
from .toolface import (
    NEAR_VERTICAL_SIN,
    PLANAR_LABEL,
    TOOLFACE_SUPERPOSITION_LABEL,
    ForceSplit,
    ToolfaceSolution,
    invert_toolface,
    split_force,
    turn_rate_deg_per_30m,
    turn_rate_target_curvature,
)
from .validity import FIELD_RANGES, ValidityFlag

__all__ = [
    "FIELD_RANGES", "FORMULATIONS", "NEAR_VERTICAL_SIN", "PLANAR_LABEL",
    "TOOLFACE_SUPERPOSITION_LABEL", "UPPER_CONDITIONS", "Assembly", "BeamCoefficients", "Bit",
    "CurvatureTerms", "DimensionlessNumbers", "ForceSplit", "MatrixTerms", "Prediction",
    "StationaryModel", "StationarySolution", "SteeringAdvice", "ToolfaceSolution",
    "ValidityFlag", "generic_matrix_terms", "invert_toolface", "matrix_terms", "region_of",
    "solve_core", "solve_dimensionless", "split_force", "table1", "table_c1", "tendency_of",
    "turn_rate_deg_per_30m", "turn_rate_target_curvature",
]
