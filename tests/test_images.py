"""Image I/O: round trips, the linear rule, odd layouts, and every bad input."""
import os
import stat
import struct
import tracemalloc
import zlib

import numpy as np
import pytest

from e2e_apps.errors import E2EError, ImageError, InputError, OutputError
from e2e_apps.io import colour, images
from e2e_apps.io.colour import linear_to_srgb, srgb_to_linear
from e2e_apps.io.images import BatchWriter, read_header, read_image, write_image


# ---------------------------------------------------------------------------------------------
# helpers: hand-made files
# ---------------------------------------------------------------------------------------------
def _chunk(kind, data):
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def png_bytes(width, height, colour_type=0, bit_depth=8, rows=None, plte=None):
    """A PNG written by hand: IHDR with the given dimensions, optional PLTE, one IDAT."""
    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, colour_type, 0, 0, 0)
    raw = rows if rows is not None else b"\0" * 100
    body = _chunk(b"IHDR", ihdr)
    if plte is not None:
        body += _chunk(b"PLTE", plte)
    return b"\x89PNG\r\n\x1a\n" + body + _chunk(b"IDAT", zlib.compress(raw)) + _chunk(b"IEND", b"")


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


def one_line(exc):
    msg = str(exc.value)
    assert "\n" not in msg and msg.strip() == msg and msg
    return msg


# ---------------------------------------------------------------------------------------------
# transfer curves
# ---------------------------------------------------------------------------------------------
def test_srgb_curves_reference_values_and_inverse():
    x = np.linspace(0, 1, 2001)
    ref = np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)
    assert np.allclose(srgb_to_linear(x), ref, atol=1e-12)
    assert np.allclose(linear_to_srgb(ref), x, atol=1e-12)
    assert abs(float(srgb_to_linear(0.5)) - 0.21404114) < 1e-7
    assert float(srgb_to_linear(0.0)) == 0.0 and abs(float(srgb_to_linear(1.0)) - 1) < 1e-12
    assert np.all(np.diff(srgb_to_linear(x)) > 0)
    assert srgb_to_linear(np.float32([0.5])).dtype == np.float32
    u8 = np.arange(256, dtype=np.uint8)
    assert np.allclose(srgb_to_linear(u8), srgb_to_linear(u8 / 255.0), atol=1e-6)


# ---------------------------------------------------------------------------------------------
# round trips
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("ext,bits,tol", [
    (".png", 8, 0.5 / 255 + 1e-6), (".png", 16, 0.5 / 65535 + 1e-7), (".tif", 8, 0.5 / 255 + 1e-6),
    (".tif", 16, 0.5 / 65535 + 1e-7), (".tif", "float", 0), (".exr", "half", 1e-3), (".exr", "float", 0)])
@pytest.mark.parametrize("channels", [1, 2, 3, 4])
def test_round_trip_raw_values(tmp_path, rng, ext, bits, tol, channels):
    a = rng.random((24, 40, channels) if channels > 1 else (24, 40)).astype(np.float32)
    if channels in (2, 4):
        a[..., -1] = np.maximum(a[..., -1], 0.2)  # EXR stores associated alpha; keep alpha > 0
    p = tmp_path / f"img{ext}"
    write_image(p, a, bits=bits)
    b, info = read_image(p, linear=False)
    assert b.shape == a.shape and b.dtype == np.float32
    assert np.abs(b - a).max() <= tol + (2e-3 if ext == ".exr" and channels in (2, 4) else 0)
    assert info.width == 40 and info.height == 24
    assert info.alpha == (channels - 1 if channels in (2, 4) else None)
    assert len(info.channels) == channels


def test_round_trip_jpeg_is_close(tmp_path):
    y, x = np.mgrid[0:64, 0:64] / 63.0
    a = np.dstack([x, y, 0.5 * (x + y)]).astype(np.float32)
    write_image(tmp_path / "a.jpg", a, quality=98)
    b, info = read_image(tmp_path / "a.jpg", linear=False)
    assert info.file_format == "jpeg" and np.abs(b - a).mean() < 0.01


def test_linear_rule_integer_files_decode_srgb_float_files_do_not(tmp_path):
    grey = np.full((8, 8), 128, np.uint8)
    write_image(tmp_path / "g.png", grey)
    lin, info = read_image(tmp_path / "g.png")
    raw, _ = read_image(tmp_path / "g.png", linear=False)
    assert info.transfer == "srgb" and info.linear
    assert np.allclose(raw, 128 / 255) and np.allclose(lin, srgb_to_linear(128 / 255), atol=1e-6)
    write_image(tmp_path / "g16.png", np.full((8, 8), 0.5), bits=16)
    assert np.allclose(read_image(tmp_path / "g16.png")[0], srgb_to_linear(0.5), atol=1e-5)
    write_image(tmp_path / "g.exr", np.full((8, 8), 0.5), bits="float")
    e, einfo = read_image(tmp_path / "g.exr")
    assert einfo.transfer == "linear" and np.allclose(e, 0.5)
    write_image(tmp_path / "g.tif", np.full((8, 8), 0.5), bits="float")
    assert np.allclose(read_image(tmp_path / "g.tif")[0], 0.5)


def test_write_linear_encodes_integer_formats_only(tmp_path):
    lin = np.full((4, 4), float(srgb_to_linear(128 / 255)), np.float32)
    write_image(tmp_path / "a.png", lin, linear=True)
    raw, info = read_image(tmp_path / "a.png", linear=False)
    assert np.allclose(raw, 128 / 255) and info.transfer == "srgb"
    write_image(tmp_path / "a.exr", lin, bits="float", linear=True)
    assert np.allclose(read_image(tmp_path / "a.exr")[0], lin)
    # alpha is never transfer-coded
    rgba = np.dstack([lin, lin, lin, np.full((4, 4), 0.5, np.float32)])
    write_image(tmp_path / "b.png", rgba, linear=True)
    raw, _ = read_image(tmp_path / "b.png", linear=False)
    assert np.allclose(raw[..., 3], 128 / 255, atol=1e-6) and np.allclose(raw[..., 0], 128 / 255)


def test_straight_alpha_png_and_associated_exr(tmp_path):
    rgba = np.zeros((4, 4, 4), np.float32)
    rgba[..., :3], rgba[..., 3] = 0.8, 0.5
    write_image(tmp_path / "a.png", rgba)
    back, info = read_image(tmp_path / "a.png", linear=False)
    assert np.allclose(back[..., :3], 0.8, atol=1 / 255) and np.allclose(back[..., 3], 0.5, atol=1 / 255)
    write_image(tmp_path / "a.exr", rgba, bits="float")
    back, info = read_image(tmp_path / "a.exr", linear=False)
    assert np.allclose(back[..., :3], 0.8, atol=1e-6)  # associated in the file, straight in memory
    assert any("associated" in n for n in info.notes)


def test_palette_png_is_expanded(tmp_path):
    plte = bytes([0, 0, 0, 255, 0, 0, 0, 0, 255])  # black, red, blue
    rows = b"".join(b"\0" + bytes([(x + y) % 3 for x in range(6)]) for y in range(4))
    (tmp_path / "p.png").write_bytes(png_bytes(6, 4, colour_type=3, rows=rows, plte=plte))
    a, info = read_image(tmp_path / "p.png", linear=False)
    assert a.shape == (4, 6, 3) and info.channels == ("R", "G", "B")
    assert np.allclose(a[0, 1], [1, 0, 0]) and np.allclose(a[0, 2], [0, 0, 1]) and np.allclose(a[0, 0], 0)


def test_grey_alpha_and_16_bit(tmp_path):
    rows = b"".join(b"\0" + b"".join(struct.pack(">HH", 1000 * x, 65535) for x in range(5)) for _ in range(3))
    (tmp_path / "ga16.png").write_bytes(png_bytes(5, 3, colour_type=4, bit_depth=16, rows=rows))
    a, info = read_image(tmp_path / "ga16.png", linear=False)
    assert a.shape == (3, 5, 2) and info.alpha == 1 and info.format == "uint16" and info.bits == 16
    assert np.allclose(a[0, :, 0], np.arange(5) * 1000 / 65535) and np.allclose(a[..., 1], 1)


def test_cmyk_is_converted_to_rgb(tmp_path):
    from PIL import Image as pil  # a dependency (ICC profiles, indexed PNG)

    rgb = np.zeros((8, 8, 3), np.uint8)
    rgb[:, :4] = (255, 0, 0)
    rgb[:, 4:] = (0, 0, 255)
    for name in ("c.jpg", "c.tif"):
        pil.fromarray(rgb).convert("CMYK").save(tmp_path / name, quality=100)
        a, info = read_image(tmp_path / name, linear=False)
        assert a.shape == (8, 8, 3)
        assert np.allclose(a[:, :2], [1, 0, 0], atol=0.05) and np.allclose(a[:, 6:], [0, 0, 1], atol=0.05)


def test_extra_channels_are_reduced_to_rgba(tmp_path):
    import OpenImageIO as oiio

    p = str(tmp_path / "aov.exr")
    spec = oiio.ImageSpec(4, 4, 5, oiio.FLOAT)
    spec.channelnames = ("R", "G", "B", "A", "Z")
    spec.alpha_channel = 3
    out = oiio.ImageOutput.create(p)
    out.open(p, spec)
    data = np.ones((4, 4, 5), np.float32)
    data[..., 4] = 7
    out.write_image(data)
    out.close()
    a, info = read_image(p)
    assert a.shape == (4, 4, 4) and info.channels == ("R", "G", "B", "A") and np.allclose(a, 1)


# ---------------------------------------------------------------------------------------------
# bad input: one clear line each
# ---------------------------------------------------------------------------------------------
def _truncated(tmp_path, ext):
    good = tmp_path / f"good{ext}"
    write_image(good, np.random.default_rng(0).random((64, 64, 3)), bits="half" if ext == ".exr" else 8)
    data = good.read_bytes()
    bad = tmp_path / f"trunc{ext}"
    bad.write_bytes(data[: len(data) // 2])
    return bad


@pytest.mark.parametrize("ext", [".png", ".jpg", ".tif", ".exr"])
def test_truncated_files(tmp_path, ext, capfd):
    bad = _truncated(tmp_path, ext)
    with pytest.raises(ImageError) as exc:
        read_image(bad)
    assert "truncated or corrupt" in one_line(exc)
    assert capfd.readouterr().err == ""  # libpng & co. kept quiet on fd 2


def test_png_errors_leave_fd2_as_it_was_even_from_many_threads(tmp_path, capfd):
    """libpng prints its errors on fd 2 itself; reads silence that and always put fd 2 back."""
    from concurrent.futures import ThreadPoolExecutor

    bad, good = _truncated(tmp_path, ".png"), tmp_path / "good.png"
    before = os.fstat(2)

    def read(i):
        if i % 2:
            return read_image(good)[0].shape
        with pytest.raises(ImageError):
            read_image(bad)

    with ThreadPoolExecutor(8) as pool:
        list(pool.map(read, range(64)))
    after = os.fstat(2)
    assert (after.st_dev, after.st_ino) == (before.st_dev, before.st_ino)
    os.write(2, b"still here\n")
    assert capfd.readouterr().err == "still here\n"


def test_openimageio_limits_stay_the_process_choice(tmp_path):
    """Reading never changes OpenImageIO's global size limit; a limit the process set is obeyed, in one line."""
    import OpenImageIO as oiio

    old = oiio.get_int_attribute("limits:imagesize_MB")
    (tmp_path / "bomb.png").write_bytes(png_bytes(200000, 200000))
    with pytest.raises(ImageError):
        read_image(tmp_path / "bomb.png", max_pixels=0)
    assert oiio.get_int_attribute("limits:imagesize_MB") == old
    write_image(tmp_path / "a.png", np.zeros((1024, 1024, 3)))  # 3 MB uncompressed
    oiio.attribute("limits:imagesize_MB", 1)
    try:
        with pytest.raises(ImageError) as exc:
            read_header(tmp_path / "a.png")
    finally:
        oiio.attribute("limits:imagesize_MB", old)
    assert "1024x1024" in one_line(exc)
    assert read_header(tmp_path / "a.png").width == 1024


def make_bad_input(folder, kind):
    """A bad input file of the given kind inside ``folder``; returns its path."""
    path = folder / f"{kind}.png"
    if kind == "empty":
        path.write_bytes(b"")
    elif kind == "text":
        path.write_text("hello, not an image")
    elif kind == "folder":
        path.mkdir()
    return path  # "missing": never created


@pytest.mark.parametrize("kind,expect", [("missing", "no such file"), ("empty", "empty file"),
                                         ("text", "not an image"), ("folder", "is a folder")])
def test_unreadable_inputs(tmp_path, kind, expect):
    with pytest.raises(ImageError) as exc:
        read_image(make_bad_input(tmp_path, kind))
    assert expect in one_line(exc)
    assert isinstance(exc.value, OSError) and isinstance(exc.value, E2EError)


def test_zero_size_image(tmp_path):
    (tmp_path / "zero.png").write_bytes(png_bytes(0, 0))
    with pytest.raises(ImageError) as exc:
        read_image(tmp_path / "zero.png")
    one_line(exc)


def test_decompression_bomb_refused_from_header(tmp_path):
    bomb = tmp_path / "bomb.png"
    bomb.write_bytes(png_bytes(200000, 200000))
    assert bomb.stat().st_size < 200
    tracemalloc.start()
    with pytest.raises(ImageError) as exc:
        read_image(bomb)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 16 << 20  # refused from the header: nothing near 200000² pixels was allocated
    msg = one_line(exc)
    assert "200000x200000" in msg and "bomb" in msg


def test_pixel_limit_is_checked_before_decoding_and_can_be_raised(tmp_path):
    big = tmp_path / "big.png"
    big.write_bytes(png_bytes(20000, 20000))  # 400 MP declared, 100 bytes of data
    with pytest.raises(ImageError) as exc:
        read_header(big)
    assert "exceeds the pixel limit" in one_line(exc) and "--max-pixels" in str(exc.value)
    write_image(tmp_path / "small.png", np.zeros((10, 10)))
    with pytest.raises(ImageError):
        read_image(tmp_path / "small.png", max_pixels=99)
    assert read_image(tmp_path / "small.png", max_pixels=100)[0].shape == (10, 10)
    assert read_image(tmp_path / "small.png", max_pixels=0)[0].shape == (10, 10)  # 0 = no limit
    with pytest.raises(InputError):
        read_image(tmp_path / "small.png", max_pixels=-5)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_exr_is_refused(tmp_path, bad):
    a = np.full((8, 8, 3), 0.5, np.float32)
    a[3, 5, 1] = bad
    write_image_raw_exr(tmp_path / "bad.exr", a)
    with pytest.raises(InputError) as exc:
        read_image(tmp_path / "bad.exr")
    msg = one_line(exc)
    assert "NaN/Inf" in msg and "x=5, y=3" in msg


def write_image_raw_exr(path, a):
    """write_image refuses NaN, so write the bad file with OpenImageIO directly."""
    import OpenImageIO as oiio

    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(a.shape[1], a.shape[0], a.shape[2], oiio.HALF))
    out.write_image(a)
    out.close()


def test_unsupported_channel_layout(tmp_path):
    import OpenImageIO as oiio

    p = str(tmp_path / "uv.exr")
    spec = oiio.ImageSpec(4, 4, 2, oiio.FLOAT)
    spec.channelnames = ("U", "V")
    out = oiio.ImageOutput.create(p)
    out.open(p, spec)
    out.write_image(np.zeros((4, 4, 2), np.float32))
    out.close()
    with pytest.raises(ImageError) as exc:
        read_image(p)
    assert "unsupported channel layout" in one_line(exc)


# ---------------------------------------------------------------------------------------------
# writing safely
# ---------------------------------------------------------------------------------------------
def test_write_refuses_protected_existing_and_bad_targets(tmp_path):
    src = tmp_path / "in.png"
    write_image(src, np.zeros((4, 4)))
    before = src.read_bytes()
    with pytest.raises(OutputError) as exc:
        write_image(src, np.ones((4, 4)), protect=[src])
    assert "is also an input" in one_line(exc)
    link = tmp_path / "link.png"
    os.symlink(src, link)
    with pytest.raises(OutputError):
        write_image(link, np.ones((4, 4)), protect=[src])
    assert src.read_bytes() == before
    with pytest.raises(OutputError) as exc:
        write_image(src, np.ones((4, 4)), overwrite=False)
    assert "--force" in one_line(exc)
    with pytest.raises(OutputError):
        write_image(tmp_path / "x.bmp", np.ones((4, 4)))
    with pytest.raises(OutputError):
        write_image(src / "x.png", np.ones((4, 4)))  # parent is a file
    with pytest.raises(ImageError):
        write_image(tmp_path / "a.jpg", np.ones((4, 4, 4)))  # JPEG has no alpha
    with pytest.raises(InputError):
        write_image(tmp_path / "a.png", np.ones((4, 4)), bits=12)
    with pytest.raises(InputError):
        write_image(tmp_path / "a.exr", np.ones((4, 4)), bits=8)
    with pytest.raises(InputError):
        write_image(tmp_path / "a.png", np.full((4, 4), np.nan))
    with pytest.raises(InputError):
        write_image(tmp_path / "a.png", np.ones((4, 4, 5)))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.png", "link.png"]


@pytest.mark.skipif(not os.path.isdir("/sys") or os.access("/sys", os.W_OK) and os.getuid() != 0,
                    reason="needs an unwritable folder")
def test_unwritable_folder(tmp_path):
    with pytest.raises(OutputError) as exc:
        write_image("/sys/e2e_test_output.png", np.zeros((4, 4)))
    assert "/sys" in one_line(exc)


def test_failed_write_leaves_nothing_behind(tmp_path, monkeypatch):
    target = tmp_path / "out.png"
    write_image(target, np.zeros((4, 4)))
    before = target.read_bytes()

    def boom(*a, **k):
        raise ImageError("simulated failure")

    monkeypatch.setattr(images, "_write_file", boom)
    with pytest.raises(ImageError):
        write_image(target, np.ones((4, 4)))
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["out.png"]


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (Linux)")
@pytest.mark.parametrize("fmt, ext, bits", [("png", ".png", 8), ("png", ".png", 16), ("openexr", ".exr", "half")])
def test_a_full_disk_is_an_error_not_a_truncated_file(fmt, ext, bits):
    """OpenImageIO reports short writes only through geterror() after close; they must fail the write
    (naming the user's path), so that a truncated file is never published."""
    a = np.random.default_rng(0).random((256, 256, 3))
    with pytest.raises(ImageError) as exc:
        images._write_file("/dev/full", fmt, ext, a, bits, False, None, 95, "out" + ext)
    assert one_line(exc).startswith("out" + ext + ": writing failed") and "/dev/full" not in one_line(exc)


def test_no_space_left_is_one_line_from_a_cli(capsys):
    import errno

    from e2e_apps.cli.common import entry

    @entry
    def main(argv):
        raise OSError(errno.ENOSPC, "No space left on device")
    with pytest.raises(SystemExit) as stop:
        main([])
    assert stop.value.code == 2
    assert capsys.readouterr().err.strip().endswith("No space left on device while writing the output; "
                                                     "nothing was written")


def test_batch_writer_is_all_or_nothing(tmp_path):
    with pytest.raises(RuntimeError):
        with BatchWriter() as bw:
            bw.add(tmp_path / "a.png", np.zeros((4, 4)))
            bw.add(tmp_path / "b.png", np.zeros((4, 4)))
            raise RuntimeError("second step failed")
    assert list(tmp_path.iterdir()) == []
    with BatchWriter() as bw:
        bw.add(tmp_path / "a.png", np.zeros((4, 4)))
        with pytest.raises(OutputError):
            bw.add(tmp_path / "a.png", np.zeros((4, 4)))  # same target twice
    assert [p.name for p in tmp_path.iterdir()] == ["a.png"]


def test_written_files_get_the_usual_permissions(tmp_path):
    write_image(tmp_path / "a.png", np.zeros((4, 4)))
    umask = os.umask(0o022)
    os.umask(umask)
    assert stat.S_IMODE((tmp_path / "a.png").stat().st_mode) == 0o666 & ~umask


@pytest.mark.parametrize("colorspace,is_float,expect", [
    ("", False, "srgb"), ("", True, "linear"), ("srgb_rec709_scene", False, "srgb"), ("sRGB", True, "srgb"),
    ("lin_rec709_scene", False, "linear"), ("Linear", False, "linear"), ("scene_linear", False, "linear"),
    ("ACEScg", False, "linear"), ("Raw", False, "linear"), ("Gamma2.2", False, "gamma2.2"),
    ("g22_rec709_scene", False, "gamma2.2"), ("g18_rec709", True, "gamma1.8"), ("Gamma1.0", False, "linear"),
    ("weird-name", False, "srgb"), ("weird-name", True, "linear")])
def test_linear_rule_by_declared_colour_space(colorspace, is_float, expect):
    assert colour.transfer_curve(colorspace, is_float, 0.0) == expect
    if expect.startswith("gamma"):
        g = float(expect[5:])
        assert np.allclose(colour.to_linear(np.float32([0.5]), expect), 0.5 ** g)
