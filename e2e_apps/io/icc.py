"""Embedded ICC profiles: read them with littlecms (Pillow's ``ImageCms``) and convert to linear sRGB.

:func:`read_profile` parses a profile's bytes. :meth:`Profile.to_linear_srgb` converts stored values
``[0, 1]`` to linear light with sRGB (Rec. 709) primaries, relative colorimetric (D50 white to D65
white through the profiles' chromatic adaptation), unclipped:

- **matrix/TRC profiles** (Display P3, Adobe RGB, ProPhoto, Rec. 2020, camera and phone profiles,
  grey ``kTRC`` profiles): in float64. littlecms reads the colorants (``rXYZ``/``gXYZ``/``bXYZ``);
  the tone curves (``curv`` tables and gamma, ``para`` types 0-4) are evaluated here, because
  Pillow's transforms are 8-bit only and a 16-bit input must keep its precision.
- **other profiles** (lookup-table based): littlecms's own 8-bit transform, with a note saying so.

A profile whose primaries and curve match sRGB (within 2e-3) is reported as sRGB and needs no
conversion (:attr:`Profile.is_srgb`).
"""
import dataclasses
import io
import struct

import numpy as np

from ..errors import ImageError
from .colour import srgb_to_linear

__all__ = ["Profile", "read_profile", "srgb_profile_bytes", "declares_profile"]


def _cms():
    from PIL import ImageCms

    return ImageCms


def srgb_profile_bytes():
    """littlecms's built-in sRGB profile, as bytes (for tagging outputs)."""
    cms = _cms()
    return cms.ImageCmsProfile(cms.createProfile("sRGB")).tobytes()


def _s15(b):
    return struct.unpack(">i", b)[0] / 65536.0


def _curve(data, off, size, where):
    """A TRC tag -> function ``[0, 1] -> [0, 1]`` on float64 arrays."""
    sig = data[off:off + 4]
    if sig == b"curv":
        n = struct.unpack(">I", data[off + 8:off + 12])[0]
        if n == 0:
            return lambda x: x
        if n == 1:
            g = struct.unpack(">H", data[off + 12:off + 14])[0] / 256.0
            return lambda x: np.power(np.clip(x, 0, None), g)
        if 12 + 2 * n > size:
            raise ImageError(f"{where}: truncated curv tag")
        table = np.frombuffer(data[off + 12:off + 12 + 2 * n], ">u2").astype(np.float64) / 65535.0
        grid = np.linspace(0.0, 1.0, n)
        return lambda x: np.interp(x, grid, table)
    if sig == b"para":
        kind = struct.unpack(">H", data[off + 8:off + 10])[0]
        count = {0: 1, 1: 3, 2: 4, 3: 5, 4: 7}.get(kind)
        if count is None or 12 + 4 * count > size:
            raise ImageError(f"{where}: unsupported or truncated para tag (type {kind})")
        p = [_s15(data[off + 12 + 4 * i:off + 16 + 4 * i]) for i in range(count)]
        g, a, b, c, d, e, f = (p + [0.0] * 6)[:7]
        if kind == 0:
            return lambda x: np.power(np.clip(x, 0, None), g)
        if kind in (1, 2):
            cut, off_c = (-b / a if a else 0.0), (c if kind == 2 else 0.0)
            return lambda x: np.where(x >= cut, np.power(np.clip(a * x + b, 0, None), g) + off_c, off_c)
        return lambda x: np.where(x >= d, np.power(np.clip(a * x + b, 0, None), g) + e, c * x + f)
    raise ImageError(f"{where}: unsupported tone-curve tag type {sig!r}")


def _tags(data, where):
    if len(data) < 132 or data[36:40] != b"acsp":
        raise ImageError(f"{where}: not an ICC profile (no 'acsp' signature)")
    n = struct.unpack(">I", data[128:132])[0]
    if 132 + 12 * n > len(data):
        raise ImageError(f"{where}: truncated ICC tag table")
    tags = {}
    for i in range(n):
        sig, off, size = struct.unpack(">4sII", data[132 + 12 * i:144 + 12 * i])
        if off + size > len(data):
            raise ImageError(f"{where}: ICC tag {sig!r} runs past the end of the profile")
        tags[sig] = (off, size)
    return tags


_SRGB_M = None


def _srgb_matrix():
    """Linear sRGB -> XYZ (D50-adapted), from littlecms's sRGB profile (the same adaptation)."""
    global _SRGB_M
    if _SRGB_M is None:
        cms = _cms()
        p = cms.createProfile("sRGB")
        _SRGB_M = np.array([p.red_colorant[0], p.green_colorant[0], p.blue_colorant[0]], dtype=np.float64).T
    return _SRGB_M


@dataclasses.dataclass(frozen=True, eq=False)
class Profile:
    """A parsed ICC profile. ``space``: "RGB" or "GRAY"; ``matrix``: stored linear -> linear sRGB
    (3, 3) or None; ``curves``: per-channel TRC functions or None (LUT profile: ``cms`` is used)."""

    data: bytes
    description: str
    space: str
    matrix: object = None
    curves: tuple = None
    is_srgb: bool = False

    @property
    def matrix_shaper(self):
        return self.curves is not None

    def to_linear_srgb(self, values):
        """float ``(H, W, C)`` stored values in ``[0, 1]`` (C = 1 for GRAY, 3 for RGB) -> float32
        linear sRGB (same C; not clipped: colours outside sRGB's gamut have components < 0 or > 1)."""
        v = np.asarray(values)
        if self.curves is not None:
            lin = np.stack([self.curves[c](v[..., c].astype(np.float64)) for c in range(v.shape[-1])], axis=-1)
            if self.matrix is not None:
                lin = lin @ self.matrix.T
            return lin.astype(np.float32)
        cms = _cms()
        from PIL import Image

        mode = "RGB" if self.space == "RGB" else "L"
        src = cms.ImageCmsProfile(io.BytesIO(self.data))
        t = cms.buildTransform(src, cms.createProfile("sRGB"), mode, mode,
                               renderingIntent=cms.Intent.RELATIVE_COLORIMETRIC)
        u8 = np.rint(np.clip(v if mode == "RGB" else v[..., 0], 0, 1) * 255).astype(np.uint8)
        out = np.asarray(cms.applyTransform(Image.fromarray(u8, mode), t), dtype=np.float32) / 255
        out = out if mode == "RGB" else out[..., None]
        return srgb_to_linear(out.astype(np.float64)).astype(np.float32)


def declares_profile(path, file_format):
    """Whether the PNG or JPEG file ``path`` carries an ICC profile (an ``iCCP`` chunk before the
    image data, or an ``APP2 ICC_PROFILE`` segment before the scan), whether or not it is readable:
    libpng and libjpeg drop a bad one silently, so the reader asks the file. Other formats: False."""
    with open(path, "rb") as fh:
        if file_format == "png":
            fh.seek(8)
            while True:
                head = fh.read(8)
                if len(head) < 8 or head[4:] in (b"IDAT", b"IEND"):
                    return False
                if head[4:] == b"iCCP":
                    return True
                fh.seek(struct.unpack(">I", head[:4])[0] + 4, 1)
        if file_format == "jpeg":
            start = 2
            while True:
                fh.seek(start)
                head = fh.read(4)
                if len(head) < 4 or head[0] != 0xFF or head[1] in (0xD9, 0xDA):  # end of image, start of scan
                    return False
                if head[1] == 0xE2 and fh.read(12) == b"ICC_PROFILE\0":
                    return True
                start += 2 + struct.unpack(">H", head[2:])[0]
    return False


def read_profile(data, where="ICC profile"):
    """Parse profile ``data`` (bytes) -> :class:`Profile`; ImageError if littlecms cannot read it.
    Profiles of other colour spaces (CMYK, Lab, ...) come back with ``space`` set and no curves."""
    data = bytes(data)
    cms = _cms()
    try:
        prof = cms.ImageCmsProfile(io.BytesIO(data)).profile
    except (OSError, ValueError, cms.PyCMSError) as exc:
        raise ImageError(f"{where}: littlecms cannot read it ({str(exc).strip() or 'invalid profile'})") from None
    space = prof.xcolor_space.strip()
    desc = (prof.profile_description or "").strip() or "unnamed"
    if space not in ("RGB", "GRAY"):
        return Profile(data, desc, space)
    tags = _tags(data, where)
    names = (b"rTRC", b"gTRC", b"bTRC") if space == "RGB" else (b"kTRC",)
    if not (all(n in tags for n in names) and (space == "GRAY" or prof.is_matrix_shaper)):
        try:  # a lookup-table profile: littlecms must be able to build the transform
            mode = "RGB" if space == "RGB" else "L"
            cms.buildTransform(cms.ImageCmsProfile(io.BytesIO(data)), cms.createProfile("sRGB"), mode, mode)
        except (OSError, ValueError, cms.PyCMSError) as exc:
            raise ImageError(f"{where}: littlecms cannot convert it to sRGB ({str(exc).strip()})") from None
        return Profile(data, desc, space)
    curves = tuple(_curve(data, *tags[n], where) for n in names)
    matrix = None
    if space == "RGB":
        m = np.array([prof.red_colorant[0], prof.green_colorant[0], prof.blue_colorant[0]], dtype=np.float64).T
        matrix = np.linalg.solve(_srgb_matrix(), m)
    x = np.linspace(0, 1, 1025)
    srgb = all(np.abs(c(x) - srgb_to_linear(x)).max() < 2e-3 for c in curves) and \
        (matrix is None or np.abs(matrix - np.eye(3)).max() < 2e-3)
    return Profile(data, desc, space, matrix, curves, bool(srgb))
