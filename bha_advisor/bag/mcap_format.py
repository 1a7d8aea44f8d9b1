"""The MCAP file format (https://mcap.dev/spec), read and written here and nowhere else.

Reading is bounded and tolerant: :func:`top_records` walks the top-level records of a file
held in memory (every length checked against the file), :func:`chunk_content` decompresses
and checks a chunk, :func:`split_chunk` cuts its records, and :func:`read_summary` reads the
schemas and channels of an intact summary section. Whatever is wrong with the bytes raises a
:class:`McapFormatError` (:class:`EndOfFileError` for a record that runs past the end) naming the
cause; the caller decides what a damaged region means (:mod:`bha_advisor.bag.bags`).

Writing (:class:`McapWriter`) produces a chunked file with message indexes, the schemas and
channels repeated in the summary, statistics, chunk indexes, summary offsets, chunk and
summary CRCs and no data-section CRC: the layout of ``mcap.writer.Writer``'s defaults, byte for
byte for the same calls (``tests/test_bulk_io.py`` compares them; rosbags and the mcap
library read the files in the tests). :meth:`McapWriter.add_messages` lays out a run of
messages of one channel with numpy.
"""

from __future__ import annotations

import enum
import itertools
import struct
import zlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import lz4.frame  # type: ignore[import-untyped]
import numpy as np
import zstandard

MAGIC = b"\x89MCAP0\r\n"
MAX_CHUNK_UNCOMPRESSED_BYTES = 1 << 30  # a chunk claiming more than 1 GiB is damage, not data
COMPRESSIONS = ("zstd", "lz4", "none")  # what the writer offers ("none" is written as "")


class Op(enum.IntEnum):
    """Record opcodes."""

    HEADER = 0x01
    FOOTER = 0x02
    SCHEMA = 0x03
    CHANNEL = 0x04
    MESSAGE = 0x05
    CHUNK = 0x06
    MESSAGE_INDEX = 0x07
    CHUNK_INDEX = 0x08
    ATTACHMENT = 0x09
    ATTACHMENT_INDEX = 0x0A
    STATISTICS = 0x0B
    METADATA = 0x0C
    METADATA_INDEX = 0x0D
    SUMMARY_OFFSET = 0x0E
    DATA_END = 0x0F


_REC = struct.Struct("<BQ")  # opcode, body length
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_MSG = struct.Struct("<HIQQ")  # Message: channel id, sequence, log time, publish time
MESSAGE_HEAD = _MSG.size  # 22 bytes before a Message's data
_CHUNK = struct.Struct("<QQQI")  # Chunk: start time, end time, uncompressed size, uncompressed crc
_FOOTER = struct.Struct("<QQI")  # Footer: summary start, summary offset start, summary crc
_FOOTER_RECORD = _REC.size + _FOOTER.size


class McapFormatError(Exception):
    """The bytes are not a valid MCAP record where one is expected."""


class EndOfFileError(McapFormatError):
    """A record runs past the end of the file (a truncated file, or a damaged length)."""


@dataclass(frozen=True, slots=True)
class Schema:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True, slots=True)
class Channel:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Message:
    channel_id: int
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


@dataclass(frozen=True, slots=True)
class Chunk:
    """A chunk record as stored: its records still compressed."""

    message_start_time: int
    message_end_time: int
    uncompressed_size: int
    uncompressed_crc: int
    compression: str
    data: bytes


@dataclass(frozen=True, slots=True)
class MessageRun:
    """Consecutive Message records of a chunk: the body offsets and lengths in ``raw``."""

    raw: bytes
    starts: list[int]
    lengths: list[int]

    def messages(self) -> list[Message]:
        raw, out = self.raw, []
        for p, n in zip(self.starts, self.lengths, strict=True):
            c, seq, log_t, pub_t = _MSG.unpack_from(raw, p)
            out.append(Message(c, seq, log_t, pub_t, raw[p + MESSAGE_HEAD:p + n]))
        return out


class _Fields:
    """Reads the fields of one record body; a field past the body raises McapFormatError."""

    __slots__ = ("buf", "end", "pos")

    def __init__(self, buf: Any, start: int, end: int) -> None:
        self.buf, self.pos, self.end = buf, start, end

    def take(self, n: int) -> int:
        p = self.pos
        if n < 0 or p + n > self.end:
            raise McapFormatError(f"a field of {n} bytes at byte {p} runs past its record "
                                  f"(ends at {self.end})")
        self.pos = p + n
        return p

    def u16(self) -> int:
        return int(_U16.unpack_from(self.buf, self.take(2))[0])

    def u32(self) -> int:
        return int(_U32.unpack_from(self.buf, self.take(4))[0])

    def u64(self) -> int:
        return int(_U64.unpack_from(self.buf, self.take(8))[0])

    def raw(self, n: int) -> bytes:
        p = self.take(n)
        return bytes(self.buf[p:p + n])

    def string(self) -> str:
        data = self.raw(self.u32())
        try:
            return data.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise McapFormatError(f"a string field is not UTF-8 ({exc.reason})") from None

    def string_map(self) -> dict[str, str]:
        end = self.take(self.u32())
        inner = _Fields(self.buf, end, self.pos)
        out = {}
        while inner.pos < inner.end:
            key = inner.string()
            out[key] = inner.string()
        return out


def _schema(f: _Fields) -> Schema:
    sid = f.u16()
    name = f.string()
    encoding = f.string()
    return Schema(sid, name, encoding, f.raw(f.u32()))


def _channel(f: _Fields) -> Channel:
    cid = f.u16()
    schema_id = f.u16()
    topic = f.string()
    encoding = f.string()
    return Channel(cid, schema_id, topic, encoding, f.string_map())


def _chunk(f: _Fields) -> Chunk:
    start, end, usize, crc = _CHUNK.unpack_from(f.buf, f.take(_CHUNK.size))
    compression = f.string()
    return Chunk(start, end, usize, crc, compression, f.raw(f.u64()))


def _message(buf: Any, body: int, length: int) -> Message:
    if length < MESSAGE_HEAD:
        raise McapFormatError(f"a message record of {length} bytes (at least {MESSAGE_HEAD})")
    c, seq, log_t, pub_t = _MSG.unpack_from(buf, body)
    return Message(c, seq, log_t, pub_t, bytes(buf[body + MESSAGE_HEAD:body + length]))


def _record_at(buf: Any, p: int, size: int) -> tuple[int, int, int]:
    """(opcode, body start, body end) of the record at ``p``; EndOfFileError if it runs past ``size``."""
    if p + _REC.size > size:
        raise EndOfFileError(f"a record header at byte {p} runs past the end ({size} bytes)")
    op, length = _REC.unpack_from(buf, p)
    body = p + _REC.size
    if length > size - body:
        raise EndOfFileError(f"a record of {length} bytes at byte {p} runs past the end ({size} bytes)")
    return op, body, body + length


Record = Schema | Channel | Message | Chunk


def top_records(buf: Any) -> Iterator[tuple[int, int, Record | None]]:
    """(offset, end offset, record) of every top-level record after the magic, in file order.

    Schema, Channel, Message and Chunk records are parsed; other records are checked for
    length only and given as None. The walk ends at the footer followed by the closing
    magic. Raises McapFormatError at the first record that cannot be read, which starts at
    the end offset of the last record given (or right after the magic).

    The caller checks the opening magic. ``buf`` is bytes-like (an mmap of the file).
    """
    size = len(buf)
    p = len(MAGIC)
    while True:
        op, body, end = _record_at(buf, p, size)
        f = _Fields(buf, body, end)
        record: Record | None = None
        if op == Op.SCHEMA:
            record = _schema(f)
        elif op == Op.CHANNEL:
            record = _channel(f)
        elif op == Op.MESSAGE:
            record = _message(buf, body, end - body)
        elif op == Op.CHUNK:
            record = _chunk(f)
        elif op == Op.DATA_END:
            crc = f.u32()
            if crc != 0:
                with memoryview(buf) as view:  # no copy of the data section
                    got = zlib.crc32(view[:p])
                if got != crc:
                    raise McapFormatError(f"data section CRC mismatch (stored {crc:#010x}, "
                                          f"computed {got:#010x})")
        elif op == Op.FOOTER:
            _FOOTER.unpack_from(buf, f.take(_FOOTER.size))
            if bytes(buf[end:end + len(MAGIC)]) != MAGIC:
                raise McapFormatError("no closing magic after the footer")
            yield p, end + len(MAGIC), None
            return
        yield p, end, record
        p = end


def chunk_content(chunk: Chunk) -> bytes:
    """The decompressed records of a chunk, checked against its size and CRC."""
    usize = chunk.uncompressed_size
    if usize > MAX_CHUNK_UNCOMPRESSED_BYTES:
        raise McapFormatError(f"chunk claims {usize} uncompressed bytes "
                              f"(limit {MAX_CHUNK_UNCOMPRESSED_BYTES})")
    if chunk.compression == "zstd":
        try:
            raw: bytes = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=usize)
        except zstandard.ZstdError as exc:
            raise McapFormatError(f"zstd: {exc}") from None
    elif chunk.compression == "lz4":
        try:
            raw = lz4.frame.decompress(chunk.data)
        except RuntimeError as exc:
            raise McapFormatError(f"lz4: {exc}") from None
    elif chunk.compression == "":
        raw = chunk.data
    else:
        raise McapFormatError(f"unknown chunk compression {chunk.compression[:40]!r}")
    if len(raw) != usize:
        raise McapFormatError(f"chunk holds {len(raw)} bytes, its record says {usize}")
    if chunk.uncompressed_crc != 0 and zlib.crc32(raw) != chunk.uncompressed_crc:
        raise McapFormatError(f"chunk CRC mismatch (stored {chunk.uncompressed_crc:#010x}, "
                              f"computed {zlib.crc32(raw):#010x})")
    return raw


def split_chunk(raw: bytes) -> list[Schema | Channel | MessageRun]:
    """The records of a decompressed chunk, in order: definitions and runs of messages.

    Records of other kinds are skipped by their length. Raises McapFormatError if a record
    does not fit the chunk or its fields do not fit the record.
    """
    n = len(raw)
    p = 0
    out: list[Schema | Channel | MessageRun] = []
    starts: list[int] = []
    lengths: list[int] = []
    unpack = _REC.unpack_from
    while p < n:
        if p + _REC.size > n:
            raise McapFormatError(f"a record header at chunk byte {p} runs past the chunk ({n} bytes)")
        op, length = unpack(raw, p)
        body = p + _REC.size
        end = body + length
        if end > n:
            raise McapFormatError(f"a record of {length} bytes at chunk byte {p} runs past the chunk")
        if op == Op.MESSAGE:
            if length < MESSAGE_HEAD:
                raise McapFormatError(f"a message record of {length} bytes (at least {MESSAGE_HEAD})")
            starts.append(body)
            lengths.append(length)
        elif op in (Op.SCHEMA, Op.CHANNEL):
            if starts:
                out.append(MessageRun(raw, starts, lengths))
                starts, lengths = [], []
            f = _Fields(raw, body, end)
            out.append(_schema(f) if op == Op.SCHEMA else _channel(f))
        p = end
    if starts:
        out.append(MessageRun(raw, starts, lengths))
    return out


@dataclass(frozen=True, slots=True)
class Statistics:
    message_count: int
    message_start_time: int
    message_end_time: int
    channel_message_counts: dict[int, int]


@dataclass(frozen=True)
class Summary:
    """The schemas, channels and statistics of a file's summary section."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    statistics: Statistics | None = None


def _statistics(f: _Fields) -> Statistics:
    count = f.u64()
    f.take(2 + 4 * 4)  # schema, channel, attachment, metadata and chunk counts
    start, end = f.u64(), f.u64()
    table = f.take(f.u32())
    counts = {}
    for k in range(table, f.pos, 10):
        if k + 10 > f.pos:
            raise McapFormatError("statistics: a channel count runs past its map")
        cid, n = struct.unpack_from("<HQ", f.buf, k)
        counts[cid] = n
    return Statistics(count, start, end, counts)


def read_summary(buf: Any) -> Summary:
    """The summary section, if the file has an intact one (else an empty Summary).

    An intact one: the closing magic, a footer before it pointing at a summary section whose
    CRC (when not 0) matches, every record of it readable.
    """
    size = len(buf)
    at = size - len(MAGIC) - _FOOTER_RECORD
    if at < len(MAGIC) or bytes(buf[size - len(MAGIC):]) != MAGIC:
        return Summary()
    op, length = _REC.unpack_from(buf, at)
    if op != Op.FOOTER or length != _FOOTER.size:
        return Summary()
    start, _, crc = _FOOTER.unpack_from(buf, at + _REC.size)
    if start == 0 or not len(MAGIC) <= start <= at:
        return Summary()
    if crc != 0 and zlib.crc32(bytes(buf[at:at + _REC.size + 16]), zlib.crc32(bytes(buf[start:at]))) != crc:
        return Summary()
    out = Summary()
    stats = None
    p = start
    try:
        while p < at:
            op, body, end = _record_at(buf, p, at)
            f = _Fields(buf, body, end)
            if op == Op.SCHEMA:
                s = _schema(f)
                out.schemas[s.id] = s
            elif op == Op.CHANNEL:
                c = _channel(f)
                out.channels[c.id] = c
            elif op == Op.STATISTICS:
                stats = _statistics(f)
            p = end
    except McapFormatError:
        return Summary()
    return Summary(out.schemas, out.channels, stats)


# -- writing --------------------------------------------------------------------------------

def _string(s: str) -> bytes:
    b = s.encode("utf-8")
    return _U32.pack(len(b)) + b


def _string_map(m: dict[str, str]) -> bytes:
    body = b"".join(_string(k) + _string(v) for k, v in m.items())
    return _U32.pack(len(body)) + body


def _record(op: int, body: bytes) -> bytes:
    return _REC.pack(op, len(body)) + body


def _schema_record(s: Schema) -> bytes:
    return _record(Op.SCHEMA, _U16.pack(s.id) + _string(s.name) + _string(s.encoding)
                   + _U32.pack(len(s.data)) + s.data)


def _channel_record(c: Channel) -> bytes:
    return _record(Op.CHANNEL, struct.pack("<HH", c.id, c.schema_id) + _string(c.topic)
                   + _string(c.message_encoding) + _string_map(c.metadata))


@dataclass
class _ChunkIndex:
    start_time: int
    end_time: int
    offset: int
    length: int
    index_offsets: dict[int, int]
    index_length: int
    compression: str
    compressed_size: int
    uncompressed_size: int

    def record(self) -> bytes:
        offsets = b"".join(struct.pack("<HQ", k, v) for k, v in self.index_offsets.items())
        return _record(Op.CHUNK_INDEX, struct.pack("<QQQQ", self.start_time, self.end_time, self.offset,
                                                   self.length) + _U32.pack(len(offsets)) + offsets
                       + _U64.pack(self.index_length) + _string(self.compression)
                       + struct.pack("<QQ", self.compressed_size, self.uncompressed_size))


_MSG_RECORD = np.dtype({"names": ["op", "length", "channel", "sequence", "log", "publish"],
                        "formats": ["u1", "<u8", "<u2", "<u4", "<u8", "<u8"],
                        "offsets": [0, 1, 9, 11, 15, 23], "itemsize": 31})
_MSG_HEADER = struct.Struct("<BQHIQQ")
_INDEX_HEADER = struct.Struct("<BQHI")


class McapWriter:
    """Writes an MCAP file to a binary stream: chunked, indexed, with a summary.

    The calls are those of ``mcap.writer.Writer``: :meth:`start`, :meth:`register_schema`,
    :meth:`register_channel`, :meth:`add_message` (and :meth:`add_messages` for a run of one
    channel), :meth:`flush`, :meth:`finish`. A chunk is closed when its records exceed
    ``chunk_size`` bytes.
    """

    def __init__(self, stream: Any, chunk_size: int, compression: str) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression {compression!r}: allowed {', '.join(COMPRESSIONS)}")
        self._stream = stream
        self._chunk_size = chunk_size
        self._compression = compression
        self._pos = 0  # bytes written to the stream
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk_indexes: list[_ChunkIndex] = []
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
        self._write(MAGIC)
        self._write(_record(Op.HEADER, _string(profile) + _string(library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        schema = Schema(sid, name, encoding, data)
        self._schemas[sid] = schema
        self._add(_schema_record(schema))
        self._maybe_finalize()
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] | None = None) -> int:
        cid = len(self._channels) + 1
        channel = Channel(cid, schema_id, topic, message_encoding, dict(metadata or {}))
        self._channels[cid] = channel
        self._add(_channel_record(channel))
        self._maybe_finalize()
        return cid

    def _count(self, channel_id: int, k: int, lo: int, hi: int) -> None:
        """Statistics and chunk times for ``k`` messages with log times in [lo, hi]."""
        self._start_time = lo if self._message_count == 0 else min(self._start_time, lo)
        self._end_time = max(self._end_time, hi)
        self._channel_counts[channel_id] = self._channel_counts.get(channel_id, 0) + k
        self._message_count += k
        self._c_start = lo if self._num == 0 else min(self._c_start, lo)
        self._c_end = max(self._c_end, hi)
        self._num += k

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        """One message; a field out of its range (a negative time) raises struct.error."""
        record = _MSG_HEADER.pack(Op.MESSAGE, MESSAGE_HEAD + len(data), channel_id, sequence, log_time,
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
        :meth:`add_message`, which raises.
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
        if not regular:  # the per-message path raises (or writes) field by field
            for t, d, p, q in zip(log_times, datas, publish_times, sequences, strict=True):
                self.add_message(channel_id, int(t), d, int(p), int(q))
            return
        lengths = np.fromiter(map(len, datas), np.int64, n)
        head = np.zeros(n, _MSG_RECORD)
        head["op"] = Op.MESSAGE
        head["length"] = lengths + MESSAGE_HEAD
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
        chunk_start = self._pos
        record = _record(Op.CHUNK, _CHUNK.pack(self._c_start, self._c_end, len(data), zlib.crc32(data))
                         + _string(compression) + _U64.pack(len(packed)) + packed)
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
            part = _INDEX_HEADER.pack(Op.MESSAGE_INDEX, 6 + len(body), cid, len(body)) + body
            index_parts.append(part)
            length += len(part)
        self._write(b"".join(index_parts))
        self._chunk_indexes.append(_ChunkIndex(self._c_start, self._c_end, chunk_start, len(record), offsets,
                                               length, compression, len(packed), len(data)))
        self._reset_chunk()

    def flush(self) -> None:
        """Finish the chunk in progress and flush the stream."""
        self._finalize()
        self._stream.flush()

    def _statistics(self) -> bytes:
        counts = b"".join(struct.pack("<HQ", k, v) for k, v in self._channel_counts.items())
        body = struct.pack("<QHIIIIQQ", self._message_count, len(self._schemas), len(self._channels), 0, 0,
                           self._chunk_count, self._start_time, self._end_time)
        return _record(Op.STATISTICS, body + _U32.pack(len(counts)) + counts)

    def finish(self) -> None:
        """The last chunk, the data end, the summary and the footer."""
        self._finalize()
        self._write(_record(Op.DATA_END, _U32.pack(0)))
        summary_start = self._pos
        groups: list[tuple[int, list[bytes]]] = [
            (Op.SCHEMA, [_schema_record(s) for s in self._schemas.values()]),
            (Op.CHANNEL, [_channel_record(c) for c in self._channels.values()]),
            (Op.STATISTICS, [self._statistics()]),
            (Op.CHUNK_INDEX, [c.record() for c in self._chunk_indexes]),
            (Op.ATTACHMENT_INDEX, []),
            (Op.METADATA_INDEX, []),
        ]
        parts: list[bytes] = []
        size = 0
        offsets: list[bytes] = []
        for opcode, records in groups:
            start = size
            parts += records
            size += sum(map(len, records))
            offsets.append(_record(Op.SUMMARY_OFFSET, struct.pack("<BQQ", opcode, summary_start + start,
                                                                  size - start)))
        summary_offset_start = summary_start + size
        summary = b"".join(parts + offsets)
        footer_head = _REC.pack(Op.FOOTER, _FOOTER.size) + struct.pack("<QQ", summary_start,
                                                                       summary_offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        self._write(summary)
        self._write(footer_head + _U32.pack(crc))
        self._write(MAGIC)
