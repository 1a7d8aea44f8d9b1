"""RIHS01 type hashes (REP-2011) of ROS 2 messages, from their ``.msg`` texts (no ROS needed).

The hash is the SHA-256 of the type description (``type_description_interfaces``: the type
and every type it references, each a name and its fields' names and types) serialized as
rosidl does it: JSON with ``', '`` and ``': '`` separators, keys in message order, default
values left out, referenced types sorted by name. Constants and comments are not part of it.
A message without fields gets rosidl's placeholder field ``structure_needs_at_least_one_member``
(``uint8``).

rosidl writes the same hashes into ``share/<pkg>/msg/<Name>.json`` when it builds a package;
``tests/test_rosbag2.py`` compares every such file of this environment with this module, and
with rosbags' ``Typestore.hash_rihs01``.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping
from typing import Any

from bha_advisor.errors import BhaAdvisorError
from bha_advisor.msgs import fields
from bha_advisor.msgs.msgdef import base_type, is_primitive, parse_msg

RIHS01_PREFIX = "RIHS01_"
MAX_REFERENCED_TYPES = 1000  # types one schema may reference
_PRIMITIVE_IDS = {  # the .msg type -> type_description_interfaces/msg/FieldType (via its IDL type)
    "int8": 2, "uint8": 3, "char": 3, "int16": 4, "uint16": 5, "int32": 6, "uint32": 7,
    "int64": 8, "uint64": 9, "float32": 10, "float64": 11, "bool": 15, "byte": 16,
    "string": 17, "wstring": 18,
}
_NESTED_ID = 1
_BOUNDED_STRING_IDS = {"string": 21, "wstring": 22}
_ARRAY_OFFSET = 48
_BOUNDED_SEQUENCE_OFFSET = 96
_UNBOUNDED_SEQUENCE_OFFSET = 144
_ARRAY = re.compile(r"\[(<=)?(\d*)\]$")
_STRING_BOUND = re.compile(r"<=(\d+)$")
_PLACEHOLDER = {"name": "structure_needs_at_least_one_member",
                "type": {"type_id": 3, "capacity": 0, "string_capacity": 0, "nested_type_name": ""}}


class TypeHashError(BhaAdvisorError, ValueError):
    """A type description cannot be built: names the type and what is missing or wrong."""


def full_name(type_name: str, package: str) -> str:
    """``pkg/msg/Name`` of a field type or schema name (``Name`` is in ``package``)."""
    parts = type_name.split("/")
    if len(parts) == 1:
        return f"{package}/msg/{parts[0]}"
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return type_name


def schema_sections(type_name: str, schema: str) -> dict[str, str]:
    """{``pkg/msg/Name``: .msg text} of a rosbag2-style schema (the type, then ``MSG:`` sections)."""
    sections = fields.schema_sections(type_name, schema)
    return {full_name(name, name.split("/")[0]): text for name, text in sections.items()}


def _field_type(field_type: str, package: str) -> dict[str, Any]:
    element = base_type(field_type)
    array = _ARRAY.search(field_type)
    offset, capacity = 0, 0
    if array is not None:
        if array.group(1):
            offset, capacity = _BOUNDED_SEQUENCE_OFFSET, int(array.group(2))
        elif array.group(2):
            offset, capacity = _ARRAY_OFFSET, int(array.group(2))
        else:
            offset = _UNBOUNDED_SEQUENCE_OFFSET
    scalar = _ARRAY.sub("", field_type)
    bound = _STRING_BOUND.search(scalar)
    nested = ""
    string_capacity = 0
    if not is_primitive(field_type):
        type_id = _NESTED_ID
        nested = full_name(element, package)
    elif bound is not None and element in _BOUNDED_STRING_IDS:
        type_id = _BOUNDED_STRING_IDS[element]
        string_capacity = int(bound.group(1))
    else:
        type_id = _PRIMITIVE_IDS[element]
    return {"type_id": type_id + offset, "capacity": capacity, "string_capacity": string_capacity,
            "nested_type_name": nested}


def _individual(type_name: str, text: str) -> dict[str, Any]:
    package = type_name.split("/")[0]
    fields = [{"name": f.name, "type": _field_type(f.type, package)} for f in parse_msg(text).fields]
    return {"type_name": type_name, "fields": fields or [_PLACEHOLDER]}


def type_description(type_name: str, texts: Mapping[str, str]) -> dict[str, Any]:
    """The type description (without default values) of ``type_name``.

    ``texts``: {``pkg/msg/Name``: .msg text} holding the type and every type it references.

    Raises:
        TypeHashError: a referenced type is not in ``texts``, or a text is not a .msg text.
    """
    root = full_name(type_name, type_name.split("/")[0])
    described: dict[str, dict[str, Any]] = {}
    queue = [root]
    while queue:
        name = queue.pop()
        if name in described:
            continue
        if name not in texts:
            raise TypeHashError(f"type description of {root}: no definition of {name}")
        if len(described) >= MAX_REFERENCED_TYPES:
            raise TypeHashError(f"type description of {root}: more than {MAX_REFERENCED_TYPES} types")
        try:
            described[name] = _individual(name, texts[name])
        except (BhaAdvisorError, KeyError, ValueError) as exc:
            raise TypeHashError(f"type description of {root}: {name}: {exc}") from None
        queue.extend(f["type"]["nested_type_name"] for f in described[name]["fields"]
                     if f["type"]["nested_type_name"])
    return {"type_description": described[root],
            "referenced_type_descriptions": [described[n] for n in sorted(described) if n != root]}


def rihs01(type_name: str, schema: str) -> str:
    """The RIHS01 hash (``RIHS01_<64 hex digits>``) of a type from its rosbag2-style schema.

    Raises:
        TypeHashError: the schema lacks a referenced type, or is not .msg text.
    """
    description = type_description(type_name, schema_sections(type_name, schema))
    text = json.dumps(description, ensure_ascii=True, allow_nan=False, separators=(", ", ": "))
    return RIHS01_PREFIX + hashlib.sha256(text.encode("utf-8")).hexdigest()
