"""Owen-scrambled Sobol initialisation and the projection-analysis helpers of e2e_apps.analysis."""
import numpy as np
import pytest

from e2e_apps.core.points import initial_points, owen_sobol


# ----------------------------------------------------------------------------- Owen-scrambled Sobol

@pytest.mark.parametrize("m", [4, 8, 10])
def test_owen_1d_projections_are_stratified(m):
    x = initial_points(2**m, 5, "owen", seed=3)
    for d in range(5):
        counts = np.bincount((x[:, d] * 2**m).astype(int), minlength=2**m)
        assert counts.min() == counts.max() == 1


def test_owen_prefixes_are_stratified():
    x = initial_points(1024, 3, "owen", seed=1)
    for m in range(1, 10):
        for d in range(3):
            counts = np.bincount((x[: 2**m, d] * 2**m).astype(int), minlength=2**m)
            assert counts.min() == counts.max() == 1


@pytest.mark.parametrize("m", [6, 9])
def test_owen_first_two_axes_form_a_0m2_net(m):
    x = initial_points(2**m, 4, "owen", seed=7)
    for a in range(m + 1):  # every elementary interval of area 2^-m: 2^-a by 2^-(m-a)
        b = m - a
        cell = (x[:, 0] * 2**a).astype(int) * 2**b + (x[:, 1] * 2**b).astype(int)
        counts = np.bincount(cell, minlength=2**m)
        assert counts.min() == counts.max() == 1, (a, b)


def test_owen_seeds_and_determinism():
    a, b = initial_points(256, 3, "owen", seed=0), initial_points(256, 3, "owen", seed=0)
    c = initial_points(256, 3, "owen", seed=1)
    assert np.array_equal(a, b)
    assert np.abs(a - c).mean() > 0.1  # independent scrambles: mean |diff| ≈ 1/3
    batch = initial_points(256, 2, "owen", seed=0, batch=3)
    assert batch.shape == (3, 256, 2) and not np.array_equal(batch[0], batch[1])
    assert a.min() >= 0.0 and a.max() < 1.0


def test_owen_is_nested_not_a_digital_shift():
    """The flip of digit b depends on the digits above it: within one elementary interval of
    length 2^-b all points share the flip, across intervals the flips differ (a digital shift
    or a linear scramble of the leading digit would use one flip for all)."""
    from scipy.stats import qmc

    n, b = 1024, 4
    plain = (qmc.Sobol(d=1, scramble=False, bits=32).random(n)[:, 0] * 2**32).astype(np.uint64)
    scr = (owen_sobol(n, 1, np.random.default_rng(5))[:, 0] * 2**32).astype(np.uint64)
    flips = ((plain ^ scr) >> np.uint64(31 - b)) & np.uint64(1)
    prefix = plain >> np.uint64(32 - b)
    per_prefix = [np.unique(flips[prefix == p]) for p in range(2**b)]
    assert all(len(u) == 1 for u in per_prefix)
    assert len(np.unique(np.concatenate(per_prefix))) == 2


def test_owen_mean_is_unbiased():
    """Each Owen-scrambled point is uniform: the mean of x over many scrambles → 1/2."""
    x = initial_points(8, 2, "owen", seed=0, batch=400)
    assert abs(x.mean() - 0.5) < 0.02
    assert abs(x[:, 0, :].mean() - 0.5) < 0.04  # even the first point alone is uniform


# ----------------------------------------------------------------------------- projection spectra

from e2e_apps import analysis as A  # noqa: E402
from e2e_apps.errors import InputError  # noqa: E402


def test_projection_spectra_of_white_noise_are_flat():
    x = np.random.default_rng(0).random((8, 512, 3))
    for k, count in ((1, 3), (2, 3), (3, 1)):
        f, P, axes = A.projection_spectra(x, k)
        assert P.shape == (count, len(f)) and len(axes) == count
        assert abs(P.mean() - 1.0) < 0.08, k


def test_projection_spectra_match_the_explicit_projection():
    x = initial_points(256, 3, "jitter", seed=2, batch=2)
    f, P, axes = A.projection_spectra(x, 2, fmax=20)
    assert axes == [(0, 1), (0, 2), (1, 2)]
    _, expect = A.radial_spectrum(x[..., [0, 2]], 20)
    np.testing.assert_allclose(P[1], expect, rtol=1e-12)
    _, full, _ = A.projection_spectra(x, 3)
    np.testing.assert_allclose(full[0], A.radial_spectrum(x)[1], rtol=1e-12)


def test_latin_hypercube_is_blue_only_in_1d_projections():
    x = initial_points(512, 3, "lhs", seed=0, batch=6)
    _, P1, _ = A.projection_spectra(x, 1, fmax=51)
    assert P1.mean() < 0.05  # each axis is stratified into N intervals: P(f) ≈ (πf/N)²/3 for f ≪ N
    _, P2, _ = A.projection_spectra(x, 2)
    assert abs(P2[:, : int(0.5 * 512**0.5)].mean() - 1.0) < 0.25  # 2D projections: about white


def test_projection_spectrum_2d_is_the_mean_image():
    x = np.random.default_rng(1).random((4, 256, 3))
    img = A.projection_spectrum_2d(x, fmax=12)
    parts = [A.spectrum_2d(x[..., list(a)], 12) for a in [(0, 1), (0, 2), (1, 2)]]
    np.testing.assert_allclose(img, np.mean(parts, 0), rtol=1e-12)
    assert img.shape == (25, 25) and img[12, 12] == 0.0
    np.testing.assert_allclose(A.projection_spectrum_2d(x[..., :2], 12), A.spectrum_2d(x[..., :2], 12))


def test_projection_bad_k():
    x = np.random.default_rng(0).random((64, 2))
    with pytest.raises(InputError, match="at most the dimension"):
        A.projection_spectra(x, 3)
    with pytest.raises(InputError, match="k must be an integer"):
        A.projection_spectra(x, 0)


# ----------------------------------------------------------------------------- integrands

def _grid(m, dim=2):
    g = (np.arange(m) + 0.5) / m
    return np.stack(np.meshgrid(*[g] * dim, indexing="ij"), -1).reshape(-1, dim)


@pytest.mark.parametrize("periodic", [True, False])
def test_wide_gaussians_have_exact_integrals(periodic):
    fam = A.IntegrandFamily("gaussian", 2, count=8, seed=1, periodic=periodic, widths=(0.3, 0.5))
    v = fam(_grid(400))
    tol = 1e-9 if periodic else 1e-5  # midpoint rule: spectral on the torus, O(h²) on the square
    np.testing.assert_allclose(v.mean(1), fam.integrals, rtol=tol)
    np.testing.assert_allclose((v**2).mean(1), fam.second_moments, rtol=tol)


def test_disk_integrands_are_periodic_balls():
    fam = A.IntegrandFamily("disk", 2, count=6, seed=0)
    assert np.all((fam.radius >= 0.1) & (fam.radius <= 0.4))
    x = _grid(600)
    np.testing.assert_allclose(fam(x).mean(1), np.pi * fam.radius**2, atol=2e-4)
    shifted = np.mod(x + 0.37, 1.0)  # a ball wraps around the torus: translating moves it, not its area
    np.testing.assert_allclose(fam(shifted).mean(1), fam.integrals, atol=2e-4)
    fam3 = A.IntegrandFamily("disk", 3, count=4, seed=0)
    np.testing.assert_allclose(fam3(_grid(80, 3)).mean(1), 4 / 3 * np.pi * fam3.radius**3, atol=2e-3)
    white = A.integration_error(np.random.default_rng(3).random((200, 256, 2)), "disk", count=32)
    assert abs(white / A.IntegrandFamily("disk", 2, 32).white_noise_mse(256) - 1) < 0.2


def test_bad_widths():
    with pytest.raises(InputError, match="widths"):
        A.IntegrandFamily("gaussian", 2, widths=(0.1, 0.9))
    with pytest.raises(InputError, match="widths"):
        A.IntegrandFamily("disk", 2, widths="narrow")
    with pytest.raises(InputError, match="disk"):
        A.IntegrandFamily("sphere", 2)


# ----------------------------------------------------------------------------- scripts (pure parts)

def _script(name):
    """A script of `scripts/bench/` as a module."""
    from clitools import SCRIPTS, load_script

    return load_script(SCRIPTS / "bench" / f"{name}.py")


def test_integration_slope_and_verdict():
    bench = _script("bench_integration")
    ns = [64, 256, 1024]
    assert abs(bench.slope(ns, [3.0 * n**-1.5 for n in ns]) + 1.5) < 1e-12
    assert bench.slope(ns, [np.nan, 1.0, np.nan]) is None
    white = {"mse": [1 / n for n in ns]}
    res = {}
    for key, *_ in bench.FAMILIES:  # ours beats jittered except on one family, where it also loses to white
        ours = [0.5 / n**2 for n in ns] if key != "gauss-wide-np" else [2 / n for n in ns]
        res[key] = {"white": white, "jitter": {"mse": [1 / n**1.5 for n in ns]},
                    "owen": {"mse": [1 / n**3 for n in ns]},
                    "bnot": {"mse": [None, 1 / 256**1.2, None]}, "ours": {"mse": ours}}
    text = "\n".join(bench.verdict(res, ns))
    assert "narrow Gaussian, periodic: met" in text
    assert "'ours below white noise everywhere': NOT met: wide Gaussian, non-periodic: lower only at no N" in text
    assert "jittered beats ours at all N" in text and "jittered beats bnot at N = 256" in text


def test_filters_markdown_lists_every_entry():
    gallery = _script("gallery")
    entries = [{"id": "red-d2.v1", "dim": 2, "program": ["bn(s)", "bn(s)"], "target": "red",
                "training": {"seconds": 30.0, "steps": 200, "script": "scripts/train_red_d2.py"},
                "evaluation": {"P1": 4.25, "nested": {"leakage_mean": 0.1, "levels": [1, 2]}, "note": "a|b"}},
               {"id": "x-d3.v2", "dim": 3, "program": "bn(s) + proj(bn(s))"}]
    text = gallery.filters_markdown(entries, {"red-d2.v1"}, {"x-d3.v2": "hash mismatch"})
    assert "[sheet](gallery/red-d2.v1.png)" in text and "![red-d2.v1](gallery/red-d2.v1.png)" in text
    assert "| `red-d2` | 2 | `bn(s)` | red | 30 s, 200 steps |" in text  # repeated stage programs once
    assert "| `P1` | 4.25 | radial power at f = 1" in text
    assert "| `nested.leakage_mean` | 0.1 | mask:" in text and "2 values" in text and "a\\|b" in text
    assert "*No sheet: hash mismatch*" in text and "not recorded" in text
