"""Text that reaches a terminal or a text file: names and messages made printable (pure).

A bag name, a path or an error message can hold any character a file name can: an ANSI
escape (``\\x1b[2J`` clears the screen), a newline (which would add a row to a table), a
bidirectional override (which reverses what follows on screen). :func:`printable` writes
every such character as a backslash escape, so what is printed is what the name holds,
one line, and nothing is interpreted by the terminal. The one home of that rule: the fleet
summary, the replay summary and the command line's messages use it.
"""

from __future__ import annotations

import unicodedata

_ESCAPED_CATEGORIES = frozenset({"Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"})  # controls, format, unassigned
_SHORT = {"\n": "\\n", "\r": "\\r", "\t": "\\t", "\\": "\\\\"}


def _escape(ch: str) -> str:
    if ch in _SHORT:
        return _SHORT[ch]
    if unicodedata.category(ch) not in _ESCAPED_CATEGORIES:
        return ch
    code = ord(ch)
    return f"\\x{code:02x}" if code <= 0xFF else f"\\u{code:04x}" if code <= 0xFFFF else f"\\U{code:08x}"


def printable(text: str) -> str:
    """``text`` with every control, format or unassigned character (and the backslash) escaped.

    The result is one line of printable characters; distinct texts stay distinct (the
    backslash is escaped too). Plain names are returned unchanged.
    """
    if text.isprintable() and "\\" not in text:
        return text
    return "".join(_escape(ch) for ch in text)
