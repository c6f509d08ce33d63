"""Stippling library: adaptive sampling, tone-matched radii, rendering, pen paths, vector files."""
import xml.etree.ElementTree as ET
import zlib

import numpy as np
import pytest
from scipy.spatial import cKDTree

from e2e_apps import analysis
from e2e_apps.core.neighbours import pairs_adaptive
from e2e_apps.errors import InputError
from e2e_apps.io.vector import pdf_bytes, svg_bytes, write_dots
from e2e_apps.stippling import (REFINE_STEPS, _greedy_tour, adaptive_sample, darkness, order_path, path_length,
                                refine_dots, render_dots, stipple)


def block_chi2(points, density, blocks=4):
    """χ² per degree of freedom of the point counts in ``blocks × blocks`` cells against the
    density's mass (white noise ≈ 1)."""
    h, w = density.shape
    counts = np.histogram2d(points[:, 1], points[:, 0], bins=blocks, range=[[0, h], [0, w]])[0]
    mass = density.reshape(blocks, h // blocks, blocks, w // blocks).sum(axis=(1, 3))
    expected = len(points) * mass / mass.sum()
    return float(((counts - expected) ** 2 / expected).sum() / (blocks * blocks - 1))


def test_density_follows_importance_with_low_count_noise():
    y, x = np.mgrid[0:96, 0:128]
    ramp = 0.2 + x / 128.0
    pts = adaptive_sample(ramp, 2000, seed=3)
    assert pts.shape == (2000, 2) and pts.dtype == np.float64
    assert np.all((pts >= 0) & (pts < [128, 96]))
    # white noise scores about 1 here (0.48-0.72 in three trials); blue noise about 0.04
    assert block_chi2(pts, ramp) < 0.2


def test_same_seed_same_points():
    d = np.random.default_rng(0).random((40, 50))
    a = adaptive_sample(d, 300, seed=7)
    assert np.array_equal(a, adaptive_sample(d, 300, seed=7))
    assert not np.array_equal(a, adaptive_sample(d, 300, seed=8))


def test_constant_density_is_blue_noise_up_to_the_edges():
    side, n = 80, 1600
    pts = adaptive_sample(np.ones((side, side)), n, seed=1)
    nearest = cKDTree(pts).query(pts, k=2)[0][:, 1] / side
    assert nearest.min() / analysis.packing_distance(n, 2) > 0.6  # white noise: ~0.03
    crop = pts[np.all((pts >= 20) & (pts < 60), axis=1)]
    crop = (crop - 20) / 40
    low = analysis.radial_spectrum(crop, fmax=int(0.5 * np.sqrt(len(crop))))[1].mean()
    assert low < 0.25  # white noise: 1; measured 0.02
    spacing = np.sqrt(side * side / n)
    depth = np.minimum.reduce([pts[:, 0], side - pts[:, 0], pts[:, 1], side - pts[:, 1]])
    strip = 1 - (side - 2 * spacing) ** 2 / side**2  # area fraction within one spacing of the edge
    assert abs((depth < spacing).mean() / strip - 1) < 0.1  # neither pile-up nor gap


def test_no_drift_into_empty_regions_and_no_pile_up():
    d = np.ones((64, 64))
    d[:, 32:] = 0
    pts = adaptive_sample(d, 800, seed=0)
    spacing = np.sqrt(32 * 64 / 800)
    assert pts[:, 0].max() < 32 + 0.5 * spacing
    per_strip = 64 * spacing / (32 * 64) * 800
    for k in range(3):  # the strips next to the boundary hold their share
        inside = ((pts[:, 0] > 32 - (k + 1) * spacing) & (pts[:, 0] <= 32 - k * spacing)).sum()
        assert abs(inside / per_strip - 1) < 0.2


def test_adaptive_pairs_are_exactly_the_max_radius_pairs():
    rng = np.random.default_rng(4)
    x, radii = rng.random((300, 2)), rng.uniform(0.01, 0.2, 300)
    I, J = pairs_adaptive(x, radii)
    assert np.all(I < J)
    got = list(zip(I.tolist(), J.tolist()))
    assert len(got) == len(set(got))  # each pair once
    d = x[None] - x[:, None]
    dist = np.linalg.norm(d - np.round(d), axis=-1)
    need = (dist < np.maximum(radii[:, None], radii[None])) & np.triu(np.ones((300, 300), dtype=bool), 1)
    assert set(got) == set(zip(*np.nonzero(need)))


def test_stipple_radii_match_tone():
    y, x = np.mgrid[0:64, 0:96]
    img = 0.5 + 0.45 * np.cos(x / 9.0) * np.sin(y / 13.0)
    pts, radii = stipple(img, n=900, seed=2)
    assert np.allclose(radii, radii[0])  # gamma 1: density ∝ darkness, one radius
    ink = (1 - img).sum()
    assert abs(np.pi * (radii**2).sum() / ink - 1) < 0.02
    pts2, radii2 = stipple(img, n=900, gamma=2.0, seed=2)
    tone = darkness(img)
    at = tone[pts2[:, 1].astype(int), pts2[:, 0].astype(int)]
    assert np.corrcoef(at, radii2)[0, 1] < -0.5  # r ∝ t^((1-γ)/2): light areas get larger dots
    assert abs(np.pi * (radii2**2).sum() / ink - 1) < 0.05
    _, fixed = stipple(img, n=900, dot_size=3.0, seed=2)
    assert np.all(fixed == 1.5)


def test_render_preserves_tone_of_a_grey_image():
    img = np.full((96, 96), 0.6)
    pts, radii = stipple(img, n=1200, seed=0)
    render = render_dots(pts, radii, img.shape)
    assert render.shape == img.shape and render.dtype == np.float32
    assert abs(render.mean() - 0.6) < 0.03
    big = render_dots(pts, radii, img.shape, scale=2.5, invert=True)
    assert big.shape == (240, 240) and abs(big.mean() - 0.4) < 0.03


def test_render_keeps_each_dots_ink():
    for r in (0.3, 1.0, 4.0):
        ink = 1 - render_dots(np.array([[10.3, 11.7]]), np.array([r]), (24, 24))
        assert abs(ink.sum() / (np.pi * r * r) - 1) < 0.03 and ink.max() <= 1
    both = 1 - render_dots(np.array([[10.0, 10.0], [10.0, 10.0]]), np.array([3.0, 3.0]), (24, 24))
    # coincident discs: only the anti-aliased rim darkens further, the ink is far from doubled
    assert both.max() <= 1 and both.sum() < 1.15 * np.pi * 9


def test_importance_and_invert():
    img = np.full((48, 64), 0.5)
    importance = np.zeros((48, 64))
    importance[:, :16] = 1.0
    pts, _ = stipple(img, n=200, density=importance, seed=0)
    assert pts[:, 0].max() < 16 + 2
    pts, _ = stipple(img, n=200, density=importance, invert=True, seed=0)
    assert pts[:, 0].max() < 16 + 2  # the map is used as given, also for white dots on black
    half = np.ones((48, 64))
    half[:, 32:] = 0.0  # white left, black right
    pts, _ = stipple(half, n=300, invert=True, seed=0)
    assert (pts[:, 0] < 32).mean() > 0.98


def blurred_ssim(render, image, sigma):
    """SSIM (Gaussian window of 1.5 px) between ``render`` and ``image`` after a blur of ``sigma`` px."""
    from scipy.ndimage import gaussian_filter
    from skimage.metrics import structural_similarity

    a, b = (gaussian_filter(np.asarray(x, np.float64), sigma, mode="reflect") for x in (render, image))
    return structural_similarity(a, b, data_range=1.0, gaussian_weights=True, sigma=1.5, use_sample_covariance=False)


def edges_image():
    """A 160 × 128 test image: light left half, dark right half, a black disc across the boundary."""
    y, x = np.mgrid[0:128, 0:160]
    img = np.where(x < 80, 0.25, 0.8)
    return np.where((x - 100) ** 2 + (y - 64) ** 2 < 30**2, 0.1, img)


def test_refinement_sharpens_edges_and_keeps_tone():
    img, n = edges_image(), 1500
    spacing = np.sqrt(img.size / n)
    for seed in (0, 1):
        scores = {}
        for steps in (0, REFINE_STEPS):
            pts, radii = stipple(img, n=n, seed=seed, refine=steps)
            assert len(pts) == n and np.all((pts >= 0) & (pts < [160, 128]))
            render = render_dots(pts, radii, img.shape)
            scores[steps] = [blurred_ssim(render, img, sigma) for sigma in (spacing / 2, spacing)]
            assert abs(render.mean() - img.mean()) < 0.04
        # measured: +0.07 below the spacing, +0.02 at the spacing
        assert scores[REFINE_STEPS][0] > scores[0][0] + 0.04
        assert scores[REFINE_STEPS][1] > scores[0][1] + 0.01


def test_refinement_keeps_flat_tones_blue_and_stays_out_of_paper_white():
    side, n = 96, 1800
    half = np.ones((side, side))
    half[:, : side // 2] = 0.4  # ink on the left only
    base, _ = stipple(half, n=n, seed=4, refine=0)
    tone = darkness(half)
    pts = refine_dots(base, tone, steps=REFINE_STEPS)
    assert pts.shape == base.shape and np.array_equal(pts, refine_dots(base, tone, steps=REFINE_STEPS))
    assert np.array_equal(refine_dots(base, tone, steps=0), base)
    for kwargs, needle in ((dict(points=np.ones((3, 3))), "points"), (dict(steps=-1), "steps"),
                           (dict(sigma=0.0), "sigma"), (dict(density=-tone), "non-negative")):
        with pytest.raises(InputError, match=needle):
            refine_dots(**{"points": base, "density": tone, **kwargs})
    assert np.all(tone[pts[:, 1].astype(int), pts[:, 0].astype(int)] > 0)  # no dot on paper white
    lows = []
    for p in (base, pts):
        crop = p[np.all((p >= [8, 24]) & (p < [40, 72]), axis=1)]
        crop = (crop - [8, 24]) / [32, 48]
        crop = crop[crop[:, 1] < 32 / 48] * [1, 48 / 32]  # a 32 × 32 square
        lows.append(analysis.radial_spectrum(crop, fmax=int(0.5 * np.sqrt(len(crop))))[1].mean())
    assert lows[1] <= lows[0] + 0.02 and lows[1] < 0.2  # white noise: 1
    nearest = cKDTree(pts).query(pts, k=2)[0][:, 1]
    # rho_min over the inked half: measured 0.80 (the filter alone: 0.36, a pair at the paper edge)
    assert nearest.min() / (side * analysis.packing_distance(n, 2) / np.sqrt(2)) > 0.6


@pytest.mark.parametrize("kwargs,needle", [
    (dict(refine=-1), "refine"), (dict(refine=2.5), "refine"), (dict(refine=True), "refine"),
    (dict(n=0), "n must be"), (dict(gamma=-1.0), "gamma"), (dict(gamma=float("nan")), "gamma"),
    (dict(dot_size=-2), "dot_size"), (dict(dot_size="big"), "dot_size"),
    (dict(density=np.ones((5, 5))), "density map must match"),
    (dict(density=np.full((16, 16), np.nan)), "NaN"), (dict(density=-np.ones((16, 16))), "non-negative")])
def test_stipple_bad_arguments(kwargs, needle):
    with pytest.raises(InputError, match=needle):
        stipple(np.full((16, 16), 0.5), **{"n": 50, **kwargs})


def test_stipple_bad_images():
    with pytest.raises(InputError, match="white everywhere"):
        stipple(np.ones((16, 16)), n=10)
    with pytest.raises(InputError, match="black everywhere"):
        stipple(np.zeros((16, 16)), n=10, invert=True)
    with pytest.raises(InputError, match="NaN"):
        stipple(np.full((8, 8), np.nan), n=10)
    with pytest.raises(InputError, match="shape"):
        stipple(np.ones((4, 4, 5)), n=10)
    with pytest.raises(InputError, match="zero everywhere"):
        adaptive_sample(np.zeros((8, 8)), 10)
    with pytest.raises(InputError, match="2D"):
        adaptive_sample(np.ones(8), 10)


def test_order_path_is_a_short_permutation():
    g = np.stack(np.meshgrid(np.arange(12.0), np.arange(12.0)), -1).reshape(-1, 2)
    rng = np.random.default_rng(0)
    g = g[rng.permutation(len(g))] + rng.normal(0, 0.05, g.shape)
    order = order_path(g)
    assert np.array_equal(np.sort(order), np.arange(len(g)))
    assert path_length(g, order) < 1.1 * (len(g) - 1)  # optimum ≈ 143 for a 12 × 12 grid
    pts = rng.random((1500, 2)) * 100
    order = order_path(pts)
    assert path_length(pts, order) < 0.95 * path_length(pts, _greedy_tour(pts))  # 2-opt improves greedy
    assert np.array_equal(order_path(pts[:3]), np.arange(3))


def test_svg_and_pdf(tmp_path):
    pts, radii = np.array([[1.5, 2.25], [10.0, 5.0], [3.0, 7.5]]), np.array([0.5, 1.25, 2.0])
    root = ET.fromstring(svg_bytes(pts, radii, (8, 12)))
    assert root.get("viewBox") == "0 0 12 8"
    circles = [e for e in root.iter() if e.tag.endswith("circle")]
    got = [(float(c.get("cx")), float(c.get("cy")), float(c.get("r"))) for c in circles]
    assert np.allclose(got, np.column_stack([pts, radii]))
    pdf = pdf_bytes(pts, radii, (8, 12))
    assert pdf.startswith(b"%PDF-1.4") and pdf.rstrip().endswith(b"%%EOF")
    xref = int(pdf.rsplit(b"startxref", 1)[1].split()[0])
    offsets = [int(line[:10]) for line in pdf[xref:].split(b"\n")[3:7]]
    assert [pdf[o:o + 7] for o in offsets] == [b"%d 0 obj" % i for i in range(1, 5)]
    stream = pdf.split(b"stream\n", 1)[1].rsplit(b"\nendstream", 1)[0]
    ops = zlib.decompress(stream).decode().splitlines()[1:]
    assert ops[0] == "1 w 1.5 5.75 m 1.5 5.75 l S"  # y is flipped: PDF's origin is bottom-left
    assert len(ops) == 3
    write_dots(tmp_path / "d.svg", pts, radii, (8, 12), invert=True)
    assert b'fill="black"' in (tmp_path / "d.svg").read_bytes()
    with pytest.raises(InputError):
        write_dots(tmp_path / "d.eps", pts, radii, (8, 12))


def test_nearest_matches_a_brute_force_search():
    from e2e_apps.stippling import nearest

    rng = np.random.default_rng(5)
    clustered = np.concatenate([rng.random((300, 2)) * 5, rng.random((100, 2)) * [400, 3], [[1e3, -1e3]]])
    for data in (rng.random((500, 2)) * 100, clustered, rng.random((20, 2)) * [1, 0]):  # the last on a line
        queries = np.concatenate([data[::7], rng.random((30, 2)) * data.max(axis=0)])
        k = min(13, len(data))
        d2 = ((queries[:, None] - data[None]) ** 2).sum(-1)
        got = nearest(data, queries, k)
        assert got.shape == (len(queries), k)
        # the k nearest, nearest first (compared by distance: ties may come in either order)
        assert np.array_equal(np.take_along_axis(d2, got, 1), np.sort(d2, axis=1)[:, :k])
        assert all(len(set(row)) == k for row in got.tolist())


def test_blur_and_bilinear_sampling_are_scipys():
    from scipy.ndimage import gaussian_filter, map_coordinates

    from e2e_apps.core.adaptive import gaussian_blur
    from e2e_apps.stippling import _sample

    rng = np.random.default_rng(6)
    for shape, sigma in (((64, 48), 3.6), ((5, 90), 9.3), ((1, 7), 2.0)):  # blurs wider than the image too
        a = rng.random(shape)
        for mode in ("reflect", "constant"):
            assert np.allclose(gaussian_blur(a, sigma, mode), gaussian_filter(a, sigma, mode=mode), atol=1e-14)
        pts = rng.uniform(-3, 3 + max(shape), (200, 2))
        for f in (1, 2):
            ref = map_coordinates(a, [pts[:, 1] / f - 0.5, pts[:, 0] / f - 0.5], order=1, mode="nearest")
            assert np.allclose(_sample(a, pts, f), ref, atol=1e-14)
