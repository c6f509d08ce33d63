"""``e2e-stipple``: output types, options, overwrite policy and every bad input."""
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from clitools import assert_clean_failure, bad_image, listing, run, sha

from e2e_apps.cli.stipple import main
from e2e_apps.io.colour import srgb_to_linear
from e2e_apps.io.images import read_image, write_image
from e2e_apps.stippling import path_length

ROOT = Path(__file__).resolve().parents[1]
N = ["-n", "300"]


def circles(path):
    root = ET.parse(path).getroot()
    got = [(float(c.get("cx")), float(c.get("cy")), float(c.get("r"))) for c in root.iter() if c.tag.endswith("circle")]
    return np.array(got).reshape(-1, 3)


def test_default_svg_and_determinism(grey, capsys):
    rc, out, err = run(main, [grey, *N], capsys)
    dst = grey.with_name("grey_stipple.svg")
    assert rc == 0 and err == "" and f"-> {dst}" in out
    dots = circles(dst)
    assert dots.shape == (300, 3)
    assert np.all((dots[:, 0] >= 0) & (dots[:, 0] <= 64) & (dots[:, 1] >= 0) & (dots[:, 1] <= 48))
    first = sha(dst)
    assert run(main, [grey, *N, "--force", "-q"], capsys)[0] == 0 and sha(dst) == first
    assert run(main, [grey, *N, "--force", "-q", "--seed", "1"], capsys)[0] == 0 and sha(dst) != first


def test_pdf_png_points_and_preview(grey, tmp_path, capsys):
    rc, _, _ = run(main, [grey, *N, "-o", tmp_path / "s.pdf", "--points", tmp_path / "p.npy", "--preview",
                          tmp_path / "s_preview.png", "-q"], capsys)
    assert rc == 0
    assert (tmp_path / "s.pdf").read_bytes().startswith(b"%PDF") and (tmp_path / "s_preview.png").exists()
    pts = np.load(tmp_path / "p.npy")
    assert pts.shape == (300, 2) and np.all((pts >= 0) & (pts < [64, 48]))
    rc, _, _ = run(main, [grey, *N, "-o", tmp_path / "s.png", "--render-scale", "3", "-q"], capsys)
    img, info = read_image(tmp_path / "s.png")
    src, _ = read_image(grey)
    assert rc == 0 and img.shape == (144, 192) and info.format == "uint8"
    assert abs(img.mean() - src.mean()) < 0.05  # tone-matched dots keep the light


def test_tsp_order_is_a_shorter_permutation(grey, tmp_path, capsys):
    assert run(main, [grey, *N, "-o", tmp_path / "a.svg", "--points", tmp_path / "a.npy", "-q"], capsys)[0] == 0
    assert run(main, [grey, *N, "-o", tmp_path / "b.svg", "--points", tmp_path / "b.npy", "--order", "tsp",
                      "--preview", tmp_path / "b_preview.png", "-q"], capsys)[0] == 0
    a, b = np.load(tmp_path / "a.npy"), np.load(tmp_path / "b.npy")
    assert np.array_equal(np.unique(a, axis=0), np.unique(b, axis=0))
    assert path_length(b) < 0.2 * path_length(a)
    assert np.allclose(circles(tmp_path / "b.svg")[:, :2], b, atol=1e-3)  # the SVG keeps the pen order


def test_dot_size_linear_and_invert(tmp_path, capsys):
    write_image(tmp_path / "half.png", np.full((40, 40), 0.5))
    for name, extra in (("lin", []), ("raw", ["--no-linear"]), ("fixed", ["--dot-size", "2"]),
                        ("inv", ["--invert"])):
        assert run(main, [tmp_path / "half.png", *N, "-o", tmp_path / f"{name}.svg", *extra, "-q"], capsys)[0] == 0
    r = {k: circles(tmp_path / f"{k}.svg")[:, 2] for k in ("lin", "raw", "fixed", "inv")}
    # gamma 1: π r² n = Σ darkness; decoded 0.5 is 0.214 linear, so darkness 0.786 vs 0.5
    assert np.allclose(r["lin"] ** 2 / r["raw"] ** 2, (1 - srgb_to_linear(0.5)) / 0.5, rtol=0.02)
    assert np.allclose(r["fixed"], 1.0)
    assert np.allclose(r["inv"] ** 2 / r["lin"] ** 2, srgb_to_linear(0.5) / (1 - srgb_to_linear(0.5)), rtol=0.02)
    assert b'fill="white" stroke="none"' in (tmp_path / "inv.svg").read_bytes()


def test_refine_steps(grey, tmp_path, capsys):
    from e2e_apps.cli.stipple import REFINE_STEPS
    from e2e_apps.stippling import REFINE_STEPS as LIBRARY_DEFAULT

    assert REFINE_STEPS == LIBRARY_DEFAULT  # the CLI's copy of the default (kept out of --help's imports)
    for steps in ("0", "20"):
        args = [grey, *N, "-o", tmp_path / f"r{steps}.svg", "--points", tmp_path / f"r{steps}.npy", "-q"]
        assert run(main, [*args, "--refine", steps], capsys)[0] == 0
    default = tmp_path / "default.svg"
    assert run(main, [grey, *N, "-o", default, "-q"], capsys)[0] == 0
    assert sha(default) == sha(tmp_path / "r20.svg") != sha(tmp_path / "r0.svg")
    moved = np.hypot(*(np.load(tmp_path / "r20.npy") - np.load(tmp_path / "r0.npy")).T)
    assert 0 < np.median(moved) < np.sqrt(64 * 48 / 300)  # the same dots, moved by less than a spacing


def test_importance_map(grey, tmp_path, capsys):
    imp = np.zeros((48, 64), np.float32)
    imp[:, 40:] = 1.0
    write_image(tmp_path / "imp.png", imp)
    assert run(main, [grey, *N, "--density", tmp_path / "imp.png", "-o", tmp_path / "i.svg", "-q"], capsys)[0] == 0
    assert circles(tmp_path / "i.svg")[:, 0].min() > 40 - 2


def test_overwrite_policy(grey, tmp_path, capsys):
    assert run(main, [grey, *N, "-q"], capsys)[0] == 0
    dst = grey.with_name("grey_stipple.svg")
    first, before = sha(dst), listing(tmp_path)
    rc, _, err = run(main, [grey, *N, "--seed", "3"], capsys)
    assert_clean_failure(rc, err, tmp_path, before, [(dst, first)])
    assert "--force" in err


@pytest.mark.parametrize("force", [[], ["--force"]])
def test_output_equal_to_input_never_destroys_it(grey, tmp_path, capsys, force):
    write_image(tmp_path / "map.png", np.ones((48, 64)))
    inputs = [(grey, sha(grey)), (tmp_path / "map.png", sha(tmp_path / "map.png"))]
    before = listing(tmp_path)
    for argv in (["-o", grey], ["--density", tmp_path / "map.png", "-o", tmp_path / "map.png"],
                 ["--density", tmp_path / "map.png", "-o", tmp_path / "out.svg", "--preview", tmp_path / "map.png"]):
        rc, _, err = run(main, [grey, *N, *argv, *force], capsys)
        assert_clean_failure(rc, err, tmp_path, before, inputs)
        assert "input" in err


@pytest.mark.parametrize("kind", ["missing", "empty", "text", "truncated", "folder", "zero", "bomb", "nan", "inf"])
def test_bad_inputs(tmp_path, grey, capsys, kind):
    bad = bad_image(tmp_path, kind, grey)
    digest = sha(bad) if bad.is_file() else None
    before = listing(tmp_path)
    rc, _, err = run(main, [bad, *N, "-o", tmp_path / "out.svg"], capsys)
    assert_clean_failure(rc, err, tmp_path, before, [(bad, digest)] if digest else [])


def test_bad_importance_maps(tmp_path, grey, capsys):
    write_image(tmp_path / "small.png", np.ones((10, 10)))
    write_image(tmp_path / "black.png", np.zeros((48, 64)))
    nan = bad_image(tmp_path, "nan", grey)
    before = listing(tmp_path)
    for path, needle in ((nan, "NaN"), (tmp_path / "small.png", "same size"), (tmp_path / "black.png", "zero"),
                         (tmp_path / "none.png", "no such file")):
        rc, _, err = run(main, [grey, *N, "--density", path, "-o", tmp_path / "o.svg"], capsys)
        assert_clean_failure(rc, err, tmp_path, before)
        assert needle in err


def test_white_image_is_refused(tmp_path, capsys):
    write_image(tmp_path / "white.png", np.ones((32, 32)))
    before = listing(tmp_path)
    rc, _, err = run(main, [tmp_path / "white.png", *N], capsys)
    assert_clean_failure(rc, err, tmp_path, before)
    assert "white everywhere" in err and "--invert" in err


def test_pixel_limit(grey, tmp_path, capsys):
    before = listing(tmp_path)
    rc, _, err = run(main, [grey, *N, "--max-pixels", 1000], capsys)
    assert_clean_failure(rc, err, tmp_path, before)
    assert "pixel limit" in err
    rc, _, err = run(main, [grey, *N, "-o", tmp_path / "big.png", "--render-scale", 100, "--max-pixels", 10**6],
                     capsys)
    assert_clean_failure(rc, err, tmp_path, before)
    assert "--render-scale" in err


@pytest.mark.parametrize("argv,needle", [
    (["-n", "0"], "-n"), (["-n", "x"], "-n"), (["--gamma", "-1"], "--gamma"), (["--gamma", "0"], "--gamma"),
    (["--dot-size", "-1"], "--dot-size"), (["--dot-size", "huge"], "--dot-size"),
    (["--render-scale", "0"], "--render-scale"),
    (["--seed", "-1"], "--seed"), (["--order", "random"], "--order"), (["-o", "out.gif"], ".gif"),
    (["--points", "p.json"], ".json"), (["--filter", "nope"], "unknown filter"), (["--refine", "-1"], "--refine"),
    (["--refine", "2.5"], "--refine"), (["--refine", "1001"], "--refine")])
def test_bad_options(grey, tmp_path, capsys, argv, needle):
    before = listing(tmp_path)
    rc, _, err = run(main, [grey, *N, *argv], capsys)
    assert_clean_failure(rc, err, tmp_path, before)
    assert needle in err


def test_missing_output_folder_is_made(grey, tmp_path, capsys):
    assert run(main, [grey, *N, "-q", "-o", tmp_path / "no" / "such" / "out.svg"], capsys)[0] == 0
    assert (tmp_path / "no" / "such" / "out.svg").is_file()


def test_process_level_errors_are_one_line(tmp_path, grey):
    data = grey.read_bytes()
    (tmp_path / "cut.png").write_bytes(data[: len(data) // 2])
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    res = subprocess.run([sys.executable, "-m", "e2e_apps.cli.stipple", str(tmp_path / "cut.png")],
                         capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1 and res.stderr.startswith("e2e-stipple: error:")
    assert not (tmp_path / "cut_stipple.svg").exists()
