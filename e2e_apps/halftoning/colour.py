"""Colour spaces for palette dithering, and the colour halftone measure.

- :func:`opponent`: the linear map from linear sRGB to the space where palette dithering measures
  distances: luminance ``Y`` and two opponent chroma axes scaled by :data:`CHROMA_WEIGHT`. Being
  linear, it keeps mixing weights (barycentric coordinates) exact, so a mix of palette colours
  chosen there emits the right light; the weights say how much a luminance error counts against
  a chroma error of the same size (the eye resolves luminance detail best).
- :func:`oklab`: Ottosson's OKLab (2020), for nearest-colour mapping, which mixes nothing.
- :func:`blurred_ciede2000`: mean CIEDE2000 between the Gaussian-blurred halftone and the blurred
  image, both blurred in linear light (what the eye integrates).
"""
import numpy as np

__all__ = ["CHROMA_WEIGHT", "opponent", "oklab", "blurred_ciede2000"]

#: weight of the two chroma axes against luminance in :func:`opponent`
CHROMA_WEIGHT = 1.0

_Y = np.array([0.2126, 0.7152, 0.0722])


def opponent_matrix(chroma_weight=CHROMA_WEIGHT):
    """(3, 3): linear sRGB -> (Y, w (R - G), w ((R + G)/2 - B))."""
    return np.array([_Y, chroma_weight * np.array([1.0, -1.0, 0.0]),
                     chroma_weight * np.array([0.5, 0.5, -1.0])])


def opponent(lin, chroma_weight=CHROMA_WEIGHT):
    """Linear sRGB ``(..., 3)`` -> opponent coordinates ``(..., 3)`` (a linear map)."""
    return np.asarray(lin, dtype=np.float64) @ opponent_matrix(chroma_weight).T


_M1 = np.array([[0.4122214708, 0.5363325363, 0.0514459929],
                [0.2119034982, 0.6806995451, 0.1073969566],
                [0.0883024619, 0.2817188376, 0.6299787005]])
_M2 = np.array([[0.2104542553, 0.7936177850, -0.0040720468],
                [1.9779984951, -2.4285922050, 0.4505937099],
                [0.0259040371, 0.7827717662, -0.8086757660]])


def oklab(lin):
    """Linear sRGB ``(..., 3)`` -> OKLab ``(..., 3)`` (L in [0, 1])."""
    lms = np.asarray(lin, dtype=np.float64) @ _M1.T
    return np.cbrt(lms) @ _M2.T


def blurred_ciede2000(halftone, image, sigma=1.5, linear=True):
    """Mean CIEDE2000 between the blurred ``halftone`` and the blurred ``image``.

    Both are ``(H, W, 3)`` sRGB-encoded floats in ``[0, 1]`` (``linear=False``: linear already).
    Each is decoded to linear light, blurred by a Gaussian of ``sigma`` px (reflecting edges),
    encoded to sRGB and compared in CIELAB (D65) with :func:`skimage.color.deltaE_ciede2000`.
    """
    from scipy.ndimage import gaussian_filter
    from skimage.color import deltaE_ciede2000, rgb2lab

    from ..io.colour import linear_to_srgb, srgb_to_linear

    def prep(a):
        a = np.asarray(a, dtype=np.float64)
        a = srgb_to_linear(np.clip(a, 0, 1)) if linear else a
        b = np.stack([gaussian_filter(a[..., c], sigma, mode="reflect") for c in range(3)], axis=-1)
        return rgb2lab(linear_to_srgb(np.clip(b, 0, 1)))

    return float(np.mean(deltaE_ciede2000(prep(halftone), prep(image))))
