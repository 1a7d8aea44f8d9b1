"""A bounded, strict YAML reader for configuration files (no ROS, no rclpy).

``yaml.safe_load`` alone builds no Python objects, but it still expands aliases (a "billion
laughs" file took 48 s and 3.4 GB before ``MemoryError``), recurses once per nesting level
(``RecursionError`` on 100k ``[``), keeps the last of two duplicate keys silently, and turns a
400-digit integer into a value that overflows later. This reader refuses each of these
up front, with a :class:`~bha_advisor.errors.ConfigError` naming the file, the place and a
bounded (:mod:`reprlib`) view of the value:

- the file must be a regular file, UTF-8 and at most :data:`MAX_FILE_BYTES`;
- aliases (``*name``) and merge keys are refused: a configuration has no use for them;
- nesting deeper than :data:`MAX_DEPTH` is refused;
- a key given twice in one mapping is an error;
- an integer literal longer than :data:`MAX_INT_DIGITS` digits is refused.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from yaml.events import AliasEvent
from yaml.nodes import MappingNode, Node, ScalarNode

from bha_advisor.errors import ConfigError
from bha_advisor.io.files import InputFileError, open_regular

MAX_FILE_BYTES = 1 << 20  # 1 MiB: a parameter file is a few kB
MAX_DEPTH = 32  # nesting levels of mappings/sequences
MAX_INT_DIGITS = 30  # digits of an integer literal (an int64 has 19)


def _where(node: Node | None) -> str:
    if node is None:
        return "<yaml>"
    mark = node.start_mark
    return f"line {mark.line + 1}, column {mark.column + 1}"


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader without aliases, deep nesting, duplicate keys or huge integers."""

    def __init__(self, stream: str, source: str) -> None:
        super().__init__(stream)
        self._source = source
        self._depth = 0

    def compose_node(self, parent: Node | None, index: int) -> Node | None:
        if self.check_event(AliasEvent):  # check_event keeps the event it looked at in current_event
            event = self.current_event
            raise ConfigError(self._source, f"line {event.start_mark.line + 1}", "*" + str(event.anchor),
                              "YAML aliases are not accepted in a configuration file")
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                self.check_event()
                event = self.current_event
                raise ConfigError(self._source, f"line {event.start_mark.line + 1}", f"depth {self._depth}",
                                  f"nested deeper than {MAX_DEPTH} levels")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise ConfigError(self._source, _where(key_node), "<<", "YAML merge keys are not accepted")
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
                seen.add(key)
            except TypeError:  # an unhashable key: SafeConstructor reports it below
                continue
            if duplicate:
                raise ConfigError(self._source, str(key), f"at {_where(key_node)}",
                                  "duplicate key (each key may be given once)")
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_int(self, node: ScalarNode) -> int:
        text = str(node.value)
        if sum(c.isalnum() for c in text) > MAX_INT_DIGITS:
            raise ConfigError(self._source, _where(node), text,
                              f"integer longer than {MAX_INT_DIGITS} digits")
        return super().construct_yaml_int(node)


_StrictLoader.add_constructor("tag:yaml.org,2002:int", _StrictLoader.construct_yaml_int)


def parse_yaml(text: str, source: str = "<memory>") -> Any:
    """Parse one YAML document with the limits of this module.

    Raises:
        ConfigError: syntax error, alias, merge key, duplicate key, deep nesting, huge integer.
    """
    loader: _StrictLoader | None = None
    try:
        loader = _StrictLoader(text, source)  # the reader checks the characters here already
        return loader.get_single_data()
    except ConfigError:
        raise
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else "<yaml>"
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(source, where, problem, "not valid YAML") from None
    except (RecursionError, MemoryError, OverflowError, ValueError) as exc:
        raise ConfigError(source, "<yaml>", type(exc).__name__, "not a readable configuration") from None
    finally:
        if loader is not None:
            loader.dispose()


def read_yaml(path: str | Path) -> Any:
    """Read a UTF-8 YAML file of at most MAX_FILE_BYTES with the limits of this module.

    The file is opened by :func:`bha_advisor.io.files.open_regular`: a FIFO, a device or a
    folder is refused by name (never waited on), and no more than the bound is read.

    Raises:
        ConfigError: the file cannot be read, is not a regular file, is too large, is not
            UTF-8, or not acceptable YAML.
    """
    return read_yaml_bytes(path)[0]


def read_yaml_bytes(path: str | Path) -> tuple[Any, bytes]:
    """:func:`read_yaml`, with the bytes that were parsed (to hash exactly what was read).

    Raises:
        ConfigError: as :func:`read_yaml`.
    """
    p = Path(path)
    try:
        with open_regular(p, "configuration file") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except InputFileError as exc:
        raise ConfigError(str(p), "<file>", str(p), f"cannot be read: {exc.reason}") from None
    except OSError as exc:
        raise ConfigError(str(p), "<file>", str(p), f"cannot be read: {exc.strerror or exc}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ConfigError(str(p), "<file>", f"> {MAX_FILE_BYTES} bytes", "too large for a configuration file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(str(p), f"byte {exc.start}", data[exc.start:exc.start + 4],
                          "not UTF-8 text") from None
    return parse_yaml(text, source=str(p)), bytes(data)
