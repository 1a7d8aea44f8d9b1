"""Opening input files safely: regular files only, and never more bytes than a stated bound.

Every input that bha_advisor reads by path (bags, logs, surveys, maps, params files,
calibration states, summaries) is opened through :func:`open_regular`: the path is opened
with ``O_NONBLOCK`` (so a FIFO with no writer, a socket or a device never blocks the open),
checked with ``fstat`` on the open descriptor (so nothing can swap the file between a
check and the open), and refused by name unless it is a regular file. :func:`read_bounded`
adds a size bound that is checked from ``fstat`` before a byte is read, and again while
reading (a file that grows meanwhile is refused, not read whole).

Pure standard library; no ROS, no file formats.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
from pathlib import Path
from typing import BinaryIO

from bha_advisor.errors import BhaAdvisorError


class InputFileError(BhaAdvisorError, ValueError):
    """An input file cannot be read: names what it is, the path and the cause."""

    def __init__(self, what: str, path: str | Path, reason: str) -> None:
        self.what = what
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{what} {self.path}: {reason}")


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    return "not a regular file"


def open_regular(path: str | Path, what: str, max_bytes: int | None = None) -> BinaryIO:
    """Open ``path`` for binary reading if, and only if, it is a regular file.

    Args:
        path: The file to open.
        what: What the file is, for the error message ("calibration state", "drilling log").
        max_bytes: If given, a file larger than this (by ``fstat``) is refused before reading.

    Raises:
        InputFileError: the path does not exist, cannot be opened, is not a regular file
            (a FIFO, a directory, a device), or is larger than ``max_bytes``.
    """
    p = Path(path)
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise InputFileError(what, p, "no such file") from None
    except IsADirectoryError:
        raise InputFileError(what, p, "is a directory, not a file") from None
    except OSError as exc:
        if exc.errno == errno.ENXIO:  # a socket (or a FIFO's peer) cannot be opened: say what it is
            with contextlib.suppress(OSError):
                mode = os.stat(p).st_mode
                if not stat.S_ISREG(mode):
                    raise InputFileError(what, p, f"is {_kind(mode)}, not a regular file; "
                                                  "refusing to read it") from None
        raise InputFileError(what, p, f"cannot be opened: {exc.strerror or type(exc).__name__}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise InputFileError(what, p, f"is {_kind(st.st_mode)}, not a regular file; refusing to read it")
        if max_bytes is not None and st.st_size > max_bytes:
            raise InputFileError(what, p, f"is {st.st_size} bytes, more than the limit of {max_bytes} bytes")
        os.set_blocking(fd, True)
        return open(fd, "rb", closefd=True)
    except BaseException:
        os.close(fd)
        raise


def read_bounded(path: str | Path, what: str, max_bytes: int) -> bytes:
    """Read a whole regular file of at most ``max_bytes`` bytes.

    The size is checked before reading and again while reading, so a file that grows past the
    bound is refused rather than read whole.

    Raises:
        InputFileError: as :func:`open_regular`, or the file grew past ``max_bytes``.
    """
    with open_regular(path, what, max_bytes) as fh:
        try:
            data = fh.read(max_bytes + 1)
        except OSError as exc:
            cause = exc.strerror or type(exc).__name__
            raise InputFileError(what, path, f"cannot be read: {cause}") from None
    if len(data) > max_bytes:
        raise InputFileError(what, path, f"is more than the limit of {max_bytes} bytes")
    return data


def check_regular(path: str | Path, what: str) -> None:
    """Raise :class:`InputFileError` unless ``path`` is an existing regular file (opened, not stat-ed)."""
    open_regular(path, what).close()
