"""Physical limits of a well: what depth a sample may plausibly report (SI: metres, seconds).

A depth beyond :data:`MAX_PLAUSIBLE_MD_M`, or one further ahead of the previous sample than
the bit can drill in the time between them (:func:`max_drilled_m`), is not a measurement:
the advisor rejects it by name, so that no single sample can send the projection marching
through kilometres of hole that were never drilled.
"""

from __future__ import annotations

MAX_PLAUSIBLE_MD_M = 20_000.0  # m: beyond the longest wells drilled (about 15 km measured depth)
MAX_PLAUSIBLE_ROP_M_PER_H = 1_000.0  # m/h: faster than any bit drills (fast top holes make a few 100 m/h)
DEPTH_JUMP_SLACK_M = 100.0  # m: on top of ROP x time (skipped surveys, coarse stamps, compressed tests)
S_PER_H = 3600.0  # s per hour


def max_drilled_m(elapsed_s: float) -> float:
    """The most hole (m) that can be drilled in ``elapsed_s`` (negative: none), plus the slack."""
    return MAX_PLAUSIBLE_ROP_M_PER_H / S_PER_H * max(elapsed_s, 0.0) + DEPTH_JUMP_SLACK_M
