"""Blurs: the eye at a viewing distance or a printer's dot spread, as 2-D kernels.

A blur is given as a spec string or an array (:func:`parse_blur`):

``gaussian:S``   a Gaussian of std ``S`` px (``0.2 <= S <= 16``), truncated at 4 S
``binomial:K``   the ``K``-tap binomial filter in x times that in y (``K`` odd, 3..31): ``binomial:5``
                 is the 5×5 kernel ``[1 4 6 4 1]ᵀ[1 4 6 4 1] / 256``
``box:K``        a ``K``×``K`` box (``K`` odd, 1..31)
``FILE.npy``     any 2-D non-negative array with odd sides (centred), e.g. a measured dot profile
an array         the same, given directly

Every kernel is float64 with odd sides and sums to 1.

>>> parse_blur("binomial:3").round(4).tolist()
[[0.0625, 0.125, 0.0625], [0.125, 0.25, 0.125], [0.0625, 0.125, 0.0625]]
"""
import math
import os

import numpy as np

from ..errors import InputError

__all__ = ["parse_blur", "blur_label", "apply_blur", "fold_kernel", "BLUR_HELP"]

BLUR_HELP = "gaussian:S (S px), binomial:K or box:K (K odd), or a kernel FILE.npy"
_MAX_TAPS = 31


def _odd(text, kind):
    try:
        k = int(text)
    except ValueError:
        k = None
    if k is None or k < (1 if kind == "box" else 3) or k > _MAX_TAPS or k % 2 == 0:
        raise InputError(f"blur {kind}:K needs an odd integer K in {1 if kind == 'box' else 3}..{_MAX_TAPS}, "
                         f"got {text!r} (e.g. {kind}:{5 if kind == 'binomial' else 3})")
    return k


def _check_kernel(k, where):
    k = np.asarray(k)
    if k.ndim != 2 or not np.issubdtype(k.dtype, np.number) or k.dtype.kind == "c":
        raise InputError(f"{where}: a blur kernel must be a 2-D real array, got shape {k.shape} dtype {k.dtype}")
    if k.shape[0] % 2 == 0 or k.shape[1] % 2 == 0 or max(k.shape) > 129:
        raise InputError(f"{where}: a blur kernel needs odd sides up to 129 (it is centred), got shape {k.shape}")
    k = k.astype(np.float64)
    if not np.isfinite(k).all() or (k < 0).any() or not k.max() > 0:
        raise InputError(f"{where}: a blur kernel must be finite and non-negative with a positive sum")
    if k.max() > 1e300 / k.size:  # huge values: to the peak first, so that the sum cannot overflow
        k = k / k.max()
    return k / k.sum()


def parse_blur(spec):
    """A blur spec (see the module docstring) -> its kernel, float64 ``(2a+1, 2b+1)`` summing to 1."""
    if isinstance(spec, np.ndarray):
        return _check_kernel(spec, "blur")
    if isinstance(spec, os.PathLike):
        spec = os.fspath(spec)
    if not isinstance(spec, str) or not spec.strip():
        raise InputError(f"blur must be {BLUR_HELP}, got {spec!r}")
    text = spec.strip()
    kind, sep, arg = text.partition(":")
    kind = kind.lower()
    if sep and kind == "gaussian":
        try:
            s = float(arg)
        except ValueError:
            s = float("nan")
        if not 0.2 <= s <= 16:
            raise InputError(f"blur gaussian:S needs a std S in [0.2, 16] px, got {arg!r} (e.g. gaussian:1.5)")
        r = int(math.ceil(4 * s))
        x = np.arange(-r, r + 1)
        g = np.exp(-x * x / (2 * s * s))
        return _check_kernel(np.outer(g, g), text)
    if sep and kind == "binomial":
        k = _odd(arg, kind)
        row = np.array([math.comb(k - 1, i) for i in range(k)], np.float64)
        return _check_kernel(np.outer(row, row), text)
    if sep and kind == "box":
        k = _odd(arg, kind)
        return _check_kernel(np.ones((k, k)), text)
    if text.lower().endswith(".npy"):
        if not os.path.isfile(text):
            raise InputError(f"blur {text}: no such kernel file")
        try:
            arr = np.load(text, allow_pickle=False)
        except (ValueError, OSError, EOFError):
            raise InputError(f"blur {text}: not a valid .npy array") from None
        return _check_kernel(arr, text)
    raise InputError(f"blur must be {BLUR_HELP}, got {spec!r}")


def blur_label(spec):
    """A short name of a blur spec for tables and file names (``gaussian:1.5``, ``box:3``, ``file``)."""
    if isinstance(spec, str) and not spec.lower().endswith(".npy"):
        return spec.strip().lower()
    return "custom"


def fold_kernel(kernel, shape):
    """A centred ``kernel`` with odd sides wrapped onto an ``(H, W)`` torus: where it is wider than
    the torus, its periodic images are summed into the offsets ``-(n//2) .. n//2`` (the kernel of
    the same periodic blur, odd sides at most ``n + 1``); a smaller kernel is returned as it is."""
    k = np.asarray(kernel, dtype=np.float64)
    for axis, n in enumerate(shape):
        r = k.shape[axis] // 2
        if 2 * r + 1 <= n:
            continue
        folded = np.zeros(k.shape[:axis] + (2 * (n // 2) + 1,) + k.shape[axis + 1:])
        target = (np.arange(-r, r + 1) + n // 2) % n  # offset -> index in -(n//2) .. n - n//2 - 1
        np.add.at(folded, (slice(None),) * axis + (target,), k)
        k = folded
    return k


def apply_blur(image, blur, mode="reflect"):
    """``image`` (2-D) convolved with the blur (spec or kernel); ``mode`` as in scipy.ndimage
    (``"reflect"`` for photos, ``"wrap"`` on the torus: kernels wider than 31 taps by FFT)."""
    from scipy.ndimage import convolve

    img, k = np.asarray(image, dtype=np.float64), parse_blur(blur)
    if mode != "wrap" or max(k.shape) <= _MAX_TAPS:
        return convolve(img, k, mode=mode)
    k = fold_kernel(k, img.shape)
    full = np.zeros(img.shape)
    ry, rx = k.shape[0] // 2, k.shape[1] // 2
    np.add.at(full, np.ix_(np.arange(-ry, ry + 1) % img.shape[0], np.arange(-rx, rx + 1) % img.shape[1]), k)
    return np.fft.irfft2(np.fft.rfft2(img) * np.fft.rfft2(full), s=img.shape)
