"""Applying a filter: the one way, numpy in, numpy out.

:func:`apply_filter` filters a *copy* of the points and leaves the filter as it is (its dtype,
device and weights). On the CPU the local iterations run compiled (:mod:`.fastpath`: a cell-list
neighbour search and one pass over each point's neighbours per iteration, threads over rows of
cells), then the global stage (:mod:`.spectral`) if the filter has one. With ``device="cuda"`` the
torch forward runs on a float32 copy on that device. Both compute :meth:`Filter.forward`.
"""
import numpy as np

from ..errors import InputError
from .fastpath import apply_fast
from .points import wrap
from .record import TABLE_SIZE
from .spectral import descend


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
        out = _torch_forward(filt, x, spacing, density, device)
    elif density is not None or not filt.global_steps:
        out = apply_fast(filt, x, spacing, density)
    else:  # local iterations, the global stage, the remaining local iterations
        out = apply_fast(filt.part(0, filt.global_at), x, spacing)
        out = descend(out, filt.stage_modes(len(x)), filt.global_steps, filt.global_step_size)
        if filt.global_at < filt.iterations:
            out = apply_fast(filt.part(filt.global_at, filt.iterations), out, spacing)
    out[:, list(filt.fixed)] = x[:, list(filt.fixed)]
    return out


def _torch_forward(filt, x, spacing, density, device):
    """The torch forward on a copy: float64 on the CPU (kernels with no compiled path), float32 on
    an accelerator."""
    import torch

    from .filter import Filter

    dtype = torch.float64 if str(device) == "cpu" else torch.float32
    module = Filter.from_record(filt.to_record()).to(device=device, dtype=dtype)
    def dens(t):
        values = np.asarray(density(t[0].detach().cpu().double().numpy()), dtype=np.float64)
        return torch.as_tensor(values, dtype=t.dtype, device=t.device)[None]

    with torch.no_grad():
        out = module(torch.as_tensor(x[None], dtype=dtype, device=device), spacing=spacing,
                     density=None if density is None else dens)[0]
    return wrap(out.cpu().double().numpy())
