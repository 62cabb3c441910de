"""Safe writing: only regular files are ever replaced, temporary files carry their owner's
PID (so a later run can sweep what a killed one left), disk space is reserved before data is
written, and an exclusive lock keeps two runs from sharing one output.

Every temporary file of the package is named by ``temporary_path``:
``.NAME.natural-control-PID-RANDOM.tmp`` beside the file ``NAME`` it will become.
"""

from __future__ import annotations

import errno
import io
import mmap
import os
import re
import secrets
import shutil
import stat
import sys
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError

KERNEL_FOLDERS = ("proc", "sys")
_TEMPORARY = re.compile(r"\.(.+)\.natural-control-(\d+)-[0-9a-f]{8}\.tmp")
_KINDS = {
    stat.S_IFDIR: "a folder",
    stat.S_IFCHR: "a character device",
    stat.S_IFBLK: "a block device",
    stat.S_IFIFO: "a FIFO",
    stat.S_IFSOCK: "a socket",
}


def file_kind(path: str | os.PathLike) -> str | None:
    """None if ``path`` is a regular file (after symbolic links) or absent, else what it is."""
    try:
        mode = os.stat(path).st_mode
    except OSError as error:
        return None if error.errno in (errno.ENOENT, errno.ENOTDIR) else f"unreachable ({error.strerror})"
    return None if stat.S_ISREG(mode) else _KINDS.get(stat.S_IFMT(mode), "not a regular file")


def refuse_kernel_folders(path: str | os.PathLike, role: str = "output") -> Path:
    """``path`` with symbolic links resolved; InputError if that is under /proc or /sys."""
    real = Path(os.path.realpath(path))
    if real.parts[1:2] and real.parts[1] in KERNEL_FOLDERS:
        raise InputError(
            f"the {role} path {str(path)!r} is under /{real.parts[1]}, which holds no files; choose a path on a disk."
        )
    return real


def check_replaceable(path: str | os.PathLike, role: str = "output") -> None:
    """InputError unless ``path`` is a regular file or absent, outside /proc and /sys."""
    kind = file_kind(refuse_kernel_folders(path, role))
    if kind is not None:
        raise InputError(
            f"the {role} path {str(path)!r} is {kind}, not a regular file; "
            "give the name of a regular file, or of a new one."
        )


def writable_path(path: str | os.PathLike, *, directory: bool = False, role: str = "output") -> Path:
    """Check (creating folders as needed) that ``path`` can be written; InputError if not.

    Temporary files that killed runs left in its folder are removed.
    """
    if not str(path).strip():  # Path("") is the current folder
        raise InputError(f"the {role} path is empty; name a file or folder (use '.' for the current folder).")
    path = Path(path)
    folder = path if directory else path.parent
    if directory:
        refuse_kernel_folders(folder, role)
    else:
        check_replaceable(path, role)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InputError(f"cannot create the {role} folder {str(folder)!r}: {error.strerror}.") from None
    if not os.access(folder, os.W_OK):
        raise InputError(f"the {role} folder {str(folder)!r} is not writable.")
    sweep_temporaries(folder)
    return path


def temporary_path(path: Path) -> Path:
    """A fresh temporary name beside ``path``, carrying this process's PID."""
    return path.with_name(f".{path.name}.natural-control-{os.getpid()}-{secrets.token_hex(4)}.tmp")


def sweep_temporaries(folder: Path) -> None:
    """Remove the temporary files in ``folder`` whose process is no longer running."""
    try:
        names = os.listdir(folder)
    except OSError:
        return
    for name in names:
        match = _TEMPORARY.fullmatch(name)
        if match and not _running(int(match[2])) and stat.S_ISREG(os.lstat(folder / name).st_mode):
            (folder / name).unlink(missing_ok=True)


def _running(pid: int) -> bool:
    if os.name == "nt":  # os.kill(pid, 0) terminates the process there: keep its files
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def replace(temporary: Path, path: Path) -> None:
    """Move ``temporary`` onto ``path``, which must be a regular file or absent."""
    check_replaceable(path)
    os.replace(temporary, path)


@contextmanager
def space_for(path: Path, size: int) -> Iterator[None]:
    """Turn a full disk while writing ``size`` bytes to ``path`` (or to its temporary file) into an InputError."""
    try:
        yield
    except OSError as error:
        if error.errno != errno.ENOSPC:
            raise
        match = _TEMPORARY.fullmatch(path.name)
        target = path.with_name(match[1]) if match else path
        free = shutil.disk_usage(path.parent).free
        raise InputError(
            f"no space left on the device for {target}: it needs {_megabytes(size)} in {path.parent}, "
            f"which has {_megabytes(free)} free."
        ) from None


def _megabytes(size: int) -> str:
    return f"{size / 1e6:.1f} MB" if size >= 1e5 else f"{size} bytes"


def atomic_write(path: str | os.PathLike, write: Callable[[Any], None], binary: bool = False) -> None:
    """Call ``write(file)`` on an in-memory file, then write it to a temporary file beside
    ``path`` (its space reserved first) and rename that into place.
    """
    path = Path(path)
    buffer: Any = io.BytesIO() if binary else io.StringIO(newline="")
    write(buffer)
    data = buffer.getvalue() if binary else buffer.getvalue().encode()
    check_replaceable(path)
    temporary = temporary_path(path)
    try:
        with space_for(path, len(data)), open(temporary, "xb") as file:
            allocate(file.fileno(), 0, len(data))
            file.write(data)
            file.flush()
            os.fsync(file.fileno())
        replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def allocate(descriptor: int, start: int, end: int) -> None:
    """Allocate bytes ``start`` to ``end`` of the open file ``descriptor`` on disk now, so that a
    full disk fails here rather than midway: by ``posix_fallocate`` where the system has it
    (Linux), else (macOS, Windows) by writing zeros there, which the caller then overwrites.
    """
    if end <= start:
        return
    if hasattr(os, "posix_fallocate"):
        os.posix_fallocate(descriptor, start, end - start)
        return
    chunk = 1 << 24
    os.lseek(descriptor, start, os.SEEK_SET)
    for offset in range(start, end, chunk):
        os.write(descriptor, bytes(min(chunk, end - offset)))
    os.lseek(descriptor, 0, os.SEEK_SET)


def reserved_memmap(path: Path, dtype: Any, shape: tuple[int, ...], extra: int = 0) -> np.memmap:
    """A new ``.npy`` memory map at the temporary ``path``, its disk space (plus ``extra``
    bytes after the array) allocated now, so a full disk is an InputError, not a SIGBUS.
    """
    header = 128  # at least; the exact offset is known once the file exists
    with space_for(path, header + int(np.prod(shape)) * np.dtype(dtype).itemsize + extra):
        matrix = np.lib.format.open_memmap(path, mode="w+", dtype=dtype, shape=shape)
        descriptor = os.open(path, os.O_RDWR)
        try:
            allocate(descriptor, matrix.offset, matrix.offset + matrix.nbytes + extra)
        finally:
            os.close(descriptor)
    return matrix


def give_back_pages(array: np.ndarray) -> None:
    """Let the kernel take back the resident pages of a file-backed array (``np.memmap`` or a view
    of one): they stop counting in this process's resident memory, and are read from the file
    again where used. An array in memory is left as it is.
    """
    mapped = _mapping(array)
    if mapped is not None:
        mapped.madvise(mmap.MADV_DONTNEED)


def _mapping(array: np.ndarray) -> mmap.mmap | None:
    """The file mapping under a ``np.memmap`` (or a view of one); None for an array in memory."""
    mapped = getattr(array, "_mmap", None)
    return mapped if isinstance(mapped, mmap.mmap) else None


def pages_where_touched(array: np.ndarray, untouched: Iterable[tuple[int, int]] | None = None) -> np.ndarray:
    """``array``, its file's pages from now on mapped only where touched, for an array that is
    filled or read in parts (a triangle, column by column).

    On a disk file system a fault otherwise maps more than its page: read-ahead and larger
    page-cache folios bring in the pages around it, and the kernel maps with it any page of the
    file already cached nearby (a checksum's read caches them all). So the mapping takes no
    read-ahead (``MADV_RANDOM``), and the cached pages inside the byte ranges ``untouched`` are
    dropped (``POSIX_FADV_DONTNEED``: they are clean, and read again if used). The ranges count
    from the mapped array's first byte, so ``array`` is then the whole mapped array, not a view of
    part of it. An array in memory is returned as it is, and either step is left out on a system
    without it.
    """
    mapped = _mapping(array)
    if mapped is None:
        return array
    if hasattr(mmap, "MADV_RANDOM"):
        mapped.madvise(mmap.MADV_RANDOM)
    if untouched is not None and hasattr(os, "posix_fadvise"):
        descriptor = os.open(array.filename, os.O_RDONLY)
        try:
            for start, end in untouched:
                os.posix_fadvise(descriptor, array.offset + start, end - start, os.POSIX_FADV_DONTNEED)
        finally:
            os.close(descriptor)
    return array


@contextmanager
def exclusive_lock(path: Path, quiet: bool = False) -> Iterator[None]:
    """Hold an exclusive lock on the file ``path`` (made for it, removed after), waiting while
    another process holds it, with a message unless ``quiet``.

    The lock is ``filelock``'s, on every platform. It keeps a POSIX lock file, so this removes
    it while the lock is still held: a process waiting for the lock then takes it on a file no
    longer in the folder, which ``filelock`` sees and tries the path afresh. On Windows,
    ``filelock`` removes the file itself.
    """
    from filelock import FileLock, Timeout  # imported with the first lock: a command that takes none does without it

    check_replaceable(path)
    lock = FileLock(path, mode=0o644)
    try:
        lock.acquire(blocking=False)
    except Timeout:
        if not quiet:
            print(
                f"natural-control: another run is writing {path.parent} ({path.name}); waiting for it to finish.",
                file=sys.stderr,
            )
        lock.acquire()
    try:
        yield
    finally:
        try:
            if os.name == "posix":
                path.unlink(missing_ok=True)
        finally:
            lock.release()
