"""The ``bha-advisor`` command line: predict and steer from a configuration file.

Units at this edge are the rig's (kN, degrees); everything inside is SI.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import asdict
from typing import Any

from .config import CASE_STUDY_CONFIG, load_config
from .errors import BhaAdvisorError, InvalidInputError
from .model.coefficients import FORMULATIONS, UPPER_CONDITIONS
from .model.dimensional import Prediction, SteeringAdvice
from .units import N_PER_KN, N_PER_TONNE_FORCE, RAD_PER_DEG

EXIT_USAGE = 2  # bad input or configuration


def _finite_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite")
    return v


def _inclination_rad(deg: float) -> float:
    if not 0.0 <= deg <= 180.0:
        raise InvalidInputError("inclination_deg", deg, "[0, 180] deg")
    return deg * RAD_PER_DEG


def prediction_to_dict(p: Prediction) -> dict[str, Any]:
    """A JSON-ready dict of a prediction (flags as int mask and names)."""
    d = asdict(p)
    d["flags"] = int(p.flags)
    d["flag_names"] = [f.name for f in type(p.flags) if f.value and f in p.flags]
    d["reasons"] = list(p.reasons)
    return d


def steering_to_dict(s: SteeringAdvice) -> dict[str, Any]:
    """A JSON-ready dict of steering advice, forces also in kN."""
    d = asdict(s)
    d["flags"] = int(s.flags)
    d["flag_names"] = [f.name for f in type(s.flags) if f.value and f in s.flags]
    d["reasons"] = list(s.reasons)
    d["force_kn"] = s.force_n / N_PER_KN
    return d


def _print_table(rows: list[tuple[str, str]]) -> None:
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{width}}  {v}")


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default=str(CASE_STUDY_CONFIG),
                   help="assembly/bit YAML (default: the shipped thesis case study)")
    p.add_argument("--wob-kn", type=_finite_float, required=True, help="weight on bit (kN)")
    p.add_argument("--inclination-deg", type=_finite_float, required=True,
                   help="BHA chord inclination from vertical (deg)")
    p.add_argument("--formulation", choices=FORMULATIONS, default=None,
                   help="override the config's formulation (default consistent)")
    p.add_argument("--upper", choices=UPPER_CONDITIONS, default=None,
                   help="override the upper-stabilizer condition (default blocked)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bha-advisor", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    pr = sub.add_parser("predict", help="predict curvature, tilt and overgauge")
    _add_common(pr)
    pr.add_argument("--rss-force-kn", type=_finite_float, required=True,
                    help="RSS actuator force (kN), > 0 toward the low side (builds)")
    st = sub.add_parser("steer", help="force that reaches a target build rate")
    _add_common(st)
    st.add_argument("--target-dls-deg-per-30m", type=_finite_float, required=True,
                    help="target signed build rate (deg/30 m; < 0 drops)")
    cs = sub.add_parser("case-study", help="the thesis case study table (MODEL.md §7)")
    cs.add_argument("--config", default=str(CASE_STUDY_CONFIG), help="assembly/bit YAML")
    cs.add_argument("--out", default=None, help="also write the table as JSON here")
    return parser


CASE_STUDY_WOB_TONNES = (13.5, 15.0, 17.5, 18.0)  # t (tonne-force), MODEL.md §7
CASE_STUDY_FORCE_KN = (0.0, 2.5, 5.0, 7.5)  # kN
CASE_STUDY_INCLINATION_RAD = math.pi / 8  # theta_m of the case study


def _case_study(args: argparse.Namespace) -> int:
    cfg = load_config(args.config)
    result: dict[str, Any] = {"config": cfg.source, "inclination_rad": CASE_STUDY_INCLINATION_RAD,
                              "force_kn": list(CASE_STUDY_FORCE_KN), "tables": {}}
    for formulation in FORMULATIONS[::-1]:  # thesis first, as printed in MODEL.md §7
        model = cfg.build_model(formulation)
        print(f"DLS (deg/100 ft), {formulation} formulation, {model.upper} upper stabilizer, "
              f"theta_m = pi/8")
        print("WOB \\ F   " + "".join(f"{f:>9.1f} kN" for f in CASE_STUDY_FORCE_KN))
        rows = []
        for tonnes in CASE_STUDY_WOB_TONNES:
            wob_n = tonnes * N_PER_TONNE_FORCE
            row = [model.predict(wob_n, f * N_PER_KN, CASE_STUDY_INCLINATION_RAD).dls_deg_per_100ft
                   for f in CASE_STUDY_FORCE_KN]
            rows.append({"wob_t": tonnes, "dls_deg_per_100ft": row})
            print(f"{tonnes:5.1f} t   " + "".join(f"{v:12.4f}" for v in row))
        result["tables"][formulation] = rows
        print()
    print("The thesis's '~7.5 deg/100 ft' does not follow from its equations (MODEL.md §7);"
          " calibration against surveys closes the model-field gap.")
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            json.dump(result, fh, indent=2)
        print(f"wrote {args.out}")
    return 0


def _predict(args: argparse.Namespace) -> int:
    cfg = load_config(args.config)
    model = cfg.build_model(args.formulation, args.upper)
    p = model.predict(args.wob_kn * N_PER_KN, args.rss_force_kn * N_PER_KN,
                      _inclination_rad(args.inclination_deg))
    if args.json:
        print(json.dumps(prediction_to_dict(p)))
        return 0
    _print_table([
        ("config", cfg.source),
        ("formulation / upper", f"{p.formulation} / {p.upper}"),
        ("tendency (region)", f"{p.tendency} (region {p.region or 'boundary'})"),
        ("build rate", f"{p.build_rate_deg_per_30m:+.4f} deg/30 m  "
                       f"{p.build_rate_deg_per_100ft:+.4f} deg/100 ft"),
        ("curvature", f"{p.curvature_per_m:+.4e} 1/m"),
        ("bit tilt", f"{p.bit_tilt_rad:+.4e} rad"),
        ("penetration inclination", f"{p.penetration_inclination_rad:+.4e} rad"),
        ("overgauge", f"{p.overgauge:.4e}"),
        ("dK/dF", f"{p.curvature_per_newton_force * N_PER_KN:+.4e} 1/m per kN"),
        ("dK/dW", f"{p.curvature_per_newton_wob * N_PER_KN:+.4e} 1/m per kN"),
        ("validity", ", ".join(p.reasons) or "ok"),
    ])
    return 0


def _steer(args: argparse.Namespace) -> int:
    cfg = load_config(args.config)
    model = cfg.build_model(args.formulation, args.upper)
    s = model.steer(args.wob_kn * N_PER_KN, _inclination_rad(args.inclination_deg),
                    args.target_dls_deg_per_30m)
    if args.json:
        print(json.dumps(steering_to_dict(s)))
        return 0
    _print_table([
        ("config", cfg.source),
        ("command force", f"{s.force_n / N_PER_KN:+.3f} kN" + ("  (clamped)" if s.clamped else "")),
        ("target / achieved",
         f"{s.target_dls_deg_per_30m:+.4f} / {s.achieved_dls_deg_per_30m:+.4f} deg/30 m"),
        ("achievable range", f"[{s.achievable_min_deg_per_30m:+.4f}, "
                             f"{s.achievable_max_deg_per_30m:+.4f}] deg/30 m"),
        ("validity", ", ".join(s.reasons) or "ok"),
    ])
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``bha-advisor`` console script."""
    args = build_parser().parse_args(argv)
    handlers = {"predict": _predict, "steer": _steer, "case-study": _case_study}
    try:
        return handlers[args.command](args)
    except BhaAdvisorError as exc:
        print(f"bha-advisor: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
