"""ROS 2 bags in MCAP (profile ``ros2``, encoding ``cdr``), with no ROS installation needed.

Schemas are the ``.msg`` texts of ``msg_defs/`` with their dependencies appended the way
rosbag2 does it (a line of 80 ``=``, then ``MSG: pkg/Name`` and that message's text).
Messages are encoded by the compiled encoder of :mod:`bha_advisor.io.cdr` and decoded by
mcap-ros2-support, both from those schemas; the bytes equal what rclpy serializes but for the
alignment padding, which Fast-CDR leaves uninitialized (``tests/test_bags.py`` checks it).

Reading is sequential and tolerant: a truncated file or a corrupt chunk stops the read with a
:class:`BagDamage` that names the file, the byte offset and the cause, and every message read
before it is kept. :func:`recover` rewrites the readable part into a clean bag.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Footer, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_ros2._dynamic import generate_dynamic

from bha_advisor.errors import BhaAdvisorError
from bha_advisor.io.cdr import compile_encoder

PROFILE = "ros2"
MESSAGE_ENCODING = "cdr"
SCHEMA_ENCODING = "ros2msg"
SEPARATOR = "=" * 80
LIBRARY = "bha_advisor"
DEFAULT_CHUNK_BYTES = 256 * 1024  # bytes of messages per chunk before it is written
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
               "uint32", "int64", "uint64", "string", "wstring"}


def _msg_search_path() -> list[Path]:
    here = Path(__file__).resolve().parents[1]  # the bha_advisor package
    roots = [here.parent / "msg_defs", Path(sys.prefix) / "share" / "bha_advisor" / "msg_defs"]
    out = []
    for root in roots:
        out += [root, root / "deps"]
    out.append(Path(sys.prefix) / "share")  # installed ROS packages, for other types (recorder)
    return [p for p in out if p.is_dir()]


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


def msg_text(type_name: str) -> str:
    """The .msg text of ``pkg/msg/Name`` (or ``pkg/Name``) from the search path.

    Raises:
        BagError: the definition is nowhere on the search path.
    """
    pkg, _, name = _split(type_name)
    for root in _msg_search_path():
        p = root / pkg / "msg" / f"{name}.msg"
        if p.is_file():
            return p.read_text(encoding="utf-8")
    raise BagError(f"no definition of {type_name} in {[str(p) for p in _msg_search_path()]}")


def _split(type_name: str) -> tuple[str, str, str]:
    parts = type_name.split("/")
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    raise BagError(f"type name {type_name!r} is not pkg/msg/Name")


def _dependencies(pkg: str, text: str) -> list[str]:
    deps = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        ftype = parts[0]
        if len(parts) > 1 and ("=" in parts[1] or (len(parts) > 2 and parts[2].startswith("="))):
            continue  # a constant
        base = re.sub(r"\[.*\]$", "", ftype)
        base = re.sub(r"<=\d+$", "", base)
        if base in _PRIMITIVES or base.startswith("string<=") or base.startswith("wstring<="):
            continue
        deps.append(base if "/" in base else f"{pkg}/{base}")
    return deps


def schema_text(type_name: str) -> str:
    """The rosbag2-style schema: the message's .msg text with its dependencies appended."""
    pkg, _, name = _split(type_name)
    root_text = msg_text(type_name)
    parts = [root_text.rstrip("\n")]
    seen = {f"{pkg}/{name}"}
    queue = _dependencies(pkg, root_text)
    while queue:
        dep = queue.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        dpkg, _, dname = _split(dep)
        text = msg_text(dep)
        parts.append(f"{SEPARATOR}\nMSG: {dpkg}/{dname}\n{text.rstrip(chr(10))}")
        queue.extend(_dependencies(dpkg, text))
    return "\n".join(parts) + "\n"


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

    Uses the compiled encoder of :mod:`bha_advisor.io.cdr` (the same bytes as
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
        c.decode = generate_dynamic(type_name, c.text)[type_name]
    return c.decode(data)


class BagWriter:
    """Write a ROS 2 MCAP bag. Use as a context manager, or call :meth:`close`.

    Args:
        path: Output file; an existing file is not overwritten unless ``overwrite``.
        chunk_bytes: Message bytes per chunk before it is written out.
        compression: "zstd", "lz4" or "none".
    """

    def __init__(self, path: str | Path, *, chunk_bytes: int = DEFAULT_CHUNK_BYTES,
                 compression: str = "zstd", overwrite: bool = True) -> None:
        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise BagError(f"{self.path} exists already, not overwriting.")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh: IO[bytes] = open(self.path, "wb")
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in comp:
            raise BagError(f"compression {compression!r}: allowed zstd, lz4, none")
        self._w = McapWriter(self._fh, chunk_size=chunk_bytes, compression=comp[compression])
        self._w.start(profile=PROFILE, library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self._seq: dict[int, int] = {}
        self.count = 0
        self._closed = False

    def _channel(self, topic: str, type_name: str, text: str | None = None) -> int:
        key = (topic, type_name)
        cid = self._channels.get(key)
        if cid is None:
            sid = self._schemas.get(type_name)
            if sid is None:
                body = text if text is not None else schema_text(type_name)
                sid = self._w.register_schema(type_name, SCHEMA_ENCODING, body.encode("utf-8"))
                self._schemas[type_name] = sid
            cid = self._w.register_channel(topic, MESSAGE_ENCODING, sid)
            self._channels[key] = cid
            self._seq[cid] = 0
        return cid

    def write_raw(self, topic: str, type_name: str, data: bytes, log_time_ns: int,
                  publish_time_ns: int | None = None, schema: str | None = None) -> None:
        """Write CDR bytes (for example from an rclpy raw subscription).

        ``schema``: the schema text to register for a new type (default: from msg_defs/),
        for copying messages between bags with their own schemas.
        """
        cid = self._channel(topic, type_name, schema)
        self._seq[cid] += 1
        self._w.add_message(cid, log_time=int(log_time_ns), data=data,
                            publish_time=int(publish_time_ns if publish_time_ns is not None else log_time_ns),
                            sequence=self._seq[cid])
        self.count += 1

    def write(self, topic: str, type_name: str, message: Any, log_time_ns: int) -> None:
        """Encode and write one message (a dict or an object with the fields)."""
        self.write_raw(topic, type_name, encode(type_name, message), log_time_ns)

    def flush_chunk(self) -> None:
        """Write the open chunk out now and flush the file (bounds what a crash can lose)."""
        finalize = getattr(self._w, "_Writer__finalize_chunk", None)  # mcap < 2 has no public call
        if finalize is not None:
            finalize()
        self._fh.flush()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._w.finish()  # type: ignore[no-untyped-call]
            self._fh.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class BagMessage:
    """One message read from a bag: the raw CDR bytes, decoded on demand."""

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    schema: str

    def decode(self) -> Any:
        return decode(self.type_name, self.data, self.schema)


@dataclass
class BagReadReport:
    """What a read found: message count, topics, and the damage if any."""

    path: str
    messages: int = 0
    topics: dict[str, str] = field(default_factory=dict)
    damage: BagDamage | None = None
    complete: bool = False


def read_messages(path: str | Path, report: BagReadReport | None = None,
                  topics: set[str] | None = None) -> Iterator[BagMessage]:
    """Yield the messages of a bag in file order; stop cleanly at damage.

    A truncated file or a corrupt chunk ends the iteration; ``report.damage`` then names the
    byte offset and the cause, and ``report.complete`` stays False.

    Raises:
        BagError: the file cannot be opened or is not an MCAP file at all.
    """
    p = Path(path)
    rep = report if report is not None else BagReadReport(str(p))
    try:
        fh = open(p, "rb")
    except OSError as exc:
        raise BagError(f"{p}: cannot be opened: {exc.strerror}") from None
    with fh:
        reader = StreamReader(fh, emit_chunks=True, validate_crcs=True)
        stream = reader._stream  # ReadDataStream: its byte count gives the damage offset
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        offset = 0
        records = reader.records
        while True:
            offset = stream.count
            try:
                record = next(records)
            except StopIteration:
                rep.complete = True
                return
            except (McapError, ValueError, EOFError, OSError, KeyError) as exc:
                if offset == 0:
                    raise BagError(f"{p}: not an MCAP file ({type(exc).__name__}: {exc})") from None
                rep.damage = BagDamage(str(p), offset, f"{type(exc).__name__}: {exc}".strip(": "))
                return
            inner: list[Any]
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except Exception as exc:  # corrupt/undecompressable chunk: stop here
                    rep.damage = BagDamage(str(p), offset, f"corrupt chunk: {type(exc).__name__}: {exc}")
                    return
            else:
                inner = [record]
            for r in inner:
                if isinstance(r, Schema):
                    schemas[r.id] = r
                elif isinstance(r, Channel):
                    channels[r.id] = r
                    if r.schema_id in schemas:
                        rep.topics[r.topic] = schemas[r.schema_id].name
                elif isinstance(r, Message):
                    ch = channels.get(r.channel_id)
                    if ch is None:
                        continue
                    sc = schemas[ch.schema_id]
                    if topics is not None and ch.topic not in topics:
                        continue
                    rep.messages += 1
                    yield BagMessage(ch.topic, sc.name, r.log_time, r.publish_time, r.data,
                                     sc.data.decode("utf-8"))
                elif isinstance(r, Footer):
                    pass


def read_all(path: str | Path) -> tuple[list[BagMessage], BagReadReport]:
    """Every readable message and the read report."""
    rep = BagReadReport(str(path))
    msgs = list(read_messages(path, rep))
    return msgs, rep


def recover(src: str | Path, dst: str | Path) -> BagReadReport:
    """Copy every readable message of a damaged bag into a clean bag at ``dst``."""
    rep = BagReadReport(str(src))
    with BagWriter(dst) as w:
        for m in read_messages(src, rep):
            w.write_raw(m.topic, m.type_name, m.data, m.log_time_ns, m.publish_time_ns, m.schema)
    return rep
