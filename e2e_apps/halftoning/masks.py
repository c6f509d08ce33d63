"""Dither masks (threshold arrays): one interface for every mask source.

A *mask* is a float array ``(H, W)`` with values in ``(0, 1)``; ordered dithering turns a pixel on
where the image value exceeds the (tiled) mask value. Every generator here returns masks whose
values are *exact uniform levels* ``(rank + 0.5) / N`` (:func:`rank_normalise`), so every grey level
is reproduced with the right number of dots; masks are toroidal, so they tile seamlessly.

Sources (:func:`load_mask` is the name -> factory registry):

``learned``            the trained gridded point-pattern filter (:mod:`e2e_apps.halftoning.learned`)
``void-and-cluster``   Ulichney's void-and-cluster (1993), our numpy implementation (:func:`void_and_cluster`)
``bayer`` / ``bayerN`` recursive Bayer index matrix of order N (default 8), tiled (:func:`bayer`)
``white``              a seeded random permutation: white noise (:func:`white_noise`)
a file                 ``.npy`` or any image OpenImageIO reads; rank-normalised (:func:`load_mask_file`)

Sizes are ``int`` (square) or ``(H, W)`` in numpy order; ``seed`` makes stochastic masks
reproducible without touching any global RNG.

>>> m = void_and_cluster(16, seed=1)
>>> sorted((m * 256 - 0.5).round().astype(int).ravel().tolist()) == list(range(256))
True
>>> bayer_matrix(2).tolist()
[[0, 2], [3, 1]]
"""
import math
import os

import numpy as np

from ..core.grid import randomised_bayer, rank_levels
from ..errors import ImageError, InputError

__all__ = ["rank_normalise", "bayer_matrix", "bayer", "white_noise", "void_and_cluster", "void_and_cluster_tiles", "tile_seams",
           "load_mask_file",
           "load_mask", "mask_names", "parse_size", "DEFAULT_MASK_SIZE"]

DEFAULT_MASK_SIZE = 128  #: tile size used when none is given: 16384 levels, repeats every 128 px
_MAX_SIDE = 1 << 14


# --------------------------------------------------------------------------------------------
# validation helpers
# --------------------------------------------------------------------------------------------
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
    return rank_levels(v if v.dtype in (np.float32, np.float64) else v.astype(np.float64))


# --------------------------------------------------------------------------------------------
# Bayer and white noise
# --------------------------------------------------------------------------------------------
def bayer_matrix(n):
    """The Bayer index matrix of order ``n`` (a power of two), built recursively:
    ``M(2n) = [[4M, 4M+2], [4M+3, 4M+1]]``; entries are ``0 .. n*n-1``."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1 or n & (n - 1):
        raise InputError(f"Bayer order must be a power of two >= 1, got {n!r} (e.g. 8)")
    m = np.zeros((1, 1), dtype=np.int64)
    while m.shape[0] < n:
        m = np.block([[4 * m, 4 * m + 2], [4 * m + 3, 4 * m + 1]])
    return m


def _tile_to(tile, hw):
    h, w = hw
    reps = (-(-h // tile.shape[0]), -(-w // tile.shape[1]))
    return np.tile(tile, reps)[:h, :w]


def bayer(size, order=8):
    """A Bayer mask of ``order`` x ``order`` (values ``(M + 0.5) / order^2``) tiled to ``size``."""
    hw = parse_size(size)
    m = (bayer_matrix(order) + 0.5) / (order * order)
    return np.ascontiguousarray(_tile_to(m, hw))


def white_noise(size, seed=0):
    """A white-noise mask: a seeded random permutation of the uniform levels."""
    h, w = parse_size(size)
    rng = np.random.default_rng(_check_seed(seed))
    return ((rng.permutation(h * w) + 0.5) / (h * w)).reshape(h, w)


# --------------------------------------------------------------------------------------------
# void and cluster
# --------------------------------------------------------------------------------------------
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


def void_and_cluster(size, seed=0, sigma=1.5, initial_density=0.1, progress=None):
    """Ulichney's void-and-cluster dither mask (1993), toroidal, exact uniform levels.

    Energy is the binary pattern filtered with a toroidal Gaussian of std ``sigma`` (computed by FFT
    once per phase, then updated incrementally over a window of ±ceil(5.3 sigma) pixels, which drops
    less than 1e-6 of the kernel's peak).

    1. *Initial pattern*: ``initial_density`` of the pixels set at random (seeded), then repeatedly
       the tightest cluster (highest energy among ones) is moved to the largest void (lowest energy
       among zeros) until the move would put it back.
    2. *Phase 1*: from the initial pattern, remove tightest clusters one by one; ranks count down.
    3. *Phase 2*: from the initial pattern, fill largest voids up to half the pixels; ranks count up.
    4. *Phase 3*: invert the roles (the zeros are now the minority): the tightest cluster of zeros,
       measured on the energy of the zero pattern, gets the next rank, until all are ranked.

    Returns ``(rank + 0.5) / N`` as float64 ``(H, W)``. ``progress`` (optional callable) receives the
    fraction done. Time: O(N·(N + window)); about 1–2 s at 256² on one core.
    """
    h, w = parse_size(size)
    seed = _check_seed(seed)
    if isinstance(sigma, bool) or not isinstance(sigma, (int, float)) or not 0.3 <= sigma <= 64:
        raise InputError(f"sigma must be a number in [0.3, 64], got {sigma!r} (e.g. sigma=1.5)")
    if not (0.0 < initial_density <= 0.5):
        raise InputError(f"initial_density must be in (0, 0.5], got {initial_density!r} (e.g. 0.1)")
    n = h * w
    if n == 1:
        return np.full((1, 1), 0.5)
    en = _Energy((h, w), sigma)
    kernel = en.kernel
    rng = np.random.default_rng(seed)
    ones = max(1, min(n // 2, int(round(initial_density * n))))

    # --- initial binary pattern ------------------------------------------------------------
    proto = np.zeros(n, dtype=bool)
    proto[rng.choice(n, size=ones, replace=False)] = True
    proto = proto.reshape(h, w)
    energy = en.of(proto)
    cluster = np.where(proto, energy, -np.inf)  # search space: ones
    void = np.where(proto, np.inf, energy)  # search space: zeros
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
    rank_flat = ranks  # alias, written by flat index
    done = [0]
    tick = max(1, n // 100)

    def report():
        done[0] += 1
        if progress is not None and done[0] % tick == 0:
            progress(done[0] / n)

    # --- phase 1: remove tightest clusters from the initial pattern ------------------------
    energy = en.of(proto)
    cluster = np.where(proto, energy, -np.inf)
    for r in range(ones - 1, -1, -1):
        c = int(cluster.argmax())
        cy, cx = divmod(c, w)
        rank_flat[c] = r
        cluster[en.window(cy, cx)] -= kernel
        cluster[cy, cx] = -np.inf
        report()

    # --- phase 2: fill largest voids up to half ---------------------------------------------
    half = n // 2
    pattern = proto.copy()
    void = np.where(pattern, np.inf, energy)
    for r in range(ones, half):
        v = int(void.argmin())
        vy, vx = divmod(v, w)
        rank_flat[v] = r
        void[en.window(vy, vx)] += kernel
        void[vy, vx] = np.inf
        pattern[vy, vx] = True
        report()

    # --- phase 3: tightest clusters of the (now minority) zeros -----------------------------
    zeros = ~pattern
    zenergy = en.of(zeros)
    cluster = np.where(zeros, zenergy, -np.inf)
    for r in range(max(half, ones), n):
        c = int(cluster.argmax())
        cy, cx = divmod(c, w)
        rank_flat[c] = r
        cluster[en.window(cy, cx)] -= kernel
        cluster[cy, cx] = -np.inf
        report()
    if progress is not None:
        progress(1.0)
    return ((ranks + 0.5) / n).reshape(h, w)


# --------------------------------------------------------------------------------------------
# files and the registry
# --------------------------------------------------------------------------------------------
MASK_FILE_EXTENSIONS = (".npy", ".png", ".tif", ".tiff", ".exr", ".jpg", ".jpeg", ".pgm", ".hdr")


def _splits(n, parts):
    """``parts`` nearly equal lengths summing to ``n`` (the longer ones first)."""
    return [n // parts + (1 if k < n % parts else 0) for k in range(parts)]


def _blocks(h, w, tile):
    """Row and column lengths of the ``tile``-px blocks of an ``(H, W)`` torus (nearly equal)."""
    return _splits(h, max(1, round(h / tile))), _splits(w, max(1, round(w / tile)))


def tile_seams(size, tile, width):
    """The pixels within ``width`` px of the block seams of :func:`void_and_cluster_tiles` (blocks
    of about ``tile`` px): bool ``(H, W)``, ``width`` pixels on each side of every seam (none for a
    single block along an axis, which has no seam). The learned mask keeps its filter's output
    there only (:func:`e2e_apps.halftoning.learned.repair_region`)."""
    h, w = parse_size(size)

    def near(n, lengths):
        if len(lengths) == 1:
            return np.zeros(n, bool)
        starts = np.cumsum([0] + lengths[:-1])
        d = (np.arange(n)[:, None] - starts[None, :]) % n  # px past each seam (0: first pixel after it)
        return ((d < width) | (d >= n - width)).any(1)

    rows, cols = _blocks(h, w, tile)
    return near(h, rows)[:, None] | near(w, cols)[None, :]


def void_and_cluster_tiles(size, seed=0, tile=64, pool=None):
    """A start for the learned mask: void-and-cluster tiles, interleaved like a randomised Bayer.

    The torus is cut into about ``tile``-px blocks (nearly equal sizes for any ``H×W``). Each block
    holds one of ``pool`` void-and-cluster tiles of its size (seeded), with an independent random
    shift and symmetry (the 8 of the square for square blocks, else the 4 of the rectangle): a
    single repeated tile would repeat its amplitude spectrum, and the blocks' sum would peak, the
    more the more blocks share it. ``pool=None`` takes as many tiles as give each (tile, symmetry)
    pair about one block, and at least two (one for a single block): two tiles for up to 4×4 square
    blocks, eight for 8×8, which keeps the spectral peak below 2 as masks grow (one tile for 2×2
    blocks fails it for some seeds). The
    levels of the blocks interleave proportionally in a randomised Bayer order over the block grid:
    the pixel of rank ``r`` in its block of ``n`` pixels, block ``b`` of ``B``, gets the key
    ``(r + (bayer_rank(b) + 1/2)/B) / n``, so every level puts the same share of dots in every
    block. The seams between blocks are not blue; the learned filter repairs them. Cost: ``pool``
    void-and-cluster tiles (about 35 ms each at 64²), then linear.

    Returns exact uniform levels ``(rank + 1/2)/N`` as float64 ``(H, W)``; deterministic per seed."""
    h, w = parse_size(size)
    seed = _check_seed(seed)
    rows, cols = _blocks(h, w, tile)
    if pool is None:  # at least two tiles, and about one block per (tile, symmetry) pair
        blocks = len(rows) * len(cols)
        pool = 1 if blocks == 1 else max(2, -(-blocks // (8 if rows[0] == cols[0] else 4)))
    rng = np.random.default_rng([seed, 1])
    order = randomised_bayer((len(rows), len(cols)), seed)  # (rank + 1/2)/B per block
    tiles = {}
    key = np.empty((h, w))
    y = 0
    for i, bh in enumerate(rows):
        x = 0
        for j, bw in enumerate(cols):
            if (bh, bw) not in tiles:  # ranks 0..n-1
                tiles[bh, bw] = [np.rint(void_and_cluster((bh, bw), seed=seed * pool + k) * bh * bw - 0.5) for k in range(pool)]
            t = tiles[bh, bw][int(rng.integers(pool))]
            t = np.roll(t, (int(rng.integers(bh)), int(rng.integers(bw))), (0, 1))
            t = t[::-1] if rng.integers(2) else t
            t = t[:, ::-1] if rng.integers(2) else t
            t = t.T if bh == bw and rng.integers(2) else t
            key[y:y + bh, x:x + bw] = (t + order[i, j]) / (bh * bw)
            x += bw
        y += bh
    return rank_normalise(key)


def load_mask_file(path, max_pixels=None):
    """Load a user mask: ``.npy`` (a 2-D numeric array, read with ``allow_pickle=False``) or any
    single-channel image (a grey RGB image is accepted; alpha is ignored). The values are
    rank-normalised (:func:`rank_normalise`, ties broken in raster order), so 8- or 16-bit files
    give exact uniform levels."""
    p = os.fspath(path)
    if os.path.splitext(p)[1].lower() == ".npy":
        if os.path.isdir(p):
            raise ImageError(f"{p}: is a folder, not a mask file")
        if not os.path.isfile(p):
            raise ImageError(f"{p}: no such mask file")
        try:
            arr = np.load(p, allow_pickle=False)
        except (ValueError, OSError, EOFError) as exc:
            raise ImageError(f"{p}: not a valid .npy array ({str(exc).splitlines()[0] if str(exc) else exc})") from None
        if not isinstance(arr, np.ndarray) or arr.ndim != 2 or not np.issubdtype(arr.dtype, np.number) \
                or arr.dtype.kind == "c":
            raise InputError(f"{p}: a mask must be a 2-D real array, got shape {getattr(arr, 'shape', '?')} "
                             f"dtype {getattr(arr, 'dtype', '?')}")
        if arr.size == 0:
            raise InputError(f"{p}: empty mask array (shape {arr.shape})")
        if not np.isfinite(arr).all():
            raise InputError(f"{p}: mask has NaN/Inf values")
        return rank_normalise(arr)
    from ..io.images import read_image

    img, info = read_image(p, linear=False, max_pixels=max_pixels)
    if img.ndim == 3:
        colour = img[..., :-1] if info.alpha is not None else img
        if colour.shape[-1] == 1:
            img = colour[..., 0]
        elif np.ptp(colour, axis=-1).max() <= 1e-6:
            img = colour[..., 0]
        else:
            raise InputError(f"{p}: a mask image must be single-channel (grey), got channels "
                             f"{','.join(info.channels)} with different values")
    return rank_normalise(img)


# The default mask source: void-and-cluster until the learned mask meets its quality bar (issue 3:
# the learned mask scores 0.25 mean low-frequency leakage against V&C's 0.12).
DEFAULT_MASK = "void-and-cluster"

_ALIASES = {"vac": "void-and-cluster", "void_and_cluster": "void-and-cluster", "blue": "learned",
            "white-noise": "white", "random": "white"}


def mask_names():
    """Names :func:`load_mask` knows (besides files)."""
    return ("learned", "void-and-cluster", "bayer", "white")


_CACHE = {}
_CACHE_MAX = 8


def _learned(hw, seed):
    from . import learned

    m = learned.learned_mask(hw, seed)
    m = np.asarray(m, dtype=np.float64)
    if m.shape != hw:
        raise InputError(f"learned_mask returned shape {m.shape}, expected {hw}")
    return rank_normalise(m)


def load_mask(name_or_path, size=None, seed=0, **params):
    """Return a mask by name (``learned``, ``void-and-cluster``, ``bayer``/``bayerN``, ``white``) or
    from a file path.

    Parameters
    ----------
    name_or_path : str or os.PathLike
    size : int or (H, W), optional
        Tile size of a generated mask (default :data:`DEFAULT_MASK_SIZE`). Not allowed for files
        (their size is their own).
    seed : int
        For stochastic masks (learned, void-and-cluster, white); Bayer and files ignore it.
    params
        Extra parameters of the generator: ``sigma`` for void-and-cluster, ``order`` for Bayer.
        Unknown or unused parameters are errors.

    Returns
    -------
    float64 ndarray ``(H, W)`` in ``(0, 1)``, a fresh copy (safe to modify).
    """
    if isinstance(name_or_path, os.PathLike):
        name_or_path = os.fspath(name_or_path)
    if not isinstance(name_or_path, str) or not name_or_path:
        raise InputError(f"mask must be a name or a file path, got {name_or_path!r} "
                         f"(e.g. mask='void-and-cluster')")
    seed = _check_seed(seed)
    key = name_or_path.strip().lower()
    key = _ALIASES.get(key, key)
    order = None
    if key.startswith("bayer") and key[5:].isdigit():
        order = int(key[5:])
        key = "bayer"
    if key in mask_names():
        hw = parse_size(DEFAULT_MASK_SIZE if size is None else size)
        allowed = {"void-and-cluster": {"sigma"}, "bayer": {"order"}}.get(key, set())
        unknown = set(params) - allowed
        if unknown:
            raise InputError(f"mask {key!r} takes no parameter(s) {', '.join(sorted(unknown))}"
                             f"{'; it takes ' + ', '.join(sorted(allowed)) if allowed else ''}")
        if key == "bayer":
            if order is not None and "order" in params and params["order"] != order:
                raise InputError(f"mask {name_or_path!r} conflicts with order={params['order']!r}")
            return bayer(hw, order=params.get("order", order or 8))
        if key == "white":
            return white_noise(hw, seed)
        cache_key = (key, hw, seed, tuple(sorted(params.items())))
        if cache_key not in _CACHE:
            if key == "void-and-cluster":
                m = void_and_cluster(hw, seed=seed, **params)
            else:
                m = _learned(hw, seed)
            if len(_CACHE) >= _CACHE_MAX:
                _CACHE.pop(next(iter(_CACHE)))
            _CACHE[cache_key] = m
        return _CACHE[cache_key].copy()
    looks_like_file = os.path.sep in name_or_path or os.path.splitext(name_or_path)[1].lower() in \
        MASK_FILE_EXTENSIONS or os.path.exists(name_or_path)
    if not looks_like_file:
        raise InputError(f"unknown mask {name_or_path!r}; use one of {', '.join(mask_names())}, bayerN "
                         f"(N a power of two), or a mask file (.npy, .png, .exr, .tif)")
    if size is not None:
        raise InputError(f"size applies to generated masks only; the mask file {name_or_path} has its own size")
    if params:
        raise InputError(f"mask files take no parameters, got {', '.join(sorted(params))}")
    return load_mask_file(name_or_path)
