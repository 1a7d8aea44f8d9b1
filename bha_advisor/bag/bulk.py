"""Bulk I/O of the advisor's bags: input messages decoded into columns, advisories encoded as arrays.

The per-message path (:func:`bha_advisor.bag.bags.read_messages` and the sample decoders of
:mod:`bha_advisor.msgs.messages`) costs a few microseconds of Python per message. For offline
batch work this module reads and writes in bulk where the formats allow, with results
identical to the per-message path:

- :func:`read_input_columns` takes the one walk of a bag (:class:`~bha_advisor.bag.bags.BagRecords`)
  and decodes each chunk's run of messages of a known input layout (``header`` + float64
  fields, CDR little endian) with one numpy structured dtype per (channel, payload length,
  frame_id length). A run the bulk decoder does not read exactly as the per-message decoder
  would (a schema of another layout, an encapsulation other than CDR LE, a frame_id that is
  not UTF-8, a payload too short) is decoded message by message. The damage, counts and
  skipped messages are those of the walk, so the report equals ``jobs.replay.load_inputs``'.
- :func:`encode_advisories` encodes whole columns of advisories (see there).
"""

from __future__ import annotations

import functools
import math
import struct
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from bha_advisor.bag.bags import (
    BagReadReport,
    BagRecords,
    Unusable,
    decode,
    encode,
    open_bag,
    why,
)
from bha_advisor.bag.mcap_format import MESSAGE_HEAD, Message, MessageRun
from bha_advisor.msgs.cdr import ENCAPSULATION_CDR_LE, compile_flat_decoder
from bha_advisor.msgs.fields import SCALAR, SEQUENCE, STRING, leaves, message_fields
from bha_advisor.msgs.messages import (
    ADVISORY_TYPE,
    CONTINUOUS_TYPE,
    STEERING_TYPE,
    SURVEY_TYPE,
    WOB_TYPE,
    continuous_from_msg,
    header_dict,
    sample_decoder,
    stamp_parts_problem,
    steering_from_msg,
    survey_from_msg,
    time_dict,
    wob_from_msg,
)
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample
from bha_advisor.twin.columns import (
    INT64_MAX,
    INT64_MIN,
    KIND_CONTINUOUS,
    KIND_STEERING,
    KIND_SURVEY,
    KIND_WOB,
    AdvisoryColumns,
    InputColumns,
)
from bha_advisor.twin.samples_continuous import ContinuousInclinationSample
from bha_advisor.units import NS_PER_S

Sample = WobSample | SteeringSample | SurveySample | ContinuousInclinationSample

_INPUTS: dict[str, tuple[int, str, int, Callable[[Any], Sample]]] = {
    # type: (kind, the topic label of stamp problems, float64 fields after the header, converter)
    WOB_TYPE: (KIND_WOB, "wob", 2, wob_from_msg),
    STEERING_TYPE: (KIND_STEERING, "steering", 2, steering_from_msg),
    SURVEY_TYPE: (KIND_SURVEY, "survey", 3, survey_from_msg),
    CONTINUOUS_TYPE: (KIND_CONTINUOUS, "continuous_inclination", 3, continuous_from_msg),
}
_U32 = struct.Struct("<I")
_CDR_LE_U32 = _U32.unpack(ENCAPSULATION_CDR_LE)[0]
MAX_BULK_PAYLOAD_BYTES = 4096  # longer input layouts (a huge frame_id) are decoded one by one
_STRING_AT = 12  # header.frame_id's length after the encapsulation and the stamp (int32, uint32)


@dataclass(frozen=True)
class _Layout:
    kind: int
    label: str
    floats: int


@dataclass
class _Piece:
    """Input rows of one stretch of the file, in file order (before the sort by stamp)."""

    kind: npt.NDArray[np.int8]
    stamp: npt.NDArray[np.int64]
    values: npt.NDArray[np.float64]  # (n, 3)
    problems: dict[int, str]
    exact_stamps: list[int] | None = None  # the unclipped stamps when one is beyond int64


@dataclass
class _State:
    rep: BagReadReport
    bag: BagRecords
    counts: Counter[str] = field(default_factory=Counter)
    pieces: list[_Piece] = field(default_factory=list)
    fast: dict[tuple[str, str], Callable[[bytes], Any] | None] = field(default_factory=dict)
    layouts: dict[tuple[str, str], _Layout | None] = field(default_factory=dict)

    def sample(self, type_name: str, schema: str, data: bytes, offset: int, topic: str) -> Sample | None:
        """``load_inputs``' decode of one input message (None: skipped and counted)."""
        conv = _INPUTS[type_name][3]
        key = (type_name, schema)
        if key not in self.fast:
            self.fast[key] = sample_decoder(*key)
        dec = self.fast[key]
        try:
            try:
                return dec(data) if dec is not None else conv(decode(type_name, data, schema))
            except (struct.error, UnicodeDecodeError):
                return conv(decode(type_name, data, schema))
        except Exception as exc:  # a crafted payload or schema: whatever the decoder raises
            self.rep.skip(offset, topic, f"cannot be decoded as {type_name}: {why(exc)}")
            return None

    def messages_slow(self, records: list[Message] | tuple[Message, ...], offset: int) -> None:
        """Messages one by one, exactly as ``read_messages`` + ``load_inputs``."""
        samples: list[Sample] = []
        for r in records:
            u = self.bag.channel(r.channel_id)
            if isinstance(u, Unusable):
                self.rep.skip(offset, u.topic, u.reason)
                continue
            self.rep.messages += 1
            self.counts[u.topic] += 1
            if u.type_name in _INPUTS:
                s = self.sample(u.type_name, u.schema, r.data, offset, u.topic)
                if s is not None:
                    samples.append(s)
        if samples:
            self.pieces.append(_piece_of(samples))

    def layout(self, type_name: str, schema: str) -> _Layout | None:
        """The bulk layout of an input type's schema, if it is exactly the known one."""
        key = (type_name, schema)
        if key not in self.layouts:
            self.layouts[key] = _layout(type_name, schema)
        return self.layouts[key]


def _layout(type_name: str, schema: str) -> _Layout | None:
    info = _INPUTS.get(type_name)
    if info is None or sample_decoder(type_name, schema) is None:
        return None
    flat = compile_flat_decoder(type_name, schema)
    kind, label, floats, _ = info
    if flat is None or flat.codes != ("i", "I", None, *("d",) * floats):
        return None
    return _Layout(kind, label, floats)


def _piece_of(samples: list[Sample]) -> _Piece:
    cols = InputColumns.from_samples(samples)
    exact = None
    if any(not INT64_MIN <= s.stamp_ns <= INT64_MAX for s in samples):
        exact = [s.stamp_ns for s in samples]
    values = np.stack([cols.value0, cols.value1, cols.value2], axis=1)
    return _Piece(cols.kind, cols.stamp_ns, values, dict(cols.stamp_problems), exact)


def _structured(layout: _Layout, length: int, n: int) -> np.dtype[Any] | None:
    """The dtype of the bytes a decode reads of a payload of ``length`` bytes whose frame_id
    takes ``n`` (NUL included): trailing bytes are not read (nor by the flat decoder)."""
    if n < 1 or _STRING_AT + 4 + n > length:
        return None
    rel = _STRING_AT + n  # the floats align to 8 counted from after the encapsulation header
    rel += (-rel) % 8
    first = 4 + rel
    if first + 8 * layout.floats > length:
        return None
    names = ["sec", "nanosec"] + [f"v{k}" for k in range(layout.floats)]
    formats = ["<i4", "<u4"] + ["<f8"] * layout.floats
    offsets = [4, 8] + [first + 8 * k for k in range(layout.floats)]
    return np.dtype({"names": names, "formats": formats, "offsets": offsets,
                     "itemsize": first + 8 * layout.floats})


def _frame_ids_ok(rows: npt.NDArray[np.uint8], n: int) -> bool:
    """Whether every frame_id (bytes 16 .. 15+n of each row) decodes as UTF-8."""
    text = rows[:, _STRING_AT + 4:_STRING_AT + 3 + n]
    if text.size == 0 or not (text >= 0x80).any():
        return True
    for b in {bytes(r) for r in text}:
        try:
            b.decode("utf-8")
        except UnicodeDecodeError:
            return False
    return True


def _run_fast(st: _State, run: MessageRun, offset: int) -> bool:
    """The messages of one chunk run (no definitions between them) in bulk; False: irregular.

    Nothing is recorded unless the whole run is regular.
    """
    buf = np.frombuffer(run.raw, np.uint8)
    pos = np.asarray(run.starts, np.int64)
    size = np.asarray(run.lengths, np.int64) - MESSAGE_HEAD
    cid = buf[pos].astype(np.int64) | (buf[pos + 1].astype(np.int64) << 8)
    m = pos.shape[0]
    kind = np.full(m, -1, np.int8)
    stamp = np.zeros(m, np.int64)
    values = np.full((m, 3), np.nan)
    problems: dict[int, str] = {}
    skips: list[tuple[int, str, str]] = []
    accepted: list[tuple[str, int]] = []
    for c in np.unique(cid).tolist():
        rows = np.flatnonzero(cid == c)
        bm = st.bag.channel(int(c))
        if isinstance(bm, Unusable):
            skips += [(int(i), bm.topic, bm.reason) for i in rows]
            continue
        accepted.append((bm.topic, rows.shape[0]))
        if bm.type_name not in _INPUTS:
            continue
        lay = st.layout(bm.type_name, bm.schema)
        if lay is None:
            return False
        sizes = size[rows]
        for length in np.unique(sizes).tolist():
            sel = rows[sizes == length]
            if length < _STRING_AT + 4:
                return False
            start = pos[sel] + MESSAGE_HEAD
            prefix = buf[start[:, None] + np.arange(_STRING_AT + 4)[None, :]]
            words = np.ascontiguousarray(prefix).view("<u4")  # encapsulation, sec, nanosec, length
            if (words[:, 0] != _CDR_LE_U32).any():
                return False
            nlen = words[:, 3]
            for n in np.unique(nlen).tolist():
                pick = nlen == n
                dt = _structured(lay, int(length), int(n))
                if dt is None or dt.itemsize > MAX_BULK_PAYLOAD_BYTES:  # bounded gathers only
                    return False
                grid = buf[start[pick][:, None] + np.arange(dt.itemsize)[None, :]]
                if not _frame_ids_ok(grid, int(n)):
                    return False
                rec = grid.view(dt)[:, 0]
                at = sel[pick]
                kind[at] = lay.kind
                sec = rec["sec"].astype(np.int64)
                nsec = rec["nanosec"].astype(np.int64)
                stamp[at] = sec * NS_PER_S + nsec
                for k in range(lay.floats):
                    values[at, k] = rec[f"v{k}"]
                for j in np.flatnonzero(nsec >= NS_PER_S).tolist():
                    problems[int(at[j])] = stamp_parts_problem(int(sec[j]), int(nsec[j]), lay.label)
    skips.sort()
    for _, topic, reason in skips:
        st.rep.skip(offset, topic, reason)
    for topic, k in accepted:
        st.rep.messages += k
        st.counts[topic] += k
    keep = kind >= 0
    if keep.any():
        index = np.cumsum(keep) - 1
        st.pieces.append(_Piece(kind[keep], stamp[keep], values[keep],
                                {int(index[i]): t for i, t in problems.items()}))
    return True


def _assemble(pieces: list[_Piece]) -> InputColumns:
    if not pieces:
        return InputColumns.from_samples([])
    kind = np.concatenate([p.kind for p in pieces])
    stamp = np.concatenate([p.stamp for p in pieces])
    values = np.concatenate([p.values for p in pieces])
    problems: dict[int, str] = {}
    exact: list[int] | None = None
    base = 0
    if any(p.exact_stamps is not None for p in pieces):
        exact = []
    for p in pieces:
        problems.update({base + i: t for i, t in p.problems.items()})
        if exact is not None:
            exact += p.exact_stamps if p.exact_stamps is not None else p.stamp.tolist()
        base += p.kind.shape[0]
    if exact is None:
        order = np.argsort(stamp, kind="stable")
    else:  # a stamp beyond int64 (a crafted schema): sort the exact integers, as the list sort
        order = np.asarray(sorted(range(len(exact)), key=exact.__getitem__), np.int64)
    where = np.empty_like(order)
    where[order] = np.arange(order.shape[0])
    v = values[order]
    return InputColumns(kind[order], stamp[order], np.ascontiguousarray(v[:, 0]),
                        np.ascontiguousarray(v[:, 1]), np.ascontiguousarray(v[:, 2]),
                        {int(where[i]): t for i, t in sorted(problems.items(), key=lambda it: where[it[0]])})


def read_input_columns(path: str | Path, report: BagReadReport) -> tuple[InputColumns, Counter[str]]:
    """Every input sample of a bag in replay order (stable by stamp), and the message count per topic.

    Equal to ``jobs.replay.load_inputs``: the same samples (as :class:`InputColumns`), the
    same counts, and ``report`` filled as that read fills it (damage, skipped messages,
    offsets and texts): both take the one walk of :class:`~bha_advisor.bag.bags.BagRecords`.

    Raises:
        BagError: the file cannot be opened or is not an MCAP file at all.
    """
    fh, buf = open_bag(path)
    with fh, buf:
        st = _State(report, BagRecords(buf, report))
        for offset, run in st.bag.runs():
            if isinstance(run, MessageRun):
                if not _run_fast(st, run, offset):
                    st.messages_slow(run.messages(), offset)
            else:
                st.messages_slow((run,), offset)
    return _assemble(st.pieces), st.counts


# -- bulk encoding of advisories -----------------------------------------------------------

_NUMPY_OF = {"bool": "?", "byte": "u1", "char": "u1", "uint8": "u1", "int8": "i1", "uint16": "<u2",
             "int16": "<i2", "uint32": "<u4", "int32": "<i4", "uint64": "<u8", "int64": "<i8",
             "float32": "<f4", "float64": "<f8"}
_SIZE_OF = {k: np.dtype(v).itemsize for k, v in _NUMPY_OF.items()}
_STAMP_PARTS = ("sec", "nanosec")


@dataclass(frozen=True)
class _Leaf:
    """One field of the flattened message: a primitive, a string or a string sequence."""

    path: tuple[str, ...]
    prim: str  # a primitive type name, "string" or "string[]"


@functools.cache
def _advisory_leaves() -> tuple[_Leaf, ...]:
    """The Advisory's field table (:mod:`bha_advisor.msgs.fields`) as the bulk encoder lays it out."""
    out = []
    for leaf in leaves(message_fields(ADVISORY_TYPE)):
        if leaf.type == STRING and leaf.array == SEQUENCE:
            out.append(_Leaf(leaf.path, "string[]"))
        elif leaf.array == SCALAR and (leaf.type == STRING or leaf.type in _NUMPY_OF):
            out.append(_Leaf(leaf.path, leaf.type))
        else:
            raise ValueError(f"{ADVISORY_TYPE}: field {leaf.name} ({leaf.type} {leaf.array}) is not "
                             "supported by the bulk encoder")
    return tuple(out)


def _align(pos: int, n: int) -> int:
    return pos + (-(pos - 4)) % n  # CDR alignment counts from after the encapsulation header


class _Strings:
    """A string column as ids into a table of distinct UTF-8 encodings (NUL not included)."""

    def __init__(self, values: list[str] | list[tuple[str, ...]]) -> None:
        self.values: list[Any] = list(dict.fromkeys(values))
        index = {v: k for k, v in enumerate(self.values)}
        self.ids = np.fromiter(map(index.__getitem__, values), np.int64, len(values))


def _utf8(s: str) -> bytes | None:
    try:
        return s.encode("utf-8")
    except UnicodeEncodeError:
        return None


def advisory_row_fields(cols: AdvisoryColumns, i: int) -> dict[str, Any]:
    """Row ``i`` of AdvisoryColumns as the field dict ``bags.encode`` takes (the reference)."""
    out: dict[str, Any] = {"header": header_dict(int(cols.stamp_ns[i]))}
    for leaf in _advisory_leaves():
        name = leaf.path[0]
        if name == "header" or name in out:
            continue
        if leaf.prim == "string[]":
            out[name] = list(cols.reasons[i])
        elif leaf.prim == "string":
            out[name] = cols.strings[name][i]
        elif len(leaf.path) == 2:  # the input stamps, int64 ns
            out[name] = time_dict(int(cols.numbers[name][i]))
        else:
            v = cols.numbers[name][i]
            out[name] = float(v) if leaf.prim.startswith("float") else (
                bool(v) if leaf.prim == "bool" else int(v))
    return out


def encode_advisories(cols: AdvisoryColumns) -> list[bytes]:
    """The CDR bytes of every advisory of an :class:`~bha_advisor.twin.columns.AdvisoryColumns`.

    Byte-identical (alignment padding included) to ``bags.encode(ADVISORY_TYPE, fields)`` of
    each row's fields (:func:`advisory_row_fields`; header frame_id "", the stamps split by
    floor division as ``time_dict``). Rows whose variable parts (the reasons and the four
    strings) have the same byte lengths share one layout: a numpy structured dtype with the
    offsets of the .msg definition, filled column by column; the string bytes are copied in
    from a table of the distinct strings.

    Raises:
        EncodeError: a value does not fit its field (a stamp beyond int32, a string that is
            not UTF-8 encodable): the error of the per-message encoder for the first such row.
    """
    n = len(cols)
    if n == 0:
        return []
    table = _advisory_leaves()
    str_names = [lf.path[0] for lf in table if lf.prim == "string" and lf.path[0] != "header"]
    strings = {name: _Strings(cols.strings[name]) for name in str_names}
    reasons = _Strings(cols.reasons)
    enc: dict[str, list[bytes | None]] = {name: [_utf8(s) for s in t.values] for name, t in strings.items()}
    renc: list[list[bytes | None]] = [[_utf8(s) for s in r] for r in reasons.values]
    bad = np.zeros(n, bool)
    for name, t in strings.items():
        bad_ids = [k for k, b in enumerate(enc[name]) if b is None]
        if bad_ids:
            bad |= np.isin(t.ids, bad_ids)
    bad_r = [k for k, r in enumerate(renc) if any(b is None for b in r)]
    if bad_r:
        bad |= np.isin(reasons.ids, bad_r)
    # the stamps (header and the three inputs), split as divmod: sec must fit int32
    stamps: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for name, ns in (("header.stamp", cols.stamp_ns), *((lf.path[0], cols.numbers[lf.path[0]])
                                                        for lf in table if lf.path[-1] == "sec"
                                                        and lf.path[0] != "header")):
        ns64 = np.asarray(ns, np.int64)
        sec, nsec = np.divmod(ns64, NS_PER_S)
        bad |= (sec < -(2**31)) | (sec > 2**31 - 1)
        stamps[name] = (sec, nsec)
    for lf in table:  # integer fields given in another dtype must fit theirs
        if len(lf.path) != 1 or lf.prim in ("float64", "string", "string[]"):
            continue
        col = np.asarray(cols.numbers[lf.path[0]])
        want = np.dtype(_NUMPY_OF[lf.prim])
        if col.dtype != want and lf.prim != "bool":
            with np.errstate(all="ignore"):
                bad |= col.astype(want).astype(col.dtype) != col
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        encode(ADVISORY_TYPE, advisory_row_fields(cols, first))  # raises the per-message EncodeError
        raise AssertionError(f"row {first}: the bulk encoder refused a value the encoder takes")
    # the layout key of every row: the byte lengths of each string and of each reason
    slen = {name: np.fromiter((len(b or b"") for b in enc[name]), np.int64) for name in str_names}
    rsig: dict[tuple[int, ...], int] = {}
    rkey = np.fromiter((rsig.setdefault(tuple(len(b or b"") for b in r), len(rsig)) for r in renc),
                       np.int64, len(renc))
    key = np.stack([rkey[reasons.ids]] + [slen[name][strings[name].ids] for name in str_names], axis=1)
    dims = tuple(int(m) + 1 for m in key.max(axis=0))
    if math.prod(dims) < 2**62:  # one integer per layout: a fast sort
        _, firsts, inverse = np.unique(np.ravel_multi_index(tuple(key.T), dims), return_index=True,
                                      return_inverse=True)
        uniq = key[firsts]
    else:
        uniq, inverse = np.unique(key, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(inverse, kind="stable")
    bounds = np.searchsorted(inverse[order], np.arange(uniq.shape[0] + 1))
    rsig_of = {v: k for k, v in rsig.items()}
    enc_ok = {name: [b or b"" for b in e] for name, e in enc.items()}
    renc_ok = [[b or b"" for b in r] for r in renc]
    out: list[bytes] = [b""] * n
    for g in range(uniq.shape[0]):
        rows = order[bounds[g]:bounds[g + 1]]
        lens = {name: int(uniq[g, 1 + k]) for k, name in enumerate(str_names)}
        reason_lens = rsig_of[int(uniq[g, 0])]
        data, size = _encode_group(cols, rows, table, lens, reason_lens, strings, enc_ok, reasons,
                                   renc_ok, stamps)
        for j, r in enumerate(rows.tolist()):
            out[r] = data[j * size:(j + 1) * size]
    return out


def _string_table(ids: np.ndarray, encoded: list[bytes], length: int) -> npt.NDArray[np.uint8]:
    """The (rows, length) bytes of a string column whose rows have ids into ``encoded``."""
    uniq, inv = np.unique(ids, return_inverse=True)
    table = np.frombuffer(b"".join(encoded[int(u)] for u in uniq), np.uint8).reshape(len(uniq), length)
    return table[inv.reshape(-1)]


_BLOCK_ROWS = 2048  # rows filled at a time: the block (~1.5 MB of advisories) stays in cache


def _encode_group(cols: AdvisoryColumns, rows: npt.NDArray[np.intp], leaves: tuple[_Leaf, ...],
                  lens: dict[str, int], reason_lens: tuple[int, ...], strings: dict[str, _Strings],
                  enc: dict[str, list[bytes]], reasons: _Strings, renc: list[list[bytes]],
                  stamps: dict[str, tuple[np.ndarray, np.ndarray]]) -> tuple[bytes, int]:
    """The messages of ``rows`` (one layout), concatenated in the order of ``rows``; their size."""
    names: list[str] = []
    formats: list[str] = []
    offsets: list[int] = []
    sources: list[Any] = []  # per dtype field: a constant, or an array over all n rows
    copies: list[tuple[int, int, np.ndarray, list[bytes]]] = []  # (offset, length, ids over n rows, table)
    pos = 4

    def field_(fmt: str, source: Any) -> None:
        nonlocal pos
        size = np.dtype(fmt).itemsize
        pos = _align(pos, size)
        names.append(f"f{len(names)}")
        formats.append(fmt)
        offsets.append(pos)
        sources.append(source)
        pos += size

    def string_(length: int, ids: np.ndarray | None = None, encoded: list[bytes] | None = None) -> None:
        nonlocal pos
        field_("<u4", length + 1)
        if length and ids is not None and encoded is not None:
            copies.append((pos, length, ids, encoded))
        pos += length + 1  # the NUL stays zero

    for leaf in leaves:
        name = leaf.path[0]
        if leaf.path == ("header", "frame_id"):
            string_(0)
        elif leaf.prim == "string[]":
            field_("<u4", len(reason_lens))
            for j, length in enumerate(reason_lens):
                string_(length, reasons.ids, [r[j] if j < len(r) else b"" for r in renc])
        elif leaf.prim == "string":
            string_(lens[name], strings[name].ids, enc[name])
        elif leaf.path[-1] in _STAMP_PARTS and ".".join(leaf.path[:-1]) in stamps:
            sec, nsec = stamps[".".join(leaf.path[:-1])]
            field_(_NUMPY_OF[leaf.prim], sec if leaf.path[-1] == "sec" else nsec)
        else:
            field_(_NUMPY_OF[leaf.prim], np.asarray(cols.numbers[name]))
    dt = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": pos})
    parts: list[bytes] = []
    for b0 in range(0, rows.shape[0], _BLOCK_ROWS):
        sel = rows[b0:b0 + _BLOCK_ROWS]
        rec = np.zeros(sel.shape[0], dt)
        for fname, source in zip(names, sources, strict=True):
            rec[fname] = source[sel] if isinstance(source, np.ndarray) else source
        block = rec.view(np.uint8).reshape(sel.shape[0], pos)
        block[:, 1] = 1  # the encapsulation: CDR, little endian (0x00 0x01 0x00 0x00)
        for off, length, ids, table in copies:
            block[:, off:off + length] = _string_table(ids[sel], table, length)
        parts.append(block.tobytes())
    return b"".join(parts), pos
