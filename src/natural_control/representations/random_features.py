"""Random features of a patch: seeded Gaussian projections, linear or followed by a ReLU.

``random-linear-xK``: ``f = p P`` with ``P`` a ``side^2 x K side^2`` matrix of independent
``N(0, 1/side^2)`` entries, a linear code like ``sparse-xK``'s minimum-norm code but with no
image model at all. ``random-relu-xK``: ``max(0, p P)`` with the same ``P``, nonlinear in the
patch and exactly zero where the projection is negative. Mosaic extraction tiles the features of
each 12 x 12 code patch in place as an ``s 12 x s 12`` block, as the Gabor codes do; aligned
extraction projects each state's own ``A x A`` patch with the ``P`` drawn for side ``A``.
``P`` depends on ``random_state`` and the side alone (memoised in ``projections_``).
"""

from __future__ import annotations

import math

import numpy as np

from ..images import CODE_SIZE
from ..infra.errors import unknown
from .base import CHUNK_BYTES, OvercompleteCode, check_seed, output_array

ACTIVATIONS = ("linear", "relu")


class RandomFeatures(OvercompleteCode):
    """Seeded Gaussian projections of each patch onto ``overcompleteness * side^2`` features.

    Parameters
    ----------
    overcompleteness : int, default 4
        Features per pixel, ``K``: a perfect square, ``scale = sqrt(K)``.
    activation : {"linear", "relu"}, default "linear"
        Applied to each projection: none, or ``max(0, .)``.
    code_size : int, default 12
        Side ``c`` of the code patches of the representation image.
    random_state : int, default 0
        Seed of the projections.
    """

    def __init__(
        self, overcompleteness: int = 4, activation: str = "linear", code_size: int = CODE_SIZE, random_state: int = 0
    ):
        self.overcompleteness = overcompleteness
        self.activation = activation
        self.code_size = code_size
        self.random_state = random_state

    @property
    def linear(self) -> bool:
        """Whether the features are linear in the patch (no ReLU)."""
        return self.activation == "linear"

    def check(self) -> None:
        """Check ``activation`` before coding.

        Raises
        ------
        InputError
            Unless ``activation`` is one of ``"linear"`` and ``"relu"``.
        """
        if self.activation not in ACTIVATIONS:
            raise unknown("activation", self.activation, ACTIVATIONS)

    def projection(self, side: int) -> np.ndarray:
        """The Gaussian projection ``P`` for ``side x side`` patches, memoised.

        Parameters
        ----------
        side : int
            Side of the patches in pixels.

        Returns
        -------
        ndarray of shape (side^2, K side^2)
            Independent ``N(0, 1/side^2)`` entries, drawn from ``random_state`` alone.
        """
        cache = self.__dict__.setdefault("projections_", {})
        if side not in cache:
            rng = np.random.default_rng(check_seed(self.random_state))
            d = side * side
            cache[side] = rng.standard_normal((d, self.overcompleteness * d)) / side
        return cache[side]

    def encode(self, patches: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Features ``p P`` (or ``max(0, p P)``) of flattened ``side x side`` patches.

        Parameters
        ----------
        patches : ndarray of shape (n, side^2)
            Flat gray patches, one per row.
        out : ndarray of shape (n, K side^2), optional
            Array to write into.

        Returns
        -------
        ndarray of shape (n, K side^2)
            One feature vector per patch (``out`` when given).

        Raises
        ------
        InputError
            If ``activation`` is unknown.
        """
        self.check()
        patches = np.asarray(patches, dtype=np.float64)
        p = self.projection(math.isqrt(patches.shape[1]))
        out = output_array((len(patches), p.shape[1]), out)
        step = max(1, CHUNK_BYTES // (8 * p.shape[1]))
        for k in range(0, len(patches), step):
            f = patches[k : k + step] @ p
            out[k : k + step] = f if self.linear else np.maximum(f, 0.0)
        return out
