"""The global stage (core/spectral.py): modes, the numba and torch steps, targets, projections."""
import math

import numba
import numpy as np
import pytest
import torch

import e2e_apps
from e2e_apps.core import spectral as sp
from e2e_apps.training.filter import global_step_torch
from e2e_apps.core.points import initial_points
from e2e_apps.errors import InputError


def direct(x, modes):
    return np.exp(-2j * np.pi * x @ modes.T).sum(0)


def test_low_modes_half_space_and_support():
    k = sp.low_modes(2, 7)
    assert len(k) == 74 and k.dtype == np.int64  # (lattice points with 0 < |k| <= 7) / 2
    assert np.all((k * k).sum(1) <= 49)
    keys = {tuple(v) for v in k}
    assert not any(tuple(-v) in keys for v in k)  # one of each ±k pair
    p = sp.low_modes(4, 3, axes=(1, 3))
    assert np.all(p[:, [0, 2]] == 0) and len(p) == len(sp.low_modes(2, 3))
    assert sp.low_modes(3, 0).shape == (0, 3)
    with pytest.raises(InputError):
        sp.low_modes(2, 3, axes=(0, 2))


@pytest.mark.parametrize("dim,axes", [(1, None), (2, None), (3, None), (3, (0, 2))])
def test_measure_matches_direct_sum(dim, axes):
    x = np.random.default_rng(dim).random((300, dim))
    k = sp.low_modes(dim, 4, axes)
    assert np.allclose(sp.measure(x, k), direct(x, k), atol=1e-10)


@numba.njit(cache=False)
def _cis_all(x):
    c, s = np.empty_like(x), np.empty_like(x)
    for i in range(x.shape[0]):
        c[i], s[i] = sp._cis(x[i])
    return c, s


def test_branch_free_cis_matches_cos_and_sin():
    x = np.concatenate([np.random.default_rng(0).random(20000), np.arange(9) / 8, np.arange(8) / 8 + 1e-17,
                        [np.nextafter(1.0, 0.0), 0.0]])
    c, s = _cis_all(x)
    assert np.abs(c - np.cos(2 * np.pi * x)).max() < 2e-15 and np.abs(s - np.sin(2 * np.pi * x)).max() < 2e-15


@pytest.mark.parametrize("dim,axes", [(2, None), (3, (0, 2)), (1, None)])
def test_numpy_and_torch_steps_agree(dim, axes):
    x = initial_points(400, dim, "jitter", seed=3)
    k = sp.low_modes(dim, 5, axes)
    T = 0.3 * direct(np.random.default_rng(1).random((400, dim)), k)  # some nonzero target
    ours = sp.global_step(x, k, target=T, step=0.7)
    theirs = global_step_torch(torch.as_tensor(x[None]), k, torch.tensor(0.7, dtype=torch.float64), T)[0].numpy()
    d = ours - theirs
    assert np.abs(d - np.round(d)).max() < 1e-12


def test_torch_step_gradient_in_the_step_factor():
    x = torch.as_tensor(initial_points(256, 2, "jitter", seed=4)[None])
    k = sp.low_modes(2, 5)
    kt = torch.as_tensor(k, dtype=torch.float64)

    def energy(s):
        y = global_step_torch(x, k, s)
        ph = -2 * math.pi * y @ kt.T
        return (torch.cos(ph).sum(1) ** 2 + torch.sin(ph).sum(1) ** 2).sum()

    s = torch.tensor(0.5, dtype=torch.float64, requires_grad=True)
    energy(s).backward()
    eps = 1e-5
    fd = (energy(torch.tensor(0.5 + eps, dtype=torch.float64))
          - energy(torch.tensor(0.5 - eps, dtype=torch.float64))) / (2 * eps)
    assert s.grad < 0 and abs(float(s.grad) - float(fd)) < 1e-4 * abs(float(fd))


def test_one_step_zeroes_the_modes_to_first_order():
    x = e2e_apps.sample(1024, filter="blue-d2", seed=100)
    k = sp.low_modes(2, 7)
    before = np.abs(sp.measure(x, k)) ** 2
    after = np.abs(sp.measure(sp.global_step(x, k), k)) ** 2
    assert after.sum() < 2e-3 * before.sum()  # measured 5e-4: the rest is the O(|S|/N) coupling
