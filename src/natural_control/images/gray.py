"""Gray conversion as MATLAB's ``rgb2gray(im2double(...))``."""

from __future__ import annotations

import numpy as np

from ..infra.errors import InputError

# MATLAB's rgb2gray weights: the first row of inv(NTSC matrix), 0.2989, 0.5870 and 0.1140 to 4 digits.
_RGB2GRAY = np.linalg.inv(np.array([[1.0, 0.956, 0.621], [1.0, -0.272, -0.647], [1.0, -1.106, 1.703]]))[0]


def to_gray(array: np.ndarray) -> np.ndarray:
    """Gray float64 image in [0, 1], as MATLAB's ``rgb2gray(im2double(array))``.

    Integers are scaled by their type's range (uint8 by 255, uint16 by 65535), floats are
    kept, booleans become 0/1; RGB and RGBA use the luma weights (alpha is dropped), gray
    with alpha keeps the gray channel.

    Parameters
    ----------
    array : ndarray of shape (H, W) or (H, W, channels)
        Pixels with 1 (gray), 2 (gray and alpha), 3 (RGB) or 4 (RGBA) channels, of an
        integer, float or boolean dtype.

    Returns
    -------
    ndarray of shape (H, W)
        float64 gray values; in [0, 1] for integer, boolean and colour input (gray floats are
        kept as given).

    Raises
    ------
    InputError
        If the dtype is not integer, float or boolean, or the shape is neither gray nor colour.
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
