"""ROS 2 bags in MCAP (profile ``ros2``, encoding ``cdr``), with no ROS installation needed.

The MCAP records are read and written by :mod:`bha_advisor.bag.mcap_format`. Schemas are the
``.msg`` texts of ``msg_defs/`` with their dependencies appended the way rosbag2 does it
(:func:`bha_advisor.msgs.fields.schema_text`). Each
channel carries the metadata of the ``ros2`` profile as rosbag2 writes it
(:func:`channel_metadata`): ``offered_qos_profiles``, from the one QoS table
(:mod:`bha_advisor.msgs.qos`) or as recorded, and ``topic_type_hash``, the type's RIHS01 hash
(:mod:`bha_advisor.msgs.typehash`).
Messages are encoded by the compiled encoder of :mod:`bha_advisor.msgs.cdr` and decoded by
mcap-ros2-support, both from those schemas; the bytes equal what rclpy serializes but for the
alignment padding, which Fast-CDR leaves uninitialized (``tests/test_bags.py`` checks it).

Reading is sequential and tolerant (:class:`BagRecords`): a truncated file or a damaged
record stops the read with a :class:`BagDamage` that names the file, the byte offset and the
cause, a corrupt chunk is skipped, and every message read before and around them is kept.
:func:`recover` rewrites the readable part into a clean bag.
"""

from __future__ import annotations

import mmap
import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, cast

from mcap.records import Schema as DecoderSchema  # the schema type mcap-ros2-support's decoder takes
from mcap_ros2.decoder import DecoderFactory

from bha_advisor.bag.mcap_format import (
    COMPRESSIONS,
    MAGIC,
    Channel,
    Chunk,
    McapWriter,
    Message,
    MessageRun,
    Schema,
    chunk_content,
    read_summary,
    split_chunk,
    top_records,
)
from bha_advisor.errors import BhaAdvisorError
from bha_advisor.io.atomic import AtomicFile, OutputError, refuse_same_file
from bha_advisor.io.files import InputFileError, open_regular
from bha_advisor.msgs.cdr import compile_encoder
from bha_advisor.msgs.fields import schema_text
from bha_advisor.msgs.qos import QosError, QosSpec, dump_profiles, offered_qos, parse_profiles
from bha_advisor.msgs.typehash import TypeHashError, rihs01

PROFILE = "ros2"
MESSAGE_ENCODING = "cdr"
SCHEMA_ENCODING = "ros2msg"
LIBRARY = "bha_advisor"
DEFAULT_CHUNK_BYTES = 256 * 1024  # bytes of messages per chunk before it is written
QOS_KEY = "offered_qos_profiles"  # channel metadata of the ros2 profile (required)
TYPE_HASH_KEY = "topic_type_hash"  # channel metadata rosbag2 writes: the type's RIHS01 hash


class BagError(BhaAdvisorError):
    """A bag cannot be written or read: names the file and what is wrong."""


@dataclass(frozen=True)
class BagDamage:
    """Where and why a bag stopped being readable."""

    path: str
    offset: int
    reason: str

    def __str__(self) -> str:
        return f"{self.path}: unreadable from byte offset {self.offset}: {self.reason}"


def channel_metadata(type_name: str, schema: str, profiles: Sequence[QosSpec]) -> dict[str, str]:
    """The metadata of a channel, as rosbag2's MCAP storage writes it (both writers use it).

    ``offered_qos_profiles``: the YAML list of the offered profiles; ``topic_type_hash``: the
    RIHS01 hash of the type, left out when the schema does not describe it fully.
    """
    meta = {QOS_KEY: dump_profiles(profiles)}
    try:
        meta[TYPE_HASH_KEY] = rihs01(type_name, schema)
    except TypeHashError:
        pass
    return meta


def recorded_profiles(metadata: Mapping[str, str] | None) -> tuple[QosSpec, ...] | None:
    """The offered profiles a channel's metadata holds, or None (none, or not readable)."""
    if not metadata or QOS_KEY not in metadata:
        return None
    try:
        return parse_profiles(metadata[QOS_KEY]) or None
    except QosError:
        return None


@dataclass
class _Codec:
    schema_name: str
    text: str
    encode: Callable[[Any], bytes] | None = None
    decode: Callable[[bytes], Any] | None = None


_CODECS: dict[str, _Codec] = {}


def _codec(type_name: str, text: str | None = None) -> _Codec:
    key = type_name if text is None else f"{type_name}\0{hash(text)}"
    c = _CODECS.get(key)
    if c is None:
        c = _Codec(type_name, text if text is not None else schema_text(type_name))
        _CODECS[key] = c
    return c


def encode(type_name: str, message: Any) -> bytes:
    """CDR bytes of a message (a dict or an object with the fields) of ``pkg/msg/Name``.

    Uses the compiled encoder of :mod:`bha_advisor.msgs.cdr` (the same bytes as
    mcap-ros2-support's, about ten times faster).
    """
    c = _codec(type_name)
    if c.encode is None:
        c.encode = compile_encoder(type_name, c.text)
    return c.encode(message)


def decode(type_name: str, data: bytes, text: str | None = None) -> Any:
    """The message decoded from CDR bytes (attributes like an rclpy message)."""
    c = _codec(type_name, text)
    if c.decode is None:
        schema = DecoderSchema(id=1, name=type_name, encoding=SCHEMA_ENCODING, data=c.text.encode("utf-8"))
        decoder = DecoderFactory().decoder_for(MESSAGE_ENCODING, schema)  # mcap-ros2-support's public API
        if decoder is None:
            raise BagError(f"mcap-ros2-support has no decoder for {type_name} ({SCHEMA_ENCODING}, "
                           f"{MESSAGE_ENCODING})")
        c.decode = decoder
    return c.decode(data)


class BagWriter:
    """Write a ROS 2 MCAP bag atomically. Use as a context manager, or call :meth:`close`.

    Messages go to a temporary file beside ``path`` (:attr:`partial`); :meth:`close` finishes
    the bag and renames it onto ``path``, :meth:`abort` (or leaving the ``with`` block by an
    exception) removes it, so ``path`` is never half-written and an existing file stays until
    the new one is complete.

    Args:
        path: Output file; an existing file is not overwritten unless ``overwrite``.
        chunk_bytes: Message bytes per chunk before it is written out.
        compression: "zstd", "lz4" or "none".
        inputs: Files this bag is made from; writing onto one of them is refused.
        qos: The offered QoS profiles of some topics (as recorded from the graph); the other
            topics get the table's profile of their type (:func:`bha_advisor.msgs.qos.offered_qos`).
    """

    def __init__(self, path: str | Path, *, chunk_bytes: int = DEFAULT_CHUNK_BYTES,
                 compression: str = "zstd", overwrite: bool = True,
                 inputs: tuple[str | Path, ...] = (),
                 qos: Mapping[str, Sequence[QosSpec]] | None = None) -> None:
        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise BagError(f"{self.path} exists already, not overwriting.")
        if compression not in COMPRESSIONS:
            raise BagError(f"compression {compression!r}: allowed zstd, lz4, none")
        refuse_same_file(inputs, self.path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{self.path}: cannot create its directory: {exc.strerror}") from None
        self._file = AtomicFile(self.path, "wb")
        self.partial = self._file.partial
        self._fh = cast(IO[bytes], self._file.file)
        self._w = McapWriter(self._fh, chunk_bytes, compression)
        self._w.start(profile=PROFILE, library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._schema_texts: dict[str, str] = {}
        self._qos = dict(qos or {})
        self._channels: dict[tuple[str, str], int] = {}
        self._seq: dict[int, int] = {}
        self.count = 0
        self._closed = False

    def _channel(self, topic: str, type_name: str, text: str | None = None,
                 recorded: Mapping[str, str] | None = None) -> int:
        key = (topic, type_name)
        cid = self._channels.get(key)
        if cid is None:
            sid = self._schemas.get(type_name)
            if sid is None:
                body = text if text is not None else schema_text(type_name)
                sid = self._w.register_schema(type_name, SCHEMA_ENCODING, body.encode("utf-8"))
                self._schemas[type_name] = sid
                self._schema_texts[type_name] = body
            profiles = self._qos.get(topic) or recorded_profiles(recorded) or (offered_qos(type_name),)
            meta = channel_metadata(type_name, self._schema_texts[type_name], profiles)
            cid = self._w.register_channel(topic, MESSAGE_ENCODING, sid, meta)
            self._channels[key] = cid
            self._seq[cid] = 0
        return cid

    def write_raw(self, topic: str, type_name: str, data: bytes, log_time_ns: int,
                  publish_time_ns: int | None = None, schema: str | None = None,
                  channel_metadata: Mapping[str, str] | None = None) -> None:
        """Write CDR bytes (for example from an rclpy raw subscription).

        ``schema``: the schema text to register for a new type (default: from msg_defs/),
        and ``channel_metadata``: the source channel's metadata (its readable
        ``offered_qos_profiles`` are kept), for copying messages between bags.
        """
        cid = self._channel(topic, type_name, schema, channel_metadata)
        self._seq[cid] += 1
        self._w.add_message(cid, log_time=int(log_time_ns), data=data,
                            publish_time=int(publish_time_ns if publish_time_ns is not None else log_time_ns),
                            sequence=self._seq[cid])
        self.count += 1

    def write_raw_many(self, topic: str, type_name: str, datas: Sequence[bytes],
                       log_times_ns: Sequence[int] | Any, publish_times_ns: Sequence[int] | Any | None = None,
                       schema: str | None = None) -> None:
        """Write many messages of one topic, in order: the bag is the one :meth:`write_raw` of
        each would write (the same records, sequence numbers and chunks).

        ``log_times_ns`` and ``publish_times_ns`` (default: the log times) are sequences or
        integer numpy arrays of the same length as ``datas``; the records are laid out in bulk.
        """
        n = len(datas)
        logs = log_times_ns
        pubs = log_times_ns if publish_times_ns is None else publish_times_ns
        if len(logs) != n or len(pubs) != n:
            raise BagError(f"write_raw_many: {n} messages, {len(logs)} log times, {len(pubs)} publish times")
        if n == 0:
            return
        cid = self._channel(topic, type_name, schema)
        first = self._seq[cid] + 1
        self._seq[cid] += n
        self._w.add_messages(cid, logs, datas, pubs, range(first, first + n))
        self.count += n

    def write(self, topic: str, type_name: str, message: Any, log_time_ns: int) -> None:
        """Encode and write one message (a dict or an object with the fields)."""
        self.write_raw(topic, type_name, encode(type_name, message), log_time_ns)

    def flush_chunk(self) -> None:
        """Write the open chunk out now and flush the file (bounds what a crash can lose)."""
        if not self._closed:
            self._w.flush()

    def close(self) -> None:
        """Finish the bag and rename it onto :attr:`path`."""
        if not self._closed:
            self._closed = True
            try:
                self._w.finish()
            except BaseException:
                self._file.discard()
                raise
            self._file.commit()

    def abort(self) -> None:
        """Drop what was written; :attr:`path` stays as it was."""
        if not self._closed:
            self._closed = True
            self._file.discard()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


@dataclass(frozen=True)
class BagMessage:
    """One message read from a bag: the raw CDR bytes, decoded on demand.

    ``offset`` is the byte offset of the record holding it (the message, or its chunk).
    """

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    schema: str
    offset: int = 0
    channel_metadata: Mapping[str, str] | None = None

    def decode(self) -> Any:
        return decode(self.type_name, self.data, self.schema)


@dataclass(frozen=True)
class SkippedMessage:
    """A message left out of a read: where it was, on which topic, and why."""

    path: str
    offset: int
    topic: str
    reason: str

    def __str__(self) -> str:
        return f"{self.path}: skipped a message on {self.topic} at byte offset {self.offset}: {self.reason}"


MAX_KEPT_WARNINGS = 20  # damages and skipped messages kept as examples; all are counted
_TYPE_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*/msg/[A-Za-z][A-Za-z0-9_]*$")


@dataclass
class BagReadReport:
    """What a read found: messages, topics, damage and skipped messages.

    ``damage`` is the first damaged region (a record or chunk that cannot be read);
    ``damages`` keeps up to MAX_KEPT_WARNINGS of them and ``damaged_regions`` counts all.
    ``skipped`` counts the messages left out because they cannot be used (unknown channel or
    schema, not CDR, not a ``pkg/msg/Name`` type, or not decodable), with examples.
    """

    path: str
    messages: int = 0
    topics: dict[str, str] = field(default_factory=dict)
    damage: BagDamage | None = None
    complete: bool = False
    damages: list[BagDamage] = field(default_factory=list)
    damaged_regions: int = 0
    skipped: int = 0
    skipped_examples: list[SkippedMessage] = field(default_factory=list)

    def add_damage(self, offset: int, reason: str) -> BagDamage:
        d = BagDamage(self.path, offset, reason)
        if self.damage is None:
            self.damage = d
        self.damaged_regions += 1
        if len(self.damages) < MAX_KEPT_WARNINGS:
            self.damages.append(d)
        return d

    def skip(self, offset: int, topic: str, reason: str) -> SkippedMessage:
        w = SkippedMessage(self.path, offset, topic, reason)
        self.skipped += 1
        if len(self.skipped_examples) < MAX_KEPT_WARNINGS:
            self.skipped_examples.append(w)
        return w

    def warnings(self) -> list[str]:
        """One line per kept damage and skipped message, and a count of those not kept."""
        out = [str(d) for d in self.damages] + [str(w) for w in self.skipped_examples]
        more = (self.damaged_regions - len(self.damages)) + (self.skipped - len(self.skipped_examples))
        if more > 0:
            out.append(f"{self.path}: {more} more damaged regions or skipped messages not listed")
        return out


def why(exc: BaseException) -> str:
    """``Type: message`` of an exception, the message cut to 200 characters."""
    text = str(exc).strip()
    text = text if len(text) <= 200 else text[:200] + "..."
    name = type(exc).__name__
    if name == "error":  # struct.error, zlib.error: name the module
        name = f"{type(exc).__module__}.error"
    return f"{name}: {text}" if text else name


@dataclass(frozen=True)
class Usable:
    """A channel whose messages can be read: its topic, type and schema text."""

    topic: str
    type_name: str
    schema: str
    metadata: Mapping[str, str]


@dataclass(frozen=True)
class Unusable:
    """A channel whose messages are skipped, and why (``known``: the channel is defined)."""

    topic: str
    reason: str
    known: bool


class BagRecords:
    """The records of an open bag, walked once in file order with the damage reported.

    :meth:`runs` gives the messages, chunk by chunk (a :class:`MessageRun` of the chunk's
    records between two definitions) or one by one (a :class:`Message` outside chunks), each
    with the byte offset of its top-level record; the schemas and channels met on the way
    (and those of an intact summary, which let the chunks after a damaged definition be read)
    are applied as they come, and :meth:`channel` tells whether a channel's messages can be
    used. A damaged record ends the walk (its framing is lost); a chunk that fails its CRC
    or cannot be decompressed or cut into records is skipped. Each is a :class:`BagDamage` in
    the report; ``report.complete`` is True only for an undamaged file read to its footer.
    """

    def __init__(self, buf: Any, report: BagReadReport) -> None:
        self._buf = buf
        self.report = report
        summary = read_summary(buf)
        self._schemas: dict[int, Schema] = dict(summary.schemas)
        self._channels: dict[int, Channel] = dict(summary.channels)
        self._usable: dict[int, Usable | Unusable] = {}

    def define(self, r: Schema | Channel) -> None:
        if isinstance(r, Schema):
            self._schemas[r.id] = r
        else:
            self._channels[r.id] = r
            sc = self._schemas.get(r.schema_id)
            if sc is not None:
                self.report.topics[r.topic] = sc.name
        self._usable.clear()

    def runs(self) -> Iterator[tuple[int, MessageRun | Message]]:
        rep = self.report
        offset = len(MAGIC)
        records = top_records(self._buf)
        while True:
            try:
                item = next(records, None)
            except Exception as exc:  # whatever a damaged record provokes: the framing is lost
                rep.add_damage(offset, why(exc))
                return
            if item is None:
                rep.complete = rep.damage is None
                return
            offset, end, record = item
            if isinstance(record, Chunk):
                try:
                    inner = split_chunk(chunk_content(record))
                except Exception as exc:  # a corrupt chunk: skip it, the framing is intact
                    rep.add_damage(offset, f"corrupt chunk: {why(exc)}")
                    inner = []
                for r in inner:
                    if isinstance(r, MessageRun):
                        yield offset, r
                    else:
                        self.define(r)
            elif isinstance(record, Message):
                yield offset, record
            elif record is not None:
                self.define(record)
            offset = end

    def channel(self, channel_id: int) -> Usable | Unusable:
        """Whether the messages of a channel can be used (cached until a definition comes)."""
        u = self._usable.get(channel_id)
        if u is None:
            u = self._usable[channel_id] = self._resolve(channel_id)
        return u

    def _resolve(self, channel_id: int) -> Usable | Unusable:
        ch = self._channels.get(channel_id)
        if ch is None:
            return Unusable(f"<channel {channel_id}>", f"unknown channel id {channel_id}", False)
        sc = self._schemas.get(ch.schema_id)
        problem = ""
        text = ""
        if sc is None:
            problem = ("no schema (schema id 0)" if ch.schema_id == 0
                       else f"unknown schema id {ch.schema_id}")
        elif ch.message_encoding != MESSAGE_ENCODING:
            problem = f"message encoding {ch.message_encoding!r} (only {MESSAGE_ENCODING!r} is read)"
        elif sc.encoding != SCHEMA_ENCODING:
            problem = f"schema encoding {sc.encoding!r} (only {SCHEMA_ENCODING!r} is read)"
        elif not _TYPE_NAME.match(sc.name):
            problem = f"type name {sc.name[:80]!r} is not pkg/msg/Name"
        else:
            try:
                text = sc.data.decode("utf-8")
            except UnicodeDecodeError:
                problem = "schema text is not UTF-8"
            else:
                if not text.strip():
                    problem = "empty schema text"
        if problem or sc is None:
            return Unusable(ch.topic, problem, True)
        return Usable(ch.topic, sc.name, text, ch.metadata)


def open_bag(path: str | Path) -> tuple[Any, Any]:
    """The open file and a read-only memory map of a bag (close the map, then the file).

    Raises:
        BagError: the file cannot be opened, is not a regular file (a FIFO is refused, never
            waited on) or is not an MCAP file at all.
    """
    p = Path(path)
    try:
        fh = open_regular(p, "bag")
    except InputFileError as exc:
        raise BagError(f"{p}: cannot be opened: {exc.reason}") from None
    except OSError as exc:
        raise BagError(f"{p}: cannot be opened: {exc.strerror}") from None
    try:
        if fh.read(len(MAGIC)) != MAGIC:
            raise BagError(f"{p}: not an MCAP file (no MCAP magic at the start)")
        return fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    except BaseException:
        fh.close()
        raise


def read_messages(path: str | Path, report: BagReadReport | None = None,
                  topics: set[str] | None = None) -> Iterator[BagMessage]:
    """Yield the messages of a bag in file order; tolerate damage and crafted records.

    The walk of :class:`BagRecords`: the damage goes to ``report`` with its byte offset.
    Messages that cannot be used (no or unknown schema or channel, an encoding other than
    ``cdr``, a type name that is not ``pkg/msg/Name``) are skipped and counted in ``report``
    with their topic and offset; with ``topics``, the messages of other (defined) channels
    are left out.

    Raises:
        BagError: the file cannot be opened, is not a regular file or is not an MCAP file.
    """
    rep = report if report is not None else BagReadReport(str(path))
    fh, buf = open_bag(path)
    with fh, buf:
        bag = BagRecords(buf, rep)
        for offset, run in bag.runs():
            for r in run.messages() if isinstance(run, MessageRun) else (run,):
                u = bag.channel(r.channel_id)
                if isinstance(u, Unusable):
                    if not u.known or topics is None or u.topic in topics:
                        rep.skip(offset, u.topic, u.reason)
                    continue
                if topics is not None and u.topic not in topics:
                    continue
                rep.messages += 1
                yield BagMessage(u.topic, u.type_name, r.log_time, r.publish_time, r.data, u.schema, offset,
                                 u.metadata)


def read_all(path: str | Path) -> tuple[list[BagMessage], BagReadReport]:
    """Every readable message and the read report."""
    rep = BagReadReport(str(path))
    msgs = list(read_messages(path, rep))
    return msgs, rep


def recover(src: str | Path, dst: str | Path) -> BagReadReport:
    """Copy every usable message of a damaged bag into a clean bag at ``dst``.

    A message is copied when its record is readable and it decodes with its own schema;
    the others are skipped and counted in the report. ``dst`` is written atomically and may
    not be ``src``.
    """
    rep = BagReadReport(str(src))
    with BagWriter(dst, inputs=(src,)) as w:
        for m in read_messages(src, rep):
            try:
                m.decode()
            except Exception as exc:  # a crafted payload or schema: whatever the decoder raises
                rep.skip(m.offset, m.topic, f"cannot be decoded as {m.type_name}: {why(exc)}")
                rep.messages -= 1
                continue
            w.write_raw(m.topic, m.type_name, m.data, m.log_time_ns, m.publish_time_ns, m.schema,
                        m.channel_metadata)
    return rep
