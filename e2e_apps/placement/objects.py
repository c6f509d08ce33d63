"""Object types to scatter: a name, a mixing weight, a sprite (for previews) and a mesh (for glTF).

An object is named by a built-in (``flower``, ``tree``, ``rock``), a sprite image with alpha (``.png``,
``.tif``, ``.exr``, …) or a mesh file (``.obj``, ``.glb``, ``.gltf``, ``.ply``, ``.stl``, ``.off``). Mesh files
are taken as glTF does, ``+y`` up, and are normalised to the asset frame of :mod:`.assets`
(footprint diameter 1, base at ``y = 0``). A sprite-only type is written to glTF as a flat textured quad
(see :mod:`.gltf`); a mesh-only type is previewed as a shaded blob in the mesh's mean colour.
"""
import dataclasses
import math
import os

import numpy as np

from ..errors import InputError, quote
from ..io.colour import srgb_to_linear
from ..io.images import read_image
from . import assets

MESH_EXTENSIONS = (".obj", ".glb", ".gltf", ".ply", ".stl", ".off")


@dataclasses.dataclass(frozen=True, eq=False)
class ObjectType:
    """One kind of object.

    Attributes
    ----------
    name : str
    weight : float
        Relative frequency among the types (> 0).
    sprite : ndarray float32 ``(rows, cols, 4)`` or None
        Top-down view, linear RGB with straight alpha; its longer side spans the footprint.
    mesh : trimesh.Trimesh, :class:`~.assets.ArrayMesh` (the built-ins) or None
        ``+y`` up, footprint diameter 1 centred on the origin, base at ``y = 0``.
    """

    name: str
    weight: float = 1.0
    sprite: object = None
    mesh: object = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.strip() or any(ord(c) < 32 for c in self.name):
            raise InputError(f"object name must be a non-empty single-line string, got {self.name!r}")
        if not (isinstance(self.weight, (int, float)) and math.isfinite(self.weight) and self.weight > 0):
            raise InputError(f"object {self.name!r}: weight must be a positive number, got {self.weight!r} "
                             f"(e.g. 'tree:2')")
        if self.sprite is None and self.mesh is None:
            raise InputError(f"object {self.name!r} needs a sprite or a mesh")

    def preview_sprite(self):
        """The sprite, or a shaded blob in the mesh's mean vertex colour."""
        if self.sprite is not None:
            return self.sprite
        colour = srgb_to_linear(np.asarray(self.mesh.visual.vertex_colors, np.float32)[:, :3].mean(0) / 255)
        disc = assets.rock_sprite(seed=len(self.name))  # a shaded blob, recoloured
        grey = disc[..., :3].mean(-1, keepdims=True) / max(float(disc[..., :3].mean()), 1e-6)
        rgb = np.clip(grey * colour, 0, 1)
        return np.concatenate([rgb, disc[..., 3:]], -1).astype(np.float32)


#: Largest vertex coordinate accepted: glTF stores float32, and areas and normals (squares and
#: cross products of coordinates) must stay finite in float64.
MAX_COORDINATE = 1e12


def check_vertices(mesh, what):
    """Raise InputError for an empty mesh or vertices that are NaN/Inf or beyond :data:`MAX_COORDINATE`
    (run it before anything computes with them)."""
    if len(mesh.faces) == 0 or len(mesh.vertices) == 0:
        raise InputError(f"{what}: mesh has no triangles")
    v = np.asarray(mesh.vertices)
    if not np.all(np.isfinite(v)):
        raise InputError(f"{what}: mesh has NaN/Inf vertices")
    if np.abs(v).max() > MAX_COORDINATE:
        raise InputError(f"{what}: vertex coordinates up to {np.abs(v).max():.3g}; at most {MAX_COORDINATE:g} are "
                         f"accepted (rescale the mesh)")


def check_manifold(mesh, what):
    """Raise InputError for an empty mesh, bad vertices (:func:`check_vertices`), or edges shared by
    more than two faces."""
    check_vertices(mesh, what)
    _, counts = np.unique(mesh.edges_sorted, axis=0, return_counts=True)
    bad = int((counts > 2).sum())
    if bad:
        raise InputError(f"{what}: mesh is non-manifold ({bad} edges shared by more than two faces); repair it, "
                         f"e.g. in Blender (Mesh > Clean Up) or with trimesh")


def load_mesh(path, what="mesh"):
    """Load a mesh file (a scene is flattened into one mesh) with merged vertices; InputError when it
    cannot be read or is empty or non-manifold."""
    p = os.fspath(path)
    ext = os.path.splitext(p)[1].lower()
    if ext not in MESH_EXTENSIONS:
        raise InputError(f"{what} {p!r}: unsupported extension {ext or '(none)'}; use one of "
                         f"{', '.join(MESH_EXTENSIONS)}")
    if not os.path.isfile(p):
        raise InputError(f"{what} {p!r}: no such file")
    import trimesh

    try:
        loaded = trimesh.load(p, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds for bad files
        raise InputError(f"{what} {p!r}: cannot read it as a mesh ({type(exc).__name__}: "
                         f"{str(exc).splitlines()[0] if str(exc) else 'no details'})") from None
    if not isinstance(loaded, trimesh.Trimesh):
        raise InputError(f"{what} {p!r}: holds no triangle mesh")
    check_vertices(loaded, f"{what} {p!r}")
    loaded.merge_vertices()
    check_manifold(loaded, f"{what} {p!r}")
    return loaded


def load_sprite(path):
    """A sprite image: RGBA (or grey + alpha); InputError when it has no alpha channel."""
    img, info = read_image(path)
    if info.alpha is None:
        raise InputError(f"sprite {os.fspath(path)!r} has no alpha channel ({', '.join(info.channels)}); give an "
                         f"RGBA image whose transparent pixels are the background")
    if img.shape[-1] == 2:
        img = np.concatenate([np.repeat(img[..., :1], 3, -1), img[..., 1:]], -1)
    return img


def _from_name(text, weight):
    name = str(text)
    if name.lower() in assets.BUILTINS:
        sprite, mesh = assets.builtin(name.lower())
        return ObjectType(name.lower(), weight, sprite, mesh)
    ext = os.path.splitext(name)[1].lower()
    base = os.path.splitext(os.path.basename(name))[0]
    if ext in MESH_EXTENSIONS:
        import trimesh

        mesh = load_mesh(name, "object")
        visual = mesh.visual  # textures and face colours become vertex colours (glTF COLOR_0)
        colours = visual.to_color().vertex_colors if hasattr(visual, "to_color") else visual.vertex_colors
        mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=colours)
        return ObjectType(base, weight, None, assets.normalise_mesh(mesh))
    if ext:
        return ObjectType(base, weight, load_sprite(name), None)
    raise InputError(f"unknown object {name!r}; use {', '.join(assets.BUILTINS)}, a sprite image with alpha "
                     f"(.png) or a mesh file ({', '.join(MESH_EXTENSIONS)})")


def parse_spec(text):
    """``"name[:weight]"`` -> ``(name, weight)``; a Windows drive colon is not a weight."""
    head, sep, tail = str(text).rpartition(":")
    if sep and head and not (len(head) == 1 and tail.startswith(("\\", "/"))):
        try:
            return head, float(tail)
        except ValueError:
            raise InputError(f"object {quote(text)}: the weight after ':' must be a number (e.g. tree:2)") from None
    return str(text), 1.0


def resolve_objects(objects):
    """Object types from ``None`` (a flower), a name, an :class:`ObjectType`, a ``{name: weight}``
    mapping or a sequence of names (``"tree:2"``) and ObjectTypes. Returns a tuple of ObjectType."""
    if objects is None:
        objects = ["flower"]
    elif isinstance(objects, (str, os.PathLike, ObjectType)):
        objects = [objects]
    elif isinstance(objects, dict):
        objects = [ObjectType(o.name, float(w), o.sprite, o.mesh) if isinstance(o, ObjectType)
                   else _from_name(o, float(w)) for o, w in objects.items()]
    types = []
    for item in objects:
        types.append(item if isinstance(item, ObjectType) else _from_name(*parse_spec(os.fspath(item))))
    if not types:
        raise InputError("objects is empty; give at least one, e.g. objects=['flower', 'tree:0.5']")
    names = [t.name for t in types]
    if len(set(names)) != len(names):
        raise InputError(f"objects have repeated names {names}; give each type once")
    return tuple(types)
