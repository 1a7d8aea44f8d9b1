"""Hindcast: the honest score of the twin, one survey interval at a time (docs/model.md §7).

At each new survey, *before* the calibration update, the inclination and azimuth projected
from the previous survey are compared with the measured ones, for four predictors on the
same intervals:

- ``calibrated``: the twin with the parameters it had learnt so far;
- ``uncalibrated``: the same projection with the prior parameters (physics only);
- ``constant_rate``: the previous interval's measured build and turn held (a driller's hand
  projection, welleng's ``project_ahead``);
- ``published``: the model average of the twin and constant rate the twin publishes, with
  the weights it had before the interval.

Each predictor states its sigma. The 2 sigma coverage is the fraction of its errors
(inclination and azimuth counted separately) inside twice the sigma; near 0.95 when the
sigmas are honest. z_rms is the RMS of error / sigma (near 1 when honest).

Against constant rate, per predictor: the paired sign test (how many intervals each is
closer, and the two-sided binomial p-value) and the bootstrap ratio of the RMS inclination
errors with its 95 % interval (resampling intervals, seeded: :data:`BOOTSTRAP_SEED`). With
fewer than :data:`MIN_INTERVALS_TO_RANK` intervals no ranking is claimed: the verdict is
"equal to constant rate within noise".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from bha_advisor.units import DEG_PER_RAD
from bha_advisor.well.geometry import wrap_angle

PREDICTORS = ("calibrated", "uncalibrated", "constant_rate", "published")
BASELINE = "constant_rate"
COVERAGE_SIGMAS = 2.0
MIN_INTERVALS_TO_RANK = 30  # fewer intervals than this: "equal within noise", no ranking
BOOTSTRAP_SEED = 20_261_222
BOOTSTRAP_RESAMPLES = 2000
CONFIDENCE = 0.95
WITHIN_NOISE = "equal to constant rate within noise"


@dataclass(frozen=True)
class HindcastRecord:
    """One interval: measured and projected attitudes at md_to (rad) and each predictor's sigmas
    (rad), in the order of :data:`PREDICTORS`; the twin's weight and q_hat when projected."""

    md_from_m: float
    md_to_m: float
    measured_inclination_rad: float
    measured_azimuth_rad: float
    inclination_rad: tuple[float, ...]
    azimuth_rad: tuple[float, ...]
    inclination_sigmas_rad: tuple[float, ...]
    azimuth_sigmas_rad: tuple[float, ...]
    twin_weight: float = math.nan
    bias_noise_deg_per_30m_per_sqrt_m: float = math.nan

    @property
    def inclination_sigma_rad(self) -> float:
        """The calibrated twin's inclination sigma."""
        return self.inclination_sigmas_rad[0]

    @property
    def azimuth_sigma_rad(self) -> float:
        return self.azimuth_sigmas_rad[0]

    def inclination_errors_deg(self) -> tuple[float, ...]:
        return tuple((p - self.measured_inclination_rad) * DEG_PER_RAD for p in self.inclination_rad)

    def azimuth_errors_deg(self) -> tuple[float, ...]:
        """Azimuth errors wrapped across north (deg)."""
        return tuple(wrap_angle(p - self.measured_azimuth_rad) * DEG_PER_RAD for p in self.azimuth_rad)

    def to_json(self) -> dict[str, Any]:
        return {
            "md_from_m": self.md_from_m,
            "md_to_m": self.md_to_m,
            "inclination_error_deg": dict(zip(PREDICTORS, self.inclination_errors_deg(), strict=True)),
            "azimuth_error_deg": dict(zip(PREDICTORS, self.azimuth_errors_deg(), strict=True)),
            "inclination_sigma_deg": self.inclination_sigma_rad * DEG_PER_RAD,
            "azimuth_sigma_deg": self.azimuth_sigma_rad * DEG_PER_RAD,
            "inclination_sigma_deg_by_predictor": {
                n: s * DEG_PER_RAD for n, s in zip(PREDICTORS, self.inclination_sigmas_rad, strict=True)},
            "azimuth_sigma_deg_by_predictor": {
                n: s * DEG_PER_RAD for n, s in zip(PREDICTORS, self.azimuth_sigmas_rad, strict=True)},
            "twin_weight": self.twin_weight,
            "bias_noise_deg_per_30m_per_sqrt_m": self.bias_noise_deg_per_30m_per_sqrt_m,
        }


def _rms(values: Sequence[float]) -> float:
    return math.sqrt(sum(v * v for v in values) / len(values)) if values else math.nan


def sign_test(errors: Sequence[float], baseline: Sequence[float]) -> dict[str, Any]:
    """Paired sign test of |errors| against |baseline|: intervals closer, farther, tied, and the
    two-sided binomial p-value (ties dropped; 1.0 without untied pairs)."""
    closer = sum(abs(a) < abs(b) for a, b in zip(errors, baseline, strict=True))
    farther = sum(abs(a) > abs(b) for a, b in zip(errors, baseline, strict=True))
    n = closer + farther
    k = min(closer, farther)
    p = min(1.0, 2.0 * sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n) if n else 1.0
    return {"closer": closer, "farther": farther, "tied": len(errors) - n, "p_value": p}


def bootstrap_ratio(errors: Sequence[float], baseline: Sequence[float]) -> dict[str, float]:
    """RMS(errors) / RMS(baseline) and its bootstrap 95 % interval (intervals resampled in pairs)."""
    e = np.asarray(errors, float)
    b = np.asarray(baseline, float)
    if e.size == 0:
        return {"ratio": math.nan, "low": math.nan, "high": math.nan}
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    idx = rng.integers(0, e.size, (BOOTSTRAP_RESAMPLES, e.size))
    num = np.sqrt(np.mean(e[idx] ** 2, axis=1))
    den = np.sqrt(np.mean(b[idx] ** 2, axis=1))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = np.where(den > 0.0, num / den, math.inf)
    tail = 50.0 * (1.0 - CONFIDENCE)
    rb = math.sqrt(float(np.mean(b * b)))
    return {
        "ratio": math.sqrt(float(np.mean(e * e))) / rb if rb > 0.0 else math.inf,
        "low": float(np.percentile(ratios, tail)),
        "high": float(np.percentile(ratios, 100.0 - tail)),
    }


def verdict(intervals: int, ratio: dict[str, float]) -> str:
    """The words for a predictor against constant rate: no ranking with few intervals."""
    if intervals < MIN_INTERVALS_TO_RANK:
        return f"{WITHIN_NOISE} ({intervals} intervals < {MIN_INTERVALS_TO_RANK}: no ranking)"
    if ratio["high"] < 1.0:
        return "better than constant rate (95 % interval of the RMS ratio below 1)"
    if ratio["low"] > 1.0:
        return "worse than constant rate (95 % interval of the RMS ratio above 1)"
    return WITHIN_NOISE


def summarize(records: Sequence[HindcastRecord]) -> dict[str, Any]:
    """The ``hindcast`` block of summary.json (exact names; NaN without intervals).

    ``coverage_2sigma`` is the calibrated twin's; ``coverage_2sigma_by_predictor`` and
    ``z_rms`` give every predictor's; ``against_constant_rate`` the sign test, the bootstrap
    ratio of the RMS inclination errors and the verdict of each other predictor.
    """
    n = len(records)
    inc = [r.inclination_errors_deg() for r in records]
    azi = [r.azimuth_errors_deg() for r in records]
    coverage: dict[str, float] = {}
    z_rms: dict[str, float] = {}
    for k, name in enumerate(PREDICTORS):
        inside = 0
        z: list[float] = []
        for r, ei, ea in zip(records, inc, azi, strict=True):
            for e, s in ((ei[k], r.inclination_sigmas_rad[k]), (ea[k], r.azimuth_sigmas_rad[k])):
                s_deg = s * DEG_PER_RAD
                inside += abs(e) <= COVERAGE_SIGMAS * s_deg
                z.append(e / s_deg if s_deg > 0.0 else math.inf)
        coverage[name] = inside / (2 * n) if n else math.nan
        z_rms[name] = _rms(z)
    base = PREDICTORS.index(BASELINE)
    against: dict[str, Any] = {}
    for k, name in enumerate(PREDICTORS):
        if k == base:
            continue
        ek = [e[k] for e in inc]
        eb = [e[base] for e in inc]
        ratio = bootstrap_ratio(ek, eb)
        against[name] = {"sign_test_inclination": sign_test(ek, eb), "rms_ratio_inclination": ratio,
                         "verdict": verdict(n, ratio)}
    last = records[-1] if records else None
    return {
        "intervals": n,
        "rms_inclination_error_deg": {name: _rms([e[k] for e in inc]) for k, name in enumerate(PREDICTORS)},
        "rms_azimuth_error_deg": {name: _rms([e[k] for e in azi]) for k, name in enumerate(PREDICTORS)},
        "coverage_2sigma": coverage["calibrated"],
        "coverage_2sigma_by_predictor": coverage,
        "z_rms": z_rms,
        "against_constant_rate": against,
        "twin_weight_last": last.twin_weight if last else math.nan,
    }


def table(block: dict[str, Any]) -> str:
    """The hindcast block as a small table (deg)."""
    lines = [
        f"hindcast over {block['intervals']} survey intervals (RMS error of the next-survey projection, deg)",
        f"{'predictor':<16}{'inclination':>12}{'azimuth':>10}{'2σ cover':>10}{'z_rms':>8}",
    ]
    cov = block.get("coverage_2sigma_by_predictor", {})
    z = block.get("z_rms", {})
    for name in PREDICTORS:
        lines.append(
            f"{name:<16}{block['rms_inclination_error_deg'][name]:>12.4f}"
            f"{block['rms_azimuth_error_deg'][name]:>10.4f}"
            f"{cov.get(name, math.nan):>10.3f}{z.get(name, math.nan):>8.3f}"
        )
    lines.append(f"2 sigma coverage (calibrated): {block['coverage_2sigma']:.3f}")
    pub = block.get("against_constant_rate", {}).get("published")
    if pub:
        r, s = pub["rms_ratio_inclination"], pub["sign_test_inclination"]
        lines.append(f"published vs constant rate: RMS ratio {r['ratio']:.3f} (95 % {r['low']:.3f}-"
                     f"{r['high']:.3f}), closer on {s['closer']} of {s['closer'] + s['farther']} "
                     f"intervals (sign test p = {s['p_value']:.3f}): {pub['verdict']}")
    return "\n".join(lines)
