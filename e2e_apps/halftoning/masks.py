"""Dither masks (threshold arrays): one interface for every mask source.

A *mask* is a float array ``(H, W)`` with values in ``(0, 1)``; ordered dithering turns a pixel on
where the image value exceeds the (tiled) mask value. Every generator here returns masks whose
values are *exact uniform levels* ``(rank + 0.5) / N`` (:func:`rank_normalise`), so every grey level
is reproduced with the right number of dots; masks are toroidal, so they tile seamlessly.

Sources (:func:`load_mask` is the name -> factory registry):

``void-and-cluster``   Ulichney's void-and-cluster (:mod:`.vac`, compiled), the default. Sigma 1.5
                       masks of 64², 128², 256² and 512² for seed 0 are shipped and load at once
                       (:func:`shipped_mask`; the same arrays :func:`void_and_cluster` makes); other
                       sizes, seeds and sigmas are made on demand; ``blur=...`` makes the mask
                       matched to a blur (:func:`e2e_apps.halftoning.viewer.matched_mask`)
``learned``            the trained gridded point-pattern filter (:mod:`e2e_apps.halftoning.learned`)
``bayer`` / ``bayerN`` recursive Bayer index matrix of order N (default 8), tiled (:func:`bayer`)
``white``              a seeded random permutation: white noise (:func:`white_noise`)
a file                 ``.npy`` or any image OpenImageIO reads; rank-normalised (:func:`load_mask_file`)

Sizes are ``int`` (square) or ``(H, W)`` in numpy order; ``seed`` makes stochastic masks
reproducible without touching any global RNG.

>>> from e2e_apps.halftoning.vac import void_and_cluster
>>> m = void_and_cluster(16, seed=1)
>>> sorted((m * 256 - 0.5).round().astype(int).ravel().tolist()) == list(range(256))
True
>>> bayer_matrix(2).tolist()
[[0, 2], [3, 1]]
"""
import hashlib
import json
import os
from pathlib import Path

import numpy as np

from ..errors import ImageError, InputError
from ..names import DEFAULT_MASK, DEFAULT_MASK_SIZE, MASKS, mask_name, resolve
from .levels import _check_seed, parse_size, rank_normalise

__all__ = ["bayer_matrix", "bayer", "white_noise", "shipped_mask", "SHIPPED_SIZES",
           "load_mask_file", "load_mask", "mask_names", "DEFAULT_MASK", "DEFAULT_MASK_SIZE"]


def __getattr__(name):  # void_and_cluster (numba) is imported when first asked for
    if name == "void_and_cluster":
        from .vac import void_and_cluster

        return void_and_cluster
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
# shipped void-and-cluster masks
# --------------------------------------------------------------------------------------------
SHIPPED_SIZES = (64, 128, 256, 512)  #: square sizes of the shipped sigma 1.5 masks (seed 0)
SHIPPED_FILE = "masks-vac-s1.5.v1.npz"  #: in filters/: arrays r64 .. r512 of ranks (uint16/uint32)
SHIPPED_SIGMA = 1.5
_SHIPPED = {}


def shipped_mask(size):
    """The shipped void-and-cluster mask (sigma 1.5, seed 0) of ``size`` in :data:`SHIPPED_SIZES`
    (``scripts/make_masks.py`` writes them; the manifest's ``masks`` entry holds the hash and
    metrics), or ``None`` if that size is not shipped or the file is absent. A fresh float64 copy."""
    hw = parse_size(size)
    if hw[0] != hw[1] or hw[0] not in SHIPPED_SIZES:
        return None
    if "path" not in _SHIPPED:  # (not through core.files: that loads torch)
        here = Path(__file__).resolve().parents[1]
        folder = next((f for f in (here.parent / "filters", here / "filters") if (f / "manifest.json").is_file()), None)
        path = None if folder is None else folder / SHIPPED_FILE
        masks = [] if folder is None else json.loads((folder / "manifest.json").read_text()).get("masks", [])
        entry = next((e for e in masks if e["file"] == SHIPPED_FILE), None)
        if entry is not None and path.is_file() and hashlib.sha256(path.read_bytes()).hexdigest() != entry["sha256"]:
            raise ImageError(f"shipped mask file {path} fails its sha256 check (tampered or corrupt); reinstall it")
        _SHIPPED["path"] = path if entry is not None and path.is_file() else None
    if _SHIPPED["path"] is None:
        return None
    if hw[0] not in _SHIPPED:
        with np.load(_SHIPPED["path"], allow_pickle=False) as data:
            _SHIPPED[hw[0]] = data[f"r{hw[0]}"] if f"r{hw[0]}" in data.files else None
    ranks = _SHIPPED[hw[0]]
    if ranks is None:
        return None
    return (ranks.astype(np.float64) + 0.5) / ranks.size


# --------------------------------------------------------------------------------------------
# files and the registry
# --------------------------------------------------------------------------------------------
MASK_FILE_EXTENSIONS = (".npy", ".png", ".tif", ".tiff", ".exr", ".jpg", ".jpeg", ".pgm", ".hdr")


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


_CACHE = {}
_CACHE_MAX = 8


def mask_names():
    """Names :func:`load_mask` knows (besides files): :data:`e2e_apps.names.MASKS`."""
    return tuple(MASKS)


# The generators of e2e_apps.names.MASKS: f(shape (H, W), seed, **params) -> (H, W) mask

def generate_bayer(hw, seed=0, order=8):
    """Bayer (``seed`` unused)."""
    return bayer(hw, order=order)


def generate_learned(hw, seed=0):
    """The learned mask (:mod:`.learned`), rank-normalised."""
    from . import learned

    return rank_normalise(np.asarray(learned.learned_mask(hw, seed), dtype=np.float64))


def generate_vac(hw, seed=0, sigma=SHIPPED_SIGMA, blur=None):
    """Void-and-cluster: the shipped mask where one is (seed 0, sigma 1.5), the mask matched to
    ``blur`` if given, else :func:`void_and_cluster`."""
    if blur is not None:
        from .viewer import matched_mask

        return matched_mask(hw, blur, seed=seed)
    m = shipped_mask(hw) if seed == 0 and sigma == SHIPPED_SIGMA else None
    if m is not None:
        return m
    from .vac import void_and_cluster

    return void_and_cluster(hw, seed=seed, sigma=sigma)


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
        Extra parameters of the generator: ``sigma`` (the Gaussian energy kernel, px) or ``blur``
        (a blur spec or kernel, :func:`e2e_apps.halftoning.blur.parse_blur`: the mask matched to it)
        for void-and-cluster, ``order`` for Bayer. Unknown or unused parameters are errors.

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
    key, order = mask_name(name_or_path)
    if key is not None:
        hw = parse_size(DEFAULT_MASK_SIZE if size is None else size)
        factory, allowed = MASKS[key]
        unknown = set(params) - set(allowed)
        if unknown:
            raise InputError(f"mask {key!r} takes no parameter(s) {', '.join(sorted(unknown))}"
                             f"{'; it takes ' + ', '.join(sorted(allowed)) if allowed else ''}")
        if order is not None:
            if "order" in params and params["order"] != order:
                raise InputError(f"mask {name_or_path!r} conflicts with order={params['order']!r}")
            params = {**params, "order": order}
        if "sigma" in params and "blur" in params:
            raise InputError("give sigma or blur, not both (blur makes the mask matched to that blur)")
        if params.get("blur") is not None and not isinstance(params["blur"], str):
            blur = np.asarray(params["blur"], dtype=np.float64)  # an array: cache by its bytes
            params = {"blur": blur}
            cache_key = (key, hw, seed, "blur", blur.shape, blur.tobytes())
        else:
            cache_key = (key, hw, seed, tuple(sorted(params.items())))
        if cache_key not in _CACHE:
            m = np.asarray(resolve(factory)(hw, seed, **params), dtype=np.float64)
            if m.shape != hw:
                raise InputError(f"mask {key!r} came out with shape {m.shape}, expected {hw}")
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
