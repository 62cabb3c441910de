"""Image files to pixel arrays: Pillow for most formats, tifffile for TIFF, and our own reader
for 16-bit binary PGM/PPM (Pillow reads those at 8-bit precision). Every read is first held
against a pixel limit (``max_pixels``).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from ..infra.errors import InputError, check_integer, echo

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".ppm", ".pgm", ".pnm", ".bmp", ".gif"}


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
    """The most pixels an image file may have: ``$NATURAL_CONTROL_MAX_PIXELS``, else ``DEFAULT_MAX_PIXELS``.

    Returns
    -------
    int
        The limit, at least 1.

    Raises
    ------
    InputError
        If the environment variable is set but is not a whole number >= 1.
    """
    text = os.environ.get(MAX_PIXELS_VARIABLE)
    if text is None:
        return DEFAULT_MAX_PIXELS
    try:
        return check_integer(MAX_PIXELS_VARIABLE, int(text), 1)
    except ValueError:
        raise InputError(f"{MAX_PIXELS_VARIABLE} must be a whole number of pixels >= 1, got {echo(text)}.") from None


def check_pixels(path: Path, height: int, width: int) -> None:
    """Refuse an image file before it is decoded if it has more pixels than ``max_pixels``.

    Parameters
    ----------
    path : Path
        The file, named in the message.
    height, width : int
        The image's size in pixels, from its header.

    Raises
    ------
    InputError
        If ``height * width`` exceeds the limit; the message says how to raise it.
    """
    limit = max_pixels()
    if height * width > limit:
        raise InputError(
            f"{echo(str(path))} is {width} x {height} = {height * width:,} pixels, more than the limit of {limit:,}; "
            f"set {MAX_PIXELS_VARIABLE}={height * width} to read it anyway."
        )


def read_image(path: str | Path) -> np.ndarray:
    """Pixel array of an image file (first frame), as stored (uint8, uint16, float or bool).

    Parameters
    ----------
    path : str or Path
        The image file: PNG, JPEG, TIFF, PPM/PGM (8 or 16 bit), BMP or GIF.

    Returns
    -------
    ndarray of shape (H, W) or (H, W, channels)
        The pixels, gray, gray and alpha, RGB or RGBA (palette images are expanded to RGB or
        RGBA; CMYK, YCbCr, LAB and HSV are converted to RGB).

    Raises
    ------
    InputError
        If the file has more pixels than ``max_pixels`` (or than Pillow opens), is not
        an image, or cannot be read (truncated or corrupt).
    """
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
        with Image.open(path) as im:  # Pillow's own bomb check (its global limit) stays as the user set it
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
    except Image.DecompressionBombError as bomb:  # Pillow refuses before the size reaches check_pixels
        raise InputError(
            f"{echo(str(path))} has more pixels than Pillow opens ({bomb}); raise PIL.Image.MAX_IMAGE_PIXELS and "
            f"{MAX_PIXELS_VARIABLE} to read it anyway, or save it as TIFF or PGM/PPM, which are read without Pillow."
        ) from None
    except UnidentifiedImageError:
        raise InputError(
            f"{echo(str(path))} is not an image file that can be read; give a PNG, JPEG, TIFF or PPM/PGM image."
        ) from None
    except (OSError, SyntaxError, ValueError, EOFError) as exc:
        raise InputError(
            f"{echo(str(path))} could not be read as an image ({exc}); give an intact PNG, JPEG, TIFF or PPM/PGM file."
        ) from None
