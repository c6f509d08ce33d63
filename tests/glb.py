"""Reading the GLB files the tests write: the JSON chunk, the binary chunk and accessor data."""
import json
import struct

import numpy as np

from e2e_apps.placement.gltf import FLOAT, UBYTE, UINT32


def read_glb(data):
    """``(json dict, binary chunk bytes)`` of a ``.glb`` file's bytes (for inspection and tests)."""
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic != 0x46546C67 or version != 2 or length != len(data):
        raise ValueError("not a glTF 2.0 binary file")
    n, kind = struct.unpack_from("<II", data, 12)
    doc = json.loads(data[20:20 + n])
    binary = b""
    if 20 + n < len(data):
        m, _ = struct.unpack_from("<II", data, 20 + n)
        binary = data[28 + n:28 + n + m]
    return doc, binary


def accessor_array(doc, binary, index):
    """The data of accessor ``index`` as a numpy array ``(count, components)``."""
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = {FLOAT: np.float32, UINT32: np.uint32, UBYTE: np.uint8}[acc["componentType"]]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc["type"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    return np.frombuffer(binary, dtype, acc["count"] * width, start).reshape(acc["count"], width)
