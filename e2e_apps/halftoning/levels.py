"""Mask levels and sizes: exact uniform levels ``(rank + 1/2)/N`` and the checks every mask
source shares (the base of :mod:`.masks`, :mod:`.vac`, :mod:`.viewer`, :mod:`.learned` and
:mod:`.gridded`, so none of them imports another's registry)."""
import numpy as np

from ..errors import InputError

_MAX_SIDE = 1 << 14


def parse_size(size, name="size", example="size=128 or size=(64, 128)"):
    """``int`` or ``(H, W)`` -> ``(H, W)`` of positive ints (raises InputError otherwise)."""
    if isinstance(size, (int, np.integer)) and not isinstance(size, bool):
        hw = (int(size), int(size))
    elif isinstance(size, (tuple, list)) and len(size) == 2 and all(
            isinstance(s, (int, np.integer)) and not isinstance(s, bool) for s in size):
        hw = (int(size[0]), int(size[1]))
    else:
        raise InputError(f"{name} must be an int or (H, W), got {size!r} (e.g. {example})")
    if min(hw) < 1 or max(hw) > _MAX_SIDE:
        raise InputError(f"{name} must be between 1 and {_MAX_SIDE} pixels per side, got {size!r} (e.g. {example})")
    return hw


def _check_seed(seed):
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r} (e.g. seed=0)")
    return int(seed)


def check_mask(m):
    """A mask array as float64, or InputError unless it is non-empty, 2-D, numeric, finite, in [0, 1]."""
    if m.ndim != 2 or m.size == 0 or not np.issubdtype(m.dtype, np.number):
        raise InputError(f"mask must be a non-empty 2-D numeric array, got shape {m.shape} dtype {m.dtype}")
    m = m.astype(np.float64)
    if not np.isfinite(m).all() or m.min() < 0 or m.max() > 1:
        raise InputError("mask values must be finite and in [0, 1]; use rank_normalise(mask)")
    return m


def rank_normalise(values):
    """Replace values by exact uniform levels ``(rank + 0.5) / N`` (ties broken in raster order).

    The result has the input's shape, dtype float64, every level exactly once, and keeps the order
    of the input (a stable argsort), so thresholding at any ``t`` selects ``round(t N)`` pixels.

    >>> rank_normalise(np.array([[0.3, 0.1], [0.9, 0.2]])).tolist()
    [[0.625, 0.125], [0.875, 0.375]]
    """
    v = np.asarray(values)
    if v.size == 0:
        raise InputError(f"values must not be empty, got shape {v.shape}")
    if not np.issubdtype(v.dtype, np.number) or not np.isfinite(v).all():
        raise InputError("values must be finite numbers (no NaN/Inf)")
    from .ranks import rank_levels

    return rank_levels(v if v.dtype in (np.float32, np.float64) else v.astype(np.float64))
