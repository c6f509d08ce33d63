"""The viewer's error of a dither mask in closed form, and masks matched to a blur.

Let ``m`` be a mask whose values are a permutation of ``(r + 1/2)/N`` on the ``H×W`` torus, ``g`` a
blur (:mod:`.blur`) and ``b_t = [m < t]`` its halftone of the flat grey ``t``. Over the ``N`` grey
levels ``t = k/N``, ``k = 1..N``, the mean squared error per pixel of the blurred halftone is

    E(m) = (C_N − ½ Σ_{i,j} A(i − j) |m_i − m_j|) / N,    A = g ⋆ g (periodised on the torus),

with ``C_N = (N + 1)/2 − (N + 1)(2N + 1)/(6N)`` independent of ``m`` (:func:`viewer_error`; the
tests check it against the brute-force level average, :func:`viewer_error_brute`). Proof sketch:
``‖g ∗ b − t‖² = bᵀAb − k²/N`` for ``k`` dots, a pair ``(i, j)`` is on together for
``N − max(r_i, r_j)`` levels, and ``max(a, b) = (a + b)/2 + |a − b|/2``.

So the loss is local (``A`` has the blur's support doubled), the swap of two values changes it by
an O(support) sum (:func:`swap_delta`), and it scores any mask for any blur without an image.
``10 log10(1/E)`` is the flat-grey PSNR (dB) of the blurred halftones (:func:`viewer_psnr`).

:func:`matched_mask` picks, among void-and-cluster masks with Gaussian energy kernels of
``sigma`` in a grid and one with the energy kernel ``A`` itself, the one whose halftone of a
synthetic smooth field (seeded white noise low-passed by a Gaussian of 6 px, :func:`probe_field`)
is closest to the field under the blur, on probe masks of at most 128² over four seeds; flat greys
alone prefer a slightly wider kernel than images with gradients do (σ 1.75 against 1.5 under a
Gaussian blur of 1.5: +0.17 dB on flat greys, −0.10 dB on photos). The probe scores of
neighbouring sigmas differ by less than their seed noise near the best, so the sigma is the peak
of a parabola fitted to the scores within ±0.25 px of the best (:func:`score_peak`), not the best
score itself. It makes the chosen mask at the requested size and improves it by greedy swaps on
``E`` (:func:`refine_swaps`).
"""
import numba
import numpy as np

from ..errors import InputError
from .blur import fold_kernel, parse_blur
from .vac import gaussian_kernel, torus_window, void_and_cluster

__all__ = ["autocorrelation", "viewer_window", "viewer_error", "viewer_error_brute", "viewer_psnr", "swap_delta",
           "refine_swaps", "probe_field", "probe_psnr", "score_peak", "matched_mask", "MATCH_SIGMAS", "PROBE_SEEDS"]

MATCH_SIGMAS = tuple(round(0.5 + 0.25 * k, 2) for k in range(11))  #: matched_mask's coarse sigma grid, 0.5..3.0 px
PROBE_SEEDS = (0, 1, 2, 3)  #: the seeds of matched_mask's probe masks


def autocorrelation(kernel):
    """``A = g ⋆ g`` of a 2-D kernel ``g`` (odd sides ``(a, b)``): ``(2a - 1, 2b - 1)``, centred
    (kernels wider than 31 taps by FFT, clipped at 0)."""
    g = np.asarray(kernel, dtype=np.float64)
    a, b = g.shape
    if max(g.shape) > 31:
        size = (2 * a - 1, 2 * b - 1)
        full = np.fft.irfft2(np.abs(np.fft.rfft2(g, size)) ** 2, size)  # circular, no wrap at this size
        return np.maximum(np.roll(full, (a - 1, b - 1), (0, 1)), 0.0)
    out = np.empty((2 * a - 1, 2 * b - 1))
    for dy in range(-(a - 1), a):
        for dx in range(-(b - 1), b):
            ys, xs = slice(max(0, -dy), min(a, a - dy)), slice(max(0, -dx), min(b, b - dx))
            yt, xt = slice(max(0, dy), min(a, a + dy)), slice(max(0, dx), min(b, b + dx))
            out[dy + a - 1, dx + b - 1] = np.sum(g[ys, xs] * g[yt, xt])
    return out


def viewer_window(blur, shape):
    """``(oy, ox, a)``: the torus offsets of ``A = g ⋆ g`` for blur ``blur`` on an ``(H, W)`` torus
    (periodic images summed), zero weights dropped (:func:`e2e_apps.halftoning.vac.torus_window`)."""
    return torus_window(autocorrelation(parse_blur(blur)), shape)


@numba.njit(cache=True)
def _pair_sum(m, oy, ox, a):  # pragma: no cover (compiled)
    """``Σ_i Σ_k a_k |m_i − m_{i + o_k}|`` on the torus (ordered pairs)."""
    h, w = m.shape
    total = 0.0
    for y in range(h):
        for x in range(w):
            v = m[y, x]
            for k in range(oy.size):
                total += a[k] * abs(v - m[(y + oy[k]) % h, (x + ox[k]) % w])
    return total


def _levels(mask):
    m = np.asarray(mask, dtype=np.float64)
    n = m.size
    if m.ndim != 2 or not np.allclose(np.sort(m.ravel()), (np.arange(n) + 0.5) / n, rtol=0, atol=1e-9):
        raise InputError("the viewer's error needs a 2-D mask of exact uniform levels (rank + 1/2)/N; "
                         "use rank_normalise(mask)")
    return np.ascontiguousarray(m)


def viewer_error(mask, blur="gaussian:1.5"):
    """``E(m)``: the mean over the ``N`` flat greys of the per-pixel squared error of the blurred
    halftone, in closed form (module docstring). ``mask`` holds exact uniform levels."""
    m = _levels(mask)
    n = m.size
    oy, ox, a = viewer_window(blur, m.shape)
    c = (n + 1) / 2 - (n + 1) * (2 * n + 1) / (6 * n)
    return float((c - 0.5 * _pair_sum(m, oy, ox, a)) / n)


def viewer_error_brute(mask, blur="gaussian:1.5"):
    """``E(m)`` by brute force: every level ``t = k/N`` halftoned, blurred on the torus (FFT) and
    compared with ``t``; O(N² log N), for tests on small masks."""
    m = _levels(mask)
    h, w = m.shape
    n = m.size
    g = parse_blur(blur)
    full = np.zeros((h, w))
    cy, cx = g.shape[0] // 2, g.shape[1] // 2
    for i in range(g.shape[0]):
        for j in range(g.shape[1]):
            full[(i - cy) % h, (j - cx) % w] += g[i, j]
    gf = np.fft.rfft2(full)
    total = 0.0
    for k in range(1, n + 1):
        t = k / n
        b = (m < t).astype(np.float64)
        blurred = np.fft.irfft2(np.fft.rfft2(b) * gf, s=(h, w))
        total += float(((blurred - t) ** 2).sum())
    return total / (n * n)


def viewer_psnr(mask, blur="gaussian:1.5"):
    """``10 log10(1 / E(m))`` in dB: the flat-grey PSNR of the blurred halftones."""
    return float(10 * np.log10(1.0 / viewer_error(mask, blur)))


@numba.njit(cache=True)
def _swap_delta(m, i, j, oy, ox, a):  # pragma: no cover (compiled)
    h, w = m.shape
    yi, xi, yj, xj = i // w, i % w, j // w, j % w
    vi, vj = m[yi, xi], m[yj, xj]
    d = 0.0
    for k in range(oy.size):
        y, x = (yi + oy[k]) % h, (xi + ox[k]) % w
        q = y * w + x
        if q != j and q != i:
            u = m[y, x]
            d += a[k] * (abs(vj - u) - abs(vi - u))
        y, x = (yj + oy[k]) % h, (xj + ox[k]) % w
        q = y * w + x
        if q != i and q != j:
            u = m[y, x]
            d += a[k] * (abs(vi - u) - abs(vj - u))
    return 2.0 * d


def swap_delta(mask, i, j, blur="gaussian:1.5"):
    """The change of ``Σ_{i,j} A(i − j)|m_i − m_j|`` (ordered pairs) when the values of flat pixels
    ``i`` and ``j`` swap; ``E`` changes by ``−delta / (2N)``. O(support of A)."""
    m = np.ascontiguousarray(mask, dtype=np.float64)
    oy, ox, a = viewer_window(blur, m.shape)
    return float(_swap_delta(m, int(i), int(j), oy, ox, a))


@numba.njit(cache=True)
def _refine(m, oy, ox, a, sweeps, seed, near):  # pragma: no cover (compiled)
    """Greedy swaps: every pixel, in a random order per sweep, tries a swap with a random offset of
    ``A``'s window whose value is within ``near`` of its own, kept if it raises the pair sum."""
    np.random.seed(seed)
    h, w = m.shape
    n = h * w
    kept = 0
    for _ in range(sweeps):
        order = np.random.permutation(n)
        for s in range(n):
            i = order[s]
            k = np.random.randint(oy.size)
            yi, xi = i // w, i % w
            j = ((yi + oy[k]) % h) * w + (xi + ox[k]) % w
            if j == i or abs(m[yi, xi] - m[j // w, j % w]) > near:
                continue
            if _swap_delta(m, i, j, oy, ox, a) > 1e-15:
                yj, xj = j // w, j % w
                m[yi, xi], m[yj, xj] = m[yj, xj], m[yi, xi]
                kept += 1
    return kept


def refine_swaps(mask, blur="gaussian:1.5", sweeps=8, seed=0, near=0.25):
    """Greedy swap descent of ``E`` for ``blur``: ``sweeps`` passes over the pixels; each tries one
    swap with a random neighbour in ``A``'s support whose value differs by at most ``near`` and
    keeps it if ``E`` falls. Returns ``(mask, swaps kept)``; the levels stay exact."""
    m = _levels(mask).copy()
    oy, ox, a = viewer_window(blur, m.shape)
    kept = _refine(m, oy, ox, a, int(sweeps), int(seed), float(near))
    return m, int(kept)


def _probe_shape(hw):
    return (min(hw[0], 128), min(hw[1], 128))


def probe_field(size=256, smooth=6.0, seed=12345):
    """The synthetic image :func:`matched_mask` scores candidates on: white noise low-passed by a
    toroidal Gaussian of ``smooth`` px, stretched to [0, 1]; float64 ``(size, size)``."""
    from scipy.ndimage import gaussian_filter

    f = gaussian_filter(np.random.default_rng(seed).random((size, size)), smooth, mode="wrap")
    return (f - f.min()) / (f.max() - f.min())


def probe_psnr(mask, blur, field=None):
    """PSNR (dB) between ``field`` (default :func:`probe_field`) and its halftone by ``mask``
    (tiled; on where the field exceeds the mask), both blurred on the torus with ``blur``."""
    from .blur import apply_blur

    f = probe_field() if field is None else field
    reps = (-(-f.shape[0] // mask.shape[0]), -(-f.shape[1] // mask.shape[1]))
    b = (f > np.tile(mask, reps)[: f.shape[0], : f.shape[1]]).astype(np.float64)
    mse = float(np.mean((apply_blur(b, blur, mode="wrap") - apply_blur(f, blur, mode="wrap")) ** 2))
    return float(10 * np.log10(1.0 / mse))


def score_peak(scores, span=0.25):
    """The sigma (px) at the peak of the least-squares parabola through the ``{sigma: score}`` points
    within ``span`` px of the best one, clipped to those points and rounded to 0.01 px; the best
    sigma itself where fewer than 3 points are that close or the parabola is not concave."""
    best = max(scores, key=scores.get)
    pts = sorted(s for s in scores if abs(s - best) <= span + 1e-9)
    if len(pts) < 3:
        return float(best)
    x = np.array(pts, dtype=np.float64) - best
    c2, c1, _ = np.polyfit(x, [scores[s] for s in pts], 2)
    if not c2 < 0:
        return float(best)
    return round(float(np.clip(best - c1 / (2 * c2), pts[0], pts[-1])), 2)


def matched_mask(size, blur, seed=0, sigmas=MATCH_SIGMAS, sweeps=8, return_info=False):
    """A dither mask matched to ``blur`` (spec or kernel, :func:`.blur.parse_blur`): the
    void-and-cluster energy kernel of best :func:`probe_psnr` (module docstring) among ``A = g ⋆ g``
    and Gaussians of ``sigmas`` px (the best refined by ±0.1, then ±0.05 px; the sigma used is
    :func:`score_peak` of the Gaussians' scores), chosen on probe masks of at most 128² (seeds
    :data:`PROBE_SEEDS`), made at ``size`` for ``seed`` and refined by ``sweeps`` greedy swap sweeps.
    Deterministic per seed.

    Returns float64 ``(H, W)`` exact uniform levels (with ``return_info``: also a dict of the
    candidates' probe PSNRs (dB), the choice and the viewer's error before and after the swaps)."""
    from .levels import _check_seed, parse_size

    hw = parse_size(size)
    seed = _check_seed(seed)
    g = fold_kernel(parse_blur(blur), hw)  # a blur wider than the mask wraps around it
    a_kernel = autocorrelation(g)
    probe = _probe_shape(hw)
    field = probe_field()
    scores, gauss = {}, {}

    def score(k):  # higher is better
        return float(np.mean([probe_psnr(void_and_cluster(probe, seed=s, kernel=k), g, field) for s in PROBE_SEEDS]))

    scores["autocorrelation"] = score(a_kernel / a_kernel.max())
    for s in sigmas:
        gauss[float(s)] = score(gaussian_kernel(s))
    for step in (0.1, 0.05):  # refine the best sigma: +-0.1 px, then +-0.05 px
        centre = max(gauss, key=gauss.get)
        for s in (round(centre - step, 2), round(centre + step, 2)):
            if s >= 0.3 and s not in gauss:
                gauss[s] = score(gaussian_kernel(s))
    scores.update({f"gaussian:{s:g}": v for s, v in gauss.items()})
    if scores["autocorrelation"] > max(gauss.values()):
        best, kernel = "autocorrelation", a_kernel / a_kernel.max()
    else:
        sigma = score_peak(gauss)
        best, kernel = f"gaussian:{sigma:g}", gaussian_kernel(sigma)
    m = void_and_cluster(hw, seed=seed, kernel=kernel)
    before = viewer_error(m, g)
    if sweeps:
        m, kept = refine_swaps(m, g, sweeps=sweeps, seed=seed)
    else:
        kept = 0
    if not return_info:
        return m
    return m, {"probe_psnr_db": scores, "kernel": best, "error_vac": before, "error": viewer_error(m, g),
               "swaps_kept": kept}
