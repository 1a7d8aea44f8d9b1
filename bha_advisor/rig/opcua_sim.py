"""What the OPC UA rig simulator writes: a bag's inputs as timed variable writes (pure, no socket).

Each input sample becomes the writes of its fields by the mapping
(:func:`~bha_advisor.rig.opcua_map.sample_writes`), companions first, all with the sample's stamp
as source timestamp (whole microseconds: :func:`~bha_advisor.rig.opcua_map.wire_stamp_ns`), due
on the bag's timing. Fault injection, deterministic for a seed:

- ``nan_every``: every n-th sample has one value replaced by NaN;
- ``bad_type_every``: every n-th sample has one value written as a string (with a bad-status
  value a microsecond before and after it: the server takes a string into a number variable
  only after its value was cleared, and a number only after the string was);
- ``bad_status_every``: every n-th sample has one value written with a bad status
  (``BadSensorFailure``);
- ``restart_every``: the server stops after every n-th sample and starts again (the simulator
  side, :mod:`bha_advisor.jobs.opcua_serve`);
- ``remove_node``: this field's variable does not exist on the server.

:func:`expected_samples` is what a client makes of the writes, offline: the test of the
live chain compares with it.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence
from dataclasses import dataclass

from bha_advisor.errors import BhaAdvisorError
from bha_advisor.rig.opcua_map import GROUPS, NS_PER_US, Assembler, OpcuaMap, sample_writes, wire_stamp_ns
from bha_advisor.rig.wits_map import Sample
from bha_advisor.rig.wits_sim import refuse_negative_counts
from bha_advisor.units import NS_PER_S

BAD_TYPE_VALUE = "not a number"  # the string of the wrong-type fault
_MAINS = {m for mains, _ in GROUPS.values() for m in mains}


class OpcuaServeError(BhaAdvisorError):
    """The simulator cannot run: bad bag, bad options, or the address cannot be bound."""


@dataclass(frozen=True)
class Faults:
    """What to inject (0 = never). See the module docstring."""

    nan_every: int = 0
    bad_type_every: int = 0
    bad_status_every: int = 0
    restart_every: int = 0
    remove_node: str = ""
    seed: int = 1

    def __post_init__(self) -> None:
        refuse_negative_counts(self, ("nan_every", "bad_type_every", "bad_status_every", "restart_every"),
                               OpcuaServeError)


@dataclass(frozen=True)
class Write:
    """One variable write: due (s of bag time), field, raw value, source stamp (ns), good status."""

    due_s: float
    field: str
    value: float | str
    stamp_ns: int
    good: bool = True
    sample: int = 0  # 1-based index of the sample it belongs to


def build_writes(samples: Sequence[Sample], opcua_map: OpcuaMap, force_max_n: float,
                 faults: Faults = Faults()) -> list[Write]:
    """The writes of every sample, with the value faults (NaN, wrong type, bad status) applied.

    Raises:
        OpcuaServeError: ``remove_node`` names an unmapped field.
        ConfigError: the mapping has no node for a sample's main field.
    """
    if faults.remove_node and faults.remove_node not in opcua_map.channels:
        raise OpcuaServeError(f"--remove-node {faults.remove_node}: not a field of the mapping "
                              f"({', '.join(opcua_map.channels)})")
    rng = random.Random(faults.seed)
    if not samples:
        return []
    t0 = samples[0].stamp_ns
    out: list[Write] = []
    for k, s in enumerate(samples, start=1):
        stamp = wire_stamp_ns(s.stamp_ns)
        due = (s.stamp_ns - t0) / NS_PER_S
        writes = [(f, v) for f, v in sample_writes(s, opcua_map, force_max_n) if f != faults.remove_node]
        if not writes:
            continue
        hit = rng.randrange(len(writes))
        for i, (name, value) in enumerate(writes):
            w = Write(due, name, value, stamp, True, k)
            if i == hit:
                if faults.nan_every and k % faults.nan_every == 0:
                    w = Write(due, name, float("nan"), stamp, True, k)
                elif faults.bad_type_every and k % faults.bad_type_every == 0:
                    # A server keeps a variable's type: a bad status clears the value, before
                    # and after, so that a string may be written and a number again after it.
                    out.append(Write(due, name, math.nan, stamp - NS_PER_US, False, k))
                    out.append(Write(due, name, BAD_TYPE_VALUE, stamp, True, k))
                    w = Write(due, name, math.nan, stamp + NS_PER_US, False, k)
                elif faults.bad_status_every and k % faults.bad_status_every == 0:
                    w = Write(due, name, value, stamp, False, k)
            out.append(w)
    return out


def expected_samples(writes: Sequence[Write], opcua_map: OpcuaMap, force_max_n: float,
                     absent: frozenset[str] = frozenset()) -> list[Sample]:
    """What a client makes of the writes, offline: the :class:`Assembler` without a socket,
    each main value let out when its companions have come (the hold is never reached), the
    rest at the end. ``absent`` are the mapped fields whose variables the server lacks."""
    asm = Assembler(opcua_map, force_max_n)
    asm.set_absent(absent)
    out: list[Sample] = []
    for w in writes:
        out += asm.feed(w.field, w.value, w.stamp_ns, 0.0, good=w.good, status="BadSensorFailure")
    return out + asm.flush_due(float("inf"))
