"""Quality measures for dither masks and halftones (used by ``scripts/bench/bench_halftone.py`` and tests).

Mask measures work on the threshold slices ``B_t = (rank_normalise(mask) < t)`` at the 63 levels
``t = k/64``. For a slice with dot fraction ``g`` the normalised periodogram is

    P(f) = |FFT(B - g)|^2 / (N g (1 - g)),        f in cycles/pixel (Nyquist = 0.5),

whose expectation is 1 at every ``f != 0`` for white noise (Bernoulli pixels).

- *low-frequency leakage* of a level: mean of ``P`` over ``0 < |f| <= sqrt(min(g, 1-g)) / 2`` (the
  band below the blue-noise principal frequency); white noise = 1, ideal blue noise = 0.
- *spectral peak* of a level: ``max_f P / (ln(N/2) + 0.5772)``, the largest periodogram value
  relative to the expected maximum of ``N/2`` independent exponential values (white noise ≈ 1).
  The mask's figure is the mean over levels (``peak``); ``peak_worst`` is the worst level. At 64²,
  a tiled Bayer 8×8 mask scores 196 and void-and-cluster about 2.
- *anisotropy* of a level: the periodogram's variance within rings of width ``1/min(H, W)``
  relative to the squared ring mean, pooled over rings with at least 8 frequencies (white noise
  ≈ 1); the mask's figure is the mean over levels. Benchmarks report it relative to a white-noise
  mask of the same size.
- *histogram*: whether the values are exactly the uniform levels ``(rank + 0.5)/N``
  (``exact_uniform``), the number of distinct values, and the largest deviation of a 64-bin
  histogram from flat, relative to ``N/64``.

Halftone measures: PSNR and SSIM between the Gaussian-blurred (σ = 1.5 px) halftone and the blurred
image (SSIM as Wang et al. 2004 define it: an 11×11 Gaussian window of σ = 1.5 px and population
statistics; scikit-image's default, a 7×7 uniform window, scores halftones about 0.016 lower),
and the tone-ramp drift (RMSE of the column means of the blurred halftone of a horizontal ramp
against those of the blurred ramp).
"""
import numpy as np

from ..errors import InputError
from .levels import rank_normalise

__all__ = ["LEVELS", "slice_periodogram", "mask_metrics", "blurred_psnr_ssim", "blurred_psnr",
           "ramp_drift", "benchmark_images"]

LEVELS = tuple(k / 64 for k in range(1, 64))
EULER_GAMMA = 0.5772156649015329


def _freqs(shape):
    h, w = shape
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.fftfreq(w)[None, :]
    return np.sqrt(fy * fy + fx * fx)


def slice_periodogram(mask, t):
    """``(P, g)``: the normalised periodogram of the slice ``mask < t`` and its dot fraction ``g``
    (``mask`` should already hold uniform levels)."""
    b = (np.asarray(mask) < t).astype(np.float64)
    g = float(b.mean())
    n = b.size
    if g <= 0 or g >= 1:
        return np.zeros(b.shape), g
    p = np.abs(np.fft.fft2(b - g)) ** 2 / (n * g * (1 - g))
    return p, g


def _ring_index(shape):
    h, w = shape
    fr = _freqs(shape)
    width = 1.0 / min(h, w)
    idx = np.floor(fr / width + 0.5).astype(np.int64)  # ring k holds |f| in [(k-1/2) w, (k+1/2) w)
    idx[fr > 0.5] = -1
    idx[0, 0] = -1
    return idx


def mask_metrics(mask, levels=LEVELS):
    """All mask measures of the module docstring, as a dict of floats (plus ``leakage_per_level``)."""
    raw = np.asarray(mask, dtype=np.float64)
    if raw.ndim != 2 or raw.size < 4:
        raise InputError(f"mask must be a 2-D array with at least 4 values, got shape {raw.shape}")
    m = rank_normalise(raw)
    n = m.size
    fr = _freqs(m.shape)
    rings = _ring_index(m.shape)
    ok = rings >= 0
    ring_ids = rings[ok]
    counts = np.bincount(ring_ids)
    good = counts >= 8
    peak_norm = np.log(n / 2) + EULER_GAMMA
    leak, peaks, aniso = [], [], []
    for t in levels:
        p, g = slice_periodogram(m, t)
        band = (fr > 0) & (fr <= np.sqrt(min(g, 1 - g)) / 2)
        leak.append(float(p[band].mean()) if band.any() else float("nan"))
        q = p.copy()
        q[0, 0] = 0
        peaks.append(float(q.max() / peak_norm))
        vals = p[ok]
        s1 = np.bincount(ring_ids, weights=vals)
        s2 = np.bincount(ring_ids, weights=vals * vals)
        mean = s1[good] / counts[good]
        var = s2[good] / counts[good] - mean ** 2
        denom = float((counts[good] * mean ** 2).sum())
        aniso.append(float((counts[good] * var).sum() / denom) if denom > 0 else float("nan"))
    levels = np.asarray(levels)
    leak = np.asarray(leak)
    extremes = (levels <= 1 / 8 + 1e-12) | (levels >= 7 / 8 - 1e-12)
    mid = int(np.argmin(np.abs(levels - 0.5)))
    flat = np.sort(raw.ravel())
    exact = bool(np.allclose(flat, (np.arange(n) + 0.5) / n, rtol=0, atol=1e-9))
    hist = np.histogram(raw, bins=64, range=(0, 1))[0]
    return {
        "size": [int(m.shape[0]), int(m.shape[1])],
        "leakage_mean": float(np.nanmean(leak)),
        "leakage_extremes": float(np.nanmean(leak[extremes])),
        "leakage_worst": float(np.nanmax(leak)),
        "leakage_mid": float(leak[mid]),
        "peak": float(np.mean(peaks)),
        "peak_worst": float(np.max(peaks)),
        "anisotropy": float(np.nanmean(aniso)),
        "exact_uniform": exact,
        "distinct_values": int(np.unique(raw).size),
        "hist64_deviation": float(np.abs(hist - n / 64).max() / (n / 64)),
        "leakage_per_level": [float(v) for v in leak],
    }


def _blur(a, sigma):
    from scipy.ndimage import gaussian_filter

    return gaussian_filter(np.asarray(a, dtype=np.float64), sigma, mode="reflect")


def blurred_psnr_ssim(halftone, image, sigma=1.5):
    """PSNR (dB) and SSIM (Wang et al. 2004: Gaussian window σ = 1.5 px, population statistics)
    between the Gaussian-blurred halftone and the blurred image (grey, [0, 1])."""
    from skimage.metrics import structural_similarity

    a, b = _blur(halftone, sigma), _blur(image, sigma)
    mse = float(np.mean((a - b) ** 2))
    psnr = float("inf") if mse == 0 else 10 * np.log10(1.0 / mse)
    ssim = float(structural_similarity(a, b, data_range=1.0, gaussian_weights=True, sigma=1.5,
                                       use_sample_covariance=False))
    return psnr, ssim


def blurred_psnr(halftone, image, blur="gaussian:1.5"):
    """PSNR (dB) between the halftone and the image, both blurred with ``blur`` (a spec or kernel,
    :func:`e2e_apps.halftoning.blur.parse_blur`; reflecting borders)."""
    from .blur import apply_blur

    mse = float(np.mean((apply_blur(halftone, blur) - apply_blur(image, blur)) ** 2))
    return float("inf") if mse == 0 else float(10 * np.log10(1.0 / mse))


def ramp_drift(dither, width=1024, height=128, sigma=1.5):
    """RMSE between the column means of the blurred halftone of a horizontal ramp 0..1 and those of
    the blurred ramp. ``dither``: a function image -> halftone (values taken as linear)."""
    ramp = np.tile(((np.arange(width) + 0.5) / width).astype(np.float32), (height, 1))
    out = dither(ramp)
    a = _blur(out, sigma).mean(axis=0)
    b = _blur(ramp, sigma).mean(axis=0)
    return float(np.sqrt(np.mean((a - b) ** 2)))


def benchmark_images(names, dtype=np.float32):
    """scikit-image's bundled images by name (e.g. ``camera``, ``astronaut``), as grey in ``[0, 1]``
    (RGB through ``rgb2gray``, 8-bit grey divided by 255): ``{name: (H, W) array}``."""
    from skimage import data
    from skimage.color import rgb2gray

    out = {}
    for name in names:
        a = getattr(data, name)()
        a = rgb2gray(a) if a.ndim == 3 else a / 255.0
        out[name] = np.clip(a, 0, 1).astype(dtype)
    return out
