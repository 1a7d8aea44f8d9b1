"""The ``bha-advisor`` command line: predict/steer, case-study, simulate, replay, play/record/recover, import.

Units at this edge are the rig's (kN, degrees); everything inside is SI.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any, TextIO

from bha_advisor.errors import BhaAdvisorError, InvalidInputError
from bha_advisor.io.atomic import refuse_same_file, write_text
from bha_advisor.model.coefficients import FORMULATIONS, UPPER_CONDITIONS
from bha_advisor.model.dimensional import Prediction, SteeringAdvice
from bha_advisor.params.config import CASE_STUDY_CONFIG, load_config
from bha_advisor.text import printable
from bha_advisor.twin.advice_point import point_advice
from bha_advisor.units import (
    FIELD_INPUT_SUFFIXES,
    FORCE_INPUT_UNITS,
    INPUT_UNIT_LABELS,
    N_PER_KN,
    N_PER_TONNE_FORCE,
    RAD_PER_DEG,
    RATE_INPUT_UNITS,
    UNIT_SYSTEMS,
    curvature_in,
    degrees,
    force_to_n,
    rate_to_deg_per_30m,
    unit_system,
)

EXIT_USAGE = 2  # bad input or configuration
PARAMS_FILE = CASE_STUDY_CONFIG  # one configuration file for every command (bha_advisor/params/config.py)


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


def _strict_json(value: Any) -> Any:
    """NaN/inf floats (an undefined turn rate, a planar toolface) to None: strict JSON null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _strict_json(v) for k, v in value.items()}
    return value


def _flagged_to_dict(x: Prediction | SteeringAdvice) -> dict[str, Any]:
    """A JSON-ready dict of a flagged result: fields (NaN as null), flags as int mask and names, reasons."""
    d: dict[str, Any] = _strict_json(asdict(x))
    d["flags"] = int(x.flags)
    d["flag_names"] = [f.name for f in type(x.flags) if f.value and f in x.flags]
    d["reasons"] = list(x.reasons)
    return d


def prediction_to_dict(p: Prediction) -> dict[str, Any]:
    """A JSON-ready dict of a prediction (flags as int mask and names; NaN as null)."""
    return _flagged_to_dict(p)


def steering_to_dict(s: SteeringAdvice) -> dict[str, Any]:
    """A JSON-ready dict of steering advice, forces also in kN (NaN as null)."""
    d = _flagged_to_dict(s)
    d["force_kn"] = s.force_n / N_PER_KN
    return d


def _print_table(rows: list[tuple[str, str]]) -> None:
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{width}}  {v}")


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", "--params", dest="config", default=str(CASE_STUDY_CONFIG),
                   help="configuration file, ROS params or engineer form (default: the shipped "
                        "thesis case study, bha_advisor/config/advisor_params.yaml)")
    _add_in_units(p, "wob", FORCE_INPUT_UNITS, "weight on bit")
    p.add_argument("--inclination-deg", type=_finite_float, required=True,
                   help="BHA chord inclination from vertical (deg)")
    p.add_argument("--formulation", choices=FORMULATIONS, default=None,
                   help="override the config's formulation (default consistent)")
    p.add_argument("--upper", choices=UPPER_CONDITIONS, default=None,
                   help="override the upper-stabilizer condition (default blocked)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _add_in_units(p: argparse.ArgumentParser, name: str, units: dict[str, float], what: str,
                  required: bool = True) -> None:
    """One option per input unit (``--wob-kn`` or ``--wob-klbf``), exactly one given if required."""
    group = p.add_mutually_exclusive_group(required=required)
    for suffix in units:
        group.add_argument(f"--{name}-{suffix}", type=_finite_float, default=None,
                           help=f"{what} ({INPUT_UNIT_LABELS[suffix]})")


def _given_in_units(args: argparse.Namespace, name: str, units: dict[str, float]) -> tuple[float, str] | None:
    """The value and unit suffix of the one option of ``name`` given (None: none given)."""
    for suffix in units:
        value = getattr(args, f"{name}_{suffix}".replace("-", "_"))
        if value is not None:
            return value, suffix
    return None


def _force_n(args: argparse.Namespace, name: str) -> float:
    got = _given_in_units(args, name, FORCE_INPUT_UNITS)
    assert got is not None  # argparse: the group is required
    return force_to_n(*got)


def _rate_deg_per_30m(args: argparse.Namespace, name: str) -> float:
    got = _given_in_units(args, name, RATE_INPUT_UNITS)
    return math.nan if got is None else rate_to_deg_per_30m(*got)


def _units_of(args: argparse.Namespace, names: Iterable[str]) -> str:
    """The printed units: ``--units`` if given, else field when an input was given in field units."""
    if args.units is not None:
        return str(args.units)
    given = (getattr(args, f"{n}_{u}".replace("-", "_"), None) for n in names for u in FIELD_INPUT_SUFFIXES)
    return "field" if any(v is not None for v in given) else "si"


def _add_import_parser(sub: Any) -> None:
    """The ``import`` subcommand (logic in bha_advisor/importers)."""
    im = sub.add_parser("import", help="build an input bag from a real well's surveys and drilling log")
    im.add_argument("--surveys", required=True, help="WITSML 1.4.1 trajectory XML or survey CSV")
    im.add_argument("--log", required=True, help="drilling log: CSV (with --log-map), LAS 2.0 or WITSML log")
    im.add_argument("--log-map", default=None, help="column map YAML (e.g. bags/volve_usrop_map.yaml)")
    im.add_argument("--params", default=None, help="ROS params file: actuator.force_max_n for steer ratios")
    im.add_argument("--steering", default=None, metavar="FILE",
                    help="steering table CSV (md, steering ratio %%, toolface deg; units in the header), "
                         "as rigs keep downlink logs; needs --params")
    im.add_argument("--surveys-format", choices=("auto", "witsml", "csv"), default="auto")
    im.add_argument("--log-format", choices=("auto", "csv", "las", "witsml"), default="auto")
    im.add_argument("--md-from", type=_finite_float, default=-math.inf, help="first log MD kept (m)")
    im.add_argument("--md-to", type=_finite_float, default=math.inf, help="MD limit (m, exclusive)")
    im.add_argument("--out", required=True, help="output .mcap (written atomically, never an input)")


def _add_view_parsers(sub: Any) -> None:
    """The ``report`` and ``figures`` subcommands (logic in bha_advisor/view)."""
    rp = sub.add_parser("report", help="well report (HTML + PNGs) from a replay's output folder")
    rp.add_argument("replay_dir", help="a replay's --out folder (advisories.mcap, summary.json)")
    rp.add_argument("--out", default=None, help="report folder (default: REPLAY_DIR/report)")
    rp.add_argument("--units", choices=UNIT_SYSTEMS, default="si",
                    help="si (m, kN, deg/30 m) or field (ft, klbf, deg/100 ft)")
    rp.add_argument("--plan", default=None,
                    help="well plan to draw (default: the file the replay's summary names)")
    for name in ("play", "record"):
        sub.choices[name].add_argument("--quiet", action="store_true",
                                       help="no progress line (default: shown on a terminal)")
    for name in ("predict", "steer"):
        sub.choices[name].add_argument("--units", choices=UNIT_SYSTEMS, default=None,
                                       help="printed units: si (kN, deg/30 m) or field (klbf, deg/100 ft); "
                                            "default: field when an input is given in field units, else si")
    sub.choices["replay"].add_argument("--units", choices=UNIT_SYSTEMS, default="si",
                                       help="printed units: si (kN, deg/30 m) or field (klbf, deg/100 ft)")
    fg = sub.add_parser("figures", help="the thesis's Part III/IV figures reproduced (SVG, PNG + JSON)")
    fg.add_argument("--out", required=True, help="output folder")
    fg.add_argument("--only", nargs="+", default=None, help="only these figure numbers (e.g. 19 32 F.1)")


def _report(args: argparse.Namespace) -> int:
    from bha_advisor.view.report import build_report

    res = build_report(args.replay_dir, args.out, args.units, args.plan)
    for m in res.missing:
        print(f"bha-advisor report: not in the report: {m}", file=sys.stderr)
    _say(f"wrote {res.html_path} ({len(res.images)} images beside it, units {args.units})")
    return 0


def _figures(args: argparse.Namespace) -> int:
    from bha_advisor.view.figures import DPI, INDEX_NAME, NOT_DONE, write_figures

    try:
        written = write_figures(args.out, args.only)
    except ValueError as exc:
        print(f"bha-advisor: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    for f in written:
        _say(f"wrote {f.png} ({DPI} dpi), {f.svg.name} and {f.data.name}")
    if not args.only:
        for number, why in NOT_DONE.items():
            print(f"not reproduced: Fig. {number}: {why}")
        _say(f"wrote {Path(args.out) / INDEX_NAME} (the list, with the figures not reproduced)")
    return 0


VIEW_HANDLERS = {"report": _report, "figures": _figures}


def _rate(v_deg_per_30m: float, units: str) -> str:
    u = unit_system(units)
    return f"{v_deg_per_30m * u.rate_per_deg_per_30m:+.4f} {u.rate}"


def _force(force_n: float, units: str) -> str:
    u = unit_system(units)
    return f"{force_n * u.steer_force_per_n:+.3f} {u.steer_force}"


def _scores_in_units(result: Any, units: str) -> str:
    """The replay's score table restated in ``units``."""
    u = unit_system(units)
    f = u.rate_per_deg_per_30m
    lines = [f"{'section':<12}{'n':>4}{'measured':>11}{'predicted':>11}{'MAE':>9}{'RMS':>9}{'bias':>9}"
             f"   (build rate, {u.rate})"]
    for name, sc in result.scores().items():
        lines.append(f"{name:<12}{sc['intervals']:>4}{sc['mean_measured_deg_per_30m'] * f:>11.3f}"
                     f"{sc['mean_predicted_deg_per_30m'] * f:>11.3f}{sc['mae_deg_per_30m'] * f:>9.3f}"
                     f"{sc['rms_deg_per_30m'] * f:>9.3f}{sc['bias_deg_per_30m'] * f:>+9.3f}")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bha-advisor", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    pr = sub.add_parser("predict", help="predict curvature, tilt and overgauge")
    _add_common(pr)
    _add_in_units(pr, "rss-force", FORCE_INPUT_UNITS, "RSS actuator force, > 0 toward the low side (builds)")
    pr.add_argument("--toolface-deg", type=_finite_float, default=None,
                    help="steering toolface (deg; 0 high side, 90 right): 3D toolface "
                         "superposition (default: planar, the force in the build plane)")
    st = sub.add_parser("steer", help="force that reaches a target build rate")
    _add_common(st)
    _add_in_units(st, "target-dls", RATE_INPUT_UNITS, "target signed build rate (< 0 drops)")
    _add_in_units(st, "target-turn", RATE_INPUT_UNITS, "target turn rate (> 0 right): the 3D inverse gives "
                  "force and toolface (default: planar, signed force)", required=False)
    sim = sub.add_parser("simulate", help="write the deterministic synthetic truth bag")
    sim.add_argument("--out", required=True, help="output .mcap")
    sim.add_argument("--params", "--config", dest="params", default=None,
                     help="configuration file of the true assembly (default: "
                          "bha_advisor/config/advisor_params.yaml)")
    sim.add_argument("--truth", default=None, help="also write the truth at every sample as JSON")
    sim.add_argument("--seed", type=int, default=7, help="noise seed (default 7)")
    sim.add_argument("--steering-gain", type=_finite_float, default=1.0,
                     help="truth mismatch: the true steering gain (default 1, the physics)")
    sim.add_argument("--gravity-gain", type=_finite_float, default=1.0,
                     help="truth mismatch: the true gravity gain (default 1)")
    sim.add_argument("--build-bias-deg-per-30m", type=_finite_float, default=0.0,
                     help="truth mismatch: the true build bias (deg/30 m, default 0)")
    sim.add_argument("--walk-bias-deg-per-30m", type=_finite_float, default=0.0,
                     help="truth mismatch: the true walk bias (deg/30 m, > 0 right, default 0)")
    sim.add_argument("--survey-noise-deg", type=_finite_float, default=None,
                     help="survey noise sigma (deg): inclination, and cross-axial for the azimuth "
                          "(default: 0.005 deg inclination, 0.05 deg azimuth)")
    sim.add_argument("--toolface-deg", type=_finite_float, default=None,
                     help="steering toolface of every command (deg, 0 = high side; default: none, planar)")
    rp = sub.add_parser("replay", help="replay bags offline through the advisor")
    rp.add_argument("bags", nargs="+", metavar="BAG",
                    help="one bag, or several: then one folder per bag under --out and a fleet summary")
    rp.add_argument("--out", required=True,
                    help="output folder, a rosbag2 bag (advisories.mcap, metadata.yaml, summary.json)")
    _add_fleet(rp)
    rp.add_argument("--params", "--config", dest="params", default=None,
                    help="configuration file, ROS params or engineer form (default: the bag's own "
                         "<stem>_params.yaml beside it if there is one, else the shipped one)")
    rp.add_argument("--rerun", default=None, help="also write a Rerun recording here (.rrd)")
    rp.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="progress bar (default: on a terminal, for long bags)")
    rp.add_argument("--json", action="store_true", help="print the summary as JSON")
    rp.add_argument("--calibration", choices=("online", "off"), default=None,
                    help="learn from the surveys (online) or physics only (off); default: the params'")
    rp.add_argument("--calibration-state", default=None,
                    help="start the calibration from this state file (bha-advisor calibrate --out)")
    rp.add_argument("--calibration-state-mismatch", choices=MISMATCH_CHOICES, default="error",
                    help="a state of another assembly (or unreadable): error (exit 2, the default) or "
                         "prior (warn and start from the prior)")
    rp.add_argument("--plan", default=None,
                    help="well plan (WITSML 1.4.1 trajectory or CSV of md, inclination, azimuth): the "
                         "summary records each survey's distance to it and the arc back (advisor.plan_file)")
    cb = sub.add_parser("calibrate", help="batch-fit the calibration over a bag; write the state")
    cb.add_argument("bag")
    cb.add_argument("--params", default=None,
                    help="configuration file (default, as replay: the bag's own <stem>_params.yaml "
                         "beside it if there is one, else the shipped one)")
    cb.add_argument("--out", required=True, help="output state file (YAML)")
    pl = sub.add_parser("play", help="publish a bag into the ROS graph with its timing")
    pl.add_argument("bag")
    pl.add_argument("--rate", type=_finite_float, default=1.0, help="time scale (2 = twice as fast)")
    pl.add_argument("--topics", nargs="*", default=None, help="only these topics")
    pl.add_argument("--wait-subscribers", type=_finite_float, default=5.0,
                    help="seconds to wait for subscribers before playing")
    rc = sub.add_parser("record", help="record topics of the live graph into a rosbag2 bag (MCAP)")
    rc.add_argument("--topics", nargs="+", required=True)
    rc.add_argument("--out", required=True, help="output folder, a rosbag2 bag (NAME_0.mcap, metadata.yaml)")
    rc.add_argument("--duration", type=_finite_float, default=None, help="stop after this many seconds")
    rc.add_argument("--flush-period", type=_finite_float, default=1.0,
                    help="seconds between chunk flushes (0 < s <= 86400)")
    rv = sub.add_parser("recover", help="copy the readable part of a damaged bag into a clean one")
    rv.add_argument("bag")
    rv.add_argument("--out", required=True)
    _add_import_parser(sub)
    sr = sub.add_parser("steering-response", help="is the RSS responding to its recorded commands? (a bag's "
                        "surveys against ratio x actuator.rated_dls_deg_per_30m)")
    sr.add_argument("bag", help="input bag (.mcap) with steering commands and surveys")
    sr.add_argument("--params", default=None, help="ROS params file (default: <bag stem>_params.yaml "
                    "beside the bag, else the shipped parameters)")
    sr.add_argument("--n-sigma", type=_finite_float, default=None, help="decision threshold (default 3)")
    sr.add_argument("--json", action="store_true", help="print one JSON object")
    _add_view_parsers(sub)
    cs = sub.add_parser("case-study", help="the thesis case study table (docs/model.md §5)")
    cs.add_argument("--config", "--params", dest="config", default=str(CASE_STUDY_CONFIG),
                    help="configuration file (default: the shipped case study)")
    cs.add_argument("--out", default=None, help="also write the table as JSON here")
    cs.add_argument("--units", choices=UNIT_SYSTEMS, default=None,
                    help="printed units: si (kN, deg/30 m; the default) or field (klbf, deg/100 ft)")
    _add_wits_serve(sub)
    _add_opcua_serve(sub)
    return parser


CASE_STUDY_WOB_TONNES = (13.5, 15.0, 17.5, 18.0)  # t (tonne-force), docs/model.md §5
CASE_STUDY_FORCE_KN = (0.0, 2.5, 5.0, 7.5)  # kN
CASE_STUDY_INCLINATION_RAD = math.pi / 8  # theta_m of the case study


def _case_study(args: argparse.Namespace) -> int:
    cfg = _config(args.config)
    u = unit_system(args.units or "si")
    result: dict[str, Any] = {"config": cfg.source, "inclination_rad": CASE_STUDY_INCLINATION_RAD,
                              "force_kn": list(CASE_STUDY_FORCE_KN), "tables": {}}
    for formulation in FORMULATIONS[::-1]:  # thesis first, as printed in docs/model.md §5
        model = cfg.build_model(formulation)
        print(f"DLS ({u.rate}), {formulation} formulation, {model.upper} upper stabilizer, "
              f"inclination {degrees(CASE_STUDY_INCLINATION_RAD):g} deg")
        print(f"{'WOB':>10}  F = " + "".join(f"{f * N_PER_KN * u.steer_force_per_n:>8.2f} {u.steer_force}"
                                             for f in CASE_STUDY_FORCE_KN))
        rows = []
        for tonnes in CASE_STUDY_WOB_TONNES:
            wob_n = tonnes * N_PER_TONNE_FORCE
            preds = [model.predict(wob_n, f * N_PER_KN, CASE_STUDY_INCLINATION_RAD)
                     for f in CASE_STUDY_FORCE_KN]
            rows.append({"wob_t": tonnes, "wob_kn": wob_n / N_PER_KN,
                         "dls_deg_per_100ft": [p.dls_deg_per_100ft for p in preds],
                         "dls_deg_per_30m": [p.dls_deg_per_30m for p in preds]})
            print(f"{wob_n * u.force_per_n:>6.1f} {u.force:<5}    " +
                  "".join(f"{p.dls_deg_per_30m * u.rate_per_deg_per_30m:>{9 + len(u.steer_force)}.4f}"
                          for p in preds))
        result["tables"][formulation] = rows
        print()
    print("The thesis's '~7.5 deg/100 ft' does not follow from its equations (docs/model.md §5);"
          " calibration against surveys closes the model-field gap.")
    if args.out:
        write_text(args.out, json.dumps(result, indent=2))
        _say(f"wrote {args.out}")
    return 0


def _params(path: str | None) -> dict[str, Any]:
    """A params file read as every command reads it (the assembly in full), its warnings printed."""
    from bha_advisor.params.table import read_params_file

    params = read_params_file(path or PARAMS_FILE)
    _warn(params.warnings())
    return params


def _warn(lines: Iterable[str]) -> None:
    for line in lines:
        _say(f"bha-advisor: warning: {line}", file=sys.stderr)


def _config(path: str) -> Any:
    """:func:`load_config`, its warnings printed."""
    cfg = load_config(path)
    _warn(cfg.warnings())
    return cfg


MISMATCH_CHOICES = ("error", "prior")  # --calibration-state-mismatch


def _check_state(state: str | None, params: dict[str, Any], mismatch: str) -> None:
    """A calibration state that does not fit the assembly (or cannot be read) is an error,
    unless ``mismatch`` is ``prior``: then the replay warns and starts from the prior."""
    from bha_advisor.params.calibration_state import CalibrationStateError
    from bha_advisor.params.record import load_fitting_state

    if state is None or mismatch == "prior":
        return
    try:
        load_fitting_state(state, params)
    except CalibrationStateError as exc:
        raise CalibrationStateError(exc.path, exc.reason, "refused (--calibration-state-mismatch prior "
                                    "starts from the prior instead)") from None


def _simulate(args: argparse.Namespace) -> int:
    from bha_advisor.bag.bags import BagWriter
    from bha_advisor.msgs.messages import INPUT_TOPICS, sample_to_dict
    from bha_advisor.params.table import build_from_params
    from bha_advisor.twin.simulate import SimulationSpec, simulate

    model, _ = build_from_params(_params(args.params))
    if args.survey_noise_deg is not None and args.survey_noise_deg < 0.0:
        raise InvalidInputError("survey_noise_deg", args.survey_noise_deg, ">= 0 deg")
    spec = SimulationSpec(seed=args.seed, steering_gain=args.steering_gain, gravity_gain=args.gravity_gain,
                          build_bias_deg_per_30m=args.build_bias_deg_per_30m,
                          walk_bias_deg_per_30m=args.walk_bias_deg_per_30m,
                          survey_noise_deg=args.survey_noise_deg,
                          toolface_rad=(math.nan if args.toolface_deg is None
                                        else args.toolface_deg * RAD_PER_DEG))
    sim = simulate(model, spec)
    with BagWriter(args.out) as w:
        for smp in sim.samples:
            type_name, d = sample_to_dict(smp)
            w.write(INPUT_TOPICS[type_name], type_name, d, smp.stamp_ns)
    if args.truth:
        write_text(args.truth, json.dumps({"mismatch": spec.mismatch(), "seed": spec.seed,
                                           "samples": sim.truth}))
    _say(f"wrote {args.out}: {len(sim.samples)} messages")
    return 0


def _import(args: argparse.Namespace) -> int:
    from bha_advisor.importers.importer import import_well
    from bha_advisor.params.table import build_from_params

    force_max_n = None
    if args.params:
        model, _ = build_from_params(_params(args.params))
        force_max_n = model.force_max_n
    rep = import_well(args.surveys, args.log, args.out, log_map=args.log_map,
                      surveys_format=args.surveys_format, log_format=args.log_format,
                      force_max_n=force_max_n, md_from_m=args.md_from, md_to_m=args.md_to,
                      steering=args.steering)
    _say(f"wrote {args.out}")
    for line in rep.lines():
        print("  " + line)
    return 0


def _steering_response(args: argparse.Namespace) -> int:
    from bha_advisor.jobs.fleet import params_for_bag
    from bha_advisor.jobs.steering_response import check_bag, lines
    from bha_advisor.twin.response import ResponseConfig

    params_file = params_for_bag(args.bag, args.params, PARAMS_FILE)
    if args.n_sigma is not None and not args.n_sigma > 0.0:
        raise InvalidInputError("--n-sigma", args.n_sigma, "> 0")
    cfg = ResponseConfig() if args.n_sigma is None else ResponseConfig(n_sigma=args.n_sigma)
    rows = check_bag(args.bag, _params(params_file), cfg)
    if args.json:
        doc = {"bag": str(args.bag), "params": params_file, "n_sigma": cfg.n_sigma, "checks": rows}
        print(json.dumps(doc))
    else:
        for line in lines(rows):
            print(line)
    return 0


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: at least 1")
    return v


def _add_fleet(p: argparse.ArgumentParser) -> None:
    """The fleet options of ``replay`` (bha_advisor.jobs.fleet)."""
    p.add_argument("--jobs", type=_positive_int, default=1,
                   help="worker processes for several bags (local pool; Dask workers of --dask local)")
    p.add_argument("--dask", default=None, metavar="ADDRESS|local",
                   help="run the bags on a dask.distributed scheduler (tcp://host:port), or on a "
                        "LocalCluster of --jobs workers with 'local' (needs the [fleet] extra)")
    p.add_argument("--connect-timeout", type=_finite_float, default=None, metavar="S",
                   help="seconds to try to reach the Dask scheduler (default 5)")
    p.add_argument("--task-timeout", type=_finite_float, default=None, metavar="S",
                   help="seconds to wait for each bag's result on a Dask cluster (default 3600)")


def _replay_fleet(args: argparse.Namespace) -> int:
    """Several bags (or --jobs/--dask): one folder per bag and a fleet summary; 1 if any failed."""
    from bha_advisor.jobs.fleet import (
        CONNECT_TIMEOUT_S,
        TASK_TIMEOUT_S,
        FleetError,
        params_for_bag,
        run_fleet,
        timeout_problem,
    )

    if args.rerun:
        raise FleetError("--rerun writes one recording: give it with a single bag")
    for option, value in (("--connect-timeout", args.connect_timeout), ("--task-timeout", args.task_timeout)):
        if value is not None and (problem := timeout_problem(option, value)):
            raise FleetError(problem)
    overrides = {} if args.calibration is None else {"calibration.mode": args.calibration}
    if args.plan is not None:  # one plan for every bag: the sections of one well
        overrides["advisor.plan_file"] = args.plan
    for bag in args.bags:
        _check_state(args.calibration_state, _params(params_for_bag(bag, args.params, PARAMS_FILE)),
                     args.calibration_state_mismatch)
    result = run_fleet(args.bags, args.out, params=lambda bag: params_for_bag(bag, args.params, PARAMS_FILE),
                       jobs=args.jobs, dask=args.dask,
                       connect_timeout_s=args.connect_timeout or CONNECT_TIMEOUT_S,
                       task_timeout_s=args.task_timeout or TASK_TIMEOUT_S,
                       overrides=overrides, calibration_state=args.calibration_state)
    for o in result.outcomes:
        for line in o.warnings.splitlines():
            print(printable(line), file=sys.stderr)
        if not o.ok:
            print(f"bha-advisor replay: {printable(o.error or '')}", file=sys.stderr)
    print(finite_json(result.to_json()) if args.json else result.table())
    for o in result.outcomes:  # the params file each bag ran with
        _say(f"params of {Path(o.bag).name}: {o.params_path or 'the built-in defaults (no file)'}",
             file=sys.stderr if args.json else sys.stdout)
    return 1 if result.failed else 0


def _is_fleet(args: argparse.Namespace) -> bool:
    """Several bags, or a worker pool or cluster asked for: the fleet replay."""
    return len(args.bags) > 1 or args.jobs > 1 or args.dask is not None


def _replay(args: argparse.Namespace) -> int:
    from bha_advisor.jobs.replay import replay

    if _is_fleet(args):
        return _replay_fleet(args)
    from bha_advisor.jobs.fleet import params_for_bag

    bag = args.bags[0]
    params = _params(params_for_bag(bag, args.params, PARAMS_FILE))
    if args.calibration is not None:
        params["calibration.mode"] = args.calibration
    if args.plan is not None:
        params["advisor.plan_file"] = args.plan
    _check_state(args.calibration_state, params, args.calibration_state_mismatch)
    result = replay(bag, args.out, params, progress=args.progress, rerun_path=args.rerun,
                    calibration_state=args.calibration_state)
    if args.json:
        print(finite_json(result.to_json()))
    else:
        print(result.table() if args.units == "si" else _scores_in_units(result, args.units))
    from bha_advisor.params.record import describe, params_record

    out = sys.stderr if args.json else sys.stdout
    _say(describe(result.params), file=out)
    if params.get("calibration.mode") == "online":
        _say(f"projected TVD: {params_record(params)['tvd_datum']}", file=out)
    written = f"{args.out}/advisories.mcap, metadata.yaml, summary.json, summary.txt"
    written += f" and {args.rerun}" if args.rerun else ""
    _say(f"wrote {written}", file=out)
    return 0


def _calibrate(args: argparse.Namespace) -> int:
    from bha_advisor.jobs.fleet import params_for_bag
    from bha_advisor.jobs.replay import calibrate
    from bha_advisor.twin.hindcast import table

    path = params_for_bag(args.bag, args.params, PARAMS_FILE)  # the params replay takes for this bag
    result = calibrate(args.bag, args.out, _params(path))
    _say(f"params: {path}")
    c = result.calibration
    _say(f"calibrated over {c['updates']} surveys ({c['outliers']} outliers); state written to {args.out}")
    for name, pv in c["parameters"].items():
        print(f"  {name:<26}{pv['value']:>+10.4f} +/- {pv['sigma']:.4f}")
    print(table(result.hindcast))
    return 0


def _play(args: argparse.Namespace) -> int:
    from bha_advisor.ros.live import play

    n = play(args.bag, rate=args.rate, topics=set(args.topics) if args.topics else None,
             wait_subscribers_s=args.wait_subscribers, progress=False if args.quiet else None)
    _say(f"played {n} messages from {args.bag}")
    return 0


def _record(args: argparse.Namespace) -> int:
    from bha_advisor.ros.live import record

    n = record(args.topics, args.out, duration_s=args.duration, flush_period_s=args.flush_period,
               progress=False if args.quiet else None)
    _say(f"recorded {n} messages into {args.out}")
    return 0


def _recover(args: argparse.Namespace) -> int:
    from bha_advisor.bag.bags import recover

    rep = recover(args.bag, args.out)
    state = "complete" if rep.complete else str(rep.damage)
    _say(f"recovered {rep.messages} messages into {args.out} ({state})")
    return 0


def _add_wits_serve(sub: Any) -> None:
    ws = sub.add_parser("wits-serve", help="serve a bag's inputs as a WITS0 TCP stream (rig simulator)")
    ws.add_argument("bag")
    ws.add_argument("--host", default="127.0.0.1", help="address to bind (default loopback only)")
    ws.add_argument("--port", type=int, default=5000, help="TCP port (0: any free one; default 5000)")
    ws.add_argument("--rate", type=_finite_float, default=1.0, help="time scale (60 = a minute per second)")
    ws.add_argument("--map", default=None, help="WITS mapping YAML (default: the shipped one)")
    ws.add_argument("--params", default=None, help="ROS params file for actuator.force_max_n")
    ws.add_argument("--split", action="store_true", help="fault: send every frame in pieces")
    ws.add_argument("--garbage-every", type=int, default=0, help="fault: garbage before every n-th frame")
    ws.add_argument("--drop-every", type=int, default=0, help="fault: drop the connection every n frames")
    ws.add_argument("--null-every", type=int, default=0, help="fault: a -9999 value in every n-th frame")
    ws.add_argument("--seed", type=int, default=1, help="seed of the injected faults")
    ws.add_argument("--max-clients", type=int, default=None,
                    help="clients served at once (default: wits_serve.MAX_CLIENTS); one more is refused "
                         "with a message")


def _wits_serve(args: argparse.Namespace) -> int:
    from bha_advisor.jobs.wits_serve import run_wits_serve

    return run_wits_serve(args.bag, host=args.host, port=args.port, rate=args.rate, map_file=args.map,
                          params=_params(args.params), split=args.split, garbage_every=args.garbage_every,
                          drop_every=args.drop_every, null_every=args.null_every, seed=args.seed,
                          **({} if args.max_clients is None else {"max_clients": args.max_clients}))


def _add_opcua_serve(sub: Any) -> None:
    os_ = sub.add_parser("opcua-serve", help="serve a bag's inputs as OPC UA variables (rig simulator)")
    os_.add_argument("bag")
    os_.add_argument("--url", default="opc.tcp://127.0.0.1:4840/bha_advisor/rig",
                     help="endpoint to serve (default loopback only)")
    os_.add_argument("--rate", type=_finite_float, default=1.0, help="time scale (60 = a minute per second)")
    os_.add_argument("--map", default=None, help="OPC UA mapping YAML (default: the shipped one)")
    os_.add_argument("--params", default=None, help="ROS params file for actuator.force_max_n")
    os_.add_argument("--nan-every", type=int, default=0, help="fault: a NaN value in every n-th sample")
    os_.add_argument("--bad-type-every", type=int, default=0,
                     help="fault: a string value in every n-th sample")
    os_.add_argument("--bad-status-every", type=int, default=0,
                     help="fault: a value with a bad status in every n-th sample")
    os_.add_argument("--restart-every", type=int, default=0, help="fault: restart the server every n samples")
    os_.add_argument("--remove-node", default="", help="fault: serve no variable for this field")
    os_.add_argument("--seed", type=int, default=1, help="seed of the injected faults")
    os_.add_argument("--certificate", default="", help="server certificate: offer Basic256Sha256 only")
    os_.add_argument("--private-key", default="", help="the server certificate's private key")


def _opcua_serve(args: argparse.Namespace) -> int:
    from bha_advisor.jobs.opcua_serve import run_opcua_serve

    return run_opcua_serve(args.bag, url=args.url, rate=args.rate, map_file=args.map,
                           params=_params(args.params), nan_every=args.nan_every,
                           bad_type_every=args.bad_type_every, bad_status_every=args.bad_status_every,
                           restart_every=args.restart_every,
                           remove_node=args.remove_node, seed=args.seed, certificate=args.certificate,
                           private_key=args.private_key)


FAR_OUTSIDE_FACTOR = 10.0  # a governing number beyond 10x its field range (or below 1/10 of it): no answer


def prediction_status(p: Prediction, model: Any, wob_n: float, units: str) -> tuple[str, str]:
    """The headline of one prediction: status (OK, WARN or ERROR) and what it means, in words.

    ERROR: no tendency can be given (WOB at or below G1, buckling, or a governing number more
    than FAR_OUTSIDE_FACTOR outside its field range). WARN: an answer outside the verified
    range (any other flag). OK: the tendency.
    """
    from bha_advisor.model.validity import FIELD_RANGES, ValidityFlag, out_of_range

    u = unit_system(units)
    d = p.dimensionless
    wob = f"{wob_n * u.force_per_n:.4g} {u.force}"
    if p.flags & ValidityFlag.WOB_AT_OR_BELOW_G1:
        g1 = f"{model.bit.g1_n * u.force_per_n:.4g} {u.force}"
        return "ERROR", (f"WOB {wob} is at or below the bit's threshold G1 = {g1}: the model does not "
                         "apply, no tendency")
    if p.flags & ValidityFlag.BUCKLING:
        return "ERROR", (f"WOB {wob} buckles the assembly (Pi_c = {d.pi_c:.4g} >= pi^2 Upsilon = "
                         f"{math.pi ** 2 * d.upsilon:.4g}): no tendency")
    values = {"pi": d.pi, "pi_c": d.pi_c, "psi": d.psi, "abs_phi": abs(d.phi)}
    outside = [(n, v) for n, v in values.items()
               if not FIELD_RANGES[n].low <= v <= FIELD_RANGES[n].high]
    said = out_of_range(dict(outside))  # the model's reasons for these numbers, said in the headline
    words = ", ".join(said)
    if any(v > FIELD_RANGES[n].high * FAR_OUTSIDE_FACTOR or v < FIELD_RANGES[n].low / FAR_OUTSIDE_FACTOR
           for n, v in outside):
        return "ERROR", f"far outside the verified field range: {words}: no tendency"
    tendency = f"{p.tendency} (region {p.region or 'boundary'}), {_rate(p.build_rate_deg_per_30m, units)}"
    if p.flags:
        worded = ("steering force ", "bit tilt ")  # the model's reasons said in words above
        problems = ([f"outside the verified field range: {words}"] if words else [])
        if p.flags & ValidityFlag.FORCE_BEYOND_LIMIT:
            limit = _force(model.force_max_n, units).lstrip("+")
            problems.append(f"RSS force beyond the actuator's limit {limit}")
        if p.flags & ValidityFlag.LARGE_BIT_ANGLE:
            tilt = degrees(p.bit_tilt_magnitude_rad)
            problems.append(f"bit tilt {tilt:.3g} deg beyond the small-angle model")
        problems += [r for r in p.reasons if r not in said and not r.startswith(worded)]
        return "WARN", f"{tendency}; " + "; ".join(problems)
    return "OK", tendency


def _predict(args: argparse.Namespace) -> int:
    cfg = _config(args.config)
    model = cfg.build_model(args.formulation, args.upper)
    toolface = math.nan if args.toolface_deg is None else args.toolface_deg * RAD_PER_DEG
    wob_n = _force_n(args, "wob")
    units = _units_of(args, ("wob", "rss-force"))
    p = model.predict(wob_n, _force_n(args, "rss-force"), _inclination_rad(args.inclination_deg), toolface)
    status, headline = prediction_status(p, model, wob_n, units)
    if args.json:
        print(finite_json({"status": status, "headline": headline, **prediction_to_dict(p)}))
        return 0
    u = unit_system(units)
    per_force = 1.0 / u.steer_force_per_n  # N per printed force unit
    per_wob = 1.0 / u.force_per_n
    rows_3d = [] if math.isnan(toolface) else [
        ("model", p.model_label),
        ("turn rate", _rate(p.turn_rate_deg_per_30m, units) + "  (> 0 right)"),
        ("total DLS", _rate(p.dls_deg_per_30m, units).lstrip("+")),
        ("build / right curvature", f"{_curvature(p.build_curvature_per_m, units)} / "
                                    f"{_curvature(p.right_curvature_per_m, units)}"),
        ("curvature toolface", f"{degrees(p.curvature_toolface_rad):+.2f} deg"),
        ("bit tilt magnitude", f"{degrees(p.bit_tilt_magnitude_rad):.4f} deg"),
    ]
    print(f"{status}: {headline}")
    line = point_advice(model, cfg.settings, wob_n, _force_n(args, "rss-force"), toolface,
                        _inclination_rad(args.inclination_deg))
    print(f"advice: {line}")
    tendency = f"{p.tendency} (region {p.region or 'boundary'})" if status != "ERROR" else \
        "none: the model does not apply here (see the first line)"
    _print_table(_with_units_row([
        ("config", cfg.source),
        ("formulation / upper", f"{p.formulation} / {p.upper}"),
        ("tendency (region)", tendency),
        ("build rate", _rate(p.build_rate_deg_per_30m, units)),
        ("curvature", _curvature(p.curvature_per_m, units)),
        ("bit tilt", f"{degrees(p.bit_tilt_rad):+.4f} deg"),
        ("penetration inclination", f"{degrees(p.penetration_inclination_rad):+.4f} deg"),
        ("overgauge", f"{p.overgauge:.4e}"),
        ("dK/dF", f"{_curvature(p.curvature_per_newton_force * per_force, units)} per {u.steer_force}"),
        ("dK/dW", f"{_curvature(p.curvature_per_newton_wob * per_wob, units)} per {u.force}"),
        ("validity", ", ".join(p.reasons) or "ok"),
        *rows_3d,
    ], units))
    return 0


def _curvature(curvature_per_m: float, units: str) -> str:
    u = unit_system(units)
    return f"{curvature_in(curvature_per_m, u):+.4f} {u.rate}"


def _with_units_row(rows: list[tuple[str, str]], units: str) -> list[tuple[str, str]]:
    """The table rows, with a last row naming the units when they are not SI."""
    if units == "si":
        return rows
    u = unit_system(units)
    return [*rows, ("units", f"{u.name}: {u.depth}, {u.force}, {u.rate}")]


def _steer(args: argparse.Namespace) -> int:
    cfg = _config(args.config)
    model = cfg.build_model(args.formulation, args.upper)
    turn = _rate_deg_per_30m(args, "target-turn")
    wob_n = _force_n(args, "wob")
    units = _units_of(args, ("wob", "target-dls", "target-turn"))
    inclination_rad = _inclination_rad(args.inclination_deg)
    s = model.steer(wob_n, inclination_rad, _rate_deg_per_30m(args, "target-dls"), turn)
    build_force_n = s.build_force_n if math.isfinite(s.build_force_n) else s.force_n
    at = model.predict(wob_n, build_force_n, inclination_rad)  # the operating point of the command
    status, headline = prediction_status(at, model, wob_n, units)
    if s.clamped:
        status = "WARN" if status == "OK" else status
        headline += "; the target needs more force than the actuator's limit (clamped)"
    if args.json:
        print(finite_json({"status": status, "headline": headline, **steering_to_dict(s)}))
        return 0
    rows_3d = [] if math.isnan(turn) else [
        ("model", s.model_label),
        ("command toolface", f"{degrees(s.toolface_rad):+.2f} deg  (build / right force "
                             f"{_force(s.build_force_n, units)} / {_force(s.right_force_n, units)})"),
        ("target / achieved turn",
         f"{_rate(s.target_turn_deg_per_30m, units)} / {_rate(s.achieved_turn_deg_per_30m, units)}"),
    ]
    print(f"{status}: {headline}")
    target = replace(cfg.settings, target_build_rate_deg_per_30m=s.target_dls_deg_per_30m)
    print(f"advice: {point_advice(model, target, wob_n, 0.0, math.nan, inclination_rad)}")
    _print_table(_with_units_row([
        ("config", cfg.source),
        ("command force", _force(s.force_n, units) + ("  (clamped)" if s.clamped else "")),
        ("target / achieved", f"{_rate(s.target_dls_deg_per_30m, units)} / "
                              f"{_rate(s.achieved_dls_deg_per_30m, units)}"),
        ("achievable range", f"[{_rate(s.achievable_min_deg_per_30m, units)}, "
                             f"{_rate(s.achievable_max_deg_per_30m, units)}]"),
        ("validity", ", ".join(s.reasons) or "ok"),
        *rows_3d,
    ], units))
    return 0


# -- what each command reads and writes: no output may be one of the inputs -------------------

Files = tuple[list[str | Path], list[str | Path]]  # (inputs, outputs) of one command


def _in_folder(folder: str | Path, names: Iterable[str]) -> list[str | Path]:
    """An output folder and the files written in it: each one may not be an input."""
    d = Path(folder)
    return [d, *(d / n for n in names)]


def _replay_files(args: argparse.Namespace) -> Files:
    from bha_advisor.jobs.fleet import FLEET_JSON, FLEET_TEXT, params_for_bag, plan
    from bha_advisor.jobs.replay import OUTPUT_NAMES

    inputs: list[str | Path] = [*args.bags, *(params_for_bag(b, args.params, PARAMS_FILE) for b in args.bags)]
    if args.calibration_state is not None:
        inputs.append(args.calibration_state)
    if not _is_fleet(args):
        return inputs, [*_in_folder(args.out, OUTPUT_NAMES), *([args.rerun] if args.rerun else [])]
    outputs = _in_folder(args.out, (FLEET_JSON, FLEET_TEXT))
    for job in plan(args.bags, args.out, lambda _bag: None):
        if job.duplicate_of is None:
            outputs += _in_folder(job.out_dir, OUTPUT_NAMES)
    return inputs, outputs


def _report_files(args: argparse.Namespace) -> Files:
    from bha_advisor.view.report import ADVISORIES_NAME, REPORT_NAME, SUMMARY_NAME

    src = Path(args.replay_dir)
    out = Path(args.out) if args.out is not None else src / "report"
    images: list[str] = []
    with contextlib.suppress(OSError):  # the report's images are PNGs in its folder
        images = [e.name for e in os.scandir(out) if e.name.endswith(".png")]
    plan = [Path(args.plan)] if args.plan else []
    return [src / ADVISORIES_NAME, src / SUMMARY_NAME, *plan], _in_folder(out, [REPORT_NAME, *images])


def _bag_params(bag: str, explicit: str | None) -> str:
    from bha_advisor.jobs.fleet import params_for_bag

    return params_for_bag(bag, explicit, PARAMS_FILE)


def _given(*paths: str | None) -> list[str | Path]:
    return [p for p in paths if p is not None]


def _writes_nothing(_args: argparse.Namespace) -> Files:
    return [], []


COMMAND_FILES: dict[str, Callable[[argparse.Namespace], Files]] = {
    "predict": _writes_nothing,
    "steer": _writes_nothing,
    "case-study": lambda a: ([a.config], _given(a.out)),
    "simulate": lambda a: ([a.params or PARAMS_FILE], _given(a.out, a.truth)),
    "replay": _replay_files,
    "calibrate": lambda a: ([a.bag, _bag_params(a.bag, a.params)], [a.out]),
    "play": _writes_nothing,
    "record": lambda a: ([], [a.out]),
    "recover": lambda a: ([a.bag], [a.out]),
    "import": lambda a: (_given(a.surveys, a.log, a.log_map, a.params, a.steering), [a.out]),
    "steering-response": lambda a: (_given(a.bag, a.params), []),
    "report": _report_files,
    "figures": lambda a: ([], [a.out]),
    "wits-serve": _writes_nothing,
    "opcua-serve": _writes_nothing,
}


def refuse_overwriting_inputs(args: argparse.Namespace) -> None:
    """Raise :class:`~bha_advisor.io.atomic.OutputError` if the command would write over one of
    its inputs (or write two outputs to one file), whatever the spelling of the paths."""
    inputs, outputs = COMMAND_FILES[args.command](args)
    refuse_same_file(inputs, *outputs)


# -- argument fixes and the top-level error wrapper ---------------------------------------------

def _join_negative_values(argv: Sequence[str]) -> list[str]:
    """``--opt -1e-1`` as ``--opt=-1e-1``: argparse takes a token like ``-1e-1`` for an option.

    Only a token that parses as a number and follows a ``--long`` option without ``=`` is
    joined; no positional argument of this CLI is a negative number.
    """
    out: list[str] = []
    k = 0
    while k < len(argv):
        tok = argv[k]
        nxt = argv[k + 1] if k + 1 < len(argv) else None
        if (tok.startswith("--") and "=" not in tok and tok != "--" and nxt is not None
                and nxt.startswith("-") and _is_number(nxt)):
            out.append(f"{tok}={nxt}")
            k += 2
            continue
        out.append(tok)
        k += 1
    return out


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


JSON_NULL_REASONS_MAX = 20  # reasons listed for non-finite values printed as null


def finite_json(obj: Any) -> str:
    """JSON text with every NaN or infinity as ``null``, each named in ``reasons``.

    Strict JSON has no NaN or Infinity; a consumer must not receive them. The reasons list
    (top level; created if absent) says which field was not finite and what it was.
    """
    notes: list[str] = []

    def walk(v: Any, path: str) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            notes.append(f"{path} = {v} is not finite: printed as null")
            return None
        if isinstance(v, dict):
            return {k: walk(x, f"{path}.{k}" if path else str(k)) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [walk(x, f"{path}[{i}]") for i, x in enumerate(v)]
        return v

    clean = walk(obj, "")
    if notes and isinstance(clean, dict):
        reasons = clean.get("reasons")
        if not isinstance(reasons, list):
            reasons = clean["reasons"] = []
        reasons.extend(notes[:JSON_NULL_REASONS_MAX])
        if len(notes) > JSON_NULL_REASONS_MAX:
            reasons.append(f"{len(notes) - JSON_NULL_REASONS_MAX} more non-finite values printed as null")
    return json.dumps(clean, allow_nan=False)


ERROR_MAX_CHARS = 300  # an error line is cut here: a crafted input cannot flood the terminal


def _one_line(text: str) -> str:
    line = printable(" ".join(text.split()))  # one line, no terminal escapes from a crafted name
    return line if len(line) <= ERROR_MAX_CHARS else line[:ERROR_MAX_CHARS] + "..."


def _say(text: str, file: TextIO | None = None) -> None:
    """A status line naming the user's paths: printed, never interpreted (:func:`printable`)."""
    print(printable(text), file=file if file is not None else sys.stdout)


def _fail(message: str, status: int = EXIT_USAGE) -> int:
    print(f"bha-advisor: error: {_one_line(message)}", file=sys.stderr)
    return status


def _silence_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null so the exit flush cannot fail again."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


HANDLERS: dict[str, Callable[[argparse.Namespace], int]] = {
    "predict": _predict, "steer": _steer, "case-study": _case_study, "simulate": _simulate,
    "replay": _replay, "play": _play, "record": _record, "recover": _recover, "import": _import,
    "steering-response": _steering_response, "wits-serve": _wits_serve, "opcua-serve": _opcua_serve,
    **VIEW_HANDLERS, "calibrate": _calibrate}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``bha-advisor`` console script.

    Every failure is one line on stderr and exit status 2 (130 on Ctrl-C): bad input,
    unreadable or unwritable files, a closed output pipe. No traceback.
    """
    raw = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(_join_negative_values(raw))
    try:
        refuse_overwriting_inputs(args)
        status = HANDLERS[args.command](args)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return status
    except BhaAdvisorError as exc:
        return _fail(str(exc))
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        _silence_stdout()
        return _fail("output pipe closed (broken pipe)")
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        return _fail(f"{where}{exc.strerror or exc}")
    except UnicodeDecodeError as exc:
        return _fail(f"input is not valid {exc.encoding} text (byte offset {exc.start}: {exc.reason})")
    except (OverflowError, RecursionError, MemoryError) as exc:
        return _fail(f"input too large or too deeply nested: {type(exc).__name__}: {exc}")
    except Exception as exc:  # the last line of defence: one line, never a traceback
        return _fail(f"unexpected {type(exc).__name__}: {exc}")


if __name__ == "__main__":
    sys.exit(main())
