"""Properties of the analysis functions (e2e_apps.analysis) and the e2e-analyze CLI."""
import json
import math

import numpy as np
import pytest
import torch
from scipy.stats import qmc

from e2e_apps import analysis as A
from e2e_apps.training import losses
from e2e_apps.core.points import initial_points
from e2e_apps.errors import InputError


def white(r, n=1024, d=2, seed=0):
    return np.random.default_rng(seed).random((r, n, d))


def hex_lattice(a=26, b=30):
    """Near-hexagonal lattice that tiles the torus: b/a = 30/26 ≈ 2/sqrt(3) (0.1 % off)."""
    i, j = np.meshgrid(np.arange(a), np.arange(b), indexing="ij")
    return np.stack([(i + 0.5 * (j % 2)) / a, (j + 0.5) / b], -1).reshape(-1, 2)


@pytest.fixture(scope="module")
def white10():
    return white(10)


@pytest.fixture(scope="module")
def jitter10():
    return initial_points(1024, 2, "jitter", seed=0, batch=10)


# ----------------------------------------------------------------------------- spectra

def test_white_radial_spectrum_is_one(white10):
    f, P = A.radial_spectrum(white10)
    assert f.tolist() == list(range(1, 65)) and P.shape == (64,)
    assert abs(P.mean() - 1.0) < 0.05  # 10 x 1024 points, 64 shells: std of the mean ≈ 0.01
    assert np.all(np.abs(P[8:] - 1.0) < 0.35)  # per shell (>= 50 frequencies each from f = 9 on)


def test_radial_spectrum_matches_core(white10):
    _, P = A.radial_spectrum(white10, fmax=20)
    with torch.no_grad():
        ref = losses.radial_spectrum(torch.as_tensor(white10), 20).numpy()
    np.testing.assert_allclose(P, ref, rtol=1e-10, atol=1e-12)


def test_single_pattern_equals_batch_of_one(white10):
    np.testing.assert_allclose(A.radial_spectrum(white10[0])[1], A.radial_spectrum(white10[:1])[1])


def test_realisations_are_chunked_exactly(white10, monkeypatch):
    full = A.radial_spectrum(white10)[1]
    monkeypatch.setattr(A.spectra, "MEMORY_BUDGET", A.spectra._power_bytes(1024, 2, 64) * 3)  # chunks of 3
    np.testing.assert_allclose(A.radial_spectrum(white10)[1], full, rtol=1e-12)


def test_jitter_low_frequencies_far_below_white(white10, jitter10):
    _, Pw = A.radial_spectrum(white10)
    _, Pj = A.radial_spectrum(jitter10)
    low = slice(0, 8)  # f <= 0.25 sqrt(N)
    assert Pj[low].mean() < 0.1 * Pw[low].mean()


def test_spectrum_2d_symmetric_and_consistent(jitter10):
    img = A.spectrum_2d(jitter10[:3], fmax=12)
    assert img.shape == (25, 25)
    assert img[12, 12] == 0.0
    np.testing.assert_allclose(img, img[::-1, ::-1])
    ky, kx = np.mgrid[-12:13, -12:13]
    shell = np.floor(np.hypot(kx, ky) + 0.5)
    _, P = A.radial_spectrum(jitter10[:3], fmax=12)
    for f in (1, 5, 12):
        assert img[shell == f].mean() == pytest.approx(P[f - 1], rel=1e-9)


def test_spectrum_2d_needs_2d():
    with pytest.raises(InputError, match="2D"):
        A.spectrum_2d(white(1, 64, 3))


def test_anisotropy_of_white_noise_is_minus_10_log10_m():
    for m in (1, 4, 10):
        f, a_db, mean_db = A.anisotropy_db(white(m, 512, seed=m))
        assert mean_db == pytest.approx(-10 * math.log10(m), abs=1.5)
        assert a_db.shape == f.shape


def test_anisotropy_matches_core_loss(white10):
    _, _, mean_db = A.anisotropy_db(white10)
    with torch.no_grad():
        ref = losses.anisotropy(torch.as_tensor(white10)).item()
    assert mean_db == pytest.approx(10 * math.log10(ref), abs=1e-9)


def test_anisotropy_detects_anisotropic_pattern():
    x = white(4, 1024)
    x[..., 1] = (np.floor(x[..., 1] * 16) + 0.5) / 16  # all points on 16 horizontal lines
    assert A.anisotropy_db(x)[2] > -6.0 + 3


def test_effective_nyquist(white10, jitter10):
    assert A.effective_nyquist(white10) == 0.0
    nu = A.effective_nyquist(jitter10)
    assert 0.1 < nu < 0.5
    f, P = A.radial_spectrum(jitter10)
    below = f / 32 < nu - 1 / 32
    assert np.all(P[below] < 0.1)


# ----------------------------------------------------------------------------- spatial statistics

def test_white_pcf_is_one(white10):
    r, g = A.pcf(white10[:4])
    assert r.shape == g.shape == (128,) and 0 < r[0] and r[-1] < 2.5
    far = r >= 0.5
    assert abs(g[far].mean() - 1.0) < 0.02  # measured |mean - 1| <= 0.008 over seeds
    assert np.all(np.abs(g[far] - 1.0) < 0.15)  # pointwise; measured max 0.075


def test_pcf_thinning_for_large_n(monkeypatch):
    x = white(1, 4096, seed=3)
    monkeypatch.setattr(A.spatial, "PCF_MAX_POINTS", 1024)
    r, g = A.pcf(x, rmax=2.0, bins=32)
    assert r[-1] < 2.0 and abs(g[r > 0.5].mean() - 1.0) < 0.1


def test_relative_radius_lattice_and_random():
    rho_min, rho_avg = A.relative_radius(hex_lattice())
    assert rho_min > 0.99 and rho_avg > 0.99
    rmin, ravg = A.relative_radius(white(4, 1024))
    assert rmin < 0.1 and 0.4 < ravg < 0.55  # Poisson: E[d]/d_max ≈ 0.5 sqrt(sqrt(3)/2) = 0.465


def test_packing_distance():
    assert A.packing_distance(1000, 2) == pytest.approx(math.sqrt(2 / (math.sqrt(3) * 1000)))
    assert A.packing_distance(10, 1) == pytest.approx(0.1)
    x = (np.arange(64) + 0.5)[:, None] / 64  # regular 1D lattice
    assert A.relative_radius(x) == pytest.approx((1.0, 1.0))
    cube = np.stack(np.meshgrid(*[np.arange(8) / 8] * 3, indexing="ij"), -1).reshape(-1, 3)
    assert A.relative_radius(cube)[0] == pytest.approx(2 ** (-1 / 6), rel=1e-9)  # cubic vs fcc
    with pytest.raises(InputError):
        A.packing_distance(10, 11)


def test_l2_star_matches_scipy():
    x = white(2, 128)
    ref = np.mean([qmc.discrepancy(a, method="L2-star") for a in x])
    assert A.l2_star_discrepancy(x) == pytest.approx(ref)
    sob = initial_points(128, 2, "sobol", seed=0)
    assert A.l2_star_discrepancy(sob) < A.l2_star_discrepancy(x[0])


# ----------------------------------------------------------------------------- integration

def _midpoint_grid(m, d):
    axis = (np.arange(m) + 0.5) / m
    return np.stack(np.meshgrid(*[axis] * d, indexing="ij"), -1).reshape(-1, d)


@pytest.mark.parametrize("periodic,rtol", [(True, 1e-10), (False, 1e-4)])
def test_gaussian_integrals_match_quadrature(periodic, rtol):
    # midpoint rule on 400²: spectrally accurate for the smooth periodic integrands, O(h²) ≈ 1e-5
    # relative for the plain Gaussians cut off at the cube's faces
    fam = A.IntegrandFamily("gaussian", 2, count=12, seed=1, periodic=periodic)
    vals = fam(_midpoint_grid(400, 2))
    np.testing.assert_allclose(vals.mean(1), fam.integrals, rtol=rtol, atol=1e-12)
    np.testing.assert_allclose((vals**2).mean(1), fam.second_moments, rtol=rtol, atol=1e-12)


def test_periodic_gaussian_is_periodic():
    fam = A.IntegrandFamily("gaussian", 2, count=5, seed=2)
    x = np.array([[0.0, 0.3], [0.999999999, 0.3]])
    v = fam(x)
    np.testing.assert_allclose(v[:, 0], v[:, 1], rtol=1e-6)


@pytest.mark.parametrize("dim,m,tol", [(1, 100000, 2e-5), (2, 500, 5e-3), (3, 90, 2e-2)])
def test_heaviside_integrals_match_quadrature(dim, m, tol):
    fam = A.IntegrandFamily("heaviside", dim, count=16, seed=dim)
    quad = fam(_midpoint_grid(m, dim)).mean(1)
    np.testing.assert_allclose(quad, fam.integrals, atol=tol)  # grid error ~ boundary cells / m
    assert np.all((fam.integrals >= 0) & (fam.integrals <= 1))
    np.testing.assert_array_equal(fam.second_moments, fam.integrals)


def test_halfspace_closed_form_against_polygon_clipping():
    rng = np.random.default_rng(5)
    for _ in range(50):
        a = rng.normal(size=2)
        a /= np.linalg.norm(a)
        if np.min(np.abs(a)) < 0.05:
            continue
        t = a @ rng.random(2)
        # the general-D formula applied in 2D
        t2 = t - a[a < 0].sum()
        aa = np.abs(a)
        verts = np.array([[0, 0], [1, 0], [0, 1], [1, 1]])
        below = (((-1.0) ** verts.sum(1)) * np.clip(t2 - verts @ aa, 0, None) ** 2).sum() / (2 * aa.prod())
        assert 1 - below == pytest.approx(A.integration._halfplane_area(a, t), abs=1e-12)


def test_integration_error_jitter_below_white(white10, jitter10):
    ew = A.integration_error(white10[:4], "gaussian", count=64)
    ej = A.integration_error(jitter10[:4], "gaussian", count=64)
    assert ej < 0.1 * ew
    hw = A.integration_error(white10[:4], "heaviside", count=64)
    hj = A.integration_error(jitter10[:4], "heaviside", count=64)
    assert hj < hw


@pytest.mark.parametrize("kind", ["gaussian", "heaviside"])
def test_white_noise_mse_matches_its_expectation(kind):
    x = white(40, 256, seed=9)
    mse = A.integration_error(x, kind, count=64)
    expected = A.IntegrandFamily(kind, 2, 64).white_noise_mse(256)
    assert mse == pytest.approx(expected, rel=0.25)  # 40 x 64 squared errors: ~4 % std


def test_integration_error_deterministic_and_nonperiodic(white10):
    a = A.integration_error(white10[0], count=16, seed=3, periodic=False)
    assert a == A.integration_error(white10[0], count=16, seed=3, periodic=False)
    assert a != A.integration_error(white10[0], count=16, seed=4, periodic=False)


# ----------------------------------------------------------------------------- report, plots

def test_report_is_json_and_sane(jitter10):
    rep = A.report(jitter10[:3])
    text = json.dumps(rep, allow_nan=False)
    assert json.loads(text) == rep
    assert rep["n"] == 1024 and rep["dim"] == 2 and rep["realisations"] == 3
    assert rep["P1"] < 0.1 and rep["mse_gaussian_vs_white"] < 0.1
    assert 0 < rep["rho_min"] < rep["rho_avg"] < 1


def test_report_other_dimensions():
    rep = A.report(white(2, 200, 3))
    assert rep["dim"] == 3 and json.dumps(rep)
    rep1 = A.report(initial_points(128, 1, "jitter", seed=0))
    assert rep1["dim"] == 1 and rep1["P1"] < 0.2


def test_plot_sheet_writes_png(tmp_path, jitter10):
    out = A.plot_sheet(jitter10[:2], tmp_path / "sub" / "sheet.png", title="jitter")
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    import matplotlib.image

    img = matplotlib.image.imread(out)
    assert img.ndim == 3 and img.shape[0] > 500
    assert [p.name for p in out.parent.iterdir()] == ["sheet.png"]  # no temporary left behind
    with pytest.raises(InputError, match=".png"):
        A.plot_sheet(jitter10[:1], tmp_path / "sheet.jpg")


def test_plot_sheet_3d_and_1d(tmp_path):
    A.plot_sheet(white(1, 300, 3), tmp_path / "a.png")
    A.plot_sheet(initial_points(100, 1, "jitter", seed=0), tmp_path / "b.png")
    assert (tmp_path / "a.png").stat().st_size > 0 and (tmp_path / "b.png").stat().st_size > 0


# ----------------------------------------------------------------------------- validation

@pytest.mark.parametrize("bad,match", [
    (np.zeros(5), "shape"),
    (np.zeros((2, 3, 4, 2)), "shape"),
    (np.full((10, 2), np.nan), "NaN"),
    (np.full((10, 2), 1.0), r"\[0, 1\)"),
    (-np.ones((10, 2)) * 0.1, r"\[0, 1\)"),
    (np.zeros((1, 2)), "at least 2"),
    ("points", "numeric"),
])
def test_bad_points(bad, match):
    with pytest.raises(InputError, match=match):
        A.radial_spectrum(bad)


def test_bad_arguments(white10):
    with pytest.raises(InputError, match="fmax"):
        A.radial_spectrum(white10, fmax=0)
    with pytest.raises(InputError, match="band"):
        A.anisotropy_db(white10, band=(2.0, 1.0))
    with pytest.raises(InputError, match="integrand"):
        A.integration_error(white10, "box")
    with pytest.raises(InputError, match="rmax"):
        A.pcf(white10, rmax=-1)
    with pytest.raises(ValueError):  # InputError is a ValueError
        A.relative_radius([[0.1, 0.2]])


def test_fmax_too_large_for_memory_is_an_error(monkeypatch):
    monkeypatch.setattr(A.spectra, "MEMORY_BUDGET", 1 << 20)
    with pytest.raises(InputError, match="fmax <="):
        A.radial_spectrum(white(1, 4096), fmax=200)


# ----------------------------------------------------------------------------- reference sets

def _bnot_sets():
    folder = losses.targets_dir() / "pointsets" / "bnot-d2-n1024"
    if not folder.is_dir():
        pytest.skip(f"reference point sets not present ({folder})")
    return losses.load_pointsets(folder)


def test_bnot_reference_metrics():
    x = _bnot_sets()
    rho_min, rho_avg = A.relative_radius(x)
    assert 0.65 < rho_min < 0.8 and 0.83 < rho_avg < 0.92  # published BNOT ≈ 0.73 / 0.87
    target = losses.resolve_target("bnot", 2, 1024).values(1024, 2, 63)
    _, P = A.radial_spectrum(x, 63)
    assert np.abs(P - target).sum() < 4.0  # BNOT's own sets vs their radial mean: ≈ 2.5


# ----------------------------------------------------------------------------- CLI

def test_cli_writes_png_and_json(tmp_path, jitter10, capsys):
    from e2e_apps.cli.analyze import main
    from e2e_apps.io.points import write_points

    x = initial_points(256, 2, "jitter", seed=1, batch=3)
    files = [write_points(tmp_path / f"p{i}.{ext}", x[i]) for i, ext in enumerate(["npy", "txt", "csv"])]
    main([str(f) for f in files] + ["-o", str(tmp_path / "r.png"), "--json", str(tmp_path / "m.json")])
    printed = json.loads(capsys.readouterr().out)
    saved = json.loads((tmp_path / "m.json").read_text())
    assert printed == saved and saved["realisations"] == 3
    assert (tmp_path / "r.png").read_bytes()[:4] == b"\x89PNG"


def test_cli_errors_are_one_line_exit_2(tmp_path, jitter10, capsys):
    from e2e_apps.cli.analyze import main
    from e2e_apps.io.points import write_points

    a = write_points(tmp_path / "a.npy", jitter10[0])
    b = write_points(tmp_path / "b.npy", jitter10[0][:500])
    cases = [
        [str(a), str(b), "-o", str(tmp_path / "r.png")],                # unequal shapes
        [str(tmp_path / "missing.npy"), "-o", str(tmp_path / "r.png")],  # missing file
        [str(a), "-o", str(tmp_path / "r.jpg")],                        # not a png
        [str(a), "-o", str(tmp_path / "r.png"), "--json", str(a)],      # would overwrite input
    ]
    for argv in cases:
        with pytest.raises(SystemExit) as exc:
            main(argv + ["-q"])
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("e2e-analyze: error:") and "\n" not in err
    assert not (tmp_path / "r.png").exists()
    assert np.load(a).shape == (1024, 2)
