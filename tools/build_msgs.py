"""Build msg_defs/bha_advisor_msgs with rosidl from the PyPI wheels into this venv.

Usage: .venv/bin/python tools/build_msgs.py

Steps (see ../shared/TOOLCHAIN.md):
1. The CMake exports of the ROS wheels point at the wheel builder's interpreter
   (/opt/python/cp311-cp311/...). Rewrite those paths to this venv's Python include folder
   and numpy's include folder.
2. Configure, build and install the interface package into the venv prefix with cmake,
   with AMENT_PREFIX_PATH set to the venv.
3. Import the generated classes to prove the build.
"""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy

REPO = Path(__file__).resolve().parents[1]
PKG = REPO / "msg_defs" / "bha_advisor_msgs"
BUILD = REPO / "build" / "msgs"
WHEEL_PYTHON_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
WHEEL_NUMPY_INCLUDE = "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"


def rewrite_wheel_paths(prefix: Path) -> int:
    """Point the wheels' exported CMake paths at this interpreter. Returns files changed."""
    replacements = {
        WHEEL_NUMPY_INCLUDE: numpy.get_include(),
        WHEEL_PYTHON_INCLUDE: sysconfig.get_paths()["include"],
    }
    changed = 0
    for path in (prefix / "share").glob("*/cmake/*.cmake"):
        text = path.read_text(encoding="utf-8", errors="surrogateescape")
        new = text
        for old, repl in replacements.items():
            new = new.replace(old, repl)
        if new != text:
            path.write_text(new, encoding="utf-8", errors="surrogateescape")
            changed += 1
    leftover = [p for p in (prefix / "share").glob("*/cmake/*.cmake")
                if "/opt/python/cp311-cp311" in p.read_text(encoding="utf-8", errors="surrogateescape")]
    if leftover:
        raise SystemExit(f"build_msgs: unexpected wheel paths remain in {leftover[0]}")
    return changed


def main() -> int:
    prefix = Path(sys.prefix)
    changed = rewrite_wheel_paths(prefix)
    env = dict(os.environ, AMENT_PREFIX_PATH=str(prefix))
    env["PATH"] = f"{prefix / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    BUILD.mkdir(parents=True, exist_ok=True)
    configure = ["cmake", "-S", str(PKG), "-B", str(BUILD), f"-DCMAKE_PREFIX_PATH={prefix}",
                 f"-DCMAKE_INSTALL_PREFIX={prefix}", f"-DPython3_EXECUTABLE={prefix / 'bin' / 'python3'}",
                 "-DBUILD_TESTING=OFF"]
    for cmd in (configure, ["cmake", "--build", str(BUILD), "-j2"], ["cmake", "--install", str(BUILD)]):
        res = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
        if res.returncode != 0:
            sys.stderr.write(res.stdout[-4000:] + res.stderr[-4000:])
            raise SystemExit(f"build_msgs: '{' '.join(cmd[:2])}' failed with exit {res.returncode}")
    check = subprocess.run([str(prefix / "bin" / "python"), "-c",
                            "from bha_advisor_msgs.msg import Advisory, ContinuousInclination, "
                            "SteeringCommand, SurveyStation, WeightOnBit; print(Advisory.__name__)"],
                           capture_output=True, text=True, check=False)
    if check.returncode != 0:
        raise SystemExit(f"build_msgs: generated messages do not import: {check.stderr.strip()}")
    print(f"build_msgs: built bha_advisor_msgs into {prefix} ({changed} cmake files rewritten)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
