"""Dither masks, ordered dithering, Floyd–Steinberg, mask export and the mask metrics."""
import os
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from e2e_apps.errors import ImageError, InputError, OutputError
from e2e_apps.halftoning import (bayer, bayer_matrix, dither_mask, export_mask, floyd_steinberg, halftone,
                               imagemagick_thresholds, load_mask, load_mask_file, rank_normalise, void_and_cluster,
                               white_noise)
from e2e_apps.halftoning import learned, levels, masks
from e2e_apps.halftoning.dither import channel_offsets
from e2e_apps.halftoning.metrics import blurred_psnr_ssim, mask_metrics, ramp_drift, slice_periodogram
from e2e_apps.io.colour import srgb_to_linear
from e2e_apps.io.images import read_image, write_image


@pytest.fixture(scope="module")
def vac32():
    return void_and_cluster(32, seed=3)


def ranks_of(m):
    return np.rint(m * m.size - 0.5).astype(np.int64)


def is_permutation(m):
    return np.array_equal(np.sort(ranks_of(m).ravel()), np.arange(m.size))


# ---------------------------------------------------------------------------------------------
# masks
# ---------------------------------------------------------------------------------------------
def test_bayer_matrices():
    assert bayer_matrix(1).tolist() == [[0]]
    assert bayer_matrix(2).tolist() == [[0, 2], [3, 1]]
    assert bayer_matrix(4).tolist() == [[0, 8, 2, 10], [12, 4, 14, 6], [3, 11, 1, 9], [15, 7, 13, 5]]
    for n in (8, 16):
        assert np.array_equal(np.sort(bayer_matrix(n).ravel()), np.arange(n * n))
    for bad in (0, 3, 6, -2, 2.0, True):
        with pytest.raises(InputError):
            bayer_matrix(bad)


def test_bayer_tiles_to_any_size():
    m = bayer((10, 13), order=4)
    assert m.shape == (10, 13)
    assert np.allclose(m[:4, :4], (bayer_matrix(4) + 0.5) / 16)
    assert np.allclose(m[4:8, 8:12], m[:4, :4])
    assert np.array_equal(load_mask("bayer2", size=4), np.tile([[0.125, 0.625], [0.875, 0.375]], (2, 2)))


def test_rank_normalise():
    v = np.array([[0.3, 0.1], [0.9, 0.2]])
    assert rank_normalise(v).tolist() == [[0.625, 0.125], [0.875, 0.375]]
    ties = rank_normalise(np.zeros(4))
    assert ties.tolist() == [0.125, 0.375, 0.625, 0.875]  # stable: raster order
    with pytest.raises(InputError):
        rank_normalise(np.array([1.0, np.nan]))


def test_white_noise_is_a_seeded_permutation():
    a, b, c = white_noise(16, seed=1), white_noise(16, seed=1), white_noise(16, seed=2)
    assert is_permutation(a) and np.array_equal(a, b) and not np.array_equal(a, c)


@pytest.mark.parametrize("size", [1, 2, (3, 5), 7, (16, 8)])
def test_void_and_cluster_small_and_rectangular(size):
    m = void_and_cluster(size, seed=0)
    assert m.shape == levels.parse_size(size) and is_permutation(m)


def test_void_and_cluster_is_a_deterministic_permutation(vac32):
    assert is_permutation(vac32)
    assert np.array_equal(vac32, void_and_cluster(32, seed=3))
    assert not np.array_equal(vac32, void_and_cluster(32, seed=4))
    assert vac32.min() > 0 and vac32.max() < 1


def test_void_and_cluster_is_blue_noise(vac32):
    d = mask_metrics(vac32)
    w = mask_metrics(white_noise(32, seed=0))
    assert d["leakage_mean"] < 0.2 < 0.8 < w["leakage_mean"]  # V&C ≈ 0.12, white ≈ 1
    assert d["leakage_worst"] < 0.35 and d["peak"] < 2 and d["exact_uniform"]


def test_void_and_cluster_tiles_seamlessly(vac32):
    """Dots of a sparse slice keep their distance across the tile seam (toroidal construction)."""
    for t in (1 / 16, 1 / 8):
        ys, xs = np.nonzero(vac32 < t)
        d = np.abs(np.stack([ys, xs], 1)[:, None, :] - np.stack([ys, xs], 1)[None, :, :])
        d = np.minimum(d, 32 - d)  # toroidal distances
        dist = np.sqrt((d ** 2).sum(-1)) + np.eye(len(ys)) * 99
        spacing = 1 / np.sqrt(t)
        assert dist.min() >= 0.5 * spacing
    tiled = np.tile(vac32, (2, 2))
    p, _ = slice_periodogram(tiled, 0.5)
    assert np.allclose(p[1::2, :], 0, atol=1e-9) and np.allclose(p[:, 1::2], 0, atol=1e-9)  # exactly periodic


def test_energy_matches_a_slow_reference():
    """The reference V&C's FFT energy and window updates, and the compiled energy, equal a direct
    toroidal Gaussian sum."""
    from e2e_apps.halftoning import vac

    for shape in ((9, 9), (24, 20)):
        en = vac._Energy(shape, 1.5)
        rng = np.random.default_rng(0)
        pattern = rng.random(shape) < 0.2
        h, w = shape
        ref = np.zeros(shape)
        ys, xs = np.nonzero(pattern)
        for y in range(h):
            for x in range(w):
                dy = np.abs(ys - y)
                dx = np.abs(xs - x)
                dy, dx = np.minimum(dy, h - dy), np.minimum(dx, w - dx)
                ref[y, x] = sum(np.exp(-((dy + ky * h) ** 2 + (dx + kx * w) ** 2) / 4.5).sum()
                                for ky in (-1, 0, 1) for kx in (-1, 0, 1)) if h < 12 else \
                    np.exp(-(dy ** 2 + dx ** 2) / 4.5).sum()
        assert np.allclose(en.of(pattern), ref, atol=1e-5)
        inc = np.zeros(shape)
        for y, x in zip(ys, xs):
            inc[en.window(y, x)] += en.kernel
        assert np.allclose(inc, en.of(pattern), atol=1e-9)
        oy, ox, wt = vac.torus_window(vac.gaussian_kernel(1.5, truncate=5.3), shape)
        fast = vac._energy_of(pattern.ravel(), h, w, oy, ox, wt).reshape(shape)
        assert np.allclose(fast, ref, atol=1e-5)


def test_load_mask_registry(tmp_path, monkeypatch):
    assert load_mask("white", size=8, seed=5).shape == (8, 8)
    assert np.array_equal(load_mask("vac", size=8), void_and_cluster(8))
    assert load_mask("void-and-cluster", size=(8, 12), sigma=1.2).shape == (8, 12)
    assert np.array_equal(load_mask("bayer", size=16), bayer(16, order=8))
    m = load_mask("void-and-cluster", size=16)
    m[:] = 0  # callers get a copy, the cache is unharmed
    assert is_permutation(load_mask("void-and-cluster", size=16))
    with pytest.raises(InputError) as exc:
        load_mask("pink", size=8)
    assert "void-and-cluster" in str(exc.value) and "bayer" in str(exc.value)
    with pytest.raises(InputError):
        load_mask("white", size=8, sigma=2)  # unknown parameter
    with pytest.raises(InputError):
        load_mask("white", size=0)
    with pytest.raises(InputError):
        load_mask("white", size=8, seed=-1)
    with pytest.raises(InputError):
        load_mask("bayer3", size=8)
    np.save(tmp_path / "m.npy", np.arange(12.0).reshape(3, 4))
    with pytest.raises(InputError):
        load_mask(str(tmp_path / "m.npy"), size=8)  # a file has its own size
    with pytest.raises(ImageError):
        load_mask(str(tmp_path / "missing.npy"))


def test_learned_mask_plugs_in(monkeypatch):
    calls = []

    def fake(shape, seed):
        calls.append((shape, seed))
        return np.random.default_rng(seed).random(shape)

    monkeypatch.setattr(learned, "learned_mask", fake)
    monkeypatch.setattr(masks, "_CACHE", {})
    m = load_mask("learned", size=(8, 16), seed=4)
    assert m.shape == (8, 16) and is_permutation(m) and calls == [((8, 16), 4)]
    assert np.array_equal(dither_mask((8, 16), seed=4, method="learned"), m)
    monkeypatch.setattr(learned, "learned_mask", lambda shape, seed: np.zeros((3, 3)))
    monkeypatch.setattr(masks, "_CACHE", {})
    with pytest.raises(InputError):
        load_mask("learned", size=8)


def test_mask_files(tmp_path):
    m = void_and_cluster(16, seed=1)
    np.save(tmp_path / "m.npy", m)
    assert np.array_equal(load_mask_file(tmp_path / "m.npy"), m)
    write_image(tmp_path / "m.png", m, bits=16)
    assert np.array_equal(load_mask(str(tmp_path / "m.png")), m)
    write_image(tmp_path / "rgb.png", np.dstack([m, m, m]), bits=16)
    assert np.array_equal(load_mask_file(tmp_path / "rgb.png"), m)
    write_image(tmp_path / "colour.png", np.dstack([m, 1 - m, m]), bits=16)
    with pytest.raises(InputError):
        load_mask_file(tmp_path / "colour.png")
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(ImageError):
        load_mask_file(tmp_path / "obj.npy")  # never unpickled
    np.save(tmp_path / "cube.npy", np.zeros((2, 2, 2)))
    with pytest.raises(InputError):
        load_mask_file(tmp_path / "cube.npy")
    (tmp_path / "junk.npy").write_bytes(b"not numpy")
    with pytest.raises(ImageError):
        load_mask_file(tmp_path / "junk.npy")


# ---------------------------------------------------------------------------------------------
# ordered dithering
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("g", [0.0, 0.03, 0.25, 0.5, 0.77, 1.0])
def test_ordered_dither_preserves_tone(vac32, g):
    img = np.full((64, 96), g, np.float32)
    out = halftone(img, mask=vac32, linear=False)
    assert set(np.unique(out)) <= {0.0, 1.0}
    assert abs(out.mean() - g) <= 0.5 / vac32.size + 1e-6  # exact to the mask's level spacing
    lin = halftone(img, mask=vac32, linear=True)
    assert abs(lin.mean() - srgb_to_linear(g)) <= 0.5 / vac32.size + 1e-6  # light, not code values


def test_ordered_dither_tone_on_images(vac32):
    y, x = np.mgrid[0:128, 0:128] / 127.0
    img = (0.5 + 0.4 * np.sin(6 * x) * np.cos(4 * y)).astype(np.float32)
    out = halftone(img, mask=vac32, linear=False)
    assert abs(out.mean() - img.mean()) < 2e-3
    psnr, ssim = blurred_psnr_ssim(out, img)
    assert psnr > 25 and ssim > 0.6


@pytest.mark.parametrize("levels", [3, 4, 7])
@pytest.mark.parametrize("linear", [False, True])
def test_multilevel(vac32, levels, linear):
    ramp = np.tile(np.linspace(0, 1, 97, dtype=np.float32), (64, 1))
    out = halftone(ramp, mask=vac32, levels=levels, linear=linear)
    codes = np.arange(levels) / (levels - 1)
    assert np.all(np.isclose(out[..., None], codes).any(-1))  # only the K codes
    s = levels - 1
    assert np.all(out * s >= np.floor(ramp * s - 1e-6) - 1e-6) and np.all(out * s <= np.ceil(ramp * s) + 1e-6)
    for g in (0.1, 0.45, 0.9):
        flat = halftone(np.full((64, 64), g, np.float32), mask=vac32, levels=levels, linear=linear)
        target, got = (srgb_to_linear(g), srgb_to_linear(flat).mean()) if linear else (g, flat.mean())
        assert abs(got - target) < 1e-3


def test_rgb_channels_are_decorrelated_and_alpha_kept(vac32):
    m = void_and_cluster(64, seed=0)
    for g in (0.25, 0.5):  # channel correlation at the sampling-noise level of independent masks, 1/sqrt(N)
        out = halftone(np.full((64, 64, 3), g, np.float32), mask=m, linear=False)
        for a, b in ((0, 1), (0, 2), (1, 2)):
            corr = np.corrcoef(out[..., a].ravel(), out[..., b].ravel())[0, 1]
            assert abs(corr) < 4 / 64
    rgb = np.full((64, 64, 3), 0.5, np.float32)
    same = halftone(rgb, mask=vac32, linear=False, decorrelate=False)
    assert np.array_equal(same[..., 0], same[..., 1])
    offs = channel_offsets((32, 32), 3)
    assert offs[0] == (0, 0) and len(set(offs)) == 3
    rng = np.random.default_rng(0)
    rgba = rng.random((40, 50, 4)).astype(np.float32)
    out = halftone(rgba, mask=vac32)
    assert out.shape == rgba.shape and np.array_equal(out[..., 3], rgba[..., 3])
    ga = rng.random((40, 50, 2)).astype(np.float32)
    out = halftone(ga, mask="bayer", levels=3)
    assert np.array_equal(out[..., 1], ga[..., 1]) and set(np.unique(out[..., 0])) <= {0, 0.5, 1}


def test_halftone_inputs(vac32):
    u8 = np.full((16, 16), 128, np.uint8)
    assert np.array_equal(halftone(u8, mask=vac32), halftone(u8 / 255.0, mask=vac32))
    assert halftone(np.full((8, 8), 2.0), mask="white", size=8).min() == 1.0  # clipped
    assert np.array_equal(halftone(np.full((8, 8), 0.3), mask="white", seed=1, size=8),
                          halftone(np.full((8, 8), 0.3), mask="white", seed=1, size=8))
    for bad in (np.full((8, 8), np.nan), np.zeros((0, 8)), np.zeros((8, 8, 5)), np.zeros(8), "img"):
        with pytest.raises(InputError):
            halftone(bad, mask=vac32)
    for kwargs in ({"levels": 1}, {"levels": 2.5}, {"alpha": "yes"}, {"size": 8}):
        with pytest.raises(InputError):
            halftone(np.zeros((8, 8)), mask=vac32, **kwargs)
    with pytest.raises(InputError):
        halftone(np.zeros((8, 8)), mask=np.full((4, 4), 2.0))


def test_halftone_4096_keeps_shape_codes_and_tone():
    """A 4096² image (its speed is measured by scripts/bench/bench_palette.py): two codes, the tone of
    every 256² block kept to within the mask's quantisation."""
    m = white_noise(64, seed=0)
    img = np.random.default_rng(0).random((4096, 4096), dtype=np.float32)
    out = halftone(img, mask=m, linear=False)
    assert out.shape == img.shape and set(np.unique(out)) <= {0.0, 1.0}
    blocks = lambda a: a.reshape(16, 256, 16, 256).mean((1, 3))
    assert np.abs(blocks(out) - blocks(img)).max() < 0.01


# ---------------------------------------------------------------------------------------------
# Floyd–Steinberg
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("g", [0.05, 0.3, 0.5, 0.9])
def test_floyd_steinberg_preserves_tone(g):
    img = np.full((64, 64), g, np.float32)
    out = floyd_steinberg(img, linear=False)
    assert set(np.unique(out)) <= {0.0, 1.0} and abs(out.mean() - g) < 0.01
    lin = floyd_steinberg(img, linear=True)
    assert abs(lin.mean() - srgb_to_linear(g)) < 0.01
    plain = floyd_steinberg(img, linear=False, serpentine=False)
    assert abs(plain.mean() - g) < 0.01


def test_floyd_steinberg_levels_alpha_and_speed():
    ramp = np.tile(np.linspace(0, 1, 256, dtype=np.float32), (256, 1))
    out = floyd_steinberg(ramp, levels=4, linear=False)
    assert set(np.round(np.unique(out) * 3).astype(int)) <= {0, 1, 2, 3}
    assert np.abs(out.mean(0) - ramp.mean(0)).mean() < 0.02
    ga = np.dstack([ramp[:32, :32], np.full((32, 32), 0.25, np.float32)])
    out = floyd_steinberg(ga)
    assert np.array_equal(out[..., 1], ga[..., 1])
    assert ramp_drift(lambda r: floyd_steinberg(r, linear=False), width=256, height=32) < 0.01


# ---------------------------------------------------------------------------------------------
# export
# ---------------------------------------------------------------------------------------------
def test_imagemagick_xml_is_well_formed(tmp_path):
    m = void_and_cluster(16, seed=2)
    path = export_mask(m, tmp_path / "thresholds.xml", name="vac16x16")
    root = ET.parse(path).getroot()
    assert root.tag == "thresholds"
    thr = root.find("threshold")
    assert thr.get("map") == "vac16x16" and thr.find("description").text
    lv = thr.find("levels")
    assert (lv.get("width"), lv.get("height"), lv.get("divisor")) == ("16", "16", "512")
    values = np.array(lv.text.split(), dtype=int).reshape(16, 16)  # 2r + 1: on where v >= (r + 1/2)/N
    assert np.array_equal(np.sort(values.ravel()), 2 * np.arange(256) + 1)
    assert np.array_equal((values - 1) // 2, ranks_of(m))
    tiled = imagemagick_thresholds(bayer(16, order=8), "bayer16x16")
    lv = ET.fromstring(tiled).find("threshold/levels")
    assert lv.get("divisor") == "128" and len(lv.text.split()) == 256
    for bad in ("1abc", "a b", "x,y", ""):
        with pytest.raises(InputError):
            imagemagick_thresholds(m, bad)


def _real_imagemagick():
    exe = "/usr/bin/convert"
    if not os.path.exists(exe):
        return None
    try:
        out = subprocess.run([exe, "-version"], capture_output=True, text=True, timeout=20).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return exe if "ImageMagick" in out else None


@pytest.mark.skipif(_real_imagemagick() is None, reason="ImageMagick is not installed")
def test_imagemagick_uses_the_map(tmp_path):
    m = void_and_cluster(16, seed=2)
    export_mask(m, tmp_path / "thresholds.xml", name="vac16x16")
    write_image(tmp_path / "grey.png", np.full((32, 32), 0.25))
    env = dict(os.environ, MAGICK_CONFIGURE_PATH=str(tmp_path))
    subprocess.run([_real_imagemagick(), str(tmp_path / "grey.png"), "-ordered-dither", "vac16x16",
                    str(tmp_path / "out.png")], check=True, env=env, timeout=60, capture_output=True)
    out, _ = read_image(tmp_path / "out.png", linear=False)
    assert set(np.unique(out)) <= {0.0, 1.0} and abs(out.mean() - 0.25) < 0.02


@pytest.mark.parametrize("ext", [".png", ".tif", ".exr", ".npy"])
def test_export_round_trips(tmp_path, ext):
    m = void_and_cluster(16, seed=5)
    path = export_mask(m, tmp_path / f"mask{ext}")
    assert np.array_equal(load_mask_file(path), m)
    if ext == ".png":
        img, info = read_image(path, linear=False)
        assert info.format == "uint16" and info.channels == ("Y",)
    with pytest.raises(OutputError):
        export_mask(m, path, overwrite=False)
    with pytest.raises(OutputError):
        export_mask(m, tmp_path / f"other{ext}", protect=[tmp_path / f"other{ext}"])
    with pytest.raises(InputError):
        export_mask(m, tmp_path / "mask.gif")
    with pytest.raises(InputError):
        export_mask(np.full((4, 4), 3.0), tmp_path / f"bad{ext}")
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"mask{ext}"]


def test_metrics_reference_values():
    """White noise scores about 1 on every normalised measure; tiled Bayer 8x8 puts each slice's
    power on the few frequencies of its 8-pixel lattice, a peak two orders above white noise's."""
    w = mask_metrics(white_noise(64, seed=0))
    assert 0.8 < w["leakage_mean"] < 1.2 and 0.8 < w["peak"] < 1.3 and 0.8 < w["anisotropy"] < 1.2
    b = mask_metrics(bayer(64))
    assert b["peak"] > 100 * w["peak"] and not b["exact_uniform"] and b["distinct_values"] == 64
