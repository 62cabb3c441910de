"""Image sources, MATLAB-compatible gray conversion and the patch bank (SPEC section 2).

A source is named by one string (the CLI's ``--images SRC``):

- a path to an image file (PNG, JPEG, TIFF, PPM/PGM, 8 or 16 bit; gray, RGB, RGBA, palette)
  or to a folder of them (taken in name order);
- ``builtin`` (natural photographs bundled with scikit-image and scikit-learn, pooled) or
  ``builtin:NAME`` for one of them (see :data:`BUILTIN_IMAGES`);
- ``dead-leaves:SIDE[:SEED]``, a synthetic image from the dead-leaves occlusion model.

Every image is converted to gray and cropped to its top-left ``L x L`` square. The usable part
for states is further cropped to a multiple of the code-patch side :data:`CODE_SIZE`, so that
every representation sees the same pixels for the same state.

State layout. A source holding ONE image uses SPEC's layout exactly: with ``n`` states and
``q = ceil(sqrt(n))``, state ``k`` takes grid cell ``divmod(k, q)``. A source holding several
images is a pooled bank: states fill image 0's cells row-major on that image's own full grid
(``q_i = floor(L_i' / A)`` columns, ``L_i'`` the usable side), then image 1's, and so on; so
for a pooled source "q" is each image's own grid width.
"""

from __future__ import annotations

import hashlib
import math
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import lru_cache, partial
from importlib import resources
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from .errors import InputError, check_integer, echo
from .resources import DEAD_LEAVES_PIXEL_BYTES, Needs

CODE_SIZE = 12
"""Side ``c`` of the code patches (SPEC section 2)."""

# MATLAB's rgb2gray weights: the first row of inv(NTSC matrix); SPEC quotes them to 4 digits.
_RGB2GRAY = np.linalg.inv(np.array([[1.0, 0.956, 0.621], [1.0, -0.272, -0.647], [1.0, -1.106, 1.703]]))[0]

_SUFFIXES = {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".ppm", ".pgm", ".pnm", ".bmp", ".gif"}

BUILTIN_IMAGES: dict[str, tuple[str, str]] = {
    "brick": ("skimage.data", "brick.png"),
    "camera": ("skimage.data", "camera.png"),
    "chelsea": ("skimage.data", "chelsea.png"),
    "coffee": ("skimage.data", "coffee.png"),
    "grass": ("skimage.data", "grass.png"),
    "gravel": ("skimage.data", "gravel.png"),
    "moon": ("skimage.data", "moon.png"),
    "motorcycle": ("skimage.data", "motorcycle_left.png"),
    "rocket": ("skimage.data", "rocket.jpg"),
    "china": ("sklearn.datasets.images", "china.jpg"),
    "flower": ("sklearn.datasets.images", "flower.jpg"),
}
"""Natural photographs that ship inside scikit-image and scikit-learn (read from the installed
package folders, never downloaded). Left out on purpose: astronaut (black space), hubble_deep_field
(black sky) and retina (black surround) have flat patches; motorcycle_right repeats motorcycle_left's scene;
the rest are drawings, text, microscopy or synthetic."""


def to_gray(array: np.ndarray) -> np.ndarray:
    """Gray float64 image in [0, 1], as MATLAB's ``rgb2gray(im2double(array))``.

    Integers are scaled by their type's range (uint8 by 255, uint16 by 65535), floats are
    kept, booleans become 0/1; RGB and RGBA use the luma weights (alpha is dropped), gray
    with alpha keeps the gray channel.
    """
    a = np.asarray(array)
    if a.dtype == bool:
        x = a.astype(np.float64)
    elif np.issubdtype(a.dtype, np.integer):
        info = np.iinfo(a.dtype)
        x = (a.astype(np.float64) - info.min) / (info.max - info.min)
    elif np.issubdtype(a.dtype, np.floating):
        x = a.astype(np.float64)
    else:
        raise InputError(
            f"an image array of dtype {a.dtype} cannot be converted to gray; give integer, float or boolean pixels."
        )
    if x.ndim == 2:
        return x
    if x.ndim == 3 and x.shape[2] in (1, 2):
        return x[:, :, 0].copy()
    if x.ndim == 3 and x.shape[2] in (3, 4):
        return np.clip(x[:, :, :3] @ _RGB2GRAY, 0.0, 1.0)
    raise InputError(
        f"an image array of shape {a.shape} is neither gray (H x W) nor colour (H x W x 3 or 4); give a 2-D or 3-channel image."
    )


class GrayImage:
    """One gray image: ``pixels`` is float64 ``L x L`` in [0, 1] (top-left square).

    Made from pixels at hand (:meth:`from_array`) or from a recipe (:meth:`drawn`): a generated
    image's size is known before it is drawn, so what a request needs can be checked first, and
    it is drawn on first use of ``pixels``."""

    def __init__(
        self,
        name: str,
        original_size: tuple[int, int],
        pixels: np.ndarray | None = None,
        draw: Callable[[], np.ndarray] | None = None,
        drawing_bytes: int = 0,
    ) -> None:
        self.name = name
        self.original_size = original_size  # (height, width) before cropping
        self._pixels, self._draw, self._drawing_bytes, self._digest = pixels, draw, drawing_bytes, None

    @classmethod
    def from_array(cls, name: str, array: np.ndarray) -> GrayImage:
        """Gray conversion (:func:`to_gray`) and top-left square crop of a pixel array."""
        gray = to_gray(array)
        return cls(name, gray.shape, _square(gray))

    @classmethod
    def drawn(cls, name: str, side: int, draw: Callable[[], np.ndarray], drawing_bytes: int) -> GrayImage:
        """A ``side x side`` image that ``draw()`` makes, deterministically, when first used, in
        ``drawing_bytes`` of memory."""
        return cls(name, (side, side), draw=draw, drawing_bytes=drawing_bytes)

    def __repr__(self) -> str:
        return f"GrayImage({self.name!r}, {self.original_size[0]} x {self.original_size[1]})"

    @property
    def recipe(self) -> str | None:
        """The name that fixes a drawn image's pixels (None for an image read or given)."""
        return None if self._draw is None else self.name

    @property
    def pixels(self) -> np.ndarray:
        if self._pixels is None:
            self._pixels = _square(to_gray(self._draw()))
        return self._pixels

    @property
    def drawing_bytes(self) -> int:
        """Memory that drawing the pixels takes (0 once they are at hand)."""
        return 0 if self._pixels is not None else self._drawing_bytes

    @property
    def side(self) -> int:
        return min(self.original_size)

    @property
    def usable_side(self) -> int:
        """Side cropped to a multiple of :data:`CODE_SIZE` (what every representation sees)."""
        return self.side - self.side % CODE_SIZE

    def grid(self, patch: int) -> int:
        """Number of patch cells per row and column: ``floor(usable_side / patch)``."""
        return self.usable_side // patch

    def tiles(self, patch: int) -> np.ndarray:
        """The ``patch x patch`` cells of the usable square as a ``(rows, patch, cols, patch)`` view."""
        g = self.grid(patch)
        return self.pixels[: g * patch, : g * patch].reshape(g, patch, g, patch)

    def cells(self, patch: int) -> np.ndarray:
        """Every ``patch x patch`` cell, ``(grid^2, patch, patch)`` in row-major order of the grid."""
        return self.tiles(patch).transpose(0, 2, 1, 3).reshape(-1, patch, patch)

    def digest(self) -> str:
        """SHA-256 of the pixel content (shape and float64 bytes), memoised."""
        if self._digest is None:
            h = hashlib.sha256(repr(self.pixels.shape).encode())
            h.update(np.ascontiguousarray(self.pixels, dtype=np.float64).tobytes())
            self._digest = h.hexdigest()
        return self._digest


def _square(gray: np.ndarray) -> np.ndarray:
    """The top-left square of a gray image, read-only (sources are shared, digests memoised)."""
    side = min(gray.shape)
    pixels = np.ascontiguousarray(gray[:side, :side])
    pixels.setflags(write=False)
    return pixels


class ImageSource:
    """The images a source spec names, and the patch bank built on them."""

    def __init__(self, name: str, images: list[GrayImage]):
        self.name = name
        self.images = images

    def __repr__(self) -> str:
        return f"ImageSource({self.name!r}, {len(self.images)} images)"

    def capacity(self, patch: int) -> int:
        """Most states the source can hold with ``patch x patch`` state patches."""
        _check_patch(patch)
        return sum(im.grid(patch) ** 2 for im in self.images)

    def cells(self, n_states: int, patch: int) -> np.ndarray:
        """``(n_states, 3)`` int array of ``(image_index, row, col)`` in state order."""
        _check_patch(patch)
        if isinstance(n_states, bool) or not isinstance(n_states, (int, np.integer)) or n_states < 1:
            raise InputError(f"the number of states must be a positive integer, not {echo(n_states)}.")
        n = int(n_states)
        if len(self.images) == 1:
            im = self.images[0]
            q = math.isqrt(n - 1) + 1  # ceil(sqrt(n))
            if q * patch > im.usable_side:
                raise InputError(
                    f"image '{im.name}' ({im.usable_side} x {im.usable_side} usable pixels) holds at most "
                    f"{self.capacity(patch)} states of {patch} x {patch} pixels, not {n}; "
                    "ask for fewer states, a smaller patch or a larger image."
                )
            k = np.arange(n)
            return np.column_stack([np.zeros(n, dtype=np.int64), k // q, k % q])
        cap = self.capacity(patch)
        if n > cap:
            raise InputError(
                f"source '{self.name}' holds at most {cap} states of {patch} x {patch} pixels, not {n}; "
                "ask for fewer states, a smaller patch or more images."
            )
        parts, left = [], n
        for i, im in enumerate(self.images):
            g = im.grid(patch)
            take = min(left, g * g)
            k = np.arange(take)
            parts.append(np.column_stack([np.full(take, i, dtype=np.int64), k // g, k % g]))
            left -= take
            if left == 0:
                break
        return np.concatenate(parts)

    def patches(self, cells: np.ndarray, patch: int) -> np.ndarray:
        """Gray ``patch x patch`` pixels of the given cells, shape ``(n, patch, patch)``."""
        out = np.empty((len(cells), patch, patch))
        for i, im in enumerate(self.images):
            sel = np.flatnonzero(cells[:, 0] == i)
            if sel.size:
                out[sel] = im.tiles(patch)[cells[sel, 1], :, cells[sel, 2], :]
        return out

    def state_cells(self, n_states: int, patch: int) -> np.ndarray:
        """:meth:`cells` of the first ``n_states`` states, checked against Proposition 1."""
        cells = self.cells(n_states, patch)
        self.check_distinct(cells, patch)
        return cells

    def check_distinct(self, cells: np.ndarray, patch: int) -> None:
        """Proposition 1: every state's patch is non-flat and no two are equal, else InputError."""
        flat = self.patches(cells, patch).reshape(len(cells), -1)
        constant = np.flatnonzero(flat.max(axis=1) == flat.min(axis=1))
        if constant.size:
            i, r, c = cells[constant[0]]
            raise InputError(
                f"image '{self.images[i].name}' has a flat (constant) {patch} x {patch} patch at cell (row {r}, col {c}) "
                f"({constant.size} flat in all), but Proposition 1 needs distinct patches; use another image, "
                "fewer states or another patch size."
            )
        _, first, counts = np.unique(flat, axis=0, return_index=True, return_counts=True)
        if (counts > 1).any():
            dup = first[counts > 1][0]
            other = next(j for j in range(len(flat)) if j != dup and np.array_equal(flat[j], flat[dup]))
            (i, r, c), (i2, r2, c2) = cells[dup], cells[other]
            raise InputError(
                f"the {patch} x {patch} patches at image '{self.images[i].name}' cell (row {r}, col {c}) and image "
                f"'{self.images[i2].name}' cell (row {r2}, col {c2}) are identical, but Proposition 1 needs distinct "
                "patches; use another image, fewer states or another patch size."
            )


def _check_patch(patch: int) -> None:
    if isinstance(patch, bool) or not isinstance(patch, (int, np.integer)) or patch < 1:
        raise InputError(f"the patch side must be a positive integer number of pixels, not {echo(patch)}.")


def _read_netpbm16(path: Path) -> np.ndarray | None:
    """Pixels of a binary PGM/PPM with maxval > 255 as uint16 scaled to 0..65535, else None.

    Pillow reads such files at 8-bit precision, so the 16-bit case is decoded here.
    """
    with open(path, "rb") as f:
        head = f.read(1024)
    if head[:2] not in (b"P5", b"P6"):
        return None
    tokens, pos = [], 2
    while len(tokens) < 3:
        while pos < len(head) and head[pos : pos + 1].isspace():
            pos += 1
        if head[pos : pos + 1] == b"#":
            pos = head.index(b"\n", pos) + 1
            continue
        end = pos
        while end < len(head) and not head[end : end + 1].isspace():
            end += 1
        tokens.append(int(head[pos:end]))
        pos = end
    width, height, maxval = tokens
    if maxval <= 255:
        return None
    check_pixels(path, height, width)
    channels = 3 if head[:2] == b"P6" else 1
    count = width * height * channels
    data = np.fromfile(path, dtype=">u2", count=count, offset=pos + 1)
    if data.size != count:
        raise InputError(
            f"{echo(str(path))} is truncated ({data.size} of {count} 16-bit samples); give an intact PGM/PPM file."
        )
    pixels = data.reshape(height, width, channels).squeeze(axis=2) if channels == 1 else data.reshape(height, width, 3)
    return np.round(pixels.astype(np.float64) * (65535 / maxval)).astype(np.uint16)


MAX_PIXELS_VARIABLE = "NATURAL_CONTROL_MAX_PIXELS"
"""Environment variable that sets the most pixels an image file may have (default Pillow's)."""
DEFAULT_MAX_PIXELS = 89_478_485
"""Pillow's own limit against decompression bombs (about 0.7 GB of float64 gray pixels)."""


def max_pixels() -> int:
    """The most pixels an image file may have: ``$NATURAL_CONTROL_MAX_PIXELS``, else :data:`DEFAULT_MAX_PIXELS`."""
    text = os.environ.get(MAX_PIXELS_VARIABLE)
    if text is None:
        return DEFAULT_MAX_PIXELS
    try:
        return check_integer(MAX_PIXELS_VARIABLE, int(text), 1)
    except ValueError:
        raise InputError(f"{MAX_PIXELS_VARIABLE} must be a whole number of pixels >= 1, got {echo(text)}.") from None


def check_pixels(path: Path, height: int, width: int) -> None:
    """InputError if an image of ``height x width`` has more pixels than :func:`max_pixels`."""
    limit = max_pixels()
    if height * width > limit:
        raise InputError(
            f"{echo(str(path))} is {width} x {height} = {height * width:,} pixels, more than the limit of {limit:,}; "
            f"set {MAX_PIXELS_VARIABLE}={height * width} to read it anyway."
        )


@contextmanager
def _open_unchecked(path: Path) -> Iterator[Image.Image]:
    """The lazily opened image, with Pillow's decompression-bomb check left to :func:`check_pixels`."""
    previous, Image.MAX_IMAGE_PIXELS = Image.MAX_IMAGE_PIXELS, None
    try:
        im = Image.open(path)
    finally:
        Image.MAX_IMAGE_PIXELS = previous
    with im:
        yield im


def read_image(path: str | Path) -> np.ndarray:
    """Pixel array of an image file (first frame), as stored (uint8, uint16, float or bool)."""
    path = Path(path)
    try:
        if path.suffix.lower() in (".ppm", ".pgm", ".pnm"):
            pixels = _read_netpbm16(path)
            if pixels is not None:
                return pixels
        if path.suffix.lower() in (".tif", ".tiff"):
            import tifffile

            with tifffile.TiffFile(path) as tif:
                check_pixels(path, *tif.pages[0].shape[:2])
                return np.asarray(tif.pages[0].asarray())
        with _open_unchecked(path) as im:
            check_pixels(path, im.height, im.width)
            im.load()
            if im.mode == "P":
                im = im.convert("RGBA" if "transparency" in im.info else "RGB")
            elif im.mode in ("CMYK", "YCbCr", "LAB", "HSV"):
                im = im.convert("RGB")
            pixels = np.asarray(im)
            if im.mode in ("I", "I;16", "I;16B", "I;16L") and pixels.dtype != np.uint16:
                pixels = np.clip(pixels, 0, 65535).astype(np.uint16)  # 16-bit gray PNG opens as mode I
            return pixels
    except InputError:
        raise
    except UnidentifiedImageError:
        raise InputError(
            f"{echo(str(path))} is not an image file that can be read; give a PNG, JPEG, TIFF or PPM/PGM image."
        ) from None
    except (OSError, SyntaxError, ValueError, EOFError) as exc:
        raise InputError(
            f"{echo(str(path))} could not be read as an image ({exc}); give an intact PNG, JPEG, TIFF or PPM/PGM file."
        ) from None


def _builtin(name: str) -> GrayImage:
    package, filename = BUILTIN_IMAGES[name]
    with resources.as_file(resources.files(package) / filename) as path:
        return GrayImage.from_array(name, read_image(path))


def dead_leaves_bytes(side: int) -> int:
    """Peak memory of drawing a ``side x side`` dead-leaves image."""
    return side * side * DEAD_LEAVES_PIXEL_BYTES


def dead_leaves(side: int, seed: int = 0, *, r_min: float = 1.0, noise: float = 0.004) -> np.ndarray:
    """A ``side x side`` dead-leaves image in [0, 1]: occluding disks of uniform gray.

    Radii follow ``p(r) ~ r^-3`` on ``[r_min, side/2]`` (scale invariance, hence a power
    spectrum close to ``1/f^2``); centres are uniform; leaf ``k`` lies in front of all later
    ones, and leaves are drawn until the image is covered (any pixel still bare after the
    budget gets its own gray, a leaf smaller than a pixel). Faint Gaussian sensor noise (std
    ``noise``) keeps leaf interiors from being exactly flat, as in a photograph.
    Deterministic for a seed.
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
        for h in np.unique(half):  # leaves with the same box size at once
            k = np.flatnonzero(half == h)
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
    """:func:`_cover` for one leaf, its box cut to the image first (the same pixels, tested alike)."""
    side = front.shape[0]
    y0, x0 = np.floor(centre).astype(np.int64)
    ys = np.arange(max(y0 - h, 0), min(y0 + h + 2, side))
    xs = np.arange(max(x0 - h, 0), min(x0 + h + 2, side))
    if ys.size == 0 or xs.size == 0:
        return
    hit = (ys[:, None] - centre[0]) ** 2 + (xs[None, :] - centre[1]) ** 2 <= radius**2
    box = front[ys[0] : ys[-1] + 1, xs[0] : xs[-1] + 1]
    np.minimum(box, index, out=box, where=hit)


def _dead_leaves_parameters(spec: str) -> tuple[int, int]:
    """``(side, seed)`` of a ``dead-leaves:SIDE[:SEED]`` spec."""
    parts = spec.split(":")
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        side = int(parts[1])
        seed = int(parts[2]) if len(parts) == 3 else 0
        if side < CODE_SIZE or seed < 0:
            raise ValueError
    except ValueError:
        raise InputError(
            f"{echo(spec)} is not a valid dead-leaves source; write dead-leaves:SIDE[:SEED] with SIDE >= {CODE_SIZE} "
            "pixels and SEED >= 0, e.g. dead-leaves:2844:0."
        ) from None
    return side, seed


@lru_cache(maxsize=4)
def _generated_source(spec: str) -> ImageSource:
    """Builtin and dead-leaves sources never change, so a process builds each once."""
    if spec == "builtin":
        return ImageSource(spec, [_builtin(name) for name in BUILTIN_IMAGES])
    if spec.startswith("builtin:"):
        return ImageSource(spec, [_builtin(spec.split(":", 1)[1])])
    side, seed = _dead_leaves_parameters(spec)
    draw = partial(dead_leaves, side, seed)
    return ImageSource(spec, [GrayImage.drawn(f"dead-leaves:{side}:{seed}", side, draw, dead_leaves_bytes(side))])


def check_source(spec: str) -> None:
    """Raise InputError if ``spec`` cannot name a source, without reading or drawing images."""
    if not isinstance(spec, str) or not spec:
        raise InputError(
            f"an image source must be a non-empty string (a path, builtin[:NAME] or dead-leaves:SIDE[:SEED]), not {echo(spec)}."
        )
    if spec.startswith("builtin:"):
        name = spec.split(":", 1)[1]
        if name not in BUILTIN_IMAGES:
            raise InputError(f"there is no builtin image {echo(name)}; choose one of {', '.join(BUILTIN_IMAGES)}.")
    elif spec.startswith("dead-leaves:"):
        _dead_leaves_parameters(spec)
    elif spec != "builtin" and not _exists(spec):
        raise InputError(
            f"image source {echo(spec)} is neither an existing file or folder nor builtin[:NAME] or dead-leaves:SIDE[:SEED]; check the path."
        )


def _exists(spec: str) -> bool:
    try:
        return Path(spec).expanduser().exists()
    except (OSError, ValueError):  # a name too long for the file system, or with a NUL byte
        return False


def load_source(spec: str) -> ImageSource:
    """The :class:`ImageSource` a spec string names (see the module docstring)."""
    check_source(spec)
    if spec == "builtin" or spec.startswith(("builtin:", "dead-leaves:")):
        return _generated_source(spec)
    path = Path(spec).expanduser()
    if path.is_dir():
        files = sorted(
            p for p in path.iterdir() if p.is_file() and p.suffix.lower() in _SUFFIXES and not p.name.startswith(".")
        )
        if not files:
            raise InputError(
                f"folder {echo(spec)} holds no image files ({', '.join(sorted(_SUFFIXES))}); point --images at a folder of images."
            )
        return ImageSource(spec, [GrayImage.from_array(p.name, read_image(p)) for p in files])
    return ImageSource(spec, [GrayImage.from_array(path.name, read_image(path))])
