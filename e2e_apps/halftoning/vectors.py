"""Vector-valued dither masks: per-pixel 2-D vectors, angles and unit 3-D vectors, blue in space.

FAST's one-frame measures (:func:`.stmetrics.vector_error`) binarise the values by a random
Heaviside function per stratum. Averaged over those functions, the pair term of the filtered error
has a closed form, as the scalar one has (:mod:`.viewer`): the error falls as

    E(v) = Σ_{i,j} A_s(x_i − x_j) · ρ(v_i, v_j)

rises, with ``ρ`` the distance the measure sees: a half-plane of uniform direction and offset puts
two points on opposite sides with probability ``∝ |v_i − v_j|`` (``vec2``: the Euclidean distance),
a half-circle of uniform rotation ``∝`` the circular distance of the angles (``circle``), a plane
through the origin with uniform normal ``∝`` the angle between the unit vectors (``sphere``,
``hemisphere-cosine``).

The mask starts from independent blur-matched scalar masks, one per coordinate of an area-preserving
map from the square (``vec2``: ``(u, v)``; ``circle``: the angle ``2π u``; ``sphere``: ``z = 1 − 2u``,
``φ = 2π v``; ``hemisphere-cosine``: ``z = √(1 − u)``, ``φ = 2π v``, Malley's map), so that every
coordinate holds exact stratified levels. Simulated annealing then swaps whole vectors between
pixels (:func:`anneal_vectors`): a permutation of the vectors keeps every marginal exact.

Returned as ``(H, W, C)`` float64 in ``[−1, 1]``: ``vec2`` uniform on ``[−1, 1)²`` (the levels
``2 (rank + ½)/N − 1`` per component); ``circle`` unit vectors ``(cos, sin)`` of stratified angles;
``sphere`` and ``hemisphere-cosine`` unit vectors ``(x, y, z)``.
"""
import math

import numba
import numpy as np

from ..errors import InputError
from .levels import _check_seed, parse_size

__all__ = ["VECTOR_KINDS", "vector_mask", "vector_stack", "pair_energy", "to_measure"]

VECTOR_KINDS = ("vec2", "circle", "sphere", "hemisphere-cosine")
_CODE = {"vec2": 0, "circle": 1, "sphere": 2, "hemisphere-cosine": 2}
SWEEPS = 1500  #: annealing sweeps (each tries one swap per pixel)
MOVE_RADIUS = 10  #: swaps are between pixels at most this far apart (px)
TEMPERATURE = 0.1  #: the starting temperature relative to the window's total weight


@numba.njit(cache=True, inline="always")
def _rho(code, a, b):  # pragma: no cover (compiled)
    if code == 0:
        return math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2)
    if code == 1:
        d = abs(a[0] - b[0])
        return min(d, 1.0 - d)
    c = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    return math.acos(max(-1.0, min(1.0, c)))


@numba.njit(cache=True)
def _vec_sweeps(v, w, nb, a, moy, mox, code, sweeps, seed, temp0):  # pragma: no cover (compiled)
    """Annealed swaps of whole vectors ``v`` (N, C) (rows of width ``w``) in place: every pixel, in
    a random order per sweep, tries a swap with the pixel at a random move offset ``(moy, mox)``;
    ``nb`` (N, K) the pixels at the window offsets of weights ``a``. Cubic cooling from ``temp0``,
    the last sweep greedy."""
    np.random.seed(seed)
    n = v.shape[0]
    h = n // w
    kept = 0
    for it in range(sweeps):
        temp = temp0 * (1.0 - it / max(sweeps - 1, 1)) ** 3
        order = np.random.permutation(n)
        for s in range(n):
            p = order[s]
            o = np.random.randint(moy.size)
            q = ((p // w + moy[o]) % h) * w + (p % w + mox[o]) % w
            d = 0.0
            for k in range(a.size):
                j = nb[p, k]
                if j != p and j != q:
                    d += a[k] * (_rho(code, v[q], v[j]) - _rho(code, v[p], v[j]))
                j = nb[q, k]
                if j != p and j != q:
                    d += a[k] * (_rho(code, v[p], v[j]) - _rho(code, v[q], v[j]))
            if d > 1e-12 or (temp > 0 and np.random.random() < math.exp(d / temp)):
                for c in range(v.shape[1]):
                    v[p, c], v[q, c] = v[q, c], v[p, c]
                kept += 1
    return kept


def _coords(kind, u, w):
    """The energy's coordinates from stratified levels ``u``, ``w`` (N,) of the square."""
    if kind == "vec2":
        return np.stack([u, w], 1)
    if kind == "circle":
        return u[:, None].copy()
    z = 1.0 - 2.0 * u if kind == "sphere" else np.sqrt(1.0 - u)
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = 2.0 * np.pi * w
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], 1)


def _output(kind, c):
    if kind == "vec2":
        return 2.0 * c - 1.0
    if kind == "circle":
        return np.stack([np.cos(2 * np.pi * c[:, 0]), np.sin(2 * np.pi * c[:, 0])], 1)
    return c


def pair_energy(values, kind, blur):
    """``E`` (module docstring) of ``(H, W, C)`` values as :func:`vector_mask` returns them."""
    from .spacetime import spatial_window

    v = np.asarray(values, dtype=np.float64)
    hw = v.shape[:2]
    c = v.reshape(-1, v.shape[2])
    if kind == "vec2":
        c = (c + 1.0) / 2.0
    if kind == "circle":
        c = (np.arctan2(c[:, 1], c[:, 0]) / (2 * np.pi)) % 1.0
        c = c[:, None]
    oy, ox, a = spatial_window(blur, hw)
    from .spacetime import _neighbours

    nb = _neighbours(hw, oy, ox)
    code = _CODE[kind]
    return float(sum(a[k] * _rho_np(code, c, c[nb[:, k]]).sum() for k in range(a.size)))


def _rho_np(code, x, y):
    if code == 0:
        return np.sqrt(((x - y) ** 2).sum(1))
    if code == 1:
        d = np.abs(x[:, 0] - y[:, 0])
        return np.minimum(d, 1.0 - d)
    return np.arccos(np.clip((x * y).sum(1), -1.0, 1.0))


def to_measure(values, kind):
    """The values as FAST's measure takes them (:func:`.stmetrics.vector_error`): ``circle`` as
    the angle / π in ``[−1, 1)``, the others as they are."""
    v = np.asarray(values, dtype=np.float64)
    if kind == "circle":
        return (np.arctan2(v[..., 1], v[..., 0]) / np.pi)[..., None]
    return v


def vector_mask(size, kind, blur="gaussian:1.0", seed=0, sweeps=SWEEPS, progress=False):
    """A vector-valued dither mask of ``kind`` (:data:`VECTOR_KINDS`) made for the spatial ``blur``
    (module docstring). float64 ``(H, W, C)``; same seed, same mask."""
    from .spacetime import _moves, _neighbours, spatial_window
    from .viewer import matched_mask

    if kind not in VECTOR_KINDS:
        raise InputError(f"vector kind must be one of {', '.join(VECTOR_KINDS)}, got {kind!r}")
    hw = parse_size(size)
    seed = _check_seed(seed)
    u = matched_mask(hw, blur, seed=2 * seed).ravel()
    w = matched_mask(hw, blur, seed=2 * seed + 1).ravel() if kind != "circle" else u
    c = np.ascontiguousarray(_coords(kind, u, w))
    oy, ox, a = spatial_window(blur, hw)
    nb = _neighbours(hw, oy, ox)
    moy, mox = _moves(MOVE_RADIUS)
    _vec_sweeps(c, hw[1], nb, a, moy, mox, _CODE[kind], int(sweeps), seed, TEMPERATURE * float(a.sum()) / 100.0)
    return _output(kind, c).reshape(hw + (-1,))


def vector_stack(size, frames, kind, blur="gaussian:1.0", temporal="none", seed=0, progress=False):
    """``frames`` vector masks of ``kind`` as ``(T, H, W, C)``, frame ``k`` seeded ``seed·T + k``:
    made frame by frame so far, so ``temporal`` must be ``none`` when ``frames > 1``."""
    from tqdm import tqdm

    from .spacetime import parse_temporal

    if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or not 1 <= frames <= 4096:
        raise InputError(f"frames must be an integer in 1..4096, got {frames!r} (e.g. frames=64)")
    if kind not in VECTOR_KINDS:
        raise InputError(f"vector kind must be one of {', '.join(VECTOR_KINDS)}, got {kind!r}")
    if parse_temporal(temporal)[0] != "none" and frames > 1:
        raise InputError(f"values={kind!r} masks are made frame by frame so far: give temporal='none' "
                         f"(independent frames) or frames=1, got temporal={temporal!r}")
    seed = _check_seed(seed)
    return np.stack([vector_mask(size, kind, blur=blur, seed=seed * int(frames) + k)
                     for k in tqdm(range(int(frames)), desc="vector mask", unit="frame", disable=not progress,
                                   leave=False)])
