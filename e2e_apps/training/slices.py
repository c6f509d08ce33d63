"""Soft threshold-slice losses of gridded value images ``(B, H, W)`` (a dither mask): what the
``threshold(grid(s, xy))`` operator of sample programs trains against (:mod:`.program`).

:func:`slice_spectra` turns values into soft slices and their normalised periodograms;
:func:`leakage_loss` / :func:`threshold_loss` are the blue-noise loss of the slices (at fixed or at
quantile thresholds), :func:`lowpass_loss` their smooth-discrepancy analogue.
"""
import math

import numpy as np
import torch

from .losses import resolve_target

__all__ = ["radial_index", "slice_spectra", "slice_levels", "leakage_loss", "lowpass_loss", "quantile_levels",
           "threshold_loss"]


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
