"""Coloured-noise points in a bounded rectangle, optionally weighted by a density map or a mask.

Colours: ``white`` is uniform random; the others come from the shipped filters ``{colour}-d2``
(:data:`NOISES`), which make toroidal patterns in ``[0, 1)²``.

Boundary handling (the non-periodic default): a filter's pattern is stationary and periodic, so a
rectangle cut out of its periodic tiling has the same density and spectrum next to the edges as in
the middle: no drop and no pile-up, because nothing near the edge is treated differently. We draw
one torus tile of side ``L = min(max(W, H), 4 min(W, H))`` (region units) holding about 10 % more
points than the rectangle needs, tile it, and keep the ``n`` points nearest the tile centre in the
rectangle's own Chebyshev norm ``max(|dx| / W, |dy| / H)``. The cut is then scaled by that radius
(a factor ≈ 0.95) to fill ``[0, W] × [0, H]`` exactly, so the count is exactly ``n`` without thinning.
Regions up to 4:1 come from a single tile (no repetition); longer ones repeat with period ``4
min(W, H)`` along the long side.

Masks, terrain footprints and density maps (weights ``w(x)`` in ``[0, 1]``) thin a denser pattern:
``M ≈ 1.05 n / mean(w)`` points are drawn as above, and the ``n`` with the smallest keys
``u_i / w(x_i)`` (``u_i`` uniform) are kept, i.e. point ``i`` survives with probability ≈ ``w(x_i)``.
Inside a binary mask this is a uniform 5 % thinning (the colour is kept, with 5 % white noise mixed
in); where a density map is low, thinning tends to white noise. So blue noise with a density map is
made adaptively instead (:func:`adaptive_points`): the ``blue-d2`` filter with a receptive field that
follows the local density (the stippling sampler), which stays blue at every density.

``min_distance`` (blue noise only) relaxes the pairs that are too close: each is pushed apart
symmetrically until every pair is at least ``min_distance`` apart, which is possible up to about
0.9 of the hexagonal packing distance ``sqrt(2 A / (√3 n))``.
"""
import math

import numpy as np

from ..core.sampling import sample
from ..errors import InputError, check_count
from ..names import NOISES, shipped
OVERSAMPLE = 1.10  # torus tile points per point needed in the rectangle
THIN_MARGIN = 1.05  # extra points drawn before thinning to a density / mask
MAX_POINTS = 1 << 21  # largest point set drawn before thinning (about a minute of filtering)
RELAX_STEPS = 200
MAX_GRID = 1 << 22  # cells of the rasterised density for adaptive blue noise


def check_noise(noise):
    """The noise colour, lower case; raise InputError unless it is known and its filter is shipped."""
    name = str(noise).strip().lower()
    if name not in NOISES:
        raise InputError(f"noise must be one of {', '.join(NOISES)}, got {noise!r} (e.g. noise='pink')")
    fid = NOISES[name]
    if fid is not None and fid not in shipped():
        raise InputError(f"noise {name!r} needs the filter {fid}, which this install does not ship; "
                         f"available colours: {', '.join(available_noises())}")
    return name


def available_noises():
    """Colours whose filter is shipped (always including white)."""
    ids = shipped()
    return [c for c, f in NOISES.items() if f is None or f in ids]


def torus_points(n, noise, seed=0, device="cpu"):
    """``n`` points ``(n, 2)`` float64 in ``[0, 1)²`` (periodic) with the given noise colour."""
    n = check_count("n", n)
    noise = check_noise(noise)
    if NOISES[noise] is None:
        return np.random.default_rng(seed).random((n, 2))
    return sample(n, NOISES[noise], seed=seed, device=device)


MAX_ASPECT = 1e4  # longest over shortest side of a region


def check_region(region):
    """``(W, H)`` as positive finite floats."""
    try:
        w, h = (float(v) for v in region)
    except (TypeError, ValueError):
        raise InputError(f"region must be two numbers (W, H), got {region!r} (e.g. region=(2.0, 1.0))") from None
    if not (math.isfinite(w) and math.isfinite(h) and w > 0 and h > 0 and math.isfinite(w * h) and w * h > 0):
        raise InputError(f"region sides must be positive and finite, got {region!r} (e.g. region=(2.0, 1.0))")
    if max(w, h) > MAX_ASPECT * min(w, h):
        raise InputError(f"region {w:g} x {h:g} is too elongated (aspect ratio {max(w, h) / min(w, h):.3g}; at most "
                         f"{MAX_ASPECT:g}, as the pattern is tiled over it); split it into shorter pieces")
    return w, h


def rectangle_points(n, noise, region, seed=0, device="cpu"):
    """Exactly ``n`` points ``(n, 2)`` strictly inside ``[0, W] × [0, H]``, cut from the periodic
    tiling of one torus pattern (see the module docstring): no density change near the edges."""
    n = check_count("n", n)
    width, height = check_region(region)
    side = min(max(width, height), 4 * min(width, height))
    half = np.array([width, height]) / 2
    extra = 1.0
    for attempt in range(8):
        m = math.ceil(OVERSAMPLE * extra * n * side * side / (width * height)) + 8
        tile = torus_points(m, noise, seed=seed + 7919 * attempt, device=device) * side - side / 2
        reach = 1.5 * half  # cover cuts up to 1.5 times the rectangle
        kx, ky = (int(math.ceil(r / side - 0.5)) for r in reach)
        shifts = np.stack(np.meshgrid(np.arange(-kx, kx + 1), np.arange(-ky, ky + 1)), -1).reshape(-1, 2) * side
        pts = (tile[None] + shifts[:, None]).reshape(-1, 2)
        t = np.max(np.abs(pts) / half, axis=1)
        if len(t) > n:
            order = np.argpartition(t, n)[:n + 1]
            order = order[np.argsort(t[order])]
            t_cut = max(0.5 * (t[order[n - 1]] + t[order[n]]), t[order[n - 1]] * (1 + 1e-12))  # ties: copies
            if t_cut <= 1.5:
                return pts[order[:n]] / t_cut + half
        extra *= 1.5
    raise InputError(f"could not fit n={n} points in region {region!r}")  # pragma: no cover - unreachable


def sample_weights(image, xy, region, nearest=False):
    """Values of ``image`` ``(rows, cols)`` at plane points ``xy`` ``(n, 2)``; the image covers
    ``[0, W] × [0, H]`` seen from above (row 0 at ``y = H``). Bilinear, or nearest for masks."""
    rows, cols = image.shape
    width, height = region
    c = xy[:, 0] / width * cols - 0.5
    r = (height - xy[:, 1]) / height * rows - 0.5
    from scipy import ndimage

    return ndimage.map_coordinates(image, [r, c], order=0 if nearest else 1, mode="nearest")


def weighted_points(n, noise, region, weights, fill, seed=0, device="cpu", periodic=False, what="density"):
    """Exactly ``n`` points in the region, thinned with probability ≈ ``weights(xy)``.

    ``weights`` maps ``(m, 2)`` plane points to ``(m,)`` values in ``[0, 1]``; ``fill`` is their mean
    over the region (it sets how many points are drawn before thinning)."""
    if fill <= 0:
        raise InputError(f"{what} is empty (all zero): nothing to place on; give an image with white where "
                         f"objects go")
    rng = np.random.default_rng([seed, 1])
    m = n * THIN_MARGIN / fill
    for _ in range(6):
        m_int = int(math.ceil(m)) + 8
        if m_int > MAX_POINTS:
            raise InputError(f"{what} covers {100 * fill:.3g} % of the region: n={n} would need {m_int} points "
                             f"before thinning (limit {MAX_POINTS}); use a larger {what} area or fewer points")
        if periodic:
            pts = torus_points(m_int, noise, seed=seed, device=device) * np.asarray(region)
        else:
            pts = rectangle_points(m_int, noise, region, seed=seed, device=device)
        w = np.clip(weights(pts), 0.0, 1.0)
        keys = np.full(len(pts), np.inf)
        ok = w > 0
        keys[ok] = rng.random(int(ok.sum())) / w[ok]
        if ok.sum() >= n:
            return pts[np.sort(np.argpartition(keys, n - 1)[:n])]
        m *= 1.5
    raise InputError(f"could not place n={n} points in the {what}")  # pragma: no cover - guarded above


def adaptive_points(n, region, weights, fill, seed=0, device="cpu"):
    """Exactly ``n`` blue-noise points in the region whose spacing follows ``weights`` (as in
    :func:`weighted_points`): the weights are rasterised on a grid of near-square cells of a quarter
    of the spacing at the densest (at most ``MAX_GRID`` cells) and sampled with
    :func:`e2e_apps.stippling.adaptive_sample`, the ``blue-d2`` filter with a local receptive field."""
    from ..core.adaptive import adaptive_sample

    width, height = region
    spacing = math.sqrt(width * height * fill / n)  # the spacing where the weight is 1 (the densest)
    cell = max(spacing / 4, math.sqrt(width * height / MAX_GRID))
    cols, rows = max(1, round(width / cell)), max(1, round(height / cell))
    x = (np.arange(cols) + 0.5) / cols * width
    y = height - (np.arange(rows) + 0.5) / rows * height
    gx, gy = np.meshgrid(x, y)
    grid = np.clip(weights(np.stack([gx.ravel(), gy.ravel()], -1)), 0, 1).reshape(rows, cols)
    pix = adaptive_sample(grid, n, seed=seed, device=device)
    return np.column_stack([pix[:, 0] / cols * width, height - pix[:, 1] / rows * height])


def packing_distance(n, area):
    """Hexagonal packing distance ``sqrt(2 A / (√3 n))``: no ``n`` points in area ``A`` can all be
    farther apart than about this."""
    return math.sqrt(2.0 * area / (math.sqrt(3.0) * n))


def enforce_min_distance(xy, distance, region, periodic=False, allowed=None):
    """Push apart every pair closer than ``distance`` (region units) until none is left.

    ``allowed(xy) -> bool (n,)`` vetoes moves (e.g. out of a mask). Raises InputError when the
    relaxation cannot reach the distance (too dense)."""
    from scipy.spatial import cKDTree

    xy = np.array(xy, dtype=np.float64)
    size = np.asarray(region, dtype=np.float64)
    eps = 1e-9 * size
    for _ in range(RELAX_STEPS):
        tree = cKDTree(np.mod(xy, size), boxsize=size) if periodic else cKDTree(xy)
        pairs = tree.query_pairs(distance, output_type="ndarray")
        if len(pairs) == 0:
            return xy
        i, j = pairs[:, 0], pairs[:, 1]
        diff = xy[j] - xy[i]
        if periodic:
            diff -= size * np.round(diff / size)
        dist = np.linalg.norm(diff, axis=1)
        tiny = dist < 1e-12
        diff[tiny], dist[tiny] = [1.0, 0.0], 1.0  # coincident: any direction
        push = ((1.02 * distance - dist) / (2 * dist))[:, None] * diff
        delta = np.zeros_like(xy)
        np.add.at(delta, i, -push)
        np.add.at(delta, j, push)
        new = np.mod(xy + delta, size) if periodic else np.clip(xy + delta, eps, size - eps)
        if allowed is not None:
            keep = allowed(new)
            new[~keep] = xy[~keep]
        xy = new
    raise InputError(f"min_distance={distance:g} cannot be reached with n={len(xy)} in this region; at this "
                     f"density use at most about {0.9:.1f} x the packing distance, i.e. min_distance <= "
                     f"{0.9 * packing_distance(len(xy), float(np.prod(size))):.4g}")
