"""The tendency map's science (model/tendency.py): at the model's own k1 the map is the model."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from bha_advisor.model.tendency import GRID_SIZE, K1_RANGE, region_at, tendency_grid
from bha_advisor.model.tendency import operating_point as op
from bha_advisor.params.table import build_from_params, params_from_yaml

REPO = Path(__file__).resolve().parents[1]
MODEL, _ = build_from_params(params_from_yaml(REPO / "bha_advisor" / "config" / "advisor_params.yaml"))
G1_N = MODEL.bit.g1_n


@settings(max_examples=60, deadline=None)
@given(wob_n=st.floats(G1_N * 1.05, 300e3), theta=st.floats(0.05, 1.5))
def test_the_map_at_the_models_k1_is_the_models_region(wob_n: float, theta: float) -> None:
    """The region of the map at the operating point equals the ``region`` the model's own
    predict gives (a different code path: the factorised solve and its force/gravity terms)."""
    p = MODEL.predict(wob_n, 0.0, theta)
    k1, eta_psi = op(MODEL, p.dimensionless.pi_c)
    assert k1 == MODEL.k1
    assert int(region_at(MODEL, k1, eta_psi)) == p.region


def test_the_grid_is_region_at_on_its_axes() -> None:
    g = tendency_grid(MODEL, size=24)
    assert g.region.shape == (24, 24)
    assert g.k1[0] > K1_RANGE[0] and g.k1[-1] == K1_RANGE[1]
    assert np.all(np.diff(g.eta_psi) < 0)  # rows from the top: the largest eta Psi first
    for r, c in ((0, 0), (5, 17), (23, 23), (12, 3)):
        assert g.region[r, c] == int(region_at(MODEL, g.k1[c], g.eta_psi[r]))
    assert set(np.unique(g.region).tolist()) <= {0, 1, 2, 3, 4}
    assert tendency_grid(MODEL).region.shape == (GRID_SIZE, GRID_SIZE)
    assert math.isfinite(float(g.eta_psi[-1]))
