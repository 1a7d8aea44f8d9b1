"""A compiled CDR (little-endian, XCDR1) encoder for ROS 2 message schemas.

``bags.encode`` used to call mcap-ros2-support's generic encoder, which walks the schema for
every message (about 190 us for an Advisory). This module compiles a schema once into a flat
list of field writers (about 20 us per Advisory). It covers what ROS 2 .msg files use:
primitives, strings, nested messages, and fixed, bounded or unbounded arrays of those. The
bytes equal mcap-ros2-support's (``tests/test_cdr.py``), alignment padding included (zeros).
"""

from __future__ import annotations

import re
import struct
from collections.abc import Callable
from typing import Any

ENCAPSULATION_CDR_LE = b"\x00\x01\x00\x00"  # CDR, little endian, options 0
SEPARATOR = "=" * 80
_PRIM = {  # name: (struct code, size)
    "bool": ("?", 1), "byte": ("B", 1), "char": ("B", 1), "uint8": ("B", 1), "int8": ("b", 1),
    "uint16": ("H", 2), "int16": ("h", 2), "uint32": ("I", 4), "int32": ("i", 4),
    "uint64": ("Q", 8), "int64": ("q", 8), "float32": ("f", 4), "float64": ("d", 8),
}
_ARRAY = re.compile(r"^(?P<base>[^\[]+)(\[(?P<bound><=)?(?P<n>\d*)\])?$")
_U32 = struct.Struct("<I")

Writer = Callable[[bytearray, Any], None]


def parse_schema(root: str, text: str) -> dict[str, list[tuple[str, str]]]:
    """{type name: [(field type, field name), ...]} for a rosbag2-style schema text."""
    sections = text.split(SEPARATOR + "\n")
    out: dict[str, list[tuple[str, str]]] = {}
    pkg = root.split("/")[0]
    for k, sec in enumerate(sections):
        lines = sec.splitlines()
        name = root if k == 0 else lines[0].removeprefix("MSG: ").strip()
        body = lines if k == 0 else lines[1:]
        fields: list[tuple[str, str]] = []
        for line in body:
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            parts = line.split()
            if len(parts) < 2 or "=" in parts[1] or (len(parts) > 2 and parts[2].startswith("=")):
                continue  # a constant: TYPE NAME=VALUE (a default value does not start with "=")
            fields.append((parts[0], parts[1]))
        key = name if "/" in name else f"{pkg}/{name}"
        out[_short(key)] = fields
    return out


def _short(type_name: str) -> str:
    parts = type_name.split("/")
    return f"{parts[0]}/{parts[-1]}"


def _align(buf: bytearray, n: int) -> None:
    pad = (-(len(buf) - 4)) % n  # alignment counts from after the encapsulation header
    if pad:
        buf.extend(b"\x00" * pad)


def _prim_writer(code: str, size: int) -> Writer:
    st = struct.Struct("<" + code)
    conv: Callable[[Any], Any] = float if code in "fd" else (bool if code == "?" else int)

    def write(buf: bytearray, v: Any) -> None:
        if size > 1:
            _align(buf, size)
        buf.extend(st.pack(conv(v)))

    return write


def _write_string(buf: bytearray, v: Any) -> None:
    data = str(v).encode("utf-8")
    _align(buf, 4)
    buf.extend(_U32.pack(len(data) + 1))
    buf.extend(data)
    buf.append(0)


def _get(v: Any, name: str) -> Any:
    return v[name] if isinstance(v, dict) else getattr(v, name)


def compile_encoder(root: str, text: str) -> Callable[[Any], bytes]:
    """An encoder (dict or object -> CDR bytes) for the schema of type ``root``."""
    types = parse_schema(root, text)
    cache: dict[str, Writer] = {}
    pkg_of_root = root.split("/")[0]

    def element(tname: str, pkg: str) -> Writer:
        if tname in _PRIM:
            return _prim_writer(*_PRIM[tname])
        if tname == "string" or tname.startswith("string<="):
            return _write_string
        full = tname if "/" in tname else f"{pkg}/{tname}"
        return message(_short(full))

    def field_writer(ftype: str, pkg: str) -> Writer:
        m = _ARRAY.match(ftype)
        if m is None:
            raise ValueError(f"unsupported field type {ftype!r}")
        elem = element(m["base"], pkg)
        if m.group(2) is None:
            return elem
        fixed = m["n"] and not m["bound"]

        def write_array(buf: bytearray, v: Any) -> None:
            seq = list(v)
            if not fixed:
                _align(buf, 4)
                buf.extend(_U32.pack(len(seq)))
            for x in seq:
                elem(buf, x)

        return write_array

    def message(short: str) -> Writer:
        if short in cache:
            return cache[short]
        pkg = short.split("/")[0]
        ops: list[tuple[str, Writer]] = []

        def write_msg(buf: bytearray, v: Any) -> None:
            for name, w in ops:
                w(buf, _get(v, name))

        cache[short] = write_msg
        ops.extend((fname, field_writer(ftype, pkg)) for ftype, fname in types[short])
        return write_msg

    top = message(_short(root if "/" in root else f"{pkg_of_root}/{root}"))

    def encode(v: Any) -> bytes:
        buf = bytearray(ENCAPSULATION_CDR_LE)
        top(buf, v)
        return bytes(buf)

    return encode
