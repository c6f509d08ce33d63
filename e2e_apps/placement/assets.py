"""Procedural assets for placement: sprites (top-down RGBA), meshes made of trimesh primitives, and a
small terrain. Everything is generated here, deterministically; :func:`write_assets` writes the same
things to ``assets/place/`` for use in other tools.

The built-in meshes are made at install (:func:`save_builtin_meshes`, run by ``python -m
e2e_apps.precompile``) and read back as :class:`ArrayMesh` arrays, so a placement with built-in
objects imports no trimesh (0.3 s, and scipy.spatial with it); without the saved arrays they are
made here on first use.

Sprites are float32 ``(S, S, 4)``: linear-light RGB and straight alpha, the object seen from above,
its footprint filling the square. Meshes follow glTF: ``+y`` up, footprint centred on the origin in
the ``x``–``z`` plane with diameter 1 (the larger of its ``x`` and ``z`` extents), base at ``y = 0``,
colours as vertex colours.
"""
import dataclasses
import functools
import importlib.metadata
import math
from pathlib import Path

import numpy as np

from ..io.colour import srgb_to_linear
from ..io.tables import read_tables, save_tables, table_path

SPRITE_SIZE = 128
TABLES_DIR = Path(__file__).with_name("__pycache__")  # where the built-in meshes' arrays are saved


def _srgb(rgb):
    return srgb_to_linear(np.asarray(rgb, dtype=np.float32) / 255.0)


def _grid(size):
    """Pixel centres in ``[-1, 1]²`` (x right, y up) and the pixel size in those units."""
    t = (np.arange(size) + 0.5) / size * 2 - 1
    x, y = np.meshgrid(t, -t)
    return x, y, 2.0 / size


def _coverage(signed_distance, px):
    """Anti-aliased coverage of the region where ``signed_distance < 0``."""
    return np.clip(0.5 - signed_distance / px, 0.0, 1.0)


def _over(dst_rgb, dst_a, rgb, a):
    """Straight-alpha 'over' of a layer onto ``(dst_rgb, dst_a)``."""
    out_a = a + dst_a * (1 - a)
    safe = np.where(out_a > 0, out_a, 1.0)[..., None]
    out_rgb = (rgb * a[..., None] + dst_rgb * (dst_a * (1 - a))[..., None]) / safe
    return out_rgb, out_a


def flower_sprite(size=SPRITE_SIZE, petals=6, petal=(236, 112, 170), centre=(250, 204, 60), seed=0):
    """A flower seen from above: ``petals`` elliptic petals around a disc; colours are sRGB bytes."""
    x, y, px = _grid(size)
    rng = np.random.default_rng(seed)
    rgb, alpha = np.zeros(x.shape + (3,), np.float32), np.zeros(x.shape, np.float32)
    petal_lin = _srgb(petal)
    phase = rng.uniform(0, 2 * math.pi)
    for k in range(petals):
        ang = phase + 2 * math.pi * k / petals + rng.normal(0, 0.06)
        u = x * math.cos(ang) + y * math.sin(ang)  # along the petal
        v = -x * math.sin(ang) + y * math.cos(ang)
        a_len, b_wid = 0.5, 0.26
        q = np.hypot((u - 0.47) / a_len, v / b_wid)
        cov = _coverage((q - 1) * b_wid, px)
        shade = np.clip(0.55 + 0.55 * u, 0.45, 1.0)[..., None]  # darker towards the centre
        edge = np.clip(1 - 0.35 * np.clip(q - 0.8, 0, 1) / 0.2, 0.6, 1.0)[..., None]
        rgb, alpha = _over(rgb, alpha, petal_lin * shade * edge, cov * 0.97)
    r = np.hypot(x, y)
    disc = _coverage(r - 0.2, px)
    dots = 0.75 + 0.25 * np.cos(40 * r) * np.cos(9 * np.arctan2(y, x))
    centre_rgb = _srgb(centre) * (dots * np.clip(1.1 - r * 2, 0.6, 1.0))[..., None]
    rgb, alpha = _over(rgb, alpha, centre_rgb, disc)
    return np.concatenate([rgb, alpha[..., None]], -1).astype(np.float32)


def _blob(x, y, radius, bumps, rng):
    """Signed distance-like field of a wobbly disc: ``r - R(θ)``."""
    theta = np.arctan2(y, x)
    wobble = sum(rng.uniform(0.02, 0.08) * np.cos(k * theta + rng.uniform(0, 2 * math.pi)) for k in bumps)
    return np.hypot(x, y) - radius * (1 + wobble)


def _sphere_shade(x, y, cx, cy, radius, light=(-0.5, 0.5, 0.7)):
    """Lambert shading of a sphere cap seen from above, light from the upper left."""
    dx, dy = (x - cx) / radius, (y - cy) / radius
    nz = np.sqrt(np.clip(1 - dx * dx - dy * dy, 0, 1))
    lx, ly, lz = np.asarray(light) / np.linalg.norm(light)
    return np.clip(dx * lx + dy * ly + nz * lz, 0, 1)


def tree_sprite(size=SPRITE_SIZE, seed=0):
    """A tree crown seen from above: overlapping shaded leaf clumps."""
    x, y, px = _grid(size)
    rng = np.random.default_rng(seed)
    rgb, alpha = np.zeros(x.shape + (3,), np.float32), np.zeros(x.shape, np.float32)
    dark, light = _srgb((34, 85, 40)), _srgb((112, 168, 72))
    clumps = [(0.0, 0.0, 0.62)] + [(0.52 * math.cos(a), 0.52 * math.sin(a), 0.42)
                                    for a in np.linspace(0, 2 * math.pi, 7, endpoint=False) + rng.uniform(0, 1)]
    for cx, cy, rad in sorted(clumps, key=lambda c: -math.hypot(c[0], c[1])):
        rad *= rng.uniform(0.85, 1.0)
        cov = _coverage(_blob(x - cx, y - cy, rad, (5, 7, 11), rng), px)
        s = _sphere_shade(x, y, cx, cy, rad * 1.1)[..., None]
        rgb, alpha = _over(rgb, alpha, dark + (light - dark) * s, cov)
    return np.concatenate([rgb, alpha[..., None]], -1).astype(np.float32)


def rock_sprite(size=SPRITE_SIZE, seed=0):
    """A rock seen from above: a shaded, irregular grey blob."""
    x, y, px = _grid(size)
    rng = np.random.default_rng(seed)
    cov = _coverage(_blob(x, y, 0.86, (2, 3, 5), rng), px)
    s = _sphere_shade(x, y, 0, 0, 0.95)[..., None]
    grain = 1 + 0.03 * np.sin(23 * x + 3 * np.sin(17 * y)) * np.cos(19 * y)
    rgb = (_srgb((70, 68, 66)) + (_srgb((176, 172, 164)) - _srgb((70, 68, 66))) * s) * grain[..., None]
    return np.concatenate([rgb, cov[..., None]], -1).astype(np.float32)


# ----------------------------------------------------------------------------------------- meshes
def _coloured(mesh, rgb):
    mesh.visual.vertex_colors = np.tile(np.r_[np.asarray(rgb, np.uint8), 255], (len(mesh.vertices), 1))
    return mesh


def normalise_mesh(mesh, sink=0.0):
    """Scale and move a ``+y``-up mesh to the asset frame: footprint centred, diameter 1, base at
    ``y = -sink`` (a fraction of the height; rocks sit a little in the ground)."""
    mesh = mesh.copy()
    lo, hi = mesh.bounds
    diameter = max(hi[0] - lo[0], hi[2] - lo[2])
    if not diameter > 0:
        diameter = max(hi - lo) or 1.0
    shift = -np.array([(lo[0] + hi[0]) / 2, lo[1], (lo[2] + hi[2]) / 2])
    mesh.apply_translation(shift)
    mesh.apply_scale(1.0 / diameter)
    mesh.apply_translation([0, -sink * mesh.bounds[1][1], 0])
    return mesh


def _z_up_to_y_up(mesh):
    import trimesh

    mesh.apply_transform(trimesh.transformations.rotation_matrix(-math.pi / 2, [1, 0, 0]))
    return mesh


def flower_mesh(petals=6, petal=(236, 112, 170), centre=(250, 204, 60)):
    """A flower: a stem, ``petals`` flattened ellipsoids and a centre sphere (y-up, diameter 1)."""
    import trimesh

    parts = [_coloured(trimesh.creation.cylinder(radius=0.025, height=0.5, sections=10), (60, 130, 50))]
    parts[0].apply_translation([0, 0, 0.25])
    for k in range(petals):
        ang = 2 * math.pi * k / petals
        p = trimesh.creation.icosphere(subdivisions=1)
        p.apply_scale([0.22, 0.1, 0.03])
        p.apply_transform(trimesh.transformations.rotation_matrix(ang, [0, 0, 1]))
        p.apply_translation([0.22 * math.cos(ang), 0.22 * math.sin(ang), 0.5])
        parts.append(_coloured(p, petal))
    c = trimesh.creation.icosphere(subdivisions=2, radius=0.08)
    c.apply_translation([0, 0, 0.52])
    parts.append(_coloured(c, centre))
    return normalise_mesh(_z_up_to_y_up(trimesh.util.concatenate(parts)))


def tree_mesh():
    """A conifer: a cylinder trunk and three stacked cones (y-up, crown diameter 1)."""
    import trimesh

    trunk = _coloured(trimesh.creation.cylinder(radius=0.07, height=0.5, sections=12), (110, 74, 46))
    trunk.apply_translation([0, 0, 0.25])
    parts = [trunk]
    for k, (radius, z0) in enumerate([(0.5, 0.35), (0.4, 0.75), (0.3, 1.1)]):
        cone = _coloured(trimesh.creation.cone(radius=radius, height=0.75 - 0.1 * k, sections=16),
                         (40 + 12 * k, 105 + 15 * k, 50))
        cone.apply_translation([0, 0, z0])
        parts.append(cone)
    return normalise_mesh(_z_up_to_y_up(trimesh.util.concatenate(parts)))


def rock_mesh(seed=0):
    """A rock: an icosphere with smooth random bumps, flattened, sunk 15 % into the ground."""
    import trimesh

    rng = np.random.default_rng(seed)
    m = trimesh.creation.icosphere(subdivisions=3)
    v = m.vertices
    bump = np.zeros(len(v))
    for _ in range(6):
        d = rng.normal(size=3)
        bump += rng.uniform(0.04, 0.1) * np.cos(rng.uniform(1.5, 3.5) * v @ (d / np.linalg.norm(d)) + rng.uniform(0, 6))
    m.vertices = v * (1 + bump)[:, None] * [1.0, 0.8, 0.55]
    return normalise_mesh(_z_up_to_y_up(_coloured(m, (128, 124, 118))), sink=0.15)


def terrain_mesh(cells=40, extent=(20.0, 20.0), relief=2.0, seed=0):
    """A rolling heightfield terrain (y-up, ``x`` in ``[0, W]``, ``z`` in ``[-H, 0]``), ``cells²`` quads.

    Plane coordinates are ``(x, -z)``, so the terrain covers ``[0, W] × [0, H]`` seen from above."""
    import trimesh

    rng = np.random.default_rng(seed)
    width, height = extent
    u, v = np.meshgrid(np.linspace(0, 1, cells + 1), np.linspace(0, 1, cells + 1))
    h = np.zeros_like(u)
    for _ in range(6):
        cx, cy, s, a = rng.uniform(0, 1), rng.uniform(0, 1), rng.uniform(0.12, 0.3), rng.uniform(-0.6, 1.0)
        h += a * np.exp(-((u - cx) ** 2 + (v - cy) ** 2) / (2 * s * s))
    h += 0.08 * np.sin(9 * u + 2) * np.cos(7 * v)
    h = (h - h.min()) / (np.ptp(h) or 1.0) * relief
    verts = np.stack([u * width, h, -v * height], -1).reshape(-1, 3)
    idx = np.arange((cells + 1) ** 2).reshape(cells + 1, cells + 1)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    faces = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    mesh = trimesh.Trimesh(verts, faces, process=False)
    if mesh.face_normals[:, 1].mean() < 0:
        mesh.invert()
    return _coloured(mesh, (120, 150, 90))


_MAKERS = {"flower": (flower_sprite, flower_mesh), "tree": (tree_sprite, tree_mesh), "rock": (rock_sprite, rock_mesh)}
BUILTINS = tuple(_MAKERS)


@dataclasses.dataclass(frozen=True, eq=False)
class ArrayMesh:
    """A triangle mesh as arrays, in the attributes a placement reads from a ``trimesh.Trimesh``:
    ``vertices`` float64 ``(V, 3)``, ``faces`` int64 ``(F, 3)``, ``vertex_normals`` float64
    ``(V, 3)`` (unit) and ``visual.vertex_colors`` uint8 ``(V, 4)`` (sRGB + alpha)."""

    vertices: np.ndarray
    faces: np.ndarray
    vertex_normals: np.ndarray
    vertex_colors: np.ndarray

    @property
    def visual(self):
        return self

    def to_trimesh(self):
        """The same mesh as a ``trimesh.Trimesh``."""
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, vertex_colors=self.vertex_colors, process=False)


_MESH_ARRAYS = ("vertices", "faces", "vertex_normals", "vertex_colors")


def _mesh_file(name):
    here = Path(__file__)
    return table_path(TABLES_DIR, f"mesh-{name}", name, here.read_bytes(), np.__version__,
                      importlib.metadata.version("trimesh"))


def builtin_mesh(name, read=True):
    """The mesh of a built-in object type as an :class:`ArrayMesh`: read from the saved arrays, or
    made with trimesh (``read=False``: always made)."""
    arrays = read_tables(_mesh_file(name), _MESH_ARRAYS) if read else None
    if arrays is None:
        mesh = _MAKERS[name][1]()
        arrays = {"vertices": np.asarray(mesh.vertices, np.float64), "faces": np.asarray(mesh.faces, np.int64),
                  "vertex_normals": np.asarray(mesh.vertex_normals, np.float64),
                  "vertex_colors": np.asarray(mesh.visual.vertex_colors, np.uint8)}
    for a in arrays.values():
        a.setflags(write=False)
    return ArrayMesh(**arrays)


def save_builtin_meshes():
    """Make and save the built-in meshes' arrays (for :func:`builtin_mesh`); returns their number."""
    for name in BUILTINS:
        mesh = builtin_mesh(name, read=False)
        save_tables(_mesh_file(name), {k: getattr(mesh, k) for k in _MESH_ARRAYS})
    return len(BUILTINS)


@functools.lru_cache(maxsize=None)
def builtin(name):
    """``(sprite, mesh)`` of a built-in object type (``flower``, ``tree`` or ``rock``), made once;
    both read-only (the mesh an :class:`ArrayMesh`)."""
    sprite = _MAKERS[name][0]()
    sprite.setflags(write=False)
    return sprite, builtin_mesh(name)


def write_assets(folder):
    """Write ``flower.png``, ``tree.png``, ``rock.png`` (sprites), ``flower.glb``, ``tree.glb``,
    ``rock.glb`` (meshes) and ``terrain.obj`` to ``folder``; returns the paths."""
    import trimesh

    from ..io.outputs import atomic_write
    from ..io.images import write_image

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name in BUILTINS:
        sprite, mesh = builtin(name)
        write_image(folder / f"{name}.png", sprite, bits=8, linear=True)
        data = trimesh.Scene(mesh.to_trimesh()).export(file_type="glb")
        atomic_write(folder / f"{name}.glb", lambda tmp, d=data: Path(tmp).write_bytes(d))
        paths += [folder / f"{name}.png", folder / f"{name}.glb"]
    text = trimesh.exchange.obj.export_obj(terrain_mesh(), include_color=False, include_normals=False)
    atomic_write(folder / "terrain.obj", lambda tmp: Path(tmp).write_text(text))
    return paths + [folder / "terrain.obj"]
