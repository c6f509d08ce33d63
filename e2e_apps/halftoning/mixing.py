"""Ordered dithering to a fixed palette: each colour is a mix of at most 4 palette colours, and the
dither mask picks one of them per pixel.

The method (barycentric ordered dithering on the palette's Delaunay tetrahedralisation):

1. Palette colours and pixels are placed in a linear opponent space
   (:func:`~e2e_apps.halftoning.colour.opponent`: a linear map of linear-light sRGB).
2. The palette's Delaunay tetrahedralisation there (triangles, or segments, for a flat or
   collinear palette) splits its convex hull into simplices. A pixel inside the hull lies in one;
   its barycentric coordinates are the mixing weights of that simplex's ≤ 4 colours. Because the
   space is a linear map of linear light, the blurred mix emits exactly the pixel's light.
3. Of all the ways to mix a colour from the palette, the Delaunay one has the least variance
   Σ w_k |c_k − x|² (the lifting-map property of Delaunay triangulations). The variance is the
   power of the dither noise; with a blue-noise mask that power sits at high frequencies, and the
   least of it is the least that the eye's blur lets through. So the choice of colours is the one
   that is least visible, in the metric of the opponent space.
4. The mask value ``t`` at the pixel picks the vertex whose interval of cumulative weight holds
   ``t``, the vertices sorted from light to dark. The lightest and the darkest colour of the mix
   then get the mask's threshold slices ``{m < w}`` and ``{m >= 1 - w}``, its best blue-noise sets,
   and a black/white palette gives exactly the 2-level halftone (white where ``m < L``).
5. The colour mixed at a pixel is the 3x3 binomial filter ``[1, 2, 1]^T [1, 2, 1] / 16`` of the
   light around it (an anti-aliasing pre-filter). The mask is a carrier at high frequencies, and
   input detail at those frequencies (sensor noise, fine texture) beats with it: each change of the
   mixing weights from pixel to pixel flips picks at random, white noise that reaches the low
   frequencies the eye sees, and that error diffusion, with its feedback, does not make. The filter
   removes that band before it can alias; the detail it takes is finer than the dither itself can
   render (docs/palettes.md: the blurred error is no higher at σ 0.5 px and lower from 0.75 up).
   A palette on a line (``bw``, grey ramps) is not filtered: there it is the ``--levels`` halftone.
6. A pixel outside the hull is first moved to the nearest point of the hull (in the same metric),
   read from a 33³ table over linear RGB by trilinear interpolation (a convex combination of hull
   points, so it stays in the hull). The metric counts luminance, so a colour photo on a
   black/white palette keeps its tones.

The tables (simplices, their inverses, the 33³ projection) depend on the palette only. Built in
about 0.6 s (scipy's Delaunay, 0.25 s of it to import), they are built at install for the built-in
palettes (:func:`~e2e_apps.halftoning.dither.save_builtin_tables`, run by
``python -m e2e_apps.precompile``) and read back from ``__pycache__`` beside this module, under a
name that hashes the palette, this module's and colour.py's source and the numpy, scipy and numba
versions; any other palette builds its own.

The search for a pixel's simplex starts in the last pixel's (neighbours mostly share one); only
when that fails does it walk from the table's.

Why not Yliluoma's pattern dithering or Knoll's method: both build a candidate list per pixel by
repeated nearest-colour searches (8-64 of them), which costs 10-100× more per pixel, and both
approximate the mix; the tetrahedral weights here are exact in linear light and are found in
one or two point-in-simplex tests per pixel (a walk through the simplices' neighbours, started
from a table over linear RGB).
"""
from pathlib import Path

import numba
import numpy as np

from ..io.tables import read_tables, save_tables, table_path
from ..jit import skip_blas_probe
from .colour import opponent_matrix
from .diffusion import table_decode

skip_blas_probe()

__all__ = ["Mixer"]

_LUT = 33  # projection table resolution per axis (linear RGB)
TABLES_DIR = Path(__file__).with_name("__pycache__")  # where save_tables writes and Mixer reads
_TABLES = ("d", "simplices", "neighbours", "origin", "inv", "A", "a0", "back", "interior", "proj", "start")


@numba.njit(cache=True, inline="always")
def _bary(z, s, origin, inv, d, lam):
    """Barycentric coordinates of ``z`` in simplex ``s`` into ``lam`` (d + 1); returns min."""
    if d == 3:  # unrolled: the common case
        z0, z1, z2 = z[0] - origin[s, 0], z[1] - origin[s, 1], z[2] - origin[s, 2]
        l1 = inv[s, 0, 0] * z0 + inv[s, 0, 1] * z1 + inv[s, 0, 2] * z2
        l2 = inv[s, 1, 0] * z0 + inv[s, 1, 1] * z1 + inv[s, 1, 2] * z2
        l3 = inv[s, 2, 0] * z0 + inv[s, 2, 1] * z1 + inv[s, 2, 2] * z2
        l0 = 1.0 - l1 - l2 - l3
        lam[0], lam[1], lam[2], lam[3] = l0, l1, l2, l3
        return min(min(l0, l1), min(l2, l3))
    tot = 0.0
    for i in range(d):
        acc = 0.0
        for j in range(d):
            acc += inv[s, i, j] * (z[j] - origin[s, j])
        lam[i + 1] = acc
        tot += acc
    lam[0] = 1.0 - tot
    mn = lam[0]
    for i in range(1, d + 1):
        if lam[i] < mn:
            mn = lam[i]
    return mn


@numba.njit(cache=True, inline="always")
def _walk(z, s, d, origin, inv, neighbours, lam):
    """Visibility walk from simplex ``s`` to the one holding ``z`` (its coordinates in ``lam``).
    Returns (simplex, min coordinate): min < 0 means ``z`` is outside the hull (the walk left it
    through a boundary face) or the walk gave up (then the caller searches all simplices)."""
    for _ in range(4 * neighbours.shape[0] + 8):
        mn = _bary(z, s, origin, inv, d, lam)
        if mn >= -1e-9:
            return s, mn
        worst = 0
        for i in range(1, d + 1):
            if lam[i] < lam[worst]:
                worst = i
        nxt = neighbours[s, worst]
        if nxt < 0:
            return s, mn
        s = nxt
    return -1, -1e300


@numba.njit(cache=True)
def _search(z, d, origin, inv, lam):
    """The simplex with the largest min coordinate for ``z`` (exhaustive; a fallback)."""
    bs, bm = 0, -1e300
    for q in range(origin.shape[0]):
        mn = _bary(z, q, origin, inv, d, lam)
        if mn > bm:
            bm, bs = mn, q
    _bary(z, bs, origin, inv, d, lam)
    return bs, bm


@numba.njit(cache=True)
def _search_all(Z, d, origin, inv, simplex, minimum):
    lam = np.empty(4)
    for n in range(Z.shape[0]):
        simplex[n], minimum[n] = _search(Z[n], d, origin, inv, lam)


@numba.njit(cache=True, inline="always")
def _node(x3, g, p, fr):
    """Grid cell ``p`` and fractions ``fr`` of ``x3`` (clipped to [0, 1]) on a ``g``-cell grid."""
    for c in range(3):
        u = min(max(x3[c], 0.0), 1.0) * g
        k = int(u)
        if k >= g:
            k = g - 1
        p[c] = k
        fr[c] = u - k


@numba.njit(cache=True, inline="always")
def _coords(img, y, x, decode, A, a0, d, x3, z):
    """Pixel ``(y, x)`` (sRGB codes in ``[0, 1]``) decoded to linear light ``x3`` through the table
    ``decode``, and its coordinates ``z = A x3 - a0`` in the palette's hull frame."""
    for c in range(3):
        x3[c] = table_decode(decode, img[y, x, c])
    for i in range(d):
        z[i] = A[i, 0] * x3[0] + A[i, 1] * x3[1] + A[i, 2] * x3[2] - a0[i]


@numba.njit(cache=True, inline="always")
def _hull_point(proj, p, fr, d, z):
    """Into ``z``: the nearest hull point of a colour in table cell ``p`` at fraction ``fr``, the
    trilinear mix of the ``proj`` table's 8 nodes around it (a convex combination, so in the hull)."""
    for i in range(d):
        acc = 0.0
        for corner in range(8):
            b0, b1, b2 = corner & 1, (corner >> 1) & 1, (corner >> 2) & 1
            wgt = (fr[0] if b0 else 1.0 - fr[0]) * (fr[1] if b1 else 1.0 - fr[1]) * (fr[2] if b2 else 1.0 - fr[2])
            acc += wgt * proj[p[0] + b0, p[1] + b1, p[2] + b2, i]
        z[i] = acc


@numba.njit(cache=True, inline="always")
def _decode_row(img, y, decode, row, hrow):
    """Row ``y`` of ``img`` decoded to linear light into ``row`` ``(W, 3)``, and its horizontal
    ``[1, 2, 1] / 4`` filter into ``hrow`` (edges repeated)."""
    w = img.shape[1]
    for x in range(w):
        for c in range(3):
            row[x, c] = table_decode(decode, img[y, x, c])
    for x in range(w):
        xl = x - 1 if x > 0 else 0
        xr = x + 1 if x < w - 1 else w - 1
        for c in range(3):
            hrow[x, c] = 0.25 * (row[xl, c] + row[xr, c]) + 0.5 * row[x, c]


@numba.njit(cache=True)
def _dither(img, decode, mask, A, a0, proj, start, d, origin, inv, neighbours, simplices, index, prefilter, out):
    h, w = img.shape[0], img.shape[1]
    mh, mw = mask.shape
    g = proj.shape[0] - 1
    rows = np.empty((3, w, 3))
    hrows = np.empty((3, w, 3))
    _decode_row(img, 0, decode, rows[0], hrows[0])
    x3 = np.empty(3)
    z = np.empty(3)
    lam = np.empty(4)
    p = np.empty(3, np.int64)
    fr = np.empty(3)
    s = -1
    for y in range(h):
        if y + 1 < h:
            _decode_row(img, y + 1, decode, rows[(y + 1) % 3], hrows[(y + 1) % 3])
        r0 = rows[y % 3]
        hu, hc, hd = hrows[max(y - 1, 0) % 3], hrows[y % 3], hrows[min(y + 1, h - 1) % 3]
        my = y % mh
        mx = 0
        for x in range(w):
            for c in range(3):  # the 3x3 binomial filter of the pixel's light: see Mixer.dither
                x3[c] = 0.25 * (hu[x, c] + hd[x, c]) + 0.5 * hc[x, c] if prefilter else r0[x, c]
            for i in range(d):
                z[i] = A[i, 0] * x3[0] + A[i, 1] * x3[1] + A[i, 2] * x3[2] - a0[i]
            # the last pixel's simplex first: neighbours mostly share one
            mn = _bary(z, s, origin, inv, d, lam) if s >= 0 else -1.0
            if mn < -1e-9:
                _node(x3, g, p, fr)
                s0 = start[p[0] + (fr[0] > 0.5), p[1] + (fr[1] > 0.5), p[2] + (fr[2] > 0.5)]
                s, mn = _walk(z, s0, d, origin, inv, neighbours, lam)
                if mn < -1e-7:  # outside the hull: the interpolated nearest hull point
                    _hull_point(proj, p, fr, d, z)
                    s, mn = _walk(z, s0, d, origin, inv, neighbours, lam)
                    if mn < -1e-6:
                        s, mn = _search(z, d, origin, inv, lam)
            tot = 0.0
            for i in range(d + 1):
                if lam[i] < 0.0:
                    lam[i] = 0.0
                tot += lam[i]
            t = mask[my, mx] * tot
            mx += 1
            if mx == mw:
                mx = 0
            pick = d
            acc = 0.0
            for i in range(d + 1):
                acc += lam[i]
                if t < acc:
                    pick = i
                    break
            out[y, x] = index[simplices[s, pick]]


@numba.njit(cache=True)
def _project(img, decode, A, a0, back, proj, start, interior, d, origin, inv, neighbours, out):
    """Each pixel (decoded to linear light) moved to its nearest point of the palette's hull, in
    linear light: ``out = back[:, :d] @ z + back[:, 3]`` with ``z`` the pixel's hull coordinates."""
    h, w = img.shape[0], img.shape[1]
    g = proj.shape[0] - 1
    for y in range(h):
        x3 = np.empty(3)
        z = np.empty(3)
        lam = np.empty(4)
        p = np.empty(3, np.int64)
        fr = np.empty(3)
        for x in range(w):
            _coords(img, y, x, decode, A, a0, d, x3, z)
            _node(x3, g, p, fr)
            if interior[p[0], p[1], p[2]]:  # a table cell inside the hull: nothing to move
                for c in range(3):
                    out[y, x, c] = x3[c]
                continue
            s0 = start[p[0] + (fr[0] > 0.5), p[1] + (fr[1] > 0.5), p[2] + (fr[2] > 0.5)]
            s, mn = _walk(z, s0, d, origin, inv, neighbours, lam)
            if mn < -1e-7:
                _hull_point(proj, p, fr, d, z)
            for c in range(3):
                acc = back[c, 3]
                for i in range(d):
                    acc += back[c, i] * z[i]
                out[y, x, c] = acc


@numba.njit(cache=True)
def _closest_segment(p, a, b, d, out):
    ab2, t = 0.0, 0.0
    for i in range(d):
        ab2 += (b[i] - a[i]) ** 2
        t += (p[i] - a[i]) * (b[i] - a[i])
    t = min(max(t / ab2 if ab2 > 0 else 0.0, 0.0), 1.0)
    dist = 0.0
    for i in range(d):
        out[i] = a[i] + t * (b[i] - a[i])
        dist += (p[i] - out[i]) ** 2
    return dist


@numba.njit(cache=True)
def _closest_triangle(p, a, b, c, out):
    """Closest point to ``p`` on triangle abc (3-D): the interior's projection or an edge's."""
    ab = b - a
    ac = c - a
    n = np.cross(ab, ac)
    nn = n @ n
    best = 1e300
    if nn > 0:
        q = p - n * ((p - a) @ n) / nn
        m = np.empty((2, 2))
        m[0, 0], m[0, 1], m[1, 1] = ab @ ab, ab @ ac, ac @ ac
        m[1, 0] = m[0, 1]
        r0, r1 = (q - a) @ ab, (q - a) @ ac
        det = m[0, 0] * m[1, 1] - m[0, 1] ** 2
        if det > 0:
            u = (r0 * m[1, 1] - r1 * m[0, 1]) / det
            v = (r1 * m[0, 0] - r0 * m[0, 1]) / det
            if u >= 0 and v >= 0 and u + v <= 1:
                out[:] = q
                return ((p - q) ** 2).sum()
    tmp = np.empty(3)
    for e0, e1 in ((a, b), (b, c), (c, a)):
        dd = _closest_segment(p, e0, e1, 3, tmp)
        if dd < best:
            best = dd
            out[:] = tmp
    return best


@numba.njit(cache=True)
def _project_nodes(Z, inside, facets, Q, d, out):
    """Nearest hull point of every node ``Z[n]`` outside the hull (boundary ``facets``)."""
    tmp = np.empty(3)
    for n in range(Z.shape[0]):
        if inside[n]:
            out[n, :d] = Z[n, :d]
            continue
        best = 1e300
        for f in range(facets.shape[0]):
            if d == 3:
                dd = _closest_triangle(Z[n], Q[facets[f, 0]], Q[facets[f, 1]], Q[facets[f, 2]], tmp)
            else:
                dd = _closest_segment(Z[n], Q[facets[f, 0]], Q[facets[f, 1]], d, tmp)
            if dd < best:
                best = dd
                out[n, :d] = tmp[:d]


def _face_neighbours(simplices):
    """(M, d+1): the simplex across the face opposite each vertex, -1 on the hull (or a gap)."""
    faces = {}
    for s, simplex in enumerate(simplices.tolist()):
        for i in range(len(simplex)):
            faces.setdefault(tuple(sorted(simplex[:i] + simplex[i + 1:])), []).append((s, i))
    out = np.full(simplices.shape, -1, np.int64)
    for pair in faces.values():
        if len(pair) == 2:
            (s, i), (t, j) = pair
            out[s, i], out[t, j] = t, s
    return out


def _tables_file(lin, index, chroma_weight):
    """Where the tables of a palette live: named by its colours, indices and chroma weight, and the
    code and library versions that build them."""
    import scipy

    here = Path(__file__)
    return table_path(TABLES_DIR, "mixer", lin.tobytes(), index.tobytes(), repr(chroma_weight), np.__version__,
                      scipy.__version__, numba.__version__, here.read_bytes(), here.with_name("colour.py").read_bytes())


class Mixer:
    """The geometry of a palette for ordered dithering (see the module docstring).

    Parameters
    ----------
    lin : float ``(K, 3)``
        Palette colours in linear light (distinct rows).
    index : int ``(K,)``
        Palette index written for each row.
    chroma_weight : float
        See :func:`~e2e_apps.halftoning.colour.opponent`.
    """

    def __init__(self, lin, index, chroma_weight=None):
        lin = np.asarray(lin, dtype=np.float64)
        self.index = np.asarray(index, dtype=np.int32)
        self.tables_file = _tables_file(lin, self.index, chroma_weight)
        if self._read_tables():
            return
        from scipy.spatial import Delaunay

        W = opponent_matrix() if chroma_weight is None else opponent_matrix(chroma_weight)
        P = lin @ W.T
        centre = P.mean(axis=0)
        _, sv, vt = np.linalg.svd(P - centre)
        d = int((sv > 1e-7 * max(sv[0], 1e-12)).sum())
        basis = vt[:d]
        Q = (P - centre) @ basis.T  # (K, d)
        luminance = lin @ np.array([0.2126, 0.7152, 0.0722])
        if d == 1:
            order = np.argsort(Q[:, 0])
            simplices = np.stack([order[:-1], order[1:]], axis=1)
            m = len(simplices)
            neighbours = np.stack([np.arange(1, m + 1), np.arange(-1, m - 1)], axis=1)  # opposite vertex 0, 1
            neighbours[neighbours >= m] = -1
            facets = np.array([[order[0], order[0]], [order[-1], order[-1]]])
        elif len(Q) == d + 1:  # a single triangle or tetrahedron
            simplices = np.arange(d + 1)[None]
            neighbours = np.full((1, d + 1), -1)
            facets = np.array([[j for j in range(d + 1) if j != i] for i in range(d + 1)])
        else:
            tri = Delaunay(Q)
            simplices, facets = tri.simplices, tri.convex_hull
            vol = np.abs(np.linalg.det(Q[simplices[:, 1:]] - Q[simplices[:, :1]]))
            # Qhull's triangulated output may hold flat simplices where colours are coplanar and
            # cospherical (grids such as websafe); they cover nothing and are dropped
            simplices = simplices[vol > 1e-9 * vol.max()]
            neighbours = _face_neighbours(simplices)
        perm = np.argsort(-luminance[simplices], axis=1, kind="stable")  # lightest first
        simplices = np.take_along_axis(simplices, perm, axis=1)
        neighbours = np.take_along_axis(neighbours, perm, axis=1)
        origin = Q[simplices[:, 0]]
        edges = Q[simplices[:, 1:]] - origin[:, None, :]  # (M, d, d): rows are edge vectors
        self.d, self.simplices = d, np.ascontiguousarray(simplices, dtype=np.int32)
        self.neighbours = np.ascontiguousarray(neighbours, dtype=np.int64)
        self.origin = np.ascontiguousarray(origin)
        self.inv = np.ascontiguousarray(np.linalg.pinv(np.transpose(edges, (0, 2, 1))))
        self.A = np.zeros((3, 3))
        self.A[:d] = basis @ W
        self.a0 = np.zeros(3)
        self.a0[:d] = basis @ centre
        winv = np.linalg.inv(W)  # hull coordinates z -> linear light: W^-1 (basis^T z + centre)
        self.back = np.zeros((3, 4))
        self.back[:, :d] = winv @ basis.T
        self.back[:, 3] = winv @ centre
        self._projection(Q, facets)

    def _read_tables(self):
        """Set the tables from ``tables_file`` if it holds them all; False if absent or unreadable."""
        tables = read_tables(self.tables_file, _TABLES)
        if tables is None:
            return False
        tables["d"] = int(tables["d"])
        self.__dict__.update(tables)
        return True

    def save_tables(self):
        """Write the tables to ``tables_file``, for the next Mixer of this palette."""
        save_tables(self.tables_file, {name: getattr(self, name) for name in _TABLES})

    def _projection(self, Q, facets):
        """Tables on a 33³ grid over linear RGB: the nearest hull point of each node (``proj``) and
        the simplex that holds it (``start``, where each pixel's walk begins)."""
        g = np.linspace(0.0, 1.0, _LUT)
        X = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
        Z = np.zeros((len(X), 3))
        Z[:, :self.d] = X @ self.A[:self.d].T - self.a0[:self.d]
        start, mn = np.empty(len(Z), np.int64), np.empty(len(Z))
        _search_all(Z, self.d, self.origin, self.inv, start, mn)
        node_in = (mn >= -1e-9).reshape(_LUT, _LUT, _LUT)
        # a cell whose 8 corners lie in the (convex) hull lies in it: there a colour maps to itself
        # (with a full-rank palette; a flat or collinear one moves every colour onto its plane/line)
        interior = np.ones((_LUT - 1,) * 3, bool)
        for corner in np.ndindex(2, 2, 2):
            interior &= node_in[corner[0]:_LUT - 1 + corner[0], corner[1]:_LUT - 1 + corner[1],
                                corner[2]:_LUT - 1 + corner[2]]
        self.interior = interior & (self.d == 3)
        Q3 = np.zeros((len(Q), 3))
        Q3[:, :self.d] = Q
        out = np.zeros((len(X), 3))
        _project_nodes(Z, mn >= -1e-9, np.ascontiguousarray(facets, dtype=np.int64), Q3, self.d, out)
        _search_all(out, self.d, self.origin, self.inv, start, mn)
        self.proj = np.ascontiguousarray(out[:, :max(self.d, 1)].reshape(_LUT, _LUT, _LUT, -1))
        self.start = np.ascontiguousarray(start.reshape(_LUT, _LUT, _LUT), dtype=np.int64)

    def project(self, img, decode):
        """``img`` float32 ``(H, W, 3)`` -> float32 linear light, each colour moved to the nearest
        point of the palette's hull (the gamut mapping of :meth:`dither`; colours inside stay)."""
        out = np.empty(img.shape, np.float32)
        _project(np.ascontiguousarray(img, dtype=np.float32), decode, self.A, self.a0, self.back, self.proj,
                 self.start, self.interior, self.d, self.origin, self.inv, self.neighbours, out)
        return out

    def dither(self, img, mask, decode, prefilter=True):
        """``img`` float32 ``(H, W, 3)`` in ``[0, 1]``; ``decode`` float64 table (values -> linear,
        linearly interpolated); ``mask`` float64 ``(h, w)`` tiled. -> palette indices ``(H, W)``.

        ``prefilter``: mix the 3x3 binomial filter of the pixel's light (see the module docstring;
        a palette on a line, such as ``bw``, is never filtered); False mixes the pixel's own."""
        out = np.empty(img.shape[:2], np.uint8 if self.index.max() < 256 else np.int32)
        _dither(np.ascontiguousarray(img, dtype=np.float32), decode, np.ascontiguousarray(mask, dtype=np.float64),
                self.A, self.a0, self.proj, self.start, self.d, self.origin, self.inv, self.neighbours,
                self.simplices, self.index, bool(prefilter) and self.d >= 2, out)
        return out
