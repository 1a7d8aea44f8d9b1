"""A compiled CDR (little-endian, XCDR1) encoder and flat decoder for ROS 2 message schemas.

A schema is compiled once, from its field table (:func:`bha_advisor.msgs.fields.message_fields`),
into a flat list of field writers (about 20 us per Advisory, where a generic encoder that
walks the schema for every message, as mcap-ros2-support's, takes about 190 us). It covers
what ROS 2 .msg files use: primitives, strings, nested messages, and fixed, bounded or
unbounded arrays of those. The bytes equal mcap-ros2-support's (``tests/test_cdr.py``),
alignment padding included (zeros).
"""

from __future__ import annotations

import itertools
import operator
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from bha_advisor.errors import BhaAdvisorError
from bha_advisor.msgs.fields import FIXED, SCALAR, STRING, Field, leaves, message_fields

ENCAPSULATION_CDR_LE = b"\x00\x01\x00\x00"  # CDR, little endian, options 0
_PRIM = {  # name: (struct code, size)
    "bool": ("?", 1), "byte": ("B", 1), "char": ("B", 1), "uint8": ("B", 1), "int8": ("b", 1),
    "uint16": ("H", 2), "int16": ("h", 2), "uint32": ("I", 4), "int32": ("i", 4),
    "uint64": ("Q", 8), "int64": ("q", 8), "float32": ("f", 4), "float64": ("d", 8),
}
_U32 = struct.Struct("<I")

Writer = Callable[[bytearray, Any], None]


class EncodeError(BhaAdvisorError, ValueError):
    """A value does not fit its field (a stamp beyond int32, 300 in a uint8, a wrong-length array).

    Names the field path (``header.stamp.sec``), the value and why; raised before the message
    is complete, so a bag never receives it.
    """

    def __init__(self, path: str, value: object, reason: str) -> None:
        self.path, self.value, self.reason = path, value, reason
        shown = repr(value)
        shown = shown if len(shown) <= 60 else shown[:60] + "..."
        super().__init__(f"field {path or '<element>'} = {shown}: {reason}")

    def within(self, path: str) -> EncodeError:
        inner = self.path if not self.path or self.path.startswith("[") else f".{self.path}"
        return EncodeError(f"{path}{inner}", self.value, self.reason)


_CODE_NAME = {code: name for name, (code, _) in reversed(list(_PRIM.items()))}


def _checked(code: str, conv: Callable[[Any], Any], v: Any, path: str) -> Any:
    """``conv(v)`` if it packs as ``code``, else an EncodeError naming the field."""
    try:
        x = conv(v)
        struct.pack("<" + code, x)
    except (struct.error, TypeError, ValueError, OverflowError) as exc:
        raise EncodeError(path, v, f"does not fit {_CODE_NAME.get(code, code)} ({exc})") from None
    return x


def _align(buf: bytearray, n: int) -> None:
    pad = (-(len(buf) - 4)) % n  # alignment counts from after the encapsulation header
    if pad:
        buf.extend(b"\x00" * pad)


def _prim_writer(code: str, size: int) -> Writer:
    st = struct.Struct("<" + code)
    conv: Callable[[Any], Any] = float if code in "fd" else (bool if code == "?" else int)

    def write(buf: bytearray, v: Any) -> None:
        try:
            data = st.pack(conv(v))
        except (struct.error, TypeError, ValueError, OverflowError):
            data = st.pack(_checked(code, conv, v, ""))  # raises EncodeError
        if size > 1:
            _align(buf, size)
        buf.extend(data)

    return write


def _write_string(buf: bytearray, v: Any) -> None:
    try:
        data = str(v).encode("utf-8")
    except UnicodeEncodeError as exc:
        raise EncodeError("", v, f"not encodable as UTF-8 ({exc.reason})") from None
    _align(buf, 4)
    buf.extend(_U32.pack(len(data) + 1))
    buf.extend(data)
    buf.append(0)


def _get(v: Any, name: str) -> Any:
    return v[name] if isinstance(v, dict) else getattr(v, name)


Getter = Callable[[Any], Any]


def _getter(path: tuple[str, ...]) -> Getter:
    """A field reader along a path of names, for dicts and attribute objects alike."""
    if len(path) == 1:
        (n,) = path

        def get1(v: Any) -> Any:
            return v[n] if type(v) is dict else getattr(v, n)

        return get1

    def get(v: Any) -> Any:
        for n in path:
            v = v[n] if type(v) is dict else getattr(v, n)
        return v

    return get


def _field(w: Writer, get: Getter, path: tuple[str, ...]) -> Writer:
    name = ".".join(path)

    def write(buf: bytearray, v: Any) -> None:
        try:
            w(buf, get(v))
        except EncodeError as exc:
            raise exc.within(name) from None

    return write


class _Run:
    """Consecutive primitive fields, packed with one struct call per message.

    Alignment counts from the stream position, which strings before the run move, so the
    run keeps one Struct (with its padding bytes) per start phase modulo 8.
    """

    def __init__(self) -> None:
        self.getters: list[Getter] = []
        self.paths: list[tuple[str, ...]] = []
        self.codes: list[tuple[str, int]] = []
        self.convs: list[Callable[[Any], Any]] = []
        self._structs: dict[int, struct.Struct] = {}
        self._attrs: Callable[[Any], Any] | None = None
        self._groups: list[tuple[tuple[str, ...], Callable[[Any], Any], int]] = []

    def add(self, path: tuple[str, ...], code: str, size: int) -> None:
        self.getters.append(_getter(path))
        self.paths.append(path)
        self.codes.append((code, size))
        self.convs.append(float if code in "fd" else (bool if code == "?" else int))

    def _compile(self) -> None:
        # objects: one attrgetter over dotted paths; dicts: one itemgetter per parent dict
        self._attrs = operator.attrgetter(*(".".join(p) for p in self.paths))
        for parent, names in itertools.groupby(self.paths, key=lambda p: p[:-1]):
            keys = [p[-1] for p in names]
            self._groups.append((parent, operator.itemgetter(*keys), len(keys)))

    def values(self, v: Any) -> list[Any] | tuple[Any, ...]:
        """The run's field values of message ``v``, in order (one C call per parent dict)."""
        if self._attrs is None:
            self._compile()
        assert self._attrs is not None
        try:
            if type(v) is not dict:
                got = self._attrs(v)
                return got if len(self.paths) > 1 else (got,)
            out: list[Any] = []
            for parent, items, n in self._groups:
                d = v
                for name in parent:
                    d = d[name]
                got = items(d)
                if n == 1:
                    out.append(got)
                else:
                    out.extend(got)
            return out
        except (TypeError, KeyError, AttributeError):  # mixed dicts and objects: field by field
            return [g(v) for g in self.getters]

    def struct_at(self, phase: int) -> struct.Struct:
        """The Struct of this run (padding included) when it starts at ``phase`` modulo 8."""
        st = self._structs.get(phase)
        if st is None:
            fmt, pos = ["<"], phase
            for code, size in self.codes:
                pad = (-pos) % size
                fmt.append("x" * pad + code)
                pos += pad + size
            st = struct.Struct("".join(fmt))
            self._structs[phase] = st
        return st

    def write(self, buf: bytearray, v: Any) -> None:
        st = self.struct_at((len(buf) - 4) % 8)
        vals = self.values(v)
        try:
            buf.extend(st.pack(*vals))
        except (struct.error, TypeError):  # e.g. an int field given as 3.0: convert as one field would
            # (and name the field that does not fit: EncodeError)
            buf.extend(st.pack(*[_checked(code, c, x, ".".join(p)) for p, (code, _), c, x
                                 in zip(self.paths, self.codes, self.convs, vals, strict=True)]))


def _prim(f: Field) -> tuple[str, int]:
    """The struct code and size of a primitive field."""
    if f.type not in _PRIM:
        raise ValueError(f"unsupported field type {f.type!r} (field {f.name})")
    return _PRIM[f.type]


def compile_encoder(root: str, text: str) -> Callable[[Any], bytes]:
    """An encoder (dict or object -> CDR bytes) for the schema of type ``root``.

    Nested messages are flattened at compile time: runs of consecutive primitive fields
    (across message boundaries) are packed by one struct call (:class:`_Run`); strings and
    arrays are written field by field.
    """

    def element(f: Field) -> Writer:
        if f.is_message:
            return flat(f.fields, (), [])
        if f.type == STRING:
            return _write_string
        return _prim_writer(*_prim(f))

    def array_writer(f: Field) -> Writer:
        elem = element(f)
        fixed = f.array == FIXED
        limit = f.length

        def write_array(buf: bytearray, v: Any) -> None:
            seq = list(v)
            if limit is not None and (len(seq) > limit or (fixed and len(seq) != limit)):
                need = f"exactly {limit}" if fixed else f"at most {limit}"
                raise EncodeError("", f"<{len(seq)} elements>", f"the array takes {need} elements")
            if not fixed:
                _align(buf, 4)
                buf.extend(_U32.pack(len(seq)))
            for k, x in enumerate(seq):
                try:
                    elem(buf, x)
                except EncodeError as exc:
                    raise exc.within(f"[{k}]") from None

        return write_array

    def flat(fields: tuple[Field, ...], prefix: tuple[str, ...], ops: list[Writer | _Run],
             top: bool = True) -> Writer:
        """Append the writers of ``fields`` (under ``prefix``) to ``ops``."""
        for f in fields:
            path = (*prefix, f.name)
            if f.array != SCALAR:
                w: Writer = array_writer(f)
            elif f.type == STRING:
                w = _write_string
            elif f.is_message:
                flat(f.fields, path, ops, top=False)
                continue
            else:
                run = ops[-1] if ops and isinstance(ops[-1], _Run) else None
                if run is None:
                    run = _Run()
                    ops.append(run)
                run.add(path, *_prim(f))
                continue
            ops.append(_field(w, _getter(path), path))
        if not top:
            return _write_string  # unused: nested messages write through the caller's ops
        steps = [op.write if isinstance(op, _Run) else op for op in ops]

        def write_msg(buf: bytearray, v: Any) -> None:
            for step in steps:
                step(buf, v)

        return write_msg

    top = flat(message_fields(root, text), (), [])

    def encode(v: Any) -> bytes:
        buf = bytearray(ENCAPSULATION_CDR_LE)
        top(buf, v)
        return bytes(buf)

    return encode


@dataclass(frozen=True)
class FlatDecoder:
    """Decodes CDR bytes of a schema without arrays into the tuple of its leaf values.

    ``paths`` names the leaves in order, dotted (``header.stamp.sec``); ``decode`` raises
    ``struct.error`` or ``UnicodeDecodeError`` for bytes too short or malformed.
    """

    paths: tuple[str, ...]
    decode: Callable[[bytes], tuple[Any, ...]]
    codes: tuple[str | None, ...] = ()  # each leaf's struct code (None: a string), for bulk decoders


def compile_flat_decoder(root: str, text: str) -> FlatDecoder | None:
    """A :class:`FlatDecoder` for ``root``, or None if its schema has arrays.

    Primitives and strings, nested messages flattened; each run of primitives is unpacked by
    one struct call (one Struct per start phase modulo 8, as the encoder's runs).
    """
    try:
        flat = leaves(message_fields(root, text))
    except ValueError:  # an array of messages, or a type the text does not define
        return None
    if not flat or any(leaf.array != SCALAR for leaf in flat):
        return None
    if any(leaf.type != STRING and leaf.type not in _PRIM for leaf in flat):
        return None
    table: list[tuple[tuple[str, ...], tuple[str, int] | None]] = [  # None: a string
        (leaf.path, None if leaf.type == STRING else _PRIM[leaf.type]) for leaf in flat]
    runs: list[_Run | None] = []  # None: a string
    for path, code in table:
        if code is None:
            runs.append(None)
            continue
        run = runs[-1] if runs else None
        if run is None:
            run = _Run()
            runs.append(run)
        run.add(path, *code)

    def decode(data: bytes) -> tuple[Any, ...]:
        if data[:4] != ENCAPSULATION_CDR_LE:
            raise struct.error(f"not little-endian CDR (encapsulation {bytes(data[:4])!r})")
        pos = 4
        vals: list[Any] = []
        for run in runs:
            if run is None:
                pos += (-(pos - 4)) % 4
                (n,) = _U32.unpack_from(data, pos)
                if n < 1 or pos + 4 + n > len(data):
                    raise struct.error(f"string length {n} at byte {pos} out of bounds")
                vals.append(bytes(data[pos + 4:pos + 3 + n]).decode("utf-8"))
                pos += 4 + n
            else:
                st = run.struct_at((pos - 4) % 8)
                vals.extend(st.unpack_from(data, pos))
                pos += st.size
        return tuple(vals)

    return FlatDecoder(tuple(".".join(p) for p, _ in table), decode,
                       tuple(None if c is None else c[0] for _, c in table))
