"""io/files: only regular files are opened, never blocking on a FIFO, and sizes are bounded."""

from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bha_advisor.io.files import InputFileError, check_regular, open_regular, read_bounded


def test_a_fifo_without_writer_is_refused_without_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(InputFileError, match=r"drilling log .*pipe: is a FIFO"):
        open_regular(fifo, "drilling log")


def test_a_directory_a_socket_and_a_missing_file_are_named(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="directory"):
        check_regular(tmp_path, "params file")
    sock_path = tmp_path / "s.sock"
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.bind(str(sock_path))
        with pytest.raises(InputFileError, match=r"socket|no such device|cannot be opened"):
            check_regular(sock_path, "map file")
    with pytest.raises(InputFileError, match="no such file"):
        check_regular(tmp_path / "absent", "map file")


def test_the_size_bound_is_checked_before_reading(tmp_path: Path) -> None:
    f = tmp_path / "big"
    f.write_bytes(b"x" * 101)
    with pytest.raises(InputFileError, match="101 bytes, more than the limit of 100"):
        read_bounded(f, "summary", 100)
    assert read_bounded(f, "summary", 101) == b"x" * 101


@settings(max_examples=50, deadline=None)
@given(st.binary(max_size=512), st.integers(min_value=0, max_value=600))
def test_read_bounded_returns_the_bytes_or_refuses(tmp_path_factory: pytest.TempPathFactory,
                                                   data: bytes, bound: int) -> None:
    f = tmp_path_factory.mktemp("rb") / "f"
    f.write_bytes(data)
    if len(data) <= bound:
        assert read_bounded(f, "file", bound) == data
    else:
        with pytest.raises(InputFileError, match="limit"):
            read_bounded(f, "file", bound)


def test_the_opened_file_blocks_normally(tmp_path: Path) -> None:
    f = tmp_path / "ok"
    f.write_bytes(b"abc")
    with open_regular(f, "file") as fh:
        assert os.get_blocking(fh.fileno())
        assert fh.read() == b"abc"
