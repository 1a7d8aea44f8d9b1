"""Bulk I/O of the advisor's bags: whole MCAP chunks decoded into columns, whole arrays of advisories encoded.

The per-message path (:func:`bha_advisor.bag.bags.read_messages` and the sample decoders of
:mod:`bha_advisor.msgs.messages`) costs a few microseconds of Python per message. For offline
batch work this module reads and writes in bulk where the formats allow, with results
identical to the per-message path:

- :func:`read_input_columns` walks the records of the file itself (bounded, length-checked),
  decompresses each chunk with the same libraries and arguments as the ``mcap`` package,
  splits its Message records with ``struct`` and decodes every payload of a known input
  layout (``header`` + float64 fields, CDR little endian) with one numpy structured dtype per
  (channel, payload length, frame_id length). Anything the fast path does not read exactly
  as the tolerant reader would (damage, a CRC mismatch, an unchunked message, a record whose
  fields do not fill it, a schema of another layout, an encapsulation other than CDR LE, a
  frame_id that is not UTF-8) falls back: a bad chunk, or a chunk with an irregular
  payload, is read by the per-message code; a bad framing sends the whole bag to the tolerant
  per-message reader. The samples, counts and the :class:`~bha_advisor.bag.bags.BagReadReport`
  (damage, skipped messages, offsets, texts) equal ``jobs.replay.load_inputs``' (tested).
"""

from __future__ import annotations

import copy
import dataclasses
import io
import itertools
import math
import mmap
import os
import struct
import zlib
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import lz4.frame  # type: ignore[import-untyped]
import numpy as np
import numpy.typing as npt
import zstandard
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

from bha_advisor.bag.bags import (
    MAX_CHUNK_UNCOMPRESSED_BYTES,
    MCAP_MAGIC,
    BagReadReport,
    _checked,
    _chunk_records,
    _summary_records,
    read_messages,
    why,
)
from bha_advisor.io.files import InputFileError, open_regular
from bha_advisor.msgs.cdr import ENCAPSULATION_CDR_LE, compile_flat_decoder
from bha_advisor.msgs.messages import (
    STEERING_TYPE,
    SURVEY_TYPE,
    WOB_TYPE,
    sample_decoder,
    stamp_parts_problem,
    steering_from_msg,
    survey_from_msg,
    wob_from_msg,
)
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample
from bha_advisor.twin.columns import (
    ADVISORY_BOOL,
    ADVISORY_UINT8,
    ADVISORY_UINT32,
    INT64_MAX,
    INT64_MIN,
    KIND_STEERING,
    KIND_SURVEY,
    KIND_WOB,
    AdvisoryColumns,
    InputColumns,
)
from bha_advisor.units import NS_PER_S

Sample = WobSample | SteeringSample | SurveySample

_INPUTS: dict[str, tuple[int, str, int, Callable[[Any], Sample]]] = {
    # type: (kind, the topic label of stamp problems, float64 fields after the header, converter)
    WOB_TYPE: (KIND_WOB, "wob", 2, wob_from_msg),
    STEERING_TYPE: (KIND_STEERING, "steering", 2, steering_from_msg),
    SURVEY_TYPE: (KIND_SURVEY, "survey", 3, survey_from_msg),
}
_REC = struct.Struct("<BQ")  # record opcode, length
_MSG = struct.Struct("<HIQQ")  # Message: channel id, sequence, log time, publish time
_MSG_HEAD = _MSG.size  # 22 bytes before a Message's data
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, compression length
_U64 = struct.Struct("<Q")
_U32 = struct.Struct("<I")
_CDR_LE_U32 = _U32.unpack(ENCAPSULATION_CDR_LE)[0]
MAX_BULK_PAYLOAD_BYTES = 4096  # longer input layouts (a huge frame_id) are decoded one by one
_STRING_AT = 12  # header.frame_id's length after the encapsulation and the stamp (int32, uint32)
_SIMPLE_RECORDS: dict[int, Any] = {  # top-level records the input read does not use: parsed only
    Opcode.HEADER: Header, Opcode.ATTACHMENT: Attachment, Opcode.ATTACHMENT_INDEX: AttachmentIndex,
    Opcode.CHUNK_INDEX: ChunkIndex, Opcode.STATISTICS: Statistics, Opcode.METADATA: Metadata,
    Opcode.METADATA_INDEX: MetadataIndex, Opcode.SUMMARY_OFFSET: SummaryOffset,
}


class _IrregularError(Exception):
    """The file's framing is not one the fast path reads exactly as the tolerant reader."""


class _Exact(io.BytesIO):
    """A record's bytes that refuse a short read (the fields overrun the record)."""

    def read(self, n: int | None = -1) -> bytes:
        data = super().read(n)
        if n is not None and n >= 0 and len(data) != n:
            raise _IrregularError("a field runs past its record")
        return data


def _parse_exact(cls: Any, body: bytes, exact: bool) -> Any:
    """``cls.read`` of one record's body; it must fit the body (``exact``: fill it)."""
    stream = ReadDataStream(_Exact(body))
    try:
        record = cls.read(stream)
    except _IrregularError:
        raise
    except Exception as exc:  # whatever the mcap class raises on bad fields: not for the fast path
        raise _IrregularError(why(exc)) from None
    if stream.count > len(body) or (exact and stream.count != len(body)):
        raise _IrregularError("record fields do not fill the record")
    return record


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
    schemas: dict[int, Schema]
    channels: dict[int, Channel]
    counts: Counter[str] = dataclasses.field(default_factory=Counter)
    pieces: list[_Piece] = dataclasses.field(default_factory=list)
    fast: dict[tuple[str, str], Callable[[bytes], Any] | None] = dataclasses.field(default_factory=dict)
    layouts: dict[tuple[str, str], _Layout | None] = dataclasses.field(default_factory=dict)

    def define(self, r: Schema | Channel) -> None:
        """A Schema or Channel record, as ``read_messages`` takes it."""
        if isinstance(r, Schema):
            self.schemas[r.id] = r
        else:
            self.channels[r.id] = r
            sc = self.schemas.get(r.schema_id)
            if sc is not None:
                self.rep.topics[r.topic] = sc.name

    def sample(self, type_name: str, schema: str, data: bytes, offset: int, topic: str) -> Sample | None:
        """``load_inputs``' decode of one input message (None: skipped and counted)."""
        conv = _INPUTS[type_name][3]
        key = (type_name, schema)
        if key not in self.fast:
            self.fast[key] = sample_decoder(*key)
        dec = self.fast[key]
        try:
            try:
                return dec(data) if dec is not None else conv(_decode(type_name, data, schema))
            except (struct.error, UnicodeDecodeError):
                return conv(_decode(type_name, data, schema))
        except Exception as exc:  # a crafted payload or schema: whatever the decoder raises
            self.rep.skip(offset, topic, f"cannot be decoded as {type_name}: {why(exc)}")
            return None

    def messages_slow(self, records: list[Message], offset: int) -> None:
        """Messages one by one, exactly as ``read_messages`` + ``load_inputs``."""
        samples: list[Sample] = []
        for r in records:
            m = _checked(self.rep, offset, r, self.channels, self.schemas, None)
            if m is None:
                continue
            self.rep.messages += 1
            self.counts[m.topic] += 1
            if m.type_name in _INPUTS:
                s = self.sample(m.type_name, m.schema, m.data, offset, m.topic)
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


def _decode(type_name: str, data: bytes, schema: str) -> Any:
    from bha_advisor.bag.bags import decode

    return decode(type_name, data, schema)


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


def _segment_fast(st: _State, raw: bytes, starts: list[int], lengths: list[int], offset: int) -> bool:
    """Messages of one chunk stretch (no definitions between them) in bulk; False: irregular.

    Nothing is recorded unless the whole stretch is regular.
    """
    buf = np.frombuffer(raw, np.uint8)
    pos = np.asarray(starts, np.int64)
    size = np.asarray(lengths, np.int64) - _MSG_HEAD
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
        scratch = BagReadReport("")
        bm = _checked(scratch, 0, Message(int(c), 0, b"", 0, 0), st.channels, st.schemas, None)
        if bm is None:
            w = scratch.skipped_examples[0]
            skips += [(int(i), w.topic, w.reason) for i in rows]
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
            start = pos[sel] + _MSG_HEAD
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


def _messages_of(raw: bytes, starts: list[int], lengths: list[int]) -> list[Message]:
    out = []
    for p, n in zip(starts, lengths, strict=True):
        c, seq, log_t, pub_t = _MSG.unpack_from(raw, p)
        out.append(Message(c, log_t, raw[p + _MSG_HEAD:p + n], pub_t, seq))
    return out


def _decompressed(compression: str, data: bytes, uncompressed_size: int, crc: int) -> bytes | None:
    """The chunk's records as ``mcap.stream_reader.get_chunk_data_stream`` gets them, or None."""
    if uncompressed_size > MAX_CHUNK_UNCOMPRESSED_BYTES:
        return None
    try:
        if compression == "zstd":
            raw: bytes = zstandard.decompress(data, uncompressed_size)
        elif compression == "lz4":
            raw = lz4.frame.decompress(data)
        else:  # mcap reads any other compression name as uncompressed
            raw = data
    except Exception:  # the reference path reports it as damage, with its own text
        return None
    if crc != 0 and zlib.crc32(raw) != crc:
        return None
    return raw


def _chunk_fast(st: _State, raw: bytes, offset: int) -> bool:
    """The records of one decompressed chunk; False (nothing recorded) when irregular."""
    n = len(raw)
    p = 0
    plan: list[tuple[list[int], list[int]] | Schema | Channel] = []
    starts: list[int] = []
    lengths: list[int] = []
    while p < n:
        if p + _REC.size > n:
            return False
        op, length = _REC.unpack_from(raw, p)
        body = p + _REC.size
        end = body + length
        if end > n:
            return False
        if op == Opcode.MESSAGE:
            if length < _MSG_HEAD:
                return False
            starts.append(p + _REC.size)
            lengths.append(length)
        elif op in (Opcode.SCHEMA, Opcode.CHANNEL):
            try:  # breakup_chunk reads these by their fields: they must fill the record exactly
                rec = _parse_exact(Schema if op == Opcode.SCHEMA else Channel, raw[body:end], True)
            except _IrregularError:
                return False
            if starts:
                plan.append((starts, lengths))
                starts, lengths = [], []
            plan.append(rec)
        # any other opcode inside a chunk is skipped by its length, as breakup_chunk does
        p = end
    if starts:
        plan.append((starts, lengths))
    # all records parse: now take them in order (a segment that is irregular in its payloads
    # is taken message by message, which cannot fail)
    for item in plan:
        if isinstance(item, (Schema, Channel)):
            st.define(item)
        elif not _segment_fast(st, raw, item[0], item[1], offset):
            st.messages_slow(_messages_of(raw, item[0], item[1]), offset)
    return True


def _chunk_reference(st: _State, chunk: Chunk, offset: int) -> None:
    """A chunk the fast path does not take: exactly as ``read_messages``."""
    try:
        inner = _chunk_records(chunk)
    except Exception as exc:  # a corrupt chunk: skip it, the framing is intact
        st.rep.add_damage(offset, f"corrupt chunk: {why(exc)}")
        return
    pending: list[Message] = []
    for r in inner:
        if isinstance(r, Message):
            pending.append(r)
            continue
        if pending:
            st.messages_slow(pending, offset)
            pending = []
        if isinstance(r, (Schema, Channel)):
            st.define(r)
    if pending:
        st.messages_slow(pending, offset)


def _fast(path: Path, st: _State) -> None:
    """Read the whole bag on the fast path, or raise _IrregularError (nothing kept)."""
    try:
        fh = open_regular(path, "bag")
    except InputFileError:  # the tolerant reader names the cause
        raise _IrregularError("cannot open") from None
    with fh:
        size = os.fstat(fh.fileno()).st_size
        if size < 2 * len(MCAP_MAGIC) or fh.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise _IrregularError("no magic")
        schemas, channels = _summary_records(fh, size)
        st.schemas.update(schemas)
        st.channels.update(channels)
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            _scan(mm, size, st)


def _scan(mm: mmap.mmap, size: int, st: _State) -> None:
    limit = max(size, 1)
    p = len(MCAP_MAGIC)
    while True:
        if p + _REC.size > size:
            raise _IrregularError("truncated")
        op, length = _REC.unpack_from(mm, p)
        body = p + _REC.size
        end = body + length
        if length > limit or end > size:
            raise _IrregularError("record beyond the file")
        if op == Opcode.CHUNK:
            _top_chunk(mm, body, end, p, st)
        elif op in (Opcode.SCHEMA, Opcode.CHANNEL):
            st.define(_parse_exact(Schema if op == Opcode.SCHEMA else Channel, mm[body:end], False))
        elif op == Opcode.MESSAGE_INDEX:
            if length < 6:
                raise _IrregularError("short message index")
            (entries,) = _U32.unpack_from(mm, body + 2)
            if 6 + entries + (-entries) % 16 > length:
                raise _IrregularError("message index overruns")
        elif op == Opcode.DATA_END:
            if length < 4:
                raise _IrregularError("short data end")
            (crc,) = _U32.unpack_from(mm, body)
            if crc != 0:
                with memoryview(mm) as view:  # no copy of the data section
                    ok = zlib.crc32(view[:p]) == crc
                if not ok:
                    raise _IrregularError("data section CRC")
        elif op == Opcode.FOOTER:
            _parse_exact(Footer, mm[body:end], False)
            if mm[end:end + len(MCAP_MAGIC)] != MCAP_MAGIC:
                raise _IrregularError("no magic after the footer")
            st.rep.complete = st.rep.damage is None
            return
        elif op == Opcode.MESSAGE:
            raise _IrregularError("a message outside chunks")
        elif op in _SIMPLE_RECORDS:
            _parse_exact(_SIMPLE_RECORDS[op], mm[body:end], False)
        p = end  # unknown opcodes are skipped by their length, as the mcap reader does


def _top_chunk(mm: mmap.mmap, body: int, end: int, offset: int, st: _State) -> None:
    if body + _CHUNK_HEAD.size > end:
        raise _IrregularError("short chunk")
    start_t, end_t, usize, crc, clen = _CHUNK_HEAD.unpack_from(mm, body)
    q = body + _CHUNK_HEAD.size
    if q + clen + 8 > end:
        raise _IrregularError("chunk compression overruns")
    try:
        compression = str(mm[q:q + clen], "utf-8")
    except UnicodeDecodeError:
        raise _IrregularError("chunk compression not UTF-8") from None
    (dlen,) = _U64.unpack_from(mm, q + clen)
    d0 = q + clen + 8
    if d0 + dlen > end:
        raise _IrregularError("chunk data overruns")
    data = mm[d0:d0 + dlen]
    raw = _decompressed(compression, data, usize, crc)
    if raw is None or not _chunk_fast(st, raw, offset):
        chunk = Chunk(compression=compression, data=data, message_end_time=end_t,
                      message_start_time=start_t, uncompressed_crc=crc, uncompressed_size=usize)
        _chunk_reference(st, chunk, offset)


def _reference(path: Path, st: _State) -> None:
    """The tolerant per-message read (``read_messages`` + ``load_inputs``' decode)."""
    samples: list[Sample] = []
    for m in read_messages(path, st.rep):
        st.counts[m.topic] += 1
        if m.type_name in _INPUTS:
            s = st.sample(m.type_name, m.schema, m.data, m.offset, m.topic)
            if s is not None:
                samples.append(s)
    if samples:
        st.pieces.append(_piece_of(samples))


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
    same counts, and ``report`` filled exactly as that read fills it (damage, skipped
    messages, offsets and texts). A regular bag is decoded in bulk, chunk by chunk; what
    the bulk path cannot take exactly is read by the per-message code (see the module text).

    Raises:
        BagError: the file cannot be opened or is not an MCAP file at all.
    """
    p = Path(path)
    st = _State(copy.deepcopy(report), {}, {})
    try:
        _fast(p, st)
    except Exception:  # _IrregularError, or whatever a crafted file provokes: the tolerant reader decides
        st = _State(report, {}, {})
        _reference(p, st)
        return _assemble(st.pieces), st.counts
    for f in dataclasses.fields(report):
        setattr(report, f.name, getattr(st.rep, f.name))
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


def _leaves(type_name: str, text: str) -> tuple[_Leaf, ...]:
    """The fields of ``type_name`` flattened in CDR order (nested messages expanded)."""
    from bha_advisor.msgs.cdr import parse_schema

    types = parse_schema(type_name, text)
    out: list[_Leaf] = []

    def walk(short: str, prefix: tuple[str, ...]) -> None:
        pkg = short.split("/")[0]
        for ftype, fname in types[short]:
            path = (*prefix, fname)
            if ftype in _NUMPY_OF or ftype == "string" or ftype == "string[]":
                out.append(_Leaf(path, ftype))
                continue
            full = ftype if "/" in ftype else f"{pkg}/{ftype}"
            parts = full.split("/")
            nested = f"{parts[0]}/{parts[-1]}"
            if nested not in types:
                raise ValueError(f"{type_name}: field {'.'.join(path)} of type {ftype} is not supported "
                                 "by the bulk encoder")
            walk(nested, path)

    parts = type_name.split("/")
    walk(f"{parts[0]}/{parts[-1]}", ())
    return tuple(out)


_ADVISORY_LEAVES: tuple[_Leaf, ...] | None = None


def _advisory_leaves() -> tuple[_Leaf, ...]:
    global _ADVISORY_LEAVES
    if _ADVISORY_LEAVES is None:
        from bha_advisor.bag.bags import schema_text
        from bha_advisor.msgs.messages import ADVISORY_TYPE

        _ADVISORY_LEAVES = _leaves(ADVISORY_TYPE, schema_text(ADVISORY_TYPE))
    return _ADVISORY_LEAVES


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
    from bha_advisor.msgs.messages import header_dict, time_dict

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
    leaves = _advisory_leaves()
    str_names = [lf.path[0] for lf in leaves if lf.prim == "string" and lf.path[0] != "header"]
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
                                                        for lf in leaves if lf.path[-1] == "sec"
                                                        and lf.path[0] != "header")):
        ns64 = np.asarray(ns, np.int64)
        sec, nsec = np.divmod(ns64, NS_PER_S)
        bad |= (sec < -(2**31)) | (sec > 2**31 - 1)
        stamps[name] = (sec, nsec)
    for name in (*ADVISORY_UINT8, *ADVISORY_UINT32, *ADVISORY_BOOL):  # other dtypes must fit
        col = np.asarray(cols.numbers[name])
        want = np.dtype("u1" if name in ADVISORY_UINT8 else "<u4" if name in ADVISORY_UINT32 else "?")
        if col.dtype != want and name not in ADVISORY_BOOL:
            with np.errstate(all="ignore"):
                bad |= col.astype(want).astype(col.dtype) != col
    if bad.any():
        from bha_advisor.bag.bags import encode
        from bha_advisor.msgs.messages import ADVISORY_TYPE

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
        data, size = _encode_group(cols, rows, leaves, lens, reason_lens, strings, enc_ok, reasons,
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


# -- bulk writing of MCAP ------------------------------------------------------------------

_MSG_RECORD = np.dtype({"names": ["op", "length", "channel", "sequence", "log", "publish"],
                        "formats": ["u1", "<u8", "<u2", "<u4", "<u8", "<u8"],
                        "offsets": [0, 1, 9, 11, 15, 23], "itemsize": 31})
_COMPRESSIONS = ("zstd", "lz4", "none")


def _record(r: Any) -> bytes:
    """One record's bytes by the mcap record class's own writer."""
    rb = RecordBuilder()
    r.write(rb)
    return bytes(rb.end())  # type: ignore[no-untyped-call]


class McapBulkWriter:
    """An MCAP writer with a bulk :meth:`add_messages`, byte-identical to ``mcap.writer.Writer``.

    It writes what ``mcap.writer.Writer(stream, chunk_size, compression)`` writes with its
    defaults (chunked, message and chunk indexes, schemas and channels repeated in the
    summary, statistics, summary offsets, chunk and summary CRCs, no data-section CRC) for the
    same calls: the same chunk boundaries (a chunk is closed when its records exceed
    ``chunk_size`` bytes), the same compression calls, the same records
    (``tests/test_bulk_io.py`` compares the files byte for byte). The small records are
    written by the ``mcap.records`` classes; a run of messages is laid out with numpy
    (record headers as one structured array, message indexes as one uint64 array).
    """

    def __init__(self, stream: Any, chunk_size: int, compression: str) -> None:
        if compression not in _COMPRESSIONS:
            raise ValueError(f"compression {compression!r}: allowed {', '.join(_COMPRESSIONS)}")
        self._stream = stream
        self._chunk_size = chunk_size
        self._compression = compression
        self._pos = 0  # bytes written to the stream
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._message_count = 0
        self._chunk_count = 0
        self._start_time = 0
        self._end_time = 0
        self._channel_counts: dict[int, int] = {}
        self._reset_chunk()

    def _reset_chunk(self) -> None:
        self._parts: list[bytes] = []
        self._size = 0
        self._num = 0
        self._c_start = 0
        self._c_end = 0
        self._index: dict[int, list[tuple[Any, Any]]] = {}  # channel: [(log times, offsets), ...]

    def _write(self, data: bytes) -> None:
        self._stream.write(data)
        self._pos += len(data)

    def _add(self, data: bytes) -> None:
        self._parts.append(data)
        self._size += len(data)

    def start(self, profile: str = "", library: str = "") -> None:
        self._write(MCAP_MAGIC)
        self._write(_record(Header(profile, library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        schema = Schema(id=sid, data=data, encoding=encoding, name=name)
        self._schemas[sid] = schema
        self._add(_record(schema))
        self._maybe_finalize()
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] | None = None) -> int:
        cid = len(self._channels) + 1
        channel = Channel(id=cid, topic=topic, message_encoding=message_encoding, schema_id=schema_id,
                          metadata=dict(metadata or {}))
        self._channels[cid] = channel
        self._add(_record(channel))
        self._maybe_finalize()
        return cid

    def _count(self, channel_id: int, k: int, lo: int, hi: int) -> None:
        """Statistics and chunk times for ``k`` messages with log times in [lo, hi]."""
        if self._message_count == 0:
            self._start_time = lo
        else:
            self._start_time = min(self._start_time, lo)
        self._end_time = max(self._end_time, hi)
        self._channel_counts[channel_id] = self._channel_counts.get(channel_id, 0) + k
        self._message_count += k
        if self._num == 0:
            self._c_start = lo
        else:
            self._c_start = min(self._c_start, lo)
        self._c_end = max(self._c_end, hi)
        self._num += k

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        """One message (as ``mcap.writer.Writer.add_message``)."""
        record = _MSG_HEADER.pack(Opcode.MESSAGE, _MSG_HEAD + len(data), channel_id, sequence, log_time,
                                  publish_time)
        self._index.setdefault(channel_id, []).append(([log_time], [self._size]))
        self._count(channel_id, 1, log_time, log_time)
        self._add(record)
        self._add(bytes(data))
        self._maybe_finalize()

    def add_messages(self, channel_id: int, log_times: Any, datas: Sequence[bytes], publish_times: Any,
                     sequences: Any) -> None:
        """Many messages of one channel, in order: the file equals ``add_message`` of each.

        ``log_times``, ``publish_times`` and ``sequences``: integer sequences or arrays of
        ``len(datas)``. Values outside the fields' ranges (a negative time) go through
        :meth:`add_message`, which raises as ``mcap`` does.
        """
        n = len(datas)
        if n == 0:
            return
        try:
            logs = np.asarray(log_times, np.int64)
            pubs = np.asarray(publish_times, np.int64)
            seqs = np.asarray(sequences, np.int64)
            regular = (logs.shape == pubs.shape == seqs.shape == (n,) and 0 <= channel_id < 2**16
                       and int(logs.min()) >= 0 and int(pubs.min()) >= 0 and int(seqs.min()) >= 0
                       and int(seqs.max()) < 2**32)
        except (OverflowError, TypeError, ValueError):
            regular = False
        if not regular:  # the per-message path raises (or writes) exactly as mcap's add_message
            for t, d, p, q in zip(log_times, datas, publish_times, sequences, strict=True):
                self.add_message(channel_id, int(t), d, int(p), int(q))
            return
        lengths = np.fromiter(map(len, datas), np.int64, n)
        head = np.zeros(n, _MSG_RECORD)
        head["op"] = Opcode.MESSAGE
        head["length"] = lengths + _MSG_HEAD
        head["channel"] = channel_id
        head["sequence"] = seqs
        head["log"] = logs
        head["publish"] = pubs
        hbytes = head.tobytes()
        width = _MSG_RECORD.itemsize
        heads = [hbytes[k:k + width] for k in range(0, n * width, width)]
        sizes = lengths + width
        ends = np.cumsum(sizes)  # the chunk size after each message, from the chunk's current size
        a = 0
        while a < n:
            base = self._size - (int(ends[a - 1]) if a else 0)
            # the first message after which the chunk exceeds chunk_size closes it
            over = int(np.searchsorted(ends[a:], self._chunk_size - base, side="right")) + a
            b = min(over, n - 1) + 1  # messages [a, b) go into this chunk
            starts = ends[a:b] - sizes[a:b] + base
            self._index.setdefault(channel_id, []).append((logs[a:b], starts))
            self._count(channel_id, b - a, int(logs[a:b].min()), int(logs[a:b].max()))
            self._add(b"".join(itertools.chain.from_iterable(zip(heads[a:b], datas[a:b], strict=True))))
            self._maybe_finalize()
            a = b

    def _maybe_finalize(self) -> None:
        if self._size > self._chunk_size:
            self._finalize()

    def _finalize(self) -> None:
        if self._num == 0:
            return
        self._chunk_count += 1
        data = b"".join(self._parts)
        if self._compression == "lz4":
            compression, packed = "lz4", lz4.frame.compress(data)
        elif self._compression == "zstd":
            compression, packed = "zstd", zstandard.compress(data)
        else:
            compression, packed = "", data
        chunk = Chunk(compression=compression, data=packed, message_start_time=self._c_start,
                      message_end_time=self._c_end, uncompressed_crc=zlib.crc32(data),
                      uncompressed_size=len(data))
        chunk_start = self._pos
        record = _record(chunk)
        self._write(record)
        index_start = self._pos
        offsets: dict[int, int] = {}
        index_parts: list[bytes] = []
        length = 0
        for cid, runs in self._index.items():
            logs = np.concatenate([np.asarray(t, np.uint64) for t, _ in runs])
            where = np.concatenate([np.asarray(o, np.uint64) for _, o in runs])
            pairs = np.empty((logs.shape[0], 2), "<u8")
            pairs[:, 0] = logs
            pairs[:, 1] = where
            body = pairs.tobytes()
            offsets[cid] = index_start + length
            part = _INDEX_HEADER.pack(Opcode.MESSAGE_INDEX, 6 + len(body), cid, len(body)) + body
            index_parts.append(part)
            length += len(part)
        self._write(b"".join(index_parts))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._c_start, message_end_time=self._c_end, chunk_start_offset=chunk_start,
            chunk_length=len(record), message_index_offsets=offsets, message_index_length=length,
            compression=compression, compressed_size=len(packed), uncompressed_size=len(data)))
        self._reset_chunk()

    def flush(self) -> None:
        """Finish the chunk in progress and flush the stream (as ``Writer.flush``)."""
        self._finalize()
        self._stream.flush()

    def finish(self) -> None:
        """The last chunk, the data end, the summary and the footer (as ``Writer.finish``)."""
        self._finalize()
        self._write(_record(DataEnd(0)))
        summary_start = self._pos
        groups: list[tuple[int, list[Any]]] = [
            (Opcode.SCHEMA, list(self._schemas.values())),
            (Opcode.CHANNEL, list(self._channels.values())),
            (Opcode.STATISTICS, [Statistics(
                attachment_count=0, channel_count=len(self._channels),
                channel_message_counts=dict(self._channel_counts), chunk_count=self._chunk_count,
                message_count=self._message_count, message_end_time=self._end_time,
                message_start_time=self._start_time, metadata_count=0, schema_count=len(self._schemas))]),
            (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.ATTACHMENT_INDEX, []),
            (Opcode.METADATA_INDEX, []),
        ]
        parts: list[bytes] = []
        size = 0
        offsets: list[SummaryOffset] = []
        for opcode, records in groups:
            start = size
            for r in records:
                b = _record(r)
                parts.append(b)
                size += len(b)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=size - start))
        summary_offset_start = summary_start + size
        parts += [_record(o) for o in offsets]
        summary = b"".join(parts)
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4,
                                     0 if not summary else summary_start, summary_offset_start), crc)
        self._write(summary)
        self._write(_record(Footer(summary_start=0 if not summary else summary_start,
                                   summary_offset_start=summary_offset_start, summary_crc=crc)))
        self._write(MCAP_MAGIC)


_MSG_HEADER = struct.Struct("<BQHIQQ")
_INDEX_HEADER = struct.Struct("<BQHI")
