"""An example natural-control plug-in: it names a code ``pca`` in the entry-point group
``natural_control.representations`` (see ``pyproject.toml``), which is all that makes a plug-in.

The code it names is the package's complete PCA code (the built-in ``pca-complete``): each
12 x 12 code patch of an image in the principal components of the image's own code patches.
A code of your own is any class with an integer ``scale`` and ``transform_image(gray)``
(``docs/guide/codes.md``); put it here in its place.
"""

from natural_control.representations import PCACode

__version__ = "0.1.0"
__all__ = ["PCACode"]
