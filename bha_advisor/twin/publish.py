"""The publication rule shared by the node and the offline replay: publish only what changed.

An advisory is published when its :meth:`~bha_advisor.twin.advisor.Advisory.content_key`
differs from the last one published (a NaN equal to a NaN): a new input with the same effect
(only the stamps and ages moved) is not a change. The node uses :class:`ChangeGate`; ``bha-advisor replay``
(:func:`bha_advisor.twin.rows.advise_rows`) compares the same contents column by column, so a
replay's advisories are the ones the node would have published.
"""

from __future__ import annotations

import dataclasses

from bha_advisor.twin.advisor import Advisory


class ChangeGate:
    """Remembers the last published advisory's content and passes only changed ones."""

    def __init__(self) -> None:
        self._last_key: tuple[object, ...] | None = None

    def changed(self, advisory: Advisory) -> bool:
        """True (and remember it) if ``advisory`` differs from the last one that passed."""
        key = advisory.content_key()
        if key == self._last_key or (self._last_key is not None and same_content(key, self._last_key)):
            return False
        self._last_key = key
        return True


def same_content(a: object, b: object) -> bool:
    """Equal, a NaN equal to a NaN (in tuples and dataclasses too): a value that is not known
    is the same unknown in both."""
    if a is b or a == b:
        return True
    if isinstance(a, float) and isinstance(b, float):
        return a != a and b != b
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(same_content(x, y) for x, y in zip(a, b, strict=True))
    if dataclasses.is_dataclass(a) and type(a) is type(b):
        return all(same_content(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
    return False
