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
from dataclasses import asdict
from pathlib import Path
from typing import Any, TextIO

from bha_advisor.errors import BhaAdvisorError, InvalidInputError
from bha_advisor.io.atomic import refuse_same_file, write_text
from bha_advisor.model.coefficients import FORMULATIONS, UPPER_CONDITIONS
from bha_advisor.model.dimensional import Prediction, SteeringAdvice
from bha_advisor.params.config import CASE_STUDY_CONFIG, load_config
from bha_advisor.text import printable
from bha_advisor.units import DEG_PER_RAD, N_PER_KN, N_PER_TONNE_FORCE, RAD_PER_DEG, UNIT_SYSTEMS, unit_system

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
    p.add_argument("--wob-kn", type=_finite_float, required=True, help="weight on bit (kN)")
    p.add_argument("--inclination-deg", type=_finite_float, required=True,
                   help="BHA chord inclination from vertical (deg)")
    p.add_argument("--formulation", choices=FORMULATIONS, default=None,
                   help="override the config's formulation (default consistent)")
    p.add_argument("--upper", choices=UPPER_CONDITIONS, default=None,
                   help="override the upper-stabilizer condition (default blocked)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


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
    for name in ("play", "record"):
        sub.choices[name].add_argument("--quiet", action="store_true",
                                       help="no progress line (default: shown on a terminal)")
    for name in ("predict", "steer", "replay"):
        sub.choices[name].add_argument("--units", choices=UNIT_SYSTEMS, default="si",
                                       help="printed units: si (kN, deg/30 m) or field (klbf, deg/100 ft)")
    fg = sub.add_parser("figures", help="the thesis's Part III/IV figures reproduced (PNG + JSON)")
    fg.add_argument("--out", required=True, help="output folder")
    fg.add_argument("--only", nargs="+", default=None, help="only these figure numbers (e.g. 19 32 F.1)")


def _report(args: argparse.Namespace) -> int:
    from bha_advisor.view.report import build_report

    res = build_report(args.replay_dir, args.out, args.units)
    for m in res.missing:
        print(f"bha-advisor report: not in the report: {m}", file=sys.stderr)
    _say(f"wrote {res.html_path} ({len(res.images)} images beside it, units {args.units})")
    return 0


def _figures(args: argparse.Namespace) -> int:
    from bha_advisor.view.figures import NOT_DONE, write_figures

    try:
        written = write_figures(args.out, args.only)
    except ValueError as exc:
        print(f"bha-advisor: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    for f in written:
        _say(f"wrote {f.png} and {f.data.name}")
    if not args.only and NOT_DONE:
        print(f"not reproduced: Fig. {', '.join(NOT_DONE)} (see bha_advisor/view/figures.py)")
    return 0


VIEW_HANDLERS = {"report": _report, "figures": _figures}


def _in_units(rows: list[tuple[str, str]], units: str, overrides: dict[str, str]) -> list[tuple[str, str]]:
    """The table rows with the rate and force rows restated in ``units`` (si: unchanged)."""
    if units == "si":
        return rows
    u = unit_system(units)
    out = [(k, overrides.get(k, v)) for k, v in rows]
    return [*out, ("units", f"{u.name}: {u.depth}, {u.force}, {u.rate}")]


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
    pr.add_argument("--rss-force-kn", type=_finite_float, required=True,
                    help="RSS actuator force (kN), > 0 toward the low side (builds)")
    pr.add_argument("--toolface-deg", type=_finite_float, default=None,
                    help="steering toolface (deg; 0 high side, 90 right): 3D toolface "
                         "superposition (default: planar, the force in the build plane)")
    st = sub.add_parser("steer", help="force that reaches a target build rate")
    _add_common(st)
    st.add_argument("--target-dls-deg-per-30m", type=_finite_float, required=True,
                    help="target signed build rate (deg/30 m; < 0 drops)")
    st.add_argument("--target-turn-deg-per-30m", type=_finite_float, default=None,
                    help="target turn rate (deg/30 m; > 0 right): the 3D inverse gives force "
                         "and toolface (default: planar, signed force)")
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
    _add_engine(rp)
    cb = sub.add_parser("calibrate", help="batch-fit the calibration over a bag; write the state")
    cb.add_argument("bag")
    cb.add_argument("--params", default=None, help="ROS params file (default: the shipped one)")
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
    _add_wits_serve(sub)
    _add_opcua_serve(sub)
    return parser


CASE_STUDY_WOB_TONNES = (13.5, 15.0, 17.5, 18.0)  # t (tonne-force), docs/model.md §5
CASE_STUDY_FORCE_KN = (0.0, 2.5, 5.0, 7.5)  # kN
CASE_STUDY_INCLINATION_RAD = math.pi / 8  # theta_m of the case study


def _case_study(args: argparse.Namespace) -> int:
    cfg = load_config(args.config)
    result: dict[str, Any] = {"config": cfg.source, "inclination_rad": CASE_STUDY_INCLINATION_RAD,
                              "force_kn": list(CASE_STUDY_FORCE_KN), "tables": {}}
    for formulation in FORMULATIONS[::-1]:  # thesis first, as printed in docs/model.md §5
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
    print("The thesis's '~7.5 deg/100 ft' does not follow from its equations (docs/model.md §5);"
          " calibration against surveys closes the model-field gap.")
    if args.out:
        write_text(args.out, json.dumps(result, indent=2))
        _say(f"wrote {args.out}")
    return 0


def _params(path: str | None) -> dict[str, Any]:
    from bha_advisor.params.table import params_from_yaml

    return params_from_yaml(path or PARAMS_FILE)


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


def _add_engine(p: argparse.ArgumentParser) -> None:
    """The replay engine option (bha_advisor.jobs.batch or the per-message jobs.replay)."""
    p.add_argument("--engine", choices=("batch", "message"), default=None,
                   help="batch: the bag as columns through the batch advisor; message: every sample "
                        "through the per-message advisor, as the node. The same outputs byte for byte; "
                        "--rerun always uses the message engine (default: batch)")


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
    result = run_fleet(args.bags, args.out, params=lambda bag: params_for_bag(bag, args.params, PARAMS_FILE),
                       jobs=args.jobs, dask=args.dask,
                       connect_timeout_s=args.connect_timeout or CONNECT_TIMEOUT_S,
                       task_timeout_s=args.task_timeout or TASK_TIMEOUT_S,
                       overrides=overrides, calibration_state=args.calibration_state,
                       replay_engine=args.engine)
    for o in result.outcomes:
        for line in o.warnings.splitlines():
            print(printable(line), file=sys.stderr)
        if not o.ok:
            print(f"bha-advisor replay: {printable(o.error or '')}", file=sys.stderr)
    print(finite_json(result.to_json()) if args.json else result.table())
    return 1 if result.failed else 0


def _is_fleet(args: argparse.Namespace) -> bool:
    """Several bags, or a worker pool or cluster asked for: the fleet replay."""
    return len(args.bags) > 1 or args.jobs > 1 or args.dask is not None


def _replay(args: argparse.Namespace) -> int:
    from bha_advisor.jobs.replay import DEFAULT_ENGINE, replay

    if _is_fleet(args):
        return _replay_fleet(args)
    from bha_advisor.jobs.fleet import params_for_bag

    bag = args.bags[0]
    params = _params(params_for_bag(bag, args.params, PARAMS_FILE))
    if args.calibration is not None:
        params["calibration.mode"] = args.calibration
    result = replay(bag, args.out, params, progress=args.progress, rerun_path=args.rerun,
                    calibration_state=args.calibration_state,
                    engine=args.engine or DEFAULT_ENGINE)
    if args.json:
        print(finite_json(result.to_json()))
    else:
        print(result.table() if args.units == "si" else _scores_in_units(result, args.units))
    written = f"{args.out}/advisories.mcap, metadata.yaml, summary.json, summary.txt"
    written += f" and {args.rerun}" if args.rerun else ""
    _say(f"wrote {written}", file=sys.stderr if args.json else sys.stdout)
    return 0


def _calibrate(args: argparse.Namespace) -> int:
    from bha_advisor.jobs.replay import calibrate
    from bha_advisor.twin.hindcast import table

    result = calibrate(args.bag, args.out, _params(args.params))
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


def _predict(args: argparse.Namespace) -> int:
    cfg = load_config(args.config)
    model = cfg.build_model(args.formulation, args.upper)
    toolface = math.nan if args.toolface_deg is None else args.toolface_deg * RAD_PER_DEG
    p = model.predict(args.wob_kn * N_PER_KN, args.rss_force_kn * N_PER_KN,
                      _inclination_rad(args.inclination_deg), toolface)
    if args.json:
        print(finite_json(prediction_to_dict(p)))
        return 0
    rows_3d = [] if math.isnan(toolface) else [
        ("model", p.model_label),
        ("turn rate", f"{p.turn_rate_deg_per_30m:+.4f} deg/30 m  "
                      f"{p.turn_rate_deg_per_100ft:+.4f} deg/100 ft  (> 0 right)"),
        ("total DLS", f"{p.dls_deg_per_30m:.4f} deg/30 m  {p.dls_deg_per_100ft:.4f} deg/100 ft"),
        ("build / right curvature", f"{p.build_curvature_per_m:+.4e} / "
                                    f"{p.right_curvature_per_m:+.4e} 1/m"),
        ("curvature toolface", f"{p.curvature_toolface_rad * DEG_PER_RAD:+.2f} deg"),
        ("bit tilt magnitude", f"{p.bit_tilt_magnitude_rad:.4e} rad"),
    ]
    u = unit_system(args.units)
    per_force = 1.0 / u.steer_force_per_n  # N per printed force unit
    _print_table(_in_units([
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
        *rows_3d,
    ], args.units, {
        "build rate": _rate(p.build_rate_deg_per_30m, args.units),
        "turn rate": _rate(p.turn_rate_deg_per_30m, args.units) + "  (> 0 right)",
        "total DLS": _rate(p.dls_deg_per_30m, args.units).lstrip("+"),
        "dK/dF": f"{p.curvature_per_newton_force * per_force:+.4e} 1/m per {u.steer_force}",
        "dK/dW": f"{p.curvature_per_newton_wob * per_force:+.4e} 1/m per {u.force}",
    }))
    return 0


def _steer(args: argparse.Namespace) -> int:
    cfg = load_config(args.config)
    model = cfg.build_model(args.formulation, args.upper)
    turn = math.nan if args.target_turn_deg_per_30m is None else args.target_turn_deg_per_30m
    s = model.steer(args.wob_kn * N_PER_KN, _inclination_rad(args.inclination_deg),
                    args.target_dls_deg_per_30m, turn)
    if args.json:
        print(finite_json(steering_to_dict(s)))
        return 0
    rows_3d = [] if math.isnan(turn) else [
        ("model", s.model_label),
        ("command toolface", f"{s.toolface_rad * DEG_PER_RAD:+.2f} deg  (build / right force "
                             f"{s.build_force_n / N_PER_KN:+.3f} / {s.right_force_n / N_PER_KN:+.3f} kN)"),
        ("target / achieved turn",
         f"{s.target_turn_deg_per_30m:+.4f} / {s.achieved_turn_deg_per_30m:+.4f} deg/30 m"),
    ]
    _print_table(_in_units([
        ("config", cfg.source),
        ("command force", f"{s.force_n / N_PER_KN:+.3f} kN" + ("  (clamped)" if s.clamped else "")),
        ("target / achieved",
         f"{s.target_dls_deg_per_30m:+.4f} / {s.achieved_dls_deg_per_30m:+.4f} deg/30 m"),
        ("achievable range", f"[{s.achievable_min_deg_per_30m:+.4f}, "
                             f"{s.achievable_max_deg_per_30m:+.4f}] deg/30 m"),
        ("validity", ", ".join(s.reasons) or "ok"),
        *rows_3d,
    ], args.units, {
        "command force": _force(s.force_n, args.units) + ("  (clamped)" if s.clamped else ""),
        "target / achieved": f"{_rate(s.target_dls_deg_per_30m, args.units)} / "
                             f"{_rate(s.achieved_dls_deg_per_30m, args.units)}",
        "achievable range": f"[{_rate(s.achievable_min_deg_per_30m, args.units)}, "
                            f"{_rate(s.achievable_max_deg_per_30m, args.units)}]",
        "target / achieved turn": f"{_rate(s.target_turn_deg_per_30m, args.units)} / "
                                  f"{_rate(s.achieved_turn_deg_per_30m, args.units)}",
    }))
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
    return [src / ADVISORIES_NAME, src / SUMMARY_NAME], _in_folder(out, [REPORT_NAME, *images])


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
    "calibrate": lambda a: ([a.bag, a.params or PARAMS_FILE], [a.out]),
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
