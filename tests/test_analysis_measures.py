"""e2e_apps.analysis.measures (numpy) against the torch training losses: same periodogram, radial
mean and PCF to rounding, the same frequencies, fmax and packing distance exactly; and the
analysis path imports no torch."""
import subprocess
import sys

import numpy as np
import pytest

from e2e_apps.analysis import measures

torch = pytest.importorskip("torch")
from e2e_apps.training import losses  # noqa: E402

CASES = [(1, 300), (1, 1000), (2, 256), (2, 1000), (2, 4096), (3, 512), (3, 2000), (4, 625)]


def patterns(dim, n, b=2):
    """White noise and a jittered grid-like pattern (small low-frequency power, hard on rounding)."""
    rng = np.random.default_rng(dim * 1000 + n)
    white = rng.random((b, n, dim))
    side = int(round(n ** (1.0 / dim)))
    grid = np.stack(np.meshgrid(*[np.arange(side)] * dim, indexing="ij"), -1).reshape(-1, dim)[:n]
    jitter = np.mod((grid[None] + rng.random((b, len(grid), dim))) / side, 1.0)
    return [white, jitter] if len(grid) == n else [white]


@pytest.mark.parametrize("dim,n", CASES)
def test_power_and_radial_mean_match_torch(dim, n):
    for x in patterns(dim, n):
        for fmax in (measures.default_fmax(n, dim), 7):
            P = measures.power(x, fmax)
            ref = losses.power(torch.as_tensor(x), fmax).numpy()
            assert P.shape == ref.shape == (len(x), len(measures.frequencies(dim, fmax)[0]))
            np.testing.assert_allclose(P, ref, rtol=1e-10, atol=1e-12)
            radial = measures.radial_mean(P, dim, fmax)
            ref_radial = losses.radial_mean(torch.as_tensor(ref), dim, fmax).numpy()
            assert radial.shape == (len(x), fmax)
            np.testing.assert_allclose(radial, ref_radial, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("dim,n", CASES)
def test_pair_correlation_matches_torch(dim, n):
    for x in patterns(dim, n):
        for kwargs in ({}, dict(rmax=1.5, bins=40, sigma=0.05)):
            r, g = measures.pair_correlation(x, **kwargs)
            r_ref, g_ref = losses.pair_correlation(torch.as_tensor(x), **kwargs)
            np.testing.assert_array_equal(r, r_ref)
            assert g.dtype == np.float64
            np.testing.assert_allclose(g, g_ref.numpy(), rtol=1e-10, atol=1e-12)


def test_training_uses_the_analysis_definitions():
    """One definition of the frequencies, shells, fmax and packing distance: the training losses'."""
    for name in ("frequencies", "shell_matrix", "default_fmax", "packing_distance", "CENTRE_DENSITY"):
        assert getattr(losses, name) is getattr(measures, name), name


def test_white_noise_power_is_one():
    x = np.random.default_rng(0).random((20, 512, 2))
    P = measures.radial_mean(measures.power(x, 16), 2, 16).mean(0)
    assert abs(P.mean() - 1.0) < 0.05


def test_analysis_imports_no_torch(tmp_path):
    code = "\n".join([
        "import sys",
        "import numpy as np",
        "import e2e_apps.analysis as A",
        "from e2e_apps.cli.analyze import main",
        "x = np.random.default_rng(0).random((2, 300, 2))",
        "A.report(x); A.radial_spectrum(x); A.pcf(x); A.anisotropy_db(x); A.spectrum_2d(x)",
        "A.report(np.random.default_rng(1).random((400, 3)))",
        f"A.plot_sheet(x, {str(tmp_path / 'sheet.png')!r})",
        f"np.save({str(tmp_path / 'x.npy')!r}, x[0])",
        f"main([{str(tmp_path / 'x.npy')!r}, '-o', {str(tmp_path / 'cli.png')!r}, '-q'])",
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'torch'))",
    ])
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.strip().splitlines()[-1] == "[]", res.stdout
    assert (tmp_path / "sheet.png").read_bytes()[:4] == (tmp_path / "cli.png").read_bytes()[:4] == b"\x89PNG"


def test_band_power_is_the_direct_sum():
    from e2e_apps.analysis.measures import band_power, grid_radii, mode_sums

    x = np.random.default_rng(4).random((300, 2))
    K = 6
    k = np.stack(np.meshgrid(np.arange(-K, K + 1), np.arange(-K, K + 1), indexing="ij"), -1)
    direct = np.exp(-2j * np.pi * k @ x.T).sum(-1)
    assert np.allclose(mode_sums(x, K), direct, atol=1e-9)
    r = grid_radii(K)
    sel = (r > 1.5) & (r <= 5.5)
    assert np.isclose(band_power(x, 1.5, 5.5), (np.abs(direct[sel]) ** 2).mean() / len(x), rtol=1e-9)
