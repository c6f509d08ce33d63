"""Glyph-coverage integrands: anti-aliasing pixels on glyph edges.

Definitions
-----------
* **Glyphs** come from a TrueType/OpenType font, by default matplotlib's bundled DejaVu Sans
  (found with :mod:`matplotlib.font_manager`, nothing is downloaded). The outline
  (:class:`matplotlib.textpath.TextPath`) at an em size of ``size`` pixels, shifted by a sub-pixel
  offset, is rasterised with matplotlib's Agg renderer at ``texels × texels`` texels per pixel;
  each texel holds Agg's anti-aliased area coverage in ``[0, 1]``.
* **Integrand**: pixel ``p`` of a glyph gives ``f_p(u)``, ``u ∈ [0, 1)²`` the position in the
  pixel footprint (``x`` = column, ``y`` = row, row 0 at the top), the bilinear interpolant of
  the pixel's texel tile, periodic over the tile. Its integral is the mean of the tile's texels —
  exactly the pixel's coverage.
* **Edge pixels** only: those with coverage in ``(0.02, 0.98)`` (inside and outside pixels have
  zero error for any pattern).
* **Training draws** a character from ``chars``, an em size uniform in ``sizes`` pixels and a
  sub-pixel offset uniform in ``[0, 1)²`` for each glyph, and up to ``per_glyph`` of its edge
  pixels at random.
"""
import os

import numpy as np
import torch

from ...errors import InputError, check_count
from .base import Integrands, TaskFamily, bilinear, pad_image

__all__ = ["GlyphFamily", "find_font", "glyph_raster", "BUNDLED_FONTS", "DEFAULT_FONT", "TRAIN_CHARS",
           "HELD_OUT_CHARS"]

BUNDLED_FONTS = ("DejaVu Sans", "DejaVu Serif", "DejaVu Sans Mono")  #: shipped with matplotlib
DEFAULT_FONT = "DejaVu Sans"
TRAIN_CHARS = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
HELD_OUT_CHARS = "0123456789&@%$#?!ßæøΩλπ"  #: characters never used in training
EDGE = 0.02  # edge pixels have coverage in (EDGE, 1 - EDGE)


def find_font(font=DEFAULT_FONT):
    """Path of a font given by family name (``"DejaVu Serif"``) or by a ``.ttf``/``.otf`` file.

    Raises :class:`InputError` when it cannot be found (no fallback to another font)."""
    from matplotlib import font_manager

    name = os.fspath(font)
    if name.lower().endswith((".ttf", ".otf", ".ttc")) or os.sep in name:
        if not os.path.isfile(name):
            raise InputError(f"font file {name!r} does not exist (give a .ttf/.otf file or a family such as "
                             f"{BUNDLED_FONTS[0]!r})")
        return name
    try:
        return font_manager.findfont(font_manager.FontProperties(family=name), fallback_to_default=False)
    except ValueError:
        raise InputError(f"font {name!r} not found; bundled: {', '.join(BUNDLED_FONTS)} "
                         f"(or give a .ttf/.otf file)") from None


def glyph_raster(char, font_path, size, offset=(0.0, 0.0), texels=32):
    """Anti-aliased coverage of ``char`` at an em size of ``size`` pixels, shifted by ``offset``
    pixels, with ``texels`` texels per pixel. Returns texel tiles ``(H, W, texels, texels)``
    float64 for an ``H × W``-pixel box around the glyph (one empty pixel of margin); row 0 at
    the top."""
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextPath
    from matplotlib.transforms import Affine2D

    path = TextPath((0, 0), char, size=size, prop=FontProperties(fname=font_path))
    box = path.get_extents()
    w, h = int(np.ceil(box.width + offset[0])) + 2, int(np.ceil(box.height + offset[1])) + 2
    renderer = RendererAgg(w * texels, h * texels, 72)
    gc = renderer.new_gc()
    gc.set_linewidth(0)
    gc.set_antialiased(True)
    move = Affine2D().translate(1 + offset[0] - box.x0, 1 + offset[1] - box.y0).scale(texels)
    renderer.draw_path(gc, path, move, (1.0, 1.0, 1.0, 1.0))
    cover = np.asarray(renderer.buffer_rgba())[..., 3] / 255.0
    return cover.reshape(h, texels, w, texels).transpose(0, 2, 1, 3)


class GlyphFamily(TaskFamily):
    """Coverage integrands of edge pixels of glyphs.

    Parameters
    ----------
    font : str
        Family name (``"DejaVu Sans"``, ``"DejaVu Serif"``, …) or a ``.ttf``/``.otf`` file.
    chars : str
        Characters to draw from (whitespace is dropped; characters the font lacks are refused).
    sizes : (float, float)
        Range of em sizes in pixels.
    texels : int
        Texels per pixel side of the high-resolution raster.
    per_glyph : int
        At most this many edge pixels are taken from one rendered glyph.
    """

    @classmethod
    def from_spec(cls, arg):
        """The family of the spec ``"font[:NAME|FILE]"`` (default :data:`DEFAULT_FONT`)."""
        return cls(arg or DEFAULT_FONT)

    def __init__(self, font=DEFAULT_FONT, chars=TRAIN_CHARS, sizes=(10.0, 24.0), texels=32, per_glyph=8):
        self.font_path = find_font(font)
        if not isinstance(chars, str) or not chars.strip():
            raise InputError(f"chars must be a non-empty string, got {chars!r} (e.g. chars='abc')")
        try:
            lo, hi = (float(s) for s in sizes)
        except (TypeError, ValueError):
            lo = hi = float("nan")
        if not 2 <= lo <= hi <= 512:
            raise InputError(f"sizes must be (low, high) pixels with 2 <= low <= high <= 512, got {sizes!r}")
        self.chars, self.sizes = "".join(c for c in chars if not c.isspace()), (lo, hi)
        from matplotlib.ft2font import FT2Font

        face = FT2Font(self.font_path)
        missing = "".join(c for c in self.chars if face.get_char_index(ord(c)) == 0)
        if missing:
            raise InputError(f"font {font!r} has no glyphs for {missing!r}; choose characters it covers (e.g. 'abc')")
        self.texels = check_count("texels", texels, minimum=2, example=32)
        self.per_glyph = check_count("per_glyph", per_glyph, example=8)
        self.spec = f"font:{font}"

    def tiles(self, count, rng):
        """``count`` edge-pixel texel tiles ``(count, texels, texels)`` from random glyphs."""
        out, tries = [], 0
        while sum(len(t) for t in out) < count:
            char = self.chars[rng.integers(len(self.chars))]
            size, offset = rng.uniform(*self.sizes), rng.random(2)
            tiles = glyph_raster(char, self.font_path, size, offset, self.texels).reshape(-1, self.texels, self.texels)
            cover = tiles.mean((1, 2))
            edge = np.flatnonzero((cover > EDGE) & (cover < 1 - EDGE))
            tries += 1
            if len(edge):
                out.append(tiles[rng.permutation(edge)[: self.per_glyph]])
            elif tries > 20 and not out:
                raise InputError(f"font {self.font_path!r} draws no glyph edges for the characters {self.chars!r}")
        return np.concatenate(out)[:count]

    def draw(self, count, rng):
        """``count`` edge-pixel integrands; references and variances exact for the interpolant."""
        tiles = torch.as_tensor(self.tiles(count, rng))
        padded = pad_image(tiles, wrap_x=True, wrap_y=True)
        mean = tiles.mean((1, 2))
        variance = _bilinear_second_moment(tiles) - mean**2
        return Integrands(lambda u: bilinear(padded, u), mean, variance.clamp(min=0))


def _bilinear_second_moment(tiles):
    """``∫ f²`` of the periodic bilinear interpolant of ``tiles`` ``(T, R, R)``, exactly: on the cell
    between texel centres with corner values ``a b`` (top) and ``c d`` (bottom),
    ``∫∫ f² = (⟨ab, ab⟩ + ⟨cd, cd⟩ + ⟨ab, cd⟩) / 3`` with the 1D form
    ``⟨pq, p'q'⟩ = ∫ (p(1−t) + qt)(p'(1−t) + q't) dt = (pp' + qq')/3 + (pq' + qp')/6``."""
    a, b = tiles, torch.roll(tiles, -1, dims=2)
    c, d = torch.roll(tiles, -1, dims=1), torch.roll(b, -1, dims=1)

    def form(p, q, p2, q2):
        return (p * p2 + q * q2) / 3 + (p * q2 + q * p2) / 6

    return ((form(a, b, a, b) + form(c, d, c, d) + form(a, b, c, d)) / 3).mean((1, 2))
