"""Regenerate the bundled bags in bags/ (deterministic) and the golden advisories.

Usage: .venv/bin/python tools/make_bags.py [--golden | --golden-only]

- bags/synthetic.mcap: `bha-advisor simulate` with the shipped case-study params, and
  bags/synthetic_params.yaml, its own params: the shipped file with the rating of the truth's
  tool (`twin.simulate.truth_rated_dls_deg_per_30m`, from the same physics).
- bags/volve_f9a_12in.mcap, bags/volve_f9a_8in.mcap: `bha-advisor import` of the raw WITSML
  1.4.1 trajectory and the USROP depth log from ../shared/data/real with the log map
  bags/volve_usrop_map.yaml (split at the 12 1/4 -> 8 1/2 in bit change at 883 m MD).
- bags/volve_f9a_12in_rt.mcap, bags/volve_f9a_8in_rt.mcap: `bha-advisor import` of the same
  trajectory and the real-time WITSML 1.4.1 depth logs of the two sections (with the MWD
  continuous inclination and azimuth) with the log map bags/volve_f9a_rt_map.yaml.
- bags/damaged.mcap: the synthetic bag rewritten in small uncompressed chunks, 64 bytes
  flipped inside the chunk that ends past 70 % of the file, and the file truncated at 90 %.
- with --golden: tests/golden/synthetic_advisories.json.gz (every field of every advisory)
  from an offline replay; --golden-only writes just that, from the bags as they are.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
# ../shared/data/real beside the checkout (a worktree may sit one folder deeper)
REAL = next((p / "shared" / "data" / "real" for p in REPO.parents
             if (p / "shared" / "data" / "real").is_dir()), REPO.parent / "shared" / "data" / "real")
CLI = Path(sys.executable).with_name("bha-advisor")
VOLVE_SPLIT_MD_M = 883.0  # m: the bit changes from 12 1/4 in to 8 1/2 in here
VOLVE_12IN_FROM_MD_M = 491.0  # m: where the USROP log (and volve_f9a_12in.mcap) starts; the real-time
#   log above it holds drilling out and a negative surface WOB (1,243 rows of 300-489 m)
VOLVE_8IN_RT_FROM_MD_M = 900.0  # m: the 8 1/2 in real-time log has no WOB or ROP above 900.07 m
CORRUPT_AT = 0.70  # fraction of the file where one chunk is corrupted
TRUNCATE_AT = 0.90  # fraction of the file kept


SYNTHETIC_PARAMS_HEADER = """\
# The synthetic truth bag synthetic.mcap: written by tools/make_bags.py (do not edit). The
# case-study assembly the truth drilled with (bha_advisor/config/advisor_params.yaml, every
# value as there) and the rating its tool has: the truth's steering gain ({gain:g}) times the
# model's curvature at full force for this assembly at 100 kN WOB, horizontal
# (bha_advisor.twin.simulate.truth_rated_dls_deg_per_30m): {rated:.4f} deg/30 m at 100 %, where
# the package's default is a real point-the-bit tool's {default:g} deg/30 m.
"""
RATED_LINE = re.compile(r"^(\s*rated_dls_deg_per_30m:\s*)(\S+)(.*)$", re.MULTILINE)


def write_synthetic_params(dst: Path) -> float:
    """bags/synthetic_params.yaml: the shipped params with the synthetic truth's rating; returns it."""
    from bha_advisor.params.config import CASE_STUDY_CONFIG
    from bha_advisor.params.table import build_from_params, params_from_yaml
    from bha_advisor.twin.simulate import SimulationSpec, truth_rated_dls_deg_per_30m

    shipped = CASE_STUDY_CONFIG.read_text(encoding="utf-8")
    model, _ = build_from_params(params_from_yaml(CASE_STUDY_CONFIG))
    spec = SimulationSpec()
    rated = truth_rated_dls_deg_per_30m(model, spec)
    default = float(params_from_yaml(CASE_STUDY_CONFIG)["actuator.rated_dls_deg_per_30m"])
    body = shipped[shipped.index("bha_advisor:"):]
    body, n = RATED_LINE.subn(
        lambda m: f"{m.group(1)}{rated!r}   # the truth's tool (see the top of this file)", body)
    if n != 1:
        raise SystemExit(f"{CASE_STUDY_CONFIG}: expected one rated_dls_deg_per_30m line, found {n}")
    dst.write_text(SYNTHETIC_PARAMS_HEADER.format(gain=spec.steering_gain, rated=rated, default=default)
                   + body, encoding="utf-8")
    return rated


def run(*args: str) -> None:
    subprocess.run([str(CLI), *args], check=True)


def make_damaged(src: Path, dst: Path) -> None:
    from bha_advisor.bag.bags import BagWriter, read_all
    from bha_advisor.bag.mcap_format import Chunk, top_records

    msgs, _ = read_all(src)
    with tempfile.TemporaryDirectory() as tmp:
        small = Path(tmp) / "small.mcap"
        with BagWriter(small, chunk_bytes=16 * 1024, compression="none") as w:
            for m in msgs:
                w.write_raw(m.topic, m.type_name, m.data, m.log_time_ns, m.publish_time_ns, m.schema,
                            m.channel_metadata)
        data = bytearray(small.read_bytes())
        chunk_ends = [end for _, end, rec in top_records(data) if isinstance(rec, Chunk)]
    end = next(e for e in chunk_ends if e >= CORRUPT_AT * len(data))
    for k in range(end - 264, end - 200):  # flip message bytes inside that chunk: its CRC fails
        data[k] ^= 0xFF
    dst.write_bytes(bytes(data[: int(len(data) * TRUNCATE_AT)]))


def write_golden_advisories() -> None:
    """tests/golden/synthetic_advisories.json.gz: every field of every advisory of the replay."""
    sys.path.insert(0, str(REPO / "tests"))
    from golden_rows import advisory_row, write_golden

    from bha_advisor.bag.bags import read_all
    from bha_advisor.jobs.replay import replay
    from bha_advisor.params.table import params_from_yaml

    params = {**params_from_yaml(REPO / "bha_advisor" / "config" / "advisor_params.yaml"),
              "calibration.mode": "off"}  # the golden file holds the physics-only advisories
    with tempfile.TemporaryDirectory() as tmp:
        replay(BAGS / "synthetic.mcap", tmp, params, progress=False)
        msgs, _ = read_all(Path(tmp) / "advisories.mcap")
        write_golden([advisory_row(m.log_time_ns, m.decode()) for m in msgs])


def main() -> int:
    if "--golden-only" in sys.argv:  # the bags as they are; only the golden advisories
        write_golden_advisories()
        return 0
    BAGS.mkdir(exist_ok=True)
    run("simulate", "--out", str(BAGS / "synthetic.mcap"))
    write_synthetic_params(BAGS / "synthetic_params.yaml")
    log = REAL / "volve-usrop" / "USROP_A_0_F-9A_depth.csv"
    surveys = REAL / "volve-f0nzie" / "F-9A_trajectory_witsml141.xml"
    volve = ["import", "--surveys", str(surveys), "--log", str(log),
             "--log-map", str(BAGS / "volve_usrop_map.yaml")]
    run(*volve, "--md-to", str(VOLVE_SPLIT_MD_M), "--out", str(BAGS / "volve_f9a_12in.mcap"))
    run(*volve, "--md-from", str(VOLVE_SPLIT_MD_M), "--out", str(BAGS / "volve_f9a_8in.mcap"))
    rt = REAL / "volve-f9a-realtime"
    rt_map = ["--log-map", str(BAGS / "volve_f9a_rt_map.yaml")]
    run("import", "--surveys", str(surveys), "--log", str(rt / "F-9A_12.25in_depth_log_witsml141.xml"),
        *rt_map, "--md-from", str(VOLVE_12IN_FROM_MD_M), "--md-to", str(VOLVE_SPLIT_MD_M),
        "--out", str(BAGS / "volve_f9a_12in_rt.mcap"))
    run("import", "--surveys", str(surveys), "--log", str(rt / "F-9A_8.5in_depth_log_witsml141.xml"),
        *rt_map, "--md-from", str(VOLVE_8IN_RT_FROM_MD_M), "--out", str(BAGS / "volve_f9a_8in_rt.mcap"))
    make_damaged(BAGS / "synthetic.mcap", BAGS / "damaged.mcap")
    if "--golden" in sys.argv:
        write_golden_advisories()
    return 0


if __name__ == "__main__":
    sys.exit(main())
