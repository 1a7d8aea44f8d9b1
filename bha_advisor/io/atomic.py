"""Atomic file and directory writers: a temporary in the same directory, renamed on success.

Every output of bha_advisor goes through these, so a failed or interrupted command never
leaves a half-written file where a good one was, and never overwrites its own input:

- :func:`atomic_file` yields a file object on ``.<name>.<random>.tmp`` beside the target;
  on a clean exit the data is flushed, fsynced and ``os.replace``-d onto the target (atomic
  on POSIX within one file system); on an exception the temporary is removed and the target
  is untouched.
- :func:`atomic_dir` yields a temporary directory beside the target folder; on success it is
  swapped in. A target that holds only files the writer owns is replaced as a whole (renamed
  aside, the new one renamed in, the old one removed). A target that also holds other files
  (``--out .``) is never deleted: the new files are moved in one by one with ``os.replace``,
  the ``commit_last`` file (a summary) removed first and moved in last, so a reader never
  sees a new result beside an old summary.
- :func:`refuse_same_file` raises when an output would be one of the inputs, or two outputs
  one file (also through a symlink or a hard link).

A writer killed outright (SIGKILL, power loss) cannot remove its temporaries. Each
temporary folder holds a lock file (``flock``, released by the kernel when its process dies)
whose mark says whether what it holds can be made again: a replay's or a report's can
(``reclaim_killed=True``), a recording's cannot (it is to be recovered). The next
:func:`atomic_dir` of the same target (the next ``replay`` or ``record`` into that folder)
removes the temporaries beside it that are ours, reclaimable and unlocked
(:func:`sweep_stale`): nothing else is touched, not a folder of another name, not one without
our lock file, not a killed recording, not one whose writer still runs. A temporary file
(``.<name>.<8 random>.bha.tmp``) is itself held locked from its creation until it is renamed
onto the target or removed, and the next :class:`AtomicFile` or :func:`staged_path` of the
same target removes the unlocked ones of that name that are regular files of this user
(:func:`sweep_stale_files`).

Pure standard library; no ROS, no file formats.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any, Literal

from bha_advisor.errors import BhaAdvisorError

TMP_SUFFIX = ".tmp"
FILE_TMP_SUFFIX = ".bha.tmp"  # a temporary file's: ours (a folder's is TMP_SUFFIX, marked by its lock file)
_RANDOM = "[a-z0-9_]{8}"  # what tempfile.mkstemp/mkdtemp put between prefix and suffix
TEMP_ATTEMPTS = 100  # new names tried when a sweeper took the fresh temporary before it was locked


class OutputError(BhaAdvisorError):
    """An output cannot be written (names the path and the cause), or would overwrite an input."""


def _describe(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _umask() -> int:
    old = os.umask(0)
    os.umask(old)
    return old


def _parent(target: Path) -> Path:
    parent = target.parent
    if not parent.exists():
        raise OutputError(f"{target}: cannot write: directory {parent} does not exist")
    if not parent.is_dir():
        raise OutputError(f"{target}: cannot write: {parent} is not a directory")
    return parent


def _identities(p: Path) -> set[tuple[object, ...]]:
    """What makes two paths one file: the resolved path, and for an existing file device and inode."""
    ids: set[tuple[object, ...]] = set()
    with contextlib.suppress(OSError, RuntimeError, ValueError):  # RuntimeError: a symlink loop
        ids.add(("path", str(p.resolve())))
    with contextlib.suppress(OSError, ValueError):  # ValueError: a NUL in the path
        st = os.stat(p)
        ids.add(("inode", st.st_dev, st.st_ino))
    return ids


def same_file(a: Path, b: Path) -> bool:
    """True if ``a`` and ``b`` are one file: the same resolved path, or (both existing) the same inode."""
    return bool(_identities(a) & _identities(b))


def refuse_same_file(inputs: Iterable[str | Path], *outputs: str | Path) -> None:
    """Raise :class:`OutputError` if an output is one of the inputs, or two outputs are one file.

    Compares resolved paths (symlinks followed) and, for existing files, device and inode
    (hard links), so no spelling of a path (relative, through a symlink, a hard link) gets past.
    Each path is resolved once: the cost grows with the number of paths, not their product.
    """
    read: dict[tuple[object, ...], str | Path] = {}
    for i in inputs:
        for key in _identities(Path(i)):
            read.setdefault(key, i)
    written: dict[tuple[object, ...], str | Path] = {}
    for o in outputs:
        ids = _identities(Path(o))
        for key in ids:
            if key in read:
                raise OutputError(f"{o}: the output is the input {read[key]}; refusing to overwrite it")
        for key in ids:
            if key in written:
                raise OutputError(f"{o}: the same file as the output {written[key]}; "
                                  "refusing to write it twice")
        for key in ids:
            written.setdefault(key, o)


def _file_pattern(target: Path) -> re.Pattern[str]:
    return re.compile(rf"\.{re.escape(target.name)}\.{_RANDOM}{re.escape(FILE_TMP_SUFFIX)}")


def _same_inode(a: os.stat_result, b: os.stat_result) -> bool:
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def sweep_stale_files(target: str | Path) -> list[Path]:
    """Remove the temporary files a killed writer of ``target`` left beside it; return them.

    Only entries named as :class:`AtomicFile` names them (``.<name>.<8 random>.bha.tmp``), that
    are regular files (a symlink is not followed) of this user, and that no process holds
    locked (a writer holds its temporary locked until it is renamed or removed; the kernel
    releases the lock of a killed one) are removed; nothing else is touched.
    """
    t = Path(target)
    pattern = _file_pattern(t)
    done: list[Path] = []
    try:
        entries = os.listdir(t.parent)
    except OSError:
        return done
    for entry in entries:
        if pattern.fullmatch(entry) is None:
            continue
        path = t.parent / entry
        try:
            fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
        except OSError:  # gone, a symlink, or not ours to read
            continue
        try:
            st = os.fstat(fd)
            if not stat.S_ISREG(st.st_mode) or st.st_uid != os.geteuid():
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:  # held: its writer is at work
                continue
            if _same_inode(os.lstat(path), st):  # still the file we locked under that name
                os.unlink(path)
                done.append(path)
        except OSError:
            continue
        finally:
            os.close(fd)
    return done


def _locked_temp(target: Path, parent: Path) -> tuple[int, Path]:
    """A new temporary file beside ``target``, held locked (``flock``) by the returned descriptor.

    Old temporaries of ``target`` whose writer is gone are removed first. A sweeper running at
    the same moment can take a fresh temporary for a stale one in the instant before it is
    locked; then it is gone (or about to be) and another name is tried.
    """
    sweep_stale_files(target)
    for _ in range(TEMP_ATTEMPTS):
        fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=FILE_TMP_SUFFIX, dir=parent)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            if _same_inode(os.lstat(name), os.fstat(fd)):
                return fd, Path(name)
        except OSError:
            pass
        with contextlib.suppress(OSError):
            if _same_inode(os.lstat(name), os.fstat(fd)):
                os.unlink(name)
        os.close(fd)
    raise OSError(f"no temporary file could be held after {TEMP_ATTEMPTS} attempts")


class AtomicFile:
    """A file being written atomically (see :func:`atomic_file`); usable outside a ``with``.

    ``partial`` is the temporary's path while open. :meth:`commit` renames it onto ``target``;
    :meth:`discard` removes it.
    """

    def __init__(self, target: str | Path, mode: Literal["wb", "w"] = "wb",
                 encoding: str | None = None) -> None:
        self.target = Path(target)
        if self.target.is_dir():
            raise OutputError(f"{self.target}: cannot write: it is a directory")
        parent = _parent(self.target)
        try:
            fd, self.partial = _locked_temp(self.target, parent)  # locked until renamed or removed
        except OSError as exc:
            raise OutputError(f"{self.target}: cannot write in {parent}: {_describe(exc)}") from None
        try:
            os.chmod(fd, 0o666 & ~_umask())  # the mode a plain open() would give
        except OSError:
            pass  # some file systems (e.g. /proc-like) refuse chmod; the mode is cosmetic
        self.file: IO[bytes] | IO[str]
        if mode == "wb":
            self.file = os.fdopen(fd, "wb")
        else:
            self.file = os.fdopen(fd, "w", encoding=encoding or "utf-8", newline="")
        self.done = False

    def commit(self) -> None:
        """Flush, fsync and rename the temporary onto the target."""
        if self.done:
            return
        self.done = True
        try:
            self.file.flush()
            os.fsync(self.file.fileno())
            os.replace(self.partial, self.target)  # still locked: no sweeper can take it first
        except OSError as exc:
            self._remove()
            with contextlib.suppress(OSError):
                self.file.close()
            raise OutputError(f"{self.target}: cannot write: {_describe(exc)}") from None
        try:
            self.file.close()
        except OSError as exc:
            raise OutputError(f"{self.target}: cannot write: {_describe(exc)}") from None

    def discard(self) -> None:
        """Close and remove the temporary; the target stays as it was."""
        if self.done:
            return
        self.done = True
        self._remove()  # while still locked: it is ours to remove
        with contextlib.suppress(OSError):
            self.file.close()

    def _remove(self) -> None:
        with contextlib.suppress(OSError):
            self.partial.unlink()


@contextlib.contextmanager
def atomic_file(target: str | Path, mode: Literal["wb", "w"] = "wb") -> Iterator[IO[Any]]:
    """A context manager yielding a file whose content replaces ``target`` on a clean exit.

    Mode ``"w"`` is UTF-8 text. On an exception the temporary is removed, ``target`` untouched.

    Raises:
        OutputError: the directory is missing, not writable, or the target is a directory.
    """
    f = AtomicFile(target, mode)
    try:
        yield f.file
    except BaseException:
        f.discard()
        raise
    f.commit()


def write_bytes(target: str | Path, data: bytes) -> None:
    """Write ``data`` to ``target`` atomically."""
    with atomic_file(target, "wb") as fh:
        fh.write(data)


def write_text(target: str | Path, text: str) -> None:
    """Write UTF-8 ``text`` to ``target`` atomically."""
    with atomic_file(target, "w") as fh:
        fh.write(text)


LOCK_NAME = ".bha_advisor.lock"  # inside each temporary folder: held (flock) while its writer runs
LOCK_MARK = b"bha_advisor atomic_dir temporary\n"  # the lock file's first line: ours, reclaimable
LOCK_MARK_KEEP = b"bha_advisor atomic_dir temporary, kept if killed\n"  # ours, never swept (a recording)


def _locked_dir(prefix: str, suffix: str, parent: Path, mark: bytes = LOCK_MARK) -> tuple[Path, int]:
    """A new temporary folder with our lock file (``mark`` its first line) in it, held (``flock``)
    by the returned descriptor."""
    d = Path(tempfile.mkdtemp(prefix=prefix, suffix=suffix, dir=parent))
    try:
        fd = os.open(d / LOCK_NAME, os.O_RDWR | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o600)
    except OSError:
        shutil.rmtree(d, ignore_errors=True)
        raise
    fcntl.flock(fd, fcntl.LOCK_EX)
    os.write(fd, mark)
    return d, fd


def _release(fd: int) -> None:
    with contextlib.suppress(OSError):
        os.close(fd)  # the lock goes with the descriptor


def _stale(folder: Path) -> bool:
    """Whether ``folder`` is a reclaimable temporary of ours whose writer is gone: our lock file
    in it, with the reclaimable mark (:data:`LOCK_MARK`, not :data:`LOCK_MARK_KEEP`), and no
    process holding its lock (a killed writer's lock is released by the kernel)."""
    try:
        fd = os.open(folder / LOCK_NAME,
                     os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError:  # no lock file (not ours, or its writer is committing it): leave it
        return False
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode) or os.read(fd, len(LOCK_MARK_KEEP) + 1) != LOCK_MARK:
            return False
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:  # held: a writer is at work in it now
            return False
        return True
    finally:
        os.close(fd)


def sweep_stale(target: str | Path) -> list[Path]:
    """Remove the temporaries an interrupted writer (SIGKILL, power loss) left beside ``target``.

    Only folders named as :func:`atomic_dir` names them (``.<name>.<8 random>.tmp`` and
    ``.<name>.old.<8 random>``) that hold our reclaimable lock file, unlocked, are touched: a
    folder of someone else, a killed recording's, or one of a writer still running, is left
    alone. An ``.old`` folder still holding the earlier output while ``target`` is missing
    (killed mid-swap) is put back, not removed.
    Returns the folders removed (or put back).
    """
    t = Path(target)
    name = re.escape(t.name)
    pattern = re.compile(rf"\.{name}\.(?:{_RANDOM}{re.escape(TMP_SUFFIX)}|old\.{_RANDOM})")
    done: list[Path] = []
    try:
        entries = os.listdir(t.parent)
    except OSError:
        return done
    for entry in entries:
        folder = t.parent / entry
        if pattern.fullmatch(entry) is None:
            continue
        try:
            if not stat.S_ISDIR(os.lstat(folder).st_mode) or not _stale(folder):
                continue
        except OSError:  # gone meanwhile
            continue
        earlier = folder / t.name
        with contextlib.suppress(OSError):
            if ".old." in entry and not os.path.lexists(t) and earlier.is_dir():
                os.rename(earlier, t)  # the earlier output, back where it was
            shutil.rmtree(folder)
            done.append(folder)
    return done


def _swap_dir(tmp: Path, target: Path, owned: frozenset[str], commit_last: str | None) -> None:
    if not target.exists():
        os.rename(tmp, target)
        return
    if not target.is_dir():
        raise OutputError(f"{target}: cannot write the output folder: it is a file")
    present = set(os.listdir(target))
    if present <= owned:  # only our own earlier outputs: swap the whole folder
        old, lock = _locked_dir(f".{target.name}.old.", "", target.parent)
        try:
            os.rename(target, old / target.name)
            try:
                os.rename(tmp, target)
            except OSError:
                os.rename(old / target.name, target)
                raise
            shutil.rmtree(old, ignore_errors=True)
        finally:
            _release(lock)
        return
    # Foreign files in the folder: never delete them. Summary out first, in last.
    names = sorted(os.listdir(tmp), key=lambda n: (n == commit_last, n))
    if commit_last is not None:
        with contextlib.suppress(FileNotFoundError):
            (target / commit_last).unlink()
    for n in names:
        dst = target / n
        if dst.is_dir() and not (tmp / n).is_dir():
            raise OutputError(f"{dst}: cannot write: it is a directory")
        os.replace(tmp / n, dst)
    shutil.rmtree(tmp, ignore_errors=True)


@contextlib.contextmanager
def atomic_dir(target: str | Path, owned: Iterable[str], commit_last: str | None = None, *,
               reclaim_killed: bool = False) -> Iterator[Path]:
    """Yield a temporary directory beside ``target``; swap it in on a clean exit.

    Args:
        target: The output folder (created if missing; its parent must exist or is created).
        owned: File names this writer produces. A target holding only these is replaced whole.
        commit_last: The file that marks a complete result (moved in last, removed first).
        reclaim_killed: What the folder holds can be made again (a replay): if its writer is
            killed, the next atomic_dir of ``target`` removes it. False (a recording): it stays
            for the user to recover.

    Raises:
        OutputError: the folder cannot be written.
    """
    t = Path(target)
    owned_set = frozenset(owned)
    try:
        t.parent.mkdir(parents=True, exist_ok=True)
        sweep_stale(t)  # what a killed earlier run left beside it
        if t.exists() and not t.is_dir():
            raise OutputError(f"{t}: cannot write the output folder: it is a file")
        tmp, lock = _locked_dir(f".{t.name}.", TMP_SUFFIX, t.parent,
                                LOCK_MARK if reclaim_killed else LOCK_MARK_KEEP)
        # the folder swapped in keeps the mode of the one it replaces (or a plain mkdir's), not 0700
        os.chmod(tmp, stat.S_IMODE(os.stat(t).st_mode) if t.is_dir() else 0o777 & ~_umask())
    except OSError as exc:
        raise OutputError(f"{t}: cannot create the output folder: {_describe(exc)}") from None
    try:
        try:
            yield tmp
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        try:
            (tmp / LOCK_NAME).unlink()  # not part of the output; the lock stays held until the swap is done
            _swap_dir(tmp, t, owned_set, commit_last)
        except OSError as exc:
            shutil.rmtree(tmp, ignore_errors=True)
            raise OutputError(f"{t}: cannot write the output folder: {_describe(exc)}") from None
    finally:
        _release(lock)


@contextlib.contextmanager
def staged_path(target: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``target`` for a library that writes a file itself.

    On a clean exit the file at the temporary path is renamed onto ``target``; on an
    exception (or if nothing was written there) it is removed and ``target`` is untouched.

    Raises:
        OutputError: the directory is missing or not writable, or the target is a directory.
    """
    t = Path(target)
    if t.is_dir():
        raise OutputError(f"{t}: cannot write: it is a directory")
    parent = _parent(t)
    try:
        fd, tmp = _locked_temp(t, parent)  # the lock is on the file the library writes in place
    except OSError as exc:
        raise OutputError(f"{t}: cannot write in {parent}: {_describe(exc)}") from None
    try:
        try:
            yield tmp
        except BaseException:
            with contextlib.suppress(OSError):
                tmp.unlink()
            raise
        try:
            os.chmod(tmp, 0o666 & ~_umask())
            os.replace(tmp, t)
        except OSError as exc:
            with contextlib.suppress(OSError):
                tmp.unlink()
            raise OutputError(f"{t}: cannot write: {_describe(exc)}") from None
    finally:
        _release(fd)
