"""Losses against slow numpy references, and their statistical properties."""
import numpy as np
import pytest
import torch

from e2e_apps.training import losses
from e2e_apps.core.points import initial_points
from e2e_apps.errors import InputError


def reference_radial(x, fmax):
    """Direct-sum periodogram over all integer k with 0 < |k| < fmax + 1/2, radially averaged."""
    n, dim = x.shape
    axes = np.arange(-fmax, fmax + 1)
    K = np.stack(np.meshgrid(*[axes] * dim, indexing="ij"), -1).reshape(-1, dim)
    shell = np.floor(np.linalg.norm(K, axis=1) + 0.5).astype(int)
    K, shell = K[(shell >= 1) & (shell <= fmax)], shell[(shell >= 1) & (shell <= fmax)]
    P = np.abs(np.exp(-2j * np.pi * x @ K.T).sum(0)) ** 2 / n
    return np.array([P[shell == f].mean() for f in range(1, fmax + 1)])


@pytest.mark.parametrize("dim", [1, 2])
def test_radial_spectrum_matches_direct_sum(dim):
    x = initial_points(200, dim, "random", seed=1)
    ours = losses.radial_spectrum(torch.as_tensor(x[None]), 12).numpy()
    assert np.allclose(ours, reference_radial(x, 12), rtol=1e-9, atol=1e-9)


def test_spectrum_gradient_matches_finite_differences():
    x = torch.as_tensor(initial_points(64, 2, "random", seed=2)[None]).requires_grad_(True)
    target = losses.Target("ramp", lambda nu: np.minimum(nu, 1.0))
    f = lambda p: losses.spectrum_loss(p, target, fmax=10, norm="l2")
    assert torch.autograd.gradcheck(f, (x,), eps=1e-6, atol=1e-5)


def test_white_noise_spectrum_is_flat_and_jitter_is_blue():
    white = torch.as_tensor(initial_points(1024, 2, "random", seed=0, batch=8))
    P = losses.radial_spectrum(white).numpy()
    assert abs(P.mean() - 1) < 0.05 and abs(P[:16].mean() - 1) < 0.25
    jitter = losses.radial_spectrum(torch.as_tensor(initial_points(1024, 2, "jitter", seed=0, batch=8))).numpy()
    assert jitter[:8].mean() < 0.1 * P[:8].mean()


def test_sampled_shells_in_3d_are_flat_for_white_noise():
    white = torch.as_tensor(initial_points(512, 3, "random", seed=0, batch=8))
    assert abs(losses.radial_spectrum(white).mean().item() - 1) < 0.05


def test_white_noise_pcf_is_one():
    white = torch.as_tensor(initial_points(2048, 2, "random", seed=0, batch=4))
    r, g = losses.pair_correlation(white)
    assert abs(g[r > 0.3].mean().item() - 1) < 0.03


def test_anisotropy_of_white_noise_is_one_over_batch():
    white = torch.as_tensor(initial_points(1024, 2, "random", seed=3, batch=10))
    assert 0.07 < losses.anisotropy(white).item() < 0.14


def test_discrepancy_orders_white_jitter():
    white = torch.as_tensor(initial_points(1024, 2, "random", seed=0, batch=4))
    jitter = torch.as_tensor(initial_points(1024, 2, "jitter", seed=0, batch=4))
    assert abs(losses.discrepancy(white).item() - 1) < 0.2
    assert losses.discrepancy(jitter).item() < 0.3


def test_analytic_targets_scale_with_n():
    step = losses.resolve_target("step")
    v256, v4096 = step.values(256, 2, 64), step.values(4096, 2, 256)
    assert v256[7] == 0 and v256[9] == 1  # 0.55 * 16 = 8.8
    assert v4096[34] == 0 and v4096[35] == 1  # 0.55 * 64 = 35.2


def test_table_target_reads_files(tmp_path):
    path = tmp_path / "mine-d2-n64.txt"
    np.savetxt(path, np.column_stack([np.arange(20), np.linspace(0, 2, 20)]))
    t = losses.resolve_target(str(path))
    assert np.allclose(t.values(64, 2, 3), np.linspace(0, 2, 20)[1:4])


@pytest.mark.parametrize("spec", ["nonsense", 3.5, "missing-file.txt"])
def test_bad_targets(spec):
    with pytest.raises(InputError):
        losses.resolve_target(spec)
