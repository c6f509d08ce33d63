"""Helpers shared by the CLI tests: run a ``main``, fingerprint files, check clean failures, and
make the bad inputs every image-reading CLI must reject."""
import hashlib
import importlib.util
import json
import shutil
import struct
import subprocess
import sys
import tempfile
import zlib
from pathlib import Path

import numpy as np

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


def load_script(path):
    """A script of ``scripts/`` as a module, its folder on the path as when it runs (so its sibling
    imports resolve)."""
    path = Path(path)
    if str(path.parent) not in sys.path:
        sys.path.append(str(path.parent))
    spec = importlib.util.spec_from_file_location(f"script_{path.parent.name}_{path.stem}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def run(fn, argv, capsys):
    try:
        rc = fn([str(a) for a in argv])
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def sha(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def listing(folder):
    return sorted(p.name for p in Path(folder).iterdir())


def assert_clean_failure(rc, err, folder, before, inputs=()):
    """Exit 2, one line on stderr, no traceback, nothing new in ``folder``, inputs untouched."""
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("e2e-") and "Traceback" not in err
    assert listing(folder) == before
    for path, digest in inputs:
        assert sha(path) == digest


def _chunk(kind, data):
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def png_header_only(width, height):
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", zlib.compress(b"\0" * 100))
            + _chunk(b"IEND", b""))


def bad_image(tmp_path, kind, grey):
    """A bad input of ``kind`` (missing, empty, text, truncated, folder, zero, bomb, nan, inf) in ``tmp_path``."""
    p = tmp_path / f"{kind}.png"
    if kind == "missing":
        return p
    if kind == "empty":
        p.write_bytes(b"")
    elif kind == "text":
        p.write_text("definitely not a PNG")
    elif kind == "truncated":
        data = grey.read_bytes()
        p.write_bytes(data[: len(data) // 3])
    elif kind == "folder":
        p = tmp_path / "empty_folder"
        p.mkdir()
    elif kind == "zero":
        p.write_bytes(png_header_only(0, 0))
    elif kind == "bomb":
        p.write_bytes(png_header_only(200000, 200000))
    elif kind in ("nan", "inf"):
        import OpenImageIO as oiio

        p = tmp_path / f"{kind}.exr"
        a = np.full((8, 8, 3), 0.5, np.float32)
        a[2, 2, 0] = np.nan if kind == "nan" else np.inf
        out = oiio.ImageOutput.create(str(p))
        out.open(str(p), oiio.ImageSpec(8, 8, 3, oiio.HALF))
        out.write_image(a)
        out.close()
    return p


REPO = Path(__file__).resolve().parents[1]


def gltf_validator_available():
    """Whether ``node`` and the Khronos ``gltf-validator`` package (``npm install gltf-validator`` in
    the repository) are installed."""
    return shutil.which("node") is not None and (REPO / "node_modules" / "gltf-validator").is_dir()


def validate_glb(data):
    """Validate ``.glb`` bytes (or a path) with the Khronos glTF validator when it is installed:
    no errors, no warnings, no empty nodes. Returns the report, or None when the validator is absent."""
    if not gltf_validator_available():
        return None
    if isinstance(data, (str, Path)):
        data = Path(data).read_bytes()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scene.glb"
        path.write_bytes(data)
        proc = subprocess.run(["node", str(REPO / "tests" / "gltf_validate.cjs"), str(path)], capture_output=True,
                              text=True, cwd=REPO, timeout=120)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    codes = [m["code"] for m in report["messages"]]
    assert report["numErrors"] == 0 and report["numWarnings"] == 0, report["messages"][:5]
    assert "NODE_EMPTY" not in codes, codes[:5]
    return report
