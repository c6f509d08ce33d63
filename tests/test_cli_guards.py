"""Every CLI against a corpus of bad input: exit 2, at most 3 lines on stderr, no traceback, no new
file (visible or hidden), every file in the folder byte-identical afterwards. The guards refuse
before any work starts, so the whole table runs in seconds."""
import hashlib
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from clitools import bad_image, run
from e2e_apps.cli import analyze, halftone, mask, place, sample, stipple, train

MAINS = {"sample": sample.main, "train": train.main, "analyze": analyze.main, "halftone": halftone.main,
         "mask": mask.main, "stipple": stipple.main, "place": place.main}
P100K = "bn(s)+" * 16_667 + "bn(s)"  # 10^5 characters
NESTED = "bn(s)+" + "-" * 1990 + "bn(s)"  # a RecursionError in the parser, before the limit
BRACKETS = "(" * 300 + "bn(s)" + ")" * 300

CASES = [
    # e2e-sample
    ("sample", "-n 0 -o new.npy"), ("sample", "-n -5 -o new.npy"), ("sample", "-n 1e12 -o new.npy"),
    ("sample", "-n 1e12 --max-points 1e13 -o new.npy"), ("sample", "-n abc -o new.npy"),
    ("sample", "--seed -1 -o new.npy"), ("sample", "--seed x -o new.npy"), ("sample", "--filter purple-d9 -o new.npy"),
    ("sample", "--filter missing.npz -o new.npy"), ("sample", "--filter corrupt.npz -o new.npy"),
    ("sample", "--device tpu -o new.npy"), ("sample", "-o old.npy"), ("sample", "-o new.xyz"), ("sample", "-o adir"),
    ("sample", "-o adir.png"), ("sample", "--max-points 0 -o new.npy"), ("sample", "-n 10 -o a.png/new.npy"),
    # e2e-train
    ("train", "-o new.npz"), ("train", "bn(s) --task font -o new.npz"), ("train", "bn(s) --dim 100 -o new.npz"),
    ("train", "bn(s) --dim 0 -o new.npz"), ("train", "bn(s) -o new.txt"), ("train", "bn(s) -o old.npz"),
    ("train", "bn(s) --start old.npz -o old.npz"), ("train", "bn(s) --start old.npz -o old.npz --force"),
    ("train", "bn(s) --start link.npz -o old.npz --force"), ("train", "bn(s) --start hard.npz -o old.npz --force"),
    ("train", ["-o", "new.npz", P100K]), ("train", ["-o", "new.npz", NESTED]),
    ("train", ["-o", "new.npz", BRACKETS]), ("train", "bn(s -o new.npz"),
    ("train", "bogus(s) -o new.npz"),
    ("train", ["-n", "64", "--steps", "1", "-o", "new.npz", "bn(s, target='/etc/passwd')"]),
    ("train", "bn(s) -o resume.npz -n 64"), ("train", "bn(s) --steps 0 -o new.npz"),
    ("train", "bn(s) --lr 0 -o new.npz"),
    ("train", "bn(s) --batch 0 -o new.npz"), ("train", "bn(s) --reach -1 -o new.npz"),
    ("train", "bn(s) --iterations 0 -o new.npz"), ("train", "bn(s) --init bogus -o new.npz"),
    ("train", "bn(s) --target bogus -o new.npz"), ("train", "bn(s) --kernel x -o new.npz"),
    ("train", "bn(s) -n 1 -o new.npz"), ("train", "bn(s) -n 1e9 -o new.npz"),
    ("train", "bn(s) -n 64 --checkpoint grey.png -o new.npz"),
    # e2e-analyze
    ("analyze", "missing.npy -o new.png"), ("analyze", "grey.png -o new.png"), ("analyze", "pts.npy -o new.txt"),
    ("analyze", "pts.npy -o old.png"), ("analyze", "ragged.txt -o new.png"), ("analyze", "nan.txt -o new.png"),
    ("analyze", "pts.npy pts3.npy -o new.png"), ("analyze", "pts.npy -o new.png --json new.txt"),
    ("analyze", "pts.npy -o new.png --json old.json"), ("analyze", "pts.npy -o adir"),
    # e2e-halftone
    ("halftone", "missing.png"), ("halftone", "text.png"), ("halftone", "truncated.png -o new.png"),
    ("halftone", "bomb.png"), ("halftone", "zero.png"), ("halftone", "grey.png --levels 0 -o new.png"),
    ("halftone", "grey.png --levels 1 -o new.png"), ("halftone", "grey.png --levels 70000 -o new.png"),
    ("halftone", "grey.png --levels 300 -o new.jpg"), ("halftone", "grey.png -o old.png"),
    ("halftone", "grey.png -o grey.png --force"), ("halftone", "grey.png -o link.png --force"),
    ("halftone", "grey.png grey2.png -o one_out.png"), ("halftone", "grey.png --mask pink -o new.png"),
    ("halftone", "grey.png --mask-size 0 -o new.png"), ("halftone", "grey.png --max-pixels -1 -o new.png"),
    ("halftone", "grey.png --export-mask m.gif -o new.png"),
    ("halftone", "grey.png --method floyd-steinberg --mask bayer"),
    ("halftone", "grey.png --seed -1 -o new.png"), ("halftone", "grey.png -o new.gif"), ("halftone", "adir -o new.png"),
    ("halftone", "grey.png sub/grey.png -o outdir/"), ("halftone", "grey.png --bogus"),
    # e2e-mask
    ("mask", "0 -o new.png"), ("mask", "16 -o new.gif"), ("mask", "16 --mask pink -o new.png"),
    ("mask", "16 --mask white --sigma 2 -o new.png"), ("mask", "16 -o old.png"), ("mask", "16 --name x -o new.png"),
    ("mask", "100000 -o new.npy"), ("mask", "16 -o a.png/new.png"), ("mask", "16 -o adir"),
    # e2e-stipple
    ("stipple", "grey.png -n 0"), ("stipple", "grey.png -n 1000000000"), ("stipple", "grey.png --gamma 0"),
    ("stipple", "grey.png --gamma nan"), ("stipple", "grey.png --dot-size 0"), ("stipple", "grey.png --dot-size 1e308"),
    ("stipple", "grey.png --render-scale 0 -o new.png"), ("stipple", "grey.png --render-scale 1e6 -o new.png"),
    ("stipple", "missing.png"), ("stipple", "adir"), ("stipple", "grey.png -o old.svg"),
    ("stipple", "grey.png -o new.gif"),
    ("stipple", "grey.png --density small.png"), ("stipple", "grey.png --density missing.png"),
    ("stipple", "grey.png --points new.gif"), ("stipple", "grey.png -o grey.png --force"), ("stipple", "bomb.png"),
    ("stipple", "white.png"), ("stipple", "grey.png --filter purple-d9"),
    # e2e-place
    ("place", "--noise purple -o new.glb"), ("place", "-n 0 -o new.glb"), ("place", "-n 1e9 -o new.glb"),
    ("place", "--region 1e300 1 -o new.glb"), ("place", "--region 100000 0.001 -o new.glb"),
    ("place", "--region 0 1 -o new.glb"), ("place", "--region nan 1 -o new.glb"), ("place", "-n 10"),
    ("place", "-o new.txt"), ("place", "--region-mask missing.png -o new.glb"),
    ("place", "--mesh m.obj --region 1 1 -o new.glb"),
    ("place", "--preview-size 5 --preview new.png"), ("place", "--objects missing.glb -o new.glb"),
    ("place", "-o old.glb"), ("place", "--csv old.csv"), ("place", "--density grey.png -o grey.png --force"),
]


def _tree(folder):
    """{relative path: sha256 or 'dir'} of everything under ``folder``, hidden files included."""
    out = {}
    for root, dirs, files in os.walk(folder):
        for d in dirs:
            out[os.path.relpath(os.path.join(root, d), folder)] = "dir"
        for f in files:
            p = os.path.join(root, f)
            out[os.path.relpath(p, folder)] = "link" if os.path.islink(p) else \
                hashlib.sha256(Path(p).read_bytes()).hexdigest()
    return out


@pytest.fixture(scope="module")
def corpus(tmp_path_factory, request):
    from e2e_apps.core.files import load_filter, save_filter
    from e2e_apps.names import filters_dir
    from e2e_apps.io.images import write_image

    d = tmp_path_factory.mktemp("corpus")
    y, x = np.mgrid[0:32, 0:48]
    write_image(d / "grey.png", (x / 47.0).astype(np.float32), bits=8)
    shutil.copy(d / "grey.png", d / "grey2.png")
    write_image(d / "small.png", np.zeros((8, 8), np.float32), bits=8)
    write_image(d / "white.png", np.ones((32, 48), np.float32), bits=8)
    for kind in ("text", "truncated", "bomb", "zero"):
        bad_image(d, kind, d / "grey.png")
    (d / "adir").mkdir()
    (d / "sub").mkdir()
    shutil.copy(d / "grey.png", d / "sub" / "grey.png")
    (d / "adir.png").mkdir()
    (d / "a.png").write_bytes((d / "grey.png").read_bytes())
    np.save(d / "pts.npy", np.random.default_rng(0).random((64, 2)))
    np.save(d / "pts3.npy", np.random.default_rng(0).random((64, 3)))
    (d / "ragged.txt").write_text("0.1 0.2\n0.3\n")
    (d / "nan.txt").write_text("0.1 0.2\nnan 0.3\n")
    (d / "corrupt.npz").write_text("not a zip")
    save_filter(load_filter("step-d2"), d / "old.npz")
    os.symlink(d / "old.npz", d / "link.npz")
    os.link(d / "old.npz", d / "hard.npz")
    os.symlink(d / "grey.png", d / "link.png")
    (d / "resume.npz.ckpt").write_bytes(b"PK\x03\x04 truncated checkpoint")
    (d / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 0 1\nf 1 2 3\n")
    for name in ("old.npy", "old.png", "old.json", "old.svg", "old.glb", "old.csv"):
        (d / name).write_bytes(b"keep me")
    assert filters_dir().is_dir()
    return d


@pytest.mark.parametrize("cli, argv", CASES, ids=[f"{c}:{a if isinstance(a, str) else ' '.join(a)[:40]}"
                                                   for c, a in CASES])
def test_bad_input_is_refused_cleanly(corpus, cli, argv, capsys, monkeypatch):
    monkeypatch.chdir(corpus)
    before = _tree(corpus)
    args = argv.split() if isinstance(argv, str) else list(argv)
    try:
        rc = MAINS[cli](args)
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert rc == 2, (rc, err)
    assert 1 <= len(lines) <= 3 and "Traceback" not in err, err
    assert lines[0].startswith(("e2e-", "usage:")) or "error" in err, err
    assert "root:" not in err  # never echo a file's content (bn(s, target='/etc/passwd'))
    assert ".e2e-tmp" not in err  # errors name the user's paths, not temporary files
    assert _tree(corpus) == before


def test_every_cli_has_the_shared_flags(capsys):
    for name, fn in MAINS.items():
        with pytest.raises(SystemExit) as exc:
            fn(["--help"])
        usage = capsys.readouterr().out
        assert exc.value.code == 0
        for flag in ("--force", "--seed", "--traceback", "--quiet"):
            assert flag in usage, (name, flag)
        if "-n N" in usage:
            assert "--max-points" in usage, name


def test_cli_constants_match_the_library():
    from e2e_apps.training.train import TrainConfig

    cfg = TrainConfig()
    for key, value in train.DEFAULTS.items():
        assert getattr(cfg, key) == (value if key != "reach" else [value]), key


def test_clis_import_no_heavy_module():
    import subprocess
    import sys

    code = ("import sys; import e2e_apps.cli.{m}; heavy = {{'torch', 'numba', 'OpenImageIO', 'matplotlib', "
            "'trimesh', 'scipy'}} & set(sys.modules); print(sorted(heavy))")
    for m in ("sample", "train", "analyze", "halftone", "stipple", "place"):
        res = subprocess.run([sys.executable, "-c", code.format(m=m)], capture_output=True, text=True, check=True)
        assert res.stdout.strip() == "[]", (m, res.stdout)


def _parsers():
    """``{command: its argparse parser}``, captured as each ``main`` starts parsing."""
    import argparse

    from e2e_apps.cli import common

    found = {}

    class Captured(Exception):
        pass

    def capture(self, *args, **kwargs):
        found[self.prog] = self
        raise Captured

    original = common.Parser.parse_args
    common.Parser.parse_args = capture
    try:
        for fn in MAINS.values():
            with pytest.raises(Captured):
                fn.__wrapped__([])
    finally:
        common.Parser.parse_args = original
    assert all(isinstance(p, argparse.ArgumentParser) for p in found.values())
    return found


def _kind(action):
    """The table's kind of an argparse action: flag, count, seed, pixels, str, or a description."""
    import argparse

    from e2e_apps.cli import common

    if isinstance(action, (argparse._StoreTrueAction, argparse.BooleanOptionalAction)):
        return "flag"
    for name in ("count", "seed", "pixels"):
        if action.type is getattr(common, name):
            return name
    if action.type is None and action.nargs in (None, "?"):
        return "str"
    return f"{getattr(action.type, '__name__', action.type)} x {action.nargs}"


def test_every_cli_follows_the_shared_flag_table():
    """Each flag of the table in cli/common.py has its kind in every command that has it, and a
    flag used by two commands is in the table (one name, one meaning). Old spellings are hidden
    and say their new name."""
    import argparse

    from e2e_apps.cli.common import FLAGS

    users = {}
    for prog, p in _parsers().items():
        for action in p._actions:
            for flag in action.option_strings:
                if not flag.startswith("--") and flag != "-n":
                    continue
                if action.help == argparse.SUPPRESS:  # a deprecated spelling
                    assert type(action).__name__ == "Warn", (prog, flag)
                    continue
                if flag == "--help" or flag.startswith("--no-"):
                    continue
                users.setdefault(flag, set()).add(prog)
                if flag in FLAGS:
                    assert _kind(action) == FLAGS[flag], (prog, flag, _kind(action))
    shared = {flag: progs for flag, progs in users.items() if len(progs) > 1}
    assert set(shared) <= set(FLAGS), {f: sorted(p) for f, p in shared.items() if f not in FLAGS}


@pytest.mark.parametrize("name, argv, old, new", [
    ("place", "--noise white -n 20 --size 0.1 --csv {t}/t.csv", "--size", "--footprint"),
    ("place", "--noise white -n 20 --mask {t}/white.png --csv {t}/t.csv", "--mask", "--region-mask"),
    ("halftone", "{t}/white.png --size 16 -o {t}/h.png", "--size", "--mask-size"),
    ("stipple", "{t}/grey.png -n 50 --importance {t}/white.png -o {t}/s.svg", "--importance", "--density"),
    ("stipple", "{t}/grey.png -n 50 --scale 1 -o {t}/s.png", "--scale", "--render-scale"),
    ("stipple", "{t}/grey.png -n 50 -o {t}/s.svg --preview", "--preview", "--preview {t}/s_preview.png"),
    ("mask", "16 --method white -o {t}/m.npy", "--method", "--mask"),
])
def test_old_flag_spellings_still_work_and_say_the_new_one(tmp_path, capsys, name, argv, old, new):
    from e2e_apps.io.images import write_image

    write_image(tmp_path / "white.png", np.ones((16, 16), np.float32))
    write_image(tmp_path / "grey.png", np.full((16, 16), 0.5, np.float32))
    rc, _, err = run(MAINS[name], argv.format(t=tmp_path).split() + ["-q"], capsys)
    assert rc == 0, err
    assert f"{old} " in err and "deprecated" in err and f"use {new.format(t=tmp_path)}" in err
