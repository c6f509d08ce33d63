"""PNG files OpenImageIO does not write, through Pillow: grey at 1, 2 or 4 bits and indexed colour
(``PLTE``, ``tRNS`` for alpha) at 1, 2, 4 or 8 bits. The pixels read back are the ones given; an sRGB
``colorspace`` adds an ``sRGB`` chunk. Each writer fills a temporary file ``tmp`` (the caller
publishes it) and names ``final_path`` in its errors (:class:`~e2e_apps.errors.ImageError`).
"""
import numpy as np

from ..errors import ImageError, InputError

__all__ = ["write_compact", "write_palette", "check_indexed"]


def _save(tmp, img, colorspace, final_path, **options):
    from PIL import PngImagePlugin

    info = PngImagePlugin.PngInfo()
    if colorspace and "srgb" in colorspace.lower():
        info.add(b"sRGB", b"\x00")  # rendering intent: perceptual
    try:
        img.save(tmp, format="PNG", pnginfo=info, **options)
    except (OSError, ValueError) as exc:
        raise ImageError(f"{final_path}: writing failed ({exc})") from None


def _palette_bits(k):
    return next(b for b in (1, 2, 4, 8) if k <= 1 << b)


def write_palette(tmp, indices, colours, alpha, colorspace, final_path):
    """Write an indexed PNG to ``tmp``: ``indices`` (H, W) ints into ``colours`` (K, 3) uint8, in this
    order, at the fewest bits that hold K; ``alpha`` (K,) uint8 (``tRNS``) or None."""
    from PIL import Image

    k = len(colours)
    img = Image.fromarray(np.ascontiguousarray(indices, dtype=np.uint8), "P")
    img.putpalette(np.asarray(colours, np.uint8).ravel().tolist(), rawmode="RGB")
    options = {"bits": _palette_bits(k)}
    if alpha is not None:
        options["transparency"] = bytes(np.asarray(alpha, np.uint8).tolist())
    _save(tmp, img, colorspace, final_path, **options)


def write_compact(tmp, pix, colorspace, final_path):
    """Write uint8 ``pix`` (H, W, C) to ``tmp`` at the smallest exact bit depth (grey codes ``j/1``,
    ``j/3``, ``j/15``) or as an indexed PNG (<= 256 colours); False, writing nothing, when neither
    applies (more colours, grey with alpha)."""
    from PIL import Image

    h, w, c = pix.shape
    if c == 1:
        present = np.flatnonzero(np.bincount(pix.ravel(), minlength=256))
        for b in (1, 2, 4):
            step = 255 // ((1 << b) - 1)
            if not (present % step).any():
                g = pix[..., 0]
                img = Image.fromarray(g > 127) if b == 1 else Image.fromarray(g, "L")
                _save(tmp, img, colorspace, final_path, **({} if b == 1 else {"bits": b}))
                return True
        return False
    if c == 2:
        return False
    packed = pix[..., 0].astype(np.uint32) << 16 | pix[..., 1].astype(np.uint32) << 8 | pix[..., 2]
    if c == 4:
        packed = packed.astype(np.uint64) << 8 | pix[..., 3]
    values, inverse = np.unique(packed.ravel(), return_inverse=True) if c == 4 else (None, None)
    if c == 3:
        counts = np.bincount(packed.ravel(), minlength=1 << 24)
        values = np.flatnonzero(counts)
        if len(values) > 256:
            return False
        lut = np.zeros(1 << 24, np.uint8)
        lut[values] = np.arange(len(values))
        indices = lut[packed]
        colours = np.stack([(values >> 16) & 255, (values >> 8) & 255, values & 255], axis=1)
        alpha = None
    else:
        if len(values) > 256:
            return False
        indices = inverse.reshape(h, w)
        colours = np.stack([(values >> 24) & 255, (values >> 16) & 255, (values >> 8) & 255], axis=1)
        alpha = values & 255
    write_palette(tmp, indices, colours.astype(np.uint8), alpha, colorspace, final_path)
    return True




def check_indexed(indices, colours):
    """Validate palette ``indices`` (H, W) and ``colours`` (K, 3), K <= 256; returns them, colours as uint8."""
    col = np.asarray(colours)
    if col.ndim != 2 or col.shape[1] != 3 or not 1 <= len(col) <= 256 or not np.issubdtype(col.dtype, np.integer) \
            or col.min() < 0 or col.max() > 255:
        raise InputError(f"colours must be integers 0..255 of shape (K, 3) with K in 1..256, got {col.dtype} "
                         f"{col.shape}")
    idx = np.asarray(indices)
    if idx.ndim != 2 or 0 in idx.shape or not np.issubdtype(idx.dtype, np.integer):
        raise InputError(f"indices must be a non-empty (H, W) integer array, got {idx.dtype} {idx.shape}")
    if idx.min() < 0 or idx.max() >= len(col):
        raise InputError(f"indices must lie in 0..{len(col) - 1} (the palette), got {idx.min()}..{idx.max()}")
    return idx, col.astype(np.uint8)
