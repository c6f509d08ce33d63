"""Core v3: the global stage on the non-uniform FFT, the K rule that grows with N, the ρ_min repair,
``blue-d2.v3``."""
import hashlib
import subprocess
import sys

import numpy as np
import pytest

import e2e_apps
from e2e_apps import analysis
from e2e_apps.core import spectral as sp
from e2e_apps.core.files import load_filter

pytest.importorskip("finufft")


def torus_gap(a, b):
    return float(np.abs((a - b + 0.5) % 1.0 - 0.5).max())


@pytest.mark.parametrize("n,K,steps", [(1024, 14, 3), (300, 5, 1), (2000, 20, 2)])
def test_nufft_stage_agrees_with_the_direct_sums(n, K, steps):
    x = e2e_apps.sample(n, "blue-d2.v1", seed=11)
    modes = sp.low_modes(2, K)
    exact, fast = sp.descend(x, modes, steps, nufft=False), sp.descend(x, modes, steps, nufft=True)
    assert torus_gap(exact, fast) < 1e-10
    assert torus_gap(exact, x) > 1e-4  # the stage moved the points: the agreement says something


def test_the_nufft_path_measures_what_the_direct_sums_measure():
    x = e2e_apps.sample(700, "blue-d2.v1", seed=3)
    modes = sp.low_modes(2, 12)
    moved = sp.descend(x, modes, 2, nufft=True)
    P = np.abs(sp.measure(moved, modes)) ** 2 / len(x)
    assert P.mean() < 1e-3 * (np.abs(sp.measure(x, modes)) ** 2 / len(x)).mean()


def test_the_crossover_keeps_old_stages_exact():
    assert not sp.use_nufft(sp.low_modes(2, 7))  # blue-d2.v2's 74 modes at any N
    assert not sp.use_nufft(load_filter("blue-d2.v3").stage_modes(1024))  # K = 14: 312 modes
    assert sp.use_nufft(load_filter("blue-d2.v3").stage_modes(16384))  # K = 32
    assert not sp.use_nufft(sp.stage_modes(4096, 3, K=16))  # 3-D modes: exact path only


def test_the_K_rule():
    v3 = load_filter("blue-d2.v3")
    K = {n: int(np.abs(v3.stage_modes(n)).max()) for n in (256, 1024, 4096, 16384, 10**6)}
    assert K == {256: 7, 1024: 14, 4096: 16, 16384: 32, 10**6: 250}
    v2 = load_filter("blue-d2.v2")
    assert [int(np.abs(v2.stage_modes(n)).max()) for n in (256, 1024, 10**6)] == [4, 7, 7]
    assert sp.default_K(1024, 2) == sp.default_K(1024, 2, K_low=0) == 7


def test_old_versions_keep_their_config_and_new_keys_are_recorded():
    v2, v3 = load_filter("blue-d2.v2"), load_filter("blue-d2")
    assert "global_K_low" not in v2.config() and "global_separation" not in v2.config()
    assert v3.config()["global_K_low"] == 14 and v3.config()["global_separation"] == 0.82
    assert np.array_equal(v3.weights, load_filter("blue-d2.v1").weights)


def test_separate_repairs_close_pairs_and_leaves_the_rest():
    x = e2e_apps.sample(4096, "blue-d2.v1", seed=5)
    x[7] = (x[8] + [1e-4, 0.0]) % 1.0  # a near-coincident pair
    radius = 0.82 / 64
    y = sp.separate(x, radius)  # 6 passes; a hard case converges geometrically (measured 0.76, 0.92, 0.97, 0.98)
    assert analysis.spatial.nearest_neighbour_distances(y[None])[0].min() >= 0.98 * radius
    many = sp.separate(x, radius, passes=20)
    assert analysis.spatial.nearest_neighbour_distances(many[None])[0].min() >= 0.999 * radius
    moved = np.flatnonzero(np.abs(y - x).max(1) > 0)
    assert 2 <= len(moved) <= 40 and {7, 8} <= set(moved.tolist())
    modes = sp.low_modes(2, 14)
    assert np.abs(sp.measure(y, modes) - sp.measure(x, modes)).max() < 2.0  # |S_k| ≈ √N = 64 for white
    assert np.array_equal(sp.separate(x, radius), y)


def test_v3_meets_the_band_and_spacing_bars_at_1024():
    """Held-out seeds (the benchmark's bars: band 7 < |k| <= 14 <= 2e-3, ρ_min >= 0.73)."""
    sets = np.stack([e2e_apps.sample(1024, "blue-d2.v3", seed=900 + s) for s in range(3)])
    k = sp.low_modes(2, 14)
    band = k[(k * k).sum(1) > 49]
    P = np.mean([np.abs(sp.measure(x, band)) ** 2 / 1024 for x in sets])
    rho_min, rho_avg = analysis.relative_radius(sets)
    assert P < 2e-4 and rho_min >= 0.75 and rho_avg >= 0.85


def _digest(threads):
    code = ("import hashlib, e2e_apps; x = e2e_apps.sample(20000, 'blue-d2.v3', seed=2); "
            "print(hashlib.sha256(x.tobytes()).hexdigest())")
    env = {"NUMBA_NUM_THREADS": str(threads), "OMP_NUM_THREADS": str(threads), "PATH": "/usr/bin:/bin"}
    import os

    env = {**os.environ, **env}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stderr[-2000:]
    return res.stdout.strip().splitlines()[-1]


def test_v3_does_not_depend_on_the_thread_count():
    """N = 20000: the NUFFT path (K = 35) and the repair; one and two threads, in fresh processes."""
    assert sp.use_nufft(load_filter("blue-d2.v3").stage_modes(20000))
    assert _digest(1) == _digest(2)
    x = e2e_apps.sample(20000, "blue-d2.v3", seed=2)
    assert hashlib.sha256(x.tobytes()).hexdigest() == _digest(1)
