"""Measuring point patterns: spectra, anisotropy, PCF, spacing, discrepancy, integration error, plots.

Numpy in, numpy out. Every function takes one pattern ``(N, D)`` or ``R`` realisations of it
``(R, N, D)`` (spectral quantities are then averaged over the realisations, as is usual for
periodograms), with coordinates in ``[0, 1)^D`` on the torus. The periodogram and the PCF are
the core's (:mod:`e2e_apps.core.losses`), evaluated in float64 without gradients, so what is
measured here is exactly what the training losses see.

Frequencies ``f`` are integer radial frequencies on the unit torus (shell ``|k|`` in
``[f - 1/2, f + 1/2)``); divide by ``N^(1/D)`` for the normalised frequency used in the literature.
``P = 1`` for white noise. Radii of the PCF are in mean spacings ``h = N^(-1/D)``.

Examples
--------
>>> import numpy as np
>>> from e2e_apps import analysis
>>> x = np.random.default_rng(0).random((10, 256, 2))      # 10 white-noise realisations
>>> f, P = analysis.radial_spectrum(x)
>>> bool(abs(P.mean() - 1) < 0.1)
True
"""
import hashlib
import itertools
import json
import math
from pathlib import Path

import numpy as np
import torch
from scipy.spatial import cKDTree

from .core import losses
from .io.outputs import atomic_write
from .errors import InputError, check_count

#: Bytes the periodogram may use at once; realisations are processed in chunks that fit it.
MEMORY_BUDGET = 2 << 30

#: The PCF of patterns with more points is estimated on an independent random thinning to this
#: many points (independent thinning leaves ``g(r)`` unchanged, in absolute distance).
PCF_MAX_POINTS = 16384

#: ``report`` skips the O(N²) L2-star discrepancy above this point count.
L2_STAR_MAX_POINTS = 16384

CENTRE_DENSITY = losses.CENTRE_DENSITY

GAUSSIAN_WIDTHS = (0.05, 0.25)  # σ range (log-uniform) of the Gaussian integrands


# ----------------------------------------------------------------------------- validation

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
        raise InputError(f"{name} needs at least {min_n} points per pattern, got shape {np.shape(points)} (e.g. (1024, 2))")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} contain NaN or Inf; pass finite coordinates in [0, 1)")
    lo, hi = arr.min(), arr.max()
    if lo < 0.0 or hi >= 1.0:
        raise InputError(f"{name} must lie in [0, 1) (the unit torus), got values in [{lo:g}, {hi:g}]; "
                         f"rescale them, or wrap periodic data with np.mod(points, 1.0)")
    return arr, single


def _check_fmax(fmax, n, dim):
    if fmax is None:
        return losses.default_fmax(n, dim)
    return check_count("fmax", fmax, example=losses.default_fmax(n, dim))


def _power_bytes(n, dim, fmax):
    """Rough peak bytes of :func:`losses.power` for one pattern (measured: ~22 B per matrix entry in 2D, ~16 B above)."""
    if dim == 2:
        return 24 * n * (3 * fmax + 2)
    return 20 * n * len(losses.frequencies(dim, fmax)[0])


def _fits(n, dim, fmax):
    return _power_bytes(n, dim, fmax) <= MEMORY_BUDGET


def _auto_fmax(n, dim, fmax):
    """The largest ``fmax <= fmax`` whose periodogram of one pattern fits :data:`MEMORY_BUDGET`."""
    while fmax > 4 and not _fits(n, dim, fmax):
        fmax = int(fmax * 0.9)
    return fmax


_POWER_CACHE = {}  # (shape, fmax, digest) -> mean power; the last few, so report/plots reuse them


def _mean_power(arr, fmax):
    """Batch-averaged periodogram ``(M,)`` at :func:`losses.frequencies` ``(dim, fmax)``,
    computed in chunks of realisations that fit :data:`MEMORY_BUDGET`. The last few results are
    cached by content, so :func:`report` and :func:`plot_sheet` compute each spectrum once."""
    r, n, dim = arr.shape
    key = (arr.shape, int(fmax), hashlib.sha1(np.ascontiguousarray(arr).view(np.uint8)).hexdigest())
    if key in _POWER_CACHE:
        return _POWER_CACHE[key].copy()
    per = _power_bytes(n, dim, fmax)
    if per > MEMORY_BUDGET:
        best = _auto_fmax(n, dim, fmax)
        raise InputError(f"fmax={fmax} needs about {per / 2**30:.1f} GiB for N={n} points in {dim}D; "
                         f"use fmax <= {best} (e.g. fmax={best})")
    chunk = max(1, int(MEMORY_BUDGET // per))
    total = 0.0
    with torch.no_grad():
        for s in range(0, r, chunk):
            x = torch.as_tensor(arr[s:s + chunk], dtype=torch.float64)
            total = total + losses.power(x, fmax).sum(0)
    P = (total / r).numpy()
    while len(_POWER_CACHE) >= 4:
        _POWER_CACHE.pop(next(iter(_POWER_CACHE)))
    _POWER_CACHE[key] = P
    return P.copy()


# ----------------------------------------------------------------------------- spectra

def radial_spectrum(points, fmax=None):
    """Radially averaged periodogram.

    Parameters
    ----------
    points : array ``(N, D)`` or ``(R, N, D)`` in ``[0, 1)``
        One pattern or ``R`` realisations (the periodogram is averaged over them).
    fmax : int, optional
        Highest radial frequency; default ``2 N^(1/D)`` (:func:`losses.default_fmax`).

    Returns
    -------
    f : ndarray int ``(fmax,)``
        Integer radial frequencies ``1..fmax`` (cycles per unit torus).
    P : ndarray float64 ``(fmax,)``
        Mean of ``|Σ_j exp(-2πi k·x_j)|² / N`` over the ``k`` in shell ``f`` (white noise: 1).
        Above 2D each shell is sampled along 48 directions, as in the training loss.
    """
    arr, _ = _check_points(points)
    _, n, dim = arr.shape
    fmax = _check_fmax(fmax, n, dim)
    P = _mean_power(arr, fmax)
    with torch.no_grad():
        radial = losses.radial_mean(torch.as_tensor(P[None]), dim, fmax)[0].numpy()
    return np.arange(1, fmax + 1), radial


def spectrum_2d(points, fmax=None):
    """Batch-averaged 2D periodogram as an image, DC at the centre (for plots).

    Parameters
    ----------
    points : array ``(N, 2)`` or ``(R, N, 2)`` in ``[0, 1)``
    fmax : int, optional
        Half-width of the image in integer frequencies; default ``2 sqrt(N)``.

    Returns
    -------
    ndarray float64 ``(2 fmax + 1, 2 fmax + 1)``
        ``S[ky + fmax, kx + fmax] = P(kx, ky)`` (row index is ``ky``: show with ``origin="lower"``).
        The DC term (centre) is set to 0. The image is symmetric, ``P(-k) = P(k)``.
    """
    arr, _ = _check_points(points)
    _, n, dim = arr.shape
    if dim != 2:
        raise InputError(f"spectrum_2d needs 2D points, got D={dim}; pass a 2D projection, e.g. points[..., :2]")
    fmax = _check_fmax(fmax, n, dim)
    full = int(math.ceil(fmax * math.sqrt(2.0))) + 1  # every k of the square lies in a shell <= full
    P = _mean_power(arr, full)
    K, _ = losses.frequencies(2, full)
    keep = (np.abs(K[:, 0]) <= fmax) & (np.abs(K[:, 1]) <= fmax)
    kx, ky, p = K[keep, 0], K[keep, 1], P[keep]
    image = np.zeros((2 * fmax + 1, 2 * fmax + 1))
    image[ky + fmax, kx + fmax] = p
    image[-ky + fmax, -kx + fmax] = p
    return image


def anisotropy_db(points, fmax=None, band=(0.5, 2.0)):
    """Anisotropy of the batch-averaged periodogram per radial shell, in dB.

    ``A(f) = 10 log10(var(P) / mean(P)²)`` over the frequencies of shell ``f``. With ``M``
    realisations, an isotropic pattern (white noise included) gives about ``-10 log10(M)`` dB,
    because the periodogram averaged over ``M`` sets fluctuates with relative variance ``1/M``.

    Parameters
    ----------
    points : array ``(N, D)`` or ``(R, N, D)`` in ``[0, 1)``
    fmax : int, optional
        Highest shell; default ``2 N^(1/D)``.
    band : (float, float)
        Shells averaged into ``mean_db``, in units of ``N^(1/D)`` (default 0.5–2, the issue's
        "0.5–2 sqrt(N)" in 2D).

    Returns
    -------
    f : ndarray int ``(fmax,)``
        Shells ``1..fmax``.
    A_db : ndarray float64 ``(fmax,)``
        Anisotropy per shell in dB (NaN for shells with fewer than two frequencies).
    mean_db : float
        ``10 log10`` of the mean of ``var/mean²`` over the shells in ``band`` — the dB value of
        :func:`e2e_apps.core.losses.anisotropy` (the training loss).
    """
    arr, _ = _check_points(points)
    _, n, dim = arr.shape
    fmax = _check_fmax(fmax, n, dim)
    try:
        lo, hi = (float(b) for b in band)
    except (TypeError, ValueError):
        raise InputError(f"band must be two numbers (low, high) in units of N^(1/D), got {band!r} (e.g. band=(0.5, 2.0))") from None
    if not (0 <= lo < hi):
        raise InputError(f"band must satisfy 0 <= low < high, got {band!r} (e.g. band=(0.5, 2.0))")
    P = _mean_power(arr, fmax)
    _, shell = losses.frequencies(dim, fmax)
    counts = np.bincount(shell, minlength=fmax + 1)[1:].astype(np.float64)
    mean = np.bincount(shell, weights=P, minlength=fmax + 1)[1:] / np.maximum(counts, 1)
    msq = np.bincount(shell, weights=P * P, minlength=fmax + 1)[1:] / np.maximum(counts, 1)
    ratio = np.where(counts > 1, (msq - mean**2) / np.maximum(mean, 1e-12) ** 2, np.nan)
    f = np.arange(1, fmax + 1)
    nu = f / n ** (1.0 / dim)
    use = (nu >= lo) & (nu <= hi) & (counts > 1)
    if not use.any():
        raise InputError(f"band {band!r} holds no shell with two or more frequencies for N={n}, fmax={fmax}; "
                         f"widen it or raise fmax (e.g. band=(0.5, 2.0))")
    with np.errstate(divide="ignore", invalid="ignore"):
        a_db = 10.0 * np.log10(ratio)
    return f, a_db, float(10.0 * np.log10(np.mean(ratio[use])))


def effective_nyquist(points, threshold=0.1, fmax=None):
    """Effective Nyquist frequency (Heck, Schlömer, Deussen 2013), in units of ``N^(1/D)``.

    The largest ``ν`` such that the radial mean spectrum stays below ``threshold`` (0.1) for all
    frequencies below ``ν``: the frequency where the piecewise-linear interpolant of the shell
    values ``P(1), P(2), …`` first reaches ``threshold``. 0 when ``P(1) >= threshold`` (white
    noise); ``fmax / N^(1/D)`` (a lower bound) when it never does.

    Parameters
    ----------
    points : array ``(N, D)`` or ``(R, N, D)`` in ``[0, 1)``
    threshold : float
    fmax : int, optional
        Highest shell examined; default ``2 N^(1/D)``.

    Returns
    -------
    float
    """
    arr, _ = _check_points(points)
    n, dim = arr.shape[1:]
    f, P = radial_spectrum(arr, fmax)
    scale = n ** (1.0 / dim)
    above = np.flatnonzero(P >= threshold)
    if len(above) == 0:
        return float(f[-1] / scale)
    i = int(above[0])
    if i == 0:
        return 0.0
    f0, f1, p0, p1 = f[i - 1], f[i], P[i - 1], P[i]
    return float((f0 + (threshold - p0) / (p1 - p0) * (f1 - f0)) / scale)


# ----------------------------------------------------------------------------- projections

def _projection_axes(dim, k):
    k = check_count("k", k, example=2)
    if k > dim:
        raise InputError(f"k must be at most the dimension D={dim}, got k={k} (e.g. k=2)")
    return list(itertools.combinations(range(dim), k))


def projection_spectra(points, k=2, fmax=None):
    """Radial mean periodograms of every ``k``-dimensional axis projection of a pattern.

    Parameters
    ----------
    points : array ``(N, D)`` or ``(R, N, D)`` in ``[0, 1)``
    k : int
        Dimension of the projections, ``1 <= k <= D`` (``k = D`` is the pattern itself).
    fmax : int, optional
        Highest radial frequency; default ``2 N^(1/k)``. Frequencies are those of the projected
        pattern, so divide by ``N^(1/k)`` for the normalised frequency.

    Returns
    -------
    f : ndarray int ``(fmax,)``
    P : ndarray float64 ``(C, fmax)``
        One row per projection, ``C = comb(D, k)``, in the order of ``axes``; each row is
        :func:`radial_spectrum` of that projection (white noise: 1). ``P.mean(0)`` is the mean
        projection spectrum.
    axes : list of tuple
        The kept axes of each projection, e.g. ``[(0, 1), (0, 2), (1, 2)]`` for ``D = 3, k = 2``.
    """
    arr, _ = _check_points(points)
    _, n, dim = arr.shape
    axes = _projection_axes(dim, k)
    fmax = _check_fmax(fmax, n, k)
    rows = [radial_spectrum(np.ascontiguousarray(arr[..., list(a)]), fmax)[1] for a in axes]
    return np.arange(1, fmax + 1), np.stack(rows), axes


def projection_spectrum_2d(points, fmax=None):
    """Mean 2D periodogram image over all ``comb(D, 2)`` 2D axis projections of a pattern.

    Parameters
    ----------
    points : array ``(N, D)`` or ``(R, N, D)`` in ``[0, 1)``, ``D >= 2``
    fmax : int, optional
        Half-width of the image; default ``2 sqrt(N)``.

    Returns
    -------
    ndarray float64 ``(2 fmax + 1, 2 fmax + 1)``, laid out as :func:`spectrum_2d` (DC at the
    centre, set to 0; row index ``ky``).
    """
    arr, _ = _check_points(points)
    axes = _projection_axes(arr.shape[2], 2)
    images = [spectrum_2d(np.ascontiguousarray(arr[..., list(a)]), fmax) for a in axes]
    return np.mean(images, axis=0)


# ----------------------------------------------------------------------------- spatial statistics

def pcf(points, rmax=2.5, bins=128, seed=0):
    """Pair-correlation function (Gaussian-kernel density estimate, white noise: ``g = 1``).

    Parameters
    ----------
    points : array ``(N, D)`` or ``(R, N, D)`` in ``[0, 1)``
    rmax : float
        Largest radius, in mean spacings ``h = N^(-1/D)``.
    bins : int
    seed : int
        Only used above :data:`PCF_MAX_POINTS` points, where ``g`` is estimated on an independent
        random thinning (which leaves ``g`` unchanged but makes it noisier).

    Returns
    -------
    r : ndarray ``(bins,)``
        Bin centres in ``(0, rmax)``, in mean spacings.
    g : ndarray ``(bins,)``
        Batch-averaged PCF.
    """
    arr, _ = _check_points(points)
    bins = check_count("bins", bins, example=128)
    if not (np.isfinite(rmax) and rmax > 0):
        raise InputError(f"rmax must be a positive number of mean spacings, got {rmax!r} (e.g. rmax=2.5)")
    r_count, n, dim = arr.shape
    if n > PCF_MAX_POINTS:
        rng = np.random.default_rng(seed)
        arr = np.stack([a[rng.choice(n, PCF_MAX_POINTS, replace=False)] for a in arr])
        rmax_thin = rmax * (PCF_MAX_POINTS / n) ** (1.0 / dim)  # same absolute radius
    else:
        rmax_thin = rmax
    with torch.no_grad():
        _, g = losses.pair_correlation(torch.as_tensor(arr), rmax_thin, bins)
    r = (np.arange(bins) + 0.5) * rmax / bins
    return r, g.numpy().astype(np.float64)


def packing_distance(n, dim):
    """``d_max`` of ``n`` points in ``dim`` dimensions: :func:`e2e_apps.core.losses.packing_distance`."""
    return losses.packing_distance(check_count("n", n), dim)


def nearest_neighbour_distances(points):
    """Periodic nearest-neighbour distance of every point: ``(N,)`` or ``(R, N)`` float64."""
    arr, single = _check_points(points)
    out = []
    for a in arr:
        tree = cKDTree(a, boxsize=1.0)
        d, _ = tree.query(a, k=2)
        out.append(d[:, 1])
    out = np.stack(out)
    return out[0] if single else out


def relative_radius(points):
    """Relative radii ``(ρ_min, ρ_avg)`` of a pattern on the torus (Lagae & Dutré 2008).

    ``ρ_min = d_min / d_max`` and ``ρ_avg = mean_i d_i / d_max``, with ``d_i`` the periodic
    nearest-neighbour distance of point ``i``, ``d_min = min_i d_i`` and ``d_max`` the spacing of
    the densest packing (:func:`packing_distance`; in 2D ``sqrt(2 / (sqrt(3) N))``). A hexagonal
    lattice scores 1; white noise ``ρ_min ≈ 0``, ``ρ_avg ≈ 0.47``; good blue noise ``0.75 / 0.88``.
    For ``(R, N, D)`` input both are averaged over the realisations.

    Returns
    -------
    (float, float)
    """
    arr, _ = _check_points(points)
    _, n, dim = arr.shape
    dmax = packing_distance(n, dim)
    d = nearest_neighbour_distances(arr)
    return float(np.mean(d.min(1)) / dmax), float(np.mean(d.mean(1)) / dmax)


def l2_star_discrepancy(points):
    """L2-star discrepancy on the unit cube (not periodic), ``scipy.stats.qmc.discrepancy(method=
    "L2-star")``; averaged over realisations. O(N² D): slow above ~20 000 points."""
    from scipy.stats import qmc

    arr, _ = _check_points(points, min_n=1)
    return float(np.mean([qmc.discrepancy(a, method="L2-star") for a in arr]))


# ----------------------------------------------------------------------------- integration error

class IntegrandFamily:
    """``count`` random integrands on ``[0, 1)^D`` with exactly known integrals.

    ``gaussian``: ``f(x) = Π_d g(x_d - c_d)`` with centre ``c`` uniform in ``[0, 1)^D`` and width
    ``σ`` log-uniform in :data:`GAUSSIAN_WIDTHS` (0.05–0.25). ``periodic=True``: ``g`` is the
    wrapped Gaussian ``Σ_m exp(-(t + m)² / 2σ²)`` (images ``|m| <= 2``, truncation error < 1e-21),
    a smooth function on the torus with integral ``(σ sqrt(2π))^D``. ``periodic=False``: the plain
    Gaussian on the unit cube, integral ``Π_d σ sqrt(π/2) (erf((1 - c_d)/(σ√2)) + erf(c_d/(σ√2)))``.

    ``widths=(lo, hi)`` overrides the σ range (e.g. ``(0.02, 0.05)`` for narrow Gaussians).

    ``disk``: periodic indicators of balls on the torus, ``f(x) = 1[|wrap(x - c)| <= ρ]`` with centre
    ``c`` uniform and radius ``ρ`` uniform in ``widths`` (default ``(0.1, 0.4)``, at most 1/2), so the
    integral is the ball volume ``π^(D/2) ρ^D / Γ(D/2 + 1)``: a discontinuous integrand without a
    border (``periodic`` is ignored).

    ``heaviside``: half-spaces ``f(x) = 1[n·(x - p) >= 0]`` through a point ``p`` uniform in the
    cube with a uniformly random unit normal ``n`` (not periodic: ``periodic`` is ignored). In 2D
    the integral is the area of the clipped polygon (Sutherland–Hodgman, shoelace formula); in
    other dimensions the closed-form volume of a cube cut by a hyperplane,
    ``(1/(D! Π a_i)) Σ_{v ∈ {0,1}^D} (-1)^|v| max(0, t - a·v)^D`` after flipping axes so that
    ``a > 0`` (normals with a component below 0.05 in magnitude are redrawn, for stability).

    Attributes
    ----------
    integrals : ndarray ``(count,)``
        ``∫ f`` over the unit cube (torus).
    second_moments : ndarray ``(count,)``
        ``∫ f²``, also in closed form, so ``white_noise_mse(n)`` is exact.
    """

    def __init__(self, kind, dim, count=256, seed=0, periodic=True, widths=None):
        if kind not in INTEGRANDS:
            raise InputError(f"integrand must be one of {', '.join(INTEGRANDS)}, got {kind!r} (e.g. integrand='gaussian')")
        self.kind, self.dim = kind, check_count("dim", dim, example=2)
        self.count = check_count("count", count, example=256)
        self.periodic = bool(periodic)
        self.widths = _check_widths(kind, widths)
        rng = np.random.default_rng(seed)
        if kind == "disk":
            self.centre = rng.random((self.count, dim))
            self.radius = rng.uniform(*self.widths, self.count)
            self.integrals = math.pi ** (dim / 2) * self.radius**dim / math.gamma(dim / 2 + 1)
            self.second_moments = self.integrals.copy()
        elif kind == "gaussian":
            self.centre = rng.random((self.count, dim))
            lo, hi = np.log(self.widths[0]), np.log(self.widths[1])
            self.sigma = np.exp(rng.uniform(lo, hi, self.count))
            s = self.sigma[:, None]
            if self.periodic:
                self.integrals = (self.sigma * math.sqrt(2 * math.pi)) ** dim
                # ∫ over the torus of the wrapped Gaussian squared, per axis: Σ_m σ√π exp(-m²/4σ²)
                m = np.arange(-6, 7)[None, :]
                self.second_moments = (s[:, 0] * math.sqrt(math.pi) * np.exp(-m.T**2 / (4 * s[:, 0] ** 2)).sum(0)) ** dim
            else:
                from scipy.special import erf

                c = self.centre
                per_axis = s * math.sqrt(math.pi / 2) * (erf((1 - c) / (s * math.sqrt(2))) + erf(c / (s * math.sqrt(2))))
                self.integrals = per_axis.prod(1)
                self.second_moments = (s * math.sqrt(math.pi) / 2 * (erf((1 - c) / s) + erf(c / s))).prod(1)
        else:
            self.normal = _random_normals(rng, self.count, dim)
            self.point = rng.random((self.count, dim))
            self.offset = (self.normal * self.point).sum(1)  # f(x) = 1[n·x >= t]
            self.integrals = np.array([_halfspace_volume(a, t) for a, t in zip(self.normal, self.offset)])
            self.second_moments = self.integrals.copy()  # f² = f for an indicator

    def white_noise_mse(self, n):
        """Expected MSE of ``n`` independent uniform samples: ``mean(∫f² - (∫f)²) / n``."""
        return float(np.mean(self.second_moments - self.integrals**2) / n)

    def __call__(self, x, chunk=None):
        """Values ``(count, N)`` at points ``x`` ``(N, D)``."""
        x = np.asarray(x, dtype=np.float64)
        out = np.empty((self.count, len(x)))
        chunk = chunk or max(1, int(4_000_000 // max(1, len(x) * self.dim)))
        for s in range(0, self.count, chunk):
            out[s:s + chunk] = self._eval(x, slice(s, s + chunk))
        return out

    def _eval(self, x, sl):
        if self.kind == "heaviside":
            return (x @ self.normal[sl].T >= self.offset[sl]).T.astype(np.float64)
        t = x[None, :, :] - self.centre[sl, None, :]  # (c, N, D)
        if self.kind == "disk":
            t = t - np.round(t)
            return ((t * t).sum(-1) <= self.radius[sl, None] ** 2).astype(np.float64)
        inv = -0.5 / self.sigma[sl, None, None] ** 2
        if not self.periodic:
            return np.exp((t * t).sum(-1) * inv[..., 0])
        t = t - np.round(t)  # in [-1/2, 1/2]
        g = np.zeros_like(t)
        images = max(2, math.ceil(10 * self.widths[1] - 0.5))  # first image left out adds < exp(-50)
        for m in range(-images, images + 1):  # (2 for σ <= 0.25)
            g += np.exp((t + m) ** 2 * inv)
        return g.prod(-1)


INTEGRANDS = ("gaussian", "heaviside", "disk")


def _check_widths(kind, widths):
    """``(lo, hi)`` of the Gaussian σ or the disk radius; the default for ``widths=None``."""
    if kind == "heaviside":
        return None
    if widths is None:
        return GAUSSIAN_WIDTHS if kind == "gaussian" else (0.1, 0.4)
    try:
        lo, hi = (float(w) for w in widths)
    except (TypeError, ValueError):
        raise InputError(f"widths must be two numbers (low, high), got {widths!r} (e.g. widths=(0.02, 0.05))") from None
    if not (0 < lo <= hi <= 0.5):  # disks: no self-overlap on the torus; Gaussians: exact moments
        raise InputError(f"{kind} widths must satisfy 0 < low <= high <= 0.5, got {widths!r} (e.g. widths=(0.02, 0.05))")
    return lo, hi


def _random_normals(rng, count, dim):
    out = np.empty((count, dim))
    filled = 0
    while filled < count:
        v = rng.normal(size=(count, dim))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        if dim != 2:  # the closed form divides by Π a_i
            v = v[np.all(np.abs(v) >= 0.05, axis=1)]
        take = min(len(v), count - filled)
        out[filled:filled + take] = v[:take]
        filled += take
    return out


def _halfspace_volume(a, t):
    """Volume of ``{x in [0,1]^D : a·x >= t}``."""
    a = np.asarray(a, dtype=np.float64)
    dim = len(a)
    if dim == 2:
        return _halfplane_area(a, t)
    if dim == 1:
        return float(np.clip((1.0 - t / a[0]) if a[0] > 0 else (t / a[0]), 0.0, 1.0))
    # flip axes with a_i < 0 (x_i -> 1 - x_i): a·x >= t  <=>  |a|·y >= t - Σ_{a_i<0} a_i
    t = t - a[a < 0].sum()
    a = np.abs(a)
    # volume of a·y <= t, by inclusion–exclusion over the cube's vertices
    verts = np.array(np.meshgrid(*[[0, 1]] * dim, indexing="ij")).reshape(dim, -1).T
    signs = (-1.0) ** verts.sum(1)
    below = (signs * np.clip(t - verts @ a, 0.0, None) ** dim).sum() / (math.factorial(dim) * a.prod())
    return float(np.clip(1.0 - below, 0.0, 1.0))


def _halfplane_area(a, t):
    """Area of ``{x in [0,1]^2 : a·x >= t}`` by clipping the square (Sutherland–Hodgman)."""
    square = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    poly = []
    for i, p in enumerate(square):
        q = square[(i + 1) % 4]
        sp, sq = a[0] * p[0] + a[1] * p[1] - t, a[0] * q[0] + a[1] * q[1] - t
        if sp >= 0:
            poly.append(p)
        if (sp >= 0) != (sq >= 0):
            w = sp / (sp - sq)
            poly.append((p[0] + w * (q[0] - p[0]), p[1] + w * (q[1] - p[1])))
    if len(poly) < 3:
        return 0.0
    xs, ys = np.array(poly).T
    return float(0.5 * abs(np.dot(xs, np.roll(ys, -1)) - np.dot(ys, np.roll(xs, -1))))


def integration_error(points, integrand="gaussian", count=256, seed=0, periodic=True, widths=None):
    """Mean squared error of Monte Carlo integration over a family of random integrands.

    ``MSE = mean over integrands (and realisations) of (mean_i f(x_i) - ∫f)²``; see
    :class:`IntegrandFamily` for the integrands and their exact integrals. White noise gives
    ``mean Var(f) / N`` on average (:meth:`IntegrandFamily.white_noise_mse`).

    Parameters
    ----------
    points : array ``(N, D)`` or ``(R, N, D)`` in ``[0, 1)``
    integrand : {"gaussian", "heaviside", "disk"}
    count : int
        Number of random integrands.
    seed : int
        Seed of the integrand family (same seed, same integrands).
    periodic : bool
        Gaussians wrapped on the torus (True) or plain on the unit cube (False); ignored for
        Heaviside and disk integrands.
    widths : (float, float), optional
        Range of the Gaussian σ or the disk radius (:class:`IntegrandFamily`).

    Returns
    -------
    float
    """
    arr, _ = _check_points(points, min_n=1)
    family = IntegrandFamily(integrand, arr.shape[2], count, seed, periodic, widths)
    err = [((family(a).mean(1) - family.integrals) ** 2).mean() for a in arr]
    return float(np.mean(err))


# ----------------------------------------------------------------------------- summary and plots

def report(points, seed=0, integrands=None):
    """All scalar metrics of a pattern as a JSON-serialisable dict.

    Keys: ``n``, ``dim``, ``realisations``, ``fmax``; ``P1``, ``P2`` (radial spectrum at
    ``f = 1, 2``); ``low_frequency_power`` (mean ``P`` over ``f <= 0.5 N^(1/D)``); ``rho_min``,
    ``rho_avg``; ``anisotropy_db`` (mean over 0.5–2 ``N^(1/D)``); ``effective_nyquist``;
    ``l2_star_discrepancy`` (None above :data:`L2_STAR_MAX_POINTS` points); ``mse_gaussian``,
    ``mse_heaviside`` (:func:`integration_error` with ``seed``) and the same divided by the
    exact expected white-noise MSE (``*_vs_white``, :meth:`IntegrandFamily.white_noise_mse`;
    below 1 is better than random), over ``integrands`` random integrands (default 256, 64 above
    65 536 points; recorded as ``integrands``). Spectral metrics use ``fmax = 2 N^(1/D)``,
    lowered if needed so one periodogram fits :data:`MEMORY_BUDGET` (recorded as ``fmax``).
    """
    arr, _ = _check_points(points)
    r, n, dim = arr.shape
    fmax = _auto_fmax(n, dim, losses.default_fmax(n, dim))
    f, P = radial_spectrum(arr, fmax)
    low = max(1, int(0.5 * n ** (1.0 / dim)))
    out = {"n": int(n), "dim": int(dim), "realisations": int(r), "fmax": int(fmax),
           "P1": float(P[0]), "P2": float(P[1]) if fmax > 1 else None,
           "low_frequency_power": float(P[:min(low, fmax)].mean())}
    if dim in CENTRE_DENSITY:
        out["rho_min"], out["rho_avg"] = relative_radius(arr)
    else:
        out["rho_min"] = out["rho_avg"] = None
    try:
        out["anisotropy_db"] = anisotropy_db(arr, fmax)[2]
    except InputError:
        out["anisotropy_db"] = None
    out["effective_nyquist"] = effective_nyquist(arr, fmax=fmax)
    out["l2_star_discrepancy"] = l2_star_discrepancy(arr) if n <= L2_STAR_MAX_POINTS else None
    count = check_count("integrands", integrands, example=256) if integrands is not None else (256 if n <= 65536 else 64)
    out["integrands"] = count
    for kind in ("gaussian", "heaviside"):
        family = IntegrandFamily(kind, dim, count, seed, True)
        mse = float(np.mean([((family(a).mean(1) - family.integrals) ** 2).mean() for a in arr]))
        white = family.white_noise_mse(n)
        out[f"mse_{kind}"] = mse
        out[f"mse_{kind}_vs_white"] = mse / white if white > 0 else None
    return out


def plot_sheet(points, path, title=None, seed=0):
    """Write a PNG with four panels: the pattern (a crop of about 1024 points for large N), the
    batch-averaged 2D spectrum (log scale, DC at the centre), the radial mean with the
    anisotropy (dB) on a twin axis, and the PCF. Uses matplotlib's Agg canvas (no GUI, no
    global pyplot state); written atomically (temporary file, then ``os.replace``).

    Parameters
    ----------
    points : array ``(N, D)`` or ``(R, N, D)`` in ``[0, 1)``; above 2D the first two axes are
        shown as a projection in the pattern and 2D-spectrum panels.
    path : str or Path
        Output ``.png``.
    title : str, optional

    Returns
    -------
    Path
    """
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    arr, _ = _check_points(points)
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise InputError(f"plot path must end in .png, got {str(path)!r} (e.g. report.png)")
    r, n, dim = arr.shape
    scale = n ** (1.0 / dim)
    fmax = _auto_fmax(n, dim, losses.default_fmax(n, dim))
    f, P = radial_spectrum(arr, fmax)

    fig = Figure(figsize=(11, 9.5), dpi=110)
    axes = fig.subplots(2, 2)
    fig.suptitle(title or f"N = {n}, D = {dim}, {r} realisation{'s' if r > 1 else ''}")

    ax = axes[0, 0]
    pts = arr[0]
    side = 1.0 if n <= 4096 else min(1.0, (1024 / n) ** (1.0 / min(dim, 2)))
    if dim == 1:
        sel = pts[pts[:, 0] < side]
        ax.eventplot(sel[:, 0], lineoffsets=0.5, linelengths=1.0, linewidths=0.5, colors="k")
        ax.set_ylim(0, 1)
    else:
        inside = np.all(pts[:, :2] < side, axis=1)
        sel = pts[inside]
        ms = max(0.3, min(6.0, 6000.0 / max(1, len(sel))))
        ax.scatter(sel[:, 0], sel[:, 1], s=ms, c="k", linewidths=0)
        ax.set_ylim(0, side)
        ax.set_aspect("equal")
    ax.set_xlim(0, side)
    label = "pattern" + (f" (crop [0, {side:.3g}]², {len(sel)} points)" if side < 1 else "")
    ax.set_title(label + (" — axes 0, 1" if dim > 2 else ""))

    ax = axes[0, 1]
    if dim >= 2:
        proj = arr[..., :2]
        half = losses.default_fmax(n, 2)
        while half > 4 and not _fits(n, 2, int(math.ceil(half * math.sqrt(2.0))) + 1):
            half = int(half * 0.9)
        img = spectrum_2d(proj, half)
        img[half, half] = np.nan
        vals = img[np.isfinite(img) & (img > 0)]
        vmin = max(1e-3, np.percentile(vals, 1)) if len(vals) else 1e-3
        im = ax.imshow(np.where(img > 0, img, vmin), origin="lower", cmap="magma",
                       norm=LogNorm(vmin=vmin, vmax=max(vmin * 10, np.nanmax(img))),
                       extent=[-half - 0.5, half + 0.5, -half - 0.5, half + 0.5], interpolation="nearest")
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label="P(k)")
        ax.set_xlabel("$k_x$")
        ax.set_ylabel("$k_y$")
        ax.set_title("2D periodogram" + (" of axes 0, 1" if dim > 2 else "") + f" (mean of {r})")
    else:
        ax.text(0.5, 0.5, "1D pattern: no 2D spectrum", ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()

    ax = axes[1, 0]
    nu = f / scale
    ax.plot(nu, P, color="C0", lw=1.2, label="radial mean P(f)")
    ax.axhline(1.0, color="0.6", lw=0.8, ls="--")
    ax.set_xlabel(r"frequency $f / N^{1/D}$")
    ax.set_ylabel("P", color="C0")
    ax.set_xlim(0, nu[-1])
    ax.set_ylim(0, max(2.0, 1.05 * float(np.max(P))))
    ax.set_title("radial spectrum and anisotropy")
    if fmax >= 2:
        try:
            _, a_db, mean_db = anisotropy_db(arr, fmax)
        except InputError:  # no shell in the band (tiny N)
            a_db, mean_db = np.full(fmax, np.nan), None
        twin = ax.twinx()
        twin.plot(nu, a_db, color="C3", lw=0.8, alpha=0.8)
        twin.set_ylabel("anisotropy (dB)", color="C3")
        iso = -10.0 * math.log10(r)
        twin.axhline(iso, color="C3", lw=0.6, ls=":")
        twin.set_ylim(min(iso - 10, np.nanmin(a_db) - 1 if np.isfinite(a_db).any() else iso - 10), max(iso + 10, 5))
        if mean_db is not None:
            ax.text(0.98, 0.04, f"mean anisotropy {mean_db:.1f} dB (isotropic {iso:.1f})", ha="right",
                    transform=ax.transAxes, fontsize=8, color="C3")

    ax = axes[1, 1]
    rr, g = pcf(arr, seed=seed)
    ax.plot(rr, g, color="C2", lw=1.2)
    ax.axhline(1.0, color="0.6", lw=0.8, ls="--")
    ax.set_xlabel("distance r / h  (h = N^(-1/D))")
    ax.set_ylabel("g(r)")
    ax.set_xlim(0, rr[-1] + rr[0])
    ax.set_ylim(0, max(1.6, 1.05 * float(np.max(g))))
    rho = relative_radius(arr) if dim in CENTRE_DENSITY else None
    ax.set_title("pair correlation" + (f"  (ρ_min {rho[0]:.2f}, ρ_avg {rho[1]:.2f})" if rho else ""))

    fig.tight_layout()
    save_figure(fig, path)
    return path


def save_figure(fig, path):
    """Save a matplotlib figure as PNG atomically; creates the folder. Returns the path."""
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png"))


def save_compact_figure(fig, path, colours=256):
    """Save a matplotlib figure as an indexed-colour PNG (adaptive palette of ``colours``), about
    3-4 times smaller than :func:`save_figure` for plots of noise; atomically. Returns the path."""
    import io

    from PIL import Image

    colours = check_count("colours", colours, minimum=2, example=256)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    buf.seek(0)
    image = Image.open(buf).convert("RGB").quantize(colors=min(colours, 256), method=Image.Quantize.MEDIANCUT)
    return atomic_write(path, lambda tmp: image.save(tmp, format="png", optimize=True))


def write_json(data, path):
    """Write ``data`` as indented JSON, atomically."""
    text = json.dumps(data, indent=2, sort_keys=False) + "\n"
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text))
