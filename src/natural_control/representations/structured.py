"""The design matrix as a structured linear operator: LSQR without forming ``Phi``.

A representation with ``linear_code`` codes patches linearly, ``codes = inputs @ matrix``.
With mosaic extraction its representation image is tiled by the codes of its
``code_size`` (``c``) code patches, so a state's ``s A x s A`` feature block is cut from the
codes of the few code patches its window touches ("pieces"). Along each axis a piece is
identified by its shift ``m = j c - o`` (pixels; window offset ``o`` on the code grid, piece
``j``): code row ``y`` of the piece is window row ``y + m s``. So for any ``r``::

    (Phi r)_i = sum over the pieces (my, mx) of state i of  inputs[tile] . (matrix @ R[my, mx])

where ``R[my, mx]`` is the ``s c x s c`` part of ``r`` (as an image, zero outside) that the
piece covers. All ``R[my, mx]`` together make one GEMM with ``matrix``, whatever the state
count; the rest is one small matrix-vector product per offset class (at most ``c^2``
classes). ``Phi^T y`` is the transpose of the same steps. Aligned extraction is the case
``c = A``: each state is one piece, the code of its own patch.

Memory: the inputs gathered per state and piece (``n * pieces * c^2`` floats) instead of
``n * (s A)^2``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.sparse.linalg import LinearOperator

from ..errors import InputError
from ..images import ImageSource
from .base import code_patches

OPERATORS: tuple[str, ...] = ("dense", "structured", "auto")

FLOPS_PER_BYTE = 3.0
"""``auto`` cost model: GEMM flops that cost as much as one byte of the dense matrix streamed."""
INPUT_WEIGHT = 6.0
"""``auto`` cost model: a byte of the gathered inputs costs this many dense bytes (it is read in
up to ``c^2`` small products, not one long one). Both constants: fitted to
``benchmarks/bench_structured.py`` at x64, R = 20 and 42, on this 2-core machine under load."""


def check_operator(kind: str) -> None:
    """InputError unless ``kind`` is one of :data:`OPERATORS`."""
    if kind not in OPERATORS:
        raise InputError(f"unknown operator {kind!r}; choose one of {', '.join(OPERATORS)}.")


def supports_structured(representation: Any, extraction: str) -> bool:
    """Whether ``representation`` codes patches linearly (``linear_code``) and, for mosaic,
    tiles its representation image by codes of ``code_size`` patches."""
    if not callable(getattr(representation, "linear_code", None)):
        return False
    return extraction == "aligned" or getattr(representation, "code_size", None) is not None


class StructuredDesign(LinearOperator):
    """``Phi`` (n states x (s A)^2 features, float64) as ``matvec``/``rmatvec``.

    ``codes``: per distinct code matrix ``(K, (s c)^2)``, its groups ``(rows, inputs, combos)``:
    the states of one offset class, their gathered inputs ``(n_k, pieces * K)`` and the
    pieces' flat indices into the ``shifts x shifts`` grid. ``shifts``: the sorted piece
    shifts in feature pixels (``m s``); ``tile``: ``s c``; ``window``: ``s A``.
    """

    def __init__(
        self,
        codes: list[tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray, np.ndarray]]]],
        shifts: np.ndarray,
        tile: int,
        window: int,
        n_states: int,
    ) -> None:
        super().__init__(np.float64, (n_states, window * window))
        self.codes = codes
        self.tile = tile
        self.window = window
        self._starts = shifts + tile  # piece origins in the window padded by one tile each side

    def _padded(self) -> np.ndarray:
        side = self.window + 2 * self.tile
        return np.zeros((side, side))

    def _matvec(self, r: np.ndarray) -> np.ndarray:
        t, w, p = self.tile, self.window, len(self._starts)
        padded = self._padded()
        padded[t : t + w, t : t + w] = np.reshape(r, (w, w))
        parts = sliding_window_view(padded, (t, t))[np.ix_(self._starts, self._starts)].reshape(p * p, t * t)
        y = np.empty(self.shape[0])
        for matrix, groups in self.codes:
            v = parts @ matrix.T  # (pieces^2, K): every piece's part of r through the code matrix
            for rows, inputs, combos in groups:
                y[rows] = inputs @ v[combos].ravel()
        return y

    def _rmatvec(self, y: np.ndarray) -> np.ndarray:
        t, w, p = self.tile, self.window, len(self._starts)
        y = np.ravel(y)
        padded = self._padded()
        rows_done = np.zeros((p, t, padded.shape[1]))
        for matrix, groups in self.codes:
            z = np.zeros((p * p, matrix.shape[0]))
            for rows, inputs, combos in groups:
                z[combos] += (y[rows] @ inputs).reshape(len(combos), -1)  # images add up per class
            parts = (z @ matrix).reshape(p, p, t, t)
            for j, start in enumerate(self._starts):  # columns first, then rows
                rows_done[:, :, start : start + t] += parts[:, j]
        for i, start in enumerate(self._starts):
            padded[start : start + t] += rows_done[i]
        return padded[t : t + w, t : t + w].ravel()

    def dense_cost(self) -> float:
        """Bytes one dense product streams: the whole float64 design matrix."""
        return 8.0 * self.shape[0] * self.shape[1]

    def cost(self) -> float:
        """One structured product in dense-byte equivalents: the gathered inputs streamed
        (times :data:`INPUT_WEIGHT`), the piece grid written and read, and the GEMM flops
        over :data:`FLOPS_PER_BYTE`."""
        grid = (len(self._starts) * self.tile) ** 2
        total = 0.0
        for matrix, groups in self.codes:
            total += INPUT_WEIGHT * 8.0 * sum(inputs.size for _, inputs, _ in groups) + 3 * 8.0 * grid
            total += 2.0 * grid * matrix.shape[0] / FLOPS_PER_BYTE
        return total


def _pieces(patch: int, code: int) -> list[np.ndarray]:
    """Per offset ``o`` on the code grid, the shifts ``j c - o`` of the pieces its window covers."""
    return [np.arange((o + patch - 1) // code + 1) * code - o for o in range(code)]


def structured_design(
    source: ImageSource, representation: Any, cells: np.ndarray, patch: int, extraction: str
) -> StructuredDesign:
    """The :class:`StructuredDesign` of the states at ``cells`` (``ImageSource.cells`` order)."""
    if not supports_structured(representation, extraction):
        raise InputError(
            f"{representation!r} has no structured operator for extraction {extraction!r}; use operator 'dense'."
        )
    s = representation.scale
    code = patch if extraction == "aligned" else representation.code_size
    by_shift = _pieces(patch, code)
    offsets = (cells[:, 1:] * patch) % code if extraction == "mosaic" else np.zeros((len(cells), 2), np.int64)
    shifts = np.unique(np.concatenate([by_shift[o] for o in np.unique(offsets)]))
    codes: dict[int, tuple[np.ndarray, list]] = {}  # keyed by the code matrix's identity
    for i, image in enumerate(source.images):
        sel = np.flatnonzero(cells[:, 0] == i)
        if sel.size == 0:
            continue
        if extraction == "aligned":  # one "code patch" per state: its own, on a one-column grid
            patches, grid = source.patches(cells[sel], patch), 1
            top_left = np.column_stack([np.arange(sel.size), np.zeros(sel.size, np.int64)])
        else:
            side = image.usable_side - image.usable_side % code
            grid = side // code
            patches = code_patches(image.pixels[:side, :side], code).reshape(-1, code, code)
            top_left = cells[sel, 1:] * patch // code
        inputs, matrix = representation.linear_code(patches)
        groups = codes.setdefault(id(matrix), (matrix, []))[1]
        klass = offsets[sel, 0] * code + offsets[sel, 1]
        for k in np.unique(klass):
            mine = np.flatnonzero(klass == k)
            my, mx = by_shift[k // code], by_shift[k % code]
            ty = top_left[mine, 0, None] + (my + k // code) // code
            tx = top_left[mine, 1, None] + (mx + k % code) // code
            tiles = ty[:, :, None] * grid + tx[:, None, :]
            combos = (np.searchsorted(shifts, my)[:, None] * len(shifts) + np.searchsorted(shifts, mx)).ravel()
            groups.append((sel[mine], inputs[tiles].reshape(len(mine), -1), combos))
    return StructuredDesign(list(codes.values()), shifts * s, s * code, s * patch, len(cells))
