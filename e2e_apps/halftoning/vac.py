"""Void-and-cluster dither masks (Ulichney 1993): a compiled implementation and the numpy reference.

:func:`void_and_cluster` is the fast one (numba). The energy of a binary pattern is the pattern
filtered with a toroidal kernel (a Gaussian of std ``sigma`` truncated to a disc of radius ``4 sigma`` px, or any
2-D kernel, e.g. one derived from a blur, :mod:`e2e_apps.halftoning.viewer`), kept up to date by
adding or removing the kernel's window around the pixel that changes. The tightest cluster (the
largest energy among candidates) is found with a two-level max structure: the maximum of every 8×8
tile of pixels and a tournament tree over the tiles, so a step costs O(window + log N) instead of a
full argmax, and a mask of N pixels O(N·window).

:func:`void_and_cluster_numpy` is the implementation the package had before (a full argmax per
rank, O(N²)); it stays as the reference the tests and ``scripts/bench_halftone.py`` compare with.
Both return exact uniform levels ``(rank + 1/2)/N`` as float64 ``(H, W)``; toroidal (tileable).

>>> m = void_and_cluster(16, seed=1)
>>> sorted((m * 256 - 0.5).round().astype(int).ravel().tolist()) == list(range(256))
True
"""
import math

import numba
import numpy as np

from ..errors import InputError

__all__ = ["void_and_cluster", "void_and_cluster_numpy", "gaussian_kernel", "torus_window"]

_SHIFT = 3
_TILE = 1 << _SHIFT  # side of the tiles of the max structure
_NEG = -np.inf


# ----------------------------------------------------------------------------- kernels

def gaussian_kernel(sigma, truncate=4.0):
    """A 2-D Gaussian of std ``sigma`` px, peak 1, zero beyond the radius ``truncate·sigma`` (a disc):
    ``(2R+1, 2R+1)`` with ``R = floor(truncate·sigma)``."""
    r = int(math.floor(truncate * sigma))
    x = np.arange(-r, r + 1)
    d2 = x[:, None] ** 2 + x[None, :] ** 2
    return np.where(d2 <= (truncate * sigma) ** 2, np.exp(-d2 / (2.0 * sigma * sigma)), 0.0)


def torus_window(kernel, shape, rel=0.0):
    """A centred 2-D ``kernel`` (odd sides) wrapped onto the ``(H, W)`` torus: the kernel's periodic
    images are summed where it is larger than the torus. Returns int offsets ``(oy, ox)`` and float64
    weights ``wt`` ``(K,)``, each torus offset once; weights ``<= rel·max`` are dropped."""
    k = np.asarray(kernel, dtype=np.float64)
    if k.ndim != 2 or k.shape[0] % 2 == 0 or k.shape[1] % 2 == 0 or not np.isfinite(k).all():
        raise InputError(f"a kernel must be a finite 2-D array with odd sides, got shape {k.shape}")
    h, w = shape
    ry, rx = k.shape[0] // 2, k.shape[1] // 2
    oy = np.arange(-ry, ry + 1)
    ox = np.arange(-rx, rx + 1)
    if 2 * ry + 1 > h or 2 * rx + 1 > w:  # fold onto the torus: offsets in [-(n//2), n - n//2)
        folded = np.zeros((min(h, 2 * ry + 1), min(w, 2 * rx + 1)))
        fy = (oy + h // 2) % h - h // 2 if 2 * ry + 1 > h else oy
        fx = (ox + w // 2) % w - w // 2 if 2 * rx + 1 > w else ox
        uy, iy = np.unique(fy, return_inverse=True)
        ux, ix = np.unique(fx, return_inverse=True)
        folded = np.zeros((uy.size, ux.size))
        np.add.at(folded, (iy[:, None], ix[None, :]), k)
        k, oy, ox = folded, uy, ux
    yy, xx = np.meshgrid(oy, ox, indexing="ij")
    keep = k > rel * k.max()
    return yy[keep].astype(np.int64), xx[keep].astype(np.int64), k[keep]


# ----------------------------------------------------------------------------- the max structure
# For S searches at once (the initial pattern searches the largest energy among ones and the
# smallest among zeros): cand (S, N) marks the candidates of search s, whose key is sgn[s]·energy
# (+1: largest energy, -1: smallest); tmax / targ (S, T): the largest key of every 8×8 tile and its
# pixel; tree (S, 2P): a tournament tree of tile ids over P >= T leaves (-1 padding); stamp (S, T)
# and dirty (S, K): scratch for the tiles an update touches.

@numba.njit(cache=True, inline="always")
def _retile(s, t, h, w, ntx, energy, cand, sgn, tmax, targ):  # pragma: no cover (compiled)
    ty, tx = t // ntx, t % ntx
    best, arg = _NEG, -1
    g = sgn[s]
    for y in range(ty << _SHIFT, min(h, (ty + 1) << _SHIFT)):
        for x in range(tx << _SHIFT, min(w, (tx + 1) << _SHIFT)):
            q = y * w + x
            if cand[s, q]:
                v = g * energy[q]
                if v > best:
                    best, arg = v, q
    tmax[s, t] = best
    targ[s, t] = arg


@numba.njit(cache=True, inline="always")
def _fix(s, t, tmax, tree):  # pragma: no cover (compiled)
    i = (tree.shape[1] // 2 + t) // 2
    while i >= 1:
        a, b = tree[s, 2 * i], tree[s, 2 * i + 1]
        tree[s, i] = a if b < 0 or (a >= 0 and tmax[s, a] >= tmax[s, b]) else b
        i //= 2


@numba.njit(cache=True)
def _search(cand, sgn, energy, h, w, scratch):  # pragma: no cover (compiled)
    """The max structures of the searches ``cand`` / ``sgn`` over ``energy``."""
    rows = cand.shape[0]
    ntx = (w + _TILE - 1) >> _SHIFT
    nt = ((h + _TILE - 1) >> _SHIFT) * ntx
    leaves = 1
    while leaves < nt:
        leaves *= 2
    tmax = np.full((rows, nt), _NEG)
    targ = np.full((rows, nt), -1, np.int64)
    tree = np.full((rows, 2 * leaves), -1, np.int64)
    for s in range(rows):
        for t in range(nt):
            _retile(s, t, h, w, ntx, energy, cand, sgn, tmax, targ)
            tree[s, leaves + t] = t
        for i in range(leaves - 1, 0, -1):
            a, b = tree[s, 2 * i], tree[s, 2 * i + 1]
            tree[s, i] = a if b < 0 or (a >= 0 and tmax[s, a] >= tmax[s, b]) else b
    return ntx, tmax, targ, tree, np.full((rows, nt), -1, np.int64), np.empty((rows, scratch), np.int64)


@numba.njit(cache=True, inline="always")
def _toggle(s, q, on, h, w, ntx, energy, cand, sgn, tmax, targ, tree):  # pragma: no cover (compiled)
    """Make pixel ``q`` a candidate of search ``s`` (``on``) or not."""
    cand[s, q] = on
    t = ((q // w) >> _SHIFT) * ntx + ((q % w) >> _SHIFT)
    _retile(s, t, h, w, ntx, energy, cand, sgn, tmax, targ)
    _fix(s, t, tmax, tree)


@numba.njit(cache=True, inline="always")
def _add_window(p, sign, falling, count, h, w, oy, ox, wt, energy, ntx, cand, sgn, tmax, targ, tree, stamp,
                dirty):  # pragma: no cover (compiled)
    """``energy += sign·kernel`` around pixel ``p``, then re-max the tiles whose maximum may have
    changed and fix their tree paths. ``falling``: every search's keys can only fall, so only a tile
    whose maximum pixel is in the window can change (a pixel just dropped from the candidates is
    still its tile's ``targ``, so its tile is re-maxed here). ``count``: a fresh stamp per call."""
    y, x = p // w, p % w
    rows = cand.shape[0]
    nd = np.zeros(2, np.int64)
    for k in range(oy.size):
        yy = y + oy[k]
        xx = x + ox[k]
        yy = yy + h if yy < 0 else (yy - h if yy >= h else yy)
        xx = xx + w if xx < 0 else (xx - w if xx >= w else xx)
        q = yy * w + xx
        energy[q] += sign * wt[k]
        t = (yy >> _SHIFT) * ntx + (xx >> _SHIFT)
        for s in range(rows):
            if (targ[s, t] == q if falling else cand[s, q]) and stamp[s, t] != count:
                stamp[s, t] = count
                dirty[s, nd[s]] = t
                nd[s] += 1
    for s in range(rows):
        for i in range(nd[s]):
            _retile(s, dirty[s, i], h, w, ntx, energy, cand, sgn, tmax, targ)
            _fix(s, dirty[s, i], tmax, tree)


@numba.njit(cache=True, inline="always")
def _remax(t, h, w, ntx, energy, cand, sgn, tmax, targ, tree, isarg):  # pragma: no cover (compiled)
    """Re-max tile ``t`` of the single search of a rank phase, keeping ``isarg`` (pixel is its tile's
    maximum) up to date, and fix its tree path."""
    old = targ[0, t]
    _retile(0, t, h, w, ntx, energy, cand, sgn, tmax, targ)
    if old >= 0:
        isarg[old] = 0
    if targ[0, t] >= 0:
        isarg[targ[0, t]] = 1
    _fix(0, t, tmax, tree)


@numba.njit(cache=True, inline="always")
def _falling_window(p, sign, h, w, oy, ox, fo, wt, ry, rx, energy, ntx, cand, sgn, tmax, targ, tree, isarg,
                    dirty):  # pragma: no cover (compiled)
    """:func:`_add_window` for the single, falling search of a rank phase: a pixel away from the
    torus edge takes flat offsets ``fo`` (no wrapping), and only pixels flagged in ``isarg`` (their
    tile's maximum) mark their tile for re-maxing."""
    y, x = p // w, p % w
    nd = 0
    inner = ry <= y < h - ry and rx <= x < w - rx
    for k in range(oy.size):
        if inner:
            q = p + fo[k]
        else:
            yy = y + oy[k]
            xx = x + ox[k]
            yy = yy + h if yy < 0 else (yy - h if yy >= h else yy)
            xx = xx + w if xx < 0 else (xx - w if xx >= w else xx)
            q = yy * w + xx
        energy[q] += sign * wt[k]
        if isarg[q]:
            t = ((q // w) >> _SHIFT) * ntx + ((q % w) >> _SHIFT)
            seen = False
            for i in range(nd):
                seen = seen or dirty[i] == t
            if not seen:
                dirty[nd] = t
                nd += 1
    for i in range(nd):
        _remax(dirty[i], h, w, ntx, energy, cand, sgn, tmax, targ, tree, isarg)


@numba.njit(cache=True)
def _energy_of(pattern, h, w, oy, ox, wt):  # pragma: no cover (compiled)
    e = np.zeros(h * w)
    for p in range(h * w):
        if pattern[p]:
            y, x = p // w, p % w
            for k in range(oy.size):
                yy = (y + oy[k]) % h
                xx = (x + ox[k]) % w
                e[yy * w + xx] += wt[k]
    return e


@numba.njit(cache=True)
def _initial(proto, h, w, oy, ox, wt):  # pragma: no cover (compiled)
    """Move the tightest cluster to the largest void until the move would put it back."""
    n = h * w
    energy = _energy_of(proto, h, w, oy, ox, wt)
    cand = np.empty((2, n), np.uint8)
    for q in range(n):
        cand[0, q] = proto[q]
        cand[1, q] = not proto[q]
    sgn = np.array([1.0, -1.0])
    ntx, tmax, targ, tree, stamp, dirty = _search(cand, sgn, energy, h, w, oy.size)
    count = 0
    for _ in range(10 * n):
        c = targ[0, tree[0, 1]]
        _toggle(0, c, 0, h, w, ntx, energy, cand, sgn, tmax, targ, tree)
        count += 1
        _add_window(c, -1.0, False, count, h, w, oy, ox, wt, energy, ntx, cand, sgn, tmax, targ, tree, stamp, dirty)
        _toggle(1, c, 1, h, w, ntx, energy, cand, sgn, tmax, targ, tree)
        v = targ[1, tree[1, 1]]
        _toggle(1, v, 0, h, w, ntx, energy, cand, sgn, tmax, targ, tree)
        count += 1
        _add_window(v, 1.0, False, count, h, w, oy, ox, wt, energy, ntx, cand, sgn, tmax, targ, tree, stamp, dirty)
        _toggle(0, v, 1, h, w, ntx, energy, cand, sgn, tmax, targ, tree)
        if v == c:
            break
    for q in range(n):
        proto[q] = cand[0, q] == 1
    return proto


@numba.njit(cache=True)
def _rank_phase(pattern, select, largest, h, w, oy, ox, wt, ranks, first, step, count):  # pragma: no cover
    """Rank ``count`` pixels: starting from the energy of ``pattern``, repeatedly take the candidate
    (``select``) of largest (``largest``) or smallest energy, give it rank ``first + i·step`` and
    take its kernel out of the energy (largest: a cluster leaves) or put it in (smallest: a void fills);
    either way the candidates' keys only fall."""
    energy = _energy_of(pattern, h, w, oy, ox, wt)
    cand = select.astype(np.uint8).reshape(1, -1)
    sgn = np.array([1.0 if largest else -1.0])
    ntx, tmax, targ, tree, stamp, dirty = _search(cand, sgn, energy, h, w, oy.size)
    isarg = np.zeros(h * w, np.uint8)
    for t in range(tmax.shape[1]):
        if targ[0, t] >= 0:
            isarg[targ[0, t]] = 1
    fo = oy * w + ox
    ry, rx = np.abs(oy).max(), np.abs(ox).max()
    for i in range(count):
        c = targ[0, tree[0, 1]]
        ranks[c] = first + i * step
        cand[0, c] = 0  # c is its tile's maximum and in its own window: the tile is re-maxed there
        _falling_window(c, -sgn[0], h, w, oy, ox, fo, wt, ry, rx, energy, ntx, cand, sgn, tmax, targ, tree, isarg,
                        dirty[0])


def _check(size, seed, sigma, initial_density):
    from .levels import _check_seed, parse_size

    hw = parse_size(size)
    seed = _check_seed(seed)
    if isinstance(sigma, bool) or not isinstance(sigma, (int, float, np.floating)) or not 0.3 <= sigma <= 64:
        raise InputError(f"sigma must be a number in [0.3, 64], got {sigma!r} (e.g. sigma=1.5)")
    if isinstance(initial_density, bool) or not isinstance(initial_density, (int, float)) \
            or not 0.0 < initial_density <= 0.5:
        raise InputError(f"initial_density must be in (0, 0.5], got {initial_density!r} (e.g. 0.1)")
    return hw, seed


def void_and_cluster(size, seed=0, sigma=1.5, initial_density=0.1, kernel=None):
    """Ulichney's void-and-cluster dither mask (1993), toroidal, exact uniform levels; compiled.

    Parameters
    ----------
    size : int or (H, W)
        Any size, non-square included.
    seed : int
        The random initial pattern (``initial_density`` of the pixels, seeded; no global RNG).
    sigma : float
        Std (px) of the Gaussian energy kernel, truncated to a disc of radius ``4 sigma`` px (weights
        beyond are below 3.4e-4 of the peak; at ``3 sigma`` the mean leakage rises by about 0.006).
        Ignored when ``kernel`` is given.
    kernel : 2-D array with odd sides, optional
        Any non-negative energy kernel, centred (e.g. the autocorrelation of a blur); wrapped onto the
        torus where it is larger.

    1. *Initial pattern*: the seeded random pattern; the tightest cluster (largest energy among
       ones) moves to the largest void (smallest energy among zeros) until the move would put it back.
    2. *Phase 1*: remove tightest clusters from it one by one; ranks count down.
    3. *Phase 2*: from the initial pattern, fill largest voids up to half the pixels; ranks count up.
    4. *Phase 3*: the tightest clusters of the zeros (now the minority), on the energy of the zero
       pattern, get the next ranks until all are ranked.

    Returns float64 ``(H, W)``: ``(rank + 1/2)/N``. Cost O(N·window): 256² in about 0.05 s, 1024² in
    about 1 s on one core at sigma 1.5."""
    (h, w), seed = _check(size, seed, sigma, initial_density)
    n = h * w
    if n == 1:
        return np.full((1, 1), 0.5)
    if kernel is None:
        kernel = gaussian_kernel(float(sigma))
    oy, ox, wt = torus_window(kernel, (h, w))
    if (wt < 0).any() or not ((oy == 0) & (ox == 0) & (wt > 0)).any():
        raise InputError("a void-and-cluster kernel must be non-negative with a positive centre")
    rng = np.random.default_rng(seed)
    ones = max(1, min(n // 2, int(round(initial_density * n))))
    proto = np.zeros(n, dtype=np.bool_)
    proto[rng.choice(n, size=ones, replace=False)] = True
    proto = _initial(proto, h, w, oy, ox, wt)
    ranks = np.full(n, n, np.int64)
    _rank_phase(proto, proto, True, h, w, oy, ox, wt, ranks, ones - 1, -1, ones)
    half = max(n // 2, ones)
    _rank_phase(proto, ~proto, False, h, w, oy, ox, wt, ranks, ones, 1, half - ones)
    zeros = ranks >= half  # the pixels not ranked yet: the zeros of the half-full pattern
    _rank_phase(zeros, zeros, True, h, w, oy, ox, wt, ranks, half, 1, n - half)
    return ((ranks + 0.5) / n).reshape(h, w)


# ----------------------------------------------------------------------------- the numpy reference

def _gaussian_1d(n, sigma, radius):
    """Offsets and weights of a periodic 1-D Gaussian on a ring of ``n`` pixels, truncated at
    ``radius`` (all ``n`` offsets when the ring is shorter than the window)."""
    if 2 * radius + 1 >= n:
        offs = np.arange(n) - n // 2
    else:
        offs = np.arange(-radius, radius + 1)
    images = np.arange(-3, 4)[:, None] * n  # periodic images: exact on small tori
    wts = np.exp(-((offs[None, :] + images) ** 2) / (2.0 * sigma * sigma)).sum(axis=0)
    return offs, wts


class _Energy:
    """Toroidal Gaussian energy of a binary pattern, with O(window) incremental updates."""

    def __init__(self, shape, sigma):
        h, w = shape
        radius = int(math.ceil(5.3 * sigma))  # exp(-r^2 / 2 sigma^2) < 1e-6 beyond the window
        oy, gy = _gaussian_1d(h, sigma, radius)
        ox, gx = _gaussian_1d(w, sigma, radius)
        self.kernel = gy[:, None] * gx[None, :]
        self.rows = (np.arange(h)[:, None] + oy[None, :]) % h  # row indices of the window around y
        self.cols = (np.arange(w)[:, None] + ox[None, :]) % w
        full = np.zeros(shape)
        full[np.ix_(oy % h, ox % w)] = self.kernel
        self.kernel_fft = np.fft.rfft2(full)
        self.shape = shape

    def of(self, pattern):
        """Energy of ``pattern`` everywhere (FFT circular convolution)."""
        return np.fft.irfft2(np.fft.rfft2(pattern.astype(np.float64)) * self.kernel_fft, s=self.shape)

    def window(self, y, x):
        return self.rows[y][:, None], self.cols[x][None, :]


def void_and_cluster_numpy(size, seed=0, sigma=1.5, initial_density=0.1):
    """The reference void-and-cluster (numpy; a full argmax per rank, O(N²); about 2 s at 256²):
    the same phases as :func:`void_and_cluster`, a Gaussian window of ±ceil(5.3 sigma) px, energies
    by FFT once per phase then updated incrementally. Same seed, same initial pattern."""
    (h, w), seed = _check(size, seed, sigma, initial_density)
    n = h * w
    if n == 1:
        return np.full((1, 1), 0.5)
    en = _Energy((h, w), sigma)
    kernel = en.kernel
    rng = np.random.default_rng(seed)
    ones = max(1, min(n // 2, int(round(initial_density * n))))
    proto = np.zeros(n, dtype=bool)
    proto[rng.choice(n, size=ones, replace=False)] = True
    proto = proto.reshape(h, w)
    energy = en.of(proto)
    cluster = np.where(proto, energy, -np.inf)
    void = np.where(proto, np.inf, energy)
    for _ in range(10 * n):
        c = int(cluster.argmax())
        cy, cx = divmod(c, w)
        win = en.window(cy, cx)
        energy[win] -= kernel
        cluster[win] -= kernel
        void[win] -= kernel
        cluster[cy, cx] = -np.inf
        void[cy, cx] = energy[cy, cx]
        proto[cy, cx] = False
        v = int(void.argmin())
        vy, vx = divmod(v, w)
        win = en.window(vy, vx)
        energy[win] += kernel
        cluster[win] += kernel
        void[win] += kernel
        void[vy, vx] = np.inf
        cluster[vy, vx] = energy[vy, vx]
        proto[vy, vx] = True
        if v == c:
            break
    ranks = np.empty(n, dtype=np.int64)
    energy = en.of(proto)
    cluster = np.where(proto, energy, -np.inf)
    for r in range(ones - 1, -1, -1):
        c = int(cluster.argmax())
        cy, cx = divmod(c, w)
        ranks[c] = r
        cluster[en.window(cy, cx)] -= kernel
        cluster[cy, cx] = -np.inf
    half = n // 2
    pattern = proto.copy()
    void = np.where(pattern, np.inf, energy)
    for r in range(ones, half):
        v = int(void.argmin())
        vy, vx = divmod(v, w)
        ranks[v] = r
        void[en.window(vy, vx)] += kernel
        void[vy, vx] = np.inf
        pattern[vy, vx] = True
    zeros = ~pattern
    zenergy = en.of(zeros)
    cluster = np.where(zeros, zenergy, -np.inf)
    for r in range(max(half, ones), n):
        c = int(cluster.argmax())
        cy, cx = divmod(c, w)
        ranks[c] = r
        cluster[en.window(cy, cx)] -= kernel
        cluster[cy, cx] = -np.inf
    return ((ranks + 0.5) / n).reshape(h, w)
