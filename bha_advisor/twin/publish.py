"""The publication rule shared by the node and the offline replay: publish only what changed.

An advisory is published when its :meth:`~bha_advisor.twin.advisor.Advisory.content_key`
differs from the last one published: a new input with the same effect (only the stamps and
ages moved) is not a change. The node and ``bha-advisor replay`` both use :class:`ChangeGate`,
so a replay's advisories are the ones the node would have published.
"""

from __future__ import annotations

from bha_advisor.twin.advisor import Advisory


class ChangeGate:
    """Remembers the last published advisory's content and passes only changed ones."""

    def __init__(self) -> None:
        self._last_key: tuple[object, ...] | None = None

    def changed(self, advisory: Advisory) -> bool:
        """True (and remember it) if ``advisory`` differs from the last one that passed."""
        key = advisory.content_key()
        if key == self._last_key:
            return False
        self._last_key = key
        return True

    def remember(self, advisory: Advisory) -> None:
        """Take ``advisory`` as the last one that passed (the batch advisor, after a run it
        decided itself: the run's last advisory equals, or is, the last published)."""
        self._last_key = advisory.content_key()
