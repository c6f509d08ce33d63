"""The filter: identity at zero weights, domain, determinism, tabulated vs direct kernel, gridded
dimensions, adaptive radius, neighbour search against brute force."""
import numpy as np
import pytest
import torch
from hypothesis import given, settings, strategies as st

from e2e_apps.core.apply import apply_filter
from e2e_apps.training.filter import Filter
from e2e_apps.core.neighbours import pairs_adaptive, pairs_within
from e2e_apps.core.points import PLAIN_INITS, initial_points
from e2e_apps.errors import InputError


def random_filter(dim=2, kernel="rbf", seed=0, scale=0.3, **kw):
    f = Filter(dim, iterations=3, kernel=kernel, **kw)
    with torch.no_grad():
        f.weights.copy_(scale * torch.randn(f.weights.shape, generator=torch.Generator().manual_seed(seed),
                                            dtype=torch.float64))
    return f


def test_zero_weights_are_the_identity():
    x = initial_points(300, 2, "random", seed=1)
    assert np.allclose(apply_filter(Filter(2), x), x, atol=1e-12)


@pytest.mark.parametrize("kernel", ["rbf", "radial"])
def test_output_in_domain_and_deterministic(kernel):
    f = random_filter(kernel=kernel, scale=2.0)
    x = initial_points(500, 2, "jitter", seed=3)
    y1, y2 = apply_filter(f, x), apply_filter(f, x)
    assert y1.shape == x.shape and np.all((y1 >= 0) & (y1 < 1))
    assert np.array_equal(y1, y2)


@pytest.mark.parametrize("dim, kernel", [(1, "rbf"), (2, "rbf"), (3, "rbf"), (2, "radial"), (4, "radial")])
def test_tabulated_kernel_matches_direct_sum(dim, kernel):
    f = random_filter(dim, kernel)
    u = torch.rand(2000, dim, dtype=torch.float64, generator=torch.Generator().manual_seed(0)) * 2.2 - 1.1
    direct, table = f.kernel_direct(u, 1), f.kernel_values(u, 1)
    assert torch.max(torch.abs(direct - table)) <= (2e-3 if dim < 3 else 1e-2) * torch.max(torch.abs(direct))


def test_steps_are_bounded_by_the_radius():
    """The guarded denominator keeps every displacement below reach * h, whatever the weights."""
    f = Filter(2, iterations=1, reach=2.0)
    with torch.no_grad():
        f.weights.fill_(-50.0)
    x = initial_points(400, 2, "random", seed=2)
    d = apply_filter(f, x) - x
    d -= np.round(d)
    assert np.max(np.linalg.norm(d, axis=1)) < 2.0 / np.sqrt(400)


def test_unit_channel_moves_by_the_radius_along_unit_directions():
    """Two points far closer than the radius: an offset move ``k d`` barely parts them, a unit
    move ``k' r d̂`` parts them by a step that does not depend on their distance; still bounded
    by the radius."""
    x = np.array([[0.5, 0.5], [0.5 + 1e-5, 0.5 + 1e-5], [0.1, 0.1]])
    gaps = []
    for unit in (False, True):
        f = Filter(2, iterations=1, rbfs=8, reach=2.0, unit=unit)
        with torch.no_grad():
            f.weights[:, 8 if unit else 0:] = -1.0
        y = apply_filter(f, x, spacing=0.1)
        gaps.append(np.linalg.norm(y[1] - y[0]))
    assert gaps[0] < 1e-4 < 0.01 < gaps[1] < 2 * 2.0 * 0.1
    y = apply_filter(f, x, spacing=0.1)
    assert np.allclose((y[1] - y[0])[0], (y[1] - y[0])[1])  # along the pair's own direction


def test_fixed_dimensions_do_not_move():
    f = random_filter(3, fixed=(0, 1), scale=1.0)
    x = initial_points(512, 3, "random", seed=4)
    y = apply_filter(f, x, spacing=(1 / 16, 1 / 16, 1 / 8))
    assert np.array_equal(y[:, :2], x[:, :2]) and not np.allclose(y[:, 2], x[:, 2])


def test_verlet_lists_match_rebuilding_every_iteration(monkeypatch):
    """The skin only adds pairs beyond the reach, where the window is zero: same result."""
    import e2e_apps.training.filter as module

    f = random_filter(2, kernel="radial", scale=1.0)
    x = initial_points(400, 2, "random", seed=6)
    def forward():
        with torch.no_grad():
            return f(torch.as_tensor(x[None]))[0].numpy()

    with_skin = forward()
    monkeypatch.setattr(module, "SKIN", 0.0)
    monkeypatch.setattr(module, "_max_move", lambda *a: float("inf"))  # rebuild at every iteration
    assert np.allclose(with_skin, forward(), atol=1e-12)


def test_adaptive_density_runs_and_stays_in_domain():
    f = random_filter(2)
    x = initial_points(600, 2, "random", seed=5)
    y = apply_filter(f, x, density=lambda p: 0.5 + p[..., 0] * 1.0)
    assert np.all((y >= 0) & (y < 1)) and not np.allclose(x, y)


def brute_pairs(x, r, scale=None):
    s = np.ones(x.shape[1]) if scale is None else np.asarray(scale)
    d = x[None] - x[:, None]
    d = (d - np.round(d)) * s
    close = np.linalg.norm(d, axis=-1) < r
    np.fill_diagonal(close, False)
    return set(zip(*np.nonzero(close)))


@settings(max_examples=20, deadline=None)
@given(n=st.integers(2, 80), dim=st.integers(1, 3), r=st.floats(0.05, 0.45), seed=st.integers(0, 1000))
def test_pairs_match_brute_force(n, dim, r, seed):
    x = np.random.default_rng(seed).random((n, dim))
    I, J = pairs_within(x, r)
    assert np.all(I < J)
    assert set(zip(I.tolist(), J.tolist())) | set(zip(J.tolist(), I.tolist())) == brute_pairs(x, r)


def test_adaptive_pairs_cover_the_symmetric_radius():
    rng = np.random.default_rng(0)
    x, radii = rng.random((200, 2)), rng.uniform(0.02, 0.15, 200)
    I, J = pairs_adaptive(x, radii)
    assert np.all(I < J)
    found = set(zip(I.tolist(), J.tolist())) | set(zip(J.tolist(), I.tolist()))
    d = x[None] - x[:, None]
    dist = np.linalg.norm(d - np.round(d), axis=-1)
    need = (dist < 0.5 * (radii[:, None] + radii[None])) & ~np.eye(200, dtype=bool)
    assert set(zip(*np.nonzero(need))) <= found


@pytest.mark.parametrize("method", PLAIN_INITS)
def test_initialisations(method):
    x = initial_points(777, 3, method, seed=9)
    assert x.shape == (777, 3) and np.all((x >= 0) & (x < 1))
    assert np.array_equal(x, initial_points(777, 3, method, seed=9))
    assert not np.array_equal(x, initial_points(777, 3, method, seed=10))


def test_stratified_inits_have_one_point_per_cell():
    x = initial_points(1024, 2, "jitter", seed=0)
    cells = np.floor(x * 32).astype(int)
    assert len({tuple(c) for c in cells}) == 1024


@pytest.mark.parametrize("bad", [dict(n=0), dict(n=-5), dict(n=2.5), dict(dim=0), dict(method="gauss")])
def test_bad_init_arguments(bad):
    args = dict(n=10, dim=2, method="random") | bad
    with pytest.raises(InputError):
        initial_points(**args)


def test_bad_points_are_rejected():
    f = Filter(2)
    with pytest.raises(InputError, match="NaN"):
        apply_filter(f, np.array([[0.1, np.nan], [0.2, 0.3]]))
    with pytest.raises(InputError, match="shape"):
        apply_filter(f, np.zeros((10, 3)))
