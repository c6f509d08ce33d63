"""Point-set files: ``.npy``, ``.txt`` (whitespace or comma separated) and ``.csv`` (header ``x,y[,z…]``).

:func:`read_points` returns ``(N, D)`` float64; it checks that the file holds a finite, rectangular
numeric table but not the value range (the analysis functions check ``[0, 1)``). :func:`write_points`
chooses the format by extension and writes atomically (temporary file in the same folder, then
``os.replace``), so a reader never sees a partial file.

Text formats: one point a line, coordinates separated by whitespace and/or commas; blank lines and
lines starting with ``#`` are skipped, and a first line without numbers (a header such as
``x,y``) is skipped too.

Examples
--------
>>> import numpy as np, tempfile, os
>>> p = os.path.join(tempfile.mkdtemp(), "pts.csv")
>>> _ = write_points(p, np.array([[0.25, 0.5], [0.75, 0.125]]))
>>> read_points(p).tolist()
[[0.25, 0.5], [0.75, 0.125]]
"""
import re
import zipfile
from pathlib import Path

import numpy as np

from .outputs import atomic_write
from ..errors import InputError, PointsFileError

FORMATS = (".npy", ".txt", ".csv")
_SPLIT = re.compile(r"[,\s;]+")


def _format(path, what):
    ext = Path(path).suffix.lower()
    if ext not in FORMATS:
        raise InputError(f"{what} {str(path)!r} has an unsupported extension {ext or '(none)'!r}; "
                         f"use one of {', '.join(FORMATS)} (e.g. points.npy)")
    return ext


def count_points(path):
    """The number of points in the file ``path``, before reading it: exact for ``.npy`` (from its
    header; 0 if unreadable, left to :func:`read_points`), estimated for text from the file's size and
    the lines of its first 64 KiB."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            if path.suffix.lower() == ".npy":
                major, _ = np.lib.format.read_magic(fh)
                shape = (np.lib.format.read_array_header_1_0 if major == 1 else
                         np.lib.format.read_array_header_2_0)(fh, max_header_size=10_000)[0]
                return int(shape[0]) if shape else 1
            head = fh.read(1 << 16)
    except (OSError, ValueError):
        return 0
    lines = max(head.count(b"\n"), 1)
    return int(path.stat().st_size / (len(head) / lines))


def read_points(path, max_points=None):
    """Read a point set.

    Parameters
    ----------
    path : str or Path
        ``.npy`` (a 2D float array ``(N, D)``, or 1D ``(N,)`` read as ``(N, 1)``; no pickles),
        ``.txt`` or ``.csv`` (see the module docstring).
    max_points : int, optional
        Refuse a file of more points (:func:`count_points`, checked before reading it).

    Returns
    -------
    ndarray float64 ``(N, D)``, ``N >= 1``.

    Raises
    ------
    PointsFileError (an OSError)
        Missing or unreadable file, corrupt ``.npy``.
    InputError (a ValueError)
        Wrong extension, non-numeric or ragged rows, NaN/Inf, empty, wrong dimensionality.
    """
    path = Path(path)
    ext = _format(path, "points file")
    if not path.is_file():
        raise PointsFileError(f"points file {str(path)!r} does not exist" if not path.exists()
                              else f"points file {str(path)!r} is not a regular file")
    count = count_points(path) if max_points is not None else 0
    if max_points is not None and count > max_points:
        raise InputError(f"points file {str(path)!r} holds {'about ' if ext != '.npy' else ''}{count} "
                         f"points, more than the limit of {max_points} (--max-points); raise it for a larger run")
    if ext == ".npy":
        try:
            arr = np.load(path, allow_pickle=False)
        except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
            why = "no .npy header; pickled data is never loaded" if "pickle" in str(exc) else \
                f"{type(exc).__name__}: {exc}"
            raise PointsFileError(f"points file {str(path)!r} is not a valid .npy array ({why}); "
                                  f"accepted: .npy, .txt, .csv of N rows of D coordinates") from None
        if not isinstance(arr, np.ndarray) or arr.dtype.kind not in "fiub":
            raise InputError(f"points file {str(path)!r} must hold a numeric array, "
                             f"got dtype {getattr(arr, 'dtype', '?')}")
        arr = arr.astype(np.float64)
        if arr.ndim == 1:
            arr = arr[:, None]
        if arr.ndim != 2:
            raise InputError(f"points file {str(path)!r} must hold an (N, D) array, got shape {arr.shape} "
                             f"(several realisations go in several files)")
    else:
        arr = _read_text(path)
    if arr.shape[0] < 1 or arr.shape[1] < 1:
        raise InputError(f"points file {str(path)!r} holds no points (shape {arr.shape}); expected (N, D) with N >= 1")
    bad = ~np.isfinite(arr)
    if bad.any():
        row = int(np.argwhere(bad)[0][0])
        raise InputError(f"points file {str(path)!r} has NaN or Inf (first at point {row}); pass finite coordinates")
    return arr


def _read_text(path):
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"points file {str(path)!r} is not UTF-8 text; "
                         f"{path.suffix} files hold one point a line") from None
    except OSError as exc:
        raise PointsFileError(f"points file {str(path)!r} cannot be read ({exc.strerror or exc})") from None
    rows, width, first = [], None, True
    for lineno, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        tokens = [t for t in _SPLIT.split(line) if t]
        try:
            values = [float(t) for t in tokens]
        except ValueError:
            if first and not any(_is_number(t) for t in tokens):
                first = False  # a header line such as "x,y"
                continue
            bad = next(t for t in tokens if not _is_number(t))
            raise InputError(f"points file {str(path)!r}, line {lineno}: {bad!r} is not a number; "
                             f"expected one point a line, e.g. '0.25 0.5'") from None
        first = False
        if width is None:
            width = len(values)
        elif len(values) != width:
            raise InputError(f"points file {str(path)!r}, line {lineno}: {len(values)} coordinates, but the "
                             f"first point has {width}; every line needs the same number (ragged table)")
        rows.append(values)
    if not rows:
        raise InputError(f"points file {str(path)!r} holds no points; expected one point a line, e.g. '0.25 0.5'")
    return np.array(rows, dtype=np.float64)


def _is_number(token):
    try:
        float(token)
        return True
    except ValueError:
        return False


def write_points(path, points, overwrite=True):
    """Write ``points`` ``(N, D)`` (or ``(N,)`` for 1D) to ``path``, format by extension.

    ``.npy``: float64 array; ``.txt``: space separated, 17 significant digits (round-trips
    exactly); ``.csv``: comma separated with a header ``x,y,z`` (``x0,x1,…`` above 3D).
    Written atomically; the folder is created if needed; ``overwrite=False`` refuses an existing
    file. Returns the path.
    """
    path = Path(path)
    ext = _format(path, "output file")
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"points must be a numeric (N, D) array, got {type(points).__name__}") from None
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise InputError(f"points must have shape (N, D) with N >= 1, got {np.shape(points)} (e.g. (1024, 2))")
    if not np.all(np.isfinite(arr)):
        raise InputError("points contain NaN or Inf; only finite coordinates can be written")
    def write(tmp):
        with open(tmp, "wb") as fh:
            if ext == ".npy":
                np.save(fh, arr, allow_pickle=False)
            elif ext == ".txt":
                np.savetxt(fh, arr, fmt="%.17g", delimiter=" ")
            else:
                d = arr.shape[1]
                names = ["x", "y", "z"][:d] if d <= 3 else [f"x{i}" for i in range(d)]
                np.savetxt(fh, arr, fmt="%.17g", delimiter=",", header=",".join(names), comments="")

    atomic_write(path, write, force=overwrite)
    return path
