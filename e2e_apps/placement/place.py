"""``place``: scatter objects on coloured-noise points in a rectangle, an image mask or density, or on
a terrain mesh. See :mod:`.points` for the boundary handling and :mod:`.terrain` for meshes."""
import math
import os
import warnings

import numpy as np

from ..errors import InputError, check_count
from ..io.images import read_image
from . import points as P
from .objects import load_mesh, resolve_objects
from .render import GROUND
from .scene import Placement
from .terrain import Heightfield


def _range(value, name, example, positive=False):
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a pair (low, high), got {value!r} (e.g. {name}={example})") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi) or (positive and lo <= 0):
        need = "0 < low <= high" if positive else "low <= high, finite"
        raise InputError(f"{name} must satisfy {need}, got {value!r} (e.g. {name}={example})")
    return lo, hi


def _weight_image(source, what):
    """A weight map ``(rows, cols)`` in ``[0, 1]`` from a path or an array: the mean of the colour
    channels as stored (no transfer curve), times alpha when there is one."""
    if isinstance(source, (str, os.PathLike)):
        img, info = read_image(source, linear=False)
        if info.alpha is not None:
            img = img[..., :-1].mean(-1) * img[..., -1] if img.ndim == 3 and img.shape[-1] > 2 \
                else img[..., 0] * img[..., 1]
    else:
        img = np.asarray(source, dtype=np.float64)
        if img.ndim == 3 and img.shape[-1] in (1, 3):
            img = img.mean(-1)
    if img.ndim == 3:
        img = img[..., :3].mean(-1)
    if img.ndim != 2 or min(img.shape) < 1:
        raise InputError(f"{what} must be an image (rows, cols), got shape {np.shape(img)}")
    if not np.all(np.isfinite(img)):
        raise InputError(f"{what} has NaN/Inf values")
    if img.min() < 0:
        raise InputError(f"{what} has negative values (min {img.min():g}); give weights in [0, 1]")
    return np.asarray(img, np.float64)


def place(n, noise="pink", region=None, density=None, region_mask=None, mesh=None, objects=None, seed=0, *,
          min_distance=None, scale=(0.8, 1.2), rotation=(0.0, 360.0), footprint=None, periodic=False, device="cpu",
          **old):
    """Scatter ``n`` objects on a coloured-noise pattern.

    Parameters
    ----------
    n : int
        Number of instances (exactly this many are placed).
    noise : str
        ``white``, ``blue``, ``green``, ``pink``, ``red`` or ``violet`` (see :data:`.points.NOISES`).
    region : (W, H), optional
        The rectangle ``[0, W] × [0, H]`` in region units; default ``(1, 1)``, the image size in pixels
        with ``region_mask``/``density``, or the mesh's footprint with ``mesh``.
    density : path or array ``(rows, cols)``, optional
        Relative density over the region (scaled so its maximum is 1). Blue noise follows it
        adaptively, other colours by thinning (see :mod:`.points`).
    region_mask : path or array ``(rows, cols)``, optional
        Where objects may go: values >= 0.5 (white). Images are stretched over the region, row 0 at
        the top (``y = H``); alpha, when present, multiplies.
    mesh : path or trimesh.Trimesh, optional
        A ``+y``-up heightfield terrain; objects are lifted onto it (see :mod:`.terrain`).
    objects : None, name, ObjectType, ``{name: weight}`` or list of ``"name[:weight]"``
        What to place; default one ``flower``. Names are ``flower``, ``tree``, ``rock``, sprite images
        with alpha or mesh files; types mix with the given weights.
    seed : int
        Same seed, same output.
    min_distance : float, optional
        Blue noise only: no two instances closer than this (region units).
    scale : (low, high)
        Uniform random factor on the base size, per instance.
    rotation : (low, high)
        Uniform random rotation about the up axis in degrees, per instance.
    footprint : float, optional
        Base footprint diameter in region units, at most 1000 times the region's longer side;
        default the mean spacing ``sqrt(area / n)``.
    periodic : bool
        Use the torus pattern as is: a tileable square region (``W == H``); no mesh.
    device : str
        Torch device of the filter.
    mask, size
        The old names of ``region_mask`` and ``footprint``: they still work for one release, with a
        ``DeprecationWarning``.

    Returns
    -------
    Placement

    Examples
    --------
    >>> from e2e_apps.placement import place
    >>> p = place(300, noise="blue", region=(4, 2), objects=["flower", "rock:0.3"], seed=0)
    >>> p.positions.shape, bool((p.positions[:, 0] < 4).all())
    ((300, 3), True)
    """
    renamed = {"mask": "region_mask", "size": "footprint"}
    if set(old) - set(renamed):
        raise TypeError(f"place() got unexpected keyword arguments {sorted(set(old) - set(renamed))}")
    for name in old:
        warnings.warn(f"place({name}=) is deprecated and will be removed in the next release; use {renamed[name]}=",
                      DeprecationWarning, stacklevel=2)
    mask, size = old.get("mask", region_mask), old.get("size", footprint)
    n = check_count("n", n, example=500)
    noise = P.check_noise(noise)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r} (e.g. seed=0)")
    seed = int(seed)
    types = resolve_objects(objects)
    scale = _range(scale, "scale", "(0.8, 1.2)", positive=True)
    rotation = _range(rotation, "rotation", "(0, 360)")
    if size is not None and not (isinstance(size, (int, float)) and math.isfinite(size) and size > 0):
        raise InputError(f"footprint must be a positive number (region units), got {size!r} (e.g. footprint=0.05)")
    if min_distance is not None:
        if noise != "blue":
            raise InputError(f"min_distance applies to noise='blue' only, got noise={noise!r}")
        if not (isinstance(min_distance, (int, float)) and math.isfinite(min_distance) and min_distance > 0):
            raise InputError(f"min_distance must be a positive number, got {min_distance!r} (e.g. 0.01)")

    field = None
    if mesh is not None:
        if region is not None or periodic:
            raise InputError("mesh sets the region (its footprint); do not pass region or periodic with it")
        import trimesh

        if isinstance(mesh, (str, os.PathLike)):
            field = Heightfield(load_mesh(mesh, "mesh"), f"mesh {os.fspath(mesh)!r}")
        elif isinstance(mesh, trimesh.Trimesh):
            field = Heightfield(mesh)
        else:
            raise InputError(f"mesh must be a file name or a trimesh.Trimesh, got {type(mesh).__name__} "
                             f"(e.g. mesh='assets/place/terrain.obj')")
        origin, region = field.origin, tuple(float(v) for v in field.size)
    else:
        origin = np.zeros(2)
    images = []
    if mask is not None:
        images.append(("mask", (_weight_image(mask, "region_mask") >= 0.5).astype(np.float64), True))
    if density is not None:
        d = _weight_image(density, "density")
        images.append(("density", d / d.max() if d.max() > 0 else d, False))
    if region is None:
        region = (images[0][1].shape[1], images[0][1].shape[0]) if images else (1.0, 1.0)
    region = P.check_region(region)
    if periodic and not math.isclose(region[0], region[1], rel_tol=1e-9):
        raise InputError(f"periodic placement needs a square region (the torus is square), got {region}")

    if size is not None and size * scale[1] > 1000 * max(region):
        raise InputError(f"footprint {size:g} (x scale up to {scale[1]:g}) is over 1000 times the region's longer "
                         f"side {max(region):g}; give it in region units (e.g. footprint=0.05)")
    fill = 1.0
    for what, img, _ in images:
        fill *= float(img.mean())
        if not img.max() > 0:
            raise InputError(f"{what} is empty (all black): nothing to place on; white marks where objects go")
    if field is not None:
        fill *= field.fill

    def weights(xy):
        w = np.ones(len(xy))
        for _, img, nearest in images:
            w *= P.sample_weights(img, xy, region, nearest=nearest)
        if field is not None:
            w *= field.inside(xy + origin)
        return w

    what = " and ".join([w for w, _, _ in images] + (["mesh footprint"] if field is not None else []))
    area = region[0] * region[1] * fill
    if min_distance is not None and min_distance > P.packing_distance(n, area):
        most = int(2 * area / (math.sqrt(3) * min_distance ** 2))
        raise InputError(f"n={n} is impossible with min_distance={min_distance:g}: the area {area:.4g} holds at most "
                         f"about {most} points that far apart (hexagonal packing); lower n or min_distance")
    if density is not None and noise == "blue" and not periodic:
        xy = P.adaptive_points(n, region, weights, fill, seed=seed, device=device)
    elif what:
        xy = P.weighted_points(n, noise, region, weights, fill, seed=seed, device=device, periodic=periodic,
                               what=what)
    elif periodic:
        xy = P.torus_points(n, noise, seed=seed, device=device) * np.asarray(region)
    else:
        xy = P.rectangle_points(n, noise, region, seed=seed, device=device)
    if min_distance is not None:
        xy = P.enforce_min_distance(xy, min_distance, region, periodic=periodic,
                                    allowed=(lambda q: weights(q) > 0) if what else None)
    xy = xy + origin
    z = field.height(xy) if field is not None else np.zeros(n)
    if field is not None:
        z = np.where(np.isnan(z), np.nanmin(field.z), z)  # a point exactly on the footprint's edge

    rng = np.random.default_rng([seed, 2])
    w = np.array([t.weight for t in types])
    ids = rng.choice(len(types), size=n, p=w / w.sum()) if len(types) > 1 else np.zeros(n, np.int64)
    rot = np.radians(rng.uniform(*rotation, size=n))
    base = size if size is not None else math.sqrt(area / n)  # the mean spacing
    scales = base * rng.uniform(*scale, size=n)
    bounds = (float(origin[0]), float(origin[1]), float(origin[0] + region[0]), float(origin[1] + region[1]))
    background = _background(field, images)
    return Placement(np.column_stack([xy, z]), rot, scales, ids.astype(np.int64), types, bounds, noise, seed,
                     background)


def _background(field, images):
    """A callable making the preview background: terrain hillshade, or the ground dimmed outside a
    mask / by the density; None for the plain ground."""
    ground = np.asarray(GROUND, np.float32)
    if field is not None:
        def shaded(rows=512):
            cols = max(1, round(rows * field.size[0] / field.size[1]))
            s = field.shaded(rows, cols)
            rgb = ground * (0.35 + 0.9 * np.nan_to_num(s, nan=0.0))[..., None]
            return np.where(np.isnan(s)[..., None], np.float32(0.02), rgb).astype(np.float32)
        return shaded
    if images:
        w = np.ones_like(images[0][1])
        for _, img, _ in images:
            w = w * img if img.shape == w.shape else w
        return (ground * (0.25 + 0.75 * w)[..., None]).astype(np.float32)
    return None
