"""What the twin adds per advisory: calibration updates and the 30 m projection, side by side.

Feeds the same input samples through the pure Advisor twice per repeat: with calibration off
(the physics-only advisories of before the twin) and online (a calibration update at every
survey, the projection to the bit and ``projection.ahead_m`` = 30 m ahead, the calibrated
rates, sigma and the 3D recommendation in every advisory). Prints the mean microseconds per
advisory of each, the difference (target <= 50 us) and the ratio. Best of 5, interleaved.
Bags: the synthetic truth and the two Volve F-9 A sections (the decoding of the bag is not
timed).
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

from bha_advisor.bag.bags import BagReadReport
from bha_advisor.jobs.replay import load_inputs
from bha_advisor.params.table import build_from_params, params_from_yaml
from bha_advisor.twin.advisor import Advisor, SteeringSample, SurveySample, WobSample

REPO = Path(__file__).resolve().parents[1]
BAGS = (
    ("synthetic", REPO / "bags" / "synthetic.mcap", REPO / "bha_advisor" / "config" / "advisor_params.yaml"),
    ("volve_f9a_12in", REPO / "bags" / "volve_f9a_12in.mcap", REPO / "bags" / "volve_f9a_12in_params.yaml"),
    ("volve_f9a_8in", REPO / "bags" / "volve_f9a_8in.mcap", REPO / "bags" / "volve_f9a_8in_params.yaml"),
)
REPEATS = 5
TARGET_US = 50.0


def run(advisor: Advisor, samples: list[WobSample | SteeringSample | SurveySample]) -> float:
    """CPU seconds of this process to feed every sample (one advisory per sample).

    CPU time, not wall clock: the machine is shared, and another process's burst should not
    count against either side.
    """
    handlers = {
        WobSample: advisor.on_wob,
        SteeringSample: advisor.on_steering,
        SurveySample: advisor.on_survey,
    }
    t0 = time.process_time()
    for s in samples:
        handlers[type(s)](s)  # type: ignore[operator]
    return time.process_time() - t0


def main() -> int:
    worst = 0.0
    print(f"{'bag':<16}{'advisories':>11}{'off us':>9}{'online us':>11}{'added us':>10}{'ratio':>7}")
    for name, bag, params_file in BAGS:
        model, settings = build_from_params(params_from_yaml(params_file))
        samples, _ = load_inputs(bag, BagReadReport(str(bag)))
        best = {"off": float("inf"), "online": float("inf")}
        for _ in range(REPEATS):
            for mode in ("off", "online"):
                best[mode] = min(
                    best[mode], run(Advisor(model, replace(settings, calibration_mode=mode)), samples)
                )
        n = len(samples)
        off, online = best["off"] / n * 1e6, best["online"] / n * 1e6
        worst = max(worst, online - off)
        print(f"{name:<16}{n:>11}{off:>9.1f}{online:>11.1f}{online - off:>10.1f}{online / off:>7.2f}")
    verdict = "met" if worst <= TARGET_US else "MISSED"
    print(f"largest added cost {worst:.1f} us per advisory (target <= {TARGET_US:g} us): {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
