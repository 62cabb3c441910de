"""Image sources, MATLAB-compatible gray conversion and the patch bank (``docs/guide/codes.md``).

A source is named by one string (the CLI's ``--images SRC``):

- a path to an image file (PNG, JPEG, TIFF, PPM/PGM, 8 or 16 bit; gray, RGB, RGBA, palette)
  or to a folder of them (taken in name order);
- ``builtin`` (natural photographs bundled with scikit-image and scikit-learn, pooled) or
  ``builtin:NAME`` for one of them (see ``BUILTIN_IMAGES``);
- ``dead-leaves:SIDE[:SEED]``, a synthetic image from the dead-leaves occlusion model.

Every image is converted to gray and cropped to its top-left ``L x L`` square. The usable part
for states is further cropped to a multiple of the code-patch side ``CODE_SIZE``, so that
every representation sees the same pixels for the same state.

State layout. A source holding ONE image lays its states out so: with ``n`` states and
``q = ceil(sqrt(n))``, state ``k`` takes grid cell ``divmod(k, q)``. A source holding several
images is a pooled bank: states fill image 0's cells row-major on that image's own full grid
(``q_i = floor(L_i' / A)`` columns, ``L_i'`` the usable side), then image 1's, and so on; so
for a pooled source "q" is each image's own grid width.
"""

from .bank import CODE_SIZE, GrayImage, ImageSource
from .dead_leaves import dead_leaves, dead_leaves_bytes
from .gray import to_gray
from .reading import DEFAULT_MAX_PIXELS, MAX_PIXELS_VARIABLE, check_pixels, max_pixels, read_image
from .sources import BUILTIN_IMAGES, check_source, load_source

__all__ = [
    "BUILTIN_IMAGES",
    "CODE_SIZE",
    "DEFAULT_MAX_PIXELS",
    "MAX_PIXELS_VARIABLE",
    "GrayImage",
    "ImageSource",
    "check_pixels",
    "check_source",
    "dead_leaves",
    "dead_leaves_bytes",
    "load_source",
    "max_pixels",
    "read_image",
    "to_gray",
]
