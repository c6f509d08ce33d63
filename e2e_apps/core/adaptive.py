"""Importance sampling with blue-noise spacing on an image grid: :func:`adaptive_sample`.

Pipeline for a density ``ρ`` ``(H, W)`` (any non-negative array):

1. **Domain.** The image is not periodic, but the filter works on the torus. The density is
   reflected into a margin of ``MARGIN`` mean spacings on every side and the result is placed in a
   square torus (zero density beyond the margin; only the padded image is stored). Points in the
   margin are ghosts: they give the points near the image edge the neighbours they would have
   inside a larger image, so there is neither pile-up nor gap at the edge.
2. **Initialisation.** Stratified points (random recursive bisection) are warped through the
   inverse CDF of the density (row marginal, then the conditional within the row). Every region of
   equal mass starts with its share of points, so the low frequencies, which a local filter cannot
   fix, start as low as jittered sampling's.
3. **Filter.** The filter (default ``blue-d2``) runs with the adaptive receptive field
   ``h_i = (N ρ(x_i))^(-1/2)``, ``r_ij = reach (h_i + h_j) / 2``, iteration by iteration
   (:func:`~.apply.apply_filter`). For the spacing, ``ρ`` is blurred with a Gaussian of
   ``SPACING_BLUR`` mean spacings and floored at ``DENSITY_FLOOR`` times its mean. A step that
   would take a point deeper into an empty region (density below that floor) is refused. The
   filter's global stage is not used here: it targets uniform density on the torus.
4. **Count.** The ``n`` points deepest inside the image are kept; the few of them that ended just
   outside (by less than a spacing) are reflected back in.

Cost is O(N) in the points and O(HW) in the pixels. Coordinates are pixels: ``x`` = column,
``y`` = row, the image covers ``[0, W) × [0, H)`` and pixel ``(i, j)`` is the square
``[j, j+1) × [i, i+1)``.
"""
import numpy as np

from ..errors import InputError, check_count
from .apply import apply_filter
from .files import load_filter
from .points import initial_points

__all__ = ["adaptive_sample", "check_density", "progress", "gaussian_blur"]

def gaussian_blur(image, sigma, mode="reflect"):
    """``image`` ``(H, W)`` blurred by a Gaussian of std ``sigma`` pixels, truncated at ``4 sigma``
    (scipy.ndimage.gaussian_filter's blur, in numpy: separable, one tap at a time), beyond the
    edges ``"reflect"``ed (``d c b a | a b c d``, repeated) or ``"constant"`` zero. float64."""
    r = int(4.0 * sigma + 0.5)
    taps = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    taps /= taps.sum()
    out = np.asarray(image, dtype=np.float64)
    for axis in (0, 1):
        pad = [(0, 0), (0, 0)]
        pad[axis] = (r, r)
        padded = np.pad(out, pad, mode="symmetric" if mode == "reflect" else "constant")
        n, acc = out.shape[axis], np.zeros_like(out)
        for k, t in enumerate(taps):
            acc += t * (padded[k:k + n] if axis == 0 else padded[:, k:k + n])
        out = acc
    return out


MARGIN = 5.0  # ghost margin around the image, in mean spacings
DENSITY_FLOOR = 0.02  # floor of ρ / mean(ρ) for the spacing (a reach of at most 7 mean spacings)
SPACING_BLUR = 0.5  # std of the Gaussian blur of the density for the spacing, in mean spacings


def progress(iterable, quiet, **kw):
    """``iterable`` with a tqdm bar on a terminal unless ``quiet``."""
    if quiet:
        return iterable
    from tqdm import tqdm

    return tqdm(iterable, leave=False, disable=None, **kw)  # disable=None: only on a terminal


def check_density(density, name="density"):
    """``density`` as a non-negative finite float64 ``(H, W)`` array, not all zero, or InputError."""
    try:
        d = np.asarray(density, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a numeric 2D array, got {type(density).__name__}") from None
    if d.ndim != 2 or 0 in d.shape:
        raise InputError(f"{name} must be a non-empty 2D array (H, W), got shape {d.shape}")
    if not np.all(np.isfinite(d)):
        raise InputError(f"{name} has {int((~np.isfinite(d)).sum())} NaN/Inf values; replace them first "
                         f"(e.g. np.nan_to_num)")
    if (d < 0).any():
        raise InputError(f"{name} must be non-negative, got a minimum of {d.min():g}")
    if not d.sum() > 0:
        raise InputError(f"{name} is zero everywhere: there is nowhere to put points")
    return d


def _inverse_cdf(density, u):
    """Warp ``u`` ``(N, 2)`` in ``[0, 1)`` through the inverse CDF of the piecewise-constant
    ``density`` ``(H, W)``: ``y`` from the row marginal, ``x`` from the conditional of that row.
    Returns pixel coordinates ``(N, 2)`` (x, y) with density ``∝ density``."""
    h, w = density.shape
    flat = np.cumsum(density.ravel())
    rows = flat[w - 1::w]  # mass up to the end of each row
    total = rows[-1]
    ty = u[:, 1] * total
    r = np.minimum(np.searchsorted(rows, ty, side="right"), h - 1)
    row_start = np.where(r > 0, rows[r - 1], 0.0)
    row_mass = rows[r] - row_start
    y = r + np.clip((ty - row_start) / np.where(row_mass > 0, row_mass, 1), 0, 1 - 1e-9)
    tx = row_start + u[:, 0] * row_mass
    k = np.clip(np.searchsorted(flat, tx, side="right"), r * w, r * w + w - 1)
    cell_start = np.where(k > 0, flat[k - 1], 0.0)
    cell = flat[k] - cell_start
    x = k - r * w + np.clip((tx - cell_start) / np.where(cell > 0, cell, 1), 0, 1 - 1e-9)
    return np.column_stack([x, y])


def _per_level(filt):
    """The filter's iterations as one-iteration filters (so that progress can be shown)."""
    for level in range(filt.iterations):
        yield filt.part(level, level + 1)


def adaptive_sample(density, n, seed=0, filter="blue-d2", device="cpu", quiet=True):
    """Importance sampling with blue-noise spacing: ``n`` points distributed like ``density``.

    Parameters
    ----------
    density : array ``(H, W)``
        Any non-negative, finite array, not all zero (it need not be normalised). Pixel ``(i, j)``
        covers ``[j, j+1) × [i, i+1)`` and has mass ``density[i, j]``.
    n : int
        Number of points, ``>= 1``.
    seed : int
        Same seed, same points.
    filter : str, path or Filter
        A 2D filter trained for blue noise (default the shipped ``blue-d2``).
    device : str
        Torch device for the filter.
    quiet : bool
        False: show a progress bar over the filter iterations.

    Returns
    -------
    ndarray float64 ``(n, 2)``: pixel coordinates ``(x, y)``, ``x`` = column in ``[0, W)``,
    ``y`` = row in ``[0, H)``.

    Examples
    --------
    >>> import numpy as np
    >>> ramp = np.tile(np.linspace(0, 1, 64), (32, 1))     # density grows to the right
    >>> pts = adaptive_sample(ramp, 500, seed=1)
    >>> pts.shape, bool((pts[:, 0] > 32).mean() > 0.7)
    ((500, 2), True)
    """
    d = check_density(density)
    d = d / d.max()  # scale-free, and no overflow in the cumulative sums
    n = check_count("n", n, example=20000)
    filt = load_filter(filter)
    if filt.dim != 2 or filt.fixed:
        raise InputError(f"filter must be a 2D filter with no fixed axes, got dim={filt.dim}, fixed={list(filt.fixed)}")
    h, w = d.shape
    spacing = np.sqrt(h * w / n)  # mean dot spacing in pixels
    m = int(np.ceil(MARGIN * spacing))
    padded = np.pad(d, m, mode="symmetric")  # mirrored margin (repeated for margins wider than the image)
    side = max(padded.shape)  # the torus is [0, side)², zero beyond the padded image
    ph, pw = padded.shape
    total = padded.sum()
    n_total = max(int(round(n * total / d.sum())), n)
    u = initial_points(n_total, 2, "stratified", seed=seed)
    x = _inverse_cdf(padded, u) / side
    if n_total > 1:
        mean = total / side**2
        raw = np.pad(padded, ((0, 1), (0, 1)))  # a last zero row and column stand for "beyond"
        smooth = gaussian_blur(raw, SPACING_BLUR * spacing, mode="constant")
        smooth[ph, :] = smooth[:, pw] = 0.0
        rho = np.maximum(smooth / mean, DENSITY_FLOOR)
        empty = raw < DENSITY_FLOOR * mean  # where a step may not go deeper

        def pixel(pts):
            ij = np.minimum((pts * side).astype(np.int64), [pw, ph])
            return ij[:, 1], ij[:, 0]

        def local_density(pts):
            return rho[pixel(pts)]

        for one in progress(list(_per_level(filt)), quiet, desc="filter", unit="it"):
            moved = apply_filter(one, x, density=local_density, device=device)
            old, new = pixel(x), pixel(moved)
            refuse = empty[new] & (raw[new] < raw[old])
            x = np.where(refuse[:, None], x, moved)
    return _keep_inside(x * side - m, n, w, h)


def _keep_inside(p, n, w, h):
    """The ``n`` points of ``p`` (pixels) deepest inside ``[0, w) × [0, h)``; those just outside are
    reflected in."""
    depth = np.minimum.reduce([p[:, 0], w - p[:, 0], p[:, 1], h - p[:, 1]])
    keep = p[np.sort(np.argsort(-depth, kind="stable")[:n])]
    for axis, size in ((0, w), (1, h)):
        c = keep[:, axis]
        c = np.where(c < 0, -c, c)
        c = np.where(c >= size, 2 * size - c, c)
        keep[:, axis] = np.clip(c, 0, np.nextafter(size, 0))
    return keep
