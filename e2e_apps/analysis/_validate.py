"""Validation shared by the measurements: one pattern or a batch of realisations on the unit torus."""
import numpy as np

from ..errors import InputError


def _check_points(points, name="points", min_n=2):
    """``points`` as float64 ``(R, N, D)`` plus whether a single ``(N, D)`` pattern was given."""
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a numeric array of shape (N, D) or (R, N, D), got "
                         f"{type(points).__name__} (e.g. {name}=np.random.default_rng(0).random((1024, 2)))") from None
    if arr.ndim not in (2, 3) or arr.shape[-1] < 1:
        raise InputError(f"{name} must have shape (N, D) or (R, N, D), got shape {arr.shape} "
                         f"(e.g. (1024, 2) for one 2D pattern, (10, 1024, 2) for 10 realisations)")
    single = arr.ndim == 2
    arr = arr[None] if single else arr
    if arr.shape[0] < 1 or arr.shape[1] < min_n:
        raise InputError(f"{name} needs at least {min_n} points per pattern, "
                         f"got shape {np.shape(points)} (e.g. (1024, 2))")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} contain NaN or Inf; pass finite coordinates in [0, 1)")
    lo, hi = arr.min(), arr.max()
    if lo < 0.0 or hi >= 1.0:
        raise InputError(f"{name} must lie in [0, 1) (the unit torus), got values in [{lo:g}, {hi:g}]; "
                         f"rescale them, or wrap periodic data with np.mod(points, 1.0)")
    return arr, single
