"""Transfer curves: stored colour values <-> linear light.

The sRGB curve (IEC 61966-2-1, exact piecewise form) both ways, and the rule that names the curve of a
file's stored values (:func:`transfer_curve`): integer samples are sRGB-encoded unless the file declares a
linear colour space (``lin_rec709``, ``linear``, ``raw``, ``ACEScg``, …) or a pure gamma (``Gamma2.2``,
``g22_…``); float samples are linear unless the file declares sRGB. :func:`to_linear` decodes with a
named curve, or with an embedded ICC profile (:mod:`e2e_apps.io.icc`). Alpha is never passed through
these.
"""
import re

import numpy as np

from ..errors import InputError

__all__ = ["srgb_to_linear", "linear_to_srgb", "transfer_curve", "to_linear"]


def _as_unit_float(x):
    x = np.asarray(x)
    if x.dtype == np.bool_:
        return x.astype(np.float32)
    if np.issubdtype(x.dtype, np.integer):
        return x.astype(np.float32) / np.float32(np.iinfo(x.dtype).max)
    if x.dtype in (np.float32, np.float64):
        return x
    return x.astype(np.float32)


def srgb_to_linear(x):
    """Decode sRGB-encoded values in ``[0, 1]`` to linear light (IEC 61966-2-1, exact piecewise form).

    Any shape; float32 stays float32 and float64 stays float64; integer arrays are first scaled by their
    dtype's maximum.

    >>> float(srgb_to_linear(np.float32(0.5)))  # doctest: +ELLIPSIS
    0.2140...
    """
    x = _as_unit_float(x)
    dt = x.dtype.type
    y = np.asarray(np.maximum(x, dt(0.04045)))
    y += dt(0.055)
    y *= dt(1 / 1.055)
    np.power(y, dt(2.4), out=y)
    np.copyto(y, x * dt(1 / 12.92), where=x <= dt(0.04045))
    return y if y.ndim else y[()]


def linear_to_srgb(x):
    """Encode linear light in ``[0, 1]`` to sRGB (inverse of :func:`srgb_to_linear`; same dtypes).

    >>> float(linear_to_srgb(srgb_to_linear(np.float32(0.5))))  # doctest: +ELLIPSIS
    0.5...
    """
    x = _as_unit_float(x)
    dt = x.dtype.type
    y = np.asarray(np.maximum(x, dt(0.0031308)))
    np.power(y, dt(1 / 2.4), out=y)
    y *= dt(1.055)
    y -= dt(0.055)
    np.copyto(y, x * dt(12.92), where=x <= dt(0.0031308))
    return y if y.ndim else y[()]


def transfer_curve(colorspace, is_float, gamma=0.0):
    """The curve of stored values: ``"srgb"``, ``"linear"`` or ``"gamma<g>"``, from the declared colour
    space name (``oiio:ColorSpace``; "" when none), whether samples are float, and ``oiio:Gamma`` (0: none;
    it overrides the exponent of a gamma colour space).

    >>> transfer_curve("", False), transfer_curve("", True), transfer_curve("g22_rec709", False)
    ('srgb', 'linear', 'gamma2.2')
    """
    cs = (colorspace or "").strip().lower()
    if cs:
        if re.search(r"(^|[^a-z])(lin|linear|raw|scene_linear|acescg|aces2065)", cs) or cs.startswith("lin"):
            return "linear"
        m = re.match(r"^(?:gamma\s*|g)(\d)\.?(\d+)", cs)
        if m:
            g = float(f"{m.group(1)}.{m.group(2)}")
            if gamma and gamma > 0:
                g = float(gamma)
            return "linear" if abs(g - 1.0) < 1e-6 else f"gamma{g:g}"
        if "srgb" in cs:
            return "srgb"
    return "linear" if is_float else "srgb"


def to_linear(values, transfer, icc=None):
    """Decode stored colour values ``(..., C)`` in ``[0, 1]`` to float32 linear light (sRGB primaries).

    ``transfer`` as in :attr:`~e2e_apps.io.images.ImageInfo.transfer`: ``"srgb"``, ``"linear"``,
    ``"gamma<g>"``, or ``"icc"`` with ``icc`` the file's profile (:attr:`~e2e_apps.io.images.ImageInfo.icc`;
    values ``(H, W, C)`` or ``(H, W)``).
    """
    if transfer not in ("srgb", "linear", "icc") and not str(transfer).startswith("gamma"):
        raise InputError(f"transfer must be 'srgb', 'linear', 'icc' or 'gamma<g>', got {transfer!r}")
    values = np.asarray(values, dtype=np.float32)
    if transfer == "icc":
        if icc is None:
            raise InputError("transfer 'icc' needs the image's ICC profile (ImageInfo.icc)")
        return icc.to_linear_srgb(values if values.ndim == 3 else values[..., None]).reshape(values.shape)
    if transfer == "srgb":
        return srgb_to_linear(values)
    if transfer.startswith("gamma"):
        return np.power(np.clip(values, 0, None), np.float32(float(transfer[5:]))).astype(np.float32)
    return values
