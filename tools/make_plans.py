"""Write the bundled well plans (deterministic): reconstructed Volve plans and the synthetic bag's plan.

Volve's well plans are not public. A **reconstructed** plan is the drilled path smoothed: the
unit tangents of the real trajectory's stations (``../shared/data/real``, WITSML 1.4.1) are
averaged with a Gaussian weight in md (σ = SMOOTHING_M), renormalised, and sampled every
STEP_M from the first to the last station. It has the well's shape without its doglegs: the
distance to it says how far the drilled hole wandered around its own trend, not how far it
was from the operator's plan. Written as WITSML 1.4.1 trajectories named "RECONSTRUCTED".

The synthetic bag's plan (``bags/synthetic_plan.csv``) holds the attitude of its first survey
(1000 m, 30°) to 1700 m: the simulated assembly builds under +5 kN and drops under −5 kN, so
the replay measures how far above the hold line it drills.

Usage: ``.venv/bin/python tools/make_plans.py`` (from the repository root).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from bha_advisor.importers.importer import read_surveys
from bha_advisor.io.atomic import write_text
from bha_advisor.jobs.plan_block import bag_stations
from bha_advisor.units import DEG_PER_RAD

ROOT = Path(__file__).resolve().parents[1]
# ../shared/data/real beside the checkout (a worktree may sit one folder deeper)
REAL = next((p / "shared" / "data" / "real" for p in ROOT.parents
             if (p / "shared" / "data" / "real").is_dir()), ROOT.parent / "shared" / "data" / "real")
SMOOTHING_M = 60.0  # m: the Gaussian σ in md of the smoothing
STEP_M = 30.0  # m: the reconstructed plan's station spacing
SYNTHETIC_PLAN_TO_M = 1700.0  # m: the hold plan runs past the synthetic bag's last survey (1600 m)

VOLVE = (
    ("volve_f9a_plan_reconstructed.xml", REAL / "volve-f0nzie" / "F-9A_trajectory_witsml141.xml",
     "15/9-F-9 A"),
    ("volve_f10_plan_reconstructed.xml", REAL / "volve-f10" / "F-10_trajectory_witsml141.xml", "15/9-F-10"),
)


def smoothed(md: np.ndarray, inc: np.ndarray, azi: np.ndarray, sigma_m: float,
             step_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stations every ``step_m`` of the Gaussian-smoothed tangent (m, rad)."""
    t = np.stack([np.sin(inc) * np.cos(azi), np.sin(inc) * np.sin(azi), np.cos(inc)], axis=1)
    out_md = np.arange(md[0], md[-1], step_m)
    out_md = np.append(out_md, md[-1]) if md[-1] - out_md[-1] > 1e-6 else out_md
    w = np.exp(-0.5 * ((out_md[:, None] - md[None, :]) / sigma_m) ** 2)
    s = w @ t
    s /= np.linalg.norm(s, axis=1, keepdims=True)
    out_inc = np.arctan2(np.hypot(s[:, 0], s[:, 1]), s[:, 2])
    out_azi = np.arctan2(s[:, 1], s[:, 0]) % (2.0 * math.pi)
    return out_md, out_inc, out_azi


def witsml(name: str, well: str, source: str, md: np.ndarray, inc: np.ndarray, azi: np.ndarray) -> str:
    stations = "".join(
        f'<trajectoryStation uid="P-{k}"><typeTrajStation>unknown</typeTrajStation>'
        f'<md uom="m">{m:.4f}</md><incl uom="dega">{i * DEG_PER_RAD:.6f}</incl>'
        f'<azi uom="dega">{a * DEG_PER_RAD:.6f}</azi></trajectoryStation>'
        for k, (m, i, a) in enumerate(zip(md, inc, azi, strict=True)))
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f"<!-- RECONSTRUCTED plan of {well}: not the operator's plan (Volve's plans are not public). "
        f"The drilled trajectory {source} smoothed (Gaussian sigma {SMOOTHING_M:g} m in md on the unit "
        f"tangents), sampled every {STEP_M:g} m, by tools/make_plans.py. -->\n"
        '<trajectorys xmlns="http://www.witsml.org/schemas/1series" version="1.4.1.1">'
        f'<trajectory uid="{name}"><nameWell>{well}</nameWell>'
        f"<name>RECONSTRUCTED plan (drilled path smoothed)</name><aziRef>grid north</aziRef>"
        f"{stations}</trajectory></trajectorys>\n")


def main() -> int:
    bags = ROOT / "bags"
    for name, src, well in VOLVE:
        st = read_surveys(src).stations
        md = np.array([s.md_m for s in st])
        inc = np.array([s.inclination_rad for s in st])
        azi = np.array([s.azimuth_rad for s in st])
        pmd, pinc, pazi = smoothed(md, inc, azi, SMOOTHING_M, STEP_M)
        write_text(bags / name, witsml(name, well, src.name, pmd, pinc, pazi))
        print(f"wrote bags/{name}: {pmd.size} stations, md {pmd[0]:.1f}-{pmd[-1]:.1f} m")
    first = bag_stations(bags / "synthetic.mcap")[0][0]
    rows = [f"{m:.4f},{first[1] * DEG_PER_RAD:.9f},{first[2] * DEG_PER_RAD:.9f}"
            for m in (first[0], SYNTHETIC_PLAN_TO_M)]
    write_text(bags / "synthetic_plan.csv", "md [m],inc [deg],azi [deg]\n" + "\n".join(rows) + "\n")
    print(f"wrote bags/synthetic_plan.csv: hold {first[1] * DEG_PER_RAD:.3f} deg / "
          f"{first[2] * DEG_PER_RAD:.3f} deg from {first[0]:.1f} m to {SYNTHETIC_PLAN_TO_M:.0f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
