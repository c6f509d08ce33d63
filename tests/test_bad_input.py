"""The second bad-input campaign, as a table: every CLI against odd inputs that once leaked a
traceback, a warning, a wrong message or data. Refused cases exit 2 with one line and leave every
file as it was; valid ones exit 0 and write their output, with nothing on stderr. Then generated
inputs (hypothesis) for every parser of user text or files: each returns a value or raises the
package's one-line error, never anything else."""
import hashlib
import io
import os
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from e2e_apps.cli import analyze, halftone, mask, place, sample, stipple, train
from e2e_apps.errors import E2EError

MAINS = {"sample": sample.main, "train": train.main, "analyze": analyze.main, "halftone": halftone.main,
         "mask": mask.main, "stipple": stipple.main, "place": place.main}
HEX_10K = ",".join(f"#{i:06x}" for i in range(10_000))

REFUSED = [
    ("mask", "32 --blur kin.npy -o kin.npy --force"),  # the kernel it reads is an input
    ("mask", "32 --sigma 0 -o new.npy"), ("mask", "32 --sigma -0 -o new.npy"), ("mask", "64 0 -o new.npy"),
    ("mask", "16384 --mask bayer -o new.xml"),
    ("place", "--footprint 1e308 -n 20 -o new.glb"), ("place", "--footprint -1 -n 20 -o new.glb"),
    ("place", "--mesh big.obj -n 20 -o new.glb"), ("place", "--mesh nan.obj -n 20 -o new.glb"),
    ("place", "--mesh inf.obj -n 20 -o new.glb"),
    ("train", "0*bn(s) -n 64 --steps 1 -o new.npz"), ("train", "1e-400*bn(s) -n 64 --steps 1 -o new.npz"),
    ("train", "bn(s)-bn(s) -n 64 --steps 1 -o new.npz"),
    ("train", "bn(s) -n 64 --steps 1 --target table.txt --checkpoint table.txt -o new.npz"),
    ("halftone", "iccp-garbage.png -o new.png"), ("halftone", "iccp-truncated.png -o new.png"),
    ("halftone", "icc-broken.jpg -o new.png"), ("halftone", "icc-lab.jpg -o new.png"),
    ("halftone", "grey.png --palette pal.gpl -o pal.gpl --force"),
    ("halftone", ["grey.png", "--palette", HEX_10K, "-o", "new.png"]),
    ("halftone", "grey.png -o fifo.png --force"),
    ("sample", "--filter huge-weights.npz -n 100 -o new.npy"),
    ("sample", "--filter huge-weights.npz -n 100 -o huge-weights.npz --force"),
    ("sample", ["-n", "10", "-o", "d" * 300 + "/x.npy"]),
    ("analyze", "many.txt --max-points 1000 -o new.png"), ("analyze", "header-1e8.npy -o new.png"),
    ("stipple", "grey.png --filter step.npz -o step.npz --force"),
]

VALID = [
    ("stipple", "t1x1.png -n 30 -o new.svg"), ("stipple", "t1x64.png -n 30 -o new.svg"),
    ("stipple", "t64x1.png -n 30 -o new.svg"), ("stipple", "t1x2.png -n 30 -o new.png"),
    ("train", "bn(s) -n 64 --steps 1 --iterations 2 -o nodir/new.npz"),
    ("mask", "3 --blur gaussian:16 -o new.npy"), ("mask", "32 --blur kbig.npy -o new.npy"),
    ("sample", ["-n", "10", "-o", "a" * 250 + ".npy"]),
    ("halftone", "grey.png --palette bom.gpl -o new.png"),
    ("analyze", "same.npy -o new.png"),
]


def _tree(folder):
    out = {}
    for root, _, files in os.walk(folder):
        for f in files:
            p = os.path.join(root, f)
            out[os.path.relpath(p, folder)] = "special" if not os.path.isfile(p) else \
                hashlib.sha256(Path(p).read_bytes()).hexdigest()
    return out


def _chunk(kind, data):
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def _with_icc(fmt, payload):
    """An 8x8 PNG with an ``iCCP`` chunk holding ``payload``, or a JPEG with an APP2 ICC segment."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.full((8, 8, 3), 120, np.uint8)).save(buf, fmt)
    b = buf.getvalue()
    if fmt == "PNG":
        i = b.index(b"IDAT") - 4
        return b[:i] + _chunk(b"iCCP", b"icc\0\0" + payload) + b[i:]
    seg = b"ICC_PROFILE\0\1\1" + payload
    return b[:2] + b"\xff\xe2" + struct.pack(">H", len(seg) + 2) + seg + b[2:]


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    from PIL import ImageCms

    from e2e_apps.names import filters_dir
    from e2e_apps.io.images import write_image

    d = tmp_path_factory.mktemp("campaign2")
    write_image(d / "grey.png", np.tile(np.linspace(0, 1, 48, dtype=np.float32), (32, 1)), bits=8)
    for h, w in ((1, 1), (1, 64), (64, 1), (1, 2)):
        write_image(d / f"t{h}x{w}.png", np.full((h, w), 0.5, np.float32), bits=8)
    np.save(d / "kin.npy", np.ones((3, 3)) / 9)
    np.save(d / "kbig.npy", np.full((3, 3), 1e308))
    (d / "bom.gpl").write_text("GIMP Palette\nName: t\n#\n0 0 0 black\n255 255 255 white\n", encoding="utf-8-sig")
    (d / "pal.gpl").write_text("GIMP Palette\n0 0 0 black\n255 255 255 white\n")
    (d / "big.obj").write_text("v 0 0 0\nv 1e300 0 0\nv 0 0 1e300\nf 1 2 3\n")
    (d / "nan.obj").write_text("v 0 0 0\nv nan 0 0\nv 0 0 1\nf 1 2 3\n")
    (d / "inf.obj").write_text("v 0 0 0\nv inf 0 0\nv 0 0 1\nf 1 2 3\n")
    (d / "table.txt").write_text("".join(f"{f} {min(1.0, f / 20)}\n" for f in range(1, 64)))
    np.save(d / "same.npy", np.full((1000, 2), 0.3))
    (d / "many.txt").write_text("0.1234 0.5678\n" * 100_000)
    with open(d / "header-1e8.npy", "wb") as fh:  # the header of 10^8 points, no data: refused before reading
        np.lib.format.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False, "shape": (10 ** 8, 2)})
    srgb = ImageCms.ImageCmsProfile(ImageCms.createProfile("sRGB")).tobytes()
    lab = ImageCms.ImageCmsProfile(ImageCms.createProfile("LAB")).tobytes()
    (d / "iccp-garbage.png").write_bytes(_with_icc("PNG", zlib.compress(b"garbage" * 50)))
    (d / "iccp-truncated.png").write_bytes(_with_icc("PNG", zlib.compress(srgb)[:40]))
    (d / "icc-broken.jpg").write_bytes(_with_icc("JPEG", b"garbage" * 30))
    (d / "icc-lab.jpg").write_bytes(_with_icc("JPEG", lab))
    arrays = dict(np.load(filters_dir() / "step-d2.v1.npz"))
    np.savez(d / "step.npz", **arrays)
    np.savez(d / "huge-weights.npz", **{**arrays, "weights": arrays["weights"] * 1e30})
    os.mkfifo(d / "fifo.png")
    return d


def _run(cli, argv, capsys):
    args = argv.split() if isinstance(argv, str) else list(argv)
    try:
        rc = MAINS[cli](args + ["-q"] if cli != "mask" or "-q" not in args else args)
    except SystemExit as exc:
        rc = exc.code
    return rc, capsys.readouterr().err


@pytest.mark.parametrize("cli, argv", REFUSED, ids=[f"{c}:{a if isinstance(a, str) else ' '.join(a)[:40]}"
                                                     for c, a in REFUSED])
def test_refused_cleanly(corpus, cli, argv, capsys, monkeypatch):
    monkeypatch.chdir(corpus)
    before = _tree(corpus)
    rc, err = _run(cli, argv, capsys)
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and lines[0].startswith(f"e2e-{cli}: error: "), err
    assert len(err) < 600 and "size=" not in err and ".e2e-tmp" not in err, err
    assert _tree(corpus) == before


@pytest.mark.parametrize("cli, argv", VALID, ids=[f"{c}:{a if isinstance(a, str) else ' '.join(a)[:40]}"
                                                  for c, a in VALID])
def test_valid_odd_input_works(corpus, cli, argv, capsys, monkeypatch):
    monkeypatch.chdir(corpus)
    args = argv.split() if isinstance(argv, str) else list(argv)
    out = Path(args[args.index("-o") + 1])
    before = _tree(corpus)
    rc, err = _run(cli, argv, capsys)
    assert rc == 0 and err == "", err
    after = _tree(corpus)
    new = set(after) - set(before)
    assert new and all(Path(p).name == out.name or p.startswith("nodir") for p in new), new
    assert {k: v for k, v in after.items() if k in before} == before  # the inputs are untouched
    for p in new:
        os.unlink(p)
    if out.parent != Path("."):
        out.parent.rmdir()


def test_zero_weight_program_is_refused():
    from e2e_apps.training.program import parse
    from e2e_apps.errors import ProgramError

    for text in ("0*bn(s)", "1e-400*bn(s)", "bn(s) - bn(s)", "-bn(s)", "1e308*bn(s) + 1e308*bn(s)"):
        with pytest.raises(ProgramError, match="total weight"):
            parse(text)
    assert parse("bn(s)/2 + 0*pcf(s)").weight == 0.5


def test_interrupted_training_says_what_it_kept(tmp_path, capsys, monkeypatch):
    import e2e_apps.training.train as core_train

    def interrupted(program, checkpoint, log, **kwargs):
        Path(log).write_text('{"step": 0}\n')
        if steps_done[0] >= 25:
            Path(checkpoint).write_bytes(b"checkpoint")
        raise KeyboardInterrupt

    monkeypatch.setattr(core_train, "train", interrupted)
    steps_done = [30]
    rc, err = _run("train", ["bn(s)", "-o", str(tmp_path / "a" / "f.npz")], capsys)
    assert rc == 130 and "checkpoint" in err and "resume" in err and len(err.strip().splitlines()) == 1
    assert sorted(os.listdir(tmp_path / "a")) == ["f.npz.ckpt", "f.npz.log.jsonl"]
    steps_done[0] = 10
    rc, err = _run("train", ["bn(s)", "-o", str(tmp_path / "b" / "f.npz")], capsys)
    assert rc == 130 and "no output was written" in err and not (tmp_path / "b").exists()


def test_disk_full_names_the_output_not_its_temporary_file(tmp_path, capsys, monkeypatch):
    import errno

    from e2e_apps import analysis

    def full(points, path, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    np.save(tmp_path / "p.npy", np.random.default_rng(0).random((64, 2)))
    monkeypatch.setattr(analysis, "plot_sheet", full)
    rc, err = _run("analyze", [str(tmp_path / "p.npy"), "-o", str(tmp_path / "sheet.png")], capsys)
    assert rc == 2 and str(tmp_path / "sheet.png") in err and ".e2e-tmp" not in err
    assert os.listdir(tmp_path) == ["p.npy"]


def test_long_output_names_get_short_temporary_names(tmp_path):
    from e2e_apps.io.outputs import atomic_write

    target = tmp_path / ("é" * 125 + ".npy")  # 254 bytes
    atomic_write(target, lambda tmp: Path(tmp).write_bytes(b"x"))
    assert os.listdir(tmp_path) == [target.name]


# ----------------------------------------------------------------------------- generated inputs

def _one_line_error(fn, value):
    """``fn(value)`` returns, or raises an E2EError with a one-line message of sane length."""
    try:
        fn(value)
    except E2EError as exc:
        text = str(exc)
        assert "\n" not in text and 0 < len(text) < 600, text
        assert isinstance(exc, (ValueError, OSError))


GENERATED = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
_tokens = st.sampled_from(["#000", "#fff", "#ff8000", "#12345", "zz", ",", " ", "#", "0x10", "\ufeff", "bw",
                           "pico8", "#GGGGGG", "\n", "1e308", "nan"])


@GENERATED
@given(st.lists(_tokens, max_size=12).map("".join) | st.text(max_size=60))
def test_palette_specs(text):
    from e2e_apps.halftoning.palettes import load_palette

    _one_line_error(load_palette, text)


@GENERATED
@given(st.tuples(st.sampled_from(["gaussian", "binomial", "box", "Gauss", ""]), st.sampled_from([":", "", "::"]),
                 st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers(-5, 200).map(str),
                           st.text(max_size=8))).map("".join))
def test_blur_specs(text):
    from e2e_apps.halftoning.blur import parse_blur

    _one_line_error(parse_blur, text)


@GENERATED
@given(st.lists(st.sampled_from(["bn(s)", "pcf(s)", "proj(", "s", ")", "+", "-", "*", "/", "0", "1e-400", "2",
                                 "prog(s, 0.5)", "grid(s, x)", ",", "target='white'", "bogus", "(", "1e308", "'"]),
                min_size=1, max_size=10).map("".join))
def test_sample_programs(text):
    from e2e_apps.training.program import parse

    _one_line_error(parse, text)


@GENERATED
@given(st.text(max_size=40) | st.tuples(st.sampled_from(["tree", "rock", "flower", "C", "x.obj", ""]),
                                        st.sampled_from([":", "::", ""]),
                                        st.floats(allow_nan=True).map(repr) | st.text(max_size=5)).map("".join))
def test_object_specs(text):
    from e2e_apps.placement.objects import resolve_objects

    _one_line_error(resolve_objects, [text])


@GENERATED
@given(data=st.data())
def test_filter_files(tmp_path_factory, data):
    from e2e_apps.core.files import read_filter
    from e2e_apps.names import filters_dir

    arrays = dict(np.load(filters_dir() / "step-d2.v1.npz"))
    change = data.draw(st.sampled_from(["weights", "config", "bytes", "drop"]))
    if change == "weights":
        w = arrays["weights"].copy()
        w.flat[data.draw(st.integers(0, w.size - 1))] = data.draw(st.floats(allow_nan=True, allow_infinity=True))
        with np.errstate(over="ignore"):  # a huge drawn weight times 1e30 is inf: refused like any other
            arrays["weights"] = w * data.draw(st.sampled_from([1.0, 1e3, 1e30, -1.0]))
    elif change == "config":
        text = str(arrays["config"])
        i = data.draw(st.integers(0, len(text)))
        arrays["config"] = np.array(text[:i] + data.draw(st.text(max_size=6)) + text[i + 1:])
    elif change == "drop":
        arrays.pop(data.draw(st.sampled_from(sorted(arrays))))
    path = tmp_path_factory.mktemp("filters") / "f.npz"
    np.savez(path, **arrays)
    if change == "bytes":
        raw = bytearray(path.read_bytes())
        raw[data.draw(st.integers(0, len(raw) - 1))] ^= data.draw(st.integers(1, 255))
        path.write_bytes(bytes(raw[: data.draw(st.integers(1, len(raw)))]))
    _one_line_error(read_filter, path)
