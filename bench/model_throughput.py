"""Model throughput against numpy's memory roofline, measured in the same run.

Prints:
  1. points/s of solve_dimensionless over 10^6 points in three cases, each with 11 distinct
     10^6 float64 input arrays (gamma0/gamma2 at their default 0):
     a. every argument varying, theta_m given (the sine computed inside);
     b. the same with sin(theta_m) given instead (``sin_theta_m=``);
     c. a batch caller: 50 assemblies in runs of 20,000 points (the geometry arrays constant
        within a run, so the geometry terms are computed once per assembly), sin(theta_m)
        given, results written into reused arrays (``out=``, as the roofline's sum is);
  2. points/s of the roofline: read 12 float64 arrays of 10^6 and write one (a 12-term sum
     accumulated in place, the cheapest numpy way to touch that memory);
  3. each case's ratio to the roofline (target >= 1/3);
  4. microseconds for one scalar dimensional prediction (target <= 20 us).
The cases and the roofline are interleaved, best of N repetitions each (least disturbed by
the other jobs of a shared machine), timed twice: by the wall clock, and by this thread's CPU
time (which leaves out the time other jobs take the core away, though not their pollution of
the caches). The ratio of each is printed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from bha_advisor.model import solve_dimensionless
from bha_advisor.params.config import CASE_STUDY_CONFIG, load_config

N_POINTS = 10**6
REPEATS = 9
SCALAR_CALLS = 20000
RATIO_TARGET = 1.0 / 3.0
SCALAR_TARGET_US = 20.0
FLEET_ASSEMBLIES = 50


def main() -> None:
    rng = np.random.default_rng(0)
    n = N_POINTS
    k1 = rng.uniform(0.05, 0.4, n)
    k2 = rng.uniform(0.0, 0.25, n)
    k4 = rng.uniform(0.0, 0.25, n)
    k3 = 1.0 - k1 - k2 - k4
    lam = k4 + rng.uniform(0.0, 1.0, n) * k3
    geometry = [k1, k2, k3, k4, lam]
    point = [rng.uniform(1, 100, n), rng.uniform(1e-3, 1.5, n), rng.uniform(0.5, 60, n),
             rng.uniform(3, 400, n), rng.uniform(-3, 3, n)]
    theta = rng.uniform(0, math.pi, n)
    sin_theta = np.sin(theta)
    fleet = [np.repeat(g[:FLEET_ASSEMBLIES], n // FLEET_ASSEMBLIES) for g in geometry]
    results = (np.empty(n), np.empty(n))
    roof_inputs = [rng.uniform(0, 1, n) for _ in range(12)]
    out = np.empty(n)

    def roofline() -> None:
        np.add(roof_inputs[0], roof_inputs[1], out=out)
        for a in roof_inputs[2:]:
            np.add(out, a, out=out)

    cases: dict[str, Callable[[], object]] = {
        "a. all varying, theta_m given": lambda: solve_dimensionless(*geometry, *point, theta),
        "b. all varying, sin(theta_m) given": lambda: solve_dimensionless(
            *geometry, *point, None, sin_theta_m=sin_theta),
        f"c. {FLEET_ASSEMBLIES} assemblies in runs, sin given, out=": lambda: solve_dimensionless(
            *fleet, *point, None, sin_theta_m=sin_theta, out=results),
    }
    best = dict.fromkeys(["roofline", *cases], math.inf)
    best_cpu = dict(best)
    for _ in range(REPEATS):
        for name, fn in [("roofline", roofline), *cases.items()]:
            t0, c0 = time.perf_counter(), time.thread_time()
            fn()
            best_cpu[name] = min(best_cpu[name], time.thread_time() - c0)
            best[name] = min(best[name], time.perf_counter() - t0)

    model = load_config(CASE_STUDY_CONFIG).build_model()
    wob, force, inc = 147e3, 5e3, math.pi / 8
    t_scalar = c_scalar = math.inf
    for _ in range(5):
        t0, c0 = time.perf_counter(), time.thread_time()
        for _ in range(SCALAR_CALLS):
            model.predict(wob, force, inc)
        c_scalar = min(c_scalar, time.thread_time() - c0)
        t_scalar = min(t_scalar, time.perf_counter() - t0)
    t_scalar_us = t_scalar / SCALAR_CALLS * 1e6

    t_roof, c_roof = best.pop("roofline"), best_cpu.pop("roofline")
    print(f"numpy roofline, read 12 x {n:.0e} f64 + write 1:         {n / t_roof / 1e6:8.2f} M points/s "
          f"({t_roof * 1e3:6.1f} ms; CPU {c_roof * 1e3:6.1f} ms)")
    for name, t in best.items():
        ratio, ratio_cpu = t_roof / t, c_roof / best_cpu[name]
        status = "meets" if ratio >= RATIO_TARGET else "MISSES"
        print(f"solve_dimensionless {name:<38s} {n / t / 1e6:8.2f} M points/s ({t * 1e3:6.1f} ms; CPU "
              f"{best_cpu[name] * 1e3:6.1f} ms)  ratio {ratio:.3f} ({status} >= {RATIO_TARGET:.3f}), "
              f"CPU-time ratio {ratio_cpu:.3f}")
    status = "meets" if t_scalar_us <= SCALAR_TARGET_US else "MISSES"
    print(f"one scalar dimensional prediction: {t_scalar_us:8.2f} us ({status} target <= "
          f"{SCALAR_TARGET_US:g} us; CPU {c_scalar / SCALAR_CALLS * 1e6:.2f} us)")


if __name__ == "__main__":
    main()
