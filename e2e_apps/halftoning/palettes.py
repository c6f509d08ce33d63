"""Fixed colour palettes: built-ins, hex lists and palette files (GIMP ``.gpl``, ``.hex``, Adobe ``.act``).

:func:`load_palette` turns any of these into a :class:`Palette` (2..256 colours, 8-bit sRGB, in the
order given, which is the order of the indexed PNG's ``PLTE``):

- a built-in name (:func:`palette_names`, ``e2e-halftone --palette list``);
- a list of hex colours, ``"#000000,#ffffff,#ff0000"`` (``#RGB`` or ``#RRGGBB``, the ``#`` optional,
  separated by commas or spaces), or a sequence of such strings or of ``(r, g, b)`` 0..255 triples;
- a file: ``.gpl`` (``GIMP Palette`` header, ``R G B [name]`` lines), ``.hex`` (one ``RRGGBB`` a line,
  as lospec.com exports), ``.act`` (768 bytes of RGB triples, optionally followed by a 2-byte
  big-endian colour count and a 2-byte transparent index).

Duplicate colours are kept (a file's indices stay as they are); dithering uses the first of each.

The e-paper palettes hold the panels' nominal drive colours. Real panels show duller inks; for the
best result measure yours and pass them as a ``.gpl`` file.
"""
import dataclasses
import os
import re

import numpy as np

from ..errors import InputError, quote
from ..names import PALETTES

__all__ = ["Palette", "load_palette", "palette_names", "PALETTE_EXTENSIONS"]

PALETTE_EXTENSIONS = (".gpl", ".hex", ".act")


@dataclasses.dataclass(frozen=True, eq=False)
class Palette:
    """``colours``: uint8 ``(K, 3)`` sRGB, 2 <= K <= 256, in index order; ``name``: where it came from."""

    colours: np.ndarray
    name: str = "custom"

    @property
    def rgb(self):
        """float64 ``(K, 3)`` in ``[0, 1]`` (sRGB-encoded)."""
        return self.colours.astype(np.float64) / 255.0

    def __len__(self):
        return len(self.colours)

    def hex(self):
        return ["#" + "".join(f"{int(c):02x}" for c in row) for row in self.colours]

    def first_index(self):
        """int ``(K,)``: the index of the first colour equal to each colour (duplicates map back)."""
        _, first, inv = np.unique(self.colours, axis=0, return_index=True, return_inverse=True)
        return first[inv.ravel()]


def palette_names():
    """The built-in palette names."""
    return tuple(PALETTES)


def _finish(rows, name, where):
    a = np.asarray(rows, dtype=np.int64).reshape(-1, 3) if len(rows) else np.zeros((0, 3), np.int64)
    if a.size and (a.min() < 0 or a.max() > 255):
        raise InputError(f"{where}: colour components must be 0..255")
    k = len(a)
    if k > 256:
        raise InputError(f"{where}: {k} colours; a palette holds at most 256 (an indexed PNG's limit)")
    if len(np.unique(a, axis=0)) < 2:
        what = "no colours" if k == 0 else "only one distinct colour"
        raise InputError(f"{where}: {what}; a palette needs at least 2 (e.g. --palette '#000000,#ffffff')")
    return Palette(a.astype(np.uint8), name)


_HEX = re.compile(r"^#?([0-9a-fA-F]{3}|[0-9a-fA-F]{6})$")


def _parse_hex(token, where):
    m = _HEX.match(token)
    if not m:
        raise InputError(f"{where}: {quote(token, 40)} is not a hex colour; use #RRGGBB or #RGB (e.g. #ff8000)")
    h = m.group(1)
    if len(h) == 3:
        h = "".join(c * 2 for c in h)
    return [int(h[i:i + 2], 16) for i in (0, 2, 4)]


def _read_gpl(path):
    with open(path, encoding="utf-8-sig", errors="replace") as fh:
        lines = fh.read().splitlines()
    if not lines or lines[0].strip() != "GIMP Palette":
        raise InputError(f"{path}: not a GIMP palette (the first line must be 'GIMP Palette')")
    rows = []
    for no, line in enumerate(lines[1:], start=2):
        s = line.strip()
        if not s or s.startswith("#") or re.match(r"^(Name|Columns)\s*:", s):
            continue
        parts = s.split()
        try:
            rgb = [int(p) for p in parts[:3]]
        except ValueError:
            rgb = []
        if len(rgb) != 3 or not all(0 <= v <= 255 for v in rgb):
            raise InputError(f"{path}: line {no}: expected 'R G B [name]' with R, G, B in 0..255, got {s[:40]!r}")
        rows.append(rgb)
    return rows


def _read_hexfile(path):
    with open(path, encoding="utf-8-sig", errors="replace") as fh:
        lines = fh.read().splitlines()
    rows = []
    for no, line in enumerate(lines, start=1):
        s = line.strip()
        if s:
            rows.append(_parse_hex(s, f"{path}: line {no}"))
    return rows


def _read_act(path):
    with open(path, "rb") as fh:
        data = fh.read(1 << 12)
    if len(data) not in (768, 772):
        raise InputError(f"{path}: an Adobe .act file has 768 or 772 bytes, this one has {len(data)}")
    count = 256
    if len(data) == 772:
        count = int.from_bytes(data[768:770], "big")
        if not 1 <= count <= 256:
            raise InputError(f"{path}: the colour count in the trailer is {count}, expected 1..256")
    return np.frombuffer(data[:768], np.uint8).reshape(256, 3)[:count].astype(np.int64).tolist()


def load_palette(spec):
    """A :class:`Palette` from a built-in name, a hex list, a palette file or an array.

    >>> load_palette("#000,#fff,#ff0000").hex()
    ['#000000', '#ffffff', '#ff0000']
    >>> len(load_palette("pico8"))
    16
    """
    if isinstance(spec, Palette):
        return spec
    if isinstance(spec, os.PathLike):
        spec = os.fspath(spec)
    if isinstance(spec, str):
        s = spec.strip()
        if s.lower() in PALETTES:
            return _finish([_parse_hex(h, s) for h in PALETTES[s.lower()][1]], s.lower(), f"palette {s}")
        ext = os.path.splitext(s)[1].lower()
        if ext in PALETTE_EXTENSIONS or os.path.sep in s or os.path.isfile(s):
            if not os.path.isfile(s):
                raise InputError(f"palette file {s}: no such file")
            reader = {".gpl": _read_gpl, ".hex": _read_hexfile, ".act": _read_act}.get(ext)
            if reader is None:
                raise InputError(f"palette file {s}: unknown format; use .gpl, .hex or .act")
            return _finish(reader(s), os.path.basename(s), f"palette file {s}")
        tokens = [t for t in re.split(r"[,\s]+", s) if t]
        if len(tokens) == 1 and not tokens[0].startswith("#"):
            raise InputError(f"unknown palette {quote(s)}; use a built-in ({', '.join(PALETTES)}), a hex list "
                             f"('#000000,#ffffff') or a .gpl/.hex/.act file")
        return _finish([_parse_hex(t, f"palette {quote(s)}") for t in tokens], "custom", f"palette {quote(s)}")
    if isinstance(spec, np.ndarray) and np.issubdtype(spec.dtype, np.number):
        a = np.asarray(spec)
        if a.ndim != 2 or a.shape[1] != 3:
            raise InputError(f"a palette array must have shape (K, 3), got {a.shape}")
        if np.issubdtype(a.dtype, np.floating):
            if not (np.isfinite(a).all() and a.min() >= 0 and a.max() <= 1):
                raise InputError("a float palette array must hold values in [0, 1] (sRGB)")
            a = np.rint(a * 255)
        return _finish(a.tolist(), "custom", "palette array")
    if isinstance(spec, (list, tuple)):
        rows = [_parse_hex(c, "palette") if isinstance(c, str) else list(c) for c in spec]
        if any(len(r) != 3 for r in rows):
            raise InputError("palette entries must be hex strings or (r, g, b) triples in 0..255")
        return _finish(rows, "custom", "palette")
    raise InputError(f"palette must be a name, hex list, file or (K, 3) array, got {type(spec).__name__}")
