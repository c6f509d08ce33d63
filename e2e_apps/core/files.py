"""Filter files (plain ``.npz`` arrays, never pickles) and the registry of shipped filters.

A file holds ``weights`` ``(L, m)`` float64 and ``config``, a JSON string of the hyper-parameters
(:meth:`~.record.FilterRecord.config`). ``filters/manifest.json`` lists every shipped filter with its
sha256, program, training record and evaluation metrics (:mod:`e2e_apps.names` finds them); loading a
shipped filter checks the hash. Files load as :class:`~.record.FilterRecord` (plain numpy data);
training builds its torch module from one (``Filter.from_record``).
"""
import hashlib
import json
import zipfile
from pathlib import Path

import numpy as np

from ..errors import FilterFileError, InputError
from ..io.outputs import atomic_write
from ..names import find_filter, shipped
from .record import FilterRecord

FORMAT = 1
#: Largest |weight| a filter file may hold. Shipped filters stay below 0.6; with the guarded
#: denominator ``1 + Σ|k|`` the update saturates long before this (it then no longer depends on the
#: weights' size), so larger weights mark a broken or tampered file.
MAX_WEIGHT = 100.0


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def save_filter(filt, path, overwrite=True, settings=None):
    """Write ``filt`` to ``path`` (``.npz``) atomically (``overwrite=False``: refuse an existing
    file); returns its sha256. ``settings``: an optional JSON-able dict of how an application uses
    the filter (e.g. a dither mask filter's slabs and passes), read back as ``filt.settings``."""
    config = json.dumps({"format": FORMAT, **filt.config()}, sort_keys=True)
    weights = filt.numpy_weights()
    extra = {} if settings is None else {"settings": np.array(json.dumps(settings, sort_keys=True))}

    def write(tmp):
        with open(tmp, "wb") as fh:
            np.savez(fh, weights=weights, config=np.array(config), **extra)

    atomic_write(path, write, force=overwrite)
    return sha256(path)


def read_filter(path, expected_sha256=None):
    """Load a filter file as plain data (:class:`~.record.FilterRecord`, no torch), checking its hash
    when ``expected_sha256`` is given.

    Raises :class:`FilterFileError` for missing, corrupt, pickled, tampered or ill-shaped files."""
    path = Path(path)
    if not path.is_file():
        raise FilterFileError(f"filter file {str(path)!r} does not exist")
    if expected_sha256 and sha256(path) != expected_sha256:
        raise FilterFileError(f"filter file {str(path)!r} fails its sha256 check (tampered or corrupt); reinstall it")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (ValueError, OSError, zipfile.BadZipFile, EOFError):
        raise FilterFileError(f"filter file {str(path)!r} is not a plain-array .npz (corrupt, truncated, or it "
                              f"holds pickled objects, which are never loaded)") from None
    if set(arrays) - {"settings"} != {"weights", "config"}:
        raise FilterFileError(f"filter file {str(path)!r} must hold arrays 'weights' and 'config' (and optionally "
                              f"'settings'), has {sorted(arrays)}")
    try:
        config = json.loads(str(arrays["config"]))
        if config.pop("format") != FORMAT:
            raise ValueError("unsupported format version")
        weights = np.asarray(arrays["weights"], dtype=np.float64)
        empty = FilterRecord(**config)
    except (ValueError, TypeError, KeyError, InputError) as exc:
        raise FilterFileError(f"filter file {str(path)!r} has a bad config ({exc})") from None
    if weights.shape != empty.weights.shape or not np.all(np.isfinite(weights)):
        raise FilterFileError(f"filter file {str(path)!r}: weights must be finite with shape "
                              f"{empty.weights.shape}, got {weights.shape}")
    if np.abs(weights).max(initial=0.0) > MAX_WEIGHT:
        raise FilterFileError(f"filter file {str(path)!r}: weights up to {np.abs(weights).max():.3g} in size; a "
                              f"filter's weights stay within ±{MAX_WEIGHT:g} (trained ones within ±1), so the file "
                              f"is broken or tampered with")
    try:
        settings = json.loads(str(arrays["settings"])) if "settings" in arrays else {}
    except ValueError:
        raise FilterFileError(f"filter file {str(path)!r} has bad settings (not JSON)") from None
    return FilterRecord(weights, settings, **config)


def load_filter(name="blue-d2"):
    """A shipped filter by id, or a ``.npz`` path, as plain data (:class:`~.record.FilterRecord`, no
    torch). A short id (``"blue-d2"``) names its newest version; a full id (``"blue-d2.v1"``) that
    version, so old outputs stay reproducible. A filter object (a record or the trainable
    ``Filter``) is returned as it is.

    An unknown id raises :class:`InputError` listing the known ids."""
    if hasattr(name, "to_record"):
        return name
    entry = find_filter(name)
    if entry is not None:
        return read_filter(entry["path"], entry["sha256"])
    if str(name).endswith(".npz") or Path(str(name)).is_file():
        return read_filter(name)
    raise InputError(unknown_filter_message(str(name)))


def unknown_filter_message(name):
    """Why ``name`` names no shipped filter, and what exists: for ids ``{pattern}-d{D}`` it says
    whether the pattern (e.g. a colour of noise) is unknown or only shipped in other dimensions."""
    import re

    ids = shipped()
    dims = {}  # pattern -> dimensions it is shipped in
    for i in ids:
        pattern, _, dim = i.rpartition("-d")
        dims.setdefault(pattern, []).append(dim)
    match = re.fullmatch(r"(.+)-d(\d+)(?:\.v\d+)?", name)
    pattern, dim = match.groups() if match else (None, None)
    same_dim = sorted(p for p, d in dims.items() if dim in d)
    if name in dims:
        reason = f": give the dimension, e.g. {name}-d{dims[name][0]}"
    elif pattern in dims:
        reason = f": {pattern!r} is shipped for D = {', '.join(dims[pattern])}, not {dim}"
    elif match and same_dim:
        reason = f": no {pattern!r} pattern is shipped; in {dim}D there are {', '.join(same_dim)}"
    elif match:
        shipped_dims = sorted({d for v in dims.values() for d in v}, key=int)
        reason = f": no filter is shipped for D = {dim} (shipped dimensions: {', '.join(shipped_dims)})"
    else:
        reason = ""
    return f"unknown filter {name!r}{reason}; known filters: {', '.join(ids) or 'none shipped'} (or pass a .npz file)"
