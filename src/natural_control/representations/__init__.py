"""Image representations and the design matrix built from them.

Names: ``raw``, ``raw-x4``, ``whitened``, ``sparse-x4``, ``sparse-x16``, ``sparse-x64``; and
``omp-xK``, ``lasso-xK``, ``random-linear-xK``, ``random-relu-xK`` for K = 4, 16; the field's
learned codes, fitted by scikit-learn on each image: ``pca-complete``, ``ica-complete`` and
``dictionary-omp-x4``.
Extraction ``mosaic`` (the paper's, default): a state's features are its ``s A x s A`` block
of its image's representation image, at rows and columns ``[k s A, (k+1) s A)`` of its cell.
Extraction ``aligned``: the code of the state's own ``A x A`` patch (``transform_patches``; a code
with image statistics, such as the whitened one, takes them from every ``A x A`` cell of the image).
Your own representation: any object following ``Representation``, e.g.::

    import numpy as np
    from natural_control.representations import design_matrix

    class Contrast:                      # the gray image minus its mean
        scale = 1                        # representation image as large as the image
        def transform_image(self, gray):
            return gray - gray.mean()
        def transform_patches(self, patches):   # optional: extraction="aligned"
            return (patches - patches.mean(axis=(1, 2), keepdims=True)).reshape(len(patches), -1)
        def get_params(self):            # optional: enables the disk cache
            return {}

    X = design_matrix("builtin:camera", Contrast(), 675)   # (675, 19 * 19)

By name, from anywhere: ``"module:attribute"`` (a class or factory Python can import, such as
``"mycode:Contrast"`` with ``mycode.py`` on ``PYTHONPATH``) or the name an installed distribution
gives it in the entry-point group ``natural_control.representations`` (see ``plugins``); each is
probed on a small synthetic image before it is used. ``describe_representations`` lists them all.

The room's modules, by job: ``registry`` (the codes and extractions by name), ``plugins`` and
``identity`` (codes from outside the package), ``image_cache`` (representation images and their
disk cache), ``needs`` (memory and disk, found before any work), ``design`` (the design matrix
and operator) and ``structured`` (the structured operator); the codes themselves in ``raw``,
``whitened``, ``sparse``, ``dictionary_codes``, ``random_features`` and ``learned``.
"""

from ..infra.entry_points import PluginWarning
from .base import BaseRepresentation, Representation, check_seed
from .design import DesignRows, check_states, design_matrix, design_operator, design_rows
from .dictionary_codes import LassoCode, OMPCode
from .guard import PluginError
from .image_cache import representation_image
from .learned import DictionaryCode, ICACode, LearnedCode, PCACode
from .needs import check_dtype, design_needs, operator_needs
from .plugins import GROUP, Origin
from .random_features import RandomFeatures
from .raw import Raw
from .registry import (
    EXTRACTIONS,
    REPRESENTATIONS,
    check_extraction,
    check_representation,
    describe_representations,
    feature_count,
    get_representation,
    is_linear,
    representation_identity,
    representation_origin,
    representation_with,
)
from .sparse import SparseCode
from .structured import OPERATORS, StructuredDesign, check_operator, supports_structured
from .whitened import Whitened

__all__ = [
    "REPRESENTATIONS",
    "EXTRACTIONS",
    "Representation",
    "BaseRepresentation",
    "Raw",
    "Whitened",
    "SparseCode",
    "check_dtype",
    "check_extraction",
    "OMPCode",
    "LassoCode",
    "RandomFeatures",
    "PCACode",
    "ICACode",
    "DictionaryCode",
    "LearnedCode",
    "check_representation",
    "representation_identity",
    "describe_representations",
    "representation_origin",
    "feature_count",
    "GROUP",
    "Origin",
    "PluginWarning",
    "PluginError",
    "check_states",
    "representation_with",
    "is_linear",
    "check_seed",
    "get_representation",
    "representation_image",
    "design_matrix",
    "design_rows",
    "DesignRows",
    "design_needs",
    "OPERATORS",
    "StructuredDesign",
    "check_operator",
    "design_operator",
    "operator_needs",
    "supports_structured",
]
