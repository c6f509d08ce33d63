"""Dots as vector graphics: SVG circles and PDF, one unit per input pixel.

Both formats keep the dots in the given order (the pen order after ``--order tsp``). Coordinates are
pixels, ``x`` = column, ``y`` = row, origin top-left; the page is ``W × H`` units (SVG ``px``, PDF
points). A PDF dot is a zero-length line with round caps, which the PDF specification draws as a
filled disc of the line width: two numbers per dot, and every viewer draws it the same way.

>>> import numpy as np
>>> svg = svg_bytes(np.array([[1.5, 2.0]]), np.array([0.5]), (4, 8)).decode()
>>> '<circle cx="1.5" cy="2" r="0.5"/>' in svg
True
"""
import zlib

import numpy as np

from .outputs import atomic_write
from ..errors import InputError

__all__ = ["svg_bytes", "pdf_bytes", "write_dots", "VECTOR_FORMATS"]

VECTOR_FORMATS = (".svg", ".pdf")


def _check(points, radii, shape):
    p = np.asarray(points, dtype=np.float64)
    r = np.broadcast_to(np.asarray(radii, dtype=np.float64), (len(p),))
    if p.ndim != 2 or p.shape[1] != 2 or not np.all(np.isfinite(p)) or not np.all(np.isfinite(r)) or (r < 0).any():
        raise InputError(f"dots must be finite points (N, 2) with radii (N,) >= 0, got {np.shape(points)}")
    h, w = int(shape[0]), int(shape[1])
    if h <= 0 or w <= 0:
        raise InputError(f"page shape must be (H, W) > 0, got {tuple(shape)}")
    return p, r, h, w


def _num(v):
    return f"{v:.3f}".rstrip("0").rstrip(".")


def svg_bytes(points, radii, shape, invert=False):
    """An SVG document ``W × H`` px: a paper rectangle and one ``<circle>`` per dot (black on white,
    or white on black with ``invert``). ``points`` ``(N, 2)`` and ``radii`` ``(N,)`` in pixels."""
    p, r, h, w = _check(points, radii, shape)
    paper, ink = ("black", "white") if invert else ("white", "black")
    circles = "\n".join(f'<circle cx="{_num(x)}" cy="{_num(y)}" r="{_num(rr)}"/>' for (x, y), rr in zip(p, r))
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}px" height="{h}px" viewBox="0 0 {w} {h}">\n'
            f'<rect width="{w}" height="{h}" fill="{paper}"/>\n<g fill="{ink}" stroke="none">\n{circles}\n</g>\n'
            f'</svg>\n').encode()


def pdf_bytes(points, radii, shape, invert=False):
    """A one-page PDF ``W × H`` pt (one point per pixel) with the dots as filled discs."""
    p, r, h, w = _check(points, radii, shape)
    paper, ink = ("0", "1") if invert else ("1", "0")
    ops = [f"{paper} g 0 0 {w} {h} re f {ink} G 1 J"]
    ops += [f"{_num(2 * rr)} w {_num(x)} {_num(h - y)} m {_num(x)} {_num(h - y)} l S"
            for (x, y), rr in zip(p, r) if rr > 0]
    stream = zlib.compress("\n".join(ops).encode(), 9)
    objects = [b"<< /Type /Catalog /Pages 2 0 R >>",
               b"<< /Type /Pages /Kids [3 0 R] /Count 1 >>",
               f"<< /Type /Page /Parent 2 0 R /MediaBox [0 0 {w} {h}] /Contents 4 0 R /Resources << >> >>".encode(),
               f"<< /Length {len(stream)} /Filter /FlateDecode >>\nstream\n".encode() + stream + b"\nendstream"]
    out = bytearray(b"%PDF-1.4\n%\xe2\xe3\xcf\xd3\n")
    offsets = []
    for i, body in enumerate(objects, start=1):
        offsets.append(len(out))
        out += f"{i} 0 obj\n".encode() + body + b"\nendobj\n"
    xref = len(out)
    out += f"xref\n0 {len(objects) + 1}\n0000000000 65535 f \n".encode()
    out += b"".join(f"{o:010d} 00000 n \n".encode() for o in offsets)
    out += f"trailer\n<< /Size {len(objects) + 1} /Root 1 0 R >>\nstartxref\n{xref}\n%%EOF\n".encode()
    return bytes(out)


def write_dots(path, points, radii, shape, invert=False):
    """Write dots to ``path`` (``.svg`` or ``.pdf``, by extension) atomically. Returns the path."""
    ext = str(path).lower().rsplit(".", 1)[-1] if "." in str(path) else ""
    if f".{ext}" not in VECTOR_FORMATS:
        raise InputError(f"{path}: vector output must be one of {', '.join(VECTOR_FORMATS)}")
    data = (svg_bytes if ext == "svg" else pdf_bytes)(points, radii, shape, invert)

    def write(tmp):
        with open(tmp, "wb") as fh:
            fh.write(data)

    return atomic_write(path, write)
