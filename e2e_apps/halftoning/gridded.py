"""Gridded dither masks: the parts of the mask filter that are about halftoning.

- :func:`randomised_bayer`: the Bayer recursion with a random symmetry of the 2×2 cell in every block
  at every level — every threshold level is stratified (jittered), no level is a lattice — for any
  ``H×W``, tileable at its own size; the cheap start of the learned mask.
- :func:`rank_levels`: exact uniform levels ``(rank + 1/2)/N`` (a compiled bucket sort, linear for
  the nearly uniform values of a mask).
- The value-adaptive reach (:func:`slab_bands`, :func:`band_index`): a pixel of value ``v`` matters
  most to the threshold levels near ``v``, whose minority dots (fraction ``m = min(v, 1 - v)``) are
  ``1/sqrt(m)`` px apart, so it filters in the frame of a slab ``b ≈ 1/m``; slabs are quantised to
  bands ``b_min·factor^k``. :func:`e2e_apps.core.grid.filter_grid` takes the bands and a
  ``band_of`` function (:func:`band_of`).
- Soft threshold-slice losses (:func:`slice_spectra`, :func:`leakage_loss`, :func:`lowpass_loss`,
  :func:`threshold_loss`): the ``threshold(grid(s, xy))`` operator of sample programs uses them.
"""
import math

import numpy as np
import torch

from ..core.program import register_slice_losses
from ..errors import InputError
from .levels import rank_levels

__all__ = ["slab_bands", "band_index", "band_of", "randomised_bayer", "rank_levels", "radial_index", "slice_spectra",
           "slice_levels", "leakage_loss", "lowpass_loss", "quantile_levels", "threshold_loss"]


# ----------------------------------------------------------------------------- the value-adaptive reach

def slab_bands(b_min=2.0, b_max=128.0, factor=2.0):
    """The slabs ``(b_min, b_min·factor, …)`` up to ``b_max`` of the value-adaptive reach (a single
    slab ``(b,)`` when ``b_min == b_max``)."""
    if not (0 < b_min <= b_max) or not factor > 1:
        raise InputError(f"slab bands need 0 < b_min <= b_max and factor > 1, got {b_min!r}, {b_max!r}, {factor!r} "
                         f"(e.g. 2, 128, 2)")
    count = int(math.floor(math.log(b_max / b_min) / math.log(factor) + 1e-9)) + 1
    return tuple(float(b_min * factor ** k) for k in range(count))


def band_index(values, bands):
    """Band of each pixel: the slab of ``bands`` nearest (in ``log b``) to ``b(v) = 1/min(v, 1 - v)``,
    clamped to the first and last. ``values`` numpy or torch (not differentiated)."""
    b0 = bands[0]
    step = math.log(bands[1] / b0) if len(bands) > 1 else 1.0
    if isinstance(values, torch.Tensor):
        m = torch.minimum(values, 1 - values).clamp(min=1e-9)
        return torch.round(torch.log(1.0 / (m * b0)) / step).clamp(0, len(bands) - 1).long()
    m = np.maximum(np.minimum(values, 1 - values), 1e-9)
    return np.clip(np.rint(np.log(1.0 / (m * b0)) / step), 0, len(bands) - 1).astype(np.int64)


def band_of(bands):
    """The ``band_of`` function of :func:`e2e_apps.core.grid.filter_grid` for ``bands``."""
    return lambda values: band_index(values, bands)


# ----------------------------------------------------------------------------- initialisation

_CELLS = np.array([[[0, 2], [3, 1]], [[2, 0], [1, 3]], [[3, 1], [0, 2]], [[1, 3], [2, 0]],
                   [[0, 3], [2, 1]], [[3, 0], [1, 2]], [[2, 1], [0, 3]], [[1, 2], [3, 0]]])
"""The 8 symmetries (rotations, reflections) of the Bayer 2×2 cell ``[[0, 2], [3, 1]]``: 0 and 1
always on one diagonal, 2 and 3 on the other."""


def _axis_splits(n):
    """Recursive halving of ``n`` pixels (a block of length ``L`` splits into ``ceil(L/2)`` then
    ``floor(L/2)``; a single pixel stays). Per split ``j``: each pixel's block index before the split
    ``(n,)``, its half bit and the length of its half."""
    start = np.zeros(n, np.int64)
    length = np.full(n, n, np.int64)
    block = np.zeros(n, np.int64)
    pos = np.arange(n)
    out = []
    while length.max() > 1:
        first = (length + 1) // 2
        bit = (pos - start >= first).astype(np.int64)
        new_len = np.where(bit == 1, length - first, first)
        out.append((block.copy(), bit, new_len))
        start = start + bit * first
        length = new_len
        block = 2 * block + bit
    return out


def _is_power_of_two(n):
    return n & (n - 1) == 0


def randomised_bayer(shape, seed=0):
    """A randomised Bayer threshold array of any ``(H, W)``, values ``(rank + 1/2)/N``.

    The Bayer recursion ``M(2n) = [[4M, 4M+2], [4M+3, 4M+1]]`` with, in every block at every level,
    an independent random symmetry of the 2×2 cell (:data:`_CELLS`; 0 and 1 stay diagonal, so two
    dots in a cell are never adjacent): each threshold level ``k/4^j`` puts exactly ``k`` dots in
    every block of ``4^j`` pixels (stratified, like jittered sampling), but the cell choices differ
    from block to block, so no level is a lattice.

    A block's order interleaves its sub-blocks' orders *proportionally*: element ``r`` of sub-block
    ``s`` (``n_s`` pixels, digit ``d_s`` of ``k`` sub-blocks) gets the key ``(r + (d_s + 1/2)/k) / n_s``
    and the block ranks its pixels by key — for equal sub-blocks this is exactly ``k·r + d_s``, the
    Bayer rank. Other sizes are generalised, not cropped: each side is halved recursively (odd blocks
    split ``ceil/floor``), a level splits only the longer side while the nominal block aspect exceeds
    √2 (blocks stay near-square; 64×1024 first splits x four times, with ``k = 2``), and every prefix
    of every block's order still holds each sub-block's proportional share (to one pixel). The blocks
    tile the ``H×W`` torus, so the array is tileable at its own size (a cropped power-of-two array
    would have a seam). A random toroidal shift removes the fixed block origin. Deterministic per
    ``seed``. Power-of-two sides use the closed form ``rank = Σ_l d_l · k^(...)`` (fast); other sides
    sort once per level (O(N log N) per level); both give the same ranks where both apply.
    """
    h, w = int(shape[0]), int(shape[1])
    if h < 1 or w < 1:
        raise InputError(f"shape must be positive (H, W), got {shape!r}")
    rng = np.random.default_rng(seed)
    ys, xs = _axis_splits(h), _axis_splits(w)
    plan = []  # coarse -> fine: (k, digit (H, W), parent block id (H, W), sub-block size (H, W))
    iy = ix = 0
    cy, cx = h, w  # nominal block sides
    len_y, len_x = np.full(h, h, np.int64), np.full(w, w, np.int64)
    blk_y, blk_x = np.zeros(h, np.int64), np.zeros(w, np.int64)
    while iy < len(ys) or ix < len(xs):
        split_y = iy < len(ys) and (ix >= len(xs) or cy * math.sqrt(2) >= cx)
        split_x = ix < len(xs) and (iy >= len(ys) or cx * math.sqrt(2) >= cy)
        yb, xb = np.zeros(h, np.int64), np.zeros(w, np.int64)
        if split_y:
            blk_y, yb, len_y = ys[iy]
        if split_x:
            blk_x, xb, len_x = xs[ix]
        nby, nbx = int(blk_y.max()) + 1, int(blk_x.max()) + 1
        if split_y and split_x:
            k = 4
            choice = rng.integers(0, 8, size=(nby, nbx))[blk_y[:, None], blk_x[None, :]]
            d = _CELLS[choice, yb[:, None], xb[None, :]]
        else:
            k = 2
            flip = rng.integers(0, 2, size=(nby, nbx))[blk_y[:, None], blk_x[None, :]]
            d = (yb[:, None] + xb[None, :]) ^ flip
        plan.append((k, d, blk_y[:, None] * nbx + blk_x[None, :], len_y[:, None] * len_x[None, :]))
        if split_y:
            blk_y = 2 * blk_y + yb
            cy, iy = (cy + 1) // 2, iy + 1
        if split_x:
            blk_x = 2 * blk_x + xb
            cx, ix = (cx + 1) // 2, ix + 1
    if _is_power_of_two(h) and _is_power_of_two(w):  # equal sub-blocks everywhere: closed form
        rank = np.zeros((h, w), np.int64)
        scale = 1
        for k, d, _, _ in plan:  # rank = d_0 + k_0 (d_1 + k_1 (d_2 + ...)): the coarsest digit is least significant
            rank += d * scale
            scale *= k
        rank = rank.reshape(-1)
    else:
        rank = np.zeros(h * w, np.float64)
        for k, d, parent, size in reversed(plan):  # fine -> coarse: merge sub-blocks
            key = (rank + (d.reshape(-1) + 0.5) / k) / size.reshape(-1)
            pid = parent.reshape(-1)
            order = np.lexsort((key, pid))
            first = np.searchsorted(pid[order], pid[order], side="left")
            rank = np.empty(h * w, np.float64)
            rank[order] = np.arange(h * w) - first
        rank = rank.astype(np.int64)
    rank = np.roll(rank.reshape(h, w), (int(rng.integers(h)), int(rng.integers(w))), axis=(0, 1))
    return (rank + 0.5) / (h * w)


# ----------------------------------------------------------------------------- losses

def radial_index(shape):
    """``(|f|, fy, fx)`` in cycles per pixel for an ``(H, W)`` FFT grid (numpy)."""
    h, w = shape
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.fftfreq(w)[None, :]
    return np.sqrt(fy * fy + fx * fx)


def slice_spectra(values, levels, tau):
    """Soft threshold slices of ``values`` ``(B, H, W)`` at ``levels`` ``(L,)`` (or ``(B, L)``):
    ``w = sigmoid((t - v)/τ)``. Returns ``(S, g)``: the normalised periodograms ``(B, L, H, W)``
    and the dot fractions ``g`` ``(B, L)``. ``S = |FFT2(w - g)|² / Σ (w - g)²``: for a hard slice the
    denominator is ``N g (1 - g)`` (the benchmark's normalisation, white noise = 1); for a soft one it
    is the slice's own power, so ``Σ_f S = N`` always and the loss cannot be lowered by blurring the
    values towards a threshold (a grey slice has no spectrum at all), only by moving power out of the
    low frequencies."""
    bsz, h, w = values.shape
    t = torch.as_tensor(levels, dtype=values.dtype, device=values.device)
    if t.dim() == 1:
        t = t[None].expand(bsz, -1)
    wts = torch.sigmoid((t[:, :, None, None] - values[:, None]) / tau)
    g = wts.mean((-1, -2))
    centred = wts - g[..., None, None]
    spec = torch.fft.fft2(centred)
    power = (centred * centred).sum((-1, -2)).clamp(min=1e-12)  # = N g (1 - g) for a hard slice
    S = (spec.real ** 2 + spec.imag ** 2) / power[..., None, None]
    return S, g


def slice_levels(count, rng, extremes=0.5):
    """``count`` threshold levels in (0, 1), stratified, a fraction ``extremes`` of them in the
    shadows and highlights (t ≤ 1/8 or ≥ 7/8; half each), the rest in between."""
    ne = int(round(count * extremes))
    nl = ne // 2
    nh = ne - nl
    nm = count - ne
    lo = (np.arange(nl) + rng.random(nl)) / max(nl, 1) * (1 / 8 - 1 / 128) + 1 / 128
    hi = 1.0 - ((np.arange(nh) + rng.random(nh)) / max(nh, 1) * (1 / 8 - 1 / 128) + 1 / 128)
    mid = 1 / 8 + (np.arange(nm) + rng.random(nm)) / max(nm, 1) * 0.75
    return np.concatenate([lo, mid, hi])


def leakage_loss(values, levels, tau, band=0.5, target="step", cut=0.6, shape_weight=0.1):
    """Blue-noise loss of the soft threshold slices of ``values`` ``(B, H, W)`` at ``levels``.

    Per slice (dot fraction ``g``, minority density ``m = min(g, 1 - g)``, normalised frequency
    ``ν = |f| / sqrt(m)`` with ``f`` in cycles per pixel):

    * *leakage*: mean of ``S`` over ``0 < ν ≤ band`` — at ``band = 0.5`` this is the benchmark's
      low-frequency band ``0 < |f| ≤ sqrt(m)/2``;
    * *shape* (weight ``shape_weight``): mean of ``|S_radial - T(ν)|`` over all rings, ``T`` the
      ``target`` curve (``"step"``: 0 below ``cut``, 1 above; other names from
      :func:`.losses.resolve_target`, read at ``ν``), which keeps the rest of the spectrum flat
      (no peaks, no lattice).

    Returns the mean over slices and batch."""
    S, g = slice_spectra(values, levels, tau)
    bsz, nl, h, w = S.shape
    fr = torch.as_tensor(radial_index((h, w)), dtype=values.dtype, device=values.device)
    m = torch.minimum(g, 1 - g).clamp(min=1.0 / (h * w))  # (B, L)
    nu = fr[None, None] / torch.sqrt(m)[..., None, None]  # (B, L, H, W)
    inband = ((nu <= band) & (fr[None, None] > 0)).to(S.dtype)
    leak = (S * inband).sum((-1, -2)) / inband.sum((-1, -2)).clamp(min=1)
    if not shape_weight:
        return leak.mean()
    ring = torch.as_tensor(np.floor(radial_index((h, w)) * min(h, w) + 0.5).astype(np.int64), device=values.device)
    nring = int(ring.max()) + 1
    onehot = torch.nn.functional.one_hot(ring.reshape(-1), nring).to(S.dtype)  # (HW, R)
    counts = onehot.sum(0).clamp(min=1)
    radial = (S.reshape(bsz, nl, -1) @ onehot) / counts  # (B, L, R)
    fring = torch.arange(nring, dtype=values.dtype, device=values.device) / min(h, w)
    nur = fring[None, None] / torch.sqrt(m)[..., None]
    if target == "step":
        T = (nur >= cut).to(S.dtype)
    else:
        from ..core.losses import resolve_target

        tgt = resolve_target(target, 2, 1024)
        T = torch.as_tensor(tgt.curve(nur.detach().cpu().numpy()), dtype=S.dtype, device=S.device)
    use = (fring > 0) & (fring <= 0.5)
    shape = (radial - T)[..., use].abs().mean(-1)
    return leak.mean() + shape_weight * shape.mean()


def lowpass_loss(values, levels, tau, sigmas=(1.0, 3.0), count=4):
    """Smooth-discrepancy analogue for threshold slices: the mean over slices of
    ``Σ_f ω(f) S(f) / Σ_f ω(f)`` with ``ω(f) = mean_σ exp(-4π² σ² |f|²)`` over ``count`` widths
    log-spaced in ``sigmas`` (pixels): the power of a slice that survives a Gaussian blur (what a
    viewer — and the benchmark's blurred PSNR — sees), relative to white noise (= 1). It weights the
    lowest frequencies, which the band mean of :func:`leakage_loss` barely sees."""
    S, g = slice_spectra(values, levels, tau)
    h, w = S.shape[-2:]
    f2 = radial_index((h, w)) ** 2
    wts = np.mean([np.exp(-4 * math.pi ** 2 * s * s * f2) for s in np.geomspace(sigmas[0], sigmas[1], count)], 0)
    wts[0, 0] = 0.0
    wt = torch.as_tensor(wts / wts.sum(), dtype=S.dtype, device=S.device)
    return (S * wt).sum((-1, -2)).mean()


def quantile_levels(values, levels):
    """The ``levels``-quantiles ``(B, L)`` of each image's values (differentiable)."""
    bsz = values.shape[0]
    flat = torch.sort(values.reshape(bsz, -1), dim=1).values
    n = flat.shape[1]
    pos = torch.as_tensor(levels, dtype=values.dtype, device=values.device) * n - 0.5
    lo = pos.floor().clamp(0, n - 2).long()
    frac = (pos - lo).clamp(0, 1)
    return flat[:, lo] * (1 - frac) + flat[:, lo + 1] * frac


def threshold_loss(values, levels, tau, **kw):
    """:func:`leakage_loss` at quantile thresholds: level ``t`` becomes the ``t``-quantile of each
    image's values, so every slice has dot fraction ``t`` whatever the value histogram (as in the
    rank-normalised mask); ``τ`` stays in value units (the softness of a slice)."""
    return leakage_loss(values, quantile_levels(values, levels), tau, **kw)


register_slice_losses(slice_levels=slice_levels, threshold_loss=threshold_loss, lowpass_loss=lowpass_loss,
                      quantile_levels=quantile_levels)
