"""The gridded filter path (core), the randomised Bayer initialisation, the slabs, the soft threshold
slices (training.slices) and the learned dither mask: the stencil path equals the generic
filter, ranks are a permutation, same seed same mask, the torus wraps (tileable), the learned mask
beats its start on the closed-form viewer's error."""
import numpy as np
import pytest
import torch

from e2e_apps.core import grid
from e2e_apps.errors import InputError
from e2e_apps.halftoning import gridded
from e2e_apps.training import grid as tgrid
from e2e_apps.training import slices
from e2e_apps.training.filter import Filter
from e2e_apps.training.program import parse
from e2e_apps.halftoning.levels import rank_normalise
from e2e_apps.halftoning.metrics import mask_metrics, slice_periodogram


def random_filter(kernel="rbf", iterations=3, reach=(2.0, 2.5, 1.5), scale=0.5, seed=0):
    """A random gridded filter; ``kernel="unit"``: rbf with the unit channel."""
    f = Filter(3, iterations=iterations, reach=list(reach)[:iterations], kernel="rbf" if kernel == "unit" else kernel,
               fixed=(0, 1), unit=kernel == "unit")
    with torch.no_grad():
        f.weights.copy_(scale * torch.randn(f.weights.shape, generator=torch.Generator().manual_seed(seed),
                                            dtype=torch.float64))
    return f


def torus_diff(a, b):
    d = np.asarray(a) - np.asarray(b)
    return np.abs(d - np.round(d)).max()


# ---------------------------------------------------------------------------------------------
# the stencil path is the generic filter
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kernel", ["rbf", "radial", "unit"])
@pytest.mark.parametrize("shape, slab, scale", [((12, 16), 4.0, 0.5), ((15, 14), 2.0, 0.25)])
def test_one_band_is_the_generic_filter(kernel, shape, slab, scale):
    """With one slab ``b`` the grid path is ``Filter.forward`` on the pixel grid with the values
    scaled by ``a`` on the torus axis and spacing ``(sqrt(b)/W, sqrt(b)/H, a/b)``."""
    f = random_filter(kernel)
    v = torch.as_tensor(np.stack([gridded.randomised_bayer(shape, s) for s in range(2)]))
    fast = tgrid.filter_grid(f, v, (slab,))
    h, w = shape
    spacing = (np.sqrt(slab) / w, np.sqrt(slab) / h, scale / slab)
    generic = f(tgrid.grid_points(v * scale), spacing=spacing)[..., 2].reshape(v.shape)
    assert torus_diff(scale * fast.detach(), generic.detach()) < 1e-9
    assert np.abs((fast - v).detach().numpy()).max() > 0.05  # the filter did something


@pytest.mark.parametrize("kernel", ["rbf", "unit"])
def test_grid_path_is_differentiable_like_the_generic_one(kernel):
    f = random_filter(kernel, iterations=2)
    v = torch.as_tensor(gridded.randomised_bayer((10, 12), 3))[None]
    sp = (2.0 / 12, 2.0 / 10, 0.5 / 4.0)
    target = torch.linspace(0, 1, 120, dtype=torch.float64).reshape(1, 10, 12)
    g1 = torch.autograd.grad((tgrid.filter_grid(f, v, (4.0,)) * target).sum(), f.weights)[0]
    out = f(tgrid.grid_points(0.5 * v), spacing=sp)[..., 2].reshape(1, 10, 12)
    g2 = torch.autograd.grad((out * target).sum() / 0.5, f.weights)[0]
    assert torch.allclose(g1, g2, atol=1e-8, rtol=1e-6)


@pytest.mark.parametrize("kernel, rerank", [("rbf", False), ("unit", False), ("unit", True)])
def test_numpy_fast_path_equals_torch_path(kernel, rerank):
    f = random_filter(kernel)
    bands = gridded.slab_bands(2, 32, 2)
    for shape in [(20, 24), (33, 17)]:
        v = gridded.randomised_bayer(shape, 1)
        ref = tgrid.filter_grid(f, torch.as_tensor(v, dtype=torch.float32)[None], bands, rerank=rerank,
                               band_of=gridded.band_of(bands))[0]
        fast = grid.apply_grid(f, v, bands, rerank=rerank, band_of=gridded.band_of(bands))
        assert np.abs(fast - ref.detach().numpy()).max() < 2e-6  # float32


def test_rerank_gives_exact_levels_before_each_iteration_and_passes_gradients_straight_through():
    v = torch.tensor([[0.3, -0.1, 0.9, 0.35]], dtype=torch.float64, requires_grad=True)
    r = tgrid._ranked(v.reshape(-1), 1)
    assert torch.equal(r.detach(), torch.tensor([0.375, 0.125, 0.875, 0.625], dtype=torch.float64))
    r.backward(torch.arange(4.0, dtype=torch.float64))
    assert torch.equal(v.grad, torch.arange(4.0, dtype=torch.float64)[None])
    f = random_filter("unit", iterations=2)
    second = Filter(3, 1, f.rbfs, [f.reach[1]], f.width, fixed=(0, 1), unit=True)
    with torch.no_grad():
        second.weights.copy_(f.weights[1:])
    x = gridded.randomised_bayer((16, 16), 2)
    first = grid.apply_grid(f, x, (4.0,), iterations=1)
    expect = grid.apply_grid(second, gridded.rank_levels(first), (4.0,))
    assert np.array_equal(grid.apply_grid(f, x, (4.0,), rerank=True), expect)
    assert not np.allclose(grid.apply_grid(f, x, (4.0,)), expect, atol=1e-3)


def test_unit_channel_orders_nearly_equal_values():
    """Two neighbours whose values nearly coincide: offset moves (``k d``) barely part them, the
    unit channel moves each by a step of the kernel's size whatever their difference."""
    v = np.full((9, 9), 0.9)
    v[4, 4], v[4, 5] = 0.5, 0.5 + 1e-6
    plain, unit = Filter(3, 1, 8, 2.0, fixed=(0, 1)), Filter(3, 1, 8, 2.0, fixed=(0, 1), unit=True)
    with torch.no_grad():
        plain.weights.fill_(-1.0)
        unit.weights[:, 8:] = -1.0  # the unit kernel only
    gap = [np.diff(grid.apply_grid(f, v, (8.0,))[4, 4:6])[0] for f in (plain, unit)]  # window ±0.25: the pair only
    assert abs(gap[0]) < 1e-5 and abs(gap[1]) > 1e-2
    assert gap[1] > 0  # negative kernel: they repel, the order is kept


def test_grid_filter_rejects_wrong_filters_and_shapes():
    with pytest.raises(InputError):
        tgrid.filter_grid(Filter(3, fixed=(0,)), torch.zeros(1, 4, 4), (4.0,))
    with pytest.raises(InputError):
        tgrid.filter_grid(Filter(3, fixed=(0, 1)), torch.zeros(4, 4), (4.0,))
    with pytest.raises(InputError):
        gridded.slab_bands(0, 8)
    with pytest.raises(InputError):
        gridded.slab_bands(8, 4)


def test_slab_bands_and_band_index():
    assert gridded.slab_bands(2, 64, 2) == (2.0, 4.0, 8.0, 16.0, 32.0, 64.0)
    assert gridded.slab_bands(4, 4) == (4.0,)
    bands = gridded.slab_bands(2, 64, 2)
    v = np.array([0.5, 0.3, 0.75, 0.1, 0.9, 1 / 64, 63 / 64, 1e-4, 0.0, 1.0])
    # b(v) = 1/min(v, 1 - v): 2, 3.3, 4, 10, 10, 64, 64, then clamped to the last band
    assert gridded.band_index(v, bands).tolist() == [0, 1, 1, 2, 2, 5, 5, 5, 5, 5]
    assert gridded.band_index(v, (4.0,)).tolist() == [0] * len(v)


def test_extreme_values_reach_far_only_with_far_bands():
    """Two shadow pixels 6 px apart see each other through the band of their slab (b = 64: reach
    2·8 px), not through the mid-tone slab alone (b = 2: reach 2·1.4 px)."""
    f = random_filter(iterations=1, reach=(2.0,))
    v = np.full((24, 24), 0.5)
    v[12, 9], v[12, 15] = 0.015, 0.016
    alone = v.copy()
    alone[12, 15] = 0.5

    def moved(bands, img):
        return grid.apply_grid(f, img, bands, band_of=gridded.band_of(bands))[12, 9] - img[12, 9]

    near, far = (2.0,), gridded.slab_bands(2, 64, 2)
    assert moved(near, v) == pytest.approx(moved(near, alone), abs=1e-9)
    assert abs(moved(far, v) - moved(far, alone)) > 1e-4


# ---------------------------------------------------------------------------------------------
# randomised Bayer
# ---------------------------------------------------------------------------------------------
def ranks(m):
    return np.rint(m * m.size - 0.5).astype(np.int64)


@pytest.mark.parametrize("shape", [(16, 16), (8, 32), (37, 100), (1, 1), (1, 7), (3, 5)])
def test_randomised_bayer_is_a_permutation(shape):
    m = gridded.randomised_bayer(shape, 4)
    assert m.shape == shape and np.array_equal(np.sort(ranks(m).ravel()), np.arange(m.size))
    assert np.array_equal(m, gridded.randomised_bayer(shape, 4))
    if m.size > 8:
        assert not np.array_equal(m, gridded.randomised_bayer(shape, 5))


def block_counts(r, level, side):
    """Number of pixels with rank < level in each side x side block."""
    n = r.shape[0] // side
    return (r < level).reshape(n, side, r.shape[1] // side, side).sum((1, 3))


def test_randomised_bayer_is_stratified_without_a_lattice():
    m = ranks(gridded.randomised_bayer((32, 32), 0))  # 1024 pixels
    for dy in range(8):  # undo the random toroidal shift (the block origin)
        for dx in range(8):
            r = np.roll(m, (-dy, -dx), (0, 1))
            if (block_counts(r, 16, 8) == 1).all():
                break
        else:
            continue
        break
    else:
        pytest.fail("no block origin with one level-1/64 dot per 8x8 block")
    assert (block_counts(r, 64, 4) == 1).all()  # level 1/16: one dot per 4x4 block
    assert (block_counts(r, 32, 8) == 2).all()  # level 1/32: two per 8x8
    assert (block_counts(r, 256, 2) == 1).all()  # level 1/4: one per 2x2 cell
    half = (r < 512).reshape(16, 2, 16, 2).transpose(0, 2, 1, 3).reshape(-1, 2, 2)
    assert all(c[0, 0] == c[1, 1] != c[0, 1] for c in half)  # level 1/2: each cell's pair is diagonal
    cells = (r < 64).reshape(8, 4, 8, 4).transpose(0, 2, 1, 3).reshape(-1, 16).argmax(1)
    assert len(set(cells.tolist())) > 8  # the level-1/16 dot sits anywhere in its block: no lattice


def test_randomised_bayer_closed_form_matches_proportional_merge(monkeypatch):
    """Power-of-two sides use the closed form; the general proportional merge gives the same."""
    a = gridded.randomised_bayer((16, 32), 7)
    monkeypatch.setattr(gridded, "_is_power_of_two", lambda n: False)
    assert np.array_equal(gridded.randomised_bayer((16, 32), 7), a)


# ---------------------------------------------------------------------------------------------
# soft threshold slices
# ---------------------------------------------------------------------------------------------
def test_sharp_slices_equal_the_benchmark_periodogram():
    m = gridded.randomised_bayer((16, 24), 2)
    t = np.array([0.1, 0.5, 0.8])
    S, g = slices.slice_spectra(torch.as_tensor(m)[None], t, tau=1e-6)
    for k, level in enumerate(t):
        ref, g_ref = slice_periodogram(m, level)
        assert float(g[0, k]) == pytest.approx(g_ref)
        assert np.allclose(S[0, k].numpy(), ref, atol=1e-9)


def test_threshold_loss_prefers_stratified_masks():
    rng = np.random.default_rng(0)
    levels = slices.slice_levels(16, rng)
    white = torch.as_tensor(rng.permutation(64 * 64).reshape(1, 64, 64) / 4096.0)
    bayer = torch.as_tensor(gridded.randomised_bayer((64, 64), 0))[None]
    lw, lb = (slices.threshold_loss(v, levels, 8 / 4096) for v in (white, bayer))
    assert float(lb) < 0.6 * float(lw)
    # quantile thresholds: a dot fraction is the same whatever the value histogram
    assert float(slices.threshold_loss(0.5 * bayer + 0.2, levels, 4 / 4096)) == pytest.approx(float(lb), rel=1e-9)


def test_lowpass_loss_is_one_for_white_noise_and_low_for_blue_noise():
    from e2e_apps.halftoning.masks import void_and_cluster

    rng = np.random.default_rng(1)
    levels = torch.as_tensor(slices.slice_levels(32, rng))
    white = torch.as_tensor(np.stack([rng.permutation(4096).reshape(64, 64) / 4096.0 for _ in range(4)]))
    vac = torch.as_tensor(void_and_cluster(64, seed=2))[None]
    assert float(slices.lowpass_loss(white, levels, 1e-6)) == pytest.approx(1.0, abs=0.1)
    assert float(slices.lowpass_loss(vac, levels, 1e-6)) < 0.3


def test_threshold_fraction_sets_the_shadow_and_highlight_levels():
    """``threshold(grid(s, xy), f)``: the loss sees the levels of ``slice_levels(32, rng, f)``; f = 0
    and f = 1 give different losses on the same mask, the default equals f = 0.5."""
    v = torch.as_tensor(np.stack([gridded.randomised_bayer((32, 32), i) for i in range(2)]))
    losses = {}
    for text in ("bn(threshold(grid(s, xy)))", "bn(threshold(grid(s, xy), 0.5))", "bn(threshold(grid(s, xy), 0))",
                 "bn(threshold(grid(s, xy), 1))"):
        p = parse(text)
        losses[text] = float(p(tgrid.grid_points(v)))
    values = list(losses.values())
    assert values[0] == values[1] and values[2] != values[3]
    levels = slices.slice_levels(32, np.random.default_rng(0), 0.25)
    assert np.sum((levels <= 1 / 8) | (levels >= 7 / 8)) == 8


def test_uniformity_loss():
    assert float(tgrid.uniformity_loss(torch.as_tensor((np.arange(100) + 0.5) / 100)[None])) < 1e-12
    assert float(tgrid.uniformity_loss(torch.full((1, 100), 0.5, dtype=torch.float64))) == pytest.approx(1.0, rel=1e-3)


def test_threshold_operator_in_sample_programs():
    p = parse("bn(threshold(grid(s, xy))) + discrepancy(threshold(grid(s, xy))) + 0.1*uniform(grid(s, xy))")
    assert p.fixed == (0, 1)
    v = torch.as_tensor(np.stack([gridded.randomised_bayer((32, 48), i) for i in range(2)]))
    p.calls = 0
    a = p(tgrid.grid_points(v))
    p.calls = 0
    assert torch.equal(a, p(tgrid.grid_points(v))) and torch.isfinite(a)
    for bad in ["pcf(threshold(grid(s, xy)))", "bn(threshold(s))", "bn(threshold(grid(s, xy)), fmax=3)",
                "discrepancy(threshold(grid(s, xy)), sigma_min=-1)", "bn(threshold(grid(s, xy), 1.5))",
                "bn(threshold(grid(s, xy), 0.25, 0.5))", "bn(threshold(grid(s, xy), xy))"]:
        with pytest.raises(InputError):
            parse(bad)


# ---------------------------------------------------------------------------------------------
# the shipped learned mask
# ---------------------------------------------------------------------------------------------
def shipped():
    from e2e_apps.halftoning import learned

    try:
        return learned.shipped_filter()
    except NotImplementedError:
        return None


def test_the_learned_mask_filter_ships():
    assert shipped() is not None  # filters/bluemask-d3.v7.npz (python scripts/train.py bluemask-d3)


@pytest.mark.parametrize("shape", [(64, 64), (40, 72), (5, 3)])
def test_learned_mask_ranks_are_a_permutation(shape):
    from e2e_apps.halftoning.learned import learned_mask

    m = learned_mask(shape, seed=3)
    assert m.shape == shape and np.array_equal(np.sort(ranks(m).ravel()), np.arange(m.size))
    assert np.allclose(np.sort(m.ravel()), (np.arange(m.size) + 0.5) / m.size, rtol=0, atol=1e-12)  # exact levels


def test_learned_mask_is_deterministic_per_seed():
    from e2e_apps.halftoning.learned import learned_mask

    a, b, c = learned_mask(48, 1), learned_mask(48, 1), learned_mask(48, 2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_learned_filter_settings_live_in_its_file():
    from e2e_apps.halftoning.learned import mask_settings

    bands, passes, rerank = mask_settings(shipped())
    assert len(bands) >= 1 and passes >= 1 and rerank
    assert shipped().settings["start"] == "randomised-bayer"


def test_learned_filter_wraps_around_the_torus():
    """Tileable: shifting the input toroidally shifts the output the same way (no seam anywhere),
    so the mask's last column continues into its first."""
    from e2e_apps.halftoning.learned import mask_settings

    filt = shipped()
    bands, passes, rerank = mask_settings(filt)
    v = gridded.randomised_bayer((48, 40), 5)
    args = (bands, passes, rerank)
    out = grid.refine(filt, v, *args, band_of=gridded.band_of(bands))
    shifted = grid.refine(filt, np.roll(v, (17, -11), (0, 1)), *args, band_of=gridded.band_of(bands))
    assert np.abs(shifted - np.roll(out, (17, -11), (0, 1))).max() < 1e-6


def test_learned_mask_beats_its_start_on_held_out_seeds():
    """The filter lowers the closed-form viewer's error of its randomised Bayer start (flat-grey
    PSNR of the Gaussian-1.5-blurred halftones) by at least 1 dB on seeds it never saw, and keeps
    the low frequencies below half of white noise's."""
    from e2e_apps.halftoning.learned import learned_mask
    from e2e_apps.halftoning.viewer import viewer_psnr

    for s in (11, 12):
        assert viewer_psnr(learned_mask(64, s)) > viewer_psnr(gridded.randomised_bayer((64, 64), s)) + 1.0
    leak = np.mean([mask_metrics(learned_mask(64, s))["leakage_mean"] for s in (11, 12)])
    white = np.mean([mask_metrics(rank_normalise(np.random.default_rng(s).random((64, 64))))["leakage_mean"]
                     for s in (11, 12)])
    assert leak < 0.5 * white, (leak, white)


@pytest.mark.parametrize("make", [lambda r: r.random(5000), lambda r: np.round(r.random(3000), 2),  # many ties
                                  lambda r: r.normal(size=(40, 50)).astype(np.float32), lambda r: np.zeros(7),
                                  lambda r: np.r_[r.random(2000), 1e12],  # skewed: the argsort fallback
                                  lambda r: np.array([0.5])])
def test_rank_levels_is_the_stable_argsort_rank(make):
    x = make(np.random.default_rng(4))
    order = np.argsort(x.ravel(), kind="stable")
    ranks = np.empty(x.size, np.int64)
    ranks[order] = np.arange(x.size)
    assert np.array_equal(gridded.rank_levels(x), ((ranks + 0.5) / x.size).reshape(x.shape))



def test_kernel_tables_are_every_iterations_tables_in_one_product():
    f = random_filter("unit", iterations=2)
    tables = f.kernel_tables()
    assert tables.shape == (2, 2) + (49,) * 3
    for level in range(2):
        for channel in range(2):
            assert torch.allclose(tables[level, channel], f.kernel_table(level, channel=channel), atol=1e-12)
