"""Tables built at install and read back: arrays saved as ``.npz`` under a name that hashes what
made them (inputs, source files, library versions), so a stale table is never read. Built by
``python -m e2e_apps.precompile`` for the palettes' mixers and the built-in placement meshes."""
import hashlib
import os
import tempfile
import zipfile

import numpy as np


def table_path(folder, prefix, *parts):
    """``folder / f"{prefix}-{digest}.npz"``, the digest (24 hex) of ``parts`` (bytes or str)."""
    h = hashlib.sha256()
    for part in parts:
        h.update(part.encode() if isinstance(part, str) else bytes(part))
        h.update(b"\0")
    return folder / f"{prefix}-{h.hexdigest()[:24]}.npz"


def read_tables(path, names):
    """``{name: array}`` for ``names`` from ``path``, or None if it is absent, cut short or lacks one."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return {name: z[name] for name in names}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None


def save_tables(path, arrays):
    """Write ``arrays`` (``{name: array}``) to ``path`` atomically (compressed, mode 644)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(f, **arrays)
        os.chmod(tmp, 0o644)  # package data, as the rest of the install
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
