"""Spatiotemporal masks: FAST's measure against hand-computable cases, the generator's invariants
(exact levels per slice, tiling in x, y and t, same seed same mask), the energy it optimises, the
exports and the command's refusals."""
import os

import numpy as np
import pytest

from e2e_apps.cli import mask as mask_cli
from e2e_apps.errors import InputError
from e2e_apps.halftoning import dither_mask
from e2e_apps.halftoning.export import export_stack, stack_outputs
from e2e_apps.halftoning.spacetime import (_circ_sweeps, _moves, _neighbours, base_energy, circular_table, golden_start,
                                           golden_step, parse_temporal, spacetime_mask, spatial_window,
                                           temporal_weights)
from e2e_apps.halftoning.stmetrics import measure_kernel, temporal_error, vector_error
from e2e_apps.halftoning.vac import void_and_cluster
from e2e_apps.halftoning.vectors import VECTOR_KINDS, pair_energy, to_measure, vector_mask

from clitools import assert_clean_failure, listing, run


def exact_slices(m):
    n = m[0].size
    return all(np.array_equal(np.sort(s.ravel()), (np.arange(n) + 0.5) / n) for s in m)


# ---------------------------------------------------------------------------------------------
# the measure
# ---------------------------------------------------------------------------------------------
def test_measure_of_a_two_pixel_torus_by_hand():
    """A 1×2 torus with values (1/4, 3/4), box:1 (no blur), one frame: at t in (1/4, 3/4] one pixel
    is on (variance 1/4), else none or both (0); the strata inside that band hold half the levels."""
    e = temporal_error(np.array([[0.25, 0.75]]), blur="box:1", strata=4, seed=0)
    assert e.shape == (1,) and e[0] == pytest.approx(np.sqrt(0.5 * 0.25))


def test_measure_moving_average_by_hand():
    """Two frames of a 1×2 torus, box:1, 2 strata: the history ``r_1 = α f_1 + (1 − α) f_0`` with the
    same draws of ``u``, summed directly."""
    m = np.array([[[0.1, 0.6]], [[0.6, 0.1]]])
    alpha, strata = 0.3, 2
    u = np.random.default_rng(5).random((2, strata))
    var = np.zeros(2)
    for s in range(strata):
        f0 = (m[0, 0] < (s + u[0, s]) / strata).astype(float)
        f1 = (m[1, 0] < (s + u[1, s]) / strata).astype(float)
        var += [np.var(f0), np.var(alpha * f1 + (1 - alpha) * f0)]
    assert np.allclose(temporal_error(m, blur="box:1", alpha=alpha, strata=strata, seed=5), np.sqrt(var / strata))


def test_measure_follows_white_noise_theory():
    """White noise: the variance of a blurred Bernoulli(t) field is t(1 − t) Σ g², averaged over t: Σ g² / 6."""
    w = np.random.default_rng(0).random((1, 128, 128))
    g = measure_kernel("gaussian:1.3435")
    assert temporal_error(w)[0] == pytest.approx(np.sqrt((g ** 2).sum() / 6), rel=0.03)


def test_measure_kernel_follows_scipy_truncation():
    assert measure_kernel("gaussian:1.3435").shape == (11, 11)  # int(4 * 1.3435 + 0.5) = 5
    assert measure_kernel("box:3").shape == (3, 3)


def test_vector_measure_of_constant_values_is_zero():
    """All pixels equal: every half-plane takes all or none, no variance."""
    v = np.full((8, 8, 2), 0.3)
    assert vector_error(v, "vec2", blur="box:3", strata=8) == pytest.approx(0.0, abs=1e-12)


# ---------------------------------------------------------------------------------------------
# temporal specs and the energy
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("spec", ["ema:0", "ema:1.5", "ema:x", "box:0", "box:2.5", "gaussian:0", "gauss:1",
                                  "", "ema", "none:1", 3])
def test_bad_temporal_specs(spec):
    with pytest.raises(InputError, match="temporal"):
        parse_temporal(spec)


def test_temporal_weights_are_periodic_autocorrelations():
    d, c = temporal_weights("ema:0.5", 4)
    assert d.tolist() == [-2, -1, 0, 1]
    # sum over the periodic images of 0.5^|d + 4n|, normalised at d = 0
    ref = np.array([sum(0.5 ** abs(x + 4 * n) for n in range(-20, 21)) for x in d])
    assert np.allclose(c, ref / ref[2])
    assert np.allclose(temporal_weights("box:2", 4)[1], [0.0, 0.5, 1.0, 0.5])
    assert np.allclose(temporal_weights("none", 5)[1], [0, 0, 1, 0, 0])


def test_greedy_sweeps_only_raise_the_energy():
    """Each greedy sweep keeps swaps and E_b (recomputed in numpy) never falls: the kernel's
    incremental change has the energy's sign; the ranks stay a permutation."""
    n = 80
    r = np.random.default_rng(1).permutation(n).reshape(8, 10)
    oy, ox, a = spatial_window("gaussian:1.3435", r.shape)
    table = circular_table(n, 8, "ema:0.2")
    nb, mv = _neighbours(r.shape, oy, ox), _neighbours(r.shape, *_moves(2))
    energies, kept = [base_energy(r, oy, ox, a, table, 0.01)], 0
    for sweep in range(4):
        kept += _circ_sweeps(r.ravel(), nb, a, table, 0.01, mv, 1, sweep, 0.0)
        energies.append(base_energy(r, oy, ox, a, table, 0.01))
    assert kept > 0 and np.all(np.diff(energies) >= -1e-9) and energies[-1] > energies[0]
    assert np.array_equal(np.sort(r.ravel()), np.arange(n))


def test_circular_table_by_hand():
    """K(δ) = Σ_d c(d) D(δ/N + shift_d/N): with one frame only D itself."""
    assert np.allclose(circular_table(4, 1, "none"), [0, 3 / 16, 1 / 4, 3 / 16])


def test_golden_start_is_a_periodic_rotation():
    base = void_and_cluster(8, seed=0)
    m = golden_start(base, 8)
    assert golden_step(8) == 5 and exact_slices(m) and np.array_equal(m[0], base)
    n = base.size
    step = np.rint((m[1] - m[0]) * n) % n
    assert len(np.unique(step)) == 1  # one rotation for every pixel


# ---------------------------------------------------------------------------------------------
# the generator
# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small():
    return spacetime_mask((16, 24), 8, temporal="ema:0.2", seed=3)


def test_slices_have_exact_levels_and_shape(small):
    assert small.shape == (8, 16, 24) and small.dtype == np.float64 and exact_slices(small)


def test_same_seed_same_mask(small):
    assert np.array_equal(small, spacetime_mask((16, 24), 8, temporal="ema:0.2", seed=3))
    assert not np.array_equal(small, spacetime_mask((16, 24), 8, temporal="ema:0.2", seed=4))


def test_tiles_along_all_three_axes():
    """The mask is made on the torus in x, y and t: measured periodically (slices on the torus,
    three periods in time), it is better than a crop of a larger mask made the same way (re-ranked
    per slice), whose edges are seams."""
    m = spacetime_mask(16, 8, temporal="ema:0.2", seed=3)
    big = spacetime_mask(32, 16, temporal="ema:0.2", seed=3)
    crop = big[:8, :16, :16]
    crop = (np.argsort(np.argsort(crop.reshape(8, -1), axis=1), axis=1).reshape(crop.shape) + 0.5) / 256
    assert exact_slices(crop)
    space = [float(np.mean([temporal_error(x[k], seed=k)[0] for k in range(8)])) for x in (m, crop)]
    time = [temporal_error(np.concatenate([x] * 3), alpha=0.2, seed=1)[-8:].mean() for x in (m, crop)]
    assert space[0] < space[1] and time[0] < 0.8 * time[1]


def test_every_pixel_visits_every_stratum_once_per_period(small):
    t = small.shape[0]
    strata = np.floor(small * t).astype(int)
    assert all(np.array_equal(np.sort(strata[:, y, x]), np.arange(t)) for y in range(16) for x in range(24))


def test_blue_in_time_beats_independent_and_static():
    m = spacetime_mask(32, 16, temporal="ema:0.2", seed=0)
    indep = spacetime_mask(32, 16, temporal="none", seed=0)
    static = np.repeat(void_and_cluster(32, seed=0)[None], 16, 0)
    e, ei, es = (temporal_error(x, alpha=0.2, seed=2)[-1] for x in (m, indep, static))
    assert e < 0.95 * ei and e < 0.5 * es  # (at 128x128x64, EMA 0.1: 0.80 x independent; docs/stmask.md)


def test_temporal_none_slices_are_2d_masks():
    m = spacetime_mask(32, 3, temporal="none", seed=0)
    assert exact_slices(m) and not np.array_equal(m[0], m[1])
    vac = temporal_error(void_and_cluster(32, seed=0))[0]
    assert all(temporal_error(s)[0] < 1.1 * vac for s in m)


def test_dither_mask_api():
    m = dither_mask((8, 12), frames=4, temporal="box:2", seed=1)
    assert m.shape == (4, 8, 12) and exact_slices(m)
    with pytest.raises(InputError, match="frames"):
        dither_mask(8, temporal="ema:0.1")
    with pytest.raises(InputError, match="values"):
        dither_mask(8, frames=2, values="sphere")
    with pytest.raises(InputError, match="frames"):
        dither_mask(8, frames=0)


# ---------------------------------------------------------------------------------------------
# outputs and the command
# ---------------------------------------------------------------------------------------------
def test_exports(tmp_path, small):
    import OpenImageIO as oiio

    export_stack(small, tmp_path / "m.npy")
    assert np.array_equal(np.load(tmp_path / "m.npy"), small.astype(np.float32))
    export_stack(small, tmp_path / "atlas.png")
    img = oiio.ImageInput.open(str(tmp_path / "atlas.png"))
    assert (img.spec().width, img.spec().height, img.spec().format) == (24, 128, oiio.UINT16)
    atlas = img.read_image(format="float")[..., 0]
    img.close()
    assert np.allclose(atlas.reshape(8, 16, 24), small, atol=1 / 65535)
    paths = export_stack(small, str(tmp_path / "slices") + "/")
    assert [os.path.basename(p) for p in paths] == [f"slices_{k:03d}.png" for k in range(8)]
    with pytest.raises(OSError, match="--force"):
        export_stack(small, tmp_path / "m.npy")
    assert stack_outputs("x.exr", 3) == ["x.exr"]


def test_cli_writes_and_refuses_to_replace(tmp_path, capsys):
    out = tmp_path / "st.npy"
    rc, _, err = run(mask_cli.main, ["16", "--frames", "4", "--temporal", "ema:0.3", "-o", out, "-q"], capsys)
    assert rc == 0 and err == "" and np.load(out).shape == (4, 16, 16)
    before = listing(tmp_path)
    rc, _, err = run(mask_cli.main, ["16", "--frames", "4", "-o", out, "-q"], capsys)
    assert_clean_failure(rc, err, tmp_path, before)
    rc, _, err = run(mask_cli.main, ["16", "--frames", "4", "-o", out, "-q", "--force"], capsys)
    assert rc == 0


@pytest.mark.parametrize("argv", [
    "16 --frames 4 --temporal ema:2 -o new.npy", "16 --frames 4 --temporal wobble -o new.npy",
    "16 --frames 0 -o new.npy", "16 --frames x -o new.npy", "16 --frames 4 --values sphere -o new.npy",
    "16 --frames 4 --blur gaussian:99 -o new.npy", "16 --frames 4 -o new.tif", "0 --frames 4 -o new.npy",
    "16 --frames 4 --mask bayer -o new.npy", "16 --frames 4 --values wobble -o new.npy",
    "16 --temporal ema:0.1 -o new.npy", "16 --frames 4 --sigma 2 -o new.npy",
])
def test_cli_bad_specs_one_line_exit_2(tmp_path, capsys, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    before = listing(tmp_path)
    rc, _, err = run(mask_cli.main, argv.split() + ["-q"], capsys)
    assert_clean_failure(rc, err, tmp_path, before)


# ---------------------------------------------------------------------------------------------
# vector kinds
# ---------------------------------------------------------------------------------------------
def _levels(n):
    return (np.arange(n) + 0.5) / n


@pytest.mark.parametrize("kind", VECTOR_KINDS)
def test_vector_kinds_keep_exact_marginals(kind):
    v = vector_mask((12, 16), kind, blur="box:3", seed=1, sweeps=20)
    n = 12 * 16
    assert v.shape == (12, 16, 2 if kind in ("vec2", "circle") else 3) and np.all(np.abs(v) <= 1)
    flat = v.reshape(n, -1)
    if kind == "vec2":
        for c in range(2):
            assert np.allclose(np.sort((flat[:, c] + 1) / 2), _levels(n), atol=1e-12)
        return
    assert np.allclose(np.linalg.norm(flat, axis=1), 1, atol=1e-12)
    angle = (np.arctan2(flat[:, 1], flat[:, 0]) / (2 * np.pi)) % 1
    if kind == "circle":
        assert np.allclose(np.sort(angle), _levels(n), atol=1e-9)
        return
    u = (1 - flat[:, 2]) / 2 if kind == "sphere" else 1 - flat[:, 2] ** 2
    assert np.allclose(np.sort(u), _levels(n), atol=1e-9) and np.allclose(np.sort(angle), _levels(n), atol=1e-9)


def test_vector_annealing_raises_the_closed_form_and_lowers_the_measure():
    """Swaps raise Σ A |v_i − v_j| (vec2), and FAST's measure (its expectation falls as that rises)
    agrees: the annealed mask beats its start, the independent blur-matched masks."""
    naive = vector_mask(32, "vec2", blur="box:3", seed=0, sweeps=0)
    ours = vector_mask(32, "vec2", blur="box:3", seed=0, sweeps=150)
    assert pair_energy(ours, "vec2", "box:3") > pair_energy(naive, "vec2", "box:3")
    e = [vector_error(to_measure(m, "vec2"), "vec2", blur="box:3", strata=512, seed=3) for m in (naive, ours)]
    assert e[1] < 0.97 * e[0]
    assert np.array_equal(ours, vector_mask(32, "vec2", blur="box:3", seed=0, sweeps=150))


def test_vector_stacks_and_the_command(tmp_path, capsys):
    m = dither_mask(8, frames=2, temporal="none", values="circle", seed=0)
    assert m.shape == (2, 8, 8, 2)
    export_stack(m, tmp_path / "c.png")
    import OpenImageIO as oiio

    img = oiio.ImageInput.open(str(tmp_path / "c.png"))
    rgb = img.read_image(format="float")
    img.close()
    assert rgb.shape == (16, 8, 3) and np.allclose(rgb[..., :2], (m.reshape(16, 8, 2) + 1) / 2, atol=1 / 65535)
    assert np.all(rgb[..., 2] == 0)
    out = tmp_path / "s.npy"
    rc, _, err = run(mask_cli.main, ["8", "--frames", "2", "--temporal", "none", "--values", "sphere", "-o", out,
                                     "-q"], capsys)
    assert rc == 0 and err == "" and np.load(out).shape == (2, 8, 8, 3)
