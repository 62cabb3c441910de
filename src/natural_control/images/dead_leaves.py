"""The dead-leaves occlusion model: a synthetic image with natural-image statistics, drawn
deterministically from a seed (the paper-scale source ``dead-leaves:2844``).
"""

from __future__ import annotations

import numpy as np

from ..infra.errors import check_integer
from ..infra.resources import DEAD_LEAVES_PIXEL_BYTES, Needs
from .bank import CODE_SIZE


def dead_leaves_bytes(side: int) -> int:
    """Peak memory of drawing a ``side x side`` dead-leaves image.

    Parameters
    ----------
    side : int
        Side of the image in pixels.

    Returns
    -------
    int
        Bytes, so that a request can be checked against free memory before drawing.
    """
    return side * side * DEAD_LEAVES_PIXEL_BYTES


def dead_leaves(side: int, seed: int = 0, *, r_min: float = 1.0, noise: float = 0.004) -> np.ndarray:
    """A ``side x side`` dead-leaves image in [0, 1]: occluding disks of uniform gray.

    Radii follow ``p(r) ~ r^-3`` on ``[r_min, side/2]`` (scale invariance, hence a power
    spectrum close to ``1/f^2``); centres are uniform; leaf ``k`` lies in front of all later
    ones, and leaves are drawn until the image is covered (any pixel still bare after the
    budget gets its own gray, a leaf smaller than a pixel). Faint Gaussian sensor noise (std
    ``noise``) keeps leaf interiors from being exactly flat, as in a photograph.
    Deterministic for a seed.

    Parameters
    ----------
    side : int
        Side of the image in pixels, at least ``CODE_SIZE``.
    seed : int, default 0
        Seed of the generator (>= 0); the same seed gives the same image.
    r_min : float, default 1.0
        Smallest leaf radius in pixels.
    noise : float, default 0.004
        Standard deviation of the Gaussian sensor noise added to every pixel.

    Returns
    -------
    ndarray of shape (side, side)
        float64 gray values, clipped to [0, 1].

    Raises
    ------
    InputError
        If ``side`` is not an integer >= ``CODE_SIZE``, ``seed`` is not an integer >= 0,
        or drawing needs more memory than is free (see ``dead_leaves_bytes``).
    """
    check_integer("the dead-leaves side", side, CODE_SIZE)
    Needs(dead_leaves_bytes(side)).check(f"a {side} x {side} dead-leaves image")
    rng = np.random.default_rng(check_integer("the dead-leaves seed", seed, 0))
    r_max = side / 2
    n_px = side * side
    front = np.full(n_px, np.iinfo(np.int64).max)  # index of the front-most leaf on each pixel
    grays = np.empty(0)
    mean_area = 2 * np.pi * r_min**2 * np.log(r_max / r_min)  # E[pi r^2] for p(r) ~ r^-3
    batch = int(2 * n_px / mean_area) + 100
    for start in range(0, 12 * batch, batch):
        u = rng.random(batch)
        radii = r_min / np.sqrt(1 - u * (1 - (r_min / r_max) ** 2))  # inverse CDF of r^-3
        centres = rng.uniform(-r_max / 4, side + r_max / 4, (batch, 2))
        grays = np.concatenate([grays, rng.random(batch)])
        half = np.ceil(radii).astype(np.int64)
        # after the first batch only bare pixels can change (a leaf of an earlier batch is in front
        # of every other), so a leaf whose box holds none is skipped: the same image, far sooner
        drawn = _touches_bare(front.reshape(side, side), centres, half) if start else np.ones(batch, bool)
        for h in np.unique(half[drawn]):  # leaves with the same box size at once
            k = np.flatnonzero((half == h) & drawn)
            if h > 16:
                for j in k:  # few large leaves: one box each
                    _cover_one(front.reshape(side, side), centres[j], radii[j], h, start + j)
            else:
                _cover(front, side, centres[k], radii[k], h, start + k)
        if front.max() < np.iinfo(np.int64).max:
            break
    bare = front == np.iinfo(np.int64).max
    img = np.empty(n_px)
    img[~bare] = grays[front[~bare]]
    img[bare] = rng.random(int(bare.sum()))
    img += rng.normal(0.0, noise, n_px)
    return np.clip(img, 0.0, 1.0).reshape(side, side)


def _touches_bare(front: np.ndarray, centres: np.ndarray, half: np.ndarray, block: int = 4) -> np.ndarray:
    """Whether the box ``_cover`` tests for each leaf (half-width ``half``) may hold a bare pixel:
    whether it meets a ``block x block`` square that holds one (a leaf let through for nothing
    costs time, not bytes).
    """
    side = front.shape[0]
    cells = -(-side // block)
    bare = np.zeros((cells * block, cells * block), bool)
    bare[:side, :side] = front == np.iinfo(np.int64).max
    counts = np.zeros((cells + 1, cells + 1), np.int64)  # squares holding a bare pixel, above and left
    counts[1:, 1:] = bare.reshape(cells, block, cells, block).any(axis=(1, 3)).cumsum(0).cumsum(1)
    base = np.floor(centres).astype(np.int64)
    lo = np.clip(base - half[:, None], 0, side) // block
    hi = -(-np.clip(base + half[:, None] + 2, 0, side) // block)  # one past the box's last square
    return (
        counts[hi[:, 0], hi[:, 1]]
        - counts[lo[:, 0], hi[:, 1]]
        - counts[hi[:, 0], lo[:, 1]]
        + counts[lo[:, 0], lo[:, 1]]
        > 0
    )


def _cover(front: np.ndarray, side: int, centres: np.ndarray, radii: np.ndarray, h: int, index: np.ndarray) -> None:
    """Mark the pixels of disks (all with box half-width ``h``) with the smallest leaf index."""
    centres = np.reshape(centres, (-1, 2))
    radii = np.reshape(radii, -1)
    base = np.floor(centres).astype(np.int64)
    off = np.arange(-h, h + 2)
    ys = base[:, 0, None, None] + off[None, :, None]
    xs = base[:, 1, None, None] + off[None, None, :]
    hit = (ys - centres[:, 0, None, None]) ** 2 + (xs - centres[:, 1, None, None]) ** 2 <= radii[:, None, None] ** 2
    hit &= (ys >= 0) & (ys < side) & (xs >= 0) & (xs < side)
    leaf = np.broadcast_to(np.reshape(index, (-1, 1, 1)), hit.shape)[hit]
    np.minimum.at(front, (np.broadcast_to(ys, hit.shape) * side + np.broadcast_to(xs, hit.shape))[hit], leaf)


def _cover_one(front: np.ndarray, centre: np.ndarray, radius: float, h: int, index: int) -> None:
    """``_cover`` for one leaf, its box cut to the image first (the same pixels, tested alike)."""
    side = front.shape[0]
    y0, x0 = np.floor(centre).astype(np.int64)
    ys = np.arange(max(y0 - h, 0), min(y0 + h + 2, side))
    xs = np.arange(max(x0 - h, 0), min(x0 + h + 2, side))
    if ys.size == 0 or xs.size == 0:
        return
    hit = (ys[:, None] - centre[0]) ** 2 + (xs[None, :] - centre[1]) ** 2 <= radius**2
    box = front[ys[0] : ys[-1] + 1, xs[0] : xs[-1] + 1]
    np.minimum(box, index, out=box, where=hit)
