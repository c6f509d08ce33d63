"""Palettes: parsing (built-ins, hex lists, .gpl, .hex, .act), ordered dithering to a palette (tone,
colours used, the 2-level equivalence), the indexed PNG round trip, and the CLI's bad inputs."""
import numpy as np
import pytest
from PIL import Image

from clitools import assert_clean_failure, listing, run

from e2e_apps.cli.halftone import main
from e2e_apps.errors import InputError
from e2e_apps.halftoning import halftone, palette_indices, void_and_cluster
from e2e_apps.halftoning.palettes import load_palette, palette_names
from e2e_apps.names import PALETTES
from e2e_apps.io.colour import srgb_to_linear
from e2e_apps.io.images import read_image, write_image, write_indexed


@pytest.fixture(scope="module")
def vac32():
    return void_and_cluster(32, seed=1)


# ---------------------------------------------------------------------------------------------
# parsing
# ---------------------------------------------------------------------------------------------
def test_builtins():
    for name in ("bw", "gameboy", "cga", "ega", "pico8", "websafe", "epaper-bwr", "epaper-7"):
        assert name in palette_names()
    sizes = {name: len(load_palette(name)) for name in PALETTES}
    assert sizes["bw"] == 2 and sizes["pico8"] == 16 and sizes["cga"] == 16 and sizes["ega"] == 64
    assert sizes["websafe"] == 216 and sizes["epaper-7"] == 7 and sizes["epaper-bwr"] == 3
    p = load_palette("PICO8")
    assert p.hex()[:3] == ["#000000", "#1d2b53", "#7e2553"] and p.colours.dtype == np.uint8
    for name in PALETTES:  # built-ins have no duplicates
        assert len(np.unique(load_palette(name).colours, axis=0)) == sizes[name]


def test_hex_lists():
    assert load_palette("#000000,#ffffff,#ff0000").hex() == ["#000000", "#ffffff", "#ff0000"]
    assert load_palette("#000, #FFF  #f80").hex() == ["#000000", "#ffffff", "#ff8800"]
    assert load_palette("000000,ffffff").hex() == ["#000000", "#ffffff"]
    assert load_palette(["#102030", (1, 2, 3)]).colours.tolist() == [[16, 32, 48], [1, 2, 3]]
    assert load_palette(np.array([[0.0, 0, 0], [1, 0.5, 0]])).colours.tolist() == [[0, 0, 0], [255, 128, 0]]


@pytest.mark.parametrize("spec, words", [
    ("#00000g,#ffffff", "not a hex colour"), ("#12345,#ffffff", "not a hex colour"),
    ("#ffffff", "only one distinct colour"), ("#abc,#aabbcc", "only one distinct colour"),
    ("nosuch", "unknown palette"), ("abc", "unknown palette"),
    (",".join(f"#{i:06x}" for i in range(257)), "at most 256"),
])
def test_bad_specs(spec, words):
    with pytest.raises(InputError, match=words):
        load_palette(spec)


def test_gpl_file(tmp_path):
    f = tmp_path / "p.gpl"
    f.write_text("GIMP Palette\nName: test\nColumns: 4\n# a comment\n  0   0   0\tBlack\n255 255 255 White\n"
                 "\n255 128 0 Orange\n")
    p = load_palette(f)
    assert p.colours.tolist() == [[0, 0, 0], [255, 255, 255], [255, 128, 0]] and p.name == "p.gpl"
    bad = tmp_path / "bad.gpl"
    bad.write_text("GIMP Palette\n0 0 0\n255 300 0 Nope\n")
    with pytest.raises(InputError, match="line 3"):
        load_palette(bad)
    nohead = tmp_path / "nohead.gpl"
    nohead.write_text("0 0 0\n255 255 255\n")
    with pytest.raises(InputError, match="GIMP Palette"):
        load_palette(nohead)


def test_hex_file(tmp_path):
    f = tmp_path / "p.hex"
    f.write_text("000000\nFFFFFF\r\n#ff0000\n\n")
    assert load_palette(f).hex() == ["#000000", "#ffffff", "#ff0000"]
    f.write_text("000000\nzzzzzz\n")
    with pytest.raises(InputError, match="line 2"):
        load_palette(f)


def test_act_file(tmp_path):
    cols = np.zeros((256, 3), np.uint8)
    cols[:5] = [[0, 0, 0], [255, 255, 255], [255, 0, 0], [0, 255, 0], [0, 0, 255]]
    full = tmp_path / "full.act"
    full.write_bytes(cols.tobytes())
    p = load_palette(full)
    assert len(p) == 256 and p.colours[:5].tolist() == cols[:5].tolist()
    assert p.first_index()[200] == 0  # unused black entries map to the first black
    counted = tmp_path / "counted.act"
    counted.write_bytes(cols.tobytes() + (5).to_bytes(2, "big") + (0xFFFF).to_bytes(2, "big"))
    assert load_palette(counted).colours.tolist() == cols[:5].tolist()
    short = tmp_path / "short.act"
    short.write_bytes(cols.tobytes()[:700])
    with pytest.raises(InputError, match="768 or 772 bytes"):
        load_palette(short)
    with pytest.raises(InputError, match="no such file"):
        load_palette(tmp_path / "missing.act")


# ---------------------------------------------------------------------------------------------
# ordered dithering to a palette
# ---------------------------------------------------------------------------------------------
def test_flat_patches_keep_their_light(vac32):
    """Inside the palette's gamut the mean linear colour of a patch (whole mask tiles) is the input's."""
    pal = load_palette("pico8")
    lin_pal = srgb_to_linear(pal.rgb)
    rng = np.random.default_rng(3)
    weights = rng.dirichlet(np.ones(4), size=12)  # mixes of 4 random palette colours: inside the hull
    picks = [rng.choice(16, 4, replace=False) for _ in range(12)]
    for w, k in zip(weights, picks):
        target = w @ lin_pal[k]
        img = np.broadcast_to(np.linspace(0, 1, 2)[0] * 0 + target, (64, 64, 3)).astype(np.float32)
        from e2e_apps.io.colour import linear_to_srgb

        ind, _ = palette_indices(linear_to_srgb(img), pal, mask=vac32)
        mean = lin_pal[ind].reshape(-1, 3).mean(axis=0)
        assert np.abs(mean - target).max() < 2.5e-3, (target, mean)
        assert len(np.unique(ind)) <= 4  # one simplex: at most 4 colours


def test_prefilter_is_the_binomial_of_the_light(vac32):
    """Ordered mixing dithers the 3x3 binomial filter of each pixel's light (edges repeated): the
    same picks as dithering that filtered image unfiltered. A palette on a line ('bw') is never
    filtered, and a patch of colour noise keeps its mean light."""
    from scipy.ndimage import convolve

    from e2e_apps.halftoning.dither import _decode_table, _mixer

    rng = np.random.default_rng(5)
    img = rng.random((48, 40, 3)).astype(np.float32)
    k = np.outer([1, 2, 1], [1, 2, 1]) / 16.0
    filtered = np.stack([convolve(img[..., c].astype(np.float64), k, mode="nearest") for c in range(3)], -1)
    dec = _decode_table(False)  # values are linear light: the filter acts on them as given
    for name in ("pico8", "epaper-7"):
        mixer = _mixer(load_palette(name), False)[0]
        same = mixer.dither(img, vac32, dec) == mixer.dither(filtered.astype(np.float32), vac32, dec, prefilter=False)
        assert same.mean() > 0.999, name
        assert not np.array_equal(mixer.dither(img, vac32, dec), mixer.dither(img, vac32, dec, prefilter=False))
    noisy = np.clip(0.5 + 0.15 * rng.standard_normal((64, 64, 3)), 0, 1).astype(np.float32)
    dec = _decode_table(True)
    bw = _mixer(load_palette("bw"), True)[0]
    assert np.array_equal(bw.dither(noisy, vac32, dec), bw.dither(noisy, vac32, dec, prefilter=False))
    pal = load_palette("pico8")
    ind, _ = palette_indices(noisy, pal, mask=vac32)
    lin = srgb_to_linear(noisy.astype(np.float64)).reshape(-1, 3).mean(axis=0)
    assert np.abs(srgb_to_linear(pal.rgb)[ind].reshape(-1, 3).mean(axis=0) - lin).max() < 0.01


def test_black_white_palette_is_the_two_level_halftone(vac32):
    ramp = np.tile(np.linspace(0, 1, 256, dtype=np.float32), (64, 1))
    two = halftone(ramp, mask=vac32)
    for linear in (True, False):
        two = halftone(ramp, mask=vac32, linear=linear)
        pal = halftone(ramp, mask=vac32, palette="bw", linear=linear)
        assert pal.shape == (64, 256, 3)
        assert (pal[..., 0] == two).mean() > 0.999


def test_palette_output_and_determinism(vac32):
    rng = np.random.default_rng(0)
    img = rng.random((40, 50, 3)).astype(np.float32)
    out = halftone(img, palette="epaper-7", mask=vac32)
    allowed = {tuple(c) for c in load_palette("epaper-7").colours.tolist()}
    assert {tuple(c) for c in np.rint(out.reshape(-1, 3) * 255).astype(int).tolist()} <= allowed
    assert np.array_equal(out, halftone(img, palette="epaper-7", mask=vac32))
    rgba = np.concatenate([img, rng.random((40, 50, 1)).astype(np.float32)], axis=-1)
    out4 = halftone(rgba, palette="epaper-7", mask=vac32)
    assert out4.shape == (40, 50, 4) and np.array_equal(out4[..., 3], rgba[..., 3])
    grey = halftone(img[..., 0], palette="gameboy", mask=vac32)
    assert grey.shape == (40, 50, 3)
    for pal in ("#ff0000,#0000ff", "#000,#f00,#0f0", "websafe", "cga"):  # collinear, flat, grids
        assert halftone(img, palette=pal, mask=vac32).shape == (40, 50, 3)
    with pytest.raises(InputError, match="exclude"):
        halftone(img, palette="bw", levels=4)
    with pytest.raises(InputError, match="needs a palette"):
        halftone(img, method="nearest")


def test_out_of_gamut_colours_keep_luminance(vac32):
    """A colour photo on a black/white palette keeps its tones: the projection favours luminance."""
    lin = np.array([[0.8, 0.1, 0.1], [0.1, 0.6, 0.1], [0.1, 0.1, 0.9]])
    from e2e_apps.io.colour import linear_to_srgb

    for c in lin:
        img = np.broadcast_to(linear_to_srgb(c).astype(np.float32), (64, 64, 3))
        ind, _ = palette_indices(img, "bw", mask=vac32)
        y = float(c @ [0.2126, 0.7152, 0.0722])
        assert abs(ind.mean() - y) < 0.1


def test_nearest_and_diffused_palettes(vac32):
    img = np.random.default_rng(1).random((30, 30, 3)).astype(np.float32)
    near, _ = palette_indices(img, "pico8", "nearest")
    assert near.shape == (30, 30) and near.max() < 16
    white = palette_indices(np.ones((4, 4, 3), np.float32), "pico8", "nearest")[0]
    assert (white == 7).all()  # #fff1e8 is pico8's lightest colour
    for method in ("floyd-steinberg", "atkinson"):
        assert palette_indices(img, "pico8", method)[0].max() < 16
    with pytest.raises(InputError, match="applies to method='ordered'"):
        palette_indices(img, "pico8", "stucki", mask=vac32)


# ---------------------------------------------------------------------------------------------
# indexed PNG
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name, bits", [("bw", 1), ("gameboy", 2), ("pico8", 4), ("ega", 8), ("epaper-7", 4)])
def test_indexed_png_round_trip(tmp_path, vac32, name, bits):
    img = np.random.default_rng(2).random((33, 47, 3)).astype(np.float32)
    ind, pal = palette_indices(img, name, mask=vac32)
    path = tmp_path / f"{name}.png"
    write_indexed(path, ind, pal.colours)
    data = path.read_bytes()
    assert data[24] == bits and data[25] == 3 and b"PLTE" in data and b"sRGB" in data
    with Image.open(path) as im:
        assert im.mode == "P"
        assert np.array_equal(np.asarray(im), ind)
        assert np.array_equal(np.asarray(im.getpalette()[:3 * len(pal)]).reshape(-1, 3), pal.colours)
    back, _ = read_image(path, linear=False)  # OpenImageIO expands the palette
    assert np.array_equal(np.rint(back * 255).astype(np.uint8), pal.colours[ind])


def test_compact_png_round_trip(tmp_path):
    rng = np.random.default_rng(5)
    for levels, bits, ctype in ((2, 1, 0), (4, 2, 0), (16, 4, 0), (3, 8, 0)):
        a = (rng.integers(0, levels, (20, 30)) / (levels - 1)).astype(np.float32)
        write_image(tmp_path / "g.png", a, compact=True)
        data = (tmp_path / "g.png").read_bytes()
        assert (data[24], data[25]) == (bits, ctype)
        assert np.array_equal(np.rint(read_image(tmp_path / "g.png", linear=False)[0] * 255), np.rint(a * 255))
    rgb = rng.integers(0, 2, (20, 30, 3)).astype(np.float32)
    write_image(tmp_path / "c.png", rgb, compact=True)
    assert (tmp_path / "c.png").read_bytes()[25] == 3
    assert np.array_equal(read_image(tmp_path / "c.png", linear=False)[0], rgb)
    many = rng.random((20, 30, 3)).astype(np.float32)  # > 256 colours: ordinary RGB
    write_image(tmp_path / "m.png", many, compact=True)
    assert (tmp_path / "m.png").read_bytes()[25] == 2


# ---------------------------------------------------------------------------------------------
# the CLI
# ---------------------------------------------------------------------------------------------
@pytest.fixture()
def photo(tmp_path):
    from skimage import data

    p = tmp_path / "photo.png"
    write_image(p, data.astronaut()[::8, ::8])
    return p


def test_cli_palette_writes_indexed_png(photo, tmp_path, capsys):
    for method in ("ordered", "floyd-steinberg", "nearest"):
        dst = tmp_path / f"{method}.png"
        rc, out, err = run(main, [photo, "-o", dst, "--palette", "pico8", "--method", method], capsys)
        assert rc == 0 and err == "" and "palette pico8" in out
        with Image.open(dst) as im:
            assert im.mode == "P" and np.asarray(im).max() < 16
            assert np.array_equal(np.asarray(im.getpalette()[:48]).reshape(16, 3), load_palette("pico8").colours)
    rc, _, _ = run(main, [photo, "-o", tmp_path / "p.tif", "--palette", "bw"], capsys)
    assert rc == 0 and read_image(tmp_path / "p.tif", linear=False)[0].shape == (64, 64, 3)
    rc, out, _ = run(main, ["--palette", "list"], capsys)
    assert rc == 0 and "epaper-7" in out and "pico8" in out
    rc, out, _ = run(main, ["--method", "list"], capsys)
    assert rc == 0 and "sierra-lite" in out and "ordered" in out


def test_cli_two_levels_is_one_bit(photo, tmp_path, capsys):
    from skimage import data

    grey = tmp_path / "grey.png"
    write_image(grey, data.camera()[::4, ::4])
    rc, _, _ = run(main, [grey, "-o", tmp_path / "g.png", "--mask", "void-and-cluster", "--size", "32"], capsys)
    assert rc == 0 and (tmp_path / "g.png").read_bytes()[24:26] == bytes([1, 0])


@pytest.mark.parametrize("spec", ["bad.gpl", "#12345g,#ffffff", "#777777", "big.hex", "nosuch", "missing.gpl"])
def test_cli_bad_palettes(photo, tmp_path, capsys, spec):
    (tmp_path / "bad.gpl").write_text("GIMP Palette\n0 0 0\nnot a colour\n")
    (tmp_path / "big.hex").write_text("\n".join(f"{i:06x}" for i in range(300)))
    arg = str(tmp_path / spec) if spec.endswith((".gpl", ".hex")) else spec
    before = listing(tmp_path)
    rc, _, err = run(main, [photo, "-o", tmp_path / "out.png", "--palette", arg], capsys)
    assert_clean_failure(rc, err, tmp_path, before)


@pytest.mark.parametrize("argv", [["--palette", "bw", "--levels", "4"], ["--method", "nearest"],
                                  ["--method", "bogus"], ["--method", "stucki", "--mask", "bayer"]])
def test_cli_bad_combinations(photo, tmp_path, capsys, argv):
    before = listing(tmp_path)
    rc, _, err = run(main, [photo, "-o", tmp_path / "out.png", *argv], capsys)
    assert_clean_failure(rc, err, tmp_path, before)


@pytest.mark.parametrize("name", ["pico8", "bw", "websafe"])
def test_saved_mixer_tables_give_the_same_mixer(tmp_path, monkeypatch, vac32, name):
    from e2e_apps.halftoning import mixing

    monkeypatch.setattr(mixing, "TABLES_DIR", tmp_path)
    pal = load_palette(name)
    first = np.unique(pal.first_index())
    lin = srgb_to_linear(pal.colours[first].astype(np.float64) / 255)
    built = mixing.Mixer(lin, first)
    assert not built.tables_file.exists()
    built.save_tables()
    read = mixing.Mixer(lin, first)
    assert read.tables_file == built.tables_file
    for table in mixing._TABLES:
        assert np.array_equal(getattr(read, table), getattr(built, table)), table
    img = np.random.default_rng(3).random((40, 50, 3)).astype(np.float32)
    decode = np.linspace(0, 1, 4096)
    assert np.array_equal(read.dither(img, vac32, decode), built.dither(img, vac32, decode))
    other = mixing.Mixer(lin[::-1].copy(), first[::-1].copy())  # another palette: its own tables
    assert other.tables_file != built.tables_file


def test_unreadable_mixer_tables_are_rebuilt(tmp_path, monkeypatch):
    from e2e_apps.halftoning import mixing

    monkeypatch.setattr(mixing, "TABLES_DIR", tmp_path)
    lin = srgb_to_linear(load_palette("cga").colours.astype(np.float64) / 255)
    index = np.arange(len(lin))
    fresh = mixing.Mixer(lin, index)
    fresh.tables_file.write_bytes(b"PK\x03\x04 truncated")
    again = mixing.Mixer(lin, index)
    assert np.array_equal(again.proj, fresh.proj) and np.array_equal(again.start, fresh.start)
