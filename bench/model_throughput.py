"""Model throughput against numpy's memory roofline, measured in the same run.

Prints:
  1. points/s of solve_dimensionless over 10^6 points (every one of its 11 numeric
     arguments a distinct 10^6 float64 array; gamma0/gamma2 at their default 0);
  2. points/s of the roofline: read 12 float64 arrays of 10^6 and write one (a 12-term sum
     accumulated in place, the cheapest numpy way to touch that memory);
  3. the ratio (target >= 1/3);
  4. microseconds for one scalar dimensional prediction (target <= 20 us).
Best of N repetitions for each figure (least disturbed by the machine).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from bha_advisor.io.config import CASE_STUDY_CONFIG, load_config
from bha_advisor.model import solve_dimensionless

N_POINTS = 10**6
REPEATS = 7
SCALAR_CALLS = 20000
RATIO_TARGET = 1.0 / 3.0
SCALAR_TARGET_US = 20.0


def best_of(fn: Callable[[], object], repeats: int = REPEATS) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    rng = np.random.default_rng(0)
    n = N_POINTS
    k1 = rng.uniform(0.05, 0.4, n)
    k2 = rng.uniform(0.0, 0.25, n)
    k4 = rng.uniform(0.0, 0.25, n)
    k3 = 1.0 - k1 - k2 - k4
    lam = k4 + rng.uniform(0.0, 1.0, n) * k3
    args = [k1, k2, k3, k4, lam, rng.uniform(1, 100, n), rng.uniform(1e-3, 1.5, n),
            rng.uniform(0.5, 60, n), rng.uniform(3, 400, n), rng.uniform(-3, 3, n),
            rng.uniform(0, math.pi, n)]
    roof_inputs = [rng.uniform(0, 1, n) for _ in range(12)]
    out = np.empty(n)

    def roofline() -> None:
        np.add(roof_inputs[0], roof_inputs[1], out=out)
        for a in roof_inputs[2:]:
            np.add(out, a, out=out)

    def solve() -> None:
        solve_dimensionless(*args)

    solve()
    roofline()
    t_solve = best_of(solve)
    t_roof = best_of(roofline)
    ratio = t_roof / t_solve

    model = load_config(CASE_STUDY_CONFIG).build_model()
    wob, force, inc = 147e3, 5e3, math.pi / 8
    model.predict(wob, force, inc)

    def scalar() -> None:
        for _ in range(SCALAR_CALLS):
            model.predict(wob, force, inc)

    t_scalar_us = best_of(scalar, 5) / SCALAR_CALLS * 1e6

    print(f"solve_dimensionless, {n:.0e} points (11 array args): {n / t_solve / 1e6:8.2f} M points/s "
          f"({t_solve * 1e3:.1f} ms)")
    print(f"numpy roofline, read 12 x {n:.0e} f64 + write 1:      {n / t_roof / 1e6:8.2f} M points/s "
          f"({t_roof * 1e3:.1f} ms)")
    status = "meets" if ratio >= RATIO_TARGET else "MISSES"
    print(f"ratio solve / roofline:                              {ratio:8.3f}   "
          f"({status} target >= {RATIO_TARGET:.3f})")
    status = "meets" if t_scalar_us <= SCALAR_TARGET_US else "MISSES"
    print(f"one scalar dimensional prediction:                   {t_scalar_us:8.2f} us "
          f"({status} target <= {SCALAR_TARGET_US:g} us)")


if __name__ == "__main__":
    main()
