"""glTF 2.0 binary (``.glb``) scenes of a placement: one mesh per object type, instanced.

Default: one node per instance, ``{"mesh": type, "translation", "rotation", "scale"}``, all children
of a root node ``placement``; every glTF reader understands it. With ``gpu_instancing=True`` each
type is one node carrying ``EXT_mesh_gpu_instancing`` (``TRANSLATION``/``ROTATION``/``SCALE``
accessors, one entry per instance), which engines draw in one call; the extension is then listed
as required, since a reader without it would draw each type once.

A type with a sprite and no mesh becomes a textured quad: the top-down sprite lies flat, just
above the ground (``y = 0.002`` footprints, clear of a flat terrain), its longer side spanning the
footprint, double-sided and alpha-blended; the sprite is embedded as an sRGB PNG.

Coordinates: a placement's plane ``(x, y)`` and height ``z`` (right-handed, ``z`` up) become glTF's
``+y``-up frame as ``(x, z, -y)``; a rotation by ``θ`` about ``z`` becomes the quaternion
``(0, sin θ/2, 0, cos θ/2)`` about ``+y``.
"""
import contextlib
import gc
import json
import struct

import numpy as np

FLOAT, UINT32, UBYTE = 5126, 5125, 5121
SPRITE_LIFT = 0.002  # height of a sprite quad above the ground, in footprints
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


class _Buffer:
    """The binary chunk, built from 4-byte aligned views."""

    def __init__(self):
        self.parts, self.length, self.views, self.accessors = [], 0, [], []

    def view(self, data, target=None):
        """Append ``data`` (bytes) as a buffer view; return its index."""
        view = {"buffer": 0, "byteOffset": self.length, "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self.views.append(view)
        pad = (-len(data)) % 4
        self.parts += [data, b"\0" * pad]
        self.length += len(data) + pad
        return len(self.views) - 1

    def add(self, array, component, kind, target=None, normalized=False, bounds=False):
        acc = {"bufferView": self.view(np.ascontiguousarray(array).tobytes(), target), "componentType": component,
               "count": int(len(array)), "type": kind}
        if normalized:
            acc["normalized"] = True
        if bounds:
            acc["min"] = np.asarray(array).min(0).astype(float).tolist()
            acc["max"] = np.asarray(array).max(0).astype(float).tolist()
        self.accessors.append(acc)
        return len(self.accessors) - 1


def _mesh_entry(buf, mesh, name, material):
    attributes = {
        "POSITION": buf.add(mesh.vertices.astype(np.float32), FLOAT, "VEC3", ARRAY_BUFFER, bounds=True),
        "NORMAL": buf.add(mesh.vertex_normals.astype(np.float32), FLOAT, "VEC3", ARRAY_BUFFER),
    }
    colours = getattr(mesh.visual, "vertex_colors", None)
    if colours is not None and len(colours) == len(mesh.vertices):
        attributes["COLOR_0"] = buf.add(np.asarray(colours, np.uint8), UBYTE, "VEC4", ARRAY_BUFFER, normalized=True)
    indices = buf.add(mesh.faces.astype(np.uint32).ravel(), UINT32, "SCALAR", ELEMENT_ARRAY_BUFFER)
    return {"name": name, "primitives": [{"attributes": attributes, "indices": indices, "material": material}]}


def _sprite_entry(buf, doc, sprite, name):
    """A flat quad textured with ``sprite`` (rows, cols, 4 linear RGB + straight alpha): a mesh
    entry whose material and texture are appended to ``doc``."""
    from io import BytesIO

    from PIL import Image

    from ..io.colour import linear_to_srgb

    rows, cols = sprite.shape[:2]
    rgba = np.concatenate([linear_to_srgb(np.clip(sprite[..., :3], 0, 1)), np.clip(sprite[..., 3:], 0, 1)], -1)
    png = BytesIO()
    Image.fromarray(np.round(rgba * 255).astype(np.uint8), "RGBA").save(png, "PNG")
    doc.setdefault("images", []).append({"name": name, "mimeType": "image/png", "bufferView": buf.view(png.getvalue())})
    doc.setdefault("samplers", [{"magFilter": 9729, "minFilter": 9987, "wrapS": 33071, "wrapT": 33071}])
    doc.setdefault("textures", []).append({"sampler": 0, "source": len(doc["images"]) - 1})
    doc["materials"].append({"name": name, "alphaMode": "BLEND", "doubleSided": True, "pbrMetallicRoughness": {
        "baseColorTexture": {"index": len(doc["textures"]) - 1}, "metallicFactor": 0.0, "roughnessFactor": 1.0}})
    half = 0.5 * np.array([cols, rows]) / max(rows, cols)
    # plane (x, y) -> glTF (x, -z); image row 0 is the far edge (y maximal), i.e. z minimal, v = 0
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], np.float32) * half
    position = np.column_stack([corners[:, 0], np.full(4, SPRITE_LIFT), corners[:, 1]]).astype(np.float32)
    normal = np.tile(np.float32([0, 1, 0]), (4, 1))
    uv = np.float32([[0, 0], [1, 0], [1, 1], [0, 1]])
    faces = np.uint32([0, 2, 1, 0, 3, 2])  # counter-clockwise seen from +y
    attributes = {"POSITION": buf.add(position, FLOAT, "VEC3", ARRAY_BUFFER, bounds=True),
                  "NORMAL": buf.add(normal, FLOAT, "VEC3", ARRAY_BUFFER),
                  "TEXCOORD_0": buf.add(uv, FLOAT, "VEC2", ARRAY_BUFFER)}
    indices = buf.add(faces, UINT32, "SCALAR", ELEMENT_ARRAY_BUFFER)
    return {"name": name, "primitives": [{"attributes": attributes, "indices": indices,
                                          "material": len(doc["materials"]) - 1}]}


def instance_transforms(positions, rotations, scales):
    """glTF ``(translation (n, 3), rotation quaternion xyzw (n, 4), scale (n, 3))`` as float32."""
    p = np.asarray(positions, np.float64)
    t = np.stack([p[:, 0], p[:, 2], -p[:, 1]], -1)
    half = 0.5 * np.asarray(rotations, np.float64)
    zero = np.zeros_like(half)
    q = np.stack([zero, np.sin(half), zero, np.cos(half)], -1)
    s = np.repeat(np.asarray(scales, np.float64)[:, None], 3, 1)
    return t.astype(np.float32), q.astype(np.float32), s.astype(np.float32)


def glb_bytes(placement, gpu_instancing=False):
    """The ``.glb`` file of a :class:`~e2e_apps.placement.Placement` as bytes."""
    buf = _Buffer()
    doc = {"asset": {"version": "2.0", "generator": "e2e-apps e2e-place"}, "scene": 0,
           "scenes": [{"name": "placement", "nodes": [0]}], "nodes": [{"name": "placement", "children": []}],
           "meshes": [], "materials": [{"name": "vertex colour", "pbrMetallicRoughness": {
               "baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0.0, "roughnessFactor": 0.9}}]}
    mesh_of = {}
    for k, obj in enumerate(placement.objects):
        mesh_of[k] = len(doc["meshes"])
        if obj.mesh is not None:
            doc["meshes"].append(_mesh_entry(buf, obj.mesh, obj.name, 0))
        else:
            doc["meshes"].append(_sprite_entry(buf, doc, obj.sprite, obj.name))
    t, q, s = instance_transforms(placement.positions, placement.rotations, placement.scales)
    nodes, children = doc["nodes"], doc["nodes"][0]["children"]
    ids = np.asarray(placement.object_ids)
    per_node = []  # (type, instance indices) written as one node each
    for k, obj in enumerate(placement.objects):
        which = np.flatnonzero(ids == k)
        if gpu_instancing and len(which):
            ext = {"attributes": {"TRANSLATION": buf.add(t[which], FLOAT, "VEC3"),
                                  "ROTATION": buf.add(q[which], FLOAT, "VEC4"),
                                  "SCALE": buf.add(s[which], FLOAT, "VEC3")}}
            children.append(len(nodes))
            nodes.append({"name": obj.name, "mesh": mesh_of[k], "extensions": {"EXT_mesh_gpu_instancing": ext}})
        else:
            per_node.append((k, which))
    if gpu_instancing and len(nodes) > 1:
        doc["extensionsUsed"] = doc["extensionsRequired"] = ["EXT_mesh_gpu_instancing"]
    # Instance nodes are formatted straight to JSON text (%.9g: float32 round-trips), which is
    # several times faster than building 10⁴ dicts and dumping them; the cyclic garbage collector
    # is paused meanwhile, as a full collection over torch's objects would cost more than the rest.
    with _gc_paused():
        instance_text = _instance_nodes(placement, per_node, mesh_of, t, q, s)
    children.extend(range(len(nodes), len(nodes) + len(instance_text)))
    binary = b"".join(buf.parts)
    if binary:
        doc["buffers"] = [{"byteLength": len(binary)}]
        doc["bufferViews"], doc["accessors"] = buf.views, buf.accessors
    doc.pop("nodes")
    node_text = [json.dumps(n, separators=(",", ":")) for n in nodes] + instance_text
    text = (json.dumps(doc, separators=(",", ":"))[:-1] + ',"nodes":[' + ",".join(node_text) + "]}").encode()
    text += b" " * ((-len(text)) % 4)
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text
    if binary:
        chunks += struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<III", 0x46546C67, 2, 12 + len(chunks)) + chunks


@contextlib.contextmanager
def _gc_paused():
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def _instance_nodes(placement, per_node, mesh_of, t, q, s):
    """JSON text of one node per instance, type by type in ``per_node`` order."""
    out = []
    for k, which in per_node:
        name = json.dumps(placement.objects[k].name)[1:-1].replace("%", "%%")
        template = ('{"name":"' + name + '.%d","mesh":' + str(mesh_of[k]) + ',"translation":[%.9g,%.9g,%.9g],'
                    '"rotation":[%.9g,%.9g,%.9g,%.9g],"scale":[%.9g,%.9g,%.9g]}')
        table = np.column_stack([which, t[which], q[which], s[which]]).tolist()
        out += [template % (int(row[0]), *row[1:]) for row in table]
    return out
