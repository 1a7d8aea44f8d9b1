"""The project's error family (pure Python, no ROS).

Every error names the field, the offending value and the allowed range, so a
message read off a rig log says what to fix.
"""

from __future__ import annotations

import reprlib

_REPR = reprlib.Repr()
_REPR.maxstring = 80  # characters of a string value shown in a message
_REPR.maxother = 80
_REPR.maxlong = 40  # digits of an integer value shown in a message


def bounded_repr(value: object) -> str:
    """``repr(value)`` cut to a few dozen characters, so an error message stays one short line."""
    return _REPR.repr(value)


class BhaAdvisorError(Exception):
    """Base class of every error raised on purpose by bha_advisor."""


class InvalidInputError(BhaAdvisorError, ValueError):
    """An input (geometry, material, bit, operating point) is not acceptable.

    Attributes:
        field: Name of the offending field, with its unit suffix (``wob_n``).
        value: The offending value (for arrays: the first offending element).
        allowed: Human-readable allowed range, for example ``"[0, pi]"``.
    """

    def __init__(self, field: str, value: object, allowed: str, detail: str = "") -> None:
        self.field = field
        self.value = value
        self.allowed = allowed
        msg = f"{field} = {bounded_repr(value)} is invalid: allowed {allowed}"
        if detail:
            msg += f" ({detail})"
        super().__init__(msg)


class SingularModelError(InvalidInputError):
    """The stationary system has no unique solution at this operating point.

    The assembly without a first stabilizer and with a free upper end is singular at
    Pi_c = 0 (WOB at or below G1): nothing holds the tool's tilt, so no curvature follows.
    """


class ConfigError(BhaAdvisorError, ValueError):
    """A configuration file is malformed: names the file, the key and the value."""

    def __init__(self, source: str, key: str, value: object, reason: str) -> None:
        self.source = source
        self.key = key
        self.value = value
        self.reason = reason
        super().__init__(f"{source}: key {bounded_repr(key)} = {bounded_repr(value)}: {reason}")
