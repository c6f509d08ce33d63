"""Image files in and out through OpenImageIO: float32 numpy arrays, atomic writes.

:func:`read_image` returns ``(array, info)``: float32 ``(H, W)`` or ``(H, W, C)`` (C = 2 grey+alpha,
3 RGB, 4 RGBA; alpha last and *straight*) and an :class:`ImageInfo`. With ``linear=True`` (default) the
colour is decoded to linear light by the rule of :func:`~e2e_apps.io.colour.transfer_curve`, or, when the
file embeds a non-sRGB ICC profile, converted to linear sRGB by :mod:`e2e_apps.io.icc` (unclipped: a
wide-gamut colour may fall outside ``[0, 1]``; ``icc=False`` ignores the profile). ``linear=False``
returns the stored values, integers scaled to ``[0, 1]``. Palette images come back as RGB, CMYK as RGB
(``R = (1-C)(1-K)`` for a raw ``C M Y K`` channel set), associated alpha (EXR) divided out. Only the first
subimage is read. The pixel count is checked against ``max_pixels`` from the header, before any pixel is
decoded.

:func:`write_image` picks the format from the extension (``.png``, ``.jpg``/``.jpeg``, ``.tif``/``.tiff``,
``.exr``) and the sample format from ``bits`` (8, 16, ``"half"``, ``"float"``); ``linear=True`` sRGB-encodes
linear light for integer formats. Writes follow :mod:`e2e_apps.io.outputs` (atomic, ``protect`` = inputs
never written, ``overwrite``). ``compact=True`` and :func:`write_indexed` store low-bit-depth and indexed
PNGs (:mod:`e2e_apps.io.png`).

Every failure raises :class:`~e2e_apps.errors.ImageError` (an ``OSError``) or
:class:`~e2e_apps.errors.InputError` (a ``ValueError``) with a one-line message naming the file.

>>> import numpy as np, tempfile, os
>>> folder = tempfile.mkdtemp()
>>> ramp = np.tile(np.linspace(0, 1, 64, dtype=np.float32), (16, 1))
>>> write_image(os.path.join(folder, "ramp.png"), ramp, bits=16)
>>> img, info = read_image(os.path.join(folder, "ramp.png"), linear=False)
>>> img.shape, info.format, info.transfer, float(abs(img - ramp).max()) < 1e-4
((16, 64), 'uint16', 'srgb', True)
"""
import contextlib
import dataclasses
import os
import re
import sys
import threading

import numpy as np

from ..errors import ImageError, InputError
from . import png
from .colour import linear_to_srgb, to_linear, transfer_curve
from .outputs import Batch, check_output

__all__ = ["read_image", "write_image", "write_indexed", "read_header", "ImageInfo", "BatchWriter",
           "check_output_path", "DEFAULT_MAX_PIXELS", "WRITE_FORMATS", "READ_EXTENSIONS"]

DEFAULT_MAX_PIXELS = 1 << 28  # 268 435 456 pixels: a 16384 x 16384 image; about 4 GiB as float32 RGBA

#: extensions a folder given as input is scanned for
READ_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".exr", ".hdr", ".bmp", ".tga", ".webp", ".pnm",
                   ".pgm", ".ppm")

#: extension -> (OpenImageIO format name, allowed bit depths, default bit depth)
WRITE_FORMATS = {
    ".png": ("png", (8, 16), 8),
    ".jpg": ("jpeg", (8,), 8),
    ".jpeg": ("jpeg", (8,), 8),
    ".tif": ("tiff", (8, 16, "half", "float"), 8),
    ".tiff": ("tiff", (8, 16, "half", "float"), 8),
    ".exr": ("openexr", ("half", "float"), "half"),
}


def _oiio():
    try:
        import OpenImageIO as oiio
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise ImageError("image I/O needs OpenImageIO: pip install OpenImageIO") from exc
    return oiio


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_fd2_lock = threading.Lock()
_fd2_users = 0  # nesting depth of _quiet_libpng, over all threads
_fd2_saved = None  # the real file descriptor 2 while silenced


def _is_png(path):
    try:
        with open(path, "rb") as fh:
            return fh.read(8) == _PNG_SIGNATURE
    except OSError:
        return False


@contextlib.contextmanager
def _quiet_libpng(active=True):
    """Point file descriptor 2 at ``/dev/null`` while OpenImageIO opens or decodes a PNG (``active``).

    A process-wide side effect, kept because nothing narrower exists: libpng's default error handler
    prints (``libpng error: IHDR: CRC error``, ``… Read error: hit end of file …``) with
    ``fprintf(stderr)`` after OpenImageIO's handler has recorded the same text, which we report from
    ``geterror()``; OpenImageIO 3.2 has no setting to stop it. libjpeg, libtiff and OpenEXR report
    through OpenImageIO only, so other formats and all writes leave fd 2 alone. Thread-safe: the first
    of overlapping users (any thread) redirects and the last restores, so fd 2 always comes back; while
    a PNG is being opened or decoded, what other threads print on fd 2 is lost too.
    """
    global _fd2_users, _fd2_saved
    if not active:
        yield
        return
    with _fd2_lock:
        if _fd2_users == 0:
            try:
                sys.stderr.flush()
                saved = os.dup(2)
                sink = os.open(os.devnull, os.O_WRONLY)
            except (OSError, ValueError, AttributeError):  # no fd 2 (embedded interpreters): nothing to silence
                saved = None
            else:
                os.dup2(sink, 2)
                os.close(sink)
            _fd2_saved = saved
        _fd2_users += 1
    try:
        yield
    finally:
        with _fd2_lock:
            _fd2_users -= 1
            if _fd2_users == 0 and _fd2_saved is not None:
                os.dup2(_fd2_saved, 2)
                os.close(_fd2_saved)
                _fd2_saved = None


def _first_line(msg, default="unknown error"):
    for line in str(msg or "").splitlines():
        line = line.strip()
        if line:
            return line
    return default


def _check_max_pixels(max_pixels):
    if max_pixels is None:
        return DEFAULT_MAX_PIXELS
    try:
        ok = int(max_pixels) == max_pixels and int(max_pixels) >= 0
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise InputError(f"max_pixels must be an integer >= 0 (0 = no limit), got {max_pixels!r} "
                         f"(e.g. max_pixels={DEFAULT_MAX_PIXELS})")
    return int(max_pixels)


def _check_input_path(path):
    p = os.fspath(path)
    if not isinstance(p, str) or not p:
        raise InputError(f"image path must be a non-empty string, got {path!r}")
    if os.path.isdir(p):
        raise ImageError(f"{p}: is a folder, not an image file")
    if not os.path.exists(p):
        raise ImageError(f"{p}: no such file")
    if not os.path.isfile(p):
        raise ImageError(f"{p}: not a regular file")
    if not os.access(p, os.R_OK):
        raise ImageError(f"{p}: not readable (permission denied)")
    if os.path.getsize(p) == 0:
        raise ImageError(f"{p}: empty file (0 bytes), not an image")
    return p


# --------------------------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class ImageInfo:
    """What :func:`read_image` found in a file and did to it."""

    path: str
    width: int
    height: int
    channels: tuple  #: names of the returned channels, e.g. ("R", "G", "B", "A") or ("Y",)
    alpha: object  #: index of the alpha channel in the returned array (always the last), or None
    format: str  #: stored sample format: "uint8", "uint16", "half", "float", …
    bits: int  #: stored bits per sample (1, 2, 4, 8, 16, 32, …)
    colorspace: str  #: colour space the file declares ("" when none)
    transfer: str  #: transfer curve assumed: "srgb", "linear", "gamma<g>" or "icc" (the embedded profile)
    linear: bool  #: whether the returned colour values are linear light
    file_format: str  #: OpenImageIO format name ("png", "jpeg", "tiff", "openexr", …)
    source_channels: tuple = ()  #: channel names stored in the file (before any conversion)
    notes: tuple = ()  #: conversions applied, e.g. ("CMYK converted to RGB",)
    #: the embedded ICC profile that decodes the colour (:class:`~e2e_apps.io.icc.Profile`; transfer "icc"), or None
    icc: object = dataclasses.field(default=None, compare=False, repr=False)

    @property
    def is_float(self):
        return self.format in ("half", "float", "double")

    def asdict(self):
        return dataclasses.asdict(self)


_FLOAT_FORMATS = ("half", "float", "double")


def _format_name(typedesc):
    s = str(typedesc)
    return {"uchar": "uint8", "ushort": "uint16", "uint": "uint32", "char": "int8", "short": "int16",
            "int": "int32"}.get(s, s)


def read_header(path, max_pixels=None, icc=True):
    """Open ``path``, check it against ``max_pixels``, and return its :class:`ImageInfo` without
    decoding pixels (``linear`` and ``channels`` describe what :func:`read_image` would return)."""
    return _read(path, linear=True, max_pixels=max_pixels, pixels=False, icc=icc)[1]


def read_image(path, linear=True, max_pixels=None, icc=True):
    """Read an image file into a float32 array.

    Parameters
    ----------
    path : str or os.PathLike
        Any format OpenImageIO reads (PNG, JPEG, TIFF, EXR, HDR, …).
    linear : bool
        True (default): return linear light (:func:`~e2e_apps.io.colour.transfer_curve`, or the ICC profile).
        False: return the stored values (integers scaled to ``[0, 1]``), no transfer curve.
    max_pixels : int, optional
        Refuse images with more pixels than this (checked from the header, before decoding).
        Default :data:`DEFAULT_MAX_PIXELS` (2^28); ``0`` disables this limit. OpenImageIO's own
        process-wide ``limits:imagesize_MB`` (default: the machine's memory) applies as well.
    icc : bool
        True (default): honour an embedded non-sRGB ICC profile (:mod:`e2e_apps.io.icc`); False: ignore it.

    Returns
    -------
    image : ndarray, float32, ``(H, W)`` or ``(H, W, C)`` with C in 2..4 (alpha last, straight)
    info : ImageInfo

    Raises
    ------
    ImageError
        Missing, empty, truncated, corrupt or non-image files, folders, zero-size images, images
        over the pixel limit, unsupported channel layouts.
    InputError
        NaN or Inf samples in a float image, or a bad argument.
    """
    return _read(path, linear=linear, max_pixels=max_pixels, pixels=True, icc=icc)


def _profile(spec, p, file_format, nch_colour, notes, strict):
    """The embedded ICC profile that decodes this image's colour, or None (sRGB ones, mismatches).
    An unreadable profile raises ImageError when ``strict`` (it would decode the colour), else it
    is noted and ignored (stored values only are asked for)."""
    from .icc import declares_profile, read_profile

    where = f"{p}: embedded ICC profile"
    hint = "(ignore it with --no-icc / icc=False)"
    raw = spec.getattribute("ICCProfile")
    try:
        if raw is None or len(raw) == 0:
            if declares_profile(p, file_format):  # the decoder dropped a profile it could not read
                raise ImageError(f"{where} cannot be read (corrupt, truncated or of another colour space) {hint}")
            return None
        prof = read_profile(np.asarray(raw, dtype=np.uint8).tobytes(), f"{where} {hint}")
        want = "GRAY" if nch_colour == 1 else "RGB"
        if prof.space != want:
            raise ImageError(f"{where} '{prof.description}' is for {prof.space}, which cannot decode "
                             f"{nch_colour}-channel colour {hint}")
    except ImageError as exc:
        if strict:
            raise
        notes.append(f"unreadable ICC profile ignored ({exc})")
        return None
    if prof.is_srgb:
        return None
    notes.append(f"ICC profile '{prof.description}' converted to sRGB"
                 + ("" if prof.matrix_shaper else " (a lookup-table profile: at 8 bits, by littlecms)"))
    return prof


def _read(path, linear, max_pixels, pixels, icc=True):
    oiio = _oiio()
    max_pixels = _check_max_pixels(max_pixels)
    p = _check_input_path(path)
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    quiet = _is_png(p)
    # OpenImageIO's own limits (limits:imagesize_MB, default the machine's memory; limits:resolution)
    # apply as set by the process: an image over them could not be decoded to float32 here anyway.
    with _quiet_libpng(quiet):
        inp = oiio.ImageInput.open(p, config)
    if inp is None:
        full = oiio.geterror()
        msg = _first_line(full)
        big = re.search(r"(?:claimed to be|appears to be) (\d+)x(\d+)", full)
        if big or re.search(r"exceed|too large|malicious", msg, re.I):
            what = f"declares {big[1]}x{big[2]} pixels" if big else "declares an implausibly large image"
            raise ImageError(f"{p}: refused, the header {what} (possible decompression bomb; {msg})")
        if "not the name of an image format" in msg or "not a" in msg.lower() or "format" in msg.lower():
            raise ImageError(f"{p}: not an image file OpenImageIO can read ({msg})")
        raise ImageError(f"{p}: cannot open image ({msg})")
    try:
        spec = inp.spec()
        file_format = inp.format_name()
        width, height, depth = int(spec.width), int(spec.height), max(int(spec.depth), 1)
        if width <= 0 or height <= 0:
            raise ImageError(f"{p}: zero-size image ({width}x{height} pixels)")
        if depth > 1:
            raise ImageError(f"{p}: volume images (depth {depth}) are not supported")
        npix = width * height
        if max_pixels and npix > max_pixels:
            raise ImageError(f"{p}: {width}x{height} = {npix} pixels exceeds the pixel limit of {max_pixels} "
                             f"(possible decompression bomb); raise the limit with --max-pixels / max_pixels= "
                             f"if the image is genuine")
        names = tuple(str(n) for n in spec.channelnames)
        nch = int(spec.nchannels)
        fmt = _format_name(spec.format)
        bits = int(spec.get_int_attribute("oiio:BitsPerSample", 0)) or int(spec.format.size()) * 8
        colorspace = spec.get_string_attribute("oiio:ColorSpace", "")
        is_float = fmt in _FLOAT_FORMATS
        transfer = transfer_curve(colorspace, is_float, spec.get_float_attribute("oiio:Gamma", 0.0))
        notes = []
        for key in ("jpeg:ColorSpace", "tiff:ColorSpace", "psd:ColorMode"):
            if spec.get_string_attribute(key, "").upper() == "CMYK" and nch in (3, 4) and "C" not in names:
                notes.append("CMYK converted to RGB by OpenImageIO")
        # which channels to return, alpha last
        upper = [n.upper() for n in names]
        alpha_idx = int(spec.alpha_channel) if 0 <= int(spec.alpha_channel) < nch else None
        if alpha_idx is None and "A" in upper:
            alpha_idx = upper.index("A")
        cmyk = all(c in upper for c in "CMYK") and nch in (4, 5)
        if cmyk:
            colour = [upper.index(c) for c in "CMYK"]
        elif nch > 4 or (nch == 4 and alpha_idx is None):
            if all(c in upper for c in "RGB"):
                colour = [upper.index(c) for c in "RGB"]
            elif "Y" in upper:
                colour = [upper.index("Y")]
            else:
                raise ImageError(f"{p}: unsupported channel layout {','.join(names)} ({nch} channels); "
                                 f"expected 1-4 channels: Y, YA, RGB or RGBA")
            if nch > 4:
                notes.append(f"used channels {','.join(names[i] for i in colour)}"
                             f"{',' + names[alpha_idx] if alpha_idx is not None else ''} of {nch}")
        else:
            colour = [i for i in range(nch) if i != alpha_idx]
            if len(colour) == 2 or len(colour) == 0:
                raise ImageError(f"{p}: unsupported channel layout {','.join(names)} ({nch} channels); "
                                 f"expected 1-4 channels: Y, YA, RGB or RGBA")
        out_names = tuple("RGB"[i] for i in range(3)) if cmyk else tuple(names[i] for i in colour)
        if len(out_names) == 1:
            out_names = ("Y",)
        if alpha_idx is not None:
            out_names = out_names + ("A",)
        associated = alpha_idx is not None and not spec.get_int_attribute("oiio:UnassociatedAlpha", 0) \
            and file_format not in ("png",)
        prof = _profile(spec, p, file_format, 3 if cmyk else len(colour), notes, linear or not pixels) \
            if icc and not cmyk else None
        if prof is not None:
            transfer = "icc"
        info = ImageInfo(path=p, width=width, height=height, channels=out_names,
                         alpha=(len(out_names) - 1) if alpha_idx is not None else None, format=fmt, bits=bits,
                         colorspace=colorspace, transfer=transfer, linear=bool(linear),
                         file_format=file_format, source_channels=names, notes=tuple(notes), icc=prof)
        if not pixels:
            return None, info
        with _quiet_libpng(quiet):
            data = inp.read_image(0, 0, 0, nch, oiio.FLOAT)
        err = inp.geterror() if inp.has_error else ""
        if data is None or err:
            raise ImageError(f"{p}: truncated or corrupt image data ({_first_line(err or oiio.geterror())})")
    finally:
        inp.close()
        oiio.geterror()  # never leave a pending global error behind
    data = np.asarray(data, dtype=np.float32).reshape(height, width, nch)
    if is_float:
        bad = ~np.isfinite(data)
        if bad.any():
            y, x, c = (int(v[0]) for v in np.nonzero(bad))
            raise InputError(f"{p}: {int(bad.sum())} NaN/Inf samples (first at x={x}, y={y}, channel "
                             f"{names[c]}); fix the image, e.g. oiiotool {os.path.basename(p)} --fixnan black")
    if cmyk:
        c, m, yy, k = (data[..., i] for i in colour)
        colour_data = np.stack([(1 - c) * (1 - k), (1 - m) * (1 - k), (1 - yy) * (1 - k)], axis=-1)
        notes.append("CMYK converted to RGB")
    else:
        colour_data = data[..., colour]
    alpha = data[..., alpha_idx] if alpha_idx is not None else None
    if alpha is not None and associated:
        safe = np.where(alpha > 0, alpha, 1)[..., None]
        colour_data = np.where(alpha[..., None] > 0, colour_data / safe, colour_data)
        notes.append("associated alpha divided out (straight colour returned)")
    if linear:
        colour_data = to_linear(colour_data, transfer, prof)
    out = colour_data if alpha is None else np.concatenate([colour_data, alpha[..., None]], axis=-1)
    if out.shape[-1] == 1:
        out = out[..., 0]
    info = dataclasses.replace(info, notes=tuple(notes), linear=bool(linear))
    return np.ascontiguousarray(out, dtype=np.float32), info


# --------------------------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------------------------
def _check_bits(ext, bits):
    fmt, allowed, default = WRITE_FORMATS[ext]
    if bits is None:
        return default
    if isinstance(bits, str):
        bits = bits.lower()
        if bits in ("8", "16"):
            bits = int(bits)
    if bits not in allowed:
        raise InputError(f"bits={bits!r} is not supported for {ext} files; choose one of "
                         f"{', '.join(repr(b) for b in allowed)}")
    return bits


def check_output_path(path, protect=(), overwrite=True, extensions=None, flag="-o"):
    """:func:`~e2e_apps.io.outputs.check_output` for image outputs: ``extensions`` defaults to
    :data:`WRITE_FORMATS`; ``overwrite`` is ``force``. Returns the extension."""
    extensions = tuple(WRITE_FORMATS) if extensions is None else tuple(extensions)
    return check_output(path, protect=protect, force=overwrite, extensions=extensions, flag=flag)


def _prepare_array(array, name="array"):
    a = np.asarray(array)
    if a.dtype == np.bool_:
        a = a.astype(np.float32)
    elif np.issubdtype(a.dtype, np.integer):
        a = a.astype(np.float32) / np.float32(np.iinfo(a.dtype).max)
    elif not np.issubdtype(a.dtype, np.floating):
        raise InputError(f"{name} must be a numeric array, got dtype {a.dtype}")
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or a.shape[-1] not in (1, 2, 3, 4):
        raise InputError(f"{name} must have shape (H, W) or (H, W, C) with C in 1..4, got {np.shape(array)}")
    if a.shape[0] == 0 or a.shape[1] == 0:
        raise InputError(f"{name} is empty: shape {np.shape(array)}")
    if not np.isfinite(a).all():
        raise InputError(f"{name} has NaN/Inf values; replace them first (e.g. np.nan_to_num)")
    return a


def _write_file(tmp, fmt_name, ext, a, bits, linear, colorspace, quality, final_path, compact=False):
    """Write array ``a`` (H, W, C float) to ``tmp`` with OpenImageIO (or Pillow, ``compact``)."""
    oiio = _oiio()
    h, w, c = a.shape
    alpha = c - 1 if c in (2, 4) else None
    if fmt_name == "jpeg" and alpha is not None:
        raise ImageError(f"{final_path}: JPEG has no alpha channel; write .png, .tif or .exr")
    is_int = bits in (8, 16)
    if linear and is_int:
        a = a.copy()
        ncol = c - 1 if alpha is not None else c
        a[..., :ncol] = linear_to_srgb(np.clip(a[..., :ncol], 0, 1))
        colorspace = colorspace or "sRGB"
    elif linear and not is_int:
        colorspace = colorspace or "lin_rec709"
    if alpha is not None and fmt_name == "openexr":  # EXR stores associated alpha
        a = a.copy()
        a[..., :alpha] = a[..., :alpha] * a[..., alpha:alpha + 1]
    if bits == 8:
        pix, td = np.round(np.clip(a, 0, 1) * 255).astype(np.uint8), oiio.UINT8
    elif bits == 16:
        pix, td = np.round(np.clip(a, 0, 1) * 65535).astype(np.uint16), oiio.UINT16
    elif bits == "half":
        pix, td = a.astype(np.float16), oiio.HALF
    else:
        pix, td = a.astype(np.float32), oiio.FLOAT
    if compact and fmt_name == "png" and bits == 8 and png.write_compact(tmp, pix, colorspace, final_path):
        return
    spec = oiio.ImageSpec(w, h, c, td)
    spec.channelnames = {1: ("Y",), 2: ("Y", "A"), 3: ("R", "G", "B"), 4: ("R", "G", "B", "A")}[c]
    spec.alpha_channel = -1 if alpha is None else alpha
    if alpha is not None and fmt_name in ("png", "tiff"):
        spec.attribute("oiio:UnassociatedAlpha", 1)
    if colorspace:
        spec.attribute("oiio:ColorSpace", colorspace)
    if fmt_name == "jpeg":
        spec.attribute("Compression", f"jpeg:{int(quality)}")
    elif fmt_name == "openexr":
        spec.attribute("compression", "zip")
    elif fmt_name == "tiff":
        spec.attribute("compression", "zip")
    out = oiio.ImageOutput.create(fmt_name)
    if out is None:
        raise ImageError(f"{final_path}: OpenImageIO cannot write {fmt_name} ({_first_line(oiio.geterror())})")
    try:
        ok = out.open(tmp, spec) and out.write_image(np.ascontiguousarray(pix))
        err = "" if ok else _first_line(out.geterror() or oiio.geterror())
    finally:
        closed = out.close()
        # OpenImageIO's file proxy reports short writes (a full disk) only here, as "Write error at
        # position ..., could only write ..."; other late messages (TIFF's Exif directory) are benign.
        late = out.geterror()
        oiio.geterror()
    if ok and ("Write error" in late or not closed):
        raise ImageError(f"{final_path}: writing failed ({_first_line(late, 'close failed')}; is the disk full?)")
    if not ok:
        raise ImageError(f"{final_path}: writing failed ({err.replace(os.fspath(tmp), os.fspath(final_path))})")


class BatchWriter(Batch):
    """:class:`~e2e_apps.io.outputs.Batch` with images: every file goes to a temporary file
    beside its target, and all are published together when the ``with`` block ends without error
    (otherwise none is).

    >>> # with BatchWriter() as bw:
    >>> #     bw.add("a_halftone.png", a); bw.add("b_halftone.png", b)
    """

    def add(self, path, array, bits=None, *, linear=False, protect=(), overwrite=True, colorspace=None,
            quality=95, compact=False):
        """Validate and write ``array`` to a temporary file for ``path`` (see :func:`write_image`)."""
        p = os.fspath(path)
        ext = check_output_path(p, protect=protect, overwrite=overwrite)
        fmt_name = WRITE_FORMATS[ext][0]
        bits = _check_bits(ext, bits)
        a = _prepare_array(array)
        tmp = self.reserve(p, ext, force=overwrite)
        _write_file(tmp, fmt_name, ext, a, bits, linear, colorspace, quality, p, compact)
        return p

    def add_indexed(self, path, indices, colours, *, protect=(), overwrite=True, colorspace="sRGB"):
        """Write palette ``indices`` with ``colours`` to a temporary file for ``path`` (see
        :func:`write_indexed`)."""
        p = os.fspath(path)
        ext = check_output_path(p, protect=protect, overwrite=overwrite, extensions=(".png",))
        idx, col = png.check_indexed(indices, colours)
        tmp = self.reserve(p, ext, force=overwrite)
        png.write_palette(tmp, idx, col, None, colorspace, p)
        return p


def write_indexed(path, indices, colours, *, protect=(), overwrite=True, colorspace="sRGB"):
    """Write an indexed PNG: ``indices`` (H, W) into ``colours`` (K, 3) uint8 sRGB, K <= 256, stored
    with ``PLTE`` in this order at 1, 2, 4 or 8 bits (the fewest that hold K). Atomic, like
    :func:`write_image`; ``colorspace`` "sRGB" adds an ``sRGB`` chunk (None: untagged)."""
    with BatchWriter() as bw:
        bw.add_indexed(path, indices, colours, protect=protect, overwrite=overwrite, colorspace=colorspace)


def write_image(path, array, bits=None, *, linear=False, protect=(), overwrite=True, colorspace=None,
                quality=95, compact=False):
    """Write ``array`` to ``path`` atomically; the format comes from the extension.

    Parameters
    ----------
    path : str or os.PathLike
        ``.png`` (8/16-bit), ``.jpg``/``.jpeg`` (8-bit), ``.tif``/``.tiff`` (8/16/half/float), ``.exr``
        (half/float).
    array : ndarray ``(H, W)`` or ``(H, W, C)``, C in 1..4 (2 = grey+alpha, 4 = RGBA; alpha last,
        straight). Floats are taken in ``[0, 1]`` for integer formats (clipped); integer arrays are
        scaled by their dtype's maximum.
    bits : 8, 16, "half" or "float"
        Sample format; default 8 for PNG/JPEG/TIFF and "half" for EXR.
    linear : bool
        True: the colour values are linear light; integer formats get them sRGB-encoded (and tagged
        sRGB), float formats store them as is (tagged linear). False (default): values are stored as
        given.
    protect : iterable of paths
        Paths that must never be written (pass the inputs): writing to one raises ImageError.
    overwrite : bool
        Whether an existing ``path`` may be replaced (default True).
    colorspace : str, optional
        Colour space name to record in the file (``oiio:ColorSpace``).
    quality : int
        JPEG quality 1..100.
    compact : bool
        8-bit PNG only: store few codes at a low bit depth or as an indexed PNG (:mod:`e2e_apps.io.png`).
    """
    if not (isinstance(quality, int) and 1 <= quality <= 100):
        raise InputError(f"quality must be an integer in 1..100, got {quality!r} (e.g. quality=95)")
    with BatchWriter() as bw:
        bw.add(path, array, bits, linear=linear, protect=protect, overwrite=overwrite, colorspace=colorspace,
               quality=quality, compact=compact)
