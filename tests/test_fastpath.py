"""The numba cell-list search (core.cells) and the compiled filter application (core.fastpath)."""
import numba
import numpy as np
import pytest
import torch

import e2e_apps
from e2e_apps.core.cells import neighbour_lists, neighbour_lists_adaptive, pairs_adaptive_cells, pairs_within_cells
from e2e_apps.core import fastpath
from e2e_apps.core.fastpath import apply_fast
from e2e_apps.training.filter import numpy_density
from e2e_apps.training.filter import Filter
from e2e_apps.core.neighbours import pairs_adaptive, pairs_within
from e2e_apps.errors import InputError


def _set(i, j):
    return set(zip(np.asarray(i).tolist(), np.asarray(j).tolist()))


def _brute(x, bound, scale=None, strict=False):
    """All pairs ``i < j`` on the torus with distance ``<= bound`` (``< bound`` if strict);
    ``bound`` scalar or ``(N, N)``."""
    d = x[None, :, :] - x[:, None, :]
    d -= np.round(d)
    if scale is not None:
        d = d * np.asarray(scale)
    dist = np.sqrt((d * d).sum(-1))
    ok = dist < bound if strict else dist <= bound
    i, j = np.nonzero(np.triu(ok, 1))
    return _set(i, j)


def _torus_diff(a, b):
    d = a - b
    return np.abs(d - np.round(d)).max()


def _forward64(filt, x, spacing=None, density=None, dtype=torch.float64):
    """``Filter.forward`` on a float64 copy (local iterations only), numpy in and out, wrapped."""
    ref = Filter.from_record(filt.to_record())
    ref.global_steps = 0
    with torch.no_grad():
        out = ref.to(dtype)(torch.as_tensor(x, dtype=dtype)[None], spacing=spacing, density=density)[0]
    out = out.double().numpy()
    out = out - np.floor(out)
    out[:, list(filt.fixed)] = x[:, list(filt.fixed)]
    return out


@pytest.mark.parametrize("n, dim, radius, scale", [
    (2, 2, 0.3, None), (2, 2, 0.6, None), (3, 1, 0.45, None), (100, 1, 0.02, None), (400, 2, 0.08, None),
    (300, 2, 0.49, None), (300, 2, 0.5, None), (200, 2, 0.8, None), (300, 3, 0.2, None), (150, 4, 0.45, None),
    (120, 5, 0.6, None), (500, 2, 3.0, [30.0, 12.0]), (400, 3, 1.5, [6.0, 6.0, 40.0]), (50, 2, 1e-4, None),
])
def test_pairs_within_cells(n, dim, radius, scale):
    x = np.random.default_rng(n + dim).random((n, dim))
    want = _brute(x, radius, scale)
    got = pairs_within_cells(x, radius, scale)
    assert got[0].dtype == np.int64 and np.all(got[0] < got[1])
    assert len(got[0]) == len(want) and _set(*got) == want
    assert _set(*pairs_within(x, radius, scale)) == want
    order, offs, nbr = neighbour_lists(x, radius, scale)  # CSR, both directions, sorted frame
    i = np.repeat(order, np.diff(offs))
    j = order[nbr]
    assert np.all(i != j) and _set(np.minimum(i, j), np.maximum(i, j)) == want and len(i) == 2 * len(want)


@pytest.mark.parametrize("n, dim, ratio", [(2, 2, 3.0), (600, 2, 100.0), (300, 3, 30.0), (80, 5, 10.0),
                                           (200, 1, 100.0)])
def test_pairs_adaptive_cells(n, dim, ratio):
    rng = np.random.default_rng(n)
    x = rng.random((n, dim))
    r = 1.5 * n ** (-1.0 / dim) * np.exp(rng.uniform(0, np.log(ratio), n)) / ratio ** (0.5 / dim)
    r[: n // 10] = r[0]  # ties
    want = _brute(x, np.maximum(r[:, None], r[None, :]), strict=True)
    assert _set(*pairs_adaptive_cells(x, r)) == want
    assert _set(*pairs_adaptive(x, r)) == want
    order, offs, nbr = neighbour_lists_adaptive(x, r)
    i, j = np.repeat(order, np.diff(offs)), order[nbr]
    assert _set(np.minimum(i, j), np.maximum(i, j)) == want and len(i) == 2 * len(want)


def _random_filter(dim, kernel, unit=False, fixed=(), iterations=3, seed=0):
    filt = Filter(dim, iterations=iterations, rbfs=8, kernel=kernel, unit=unit, fixed=fixed,
                  reach=[2.5, 3.0, 2.0][:iterations])
    with torch.no_grad():
        filt.weights.copy_(torch.as_tensor(np.random.default_rng(seed).normal(0.0, 0.3, filt.weights.shape)))
    return filt


def _density_np(p):
    return 0.1 + 1.8 * (0.5 + 0.5 * np.sin(2 * np.pi * p[:, 0]))


def _density_torch(x):
    return 0.1 + 1.8 * (0.5 + 0.5 * torch.sin(2 * np.pi * x[..., 0]))


@pytest.mark.parametrize("kernel, unit, dim", [("rbf", False, 2), ("rbf", True, 2), ("rbf", True, 3), ("rbf", False, 1),
                                               ("radial", False, 2), ("radial", False, 3), ("radial", False, 4),
                                               ("rbf", False, 4)])
@pytest.mark.parametrize("adaptive", [False, True])
def test_apply_fast_matches_forward(kernel, unit, dim, adaptive):
    filt = _random_filter(dim, kernel, unit, seed=dim)
    x = np.random.default_rng(dim).random(({1: 600, 2: 600, 3: 300}.get(dim, 150), dim))
    kw = {"density": _density_torch} if adaptive else {}
    want = _forward64(filt, x, **kw)
    got = apply_fast(filt, x, density=_density_np if adaptive else None)
    assert got.shape == x.shape and got.dtype == np.float64 and np.all((got >= 0) & (got < 1))
    assert _torus_diff(got, want) < 1e-10


@pytest.mark.parametrize("dim, kernel, unit, fixed", [(3, "rbf", True, (0, 1)), (2, "radial", False, (0,))])
def test_apply_fast_fixed_axes_and_spacing(dim, kernel, unit, fixed):
    filt = _random_filter(dim, kernel, unit=unit, fixed=fixed, iterations=2)
    yy, xx = np.mgrid[0:16, 0:16]
    grid = [(xx.ravel() + 0.5) / 16, (yy.ravel() + 0.5) / 16][:len(fixed)]
    x = np.column_stack(grid + [np.random.default_rng(0).random(256)] * (dim - len(fixed)))
    spacing = [1 / 16] * len(fixed) + [0.25] * (dim - len(fixed))
    got = apply_fast(filt, x, spacing=spacing)
    assert np.array_equal(got[:, list(fixed)], x[:, list(fixed)])
    assert _torus_diff(got, _forward64(filt, x, spacing=spacing)) < 1e-10


def test_apply_fast_shipped_filter():
    filt = e2e_apps.load_filter("blue-d2")
    x = np.random.default_rng(0).random((2000, 2))
    got = apply_fast(filt, x)
    assert _torus_diff(got, _forward64(filt, x)) < 1e-10
    assert _torus_diff(got, _forward64(filt, x, dtype=torch.float32)) < 1e-5  # torch in float32
    adaptive = apply_fast(filt, x, density=numpy_density(_density_torch))
    assert _torus_diff(adaptive, _forward64(filt, x, density=_density_torch)) < 1e-10


def test_apply_fast_deterministic_and_thread_independent():
    filt = e2e_apps.load_filter("blue-d2")
    x = np.random.default_rng(1).random((2000, 2))
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = [apply_fast(filt, x), apply_fast(filt, x, density=_density_np), pairs_within_cells(x, 0.05)[0]]
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = [apply_fast(filt, x), apply_fast(filt, x, density=_density_np), pairs_within_cells(x, 0.05)[0]]
    finally:
        numba.set_num_threads(threads)
    for a, b in zip(one, many):
        assert np.array_equal(a, b)
    assert np.array_equal(apply_fast(filt, x), one[0])


def test_apply_fast_edges():
    filt = e2e_apps.load_filter("blue-d2")
    assert np.array_equal(apply_fast(filt, np.array([[1.25, -0.5]])), [[0.25, 0.5]])
    two = np.array([[0.1, 0.2], [0.15, 0.2]])
    assert _torus_diff(apply_fast(filt, two), _forward64(filt, two)) < 1e-12
    batch = np.random.default_rng(2).random((2, 50, 2))
    assert np.array_equal(apply_fast(filt, batch)[1], apply_fast(filt, batch[1]))
    with pytest.raises(InputError):
        apply_fast(filt, np.zeros((5, 3)))
    with pytest.raises(InputError):
        apply_fast(filt, np.full((5, 2), np.nan))


@numba.njit(cache=False)
def _strip_pairs(xt, nr, nc1, start, ax, cap):
    """Every (sorted i, j, offset, |u|²) the strip scan of apply_fast meets, in its order."""
    n = xt.shape[1]
    out, off = np.empty((n * cap, 2), np.int64), np.empty((n * cap, 3))
    hj = np.empty(cap, np.int64)
    hx, hy, rh = np.empty(cap), np.empty(cap), np.empty(cap)
    cnt = 0
    for row in range(nr):
        for i in range(start[row * nc1], start[(row + 1) * nc1]):
            nh = fastpath._strip_candidates(i, row, xt, nr, nc1, start, fastpath.STRIP_AHEAD, ax[0], ax[1],
                                            hj, hx, hy, rh)
            for h in range(nh):
                out[cnt, 0], out[cnt, 1] = i, hj[h]
                off[cnt, 0], off[cnt, 1], off[cnt, 2] = hx[h], hy[h], rh[h]
                cnt += 1
    return out[:cnt], off[:cnt]


@pytest.mark.parametrize("n, ax", [(90, None), (100, None), (400, None), (1500, None), (600, (15.0, 4.0)),
                                   (600, (4.2, 19.0)), (300, "edges")])
def test_strip_scan_equals_brute_force(n, ax):
    """The hot path's neighbour search: every pair with |u| < 1 once, with its minimum-image offset."""
    rng = np.random.default_rng(n)
    x = rng.random((n, 2))
    if ax == "edges":  # points on row and cell borders and on the torus edge
        ax = (np.sqrt(n) / 2.5,) * 2
        shape = fastpath._strip_shape(np.array(ax), n)
        x[:40, 0] = rng.integers(0, shape[0], 40) / shape[0]
        x[40:80, 1] = rng.integers(0, shape[1], 40) / shape[1]
        x[80:85] = 0.0
    ax = np.array((np.sqrt(n) / 2.5,) * 2 if ax is None else ax)
    shape = fastpath._strip_shape(ax, n)
    assert shape is not None  # the case runs the strip path
    xt, _, start = fastpath._sort_cells(np.ascontiguousarray(x.T), np.arange(n), shape)
    pairs, off = _strip_pairs(xt, shape[0], shape[1], start, ax, n)
    found = {(min(i, j), max(i, j)) for i, j in pairs.tolist()}
    assert len(found) == len(pairs)  # no pair twice
    assert found == _brute(xt.T, 1.0, ax, strict=True)
    d = xt[:, pairs[:, 1]] - xt[:, pairs[:, 0]]
    d -= np.round(d)
    assert np.abs(off[:, :2] - d.T).max() < 1e-12
    assert np.abs(off[:, 2] - ((d.T * ax) ** 2).sum(1)).max() < 1e-12


@pytest.mark.parametrize("n, spacing", [(100, None), (257, None), (600, (1 / 40, 1 / 15))])
def test_strip_path_matches_forward(n, spacing):
    filt = _random_filter(2, "radial", seed=n)
    x = np.random.default_rng(n).random((n, 2))
    sp = np.broadcast_to(np.asarray(n ** -0.5 if spacing is None else spacing), (2,))
    assert all(fastpath._strip_shape(1.0 / sp / r, n) is not None for r in filt.reach.tolist())
    assert _torus_diff(apply_fast(filt, x, spacing=spacing), _forward64(filt, x, spacing=spacing)) < 1e-10
