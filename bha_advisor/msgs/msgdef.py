"""The one parser of ROS 2 ``.msg`` texts: fields, default values and constants (no ROS needed).

Used by the bag schemas (:mod:`bha_advisor.bag.bags`: the dependencies of a type), by the CDR
encoder (:mod:`bha_advisor.msgs.cdr`: the fields to write) and by the tests that tie the Python
flags to the ``FLAG_*`` constants of ``Advisory.msg``.

A line is ``TYPE NAME`` (a field), ``TYPE NAME DEFAULT`` (a field with a default value) or
``TYPE NAME=VALUE`` (a constant; spaces around ``=`` allowed). ``#`` starts a comment, except
inside the value of a string constant or default.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from bha_advisor.errors import BhaAdvisorError

PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
})
_INTEGER_TYPES = frozenset({"byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
                            "uint64"})
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_TYPE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*){0,2}(<=\d+)?(\[(<=)?\d*\])?$")


class MsgDefinitionError(BhaAdvisorError, ValueError):
    """A ``.msg`` line cannot be read: names the line number and the text."""


@dataclass(frozen=True)
class MsgField:
    """One field: its type as written (``float64``, ``string<=8``, ``Time``, ``int32[3]``)."""

    type: str
    name: str
    default: str | None = None


@dataclass(frozen=True)
class MsgConstant:
    """One constant, its value as written."""

    type: str
    name: str
    value: str

    def parsed(self) -> int | float | bool | str:
        """The value as a Python object (an int for integer types, float, bool or str)."""
        base = base_type(self.type)
        if base in _INTEGER_TYPES:
            return int(self.value, 0)
        if base in ("float32", "float64"):
            return float(self.value)
        if base == "bool":
            return self.value.strip().lower() in ("true", "1")
        return self.value.strip().strip("'\"")


@dataclass(frozen=True)
class MsgDefinition:
    """The fields and constants of one message, in file order."""

    fields: tuple[MsgField, ...]
    constants: tuple[MsgConstant, ...]

    def constant_values(self) -> dict[str, int | float | bool | str]:
        """{constant name: parsed value}."""
        return {c.name: c.parsed() for c in self.constants}


def base_type(field_type: str) -> str:
    """The element type without array brackets or a string bound (``string<=8[]`` -> ``string``)."""
    t = re.sub(r"\[.*\]$", "", field_type)
    return re.sub(r"<=\d+$", "", t)


def is_primitive(field_type: str) -> bool:
    """Whether a field's element type is a primitive (not a nested message)."""
    return base_type(field_type) in PRIMITIVE_TYPES


def _strip_comment(line: str) -> str:
    return line.split("#", 1)[0].strip()


def parse_msg(text: str) -> MsgDefinition:
    """Parse one ``.msg`` text (a single message, no ``MSG:`` sections).

    Raises:
        MsgDefinitionError: a line that is neither a field nor a constant.
    """
    fields: list[MsgField] = []
    constants: list[MsgConstant] = []
    for number, raw in enumerate(text.splitlines(), 1):
        line = _strip_comment(raw)
        if not line:
            continue
        ftype, _, rest = line.partition(" ")
        rest = rest.strip()
        if not _TYPE.match(ftype) or not rest:
            raise MsgDefinitionError(f"line {number}: {raw.strip()[:80]!r} is not 'TYPE NAME'")
        name_part, eq, value = rest.partition("=")
        name = name_part.strip()
        if eq and " " not in name:  # TYPE NAME=VALUE, TYPE NAME = VALUE
            if not _NAME.match(name):
                raise MsgDefinitionError(f"line {number}: constant name {name[:40]!r} is not valid")
            if base_type(ftype) in ("string", "wstring"):  # '#' may be part of a string value
                value = raw.split("=", 1)[1]
            if not value.strip():
                raise MsgDefinitionError(f"line {number}: constant {name!r} has no value")
            constants.append(MsgConstant(ftype, name, value.strip()))
            continue
        name, _, default = rest.partition(" ")
        if not _NAME.match(name):
            raise MsgDefinitionError(f"line {number}: field name {name[:40]!r} is not valid")
        fields.append(MsgField(ftype, name, default.strip() or None))
    return MsgDefinition(tuple(fields), tuple(constants))
