"""Task-discrepancy families: definitions against closed forms, exact references, the loss, bad input."""
import math
from pathlib import Path

import numpy as np
import pytest
import torch

import e2e_apps
from e2e_apps import names
from e2e_apps.core.apply import apply_filter
from e2e_apps.cli import train as train_cli
from e2e_apps.core.points import initial_points
from e2e_apps.training.program import parse
from e2e_apps.errors import ImageError, InputError, ProgramError
from e2e_apps.training.tasks import family
from e2e_apps.training.tasks.envmap import (EnvmapFamily, _pixel_directions, envmap_luminance, equirect_coords,
                                   hemisphere_directions, procedural_sky, read_envmap)
from e2e_apps.training.tasks.font import EDGE, GlyphFamily, find_font, glyph_raster

ASSETS = Path(__file__).resolve().parents[1] / "assets" / "envmaps"


def clamped_cosine_map(height=64):
    """L(ω) = max(0, ω_z) at the pixel centres: a sky that is brightest at the zenith, black ground."""
    return np.maximum(0.0, _pixel_directions(height)[..., 2])


# ----------------------------------------------------------------------------- environment maps

def test_malley_directions_are_cosine_distributed_on_the_hemisphere():
    u = torch.as_tensor(np.random.default_rng(0).random((1, 100_000, 2)))
    n = torch.nn.functional.normalize(torch.tensor([[0.3, -0.5, -0.8]], dtype=torch.float64), dim=-1)
    w = hemisphere_directions(u, n)
    cos = (w * n[:, None]).sum(-1)
    assert (w.norm(dim=-1) - 1).abs().max() < 1e-12 and cos.min() >= 0
    assert abs(cos.mean().item() - 2 / 3) < 0.005  # E[cos θ] = 2/3 under the cosine density
    assert abs((cos**2).mean().item() - 1 / 2) < 0.005  # E[cos² θ] = 1/2


def test_equirect_row_zero_is_up_and_pixel_centres_round_trip():
    d = torch.as_tensor(_pixel_directions(8))
    uv = equirect_coords(d)
    cols, rows = np.meshgrid((np.arange(16) + 0.5) / 16, (np.arange(8) + 0.5) / 8)
    assert np.allclose(uv[..., 0].numpy(), cols) and np.allclose(uv[..., 1].numpy(), rows)
    assert d[0, :, 2].min() > 0.9  # row 0 looks up


def test_constant_map_has_zero_error_and_irradiance_pi():
    fam = EnvmapFamily([np.ones((32, 64))], quadrature=32)
    err, batch = fam.errors(initial_points(16, 2, "random", seed=0, batch=3), integrands=8, seed=1)
    assert torch.allclose(batch.reference, torch.full((8,), math.pi, dtype=torch.float64), atol=1e-5)
    assert err.abs().max() < 1e-5 and batch.variance.max() < 1e-8


def test_irradiance_of_a_clamped_cosine_sky_matches_the_closed_form():
    """E(n) = ∫ max(0, ω_z) max(0, n·ω) dω = (2/3)((π − γ) cos γ + sin γ), γ = angle(n, up)."""
    fam = EnvmapFamily([clamped_cosine_map()], quadrature=256)
    gammas = np.array([0.0, math.pi / 3, math.pi / 2, 2.5, math.pi])
    normals = torch.as_tensor(np.stack([np.sin(gammas), 0 * gammas, np.cos(gammas)], 1))
    ref, _ = fam.moments(np.zeros(len(gammas), dtype=int), normals)
    exact = 2 / 3 * ((math.pi - gammas) * np.cos(gammas) + np.sin(gammas))
    assert np.allclose(ref.numpy(), exact, atol=0.01)


def test_estimates_are_unbiased_and_white_noise_scores_one():
    fam = EnvmapFamily([procedural_sky(64, seed=5)], quadrature=128)
    x = initial_points(64, 2, "random", seed=3, batch=64)
    err, batch = fam.errors(x, integrands=24, seed=2)
    white = batch.variance[:, None] / 64
    z = err.mean(1) / torch.sqrt(white[:, 0] / 64)  # per-integrand mean error in standard errors
    assert z.abs().max() < 4.5
    loss = fam.loss(torch.as_tensor(x), seed=2, integrands=24)
    assert 0.8 < loss.item() < 1.25


def test_task_loss_is_differentiable_and_deterministic():
    fam = EnvmapFamily([procedural_sky(64, seed=1)], quadrature=64)
    x = torch.as_tensor(initial_points(32, 2, "random", seed=0, batch=2), dtype=torch.float64).requires_grad_()
    loss = fam.loss(x, seed=7, integrands=4)
    loss.backward()
    assert torch.isfinite(x.grad).all() and x.grad.abs().sum() > 0
    assert fam.loss(x, seed=7, integrands=4).item() == loss.item()
    u = torch.as_tensor(np.random.default_rng(1).random((2, 5, 2)) * 0.8 + 0.1).requires_grad_()
    which, normals = np.array([0, 0]), torch.nn.functional.normalize(torch.randn(2, 3, dtype=torch.float64), dim=-1)
    assert torch.autograd.gradcheck(lambda v: fam.integrand(which, normals, v), (u,), eps=1e-7, atol=1e-4)


def test_fireflies_are_clamped_at_the_99_9th_luminance_percentile():
    image = np.ones((100, 200, 3), dtype=np.float32)
    image[:5, :20] = 1e6  # 100 hot pixels: 0.5 % of the map
    image[50, 50] = [0.0, 1.0, 0.0]
    lum = envmap_luminance(image)
    assert lum.max() == pytest.approx(1e6)  # the top 0.1 % is inside the hot region: its level stays
    image[:5, :20] = 1.0
    image[0, :10] = 1e6  # 10 hot pixels: 0.05 % of the map
    lum = envmap_luminance(image)
    assert lum.max() <= np.percentile(envmap_luminance(image, percentile=100), 99.9) + 1e-9
    assert lum.max() < 10 and lum[50, 50] == pytest.approx(0.7152)


@pytest.mark.parametrize("image, needle", [
    (np.full((8, 16), np.nan), "NaN or Inf"),
    (np.full((8, 16, 3), np.inf), "NaN or Inf"),
    (np.ones((8, 12)), "twice as wide"),
    (np.ones((16, 8, 3)), "twice as wide"),
    (-np.ones((8, 16)), ">= 0"),
    (np.ones((8, 16, 5)), "C in 1..4"),
])
def test_bad_maps_are_refused(image, needle):
    with pytest.raises(InputError, match=needle):
        envmap_luminance(image)


def test_an_exr_with_nan_or_the_wrong_shape_is_refused(tmp_path):
    import OpenImageIO as oiio

    def write(name, array):
        out = oiio.ImageOutput.create("openexr")
        spec = oiio.ImageSpec(array.shape[1], array.shape[0], 3, oiio.FLOAT)
        assert out.open(str(tmp_path / name), spec) and out.write_image(array.astype(np.float32))
        out.close()
        return tmp_path / name

    def write_hdr(name, array):
        out = oiio.ImageOutput.create("hdr")
        assert out.open(str(tmp_path / name), oiio.ImageSpec(array.shape[1], array.shape[0], 3, oiio.FLOAT))
        assert out.write_image(array.astype(np.float32))
        out.close()
        return tmp_path / name

    sky = procedural_sky(32, seed=0)
    assert np.allclose(read_envmap(write_hdr("sky.hdr", sky)), envmap_luminance(sky),
                       rtol=0.02)  # RGBE: 8-bit mantissas
    bad = np.ones((8, 16, 3))
    bad[2, 3, 1] = np.nan
    with pytest.raises(InputError, match="NaN"):
        read_envmap(write("nan.exr", bad))
    with pytest.raises(InputError, match="twice as wide"):
        read_envmap(write("square.exr", np.ones((8, 8, 3))))
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ImageError, match="no .exr or .hdr"):
        EnvmapFamily.from_path(empty)


def test_bundled_envmaps_are_the_procedural_skies():
    files = sorted(ASSETS.glob("sky-*.exr"))
    assert [f.name for f in files] == [f"sky-{s}.exr" for s in range(4)]
    for seed, f in enumerate(files):
        lum = read_envmap(f)
        assert lum.shape == (128, 256)
        assert np.allclose(lum, envmap_luminance(procedural_sky(256, seed)), rtol=2e-3, atol=2e-3)  # half floats
    fam = family(f"envmap:{ASSETS}")
    assert len(fam.maps) == 4


# ----------------------------------------------------------------------------- glyphs

def test_glyph_raster_covers_the_outline_area():
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextPath
    from matplotlib.transforms import Affine2D

    path = find_font("DejaVu Sans")
    for char in "oB%":
        tiles = glyph_raster(char, path, 20.0, (0.3, 0.7), texels=16)
        outline = TextPath((0, 0), char, size=20.0, prop=FontProperties(fname=path))
        polygons = outline.to_polygons(Affine2D().scale(64))  # fine enough chords for the curves
        area = abs(sum(0.5 * np.sum(p[:-1, 0] * p[1:, 1] - p[1:, 0] * p[:-1, 1]) for p in polygons)) / 64**2
        assert tiles.mean((2, 3)).sum() == pytest.approx(area, rel=0.005)  # shoelace area, in pixels


def test_glyph_references_are_exact_for_the_interpolant():
    fam = GlyphFamily(texels=16)
    batch = fam.draw(12, np.random.default_rng(0))
    assert ((batch.reference > EDGE) & (batch.reference < 1 - EDGE)).all()
    g = (torch.arange(512, dtype=torch.float64) + 0.5) / 512
    grid = torch.stack(torch.meshgrid(g, g, indexing="xy"), -1).reshape(1, -1, 2).expand(12, -1, -1)
    values = batch.fetch(grid)
    assert torch.allclose(values.mean(-1), batch.reference, atol=1e-12)
    assert torch.allclose(values.var(-1, unbiased=False), batch.variance, atol=1e-4)


def test_glyph_white_noise_scores_one_and_jitter_beats_it():
    fam = GlyphFamily()
    white = fam.loss(torch.as_tensor(initial_points(16, 2, "random", seed=0, batch=32)), seed=4, integrands=96)
    jitter = fam.loss(torch.as_tensor(initial_points(16, 2, "jitter", seed=0, batch=32)), seed=4, integrands=96)
    assert 0.8 < white.item() < 1.25 and jitter.item() < 0.75 * white.item()


def test_missing_fonts_are_refused():
    with pytest.raises(InputError, match="not found; bundled: DejaVu Sans"):
        GlyphFamily("No Such Font Family")
    with pytest.raises(InputError, match="does not exist"):
        find_font("/nonexistent/font.ttf")
    with pytest.raises(InputError, match="has no glyphs for '中'"):
        GlyphFamily(chars="a中")
    with pytest.raises(InputError, match="sizes must be"):
        GlyphFamily(sizes=(30, 10))


# ----------------------------------------------------------------------------- program, CLI, shipped filters

def test_task_loss_in_a_sample_program():
    program = parse("task(s, family='font', integrands=8) + 0.5*task(s, family='font:DejaVu Serif', integrands=8)")
    x = torch.as_tensor(initial_points(16, 2, "random", seed=0, batch=2))
    assert torch.isfinite(program(x)) and program.calls == 2


@pytest.mark.parametrize("text, needle", [
    ("task(s)", "needs family="),
    ("task(s, family='bogus:x')", "unknown task family 'bogus' in 'bogus:x'; known: envmap, font"),
    ("task(s, family='font', integrands=0)", "whole number >= 1"),
    ("task(s, family='font', samples=3)", "takes keywords"),
])
def test_bad_task_programs(text, needle):
    with pytest.raises(ProgramError, match=needle):
        parse(text)


@pytest.mark.parametrize("argv, needle", [
    (["--task", "bogus"], "unknown task family 'bogus'"),
    (["--task", "envmap"], "needs a file or folder"),
    (["--task", "envmap:/nonexistent/sky.exr"], "no such environment map"),
    (["--task", "font:Comic Nonexistent"], "not found"),
    (["bn(s)", "--task", "font"], "not both"),
    ([], "or --task"),
])
def test_train_cli_bad_task_is_one_line_exit_2(tmp_path, capsys, argv, needle):
    out = tmp_path / "f.npz"
    with pytest.raises(SystemExit) as exc:
        train_cli.main([*argv, "-n", "16", "--steps", "1", "-o", str(out), "-q"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_train_cli_trains_for_a_task(tmp_path):
    out = tmp_path / "glyphs.npz"
    train_cli.main(["--task", "font", "-n", "16", "--steps", "2", "--iterations", "2", "--kernel", "radial",
                    "--batch", "2", "-o", str(out), "-q"])
    assert e2e_apps.sample(16, filter=str(out)).shape == (16, 2)
    tuned = tmp_path / "tuned.npz"  # --start: the architecture comes from the start filter
    train_cli.main(["--task", "font", "-n", "16", "--steps", "1", "--batch", "2", "--start", "blue-d2",
                    "-o", str(tuned), "-q"])
    assert e2e_apps.load_filter(str(tuned)).config() == e2e_apps.load_filter("blue-d2").config()


@pytest.mark.parametrize("fid, n", [("task-envmap-d2", 64), ("task-font-d2", 16)])
def test_shipped_task_filters(fid, n):
    entry = next(e for e in names.manifest()["filters"] if e["id"] == f"{fid}.v1")
    assert "task(s, family=" in str(entry["program"]) and entry["training"]["seconds"] > 0
    pts = e2e_apps.sample(n, fid, seed=3)
    assert pts.shape == (n, 2) and np.all((pts >= 0) & (pts < 1))
    assert np.array_equal(pts, e2e_apps.sample(n, fid, seed=3))


@pytest.mark.parametrize("fid, n, family_of", [
    ("task-font-d2", 16, lambda: GlyphFamily("DejaVu Serif", "0123456789", (28.0, 40.0))),
    ("task-envmap-d2", 64, lambda: EnvmapFamily([procedural_sky(128, seed=300)], quadrature=96)),
])
def test_task_filters_beat_jitter_on_held_out_integrands(fid, n, family_of):
    """Measured: MSE/white ≈ 0.16 (font) and 0.25 (envmap) against jittered's ≈ 0.41 and 0.45."""
    filt, fam = e2e_apps.load_filter(fid), family_of()
    ours = fam.loss(torch.as_tensor(apply_filter(filt, initial_points(n, 2, filt.init, seed=50, batch=16))),
                    seed=9, integrands=64)
    jitter = fam.loss(torch.as_tensor(initial_points(n, 2, "jitter", seed=50, batch=16)), seed=9, integrands=64)
    assert ours.item() < 0.75 * jitter.item() and jitter.item() < 0.7
