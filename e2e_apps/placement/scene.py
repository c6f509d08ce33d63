"""The result of a placement and its exports: CSV, JSON, PLY, glTF binary and a top-down preview."""
import dataclasses
import json
import os
from pathlib import Path

import numpy as np

from ..io.outputs import atomic_write
from ..errors import InputError
from . import gltf, render as _render

CSV_COLUMNS = ("x", "y", "z", "rotation", "scale", "object")


def _check_extension(path, allowed, what):
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext not in allowed:
        raise InputError(f"{what} {os.fspath(path)!r}: use a {' or '.join(allowed)} file name")
    return ext


def _csv_field(text):
    """``text`` quoted as RFC 4180 asks when it holds a comma, a quote or a line break."""
    return '"' + text.replace('"', '""') + '"' if any(c in text for c in ',"\r\n') else text


def _write_or_return(data, path):
    if path is None:
        return data
    mode = "wb" if isinstance(data, bytes) else "w"

    def write(tmp):
        with open(tmp, mode) as fh:
            fh.write(data)

    atomic_write(path, write)
    return Path(path)


@dataclasses.dataclass(eq=False)
class Placement:
    """Placed instances (``n`` of them) and what they are.

    Attributes
    ----------
    positions : ndarray float64 ``(n, 3)``
        Plane ``x``, ``y`` and height ``z``, in region units (right-handed, ``z`` up; seen from above
        ``x`` points right and ``y`` up the page).
    rotations : ndarray float64 ``(n,)``
        Radians about the up axis, counter-clockwise seen from above.
    scales : ndarray float64 ``(n,)``
        Footprint diameter of each instance in region units (assets have footprint 1).
    object_ids : ndarray int64 ``(n,)``
        Index into ``objects``.
    objects : tuple of :class:`~e2e_apps.placement.objects.ObjectType`
    bounds : tuple ``(x0, y0, x1, y1)``
        The region's rectangle.
    noise : str
    seed : int
    background : None, linear RGB array ``(rows, cols, 3)`` or a callable returning one
        What :meth:`render` draws under the sprites by default.
    """

    positions: np.ndarray
    rotations: np.ndarray
    scales: np.ndarray
    object_ids: np.ndarray
    objects: tuple
    bounds: tuple
    noise: str = "white"
    seed: int = 0
    background: object = None

    def __len__(self):
        return len(self.positions)

    @property
    def names(self):
        """Object name of every instance, ``(n,)`` str array."""
        return np.asarray([o.name for o in self.objects])[self.object_ids]

    def to_csv(self, path=None):
        """Columns ``x,y,z,rotation,scale,object`` (rotation in degrees, object by name), one row per
        instance. Returns the text, or writes it atomically to ``path`` and returns the path."""
        table = np.column_stack([self.positions, np.degrees(self.rotations), self.scales]).tolist()
        quoted = [_csv_field(o.name) for o in self.objects]
        names = [quoted[k] for k in self.object_ids.tolist()]
        lines = [",".join(CSV_COLUMNS)] + [f"{x:.9g},{y:.9g},{z:.9g},{r:.9g},{s:.9g},{name}"
                                           for (x, y, z, r, s), name in zip(table, names)]
        text = "\n".join(lines) + "\n"
        if path is not None:
            _check_extension(path, (".csv",), "CSV output")
        return _write_or_return(text, path)

    def to_dict(self):
        """Plain data: metadata and one record per instance (rotation in degrees)."""
        x0, y0, x1, y1 = (float(v) for v in self.bounds)
        rows = np.column_stack([self.positions, np.degrees(self.rotations), self.scales]).tolist()
        names = self.names.tolist()
        return {"noise": self.noise, "seed": int(self.seed), "bounds": [x0, y0, x1, y1],
                "units": {"position": "region units, z up", "rotation": "degrees about z, counter-clockwise",
                          "scale": "footprint diameter in region units"},
                "objects": [{"name": o.name, "weight": float(o.weight)} for o in self.objects],
                "instances": [dict(x=r[0], y=r[1], z=r[2], rotation=r[3], scale=r[4], object=nm)
                              for r, nm in zip(rows, names)]}

    def to_json(self, path=None):
        """:meth:`to_dict` as JSON text, or written atomically to ``path``."""
        if path is not None:
            _check_extension(path, (".json",), "JSON output")
        return _write_or_return(json.dumps(self.to_dict(), separators=(",", ":")) + "\n", path)

    def to_ply(self, path=None):
        """A binary little-endian PLY point cloud: ``x y z`` (float32, ``z`` up) and per-vertex
        ``rotation`` (degrees), ``scale`` and ``object`` (uint8 index; the names are in comments)."""
        if len(self.objects) > 256:
            raise InputError(f"PLY stores the object index as uint8: at most 256 types, got {len(self.objects)}")
        rec = np.zeros(len(self), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rotation", "<f4"),
                                         ("scale", "<f4"), ("object", "u1")])
        rec["x"], rec["y"], rec["z"] = self.positions.T
        rec["rotation"], rec["scale"], rec["object"] = np.degrees(self.rotations), self.scales, self.object_ids
        names = "".join(f"comment object {k} {o.name}\n" for k, o in enumerate(self.objects))
        header = (f"ply\nformat binary_little_endian 1.0\ncomment e2e-place noise {self.noise} seed {self.seed}\n"
                  f"{names}element vertex {len(self)}\nproperty float x\nproperty float y\nproperty float z\n"
                  f"property float rotation\nproperty float scale\nproperty uchar object\nend_header\n")
        if path is not None:
            _check_extension(path, (".ply",), "PLY output")
        return _write_or_return(header.encode("ascii") + rec.tobytes(), path)

    def to_gltf(self, path=None, gpu_instancing=False):
        """A ``.glb`` scene: one mesh per object type, one node per instance, or with ``gpu_instancing``
        one ``EXT_mesh_gpu_instancing`` node per type (see :mod:`.gltf`). Bytes, or written to ``path``."""
        if path is not None:
            _check_extension(path, (".glb",), "glTF output")
        return _write_or_return(gltf.glb_bytes(self, gpu_instancing=gpu_instancing), path)

    def render(self, path=None, size=1024, background=None):
        """Top-down preview, linear RGB ``(rows, cols, 3)`` float32 (see :mod:`.render`); with
        ``path`` also written as an image (sRGB PNG, TIFF, EXR, JPEG)."""
        if not (isinstance(size, (int, np.integer)) and 16 <= size <= 16384):
            raise InputError(f"preview size must be an integer in 16..16384 pixels, got {size!r} (e.g. 1024)")
        img = _render.render(self, size=int(size), background=background)
        if path is not None:
            from ..io.images import write_image

            write_image(path, img, linear=True)
        return img

