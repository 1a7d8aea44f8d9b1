"""The stationary model of a BHA with a point-the-bit RSS (numpy only, no ROS imports).

See ``../shared/MODEL.md`` (the verified statement) for every equation used here.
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
    DimensionlessNumbers,
    Prediction,
    StationaryModel,
    SteeringAdvice,
    region_of,
    tendency_of,
)
from .stationary import StationarySolution, solve_core, solve_dimensionless
from .validity import FIELD_RANGES, ValidityFlag

__all__ = [
    "FIELD_RANGES", "FORMULATIONS", "UPPER_CONDITIONS", "Assembly", "BeamCoefficients", "Bit",
    "DimensionlessNumbers", "MatrixTerms", "Prediction", "StationaryModel",
    "StationarySolution", "SteeringAdvice", "ValidityFlag", "generic_matrix_terms",
    "matrix_terms", "region_of", "solve_core", "solve_dimensionless", "table1", "table_c1",
    "tendency_of",
]
