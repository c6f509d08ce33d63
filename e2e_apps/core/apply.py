"""Applying a filter: the one way, numpy in, numpy out.

:func:`apply_filter` filters a *copy* of the points and leaves the filter as it is (its dtype,
device and weights). On the CPU the local iterations run compiled (:mod:`.fastpath`: a cell-list
neighbour search and one pass over each point's neighbours per iteration, threads over rows of
cells), then the global stage (:mod:`.spectral`) if the filter has one. With ``device="cuda"`` the
torch forward runs on a float32 copy on that device (:func:`e2e_apps.training.filter.apply_torch`).
Both compute ``Filter.forward``.
"""
import numpy as np

from ..errors import InputError
from ..names import TORCH_PATHS, resolve
from .fastpath import apply_fast
from .points import wrap
from .record import TABLE_SIZE
from .spectral import descend, separate


def apply_filter(filt, points, spacing=None, density=None, device="cpu"):
    """Filter ``points`` with ``filt`` (no gradients).

    Parameters
    ----------
    filt : FilterRecord or Filter
    points : array ``(N, D)`` or ``(B, N, D)`` (sets filtered one by one), any real values: they are
        wrapped into ``[0, 1)``.
    spacing : None, float or sequence of ``D`` floats
        Mean spacing per axis (default ``N^(-1/D)``; gridded patterns).
    density : callable or None
        ``density(points (N, D) float64) -> (N,)``: importance (mean 1 over the torus) for adaptive
        spacing ``h_i = (N ρ(x_i))^(-1/D)`` (:class:`Filter` docstring). The global stage is skipped
        then: it targets uniform density on the torus.
    device : str
        ``"cpu"`` (compiled path) or a torch device such as ``"cuda"``.

    Returns
    -------
    float64 array of the input's shape in ``[0, 1)``; fixed (gridded) axes are the wrapped input,
    exactly.
    """
    if not hasattr(filt, "to_record"):  # a FilterRecord, or the trainable Filter (torch)
        raise InputError(f"filt must be a Filter (e.g. e2e_apps.load_filter('blue-d2')), got {type(filt).__name__}")
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim not in (2, 3) or arr.shape[-1] != filt.dim:
        raise InputError(f"points must have shape (N, {filt.dim}) or (B, N, {filt.dim}), got {np.shape(points)}")
    if not np.all(np.isfinite(arr)):
        raise InputError("points contain NaN or Inf; pass finite coordinates")
    if arr.ndim == 3:
        return np.stack([apply_filter(filt, p, spacing, density, device) for p in arr])
    x = wrap(arr)
    if len(x) < 2:
        return x
    if str(device) != "cpu" or (filt.kernel == "rbf" and filt.dim not in TABLE_SIZE):
        out = resolve(TORCH_PATHS["apply"])(filt, x, spacing, density, device)  # an accelerator, or no compiled path
    elif density is not None or not filt.global_steps:
        out = apply_fast(filt, x, spacing, density)
    else:  # local iterations, the global stage, the remaining local iterations
        out = apply_fast(filt.part(0, filt.global_at), x, spacing)
        out = descend(out, filt.stage_modes(len(x)), filt.global_steps, filt.global_step_size)
        if filt.global_separation:  # the stage's repair of ρ_min (spectral.separate)
            out = separate(out, filt.global_separation * len(x) ** (-1.0 / filt.dim))
        if filt.global_at < filt.iterations:
            out = apply_fast(filt.part(filt.global_at, filt.iterations), out, spacing)
    out[:, list(filt.fixed)] = x[:, list(filt.fixed)]
    return out
