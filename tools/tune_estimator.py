"""Tune the adaptive estimator's hyper-parameters on one Volve F-9 A section, test on the other.

The hyper-parameters are the hyperprior of the bias noise (its centre, deg/30 m per sqrt(m),
at a spread of 0.5 decade) and the forgetting of the published average per survey. Each
combination replays the *tuning* section with the calibration online; the one with the lowest
RMS inclination error of the published projection is then replayed, unchanged, on the *test*
section. Prints both tables, the choice, and the test section's scores (measured, not fitted).

    .venv/bin/python tools/tune_estimator.py [--tune 12in|8in]
"""

from __future__ import annotations

import argparse
import itertools
from dataclasses import replace
from pathlib import Path
from typing import Any

from bha_advisor.bag.bags import BagReadReport
from bha_advisor.jobs.replay import feed, load_inputs
from bha_advisor.params.table import build_from_params, params_from_yaml
from bha_advisor.twin.advisor import Advisor
from bha_advisor.twin.hindcast import summarize

REPO = Path(__file__).resolve().parent.parent
SECTIONS = {"12in": "volve_f9a_12in", "8in": "volve_f9a_8in"}
CENTRES = (0.03, 0.07, 0.14, 0.3)  # deg/30 m per sqrt(m)
FORGETTING = (0.5, 0.7, 0.9)


def run(section: str, centre: float, forgetting: float) -> dict[str, Any]:
    """The hindcast block of one section with the adaptive estimator at these hyper-parameters."""
    params = params_from_yaml(REPO / "bags" / f"{SECTIONS[section]}_params.yaml")
    params.update({"calibration.mode": "online", "calibration.estimator": "adaptive",
                   "calibration.sigma_gravity_gain": 0.5})
    model, settings = build_from_params(params)
    cal = replace(settings.twin.calibration, bias_noise_prior_deg_per_30m_per_sqrt_m=centre)
    settings = replace(settings, twin=replace(settings.twin, calibration=cal, average_forgetting=forgetting))
    bag = REPO / "bags" / f"{SECTIONS[section]}.mcap"
    samples, _ = load_inputs(bag, BagReadReport(str(bag)))
    advisor = Advisor(model, settings)
    feed(advisor, samples, lambda _a: None)
    block = summarize(advisor.twin.hindcasts)
    block["q_hat"] = advisor.twin.bias_noise_deg_per_30m_per_sqrt_m
    block["twin_weight"] = advisor.twin.twin_weight
    return block


def line(label: str, b: dict[str, Any]) -> str:
    rms, cov, z = b["rms_inclination_error_deg"], b["coverage_2sigma_by_predictor"], b["z_rms"]
    return (f"{label:<22} published {rms['published']:.3f} (constant rate {rms['constant_rate']:.3f}, "
            f"twin {rms['calibrated']:.3f}) coverage {cov['published']:.2f} z_rms {z['published']:.2f} "
            f"q_hat {b['q_hat']:.3g} twin weight {b['twin_weight']:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tune", choices=sorted(SECTIONS), default="12in")
    args = ap.parse_args()
    test = next(s for s in SECTIONS if s != args.tune)
    print(f"tuning on {SECTIONS[args.tune]}:")
    results = {}
    for centre, lam in itertools.product(CENTRES, FORGETTING):
        b = run(args.tune, centre, lam)
        results[(centre, lam)] = b
        print(line(f"centre {centre:g} lambda {lam:g}", b))
    best = min(results, key=lambda k: results[k]["rms_inclination_error_deg"]["published"])
    print(f"chosen on {SECTIONS[args.tune]}: centre {best[0]:g}, lambda {best[1]:g}")
    print(f"test on {SECTIONS[test]} (hyper-parameters fixed):")
    print(line(f"centre {best[0]:g} lambda {best[1]:g}", run(test, *best)))


if __name__ == "__main__":
    main()
