"""Stippling: blue-noise dots that follow an image's tone (or a density map).

The dots come from :func:`e2e_apps.core.adaptive.adaptive_sample`: stratified points warped
through the density's inverse CDF, then the ``blue-d2`` filter with a reach that follows the local
density, with a mirrored margin of ghost points at the image's edges (see that module).

Stipples (:func:`stipple`): the density is the darkness ``1 - L`` of the linear luminance (or a
separate density map) raised to ``gamma``. *Tone-matched* dots make each dot's disc cover the
darkness of its own share of the image: ``π r_i² = t_i A_i`` with ``A_i = Σρ / (n ρ_i)`` the area
per dot and ``t_i`` the darkness at the dot. For ``gamma = 1`` (density ∝ darkness) every dot gets
the same radius ``sqrt(Σt / (π n))``.

Refinement (:func:`refine_dots`, ``REFINE_STEPS`` by default): gradient steps on the blurred error
between the dots and the density, ``E = ∫ (Σ_j G_{σ_j}(y - x_j) - ρ(y))² dy`` with Gaussians
whose width ``σ_j`` is ``REFINE_SIGMA`` local spacings. Starting from the filter's blue noise, they
line the dots up along edges and make flat tones more regular (what Lloyd's centroids do), at a
fraction of the cost of Lloyd iterations.
"""
import warnings

import numba
import numpy as np

from .core.cells import cell_sort
from .core.adaptive import DENSITY_FLOOR, SPACING_BLUR, adaptive_sample, check_density, gaussian_blur, progress
from .errors import InputError

__all__ = ["adaptive_sample", "stipple", "refine_dots", "tone_radii", "render_dots", "order_path", "path_length",
           "darkness"]

REFINE_STEPS = 20  # default gradient steps of the refinement
REFINE_SIGMA = 0.35  # width of each dot's Gaussian in the refinement, in local dot spacings
REFINE_NEIGHBOURS = 12  # nearest dots that each dot sees in the refinement
REFINE_RATE = 1.0  # fraction of the Newton step taken
REFINE_REFRESH = 4  # steps between neighbour searches

PAPER = 1e-6  # darkness below this is paper (float32 rounding of white, e.g. after sRGB decoding)
LUMA = (0.2126, 0.7152, 0.0722)  # Rec. 709 luminance weights, for linear RGB


def darkness(image, invert=False):
    """Ink coverage wanted per pixel, ``(H, W)`` in ``[0, 1]``, from an image in linear light.

    ``image``: ``(H, W)`` grey, ``(H, W, 2)`` grey + alpha, ``(H, W, 3)`` RGB or ``(H, W, 4)``
    RGBA, values in ``[0, 1]``. Colour becomes Rec. 709 luminance ``L``; transparent pixels are
    paper (no ink). Returns ``(1 - L) · alpha``, or ``L · alpha`` with ``invert`` (white dots on
    black); values below ``PAPER`` count as 0."""
    a = np.asarray(image, dtype=np.float64)
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or a.shape[-1] not in (1, 2, 3, 4) or 0 in a.shape:
        raise InputError(f"image must have shape (H, W) or (H, W, C) with C in 1..4, got {np.shape(image)}")
    if not np.all(np.isfinite(a)):
        raise InputError("image has NaN/Inf values; replace them first (e.g. np.nan_to_num)")
    alpha = a[..., -1] if a.shape[-1] in (2, 4) else 1.0
    colour = a[..., :-1] if a.shape[-1] in (2, 4) else a
    lum = colour[..., 0] if colour.shape[-1] == 1 else colour @ np.asarray(LUMA)
    lum = np.clip(lum, 0.0, 1.0)
    ink = np.clip((lum if invert else 1.0 - lum) * alpha, 0.0, 1.0)
    ink[ink < PAPER] = 0.0
    return ink


def _at(grid, pts):
    """Values of ``grid`` ``(H, W)`` at the pixels holding ``pts`` ``(N, 2)`` (x, y)."""
    h, w = grid.shape
    j = np.clip(pts[:, 0].astype(np.int64), 0, w - 1)
    i = np.clip(pts[:, 1].astype(np.int64), 0, h - 1)
    return grid[i, j]


def tone_radii(points, tone, density):
    """Tone-matched dot radii in pixels, ``(N,)``: ``π r_i² = t_i A_i`` with ``A_i = Σρ / (N ρ_i)``
    the image area per dot where the points follow ``density`` ``ρ`` and ``t`` is the ink
    coverage wanted (both ``(H, W)``, read at the dot's pixel). ``ρ`` is floored at
    ``DENSITY_FLOOR`` times its mean, as for the spacing."""
    rho = np.asarray(density, dtype=np.float64)
    n = len(points)
    rho_i = np.maximum(_at(rho, points), DENSITY_FLOOR * rho.mean())
    area = rho.sum() / (n * rho_i)
    return np.sqrt(_at(np.asarray(tone, dtype=np.float64), points) * area / np.pi)


def _downsample(a):
    """2 × 2 block means of ``a`` ``(H, W)`` (an odd last row or column is repeated)."""
    a = np.pad(a, ((0, a.shape[0] % 2), (0, a.shape[1] % 2)), mode="edge")
    return 0.25 * (a[0::2, 0::2] + a[1::2, 0::2] + a[0::2, 1::2] + a[1::2, 1::2])


def _gradient_pyramid(rho, sigmas):
    """For each blur ``σ`` in ``sigmas`` (pixels, increasing): ``(f, ∂x, ∂y)``, the gradient of
    ``G_σ * rho`` (reflected at the edges) per input pixel, sampled on a grid ``f`` times coarser
    than ``rho`` (``f`` a power of 2 with ``σ / f`` in [2, 4), or 1). O(HW) in all."""
    out, coarse, f = [], rho, 1
    for s in sigmas:
        while s / f >= 4 and min(coarse.shape) > 8:
            coarse, f = _downsample(coarse), 2 * f
        b = gaussian_blur(coarse, s / f, mode="reflect")
        gy, gx = (np.gradient(b, axis=a) if b.shape[a] > 1 else np.zeros_like(b) for a in (0, 1))  # 1-px sides
        out.append((f, gx / f, gy / f))
    return out


def _sample(grid, pts, f=1):
    """Bilinear values of ``grid`` ``(H, W)`` (pixel centres at ``(k + 1/2) f``) at ``pts`` ``(N, 2)``
    (x, y), the edge values continued beyond the centres of the outer pixels."""
    h, w = grid.shape
    y, x = np.clip(pts[:, 1] / f - 0.5, 0, h - 1), np.clip(pts[:, 0] / f - 0.5, 0, w - 1)
    y0, x0 = np.minimum(y.astype(np.int64), max(h - 2, 0)), np.minimum(x.astype(np.int64), max(w - 2, 0))
    y1, x1 = np.minimum(y0 + 1, h - 1), np.minimum(x0 + 1, w - 1)
    ty, tx = y - y0, x - x0
    return ((grid[y0, x0] * (1 - tx) + grid[y0, x1] * tx) * (1 - ty)
            + (grid[y1, x0] * (1 - tx) + grid[y1, x1] * tx) * ty)


def _cell_grid(points, cell):
    """``points`` ``(N, 2)`` sorted into ``cell``-wide cells over their bounding box
    (:func:`~e2e_apps.core.cells.cell_sort`, row-major, x slowest): ``order``, ``start``, the cells
    per axis ``nc`` and the grid's sides ``nc · cell`` (a point's cell is ``int((p - lo) / side · nc)``)."""
    lo, span = points.min(axis=0), np.ptp(points, axis=0)
    nc = (span / cell).astype(np.int64) + 1
    side = nc * cell
    return (*cell_sort((points - lo) / side, nc), nc, side)


@numba.njit(cache=True)
def _ring_search(data, order, start, nx, ny, lo, side, cell, queries, k, out):  # pragma: no cover (compiled)
    """For each query, the ``k`` nearest points of ``data`` into ``out`` ``(Q, k)``, nearest first
    (ties: the first met): rings of grid cells around the query's cell, until the ``k``-th
    distance is within the scanned rings. ``order``/``start``: the points sorted by cell (CSR)."""
    best_d = np.empty(k)
    best_i = np.empty(k, np.int64)
    for a in range(queries.shape[0]):
        qx, qy = queries[a, 0], queries[a, 1]
        cx = min(max(int((qx - lo[0]) / side[0] * nx), 0), nx - 1)  # as cell_sort bins the points
        cy = min(max(int((qy - lo[1]) / side[1] * ny), 0), ny - 1)
        best_d[:] = np.inf
        best_i[:] = -1
        r = 0
        while True:
            for gx in range(max(cx - r, 0), min(cx + r, nx - 1) + 1):
                step = 1 if (gx == cx - r or gx == cx + r) else max(2 * r, 1)  # the ring only
                for gy in range(cy - r, cy + r + 1, step):
                    if gy < 0 or gy >= ny:
                        continue
                    c = gx * ny + gy
                    for s in range(start[c], start[c + 1]):
                        j = order[s]
                        dx, dy = data[j, 0] - qx, data[j, 1] - qy
                        d2 = dx * dx + dy * dy
                        if d2 < best_d[k - 1]:
                            b = k - 1
                            while b > 0 and best_d[b - 1] > d2:
                                best_d[b], best_i[b] = best_d[b - 1], best_i[b - 1]
                                b -= 1
                            best_d[b], best_i[b] = d2, j
            if best_i[k - 1] >= 0 and best_d[k - 1] <= (r * cell) ** 2 or (r >= nx and r >= ny):
                break
            r += 1
        out[a] = best_i


def nearest(data, queries, k):
    """Indices ``(Q, k)`` int64 of the ``k`` points of ``data`` ``(M, 2)`` nearest each of
    ``queries`` ``(Q, 2)``, nearest first (a cell grid of about 4 points per cell, O(k) per query on
    evenly spread points). ``k <= M``."""
    data, queries = np.ascontiguousarray(data, dtype=np.float64), np.ascontiguousarray(queries, dtype=np.float64)
    span = np.ptp(data, axis=0)
    cell = max(2.0 * float(np.sqrt(max(span[0], 1e-300) * max(span[1], 1e-300) / len(data))),
               float(span.max()) / 4096, 1e-300)  # at most 4096 cells per side
    order, start, (nx, ny), side = _cell_grid(data, cell)
    out = np.empty((len(queries), k), np.int64)
    _ring_search(data, order, start, nx, ny, data.min(axis=0), side, cell, queries, int(k), out)
    return out


def _mirrors(p, w, h, cut):
    """Ghosts for the dots ``p`` ``(N, 2)`` within ``cut`` of an edge: reflected across it, so that
    they stand for the image continued by reflection. Returns ``(src, sign, offset)``: ghost
    ``k`` is ``p[src[k]] * sign[k] + offset[k]``; the first ``N`` are the dots themselves."""
    src, sign, offset = [np.arange(len(p))], [np.ones((len(p), 2))], [np.zeros((len(p), 2))]
    for axis, size in ((0, w), (1, h)):
        for low in (True, False):
            sel = np.flatnonzero(p[:, axis] < cut if low else p[:, axis] > size - cut)
            sg, off = np.ones((len(sel), 2)), np.zeros((len(sel), 2))
            sg[:, axis] = -1
            off[:, axis] = 0 if low else 2 * size
            src.append(sel)
            sign.append(sg)
            offset.append(off)
    return np.concatenate(src), np.concatenate(sign), np.concatenate(offset)


def refine_dots(points, density, steps=REFINE_STEPS, sigma=REFINE_SIGMA, quiet=True):
    """Move dots to lower their blurred error against a density.

    The energy is ``E = ∫ (Σ_j G_j(y - x_j) - ρ(y))² dy`` over the image (reflected at its edges),
    with ``ρ`` scaled to hold one unit per dot and ``G_j`` a normalised Gaussian of width
    ``σ_j = sigma · h_j``, ``h_j = (ρ(x_j))^(-1/2)`` the local dot spacing (``ρ`` blurred and floored
    as for :func:`adaptive_sample`). Its gradient for dot ``i`` pulls it up ``∇(G_i * ρ)`` and
    pushes it from its ``REFINE_NEIGHBOURS`` nearest neighbours with Gaussians of width
    ``sqrt(σ_i² + σ_j²)``. Each step moves every dot by ``REFINE_RATE`` times its gradient over the
    diagonal curvature ``Σ_j G_ij / (σ_i² + σ_j²)``, at most half a local spacing, and refuses
    moves deeper into paper white (density below ``DENSITY_FLOOR`` times its mean). Dots near the
    image's edges see mirrored ghosts. Deterministic.

    Parameters
    ----------
    points : array ``(N, 2)``, pixel coordinates ``(x, y)`` inside ``[0, W) × [0, H)``.
    density : array ``(H, W)``, non-negative (the density the dots follow).
    steps : int, ``>= 0``
    sigma : float, ``> 0``, the Gaussians' width in local spacings.
    quiet : bool, False: a progress bar over the steps.

    Returns
    -------
    ndarray float64 ``(N, 2)``, pixel coordinates inside the image.

    Cost: O(N · REFINE_NEIGHBOURS) per step, plus O(HW) once.
    """
    p = np.array(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or not np.all(np.isfinite(p)):
        raise InputError(f"points must be a finite (N, 2) array of pixel coordinates, got shape {np.shape(points)}")
    rho = check_density(density)
    if not (isinstance(steps, (int, np.integer)) and not isinstance(steps, bool) and steps >= 0):
        raise InputError(f"steps must be a whole number >= 0, got {steps!r} (e.g. steps=20)")
    if not (np.isfinite(sigma) and sigma > 0):
        raise InputError(f"sigma must be a number > 0 (local spacings), got {sigma!r} (e.g. sigma=0.35)")
    n = len(p)
    if n < 2 or steps <= 0:
        return p
    h, w = rho.shape
    rho = rho * (n / rho.sum())  # dots per pixel
    floor = DENSITY_FLOOR * n / rho.size
    spacing = np.sqrt(rho.size / n)
    local_h = 1 / np.sqrt(np.maximum(gaussian_blur(rho, SPACING_BLUR * spacing, mode="reflect"), floor))
    s0 = sigma * float(local_h.min())
    levels = 1 + int(np.ceil(2 * np.log2(max(float(local_h.max()) * sigma / s0, 1.0))))
    widths = s0 * 2 ** (np.arange(levels) / 2)  # half-octave steps
    pyramid = _gradient_pyramid(rho, widths)
    empty = rho < floor
    k = min(REFINE_NEIGHBOURS, n - 1)
    order = _cell_grid(p, 2 * spacing)[0]  # neighbour queries in cache order
    p = p[order]
    for step in progress(range(int(steps)), quiet, desc="refine", unit="step"):
        hi = _sample(local_h, p)
        si = sigma * hi
        level = np.clip(np.rint(2 * np.log2(si / s0)).astype(np.int64), 0, levels - 1)
        pull = np.empty_like(p)
        for lv in np.unique(level):
            sel = level == lv
            f, gx, gy = pyramid[lv]
            pull[sel, 0], pull[sel, 1] = _sample(gx, p[sel], f), _sample(gy, p[sel], f)
        if step % REFINE_REFRESH == 0:  # dots move less than a spacing between refreshes
            src, sign, offset = _mirrors(p, w, h, 3 * np.sqrt(2) * si.max() + REFINE_REFRESH * 0.5 * hi.max())
            idx = nearest(p[src] * sign + offset, p, k + 1)  # column 0: the dot itself
        ghosts = p[src] * sign + offset
        d = p[:, None, :] - ghosts[idx]
        s2 = si[:, None] ** 2 + si[src][idx] ** 2
        g = np.exp(-0.5 * np.einsum("nkd,nkd->nk", d, d) / s2) / (2 * np.pi * s2)
        push = np.einsum("nk,nkd->nd", g / s2, d)
        step_ = REFINE_RATE * (pull + push) / (g / s2).sum(axis=1)[:, None]
        length = np.hypot(step_[:, 0], step_[:, 1])
        step_ *= np.minimum(1.0, 0.5 * hi / np.maximum(length, 1e-12))[:, None]
        new = p + step_
        new[:, 0] = np.clip(new[:, 0], 0, np.nextafter(w, 0))
        new[:, 1] = np.clip(new[:, 1], 0, np.nextafter(h, 0))
        refuse = _at(empty, new) & (_at(rho, new) < _at(rho, p))
        p = np.where(refuse[:, None], p, new)
    out = np.empty_like(p)
    out[order] = p
    p = out
    return p


def stipple(image, n=20000, gamma=1.0, seed=0, density=None, invert=False, dot_size="tone", filter="blue-d2",
            device="cpu", quiet=True, refine=REFINE_STEPS, importance=None):
    """Stipple an image: ``n`` blue-noise dots whose density follows the image's darkness.

    Parameters
    ----------
    image : array ``(H, W)`` or ``(H, W, C)``, C in 1..4, linear light in ``[0, 1]``
        See :func:`darkness` (colour → luminance, alpha → paper).
    n : int
        Number of dots, ``>= 1``.
    gamma : float
        ``> 0``; the density is ``t^gamma`` for the darkness (or density map) ``t``: above 1 the dots
        gather in the dark parts, below 1 they spread into the light parts.
    seed : int
        Same seed, same dots.
    density : array ``(H, W)`` or None
        A separate non-negative density map (same height and width as the image; bright = many
        dots; the radii still follow the image's tone).
    invert : bool
        White dots on black: the density and the tone follow brightness instead of darkness. A
        density map is used as given (bright = many dots) either way.
    dot_size : "tone" or float
        ``"tone"``: tone-matched radii (see :func:`tone_radii`); a number in ``(0, max(H, W)]``:
        every dot has this diameter in pixels.
    filter, device, quiet
        As in :func:`adaptive_sample`.
    refine : int
        Steps of :func:`refine_dots` after the filter (``0``: the filter's dots as they are).
        Each step sharpens edges and evens out flat tones a little more; about 10 steps give
        most of the gain.
    importance
        The old name of ``density`` (deprecated; it will be removed in the next release).

    Returns
    -------
    points : ndarray float64 ``(m, 2)``, pixel coordinates ``(x, y)`` (x = column, y = row).
    radii : ndarray float64 ``(m,)``, dot radii in pixels, all ``> 0``.

    ``m = n``, except with a density map and tone-matched dots: a dot that the map puts where
    the image wants no ink (paper white) would have radius 0, and is dropped (a pen plotter would
    still draw it).

    Examples
    --------
    >>> import numpy as np
    >>> y, x = np.mgrid[0:64, 0:96]
    >>> img = 0.5 + 0.5 * np.cos(x / 9.0)                      # linear light
    >>> pts, r = stipple(img, n=800, seed=0)
    >>> pts.shape, r.shape, bool(np.allclose(r, r[0]))       # gamma = 1: one radius
    ((800, 2), (800,), True)
    """
    tone = darkness(image, invert)
    if not (isinstance(dot_size, str) and dot_size == "tone"):
        try:
            size = float(dot_size)
        except (TypeError, ValueError):
            size = float("nan")
        if not (np.isfinite(size) and 0 < size <= max(tone.shape)):
            raise InputError(f"dot_size must be 'tone' or a diameter in pixels in (0, {max(tone.shape)}] (the "
                             f"image's longer side), got {dot_size!r} (e.g. dot_size=2.0)")
    if not (isinstance(gamma, (int, float, np.floating, np.integer)) and np.isfinite(gamma) and gamma > 0):
        raise InputError(f"gamma must be a finite number > 0, got {gamma!r} (e.g. gamma=1.0)")
    if not (isinstance(refine, (int, np.integer)) and not isinstance(refine, bool) and 0 <= refine <= 1000):
        raise InputError(f"refine must be a whole number of steps in 0..1000, got {refine!r} (e.g. refine=10)")
    if importance is not None:
        warnings.warn("stipple(importance=...) is deprecated; use density=...", DeprecationWarning, stacklevel=2)
        density = importance if density is None else density
    if density is None:
        source = tone
    else:
        source = check_density(density, "density")
        if source.shape != tone.shape:
            raise InputError(f"density map must match the image's height and width {tone.shape}, "
                             f"got {source.shape}")
    if not source.max() > 0:
        what = "density map" if density is not None else "image"
        hint = "it is zero everywhere" if density is not None else \
            ("it is black everywhere" if invert else "it is white everywhere (try invert=True / --invert)")
        raise InputError(f"nothing to stipple: the {what} gives zero density, {hint}")
    rho = source ** float(gamma)
    pts = adaptive_sample(rho, n, seed=seed, filter=filter, device=device, quiet=quiet)
    pts = refine_dots(pts, rho, steps=refine, quiet=quiet)
    if isinstance(dot_size, str) and dot_size == "tone":
        radii = tone_radii(pts, tone, rho)
        keep = radii > 0
        return pts[keep], radii[keep]
    return pts, np.full(len(pts), size / 2)


def render_dots(points, radii, shape, scale=1.0, invert=False):
    """Rasterise dots as anti-aliased discs: ``(round(H·scale), round(W·scale))`` float32 in
    ``[0, 1]``, black ink on white paper (white on black with ``invert``).

    ``points`` ``(N, 2)`` and ``radii`` ``(N,)`` are in input pixels. A disc covers a pixel by
    ``clip(r - dist + 1/2, 0, 1)``; discs smaller than a pixel are spread so that each keeps its
    ink ``π r²``. Overlapping discs combine as ``1 - Π(1 - c)``."""
    pts = np.asarray(points, dtype=np.float64) * scale
    rad = np.broadcast_to(np.asarray(radii, dtype=np.float64), (len(pts),)) * scale
    h, w = int(round(shape[0] * scale)), int(round(shape[1] * scale))
    log_paper = np.zeros(h * w)
    reach = np.ceil(rad + 0.5).astype(np.int64)
    for size in np.unique(reach):  # dots grouped by their pixel footprint
        sel = np.flatnonzero(reach == size)
        off = np.arange(-size, size + 1)
        for start in range(0, len(sel), max(1, 2_000_000 // len(off) ** 2)):
            part = sel[start:start + max(1, 2_000_000 // len(off) ** 2)]
            p, r = pts[part], rad[part]
            cx = np.floor(p[:, 0]).astype(np.int64)[:, None, None] + off[None, None, :]
            cy = np.floor(p[:, 1]).astype(np.int64)[:, None, None] + off[None, :, None]
            dist = np.hypot(cx + 0.5 - p[:, 0, None, None], cy + 0.5 - p[:, 1, None, None])
            cover = np.clip(r[:, None, None] - dist + 0.5, 0.0, 1.0)
            ink = cover.sum(axis=(1, 2))
            want = np.pi * r * r
            cover *= np.where(ink > want, want / np.maximum(ink, 1e-12), 1.0)[:, None, None]
            ok = (cx >= 0) & (cx < w) & (cy >= 0) & (cy < h) & (cover > 0)
            log_paper += np.bincount((cy * w + cx)[ok], weights=np.log1p(-np.minimum(cover[ok], 1 - 1e-7)),
                                     minlength=h * w)
    paper = np.exp(log_paper).reshape(h, w).astype(np.float32)
    return 1.0 - paper if invert else paper


def path_length(points, order=None):
    """Length of the open path through ``points`` ``(N, 2)`` in ``order`` (default as given)."""
    p = np.asarray(points, dtype=np.float64)
    if order is not None:
        p = p[order]
    return float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0


def _greedy_tour(points):
    """Nearest-neighbour tour from the point nearest the top-left corner. A k-d tree over the
    points not yet visited is rebuilt whenever half of it has been visited, so each step is a
    short query."""
    from scipy.spatial import cKDTree

    n = len(points)
    visited = np.zeros(n, dtype=bool)
    order = np.empty(n, dtype=np.int64)
    pool = np.arange(n)
    tree = cKDTree(points)
    current = int(np.argmin(points[:, 0] + points[:, 1]))
    for step in range(n):
        order[step] = current
        visited[current] = True
        if step == n - 1:
            break
        if 2 * (n - step - 1) < len(pool):
            pool = np.flatnonzero(~visited)
            tree = cKDTree(points[pool])
        k = 8
        while True:
            k = min(k, len(pool))
            idx = np.atleast_1d(tree.query(points[current], k=k)[1])
            free = pool[idx][~visited[pool[idx]]]
            if len(free):
                current = int(free[0])
                break
            k *= 4
    return order


def _two_opt(points, tour, neighbours=8, quiet=True):
    """2-opt on the closed tour with neighbour lists and don't-look bits: for each city ``a`` and
    each of its nearest neighbours ``c``, replace the edges ``a→b`` and ``c→d`` by ``a→c`` and
    ``b→d`` when that is shorter, reversing the shorter of the two arcs. Returns the tour."""
    import math
    from collections import deque

    n = len(tour)
    xs, ys = points[:, 0].tolist(), points[:, 1].tolist()
    near = nearest(points, points, min(neighbours + 1, n))[:, 1:].tolist()
    tour = np.array(tour, dtype=np.int64)
    pos = np.empty(n, dtype=np.int64)
    pos[tour] = np.arange(n)
    active, queued = deque(tour.tolist()), np.ones(n, dtype=bool)

    def dist(i, j):
        return math.hypot(xs[i] - xs[j], ys[i] - ys[j])

    bar = None
    if not quiet:
        from tqdm import tqdm

        bar = tqdm(desc="2-opt", unit=" moves", leave=False, disable=None)
    while active:
        a = active.popleft()
        queued[a] = False
        for c in near[a]:
            i, j = int(pos[a]), int(pos[c])
            b, d = int(tour[(i + 1) % n]), int(tour[(j + 1) % n])
            if c == b or d == a:
                continue
            gain = dist(a, b) + dist(c, d) - dist(a, c) - dist(b, d)
            if gain <= 1e-9:
                continue
            inner = (j - i) % n  # arc b..c, positions i+1..j
            if inner <= n - inner:
                idx = np.arange(i + 1, i + 1 + inner) % n
            else:  # the complementary arc d..a gives the same tour
                idx = np.arange(j + 1, j + 1 + n - inner) % n
            tour[idx] = tour[idx[::-1]]
            pos[tour[idx]] = idx
            if bar is not None:
                bar.update()
            for city in (a, b, c, d):
                if not queued[city]:
                    queued[city] = True
                    active.append(city)
            break
    if bar is not None:
        bar.close()
    return tour


def order_path(points, quiet=True):
    """A short pen path through ``points`` ``(N, 2)``: greedy nearest neighbour, then 2-opt with
    neighbour lists, then the closed tour is opened at its longest edge. Returns the permutation
    ``(N,)`` (int64) to apply as ``points[order]``."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or not np.all(np.isfinite(p)):
        raise InputError(f"points must be a finite (N, 2) array, got shape {np.shape(points)}")
    if len(p) < 4:
        return np.arange(len(p))
    tour = _two_opt(p, _greedy_tour(p), quiet=quiet)
    edges = np.hypot(*(p[np.roll(tour, -1)] - p[tour]).T)
    return np.roll(tour, -(int(np.argmax(edges)) + 1))
