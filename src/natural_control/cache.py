"""Disk cache of representation images: atomic writes, checksummed files, self-healing.

A cached array is an ordinary ``.npy`` file followed by a trailer (``MAGIC`` + the SHA-256 of
everything before it), so ``numpy.load`` reads it as is. Files are written to a temporary
name in the cache folder and renamed into place, so a crash never leaves a half file under
a real name; a file whose checksum does not match is reported with a warning and rebuilt.
"""

from __future__ import annotations

import hashlib
import json
import os
import uuid
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from .errors import InputError

MAGIC = b"NCSHA256"
_TRAILER = len(MAGIC) + 32
_BLOCK = 16 * 2**20


class CorruptCacheWarning(UserWarning):
    """A cache file failed its checksum and is being rebuilt."""


def default_cache_dir() -> Path:
    """``$NATURAL_CONTROL_CACHE`` if set, else the user cache folder of ``natural-control``."""
    env = os.environ.get("NATURAL_CONTROL_CACHE")
    if env:
        return Path(env).expanduser()
    import platformdirs

    return Path(platformdirs.user_cache_dir("natural-control"))


def _file_digest(path: Path, length: int) -> bytes:
    h = hashlib.sha256()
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
        return self.root / f"{key}.npy"

    def load(self, key: str) -> np.ndarray | None:
        """The cached array (read-only memory map) if present and intact, else None.

        A corrupt file is removed with a :class:`CorruptCacheWarning`.
        """
        path = self.path(key)
        if not path.exists():
            return None
        size = path.stat().st_size
        with open(path, "rb") as f:
            f.seek(max(0, size - _TRAILER))
            trailer = f.read()
        if size <= _TRAILER or trailer[: len(MAGIC)] != MAGIC or _file_digest(path, size - _TRAILER) != trailer[len(MAGIC) :]:
            warnings.warn(f"cache file {path} is corrupt (checksum mismatch); rebuilding it.", CorruptCacheWarning, stacklevel=3)
            path.unlink(missing_ok=True)
            return None
        return np.load(path, mmap_mode="r")

    def get_or_build(
        self, parts: dict[str, Any], shape: tuple[int, ...], dtype: np.dtype, build: Callable[[np.ndarray], None]
    ) -> np.ndarray:
        """The array for ``parts``: from disk, or made by ``build(out)`` filling a disk-backed ``out``."""
        key = self.key({**parts, "shape": list(shape), "dtype": np.dtype(dtype).str})
        found = self.load(key)
        if found is not None:
            return found
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"the cache folder {self.root} cannot be created ({exc}); choose a writable --cache-dir or use --no-cache.") from None
        tmp = self.root / f".{key}.{os.getpid()}.{uuid.uuid4().hex}.tmp"
        try:
            out = np.lib.format.open_memmap(tmp, mode="w+", dtype=dtype, shape=shape)
            build(out)
            del out  # unmapped; the page cache holds the data, and the checksum guards it on disk
            digest = _file_digest(tmp, tmp.stat().st_size)
            with open(tmp, "ab") as f:
                f.write(MAGIC + digest)
            os.replace(tmp, self.path(key))
        finally:
            tmp.unlink(missing_ok=True)
        return np.load(self.path(key), mmap_mode="r")
