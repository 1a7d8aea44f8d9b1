"""The messages' schemas and field tables, generated from the ``.msg`` texts of ``msg_defs/``.

:func:`schema_text` assembles a type's schema the way rosbag2 stores it (its ``.msg`` text,
then each dependency after a line of 80 ``=`` and ``MSG: pkg/Name``). :func:`message_fields`
turns a schema text into the tree of a message's fields, nested messages resolved (as
rosbags generates its types from the message text), and :func:`leaves` flattens it into the
primitive and string fields in CDR order, each with its path (``header.stamp.sec``).

These tables are the one description of every message in the package: the per-message CDR
encoder and decoders (:mod:`bha_advisor.msgs.cdr`), the bulk encoder and the input columns
(:mod:`bha_advisor.bag.bulk`) and the views' field lists read them.
"""

from __future__ import annotations

import functools
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from bha_advisor.errors import BhaAdvisorError
from bha_advisor.msgs.msgdef import PRIMITIVE_TYPES, base_type, is_primitive, parse_msg

SEPARATOR = "=" * 80
STRING = "string"
# array kinds of a field: not an array, T[n], T[<=n], T[]
SCALAR, FIXED, BOUNDED, SEQUENCE = "", "fixed", "bounded", "sequence"
_ARRAY = re.compile(r"^(?P<base>[^\[]+)(\[(?P<bound><=)?(?P<n>\d*)\])?$")


class MessageDefinitionError(BhaAdvisorError, ValueError):
    """A message type has no definition, or its definition cannot be resolved."""


def msg_search_path() -> list[Path]:
    """Where the ``.msg`` files are looked for: the package's ``msg_defs/`` (source tree or
    installed), their ``deps/``, then the installed ROS packages of the environment."""
    here = Path(__file__).resolve().parents[1]  # the bha_advisor package
    roots = [here.parent / "msg_defs", Path(sys.prefix) / "share" / "bha_advisor" / "msg_defs"]
    out = []
    for root in roots:
        out += [root, root / "deps"]
    out.append(Path(sys.prefix) / "share")  # installed ROS packages, for other types (recorder)
    return [p for p in out if p.is_dir()]


def split_type(type_name: str) -> tuple[str, str, str]:
    """(package, "msg", name) of ``pkg/msg/Name`` or ``pkg/Name``."""
    parts = type_name.split("/")
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    raise MessageDefinitionError(f"type name {type_name!r} is not pkg/msg/Name")


def short_type(type_name: str) -> str:
    """``pkg/Name`` of ``pkg/msg/Name`` or ``pkg/Name``."""
    parts = type_name.split("/")
    return f"{parts[0]}/{parts[-1]}"


def msg_text(type_name: str) -> str:
    """The .msg text of ``pkg/msg/Name`` (or ``pkg/Name``) from the search path.

    Raises:
        MessageDefinitionError: the definition is nowhere on the search path.
    """
    pkg, _, name = split_type(type_name)
    for root in msg_search_path():
        p = root / pkg / "msg" / f"{name}.msg"
        if p.is_file():
            return p.read_text(encoding="utf-8")
    raise MessageDefinitionError(f"no definition of {type_name} in {[str(p) for p in msg_search_path()]}")


def _dependencies(pkg: str, text: str) -> list[str]:
    deps = []
    for f in parse_msg(text).fields:
        if not is_primitive(f.type):
            base = base_type(f.type)
            deps.append(base if "/" in base else f"{pkg}/{base}")
    return deps


@functools.lru_cache(maxsize=256)
def schema_text(type_name: str) -> str:
    """The rosbag2-style schema: the message's .msg text with its dependencies appended."""
    pkg, _, name = split_type(type_name)
    root_text = msg_text(type_name)
    parts = [root_text.rstrip("\n")]
    seen = {f"{pkg}/{name}"}
    queue = _dependencies(pkg, root_text)
    while queue:
        dep = queue.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        dpkg, _, dname = split_type(dep)
        text = msg_text(dep)
        parts.append(f"{SEPARATOR}\nMSG: {dpkg}/{dname}\n{text.rstrip(chr(10))}")
        queue.extend(_dependencies(dpkg, text))
    return "\n".join(parts) + "\n"


def schema_sections(root: str, text: str) -> dict[str, str]:
    """{``pkg/Name``: .msg text} of each message of a rosbag2-style schema.

    The text of ``root`` comes first, then each ``MSG: pkg/Name`` section after a line of 80
    ``=``; a name without a package is in the root's package, and the first definition of a
    name wins.
    """
    pkg = root.split("/")[0]
    out: dict[str, str] = {}
    name = short_type(root if "/" in root else f"{pkg}/{root}")
    lines: list[str] = []
    for line in text.splitlines():
        if line.strip() == SEPARATOR:
            if name:
                out.setdefault(name, "\n".join(lines))
            name, lines = "", []
            continue
        if not name:
            if line.startswith("MSG: "):
                given = line[5:].strip()
                name = short_type(given if "/" in given else f"{pkg}/{given}")
            continue
        lines.append(line)
    if name:
        out.setdefault(name, "\n".join(lines))
    return out


def parse_schema(root: str, text: str) -> dict[str, list[tuple[str, str]]]:
    """{``pkg/Name``: [(field type, field name), ...]} of each message of a schema text."""
    return {name: [(f.type, f.name) for f in parse_msg(body).fields]  # constants are not sent
            for name, body in schema_sections(root, text).items()}


@dataclass(frozen=True)
class Field:
    """One field of a message.

    ``type`` is the element type: a primitive (``float64``), ``string`` (a bound is not
    kept: it does not change the encoding) or a message (``pkg/Name``, its own fields in
    ``fields``). ``array`` is one of SCALAR, FIXED (``T[n]``), BOUNDED (``T[<=n]``) and
    SEQUENCE (``T[]``); ``length`` is n.
    """

    name: str
    type: str
    array: str = SCALAR
    length: int | None = None
    fields: tuple[Field, ...] = ()

    @property
    def is_message(self) -> bool:
        return self.type not in PRIMITIVE_TYPES


@dataclass(frozen=True)
class Leaf:
    """A primitive or string field of the flattened message, with its path from the root."""

    path: tuple[str, ...]
    type: str
    array: str = SCALAR
    length: int | None = None

    @property
    def name(self) -> str:
        return ".".join(self.path)


def _element(ftype: str) -> tuple[str, str, int | None]:
    m = _ARRAY.match(ftype)
    if m is None:
        raise MessageDefinitionError(f"unsupported field type {ftype!r}")
    base = re.sub(r"<=\d+$", "", m["base"])
    if m.group(2) is None:
        return base, SCALAR, None
    if not m["n"]:
        return base, SEQUENCE, None
    return base, BOUNDED if m["bound"] else FIXED, int(m["n"])


@functools.lru_cache(maxsize=256)
def message_fields(root: str, text: str | None = None) -> tuple[Field, ...]:
    """The fields of message ``root`` as its schema text defines them (default: msg_defs/).

    Raises:
        MessageDefinitionError: a nested type has no definition in the text, or a message
            contains itself.
    """
    types = parse_schema(root, schema_text(root) if text is None else text)

    def resolve(short: str, inside: tuple[str, ...]) -> tuple[Field, ...]:
        if short not in types:
            raise MessageDefinitionError(f"{root}: no definition of {short}")
        if short in inside:
            raise MessageDefinitionError(f"{root}: {short} contains itself")
        pkg = short.split("/")[0]
        out = []
        for ftype, fname in types[short]:
            base, array, length = _element(ftype)
            if base in PRIMITIVE_TYPES:
                out.append(Field(fname, base, array, length))
            else:
                nested = short_type(base if "/" in base else f"{pkg}/{base}")
                out.append(Field(fname, nested, array, length, resolve(nested, (*inside, short))))
        return tuple(out)

    return resolve(short_type(root), ())


def leaves(fields: tuple[Field, ...], prefix: tuple[str, ...] = ()) -> tuple[Leaf, ...]:
    """The primitive and string fields in CDR order, nested messages (not arrays of them) expanded.

    Raises:
        MessageDefinitionError: an array of messages (it has no flat leaves).
    """
    out: list[Leaf] = []
    for f in fields:
        path = (*prefix, f.name)
        if not f.is_message:
            out.append(Leaf(path, f.type, f.array, f.length))
        elif f.array != SCALAR:
            raise MessageDefinitionError(f"field {'.'.join(path)} is an array of {f.type}: no flat leaves")
        else:
            out.extend(leaves(f.fields, path))
    return tuple(out)


def top_level(type_name: str) -> dict[str, Field]:
    """{field name: Field} of a message's own fields, in .msg order (default definitions)."""
    return {f.name: f for f in message_fields(type_name)}
