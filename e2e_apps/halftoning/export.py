"""Write dither masks for other tools: 16-bit PNG/TIFF, EXR, ``.npy`` and ImageMagick threshold maps.

=========  ====================================================================================
``.png``   16-bit grey, ``round(value * 65535)``: distinct levels up to 65536 pixels (256²);
``.tif``   larger masks share codes (load them back with rank normalisation, or use .exr/.npy)
``.exr``   float32 grey (``Y``), the values exactly (distinct up to 2^24 pixels)
``.npy``   float32 array ``(H, W)``, read with ``np.load(path)``
``.xml``   an ImageMagick threshold map (``thresholds.xml`` format)
=========  ====================================================================================

ImageMagick: for the ``D`` distinct mask values (dense rank ``r``; ties, e.g. a tiled Bayer mask,
keep equal levels) the map stores ``levels = 2r + 1`` over ``divisor = 2D``, in raster order.
ImageMagick's bilevel ordered dither turns a pixel on where ``floor(v · divisor) >= level``, i.e.
``v >= (r + 1/2)/D``, and :func:`~e2e_apps.halftoning.halftone` where ``v > (r + 1/2)/N``: the same
pixels for a mask of exact uniform levels, whenever no pixel value equals a threshold (for 8-bit
images and power-of-two pixel counts none can). ImageMagick reads ``thresholds.xml`` from the
folders in ``MAGICK_CONFIGURE_PATH``::

    e2e-mask 64 -o maps/thresholds.xml --method void-and-cluster
    MAGICK_CONFIGURE_PATH=maps convert in.png -colorspace Gray -ordered-dither vac64x64 out.png

(``-ordered-dither NAME,K`` gives K levels; ImageMagick dithers the stored, gamma-encoded values.)
"""
import contextlib
import os
import re
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from ..errors import InputError
from ..io.images import BatchWriter, check_output_path
from ..names import MASK_EXPORTS, MASK_STACK_EXPORTS
from .levels import check_mask

__all__ = ["export_mask", "export_stack", "stack_outputs", "imagemagick_thresholds", "EXPORT_EXTENSIONS",
           "STACK_EXPORTS"]

EXPORT_EXTENSIONS = MASK_EXPORTS
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_.-]*$")


def imagemagick_thresholds(mask, name, description=None):
    """The text of an ImageMagick ``thresholds.xml`` holding ``mask`` as map ``name``.

    >>> print(imagemagick_thresholds([[0.125, 0.625], [0.875, 0.375]], "demo2x2").splitlines()[-6])
        <levels width="2" height="2" divisor="8">
    """
    m = check_mask(np.asarray(mask))
    if not isinstance(name, str) or not _NAME.match(name):
        raise InputError(f"threshold map name must be an XML name (letters, digits, _ . -; not starting "
                         f"with a digit), got {name!r} (e.g. 'bn64x64')")
    h, w = m.shape
    _, dense = np.unique(m.ravel(), return_inverse=True)
    levels = 2 * dense.reshape(h, w) + 1  # on where v >= (r + 1/2)/D, as the package's v > (r + 1/2)/N
    divisor = 2 * (int(dense.max()) + 1)
    if description is None:
        description = f"e2e-apps dither mask {w}x{h} ({divisor // 2} levels)"
    width = len(str(divisor - 1))
    rows = "\n".join("      " + " ".join(f"{int(v):>{width}d}" for v in row) for row in levels)
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        "<!DOCTYPE thresholds [\n"
        "  <!ELEMENT thresholds (threshold)+>\n"
        "  <!ELEMENT threshold (description, levels)>\n"
        "  <!ATTLIST threshold map ID #REQUIRED alias CDATA #IMPLIED>\n"
        "  <!ELEMENT description (#PCDATA)>\n"
        "  <!ELEMENT levels (#PCDATA)>\n"
        "  <!ATTLIST levels width CDATA #REQUIRED height CDATA #REQUIRED divisor CDATA #REQUIRED>\n"
        "]>\n"
        "<!-- Written by e2e-apps. Use: MAGICK_CONFIGURE_PATH=<this folder> "
        f"convert in.png -ordered-dither {name} out.png -->\n"
        "<thresholds>\n"
        f"  <threshold map={quoteattr(name)}>\n"
        f"    <description>{escape(description)}</description>\n"
        f'    <levels width="{w}" height="{h}" divisor="{divisor}">\n'
        f"{rows}\n"
        "    </levels>\n"
        "  </threshold>\n"
        "</thresholds>\n"
    )


def export_mask(mask, path, *, name=None, description=None, protect=(), overwrite=True, batch=None):
    """Write ``mask`` (2-D, values in ``[0, 1]``) to ``path``; the format comes from the extension
    (see the module docstring). Atomic; ``protect`` paths are never written; an existing file is
    replaced only with ``overwrite=True``. ``name``: the ImageMagick map name for ``.xml``
    (default ``bn{W}x{H}``). ``batch``: an open :class:`~e2e_apps.io.images.BatchWriter` to join
    (then the file appears when the batch commits)."""
    m = check_mask(np.asarray(mask))
    p = os.fspath(path)
    ext = os.path.splitext(p)[1].lower()
    if ext not in EXPORT_EXTENSIONS:
        raise InputError(f"{p}: mask files can be {', '.join(EXPORT_EXTENSIONS)}, got {ext or 'no extension'!r}")
    with BatchWriter() if batch is None else contextlib.nullcontext(batch) as bw:  # a joined batch publishes
        if ext in (".png", ".tif", ".tiff"):
            bw.add(p, m, 16, protect=protect, overwrite=overwrite)
        elif ext == ".exr":
            bw.add(p, m.astype(np.float32), "float", protect=protect, overwrite=overwrite)
        else:
            check_output_path(p, protect=protect, overwrite=overwrite, extensions=(ext,))
            tmp = bw.reserve(p, force=overwrite)
            if ext == ".npy":
                with open(tmp, "wb") as fh:
                    np.save(fh, m.astype(np.float32), allow_pickle=False)
            else:
                text = imagemagick_thresholds(m, name or f"bn{m.shape[1]}x{m.shape[0]}", description)
                with open(tmp, "w", encoding="utf-8") as fh:
                    fh.write(text)
    return p



STACK_EXPORTS = MASK_STACK_EXPORTS  #: files a (T, H, W) stack is written to; a folder takes PNG slices


def stack_outputs(path, frames):
    """The files :func:`export_stack` writes for ``path``: the path itself (``.npy``, or a vertical
    atlas ``.png``/``.exr``), or for a folder (a path ending in ``/`` or without an extension) one
    16-bit PNG per slice, ``FOLDER/NAME_000.png`` … with ``NAME`` the folder's name."""
    p = os.fspath(path)
    ext = os.path.splitext(p.rstrip("/"))[1].lower()
    if p.endswith("/") or not ext:
        folder = p.rstrip("/") or "."
        name = os.path.basename(os.path.abspath(folder))
        width = max(3, len(str(frames - 1)))
        return [os.path.join(folder, f"{name}_{k:0{width}d}.png") for k in range(frames)]
    if ext not in STACK_EXPORTS:
        raise InputError(f"{p}: a space-time mask is written as {', '.join(STACK_EXPORTS)} or a folder of PNG "
                         f"slices (a path ending in /), got {ext!r}")
    return [p]


def export_stack(stack, path, *, protect=(), overwrite=False):
    """Write a mask stack: ``(T, H, W)`` scalars in ``[0, 1]`` or ``(T, H, W, C)`` vectors in
    ``[−1, 1]`` (C = 2 or 3). ``.npy``: float32, the values as given; ``.exr``: a vertical atlas
    ``(T·H, W[, C])`` float32, the values as given; ``.png``: the same atlas, 16-bit, vectors mapped
    to ``[0, 1]`` as ``(v + 1) / 2`` in R, G (B) (two components get B = 0); a folder: one 16-bit PNG
    per slice the same way (:func:`stack_outputs`). All files at once and atomically; existing ones
    replaced only with ``overwrite``. Returns the paths."""
    s = np.asarray(stack, dtype=np.float64)
    vector = s.ndim == 4
    lo = -1.0 if vector else 0.0
    if s.ndim not in (3, 4) or s.size == 0 or (vector and s.shape[3] not in (2, 3)) or not np.isfinite(s).all() \
            or s.min() < lo or s.max() > 1:
        raise InputError(f"a mask stack must be a finite (T, H, W) array in [0, 1] or (T, H, W, 2|3) in [-1, 1], "
                         f"got shape {s.shape}")
    outputs = stack_outputs(path, s.shape[0])
    for p in outputs:
        check_output_path(p, protect=protect, overwrite=overwrite, extensions=STACK_EXPORTS)
    image = s
    if vector:
        image = (s + 1.0) / 2.0
        if s.shape[3] == 2:
            image = np.concatenate([image, np.zeros(s.shape[:3] + (1,))], axis=3)
    with BatchWriter() as bw:
        if len(outputs) > 1 or os.fspath(path).endswith("/"):
            for p, sl in zip(outputs, image):
                bw.add(p, sl, 16, protect=protect, overwrite=overwrite)
        else:
            p = outputs[0]
            ext = os.path.splitext(p)[1].lower()
            if ext == ".png":
                bw.add(p, image.reshape((-1,) + image.shape[2:]), 16, protect=protect, overwrite=overwrite)
            elif ext == ".exr":
                bw.add(p, s.reshape((-1,) + s.shape[2:]).astype(np.float32), "float", protect=protect,
                       overwrite=overwrite)
            else:
                tmp = bw.reserve(p, force=overwrite)
                with open(tmp, "wb") as fh:
                    np.save(fh, s.astype(np.float32), allow_pickle=False)
    return outputs
