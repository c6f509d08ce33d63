"""The global-stage design study (scripts/studies/global_stage.py): importance-density targets,
backtracking, the Gram solve, projections, bounded regions, determinism."""
import numba
import numpy as np
import pytest
import torch

import e2e_apps
from clitools import SCRIPTS, load_script
from e2e_apps.core import spectral as sp
from e2e_apps.core.points import initial_points
from e2e_apps.training.filter import global_step_torch

gs = load_script(SCRIPTS / "studies" / "global_stage.py")


@pytest.mark.parametrize("seed", [100, 101])
def test_stage_on_blue_d2(seed):
    x = e2e_apps.sample(1024, filter="blue-d2", seed=seed)
    k = sp.low_modes(2, 7)
    y, energy = gs.global_stage(x, return_energy=True)
    assert energy[-1] < 1e-5 * energy[0]  # measured ~2e-7 after the default two steps
    assert np.isclose(energy[-1], gs.mode_energy(y, k))
    # mean P over the shells 1.5 < |k| < 6.5: ~4e-3 before; the goal is 1e-4
    shell = np.floor(np.linalg.norm(k, axis=1) + 0.5)
    P = np.abs(sp.measure(y, k)) ** 2 / len(y)
    assert np.mean([P[shell == f].mean() for f in range(2, 7)]) < 1e-6
    d = y - x
    assert np.abs(d - np.round(d)).max() < 0.2 / 32  # moves below 0.2 mean spacings


def test_image_target_is_exact_and_column_major():
    img = np.zeros((8, 12))
    img[2, 5] = 3.0  # row 2 (y), column 5 (x)
    k = sp.low_modes(2, 3)
    T = gs.mode_target(k, 100, img)
    kx, ky = k[:, 0], k[:, 1]
    exact = 100 * np.exp(-2j * np.pi * (kx * 5.5 / 12 + ky * 2.5 / 8)) * np.sinc(kx / 12) * np.sinc(ky / 8)
    assert np.allclose(T, exact, atol=1e-12)


def rho(p):
    return (1.0 + 0.6 * np.cos(2 * np.pi * p[:, 0]) * np.sin(2 * np.pi * p[:, 1])
            + 0.2 * np.cos(2 * np.pi * (2 * p[:, 0] + p[:, 1])))


def test_callable_target_matches_the_density():
    k = sp.low_modes(2, 3)
    T = gs.mode_target(k, 1, rho)
    exact = {(1, 1): -0.15j, (1, -1): 0.15j, (2, 1): 0.1}  # ρ̂(k): coefficient of e^{+2πi k·x}
    for v, t in zip(map(tuple, k), T):
        assert abs(t - exact.get(v, 0.0)) < 1e-12


@pytest.mark.parametrize("solve", ["gram", "diag"])
def test_adaptive_points_match_the_density_modes(solve):
    rng = np.random.default_rng(5)
    c = rng.random((30000, 2))
    x = c[rng.random(len(c)) * 1.8 < rho(c)][:4096]  # white noise drawn from rho
    k = sp.low_modes(2, sp.default_K(len(x), 2))
    T = gs.mode_target(k, len(x), rho)
    y, energy = gs.global_stage(x, steps=4, density=rho, solve=solve, return_energy=True)
    assert np.isclose(energy[-1], np.sum(np.abs(sp.measure(y, k) - T) ** 2))
    # measured: gram 1e-29, diag 1e-3 (the density's coefficients couple the modes)
    assert energy[-1] < (1e-12 if solve == "gram" else 1e-2) * energy[0]


def test_projection_moves_only_the_chosen_axes():
    x = initial_points(2048, 3, "jitter", seed=6)  # projections of 3-D jitter: P ≈ 0.4 at low k
    k01 = sp.low_modes(3, 7, axes=(0, 1))
    y = gs.global_stage(x, axes_list=[(0, 1)], steps=4)
    assert np.array_equal(y[:, 2], x[:, 2])
    assert gs.mode_energy(y, k01) < 1e-5 * gs.mode_energy(x, k01)  # measured 8e-7 (diag, 4 steps)
    z = gs.global_stage(x, axes_list=[(0, 1), (1, 2)], steps=3, solve="gram")
    for axes in ((0, 1), (1, 2)):
        k = sp.low_modes(3, 7, axes)
        assert gs.mode_energy(z, k) < 1e-9 * gs.mode_energy(x, k)  # measured 1e-17


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="NUMBA_NUM_THREADS=1: only one thread to compare")
def test_deterministic_whatever_the_threads():
    x = initial_points(5000, 2, "jitter", seed=7)
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = gs.global_stage(x)
        numba.set_num_threads(max(2, min(threads, numba.config.NUMBA_NUM_THREADS)))
        b = gs.global_stage(x)
    finally:
        numba.set_num_threads(threads)
    assert np.array_equal(a, b) and np.array_equal(a, gs.global_stage(x))


def test_tiny_and_empty_stages_are_no_ops():
    one = np.array([[0.25, 0.5]])
    assert np.array_equal(gs.global_stage(one), one)
    few = initial_points(15, 2, "random", seed=8)  # default K = floor(0.25 sqrt(15)) = 0
    assert sp.default_K(15, 2) == 0 and sp.default_K(16, 2) == 1 and np.array_equal(gs.global_stage(few), few)
    x = initial_points(300, 2, "jitter", seed=9)
    assert np.array_equal(gs.global_stage(x, K=0), x)
    assert np.array_equal(gs.global_stage(x, steps=0), x)
    assert np.array_equal(sp.global_step(x, sp.low_modes(2, 0)), x)


def test_bounded_region_clamps_instead_of_wrapping():
    x = initial_points(1024, 2, "jitter", seed=10)
    x[:8, 0] = 1e-9  # points on the left border
    k = sp.low_modes(2, 7)
    y = gs.global_stage(x, periodic=False, steps=4)
    assert y.min() >= 0.0 and y.max() < 1.0 and np.all(np.abs(y - x) < 0.05)  # no jump across the box
    assert gs.mode_energy(y, k) < 1e-5 * gs.mode_energy(x, k)  # measured 1.6e-7 (the column: 50× a step)
    ours = sp.global_step(x, k, periodic=False)
    theirs = global_step_torch(torch.as_tensor(x[None]), k, torch.tensor(1.0, dtype=torch.float64),
                                  periodic=False)[0]
    assert np.abs(ours - theirs.numpy()).max() < 1e-12
