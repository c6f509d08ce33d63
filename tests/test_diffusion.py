"""Error diffusion: kernel tables, the numba kernels against a slow reference, tone on flat patches."""
import numpy as np
import pytest

from e2e_apps.errors import InputError
from e2e_apps.halftoning import error_diffusion, floyd_steinberg, halftone, palette_indices
from e2e_apps.halftoning.colour import opponent_matrix
from e2e_apps.halftoning.diffusion import KERNELS, kernel_weights
from e2e_apps.halftoning.palettes import load_palette
from e2e_apps.io.colour import srgb_to_linear


def test_kernel_tables():
    assert len(KERNELS) == 8 and {"floyd-steinberg", "jarvis-judice-ninke", "stucki", "atkinson", "burkes",
                                  "sierra", "sierra-two-row", "sierra-lite"} == set(KERNELS)
    for name in KERNELS:
        dy, dx, w = kernel_weights(name)
        # Atkinson passes on 6/8 of the error by design; every other kernel all of it
        assert w.sum() == pytest.approx(0.75 if name == "atkinson" else 1.0, abs=1e-12), name
        assert ((dy > 0) | ((dy == 0) & (dx > 0))).all()  # only pixels not yet visited
        assert (w > 0).all()
    dy, dx, w = kernel_weights("floyd-steinberg")
    assert sorted(zip(dy.tolist(), dx.tolist(), (w * 16).tolist())) == [(0, 1, 7), (1, -1, 3), (1, 0, 5), (1, 1, 1)]
    with pytest.raises(InputError, match="unknown"):
        kernel_weights("nope")


def _reference(img, lev, name, serpentine, palette=None, W=None):
    """Plain-Python error diffusion on a full-size error buffer (values already in the working
    space): levels per channel, or to ``palette`` (linear, nearest in ``W`` space)."""
    dy, dx, w = kernel_weights(name)
    h, wd, c = img.shape
    buf = img.astype(np.float64).copy()
    out = np.zeros((h, wd) if palette is not None else (h, wd, c), np.int64)
    for y in range(h):
        back = serpentine and y % 2 == 1
        xs = range(wd - 1, -1, -1) if back else range(wd)
        for x in xs:
            if palette is not None:
                v = buf[y, x]
                k = int(np.argmin((((palette - v) @ W.T) ** 2).sum(axis=1)))
                out[y, x] = k
                err = v - palette[k]
            else:
                v = buf[y, x]
                k = np.array([int(np.argmin(np.abs(lev - vc))) for vc in v])
                out[y, x] = k
                err = v - lev[k]
            for a, b, wt in zip(dy, dx, w):
                xx = x - b if back else x + b
                if y + a < h and 0 <= xx < wd:
                    buf[y + a, xx] += err * wt
    return out


@pytest.mark.parametrize("name", KERNELS)
def test_levels_match_the_reference(name):
    rng = np.random.default_rng(4)
    img = rng.random((9, 13, 2)).astype(np.float32)
    lev = np.array([0.0, 0.3, 1.0])  # uneven levels: nearest by value
    codes = np.linspace(0, 1, 4097)
    from e2e_apps.halftoning.diffusion import diffuse_levels

    for serp in (False, True):
        got = diffuse_levels(img, codes, lev, name, serp)
        # the numba kernel reads values through the 4097-entry table: identical for these inputs
        ref = _reference(np.interp(img, codes, codes), lev, name, serp)
        assert np.array_equal(got, ref), (name, serp)


@pytest.mark.parametrize("name", ["floyd-steinberg", "jarvis-judice-ninke", "atkinson", "sierra-lite"])
def test_palette_matches_the_reference(name):
    rng = np.random.default_rng(5)
    img = rng.random((8, 11, 3)).astype(np.float32)
    pal = load_palette("epaper-7")
    lin = pal.rgb
    got, _ = palette_indices(img, pal, name, linear=False)
    from e2e_apps.halftoning.dither import _decode_table, _mixer

    hull = _mixer(pal, False)[0].project(img, _decode_table(False))  # colours outside the hull moved in
    assert np.abs(hull - img).max() > 0.05
    ref = _reference(hull, None, name, True, palette=lin, W=opponent_matrix())
    assert np.array_equal(got, ref)


@pytest.mark.parametrize("name", [k for k in KERNELS if k != "atkinson"])
@pytest.mark.parametrize("g", [0.1, 0.37, 0.5, 0.8])
def test_flat_patches_keep_their_tone(name, g):
    """Away from the first rows and the edges (where the error has not built up or runs off)."""
    img = np.full((128, 128), g, np.float32)
    inner = (slice(16, -8), slice(8, -8))
    out = error_diffusion(img, name, linear=False)
    assert set(np.unique(out)) <= {0.0, 1.0} and abs(out[inner].mean() - g) < 0.006
    lin = error_diffusion(img, name)  # linear light: the light of the codes is the light of g
    assert abs(srgb_to_linear(lin[inner]).mean() - srgb_to_linear(g)) < 0.006
    k4 = error_diffusion(img, name, levels=4, linear=False)
    assert set(np.round(np.unique(k4) * 3, 6)) <= {0.0, 1.0, 2.0, 3.0} and abs(k4[inner].mean() - g) < 0.006


def test_atkinson_tones():
    """Atkinson passes on 3/4 of the error: mid-grey is exact, the extremes clip to black/white
    (the look it is chosen for), and the tone curve stays monotonic."""
    means = [error_diffusion(np.full((96, 96), g, np.float32), "atkinson", linear=False).mean()
             for g in (0.05, 0.2, 0.35, 0.5, 0.65, 0.8, 0.95)]
    assert abs(means[3] - 0.5) < 0.005 and means[0] == 0.0 and means[-1] == 1.0
    assert all(a <= b for a, b in zip(means, means[1:]))


def test_palette_diffusion_error_stays_bounded():
    """An out-of-gamut band (pure cyan for epaper-7) above grey: without the hull mapping its
    error would pile up and smear into the grey below."""
    img = np.concatenate([np.broadcast_to(np.float32([0, 1, 1]), (32, 64, 3)),
                          np.full((32, 64, 3), 0.5, np.float32)])
    pal = load_palette("epaper-7")
    ind, _ = palette_indices(img, pal, "floyd-steinberg")
    lin = srgb_to_linear(pal.rgb)[ind]
    grey = lin[40:, 8:-8].reshape(-1, 3).mean(axis=0)
    assert np.abs(grey - srgb_to_linear(0.5)).max() < 0.01


def test_palette_flat_patches_keep_their_light():
    pal = load_palette("pico8")
    lin = srgb_to_linear(pal.rgb)
    rng = np.random.default_rng(6)
    from e2e_apps.io.colour import linear_to_srgb

    for _ in range(5):
        k = rng.choice(16, 3, replace=False)
        target = rng.dirichlet(np.ones(3)) @ lin[k]
        img = np.broadcast_to(linear_to_srgb(target).astype(np.float32), (96, 96, 3))
        for name in ("floyd-steinberg", "stucki"):
            ind, _ = palette_indices(img, pal, name)
            assert np.abs(lin[ind[8:-8, 8:-8]].reshape(-1, 3).mean(axis=0) - target).max() < 0.01


def test_api_and_options():
    rng = np.random.default_rng(7)
    img = rng.random((20, 24, 4)).astype(np.float32)  # RGBA: alpha copied
    out = error_diffusion(img, "burkes")
    assert out.shape == img.shape and np.array_equal(out[..., 3], img[..., 3])
    assert np.array_equal(floyd_steinberg(img), error_diffusion(img, "floyd-steinberg"))
    assert np.array_equal(halftone(img, method="sierra"), error_diffusion(img, "sierra"))
    assert not np.array_equal(error_diffusion(img, "stucki", serpentine=False), error_diffusion(img, "stucki"))
    assert np.array_equal(error_diffusion(img, "stucki"), error_diffusion(img, "stucki"))  # deterministic
    pal = halftone(img[..., :3], method="atkinson", palette="cga")
    assert pal.shape == (20, 24, 3)
    with pytest.raises(InputError, match="unknown"):
        error_diffusion(img, "ordered")
    with pytest.raises(InputError, match="applies to method='ordered'"):
        halftone(img, method="stucki", mask="bayer")
