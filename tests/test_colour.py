"""Colour management and colour measures: an ICC-tagged Display P3 image made here, its conversion
to linear sRGB (against littlecms and the known matrix), 16-bit precision, the CLI, bad profiles,
OKLab and the blurred CIEDE2000."""
import struct

import numpy as np
import pytest

from clitools import assert_clean_failure, listing, run

from e2e_apps.cli.halftone import main
from e2e_apps.errors import ImageError
from e2e_apps.halftoning.colour import blurred_ciede2000, oklab, opponent
from e2e_apps.io.icc import read_profile, srgb_profile_bytes
from e2e_apps.io.colour import linear_to_srgb, srgb_to_linear
from e2e_apps.io.images import read_header, read_image

BRADFORD = np.array([[0.8951, 0.2664, -0.1614], [-0.7502, 1.7135, 0.0367], [0.0389, -0.0685, 1.0296]])
D50 = np.array([0.9642, 1.0, 0.8249])
P3_TO_SRGB = np.array([[1.2249, -0.2247, 0.0], [-0.0420, 1.0419, 0.0], [-0.0197, -0.0786, 1.0979]])


def _s15(v):
    return struct.pack(">i", int(round(v * 65536)))


def _rgb_to_xyz(primaries, white):
    xyz = np.array([[x / y, 1.0, (1 - x - y) / y] for x, y in primaries]).T
    w = np.array([white[0] / white[1], 1.0, (1 - white[0] - white[1]) / white[1]])
    return xyz * np.linalg.solve(xyz, w), w


def _xyz(v):
    return b"XYZ \0\0\0\0" + b"".join(_s15(c) for c in v)


def _mluc(text):
    t = text.encode("utf-16-be")
    return b"mluc\0\0\0\0" + struct.pack(">II", 1, 12) + b"enUS" + struct.pack(">II", len(t), 28) + t


def _icc(space, tags):
    """An ICC v4 display profile of colour space ``space`` (``b"RGB "`` or ``b"GRAY"``) holding ``tags``,
    a list of (signature, data)."""
    offset = 128 + 4 + 12 * len(tags)
    table, blob = b"", b""
    for sig, data in tags:
        data += b"\0" * (-len(data) % 4)
        table += sig + struct.pack(">II", offset + len(blob), len(data))
        blob += data
    body = struct.pack(">I", len(tags)) + table + blob
    header = (struct.pack(">I", 128 + len(body)) + b"\0\0\0\0" + bytes([4, 0x30, 0, 0]) + b"mntr" + space + b"XYZ "
              + struct.pack(">6H", 2024, 1, 1, 0, 0, 0) + b"acsp" + b"\0" * 28
              + b"".join(_s15(c) for c in D50) + b"\0" * 48)
    assert len(header) == 128
    return header + body


def p3_profile():
    """An ICC v4 Display P3 profile (matrix/TRC, sRGB tone curve as ``para`` type 3)."""
    m, white = _rgb_to_xyz([(0.680, 0.320), (0.265, 0.690), (0.150, 0.060)], (0.3127, 0.3290))
    lms_s, lms_d = BRADFORD @ white, BRADFORD @ D50
    chad = np.linalg.inv(BRADFORD) @ np.diag(lms_d / lms_s) @ BRADFORD
    col = chad @ m  # colorants adapted to D50
    trc = b"para\0\0\0\0" + struct.pack(">HH", 3, 0) + b"".join(
        _s15(c) for c in (2.4, 1 / 1.055, 0.055 / 1.055, 1 / 12.92, 0.04045))
    return _icc(b"RGB ", [(b"desc", _mluc("Display P3 (test)")), (b"cprt", _mluc("public domain")),
                          (b"wtpt", _xyz(D50)), (b"rXYZ", _xyz(col[:, 0])), (b"gXYZ", _xyz(col[:, 1])),
                          (b"bXYZ", _xyz(col[:, 2])), (b"rTRC", trc), (b"gTRC", trc), (b"bTRC", trc),
                          (b"chad", b"sf32\0\0\0\0" + b"".join(_s15(c) for c in chad.ravel()))])


def grey_profile(gamma):
    """An ICC v4 GRAY profile whose kTRC is the pure power ``gamma`` (a ``curv`` with one entry)."""
    return _icc(b"GRAY", [(b"desc", _mluc(f"Gray gamma {gamma}")), (b"cprt", _mluc("public domain")),
                          (b"wtpt", _xyz(D50)),
                          (b"kTRC", b"curv\0\0\0\0" + struct.pack(">IH", 1, int(round(gamma * 256))))])


def write_tagged(path, array_u16, icc):
    """A 16-bit PNG or TIFF with an embedded ICC profile (OpenImageIO writes it; libpng refuses
    profiles it finds malformed or of the wrong colour space, TIFF takes any bytes)."""
    import OpenImageIO as oiio

    h, w, c = array_u16.shape
    spec = oiio.ImageSpec(w, h, c, oiio.UINT16)
    spec.attribute("ICCProfile", oiio.TypeDesc(f"uint8[{len(icc)}]"), np.frombuffer(icc, np.uint8))
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(np.ascontiguousarray(array_u16))
    out.close()


def test_p3_profile_parses_to_the_known_matrix():
    prof = read_profile(p3_profile())
    assert prof.space == "RGB" and prof.matrix_shaper and not prof.is_srgb
    assert "Display P3" in prof.description
    assert np.abs(prof.matrix - P3_TO_SRGB).max() < 2e-3
    assert np.abs(prof.matrix.sum(axis=1) - 1).max() < 1e-3  # white stays white
    srgb = read_profile(srgb_profile_bytes())
    assert srgb.is_srgb and srgb.matrix_shaper


def test_conversion_agrees_with_littlecms():
    from PIL import Image, ImageCms

    rng = np.random.default_rng(0)
    u8 = rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)
    import io

    src = ImageCms.ImageCmsProfile(io.BytesIO(p3_profile()))
    t = ImageCms.buildTransform(src, ImageCms.createProfile("sRGB"), "RGB", "RGB",
                                renderingIntent=ImageCms.Intent.RELATIVE_COLORIMETRIC)
    ref = np.asarray(ImageCms.applyTransform(Image.fromarray(u8), t), dtype=np.float64)
    lin = read_profile(p3_profile()).to_linear_srgb(u8 / 255.0)
    mine = linear_to_srgb(np.clip(lin.astype(np.float64), 0, 1)) * 255
    diff = np.abs(mine - ref)
    assert diff.max() <= 2.5 and diff.mean() < 0.7  # littlecms works at 8 bits (and interpolates)


def test_tagged_16_bit_png_is_converted_with_full_precision(tmp_path):
    ramp = np.linspace(0, 65535, 4096).round().astype(np.uint16)
    img = np.zeros((4, 4096, 3), np.uint16)
    img[0, :, 1] = ramp  # a P3 green ramp
    img[1] = ramp[:, None]  # a grey ramp
    img[2, :, 0] = 65535  # P3 red
    write_tagged(tmp_path / "p3.png", img, p3_profile())
    lin, info = read_image(tmp_path / "p3.png")
    assert info.transfer == "icc" and info.icc is not None and any("converted to sRGB" in n for n in info.notes)
    assert np.abs(lin[2, 0] - P3_TO_SRGB[:, 0]).max() < 3e-3  # unclipped: R > 1, G and B < 0
    assert lin[2, 0, 0] > 1.2 and lin[2, 0, 1] < -0.03
    assert np.abs(lin[1] - srgb_to_linear(ramp / 65535.0)[:, None]).max() < 2e-3  # grey stays grey
    green = lin[0, :, 1]
    assert np.all(np.diff(green) > 0) and len(np.unique(green)) == 4096  # 16-bit precision, not 8
    raw, info_raw = read_image(tmp_path / "p3.png", icc=False)
    assert info_raw.transfer == "srgb" and np.abs(raw[2, 0] - [1, 0, 0]).max() < 1e-6
    stored, _ = read_image(tmp_path / "p3.png", linear=False)
    assert np.array_equal(np.rint(stored * 65535).astype(np.uint16), img)


def test_grey_profile(tmp_path):
    prof = read_profile(grey_profile(1.8))
    assert prof.space == "GRAY" and prof.matrix is None and prof.matrix_shaper and not prof.is_srgb
    ramp = np.linspace(0, 65535, 256).round().astype(np.uint16)
    write_tagged(tmp_path / "g.png", np.repeat(ramp[None, :, None], 2, axis=0), grey_profile(1.8))
    lin, info = read_image(tmp_path / "g.png")
    assert lin.shape == (2, 256) and info.transfer == "icc"
    g = round(1.8 * 256) / 256  # the curv tag stores the exponent as u8Fixed8
    assert np.abs(lin[0] - (ramp / 65535.0) ** g).max() < 1e-6


def test_srgb_tagged_images_are_read_as_before(tmp_path):
    rng = np.random.default_rng(1)
    img = rng.integers(0, 65536, (8, 8, 3)).astype(np.uint16)
    write_tagged(tmp_path / "s.png", img, srgb_profile_bytes())
    lin, info = read_image(tmp_path / "s.png")
    assert info.transfer == "srgb" and info.icc is None
    assert np.abs(lin - srgb_to_linear(img / 65535.0)).max() < 1e-6


def test_cli_honours_the_profile(tmp_path, capsys):
    colour = np.array([0.9, 0.3, 0.2])  # a P3 orange-red inside sRGB's gamut, stored values
    img = np.broadcast_to(np.rint(colour * 65535).astype(np.uint16), (64, 64, 3)).copy()
    write_tagged(tmp_path / "p3.png", img, p3_profile())
    want = np.clip(read_profile(p3_profile()).to_linear_srgb(colour[None, None])[0, 0], 0, 1)
    args = ["--mask", "void-and-cluster", "--size", "32", "-q"]
    assert run(main, [tmp_path / "p3.png", "-o", tmp_path / "icc.png", *args], capsys)[0] == 0
    assert run(main, [tmp_path / "p3.png", "-o", tmp_path / "raw.png", "--no-icc", *args], capsys)[0] == 0
    out, info = read_image(tmp_path / "icc.png")
    assert info.colorspace.lower().startswith("srgb")  # tagged sRGB, the space of the codes
    assert np.abs(out.reshape(-1, 3).mean(axis=0) - want).max() < 0.01
    raw, _ = read_image(tmp_path / "raw.png")
    assert np.abs(raw.reshape(-1, 3).mean(axis=0) - srgb_to_linear(colour)).max() < 0.01
    assert np.abs(want - srgb_to_linear(colour)).max() > 0.05  # the two differ visibly
    rc, _, _ = run(main, [tmp_path / "p3.png", "-o", tmp_path / "pal.png", "--palette", "pico8", "-q"], capsys)
    assert rc == 0


def test_unreadable_profile(tmp_path, capsys):
    img = np.full((8, 8, 3), 30000, np.uint16)
    junk = b"\0\0\2\0" + b"not a profile" * 60
    write_tagged(tmp_path / "junk.tif", img, junk)
    no_curves = bytearray(p3_profile())  # a valid header, but the tag table lists only 'desc'
    no_curves[128:132] = struct.pack(">I", 1)
    write_tagged(tmp_path / "nocurves.png", img, bytes(no_curves))
    for name in ("junk.tif", "nocurves.png"):
        with pytest.raises(ImageError, match="embedded ICC profile"):
            read_header(tmp_path / name)
        before = listing(tmp_path)
        rc, _, err = run(main, [tmp_path / name, "-o", tmp_path / "out.png"], capsys)
        assert_clean_failure(rc, err, tmp_path, before)
        assert "--no-icc" in err
    assert run(main, [tmp_path / "junk.tif", "-o", tmp_path / "out.png", "--no-icc", "-q"], capsys)[0] == 0
    stored, info = read_image(tmp_path / "junk.tif", linear=False)  # stored values need no profile
    assert stored.shape == (8, 8, 3) and any(n.startswith("unreadable ICC profile ignored") for n in info.notes)


def test_profile_of_another_space_is_refused_unless_ignored(tmp_path):
    from PIL import ImageCms

    lab = ImageCms.ImageCmsProfile(ImageCms.createProfile("LAB")).tobytes()
    write_tagged(tmp_path / "lab.tif", np.full((4, 4, 3), 1000, np.uint16), lab)
    with pytest.raises(ImageError, match="is for Lab.*--no-icc"):
        read_image(tmp_path / "lab.tif")
    _, info = read_image(tmp_path / "lab.tif", icc=False)
    assert info.transfer == "srgb"
    _, info = read_image(tmp_path / "lab.tif", linear=False)  # stored values need no profile
    assert any("ignored" in n for n in info.notes)


def test_oklab_and_opponent_reference_values():
    assert np.allclose(oklab([1.0, 1.0, 1.0]), [1.0, 0.0, 0.0], atol=1e-4)
    assert np.allclose(oklab([1.0, 0.0, 0.0]), [0.627955, 0.224863, 0.125846], atol=1e-4)  # Ottosson's table
    o = opponent(np.eye(3))
    assert np.allclose(o[:, 0], [0.2126, 0.7152, 0.0722]) and np.allclose(opponent([0.5, 0.5, 0.5])[1:], 0)


def test_blurred_ciede2000():
    rng = np.random.default_rng(2)
    img = rng.random((40, 40, 3))
    assert blurred_ciede2000(img, img) == 0.0
    grey = np.full((40, 40, 3), 0.5)
    # a fine 50 % black/white checkerboard emits the light of linear 0.5, not of sRGB 0.5
    board = np.indices((40, 40)).sum(axis=0) % 2
    board = np.repeat(board[..., None], 3, axis=-1).astype(float)
    light = np.full((40, 40, 3), float(linear_to_srgb(0.5)))
    assert blurred_ciede2000(board, light) < 0.6 < 5 < blurred_ciede2000(board, grey)
