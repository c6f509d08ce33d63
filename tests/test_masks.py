"""Masks v2: the compiled void-and-cluster, the closed-form viewer's error, blur-matched masks,
shipped masks and the exact ImageMagick export."""
import os
import shutil
import subprocess
import time

import numpy as np
import pytest

from e2e_apps.errors import InputError
from e2e_apps.halftoning import dither_mask, halftone, load_mask
from e2e_apps.halftoning.blur import parse_blur
from e2e_apps.halftoning.export import export_mask
from e2e_apps.halftoning.masks import SHIPPED_SIZES, shipped_mask, white_noise
from e2e_apps.halftoning.metrics import mask_metrics
from e2e_apps.halftoning.vac import gaussian_kernel, torus_window, void_and_cluster, void_and_cluster_numpy
from e2e_apps.halftoning.viewer import (_pair_sum, matched_mask, refine_swaps, score_peak, swap_delta, viewer_error,
                                        viewer_error_brute, viewer_psnr, viewer_window)


def exact(m):
    return np.array_equal(np.sort(m.ravel()), (np.arange(m.size) + 0.5) / m.size)


# ---------------------------------------------------------------------------------------------
# the closed form
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("blur", ["gaussian:1.5", "gaussian:0.6", "box:3", "binomial:5", "gaussian:4"])
@pytest.mark.parametrize("shape", [(8, 8), (6, 10), (12, 12)])
def test_closed_form_equals_the_brute_force_level_average(blur, shape):
    """On small tori (kernels wider than the torus included: their periodic images add up)."""
    for m in (void_and_cluster(shape, seed=1), white_noise(shape, seed=2)):
        assert viewer_error(m, blur) == pytest.approx(viewer_error_brute(m, blur), rel=1e-10, abs=1e-13)


def test_closed_form_ranks_masks_as_the_brute_force_does():
    blue, white = void_and_cluster(16, seed=0), white_noise(16, seed=0)
    assert viewer_error(blue) < 0.5 * viewer_error(white)
    assert viewer_error_brute(blue) < 0.5 * viewer_error_brute(white)


@pytest.mark.parametrize("blur", ["gaussian:1.5", "box:3"])
def test_swap_deltas_equal_recomputation(blur):
    rng = np.random.default_rng(0)
    m = void_and_cluster((16, 12), seed=2)
    oy, ox, a = viewer_window(blur, m.shape)
    base = _pair_sum(m, oy, ox, a)
    for _ in range(20):
        i, j = rng.choice(m.size, 2, replace=False)
        if _ % 4 == 0:  # neighbours: the pair itself must stay out of both sums
            j = (i + 1) % m.size
        s = m.ravel().copy()
        s[i], s[j] = s[j], s[i]
        assert swap_delta(m, i, j, blur) == pytest.approx(_pair_sum(s.reshape(m.shape), oy, ox, a) - base,
                                                          rel=1e-9, abs=1e-12)


def test_swap_refinement_lowers_the_error_and_keeps_the_levels():
    m = white_noise(24, seed=1)
    r, kept = refine_swaps(m, "gaussian:1.5", sweeps=2, seed=0)
    assert kept > 0 and exact(r) and viewer_error(r) < viewer_error(m)
    assert np.array_equal(r, refine_swaps(m, "gaussian:1.5", sweeps=2, seed=0)[0])


# ---------------------------------------------------------------------------------------------
# the compiled void-and-cluster
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("shape", [(32, 32), (24, 40)])
def test_fast_void_and_cluster_follows_the_numpy_reference(shape):
    """With the reference's kernel (5.3 sigma) the compiled one takes the same decisions: all but a
    few ranks agree (energies summed in another order part near-ties differently)."""
    ref = void_and_cluster_numpy(shape, seed=3)
    fast = void_and_cluster(shape, seed=3, kernel=gaussian_kernel(1.5, truncate=5.3))
    assert np.mean(ref == fast) > 0.95
    assert abs(mask_metrics(ref)["leakage_mean"] - mask_metrics(fast)["leakage_mean"]) < 0.01
    assert abs(viewer_psnr(ref) - viewer_psnr(fast)) < 0.05


def _vac_full_argmax(shape, seed, kernel):
    """The compiled V&C's phases with a full argmax per step (ties to the lower 8×8 tile, then the
    lower pixel) and the same energy arithmetic: what its lazy max structure must reproduce."""
    from e2e_apps.halftoning import vac

    h, w = shape
    n = h * w
    oy, ox, wt = torus_window(kernel, shape)
    tile = (np.arange(n) // w >> 3) * ((w + 7) >> 3) + (np.arange(n) % w >> 3)
    win = [((q // w + oy) % h) * w + (q % w + ox) % w for q in range(n)]

    def top(key):
        c = np.flatnonzero(key == key.max())
        return int(c[np.lexsort((c, tile[c]))[0]])

    rng = np.random.default_rng(seed)
    ones = max(1, min(n // 2, int(round(0.1 * n))))
    proto = np.zeros(n, dtype=bool)
    proto[rng.choice(n, size=ones, replace=False)] = True
    e = vac._energy_of(proto, h, w, oy, ox, wt)
    k0, k1 = np.where(proto, e, -np.inf), np.where(proto, -np.inf, -e)
    for _ in range(10 * n):
        moved = []
        for ka, kb in ((k0, k1), (k1, k0)):
            p = top(ka)
            ka[win[p]] -= wt
            kb[win[p]] += wt
            kb[p], ka[p] = -ka[p], -np.inf
            moved.append(p)
        if moved[0] == moved[1]:
            break
    proto = k0 > -np.inf
    ranks = np.full(n, n)
    e = vac._energy_of(proto, h, w, oy, ox, wt)
    half = max(n // 2, ones)
    zeros = None
    for key, rs in ((np.where(proto, e, -np.inf), range(ones - 1, -1, -1)),
                    (np.where(proto, -np.inf, -e), range(ones, half)), (None, range(half, n))):
        if key is None:
            zeros = ranks >= half
            key = np.where(zeros, vac._energy_of(zeros, h, w, oy, ox, wt), -np.inf)
        for r in rs:
            c = top(key)
            ranks[c] = r
            key[win[c]] -= wt
            key[c] = -np.inf
    return ((ranks + 0.5) / n).reshape(shape)


@pytest.mark.parametrize("shape, kernel, seed", [((16, 16), "g0.7", 3), ((16, 16), "box", 4), ((24, 10), "box", 5),
                                                 ((13, 21), "g1.5", 1), ((9, 40), "g2.5", 0)])
def test_fast_void_and_cluster_equals_a_full_argmax(shape, kernel, seed):
    """The lazy tile maxima and tree take exactly the decisions of a full argmax, ties included (a
    sigma of 0.7 and the box autocorrelation tie a lot; these cases catch a wrong tie or a missed
    rise); the kernel wraps where the torus is small."""
    from e2e_apps.halftoning.viewer import autocorrelation

    k = autocorrelation(parse_blur("box:3")) if kernel == "box" else gaussian_kernel(float(kernel[1:]))
    assert np.array_equal(void_and_cluster(shape, seed=seed, kernel=k), _vac_full_argmax(shape, seed, k))


@pytest.mark.parametrize("size", [1, (1, 5), (2, 2), (7, 3), 16, (20, 44)])
def test_void_and_cluster_exact_levels_any_size(size):
    m = void_and_cluster(size, seed=0)
    assert exact(m) and np.array_equal(m, void_and_cluster(size, seed=0))


def test_void_and_cluster_is_blue_and_tiles():
    """Blue (leakage far below white noise) on the torus: a toroidal shift leaves every slice
    periodogram and the viewer's error unchanged, and a crop of a larger mask is worse across its
    edge than the mask itself (the tiled mask has no seam)."""
    m = void_and_cluster(64, seed=1)
    assert mask_metrics(m)["leakage_mean"] < 0.2 * mask_metrics(white_noise(64, seed=1))["leakage_mean"]
    shifted = np.roll(m, (31, 17), (0, 1))
    assert viewer_error(shifted) == pytest.approx(viewer_error(m), rel=1e-12)
    crop = void_and_cluster(128, seed=1)[:64, :64]
    ranks = np.argsort(np.argsort(crop.ravel())).reshape(64, 64)
    assert viewer_error(m) < viewer_error((ranks + 0.5) / crop.size)


def test_void_and_cluster_kernels():
    k = gaussian_kernel(1.5)
    assert k.shape == (13, 13) and k[6, 6] == 1.0 and k[0, 0] == 0.0
    oy, ox, wt = torus_window(np.ones((9, 9)), (4, 6))  # folded: 4 rows of offsets, 6 columns, sum kept
    assert len(oy) == 24 and wt.sum() == 81
    with pytest.raises(InputError):
        void_and_cluster(8, kernel=np.ones((2, 2)))
    with pytest.raises(InputError):
        void_and_cluster(8, kernel=-np.ones((3, 3)))
    with pytest.raises(InputError):
        void_and_cluster(8, sigma=0.1)


# ---------------------------------------------------------------------------------------------
# shipped masks, blurs, the registry
# ---------------------------------------------------------------------------------------------
def test_shipped_masks_are_the_generators_output_and_load_fast():
    for size in SHIPPED_SIZES:
        t0 = time.perf_counter()
        m = dither_mask(size)
        assert time.perf_counter() - t0 < 0.5 and m.shape == (size, size) and exact(m)
    assert np.array_equal(shipped_mask(64), void_and_cluster(64, seed=0))
    assert np.array_equal(dither_mask(128), void_and_cluster(128, seed=0))
    assert shipped_mask(100) is None and shipped_mask((64, 128)) is None
    assert np.array_equal(dither_mask(40, seed=2), void_and_cluster(40, seed=2))  # other sizes on demand


def test_blur_specs():
    assert parse_blur("box:3").tolist() == (np.ones((3, 3)) / 9).tolist()
    b = parse_blur("binomial:5")
    assert b.shape == (5, 5) and b[2, 2] == pytest.approx(36 / 256)
    g = parse_blur("gaussian:1.5")
    assert g.sum() == pytest.approx(1.0) and g.shape == (13, 13)
    for bad in ["box:4", "binomial:1", "gaussian:0", "gaussian:x", "disc:3", "", "nofile.npy"]:
        with pytest.raises(InputError):
            parse_blur(bad)
    with pytest.raises(InputError):
        parse_blur(np.ones((2, 3)))


def test_blur_file(tmp_path):
    p = tmp_path / "dot.npy"
    np.save(p, np.array([[0, 1, 0], [1, 4, 1], [0, 1, 0]], float))
    assert parse_blur(str(p)).sum() == pytest.approx(1.0)
    assert viewer_error(void_and_cluster(16), str(p)) > 0


def test_score_peak():
    """The peak of a parabola through the scores near the best, clipped to them; the best itself
    where the neighbours are too few or not concave."""
    quad = {s: -(s - 1.21) ** 2 for s in (0.75, 1.0, 1.15, 1.2, 1.25, 1.3, 1.5)}
    assert score_peak(quad) == 1.21
    assert score_peak({1.0: 0.0, 1.1: 1.0, 2.0: 0.5}) == 1.1  # one point within 0.25 px
    assert score_peak({1.0: 0.0, 1.1: 1.0, 1.2: 2.0}) == 1.2  # rising: clipped to the last point
    assert score_peak({1.0: 1.0, 1.1: 0.0, 1.2: 1.0}) == 1.0  # convex: the best


def test_matched_mask_is_no_worse_than_void_and_cluster_at_1_5():
    """For the 3×3 box the matched mask has a lower viewer's error than V&C at sigma 1.5 (by far)
    and than every probe candidate at its size; deterministic; the registry and dither_mask agree."""
    m, info = matched_mask(48, "box:3", seed=0, return_info=True)
    assert exact(m) and info["error"] <= info["error_vac"]
    assert viewer_psnr(m, "box:3") > viewer_psnr(void_and_cluster(48, seed=0), "box:3") + 1.0
    assert np.array_equal(m, dither_mask(48, blur="box:3"))
    assert np.array_equal(m, load_mask("void-and-cluster", size=48, blur="box:3"))
    with pytest.raises(InputError):
        load_mask("void-and-cluster", size=8, blur="box:3", sigma=1.0)
    with pytest.raises(InputError):
        dither_mask(8, method="white", blur="box:3")


# ---------------------------------------------------------------------------------------------
# ImageMagick
# ---------------------------------------------------------------------------------------------
def _real_imagemagick():
    exe = shutil.which("convert")
    if exe is None:
        return None
    try:
        out = subprocess.run([exe, "-version"], capture_output=True, text=True, timeout=20).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return exe if "ImageMagick" in out and "Version" in out else None


@pytest.mark.skipif(_real_imagemagick() is None, reason="ImageMagick (convert) is not installed")
@pytest.mark.parametrize("size", [64, 16])
def test_imagemagick_ordered_dither_equals_halftone(tmp_path, size):
    """``convert -ordered-dither`` with the exported map gives the package's pixels (8-bit grey
    astronaut, --no-linear), every one."""
    from skimage import data
    from skimage.color import rgb2gray

    from e2e_apps.io.images import read_image, write_image

    grey = np.round(rgb2gray(data.astronaut()) * 255).astype(np.uint8)
    src = tmp_path / "in.png"
    write_image(str(src), grey.astype(np.float32) / 255, 8)
    img, _ = read_image(str(src), linear=False)
    mask = load_mask("void-and-cluster", size=size)
    export_mask(mask, tmp_path / "thresholds.xml", name="vactest")
    out = tmp_path / "im.png"
    env = {**os.environ, "MAGICK_CONFIGURE_PATH": str(tmp_path)}
    subprocess.run([_real_imagemagick(), str(src), "-ordered-dither", "vactest", str(out)], check=True, env=env,
                   timeout=60)
    im, _ = read_image(str(out), linear=False)
    im = im[..., 0] if im.ndim == 3 else im
    ours = halftone(img, mask=mask, linear=False)
    assert im.shape == ours.shape and np.array_equal(im > 0.5, ours > 0.5)
