"""Environment-map lighting integrands: irradiance from equirectangular maps.

Definitions
-----------
* **Maps** are equirectangular, width = 2 × height, row 0 = up (+z), column 0 = azimuth 0. Pixel
  ``(i, j)`` of an ``H × W`` map sees the direction with polar angle ``θ = π (i + ½) / H`` and
  azimuth ``φ = 2π (j + ½) / W``: ``ω = (sin θ cos φ, sin θ sin φ, cos θ)``. EXR and HDR files are
  read with OpenImageIO as linear light.
* **Radiance** ``L`` is the Rec. 709 luminance ``0.2126 R + 0.7152 G + 0.0722 B`` of the map, read
  bilinearly (periodic in azimuth, clamped at the poles). **Fireflies are clamped**: values above
  the 99.9th percentile of the map's pixel luminances are set to that percentile, so a sun that
  covers a few pixels cannot dominate the error statistics.
* **Irradiance** for a unit normal ``n``: ``E(n) = ∫_{H(n)} L(ω) cos θ dω``. A point ``u ∈ [0, 1)²``
  goes to the unit disk by the concentric map (Shirley–Chiu), then up to the cosine-weighted
  hemisphere around ``n`` (Malley's method: ``z = sqrt(1 − |d|²)``, in the orthonormal frame of
  Duff et al. 2017). The integrand is ``f_n(u) = π L(ω(u))``, so ``E(n) ≈ π/N Σ_j L(ω(u_j))``.
* **Reference** ``∫ f_n`` (and its variance) is computed by the midpoint rule on a ``Q × Q`` grid
  in ``u`` (``quadrature``, default 256): the integral of exactly the function the estimates
  sample.
* **Training draws** a map uniformly and a normal uniformly on the sphere for each integrand.

:func:`procedural_sky` makes the bundled maps (sky gradient, sun disc and glow, ground, a few
bright windows); `scripts/make_assets.py` writes them as small EXR files.
"""
import math
import os
from pathlib import Path

import numpy as np
import torch

from ..program import concentric_disk
from ...errors import ImageError, InputError, check_count
from ...io.images import read_image
from .base import Integrands, TaskFamily, bilinear, pad_image

__all__ = ["EnvmapFamily", "envmap_luminance", "read_envmap", "hemisphere_directions", "equirect_coords",
           "procedural_sky", "LUMINANCE", "FIREFLY_PERCENTILE"]

LUMINANCE = (0.2126, 0.7152, 0.0722)  #: Rec. 709 luminance weights
FIREFLY_PERCENTILE = 99.9  #: luminance percentile at which map values are clamped
ENVMAP_EXTENSIONS = (".exr", ".hdr")


def envmap_luminance(image, name="envmap", percentile=FIREFLY_PERCENTILE):
    """Validated, firefly-clamped luminance of an equirectangular map.

    ``image`` ``(H, W)`` or ``(H, W, C)``, C = 1 (Y), 2 (Y + alpha), 3 (RGB) or 4 (RGBA); alpha is
    ignored. Returns float64 ``(H, W)`` with every value at most the ``percentile``-th percentile of
    the luminances. Raises :class:`InputError` for NaN/Inf or negative radiance and for maps that
    are not 2:1."""
    a = np.asarray(image, dtype=np.float64)
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or a.shape[-1] not in (1, 2, 3, 4):
        raise InputError(f"{name}: an environment map must be (H, W) or (H, W, C) with C in 1..4, "
                         f"got {np.shape(image)}")
    h, w = a.shape[:2]
    if h < 2 or w != 2 * h:
        raise InputError(f"{name}: an equirectangular map must be twice as wide as high (e.g. 256x128), got {w}x{h}")
    if not np.isfinite(a).all():
        raise InputError(f"{name}: the map has NaN or Inf values; fix the file (e.g. clamp it) first")
    colour = a[..., :3] if a.shape[-1] >= 3 else a[..., :1]
    if colour.min() < 0:
        raise InputError(f"{name}: radiance must be >= 0, the map has values down to {colour.min():.3g}")
    lum = colour @ np.asarray(LUMINANCE) if colour.shape[-1] == 3 else colour[..., 0]
    return np.minimum(lum, np.percentile(lum, percentile))


def read_envmap(path, max_pixels=None):
    """Read an EXR/HDR environment map (OpenImageIO) → clamped luminance ``(H, W)`` float64."""
    image, _ = read_image(path, linear=True, max_pixels=max_pixels)
    return envmap_luminance(image, name=os.fspath(path))


def cosine_hemisphere(u):
    """Concentric map + Malley lift: ``u`` ``(..., 2)`` in ``[0, 1)²`` → local directions
    ``(..., 3)`` on the upper hemisphere (+z), cosine-distributed for uniform ``u``."""
    d = 2.0 * concentric_disk(u) - 1.0  # unit disk
    z = torch.sqrt((1.0 - (d**2).sum(-1)).clamp(min=1e-12))
    return torch.cat([d, z[..., None]], -1)


def normal_frames(normals):
    """Orthonormal frames ``(T, 3, 3)`` (rows: tangent, bitangent, normal) around unit ``normals``
    ``(T, 3)``, without a singularity (Duff et al. 2017)."""
    nx, ny, nz = normals.unbind(-1)
    sign = torch.where(nz >= 0, 1.0, -1.0).to(normals)
    a = -1.0 / (sign + nz)
    b = nx * ny * a
    t1 = torch.stack([1.0 + sign * nx * nx * a, sign * b, -sign * nx], -1)
    t2 = torch.stack([b, sign + ny * ny * a, -ny], -1)
    return torch.stack([t1, t2, normals], -2)


def hemisphere_directions(u, normals):
    """``u`` ``(T, M, 2)`` and unit ``normals`` ``(T, 3)`` → world directions ``(T, M, 3)``,
    cosine-distributed on the hemisphere around each normal."""
    return cosine_hemisphere(u) @ normal_frames(normals.to(u))


def equirect_coords(directions):
    """Unit directions ``(..., 3)`` → equirectangular map coordinates ``(..., 2)`` in ``[0, 1]²``:
    column ``φ / 2π`` and row ``θ / π`` (row 0 = +z)."""
    x, y, z = directions.unbind(-1)
    theta = torch.atan2(torch.sqrt(x * x + y * y + 1e-30), z)
    phi = torch.atan2(y, x)
    return torch.stack([torch.remainder(phi / (2 * math.pi), 1.0), theta / math.pi], -1)


class EnvmapFamily(TaskFamily):
    """Irradiance integrands ``f_n(u) = π L(ω(u))`` of one or more environment maps.

    Parameters
    ----------
    maps : list of arrays ``(H, W[, C])``
        Equirectangular maps (linear radiance); validated and clamped with :func:`envmap_luminance`.
    names : list of str, optional
        For messages and the spec.
    quadrature : int
        Grid size ``Q`` of the midpoint rule for references (``Q²`` fetches per integrand).
    """

    def __init__(self, maps, names=None, quadrature=256):
        if not len(maps):
            raise InputError("EnvmapFamily needs at least one map")
        names = list(names) if names is not None else [f"map {k}" for k in range(len(maps))]
        if len(names) != len(maps):
            raise InputError(f"EnvmapFamily got {len(maps)} maps but {len(names)} names")
        self.names = names
        self.maps = [envmap_luminance(m, name) for m, name in zip(maps, names)]
        self.padded = {torch.float64: [pad_image(m[None], wrap_x=True, wrap_y=False) for m in self.maps]}
        self.quadrature = check_count("quadrature", quadrature, example=256)
        self.spec = "envmap:" + ",".join(names)

    @classmethod
    def from_spec(cls, arg):
        """The family of the spec ``"envmap:ARG"`` (ARG a file or folder, :meth:`from_path`)."""
        if not arg:
            raise InputError("task 'envmap' needs a file or folder, e.g. 'envmap:assets/envmaps'")
        return cls.from_path(arg)

    @classmethod
    def from_path(cls, path, **kwargs):
        """A family from one EXR/HDR file or every ``.exr``/``.hdr`` file in a folder (sorted)."""
        p = Path(path)
        if p.is_dir():
            files = sorted(f for f in p.iterdir() if f.suffix.lower() in ENVMAP_EXTENSIONS)
            if not files:
                raise ImageError(f"{p}: no .exr or .hdr environment maps in this folder")
        elif p.exists():
            files = [p]
        else:
            raise ImageError(f"{p}: no such environment map file or folder")
        fam = cls([read_envmap(f) for f in files], [str(f) for f in files], **kwargs)
        fam.spec = f"envmap:{path}"
        return fam

    def integrand(self, which, normals, u):
        """``π L(ω(u))`` for integrand ``t`` of map ``which[t]`` and normal ``normals[t]``:
        ``u`` ``(T, M, 2)`` → ``(T, M)``."""
        return self._radiance(which, cosine_hemisphere(u) @ normal_frames(normals.to(u)))

    def _radiance(self, which, directions):
        """``π L`` along world ``directions`` ``(T, M, 3)`` in map ``which[t]`` → ``(T, M)``."""
        uv = equirect_coords(directions)
        out = torch.empty(uv.shape[:2], dtype=uv.dtype, device=uv.device)
        for k in np.unique(which):
            rows = torch.as_tensor(np.flatnonzero(which == k), device=uv.device)
            image = self._padded(uv.dtype)[k].to(uv.device)
            out[rows] = bilinear(image, uv[rows].reshape(1, -1, 2)).reshape(len(rows), -1)
        return math.pi * out

    def _padded(self, dtype):
        """The padded maps (for :func:`bilinear`) in ``dtype``, converted once."""
        if dtype not in self.padded:
            self.padded[dtype] = [m.to(dtype) for m in self.padded[torch.float64]]
        return self.padded[dtype]

    def moments(self, which, normals, chunk=8):
        """Integral and variance of each integrand by the ``Q × Q`` midpoint rule (float32
        fetches, float64 sums) → ``(T,), (T,)`` float64."""
        q = self.quadrature
        g = (torch.arange(q, dtype=torch.float64) + 0.5) / q
        local = cosine_hemisphere(torch.stack(torch.meshgrid(g, g, indexing="xy"), -1).reshape(-1, 2)).float()
        frames = normal_frames(torch.as_tensor(normals, dtype=torch.float64)).float()
        mean, square = [], []
        with torch.no_grad():
            for s in range(0, len(which), chunk):
                vals = self._radiance(which[s:s + chunk], local @ frames[s:s + chunk]).double()
                mean.append(vals.mean(-1))
                square.append((vals**2).mean(-1))
        mean, square = torch.cat(mean), torch.cat(square)
        return mean, (square - mean**2).clamp(min=0)

    def draw(self, count, rng):
        """``count`` integrands: a map uniformly at random and a normal uniform on the sphere each."""
        which = rng.integers(len(self.maps), size=count)
        v = rng.normal(size=(count, 3))
        normals = torch.as_tensor(v / np.linalg.norm(v, axis=1, keepdims=True))
        reference, variance = self.moments(which, normals)
        return Integrands(lambda u: self.integrand(which, normals, u), reference, variance)


def _pixel_directions(height):
    """Directions of the pixel centres of a ``height × 2·height`` map → ``(H, W, 3)``."""
    theta = math.pi * (np.arange(height) + 0.5) / height
    phi = 2 * math.pi * (np.arange(2 * height) + 0.5) / (2 * height)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    return np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1)


def procedural_sky(width=256, seed=0):
    """A procedural environment map ``(width/2, width, 3)`` float32, linear radiance.

    Sky gradient (horizon to zenith), a sun disc of radius 2.5° (radiance 2000–6000) with a glow,
    a darker ground below the horizon and 0–4 bright windows (radiance 10–40) near the horizon;
    sun position, colours and windows come from ``seed``."""
    if not (isinstance(width, int) and width >= 8 and width % 2 == 0):
        raise InputError(f"width must be an even integer >= 8, got {width!r} (e.g. width=256)")
    rng = np.random.default_rng([7, seed])
    d = _pixel_directions(width // 2)
    elev = np.arcsin(np.clip(d[..., 2], -1, 1))
    sun_elev, sun_az = np.radians(rng.uniform(3, 70)), rng.uniform(0, 2 * math.pi)
    sun = np.array([math.cos(sun_elev) * math.cos(sun_az), math.cos(sun_elev) * math.sin(sun_az), math.sin(sun_elev)])
    angle = np.arccos(np.clip(d @ sun, -1, 1))
    zenith = np.array([0.15, 0.3, 0.8]) * rng.uniform(0.5, 1.5)
    horizon = np.array([0.8, 0.75, 0.7]) * rng.uniform(0.6, 1.4)
    mix = np.clip(elev / (math.pi / 2), 0, 1)[..., None] ** 0.5
    sky = (1 - mix) * horizon + mix * zenith
    sky = sky + np.array([1.0, 0.8, 0.6]) * rng.uniform(0.5, 2.0) * np.exp(-angle / 0.25)[..., None]
    sky = np.where((angle < np.radians(2.5))[..., None], rng.uniform(2000, 6000) * np.array([1.0, 0.95, 0.85]), sky)
    ground = np.array([0.35, 0.3, 0.25]) * rng.uniform(0.3, 1.0) * (0.4 + 0.6 * np.exp(elev)[..., None])
    image = np.where((elev >= 0)[..., None], sky, ground)
    az = np.remainder(np.arctan2(d[..., 1], d[..., 0]), 2 * math.pi)
    for _ in range(rng.integers(0, 5)):
        centre, half = rng.uniform(0, 2 * math.pi), np.radians(rng.uniform(5, 15))
        low, high = np.radians(rng.uniform(2, 10)), np.radians(rng.uniform(20, 40))
        inside = (np.abs(np.angle(np.exp(1j * (az - centre)))) < half) & (elev > low) & (elev < high)
        image = np.where(inside[..., None], rng.uniform(10, 40) * np.array([1.0, 0.97, 0.9]), image)
    return image.astype(np.float32)
