"""Source specs (``--images SRC``): a file or folder, ``builtin[:NAME]`` or
``dead-leaves:SIDE[:SEED]``, to an ``natural_control.images.bank.ImageSource``.
"""

from __future__ import annotations

import weakref
from functools import lru_cache, partial
from importlib import resources
from pathlib import Path

from ..infra.errors import InputError, echo, unknown
from .bank import CODE_SIZE, GrayImage, ImageSource
from .dead_leaves import dead_leaves, dead_leaves_bytes
from .reading import IMAGE_SUFFIXES, read_image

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


def _builtin(name: str) -> GrayImage:
    package, filename = BUILTIN_IMAGES[name]
    with resources.as_file(resources.files(package) / filename) as path:
        return GrayImage.from_array(name, read_image(path))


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


_HELD: weakref.WeakValueDictionary[str, ImageSource] = weakref.WeakValueDictionary()
"""Generated sources still referenced somewhere, beyond the few ``_generated_source`` keeps."""


def _generated_source(spec: str) -> ImageSource:
    """Builtin and dead-leaves sources never change, so a process builds each once while it holds
    it, and keeps the last few built (a dead-leaves draw takes seconds).
    """
    source = _HELD.get(spec)
    if source is None:
        source = _HELD[spec] = _recent_source(spec)
    return source


@lru_cache(maxsize=4)
def _recent_source(spec: str) -> ImageSource:
    if spec == "builtin":
        return ImageSource(spec, [_builtin(name) for name in BUILTIN_IMAGES])
    if spec.startswith("builtin:"):
        return ImageSource(spec, [_builtin(spec.split(":", 1)[1])])
    side, seed = _dead_leaves_parameters(spec)
    draw = partial(dead_leaves, side, seed)
    return ImageSource(spec, [GrayImage.drawn(f"dead-leaves:{side}:{seed}", side, draw, dead_leaves_bytes(side))])


def check_source(spec: str) -> None:
    """Check that ``spec`` can name a source, without reading or drawing images.

    Parameters
    ----------
    spec : str
        A path to an image file or folder, ``builtin``, ``builtin:NAME`` or
        ``dead-leaves:SIDE[:SEED]``.

    Raises
    ------
    InputError
        If ``spec`` is not a non-empty string, names no builtin image, is a malformed
        dead-leaves spec, or is a path that does not exist.
    """
    if not isinstance(spec, str) or not spec:
        raise InputError(
            f"an image source must be a non-empty string (a path, builtin[:NAME] or dead-leaves:SIDE[:SEED]), not {echo(spec)}."
        )
    if spec.startswith("builtin:"):
        name = spec.split(":", 1)[1]
        if name not in BUILTIN_IMAGES:
            raise unknown("builtin image", name, BUILTIN_IMAGES)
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
    """The ``ImageSource`` a spec string names (see the package docstring).

    Builtin and dead-leaves sources are built once per process and shared; a dead-leaves
    image is drawn on first use of its pixels.

    Parameters
    ----------
    spec : str
        A path to an image file or folder (its image files in name order), ``builtin``,
        ``builtin:NAME`` or ``dead-leaves:SIDE[:SEED]``.

    Returns
    -------
    ImageSource
        The source, its images converted to gray and cropped to their top-left squares.

    Raises
    ------
    InputError
        If ``spec`` names no source (see ``check_source``), a folder holds no image
        files, or an image cannot be read (see ``read_image``).
    """
    check_source(spec)
    if spec == "builtin" or spec.startswith(("builtin:", "dead-leaves:")):
        return _generated_source(spec)
    path = Path(spec).expanduser()
    if path.is_dir():
        files = sorted(
            p
            for p in path.iterdir()
            if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES and not p.name.startswith(".")
        )
        if not files:
            raise InputError(
                f"folder {echo(spec)} holds no image files ({', '.join(sorted(IMAGE_SUFFIXES))}); point --images at a folder of images."
            )
        return ImageSource(spec, [GrayImage.from_array(p.name, read_image(p)) for p in files])
    return ImageSource(spec, [GrayImage.from_array(path.name, read_image(path))])
