"""``e2e-halftone`` and ``e2e-mask``: outputs, naming, overwrite policy and every bad input."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from clitools import assert_clean_failure, bad_image, listing, run, sha

from e2e_apps.cli.halftone import main
from e2e_apps.cli.mask import main as mask_main
from e2e_apps.halftoning import halftone, learned, masks
from e2e_apps.io.colour import srgb_to_linear
from e2e_apps.io.images import read_image, write_image

ROOT = Path(__file__).resolve().parents[1]
VAC = ["--mask", "void-and-cluster", "--mask-size", "32"]  # the learned mask may be pending: be explicit




# ---------------------------------------------------------------------------------------------
# e2e-halftone: outputs
# ---------------------------------------------------------------------------------------------
def test_default_output_name_and_content(grey, capsys):
    rc, out, err = run(main, [grey, *VAC], capsys)
    assert rc == 0 and err == ""
    dst = grey.with_name("grey_halftone.png")
    assert f"-> {dst}" in out
    img, info = read_image(dst, linear=False)
    src, _ = read_image(grey)  # linear light
    assert img.shape == (48, 64) and set(np.unique(img)) <= {0.0, 1.0} and info.format == "uint8"
    assert abs(img.mean() - src.mean()) < 0.02  # light is preserved
    assert info.colorspace.lower().startswith("srgb")


def test_linear_and_no_linear(tmp_path, capsys):
    write_image(tmp_path / "half.png", np.full((64, 64), 0.5))
    assert run(main, [tmp_path / "half.png", "-o", tmp_path / "lin.png", *VAC, "-q"], capsys)[0] == 0
    assert run(main, [tmp_path / "half.png", "-o", tmp_path / "raw.png", "--no-linear", *VAC, "-q"], capsys)[0] == 0
    lin = read_image(tmp_path / "lin.png", linear=False)[0].mean()
    raw = read_image(tmp_path / "raw.png", linear=False)[0].mean()
    assert abs(lin - srgb_to_linear(0.5)) < 0.01 and abs(raw - 0.5) < 0.01


def test_levels_and_methods(grey, tmp_path, capsys):
    rc, _, _ = run(main, [grey, "-o", tmp_path / "k4.png", "--levels", 4, *VAC, "-q"], capsys)
    assert rc == 0
    raw = np.rint(read_image(tmp_path / "k4.png", linear=False)[0] * 255).astype(int)
    assert set(np.unique(raw)) <= {0, 85, 170, 255} and len(np.unique(raw)) >= 3
    rc, _, _ = run(main, [grey, "-o", tmp_path / "fs.png", "--method", "floyd-steinberg", "-q"], capsys)
    assert rc == 0 and set(np.unique(read_image(tmp_path / "fs.png", linear=False)[0])) <= {0.0, 1.0}
    for mask in ("bayer", "bayer4", "white"):
        rc, _, _ = run(main, [grey, "-o", tmp_path / f"{mask}.png", "--mask", mask, "-q"], capsys)
        assert rc == 0
    m = masks.void_and_cluster(16, seed=9)
    np.save(tmp_path / "mine.npy", m)
    rc, _, _ = run(main, [grey, "-o", tmp_path / "file.png", "--mask", tmp_path / "mine.npy", "-q"], capsys)
    assert rc == 0
    expected = halftone(read_image(grey, linear=False)[0], mask=m)
    assert np.array_equal(read_image(tmp_path / "file.png", linear=False)[0], expected)


def test_rgba_16bit_alpha_is_kept(tmp_path, capsys):
    rng = np.random.default_rng(0)
    rgba = rng.random((32, 40, 4)).astype(np.float32)
    write_image(tmp_path / "a.png", rgba, bits=16)
    rc, _, _ = run(main, [tmp_path / "a.png", *VAC, "-q"], capsys)
    assert rc == 0
    out, info = read_image(tmp_path / "a_halftone.png", linear=False)
    src, _ = read_image(tmp_path / "a.png", linear=False)
    assert out.shape == (32, 40, 4) and info.format == "uint16"
    assert np.array_equal(out[..., 3], src[..., 3])
    assert set(np.unique(out[..., :3])) <= {0.0, 1.0}


def test_exr_in_and_out(tmp_path, capsys):
    write_image(tmp_path / "lin.exr", np.full((32, 32, 3), 0.25, np.float32), bits="float")
    rc, out, _ = run(main, [tmp_path / "lin.exr", "-o", tmp_path / "o.exr", *VAC, "--levels", 3], capsys)
    assert rc == 0
    res, info = read_image(tmp_path / "o.exr")
    assert info.file_format == "openexr"
    assert abs(res.mean() - 0.25) < 0.01  # linear light in, linear light out
    # K = 3 codes 0, 1/2, 1 in sRGB; 0.25 lies between the linear values of the upper two
    assert np.allclose(np.unique(res), [srgb_to_linear(0.5), 1], atol=1e-3)


def test_batch_folder_and_output_dir(tmp_path, grey, capsys):
    write_image(tmp_path / "b.jpg", np.full((16, 16, 3), 0.3))
    write_image(tmp_path / "old_halftone.png", np.zeros((8, 8)))  # earlier output: skipped
    rc, out, _ = run(main, [tmp_path, "-o", tmp_path / "out", *VAC], capsys)
    assert rc == 0
    assert listing(tmp_path / "out") == ["b_halftone.png", "grey_halftone.png"]
    rc, _, _ = run(main, [grey, tmp_path / "b.jpg", "-o", tmp_path / "two/", *VAC, "-q"], capsys)
    assert rc == 0 and listing(tmp_path / "two") == ["b_halftone.png", "grey_halftone.png"]


def test_overwrite_policy(grey, tmp_path, capsys):
    dst = grey.with_name("grey_halftone.png")
    assert run(main, [grey, *VAC, "-q"], capsys)[0] == 0
    first = sha(dst)
    before = listing(tmp_path)
    rc, _, err = run(main, [grey, "--mask", "white", "--mask-size", 32], capsys)
    assert_clean_failure(rc, err, tmp_path, before, [(dst, first)])
    assert "--force" in err
    assert run(main, [grey, "--mask", "white", "--mask-size", 32, "--force", "-q"], capsys)[0] == 0
    assert sha(dst) != first


@pytest.mark.parametrize("force", [[], ["--force"]])
def test_output_equal_to_input_never_destroys_it(grey, tmp_path, capsys, force):
    digest, before = sha(grey), listing(tmp_path)
    rc, _, err = run(main, [grey, "-o", grey, *VAC, *force], capsys)
    assert_clean_failure(rc, err, tmp_path, before, [(grey, digest)])
    assert "input" in err


def test_batch_is_all_or_nothing(grey, tmp_path, capsys):
    data = (tmp_path / "grey.png").read_bytes()
    (tmp_path / "broken.png").write_bytes(data[: len(data) // 2])
    before = listing(tmp_path)
    rc, _, err = run(main, [grey, tmp_path / "broken.png", "-o", tmp_path / "out", *VAC], capsys)
    assert_clean_failure(rc, err, tmp_path, before, [(grey, sha(grey))])
    assert "broken.png" in err


def test_export_mask(grey, tmp_path, capsys):
    rc, out, _ = run(main, [grey, *VAC, "--export-mask", tmp_path / "thresholds.xml"], capsys)
    assert (rc == 0 and (tmp_path / "thresholds.xml").exists()
            and "vac32x32" in (tmp_path / "thresholds.xml").read_text())
    rc, _, _ = run(main, ["--export-mask", tmp_path / "m.png", "--mask", "white", "--mask-size", 16, "-q"], capsys)
    assert rc == 0 and read_image(tmp_path / "m.png", linear=False)[0].shape == (16, 16)
    rc, _, err = run(main, [grey, "--method", "floyd-steinberg", "--export-mask", tmp_path / "x.png"], capsys)
    assert rc == 2 and "ordered" in err


def test_default_mask_and_learned_mask(grey, capsys, monkeypatch):
    monkeypatch.setattr(masks, "_CACHE", {})
    rc, out, _ = run(main, [grey, "--mask-size", 16], capsys)
    assert rc == 0 and f"mask {masks.DEFAULT_MASK} 16x16" in out
    monkeypatch.setattr(learned, "learned_mask", lambda shape, seed: np.random.default_rng(seed).random(shape))
    rc, out, _ = run(main, [grey, "--mask-size", 16, "--mask", "learned", "--force"], capsys)
    assert rc == 0 and "mask learned 16x16" in out

    def pending(shape, seed):
        raise NotImplementedError("learned mask: pending")

    monkeypatch.setattr(masks, "_CACHE", {})
    monkeypatch.setattr(learned, "learned_mask", pending)
    before = listing(grey.parent)
    rc, _, err = run(main, [grey, "--mask", "learned", "--force"], capsys)
    assert_clean_failure(rc, err, grey.parent, before)
    assert "void-and-cluster" in err


# ---------------------------------------------------------------------------------------------
# e2e-halftone: bad input
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["missing", "empty", "text", "truncated", "folder", "zero", "bomb", "nan", "inf"])
def test_bad_inputs(tmp_path, grey, capsys, kind):
    bad = bad_image(tmp_path, kind, grey)
    digest = sha(bad) if bad.is_file() else None
    before = listing(tmp_path)
    rc, _, err = run(main, [bad, *VAC], capsys)
    assert_clean_failure(rc, err, tmp_path, before, [(bad, digest)] if digest else [])


def test_pixel_limit_and_override(grey, tmp_path, capsys):
    before = listing(tmp_path)
    rc, _, err = run(main, [grey, *VAC, "--max-pixels", 1000], capsys)
    assert_clean_failure(rc, err, tmp_path, before)
    assert "pixel limit" in err and "--max-pixels" in err
    assert run(main, [grey, *VAC, "--max-pixels", 0, "-q"], capsys)[0] == 0
    assert run(main, [grey, *VAC, "--max-pixels", 64 * 48, "-q", "--force"], capsys)[0] == 0


@pytest.mark.parametrize("argv,needle", [
    (["--levels", "1"], "--levels"), (["--mask-size", "0"], "--mask-size"), (["--mask", "pink"], "unknown mask"),
    (["--method", "floyd-steinberg", "--mask", "bayer"], "--mask"), (["--seed", "-1"], "--seed"),
    (["--levels", "x"], "levels"), (["-o", "out.gif"], ".gif")])
def test_bad_options(grey, tmp_path, capsys, argv, needle):
    before = listing(tmp_path)
    rc, _, err = run(main, [grey, *argv], capsys)
    assert_clean_failure(rc, err, tmp_path, before)
    assert needle in err


def test_unwritable_or_missing_output_folder(grey, tmp_path, capsys):
    before = listing(tmp_path)
    (tmp_path / "cut.png").write_bytes(grey.read_bytes()[:100])
    rc, _, err = run(main, [grey, tmp_path / "cut.png", *VAC, "-o", tmp_path / "no" / "such"], capsys)
    assert_clean_failure(rc, err, tmp_path, sorted(before + ["cut.png"]))  # the folders made for it are gone
    (tmp_path / "cut.png").unlink()
    assert run(main, [grey, *VAC, "-q", "-o", tmp_path / "no" / "such" / "out.png"], capsys)[0] == 0
    assert (tmp_path / "no" / "such" / "out.png").is_file()  # missing folders are made
    before = listing(tmp_path)
    rc, _, err = run(main, [grey, *VAC, "-o", grey / "out.png"], capsys)  # parent is a file
    assert_clean_failure(rc, err, tmp_path, before)
    if os.path.isdir("/sys"):
        rc, _, err = run(main, [grey, *VAC, "-o", "/sys/e2e_out.png"], capsys)
        assert_clean_failure(rc, err, tmp_path, before)


def test_process_level_errors_are_one_line(tmp_path, grey):
    """Through a real process: C libraries must not add lines to stderr, and no traceback."""
    data = grey.read_bytes()
    (tmp_path / "cut.png").write_bytes(data[: len(data) // 2])
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    res = subprocess.run([sys.executable, "-m", "e2e_apps.cli.halftone", str(tmp_path / "cut.png"), *VAC],
                         capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1 and res.stderr.startswith("e2e-halftone: error:")
    assert not (tmp_path / "cut_halftone.png").exists()


# ---------------------------------------------------------------------------------------------
# e2e-mask
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("ext", [".png", ".exr", ".npy", ".xml", ".tif"])
def test_mask_command_formats(tmp_path, capsys, ext):
    dst = tmp_path / f"mask{ext}"
    rc, out, _ = run(mask_main, [32, 16, "-o", dst, "--mask", "void-and-cluster", "--seed", 2], capsys)
    assert rc == 0 and dst.exists() and "32x16" in out
    if ext != ".xml":
        m = masks.load_mask_file(dst)
        assert m.shape == (16, 32)
        assert np.array_equal(m, masks.void_and_cluster((16, 32), seed=2))
    else:
        assert 'width="32" height="16" divisor="1024"' in dst.read_text()


def test_mask_command_methods_and_errors(tmp_path, capsys, monkeypatch):
    for method in ("bayer", "bayer16", "white"):
        assert run(mask_main, [16, "-o", tmp_path / f"{method}.npy", "--mask", method, "-q"], capsys)[0] == 0
    assert np.array_equal(np.load(tmp_path / "bayer16.npy"), masks.bayer(16, order=16).astype(np.float32))
    before = listing(tmp_path)
    for argv, needle in (([16, "-o", tmp_path / "bayer.npy", "--mask", "bayer"], "--force"),
                         ([16, "-o", tmp_path / "m.gif"], ".gif"),
                         ([0, "-o", tmp_path / "m.png", "--mask", "white"], "WIDTH"),
                         ([16, "-o", tmp_path / "m.png", "--mask", "pink"], "--mask"),
                         ([16, "-o", tmp_path / "m.png", "--mask", "white", "--sigma", 2], "--sigma"),
                         ([16, "-o", tmp_path / "bayer.npy" / "m.png", "--mask", "white"], "is a file")):
        rc, _, err = run(mask_main, argv, capsys)
        assert_clean_failure(rc, err, tmp_path, before)
        assert needle in err and err.startswith("e2e-mask:")
    monkeypatch.setattr(masks, "_CACHE", {})
    monkeypatch.setattr(learned, "learned_mask", lambda shape, seed: np.random.default_rng(seed).random(shape))
    assert run(mask_main, [16, "-o", tmp_path / "learned.png", "-q"], capsys)[0] == 0
