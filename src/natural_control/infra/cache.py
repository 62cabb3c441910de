"""Disk cache of representation images and other results: atomic writes, checksummed files, self-healing.

A cached array is an ordinary ``.npy`` file followed by a trailer (``MAGIC`` + the SHA-256 of
its key and of everything before the trailer), so ``numpy.load`` reads it as is, and a valid
entry copied under another key fails its check. Files are written to a temporary name in the
cache folder (space reserved first) and renamed into place, so a crash never leaves a half
file under a real name; a file whose checksum does not match is reported with a warning and
rebuilt, and an entry that is not a regular file is left alone and computed without the cache.
Processes that need the same missing entry at once (a run's parallel units, Dask workers on a
shared cache) build it once: the others wait on a lock beside it and read what it wrote. A
record (``store_record``: a unit's rows, say) is a JSON value kept the same way, as the array of
its UTF-8 bytes.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from .errors import InputError
from .files import exclusive_lock, file_kind, replace, reserved_memmap, temporary_path, writable_path

MAGIC = b"NCSHA256"
_TRAILER = len(MAGIC) + 32
_BLOCK = 16 * 2**20


class CorruptCacheWarning(UserWarning):
    """A cache entry failed its checksum, or is not a regular file, and is being rebuilt."""


def default_cache_dir() -> Path:
    """``$NATURAL_CONTROL_CACHE`` if set, else the user cache folder of ``natural-control``."""
    env = os.environ.get("NATURAL_CONTROL_CACHE")
    if env:
        return Path(env).expanduser()
    import platformdirs

    return Path(platformdirs.user_cache_dir("natural-control"))


def _file_digest(path: Path, length: int, key: str) -> bytes:
    h = hashlib.sha256(key.encode())
    with open(path, "rb") as f:
        left = length
        while left > 0:
            block = f.read(min(_BLOCK, left))
            if not block:
                break
            h.update(block)
            left -= len(block)
    return h.digest()


class Cache:
    """Arrays on disk under ``root``, keyed by a JSON-able description of what they hold."""

    def __init__(self, root: str | Path | None = None):
        self.root = Path(root).expanduser() if root is not None else default_cache_dir()

    def __repr__(self) -> str:
        return f"Cache({str(self.root)!r})"

    @staticmethod
    def key(parts: dict[str, Any]) -> str:
        """Hex key of ``parts`` plus the package version."""
        text = json.dumps({**parts, "version": __version__}, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:40]

    def path(self, key: str) -> Path:
        """The file of the array stored under ``key``."""
        return self.root / f"{key}.npy"

    def array_path(self, parts: dict[str, Any], shape: tuple[int, ...], dtype: np.dtype) -> Path:
        """Where ``get_or_build`` keeps the array for ``parts`` of this shape and dtype."""
        return self.path(self.key({**parts, "shape": list(shape), "dtype": np.dtype(dtype).str}))

    def prepare(self) -> None:
        """Create the cache folder and sweep what killed runs left in it; InputError if it cannot be written."""
        try:
            writable_path(self.root, directory=True, role="cache")
        except InputError as error:
            raise InputError(
                f"{error} Choose another --cache-dir (or NATURAL_CONTROL_CACHE), or use --no-cache."
            ) from None

    def load(self, key: str) -> np.ndarray | None:
        """The cached array (read-only memory map) if present and intact, else None.

        A corrupt file is removed, and an entry that is not a regular file left alone, with a
        ``CorruptCacheWarning``.
        """
        path = self.path(key)
        kind = file_kind(path)
        if kind is not None:
            warnings.warn(
                f"cache entry {path} is {kind}, not a regular file; computing without the cache "
                "(remove it to cache this array again).",
                CorruptCacheWarning,
                stacklevel=3,
            )
            return None
        if not path.exists():
            return None
        size = path.stat().st_size
        with open(path, "rb") as f:
            f.seek(max(0, size - _TRAILER))
            trailer = f.read()
        if (
            size <= _TRAILER
            or trailer[: len(MAGIC)] != MAGIC
            or _file_digest(path, size - _TRAILER, key) != trailer[len(MAGIC) :]
        ):
            warnings.warn(
                f"cache file {path} is corrupt or not the entry of its key (checksum mismatch); rebuilding it.",
                CorruptCacheWarning,
                stacklevel=3,
            )
            path.unlink(missing_ok=True)
            return None
        return np.load(path, mmap_mode="r")

    def get_or_build(
        self, parts: dict[str, Any], shape: tuple[int, ...], dtype: np.dtype, build: Callable[[np.ndarray], None]
    ) -> np.ndarray:
        """The array for ``parts``: from disk, or made by ``build(out)`` filling a disk-backed ``out``."""
        path = self.array_path(parts, shape, dtype)
        key = path.stem
        self.prepare()
        found = self.load(key)
        if found is not None:
            return found
        if file_kind(path) is not None:
            out = np.empty(shape, dtype)
            build(out)
            return out
        with exclusive_lock(path.with_name(f".{key}.lock"), quiet=True):
            found = self.load(key)  # built by the process this one waited for
            return found if found is not None else self._build(path, shape, dtype, build)

    def record_path(self, parts: dict[str, Any]) -> Path:
        """Where ``store_record`` keeps the JSON value for ``parts`` (whatever its length)."""
        return self.path(self.key({**parts, "record": True}))

    def load_record(self, parts: dict[str, Any]) -> Any:
        """The JSON value kept for ``parts`` by ``store_record``, if present and intact, else None."""
        found = self.load(self.record_path(parts).stem)
        return None if found is None else json.loads(found.tobytes())

    def store_record(self, parts: dict[str, Any], value: Any) -> None:
        """Keep the JSON value ``value`` (strict JSON) for ``parts``, as an array entry is kept:
        written to a temporary name, checksummed, renamed into place.
        """
        data = np.frombuffer(json.dumps(value, allow_nan=False).encode(), np.uint8)
        path = self.record_path(parts)
        self.prepare()
        if file_kind(path) is None:
            with exclusive_lock(path.with_name(f".{path.stem}.lock"), quiet=True):
                self._build(path, data.shape, np.uint8, lambda out: np.copyto(out, data))

    def _build(
        self, path: Path, shape: tuple[int, ...], dtype: np.dtype, build: Callable[[np.ndarray], None]
    ) -> np.ndarray:
        """Build the array into a temporary file and move it to ``path`` with its checksum."""
        key = path.stem
        tmp = temporary_path(path)
        try:
            out = reserved_memmap(tmp, dtype, shape, extra=_TRAILER)
            size = out.offset + out.nbytes
            build(out)
            del out  # unmapped; the page cache holds the data, and the checksum guards it on disk
            digest = _file_digest(tmp, size, key)
            with open(tmp, "r+b") as f:
                f.seek(size)
                f.write(MAGIC + digest)  # into the space reserved for it
            replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
        return np.load(path, mmap_mode="r")
