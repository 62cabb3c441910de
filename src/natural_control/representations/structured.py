"""The design matrix as a structured linear operator: LSQR without forming ``Phi``.

One algorithm, kept whole: its tiles and pieces, its products and its cost model share one
padded layout.

A representation with ``linear_code`` codes patches linearly, ``codes = inputs @ matrix``.
With mosaic extraction its representation image is tiled by the codes of its
``code_size`` (``c``) code patches ("tiles"), so a state's ``s A x s A`` feature block is cut
from the codes of the few tiles its window touches ("pieces"). A piece is identified by its
shift ``(my, mx)``, the tile's origin minus the window's in pixels: code row ``y`` of the piece
is window row ``y + my s``. So for any ``r``::

    (Phi r)_i = sum over the pieces (m, tile) of state i of  inputs[tile] . v[m],
    v[m] = matrix @ R[m],

where ``R[m]`` is the ``s c x s c`` part of ``r`` (as an image, zero outside) that a piece of
shift ``m`` covers. Every ``v[m]`` at once is one FFT correlation (see
``StructuredDesign``), whatever the state count. The tiles fall into classes by their
position on the state grid (at most ``A^2`` classes): the tiles of a class are used by their
states through the same shifts, so ``Phi r`` is one small matrix product per class, reading
each tile's inputs once, and a scatter-add into the states. ``Phi^T y`` is the transpose of
the same steps. Aligned extraction is the case ``c = A``: each state is one piece, the code of
its own patch.

Memory: the tiles' inputs (about the image's pixels, ``c^2`` floats a tile, held in two layouts,
one for each product) and the code matrices' spectra, instead of ``n * (s A)^2`` floats.

Threads: the products are stacks of small matrix products (one per frequency or tile class)
and batches of FFTs. NumPy runs a stack one product after another, so an operator splits each
stack into contiguous parts, one per BLAS thread the process had when the operator was built
(its share of the CPUs: ``threadpoolctl`` limits and a Dask worker's are followed), and gives
the FFTs as many workers. Each part is the same small products, so the results are the same
bytes for any number of parts. Inside a product, and while LSQR iterates on the operator, BLAS
is held to one thread, so that BLAS's own threads do not compete with the parts for the cores.
"""

from __future__ import annotations

import hashlib
import weakref
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
from scipy import fft as sfft
from scipy import sparse
from scipy.sparse.linalg import LinearOperator

from ..images import ImageSource
from ..infra.errors import InputError, unknown
from ..infra.limits import blas_held_to_one, blas_threads_now
from .base import code_patches, fit_to_image

OPERATORS: tuple[str, ...] = ("dense", "structured", "auto")
"""The forms ``design_operator`` gives the design matrix in."""

INPUT_WEIGHT = 2.5
"""``auto`` cost model: a byte of the tiles' inputs costs this many bytes of the dense matrix
streamed (it is read in many small products, not one long one)."""
SPECTRUM_WEIGHT = 2.0
"""``auto`` cost model: the same for a byte of a code matrix's spectrum."""
OVERHEAD_BYTES = 48.0 * 2**20
"""``auto`` cost model: a structured product's fixed work (FFTs, Python), in dense bytes. The
three constants: fitted to ``benchmarks/bench_structured.py`` (sparse-x4, x16 and x64 at R = 6
to 42) on a 2-core machine."""


_SPECTRA: weakref.WeakValueDictionary = weakref.WeakValueDictionary()
"""The code matrices' spectra of the live operators, by the matrix's bytes and the sizes."""


@cache
def _pool(workers: int) -> ThreadPoolExecutor:
    return ThreadPoolExecutor(workers, thread_name_prefix="structured")


def stacked_matmul(a: np.ndarray, b: np.ndarray, workers: int) -> np.ndarray:
    """``a @ b`` for stacks of the same length, in ``workers`` contiguous parts computed by threads.

    Parameters
    ----------
    a, b : ndarray of shape (k, p, q) and (k, q, r)
        The stacks.
    workers : int
        Threads; 1 computes ``a @ b`` in this thread.

    Returns
    -------
    ndarray of shape (k, p, r)
        ``a @ b``; with BLAS held to one thread, the same bytes for any ``workers``.
    """
    k = a.shape[0]
    if workers <= 1 or k < 2 * workers:
        return a @ b
    out = np.empty((k, a.shape[1], b.shape[2]), dtype=np.result_type(a, b))
    bounds = np.linspace(0, k, workers + 1).astype(int)
    parts = [slice(lo, hi) for lo, hi in zip(bounds[:-1], bounds[1:])]
    list(_pool(workers).map(lambda part: np.matmul(a[part], b[part], out=out[part]), parts))
    return out


def check_operator(kind: str) -> None:
    """Check that ``kind`` names an operator form.

    Parameters
    ----------
    kind : str
        An operator name.

    Raises
    ------
    InputError
        Unless ``kind`` is one of ``OPERATORS``.
    """
    if kind not in OPERATORS:
        raise unknown("operator", kind, OPERATORS)


def supports_structured(representation: Any, extraction: str) -> bool:
    """Whether ``representation`` codes patches linearly (``linear_code``) and, for mosaic,
    tiles its representation image by codes of ``code_size`` patches.

    Parameters
    ----------
    representation : Representation
        Any representation.
    extraction : {"mosaic", "aligned"}
        How the features are cut.

    Returns
    -------
    bool
        Whether a ``StructuredDesign`` can be built for it.
    """
    if not callable(getattr(representation, "linear_code", None)):
        return False
    return extraction == "aligned" or getattr(representation, "code_size", None) is not None


class StructuredDesign(LinearOperator):
    """``Phi`` (n states x (s A)^2 features, float64) as ``matvec``/``rmatvec``.

    All pieces of ``r`` through a code matrix at once: feature ``(y s + a, x s + b)`` of a
    block or window is sub-pixel phase ``(a, b)`` of its pixel ``(y, x)``, so a piece's
    product is a sum over the ``s^2`` phases of a ``c x c`` correlation, over the pixel grid,
    of the window's phase image with the matrix's. They are done by FFT, on a side ``L``
    long enough that no shift wraps a piece onto the window.

    Parameters
    ----------
    codes : list of tuple of (matrix, inputs, states, combos)
        Per distinct code matrix, ``matrix`` of shape ``(K, (s c)^2)`` and its tile classes as
        padded arrays: ``inputs (classes, tiles, K)`` (zero rows pad), ``states (classes,
        tiles, slots)`` (the state each tile serves through each of its class's slots;
        ``n_states`` where none) and ``combos (classes, slots)`` (each slot's shift, a flat
        index into the ``shifts x shifts`` grid; ``len(shifts)^2`` where none).
    shifts : ndarray of int
        The sorted piece shifts in pixels.
    scale : int
        ``s``, the representation's scale.
    code : int
        ``c``, the side of a tile (the code patch; ``A`` for aligned extraction).
    patch : int
        ``A``, the side of a state patch.
    n_states : int
        ``n``, the number of states (rows).
    """

    def __init__(
        self,
        codes: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
        shifts: np.ndarray,
        scale: int,
        code: int,
        patch: int,
        n_states: int,
    ) -> None:
        super().__init__(np.float64, (n_states, (scale * patch) ** 2))
        self.scale, self.code, self.patch = scale, code, patch
        self.workers = blas_threads_now()
        self.side = _fft_side(patch, code, shifts)
        self._at = np.ix_(shifts % self.side, shifts % self.side)
        self._flipped = np.ix_(-shifts % self.side, -shifts % self.side)
        self.codes = [
            (self._spectrum(matrix), inputs, _transposed_stack(inputs), *self._slots(states, combos))
            for matrix, inputs, states, combos in codes
        ]

    def _slots(
        self, states: np.ndarray, combos: np.ndarray
    ) -> tuple[np.ndarray, tuple[np.ndarray, sparse.csr_array, list[tuple[int, int, int]]]]:
        """The slots the products use: per run of classes with the same number of used slots
        (``_classes`` puts them so), ``(first class, end, slots)``; the states of those slots
        flat, ``(class, slot, tile)`` within each run; ``combos``; and the 0/1 matrix that adds
        the used slots, in that order, of each shift (no-shift last). A class's unused slots are
        never multiplied: at x64 more than two in five of the padded ones.
        """
        p2 = len(self._at[0]) ** 2
        used = (combos < p2).sum(axis=1)
        cuts = [0, *(np.flatnonzero(np.diff(used)) + 1), len(used)]
        runs = [(int(a), int(b), int(used[a])) for a, b in zip(cuts, cuts[1:])]
        served = np.concatenate([states[a:b, :, :u].transpose(0, 2, 1).ravel() for a, b, u in runs])
        flat = np.concatenate([combos[a:b, :u].ravel() for a, b, u in runs])
        collect = sparse.csr_array((np.ones(flat.size), (flat, np.arange(flat.size))), shape=(p2 + 1, flat.size))
        return served, (combos, collect, runs)

    def _phases(self, blocks: np.ndarray, side: int) -> np.ndarray:
        """``(..., side s, side s)`` feature blocks as ``(..., s^2, side, side)`` phase images."""
        s, lead = self.scale, blocks.shape[:-2]
        split = blocks.reshape(*lead, side, s, side, s)
        return np.moveaxis(split, (-3, -1), (-4, -3)).reshape(*lead, s * s, side, side)

    def _spectrum(self, matrix: np.ndarray) -> np.ndarray:
        """The code matrix's phase images transformed: ``(frequencies, K, s^2)`` complex; one array
        for every operator of this process with the same matrix and sizes while any holds it, so
        that ``products`` takes their columns together.
        """
        key = (
            hashlib.sha256(np.ascontiguousarray(matrix).tobytes()).hexdigest(),
            matrix.shape,
            self.scale,
            self.code,
            self.side,
        )
        spectrum = _SPECTRA.get(key)
        if spectrum is None:
            t = self.scale * self.code
            spectrum = sfft.rfft2(self._phases(matrix.reshape(-1, t, t), self.code), s=(self.side, self.side))
            spectrum = np.ascontiguousarray(spectrum.reshape(*spectrum.shape[:2], -1).transpose(2, 0, 1))
            _SPECTRA[key] = spectrum
        return spectrum

    @staticmethod
    def together(operators: list[StructuredDesign], blocks: list[np.ndarray], transposed: bool) -> list[np.ndarray]:
        """``products`` of several operators' blocks in one call (``lsqr_many`` uses it)."""
        return products(operators, blocks, transposed)

    def _matvec(self, r: np.ndarray) -> np.ndarray:
        return self._matmat(np.reshape(r, (-1, 1)))[:, 0]

    def _rmatvec(self, y: np.ndarray) -> np.ndarray:
        return self._rmatmat(np.reshape(y, (-1, 1)))[:, 0]

    def _matmat(self, X: np.ndarray) -> np.ndarray:
        with blas_held_to_one():
            return products([self], [X])[0]

    def _rmatmat(self, Y: np.ndarray) -> np.ndarray:
        with blas_held_to_one():
            return products([self], [Y], transposed=True)[0]

    def dense_cost(self) -> float:
        """Bytes one dense product streams: the whole float64 design matrix.

        Returns
        -------
        float
            ``8 n (s A)^2``.
        """
        return 8.0 * self.shape[0] * self.shape[1]

    def cost(self) -> float:
        """One structured product in dense-byte equivalents: the tiles' inputs streamed
        (times ``INPUT_WEIGHT``), the code matrices' spectra (times ``SPECTRUM_WEIGHT``)
        and ``OVERHEAD_BYTES``.

        Returns
        -------
        float
            The cost, compared with ``dense_cost`` by ``operator="auto"``.
        """
        return _cost(
            sum(inputs.nbytes for _, inputs, _, _, _ in self.codes),
            sum(spectrum.nbytes for spectrum, _, _, _, _ in self.codes),
        )


def products(operators: list[StructuredDesign], blocks: list[np.ndarray], transposed: bool = False) -> list[np.ndarray]:
    """``Phi X`` (or ``Phi^T Y``) for several operators and blocks of columns at once.

    The steps that read the large arrays, the tiles' inputs and the code matrices' spectra, take
    every column of a block in one matrix product, and operators that share their spectra (built
    from one code: ``structured_design`` shares them) take all their columns in one product with
    it, so ``k`` columns cost far less than ``k`` products. One column alone is exactly the
    product of one vector; a column among others agrees with it to rounding.

    Parameters
    ----------
    operators : list of StructuredDesign
        The operators, of one scale, code and patch side.
    blocks : list of ndarray
        Per operator, its ``(features, k)`` block (``(states, k)`` with ``transposed``).
    transposed : bool, default False
        ``Phi^T Y`` in place of ``Phi X``.

    Returns
    -------
    list of ndarray
        Per operator, ``(states, k)`` (``(features, k)`` with ``transposed``), float64.
    """
    first = operators[0]
    a, L, s, w = first.patch, first.side, first.scale, first.workers
    p, F = len(first._at[0]), L * (L // 2 + 1)
    widths = [block.shape[1] for block in blocks]
    ends = np.cumsum([0, *widths])
    shared = [spectrum for spectrum, *_ in first.codes]
    if any(
        len(op.codes) != len(shared) or any(mine is not theirs for (mine, *_), theirs in zip(op.codes, shared))
        for op in operators
    ):
        return [out for op, block in zip(operators, blocks) for out in products([op], [block], transposed)]
    if not transposed:
        windows = np.concatenate([np.reshape(block.T, (-1, s * a, s * a)) for block in blocks])
        image = sfft.rfft2(first._phases(windows, a), s=(L, L), workers=w).reshape(ends[-1], s * s, F)
        image = np.conj(image.transpose(2, 1, 0))  # (frequencies, s^2, columns)
        outs = [np.zeros((op.shape[0], k)) for op, k in zip(operators, widths)]
        for c, spectrum in enumerate(shared):
            # conj(M) X = conj(M conj(X)), and the inverse transform of a conjugate is the inverse
            # transform read at minus each shift: every piece of each column through the code matrix
            pieces = stacked_matmul(spectrum, image, w).transpose(2, 1, 0).reshape(-1, L, L // 2 + 1)
            v = sfft.irfft2(pieces, s=(L, L), workers=w)[(slice(None), *first._flipped)].reshape(ends[-1], -1, p * p)
            v = np.concatenate([v, np.zeros((*v.shape[:2], 1))], axis=2)  # the no-shift slot
            for op, out, lo, k in zip(operators, outs, ends, widths):
                _, _, inputs_t, states, (combos, _, runs) = op.codes[c]
                gathered = v[lo : lo + k].transpose(0, 2, 1)[:, combos]  # (k, classes, slots, K)
                served = np.concatenate(
                    [
                        stacked_matmul(
                            gathered[:, start:stop, :u].transpose(1, 0, 2, 3).reshape(stop - start, k * u, -1),
                            inputs_t[start:stop],
                            w,
                        )
                        .reshape(stop - start, k, -1)
                        .transpose(1, 0, 2)
                        .reshape(k, -1)
                        for start, stop, u in runs
                    ],
                    axis=1,
                )  # (k, used slots x tiles), in the order of states
                for j in range(k):
                    out[:, j] += np.bincount(states, served[j], op.shape[0] + 1)[:-1]
        return outs
    image = 0
    for c, spectrum in enumerate(shared):
        pieces = []
        for op, block in zip(operators, blocks):
            _, inputs, _, states, (_, collect, runs) = op.codes[c]
            k, tiles = block.shape[1], inputs.shape[1]
            padded = np.ascontiguousarray(np.concatenate([block, np.zeros((1, k))]).T)
            y = np.take(padded, states, axis=1)  # (k, used slots x tiles): a seventh of indexing's time
            z, at = [], 0
            for start, stop, u in runs:
                mine = (
                    y[:, at : at + (stop - start) * u * tiles].reshape(k, stop - start, u, tiles).transpose(1, 0, 2, 3)
                )
                z.append(
                    stacked_matmul(mine.reshape(stop - start, k * u, tiles), inputs[start:stop], w)
                    .reshape(stop - start, k, u, -1)
                    .transpose(0, 2, 1, 3)
                    .reshape((stop - start) * u, -1)
                )
                at += (stop - start) * u * tiles
            z = collect @ np.concatenate(z)
            grid = np.zeros((k, spectrum.shape[1], L, L))
            grid[(slice(None), slice(None), *first._at)] = z[:-1].reshape(p, p, k, -1).transpose(2, 3, 0, 1)
            pieces.append(sfft.rfft2(grid, workers=w).reshape(k, len(grid[0]), F).transpose(2, 1, 0))
        # (frequencies, s^2, columns) as M^T P^T: OpenBLAS takes half the time of P M with few columns
        image = image + stacked_matmul(spectrum.transpose(0, 2, 1), np.concatenate(pieces, axis=2), w)
    phases = sfft.irfft2(image.transpose(2, 1, 0).reshape(-1, L, L // 2 + 1), s=(L, L), workers=w)[:, :a, :a]
    phases = phases.reshape(ends[-1], s, s, a, a).transpose(0, 3, 1, 4, 2).reshape(ends[-1], -1)
    return [np.ascontiguousarray(phases[lo : lo + k].T) for lo, k in zip(ends, widths)]


def _transposed_stack(inputs: np.ndarray) -> np.ndarray:
    """The tiles' inputs as ``(classes, K, tiles)``: ``Phi r`` reads them so, as ``(slots, K) @ (K,
    tiles)`` per class; OpenBLAS took 11.6 ms for the ``(tiles, K) @ (K, slots)`` form of the x64
    R = 42 operator against 8.8 ms (one thread, medians of 30 turns each), and ``Phi^T y`` keeps
    the other layout, where it is the faster one.
    """
    return np.ascontiguousarray(inputs.transpose(0, 2, 1))


def _axis_pieces(origins: np.ndarray, patch: int, code: int) -> tuple[np.ndarray, np.ndarray]:
    """Per window origin (pixels), the tiles its window covers along one axis and their
    shifts (tile origin minus window origin), padded with tile -1 to the most any covers.
    """
    first = origins // code
    count = (origins + patch - 1) // code - first + 1
    tiles = first[:, None] + np.arange(count.max())
    return np.where(np.arange(count.max()) < count[:, None], tiles, -1), tiles * code - origins[:, None]


def _pad(parts: list[np.ndarray], fill: float | int) -> np.ndarray:
    """Arrays of equal rank stacked along a new first axis, each padded with ``fill`` to the largest shape."""
    shape = np.max([q.shape for q in parts], axis=0)
    out = np.full((len(parts), *shape), fill, dtype=parts[0].dtype)
    for i, q in enumerate(parts):
        out[(i, *(slice(k) for k in q.shape))] = q
    return out


def _classes(
    inputs: np.ndarray, uses: np.ndarray, n_states: int, no_shift: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The padded ``inputs``, ``states`` and ``combos`` of ``StructuredDesign`` from the
    ``uses`` ``(state, tile, combo, class)`` of one code matrix's tiles.
    """
    tiles, states, combos = [], [], []
    for klass in np.unique(uses[:, 3]):
        state, tile, combo = uses[uses[:, 3] == klass, :3].T
        mine, row = np.unique(tile, return_inverse=True)
        slots, col = np.unique(combo, return_inverse=True)
        served = np.full((len(mine), len(slots)), n_states)
        served[row, col] = state  # a tile serves each state through a different shift
        tiles.append(inputs[mine])
        states.append(served)
        combos.append(slots)
    order = np.argsort([len(slots) for slots in combos], kind="stable")  # classes with as many slots together
    return tuple(
        _pad([parts[i] for i in order], fill) for parts, fill in ((tiles, 0.0), (states, n_states), (combos, no_shift))
    )


def _check_supported(representation: Any, extraction: str) -> None:
    if not supports_structured(representation, extraction):
        raise InputError(
            f"{representation!r} has no structured operator for extraction {extraction!r}; use operator 'dense'."
        )


def _uses(source: ImageSource, cells: np.ndarray, patch: int, code: int, extraction: str):
    """Per image with states, from the cells alone: its index, its states' rows, its tiles, and
    the uses ``(state, tile, my, mx, class)`` of its tiles (tiles numbered within the image).
    """
    for i, image in enumerate(source.images):
        sel = np.flatnonzero(cells[:, 0] == i)
        if sel.size == 0:
            continue
        if extraction == "aligned":  # one tile per state: its own patch, on a one-column grid
            grid, tiles = 1, sel.size
            origins = np.column_stack([np.arange(sel.size), np.zeros(sel.size, np.int64)]) * patch
        else:
            grid = image.usable_side // code
            tiles, origins = grid * grid, cells[sel, 1:] * patch
        (ty, my), (tx, mx) = (_axis_pieces(origins[:, k], patch, code) for k in (0, 1))
        valid = (ty[:, :, None] >= 0) & (tx[:, None, :] >= 0)
        columns = [
            sel[:, None, None],
            ty[:, :, None] * grid + tx[:, None, :],
            my[:, :, None],
            mx[:, None, :],
            (ty[:, :, None] * code % patch) * patch + tx[:, None, :] * code % patch,  # tile position on the state grid
        ]
        yield i, sel, tiles, np.stack([np.broadcast_to(c, valid.shape)[valid] for c in columns], axis=1)


def _combos(groups: list[list[np.ndarray]]) -> tuple[np.ndarray, list[np.ndarray]]:
    """The sorted shifts, and per code matrix its uses ``(state, tile, combo, class)``, ``combo``
    the flat index of the piece's shift pair.
    """
    shifts = np.unique(np.concatenate([q[:, 2:4] for parts in groups for q in parts]))
    p, out = len(shifts), []
    for parts in groups:
        uses = np.concatenate(parts)
        combo = np.searchsorted(shifts, uses[:, 2]) * p + np.searchsorted(shifts, uses[:, 3])
        out.append(np.column_stack([uses[:, :2], combo, uses[:, 4]]))
    return shifts, out


def _fft_side(patch: int, code: int, shifts: np.ndarray) -> int:
    """``L``: the FFT side on which no shift wraps a piece onto the window."""
    return sfft.next_fast_len(max(patch - int(shifts[0]), int(shifts[-1]) + code), real=True)


def _cost(input_bytes: float, spectrum_bytes: float) -> float:
    return OVERHEAD_BYTES + INPUT_WEIGHT * input_bytes + SPECTRUM_WEIGHT * spectrum_bytes


@dataclass(frozen=True)
class StructuredShape:
    """The sizes of the ``StructuredDesign`` of some states, found from their cells alone: what
    ``operator="auto"`` chooses by and what the memory estimates count, before anything is built.

    A linear code's inputs are taken to be its patch's pixels (as every code of the package's),
    and a code without image statistics (``fit_cells``) to use one matrix for every image.

    Attributes
    ----------
    n_states, features : int
        The design matrix's shape.
    input_bytes, state_bytes, spectrum_bytes : int
        The padded tile inputs (float64), the states each tile serves through its class's used
        slots (int64) and the code matrices' spectra (complex128), over the code matrices.
    matrix_bytes : int
        The code matrices, twice (a code keeps the dictionary it inverts beside them).
    tile_bytes : int
        The inputs of every tile of the largest image, as ``linear_code`` returns them.
    fit_bytes : int
        A code with image statistics: its fit's copies of the largest image's cells (two).
    product_bytes : int
        The temporaries of one product: the pieces through each code matrix, in and out of the FFT.
    """

    n_states: int
    features: int
    input_bytes: int
    state_bytes: int
    spectrum_bytes: int
    matrix_bytes: int
    tile_bytes: int
    fit_bytes: int
    product_bytes: int

    def cost(self) -> float:
        """``StructuredDesign.cost`` of the operator these states will have."""
        return _cost(self.input_bytes, self.spectrum_bytes)

    def dense_cost(self) -> float:
        """``StructuredDesign.dense_cost``: the bytes of the dense design matrix."""
        return 8.0 * self.n_states * self.features

    def memory_bytes(self) -> int:
        """Memory to build the operator and run its products, at most: what it holds with the
        code matrices, and the larger of one product's temporaries and the build's (the tile
        inputs before their classes are padded, the spectra once more while they are made, the
        largest image's patches and tile inputs, and a fit's copies of its cells).
        """
        held = 2 * self.input_bytes + self.state_bytes + self.spectrum_bytes + self.matrix_bytes  # both layouts
        build = self.input_bytes + self.spectrum_bytes + 2 * self.tile_bytes + self.fit_bytes
        return held + max(build, self.product_bytes)


def _distinct_per_class(classes: np.ndarray, values: np.ndarray) -> np.ndarray:
    """How many distinct ``values`` each class has (by class number)."""
    span = int(values.max()) + 1
    return np.bincount(np.unique(classes * span + values) // span)


def structured_shape(
    source: ImageSource, representation: Any, cells: np.ndarray, patch: int, extraction: str
) -> StructuredShape:
    """The ``StructuredShape`` of the states at ``cells`` (``ImageSource.cells`` order): no image
    is drawn or coded.
    """
    _check_supported(representation, extraction)
    code = patch if extraction == "aligned" else representation.code_size
    shared = not callable(getattr(representation, "fit_cells", None))
    groups: dict[int, list] = {}  # per code matrix: [tiles so far, uses]
    largest = 0
    for i, _, tiles, uses in _uses(source, cells, patch, code, extraction):
        entry = groups.setdefault(0 if shared else i, [0, []])
        uses[:, 1] += entry[0]
        entry[0] += tiles
        entry[1].append(uses)
        largest = max(largest, tiles)
    shifts, per_matrix = _combos([parts for _, parts in groups.values()])
    side, width, s = _fft_side(patch, code, shifts), code * code, representation.scale
    frequencies = side * (side // 2 + 1)
    inputs = states = 0
    for uses in per_matrix:
        classes = len(np.unique(uses[:, 3]))
        tiles = int(_distinct_per_class(uses[:, 3], uses[:, 1]).max())
        inputs += 8 * classes * tiles * width
        states += 8 * tiles * int(_distinct_per_class(uses[:, 3], uses[:, 2]).sum())  # the used slots
    spectrum = 16 * frequencies * width * s * s * len(per_matrix)
    matrices = 2 * 8 * width * (s * code) ** 2 * len(per_matrix)
    fit = 0 if shared else 2 * 8 * max(image.usable_side**2 for image in source.images)
    product = 16 * frequencies * (width + s * s) * 3 + 8 * side * side * width + states
    return StructuredShape(
        len(cells), (s * patch) ** 2, inputs, states, spectrum, matrices, 8 * largest * width, fit, product
    )


def structured_design(
    source: ImageSource, representation: Any, cells: np.ndarray, patch: int, extraction: str
) -> StructuredDesign:
    """The ``StructuredDesign`` of the states at ``cells`` (``ImageSource.cells`` order)."""
    _check_supported(representation, extraction)
    n = len(cells)
    code = patch if extraction == "aligned" else representation.code_size
    found: dict[int, list] = {}  # per code matrix (by identity): [matrix, inputs, uses (state, tile, my, mx, class)]
    for i, sel, _, uses in _uses(source, cells, patch, code, extraction):
        image = source.images[i]
        if extraction == "aligned":
            patches = source.patches(cells[sel], patch)
        else:
            side = image.usable_side - image.usable_side % code
            patches = code_patches(image.pixels[:side, :side], code).reshape(-1, code, code)
        fit_to_image(representation, image, code)
        with blas_held_to_one():  # as fit_to_image: the same bytes whatever the threads of the process that builds it
            inputs, matrix = representation.linear_code(patches)
        entry = found.setdefault(id(matrix), [matrix, [], []])
        uses[:, 1] += sum(len(q) for q in entry[1])
        entry[1].append(inputs)
        entry[2].append(uses)
    shifts, per_matrix = _combos([parts for _, _, parts in found.values()])
    codes = [
        (matrix, *_classes(np.concatenate(inputs), uses, n, len(shifts) ** 2))
        for (matrix, inputs, _), uses in zip(found.values(), per_matrix)
    ]
    return StructuredDesign(codes, shifts, representation.scale, code, patch, n)
