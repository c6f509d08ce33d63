"""The output rule of every writer and command, in one place.

- **Atomic.** A file is written to a temporary file beside its target and renamed into place only
  when complete, so a reader never sees a partial file and a failure leaves nothing behind.
- **No silent replacement.** With ``force=False`` an existing output is refused up front
  (:func:`check_output`) and again at the final rename, which is exclusive (a hard link, which
  fails if the name exists): of two runs racing for one new output, the second refuses.
  ``force=True`` replaces it (``os.replace``).
- **An input is never an output**, not even with ``force``: paths are compared after resolving
  symlinks, and hard links count as the same file.
- **Folders**: a missing output folder is created (like ``mkdir -p``) when the first file is
  written, and removed again if the run fails and it is still empty.
- **No leftovers**: temporary files are named ``.{NAME}.{PID}-{RANDOM}.e2e-tmp{EXT}``. A run that
  was killed (SIGKILL) cannot remove its own; the next write of the same ``NAME`` removes those whose
  process is gone.

Errors are :class:`~e2e_apps.errors.OutputError` (an ``OSError``) naming the user's path, never a
temporary name, and saying what to do.
"""
import contextlib
import errno
import os
import re
import tempfile
from pathlib import Path

from ..errors import OutputError, shorten

TEMP_MARK = ".e2e-tmp"
NAME_MAX = 255  #: bytes in one file or folder name (Linux, macOS, Windows)
_TEMP = re.compile(r"\.(?P<name>.+)\.(?P<pid>\d+)-[^.]+" + re.escape(TEMP_MARK) + r"[^/]*$")


def same_file(a, b):
    """Whether paths ``a`` and ``b`` name one file: equal after resolving symlinks, or hard links
    of one inode. Missing files compare by resolved path."""
    try:
        if Path(a).resolve() == Path(b).resolve():
            return True
        return os.path.exists(a) and os.path.exists(b) and os.path.samefile(a, b)
    except (OSError, ValueError):
        return False


def _existing_ancestor(folder):
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return folder


def check_output(path, *, protect=(), force=False, extensions=None, flag="-o"):
    """Validate an output path before any work is done; return its extension (lower case).

    Refuses (:class:`OutputError`): an extension not in ``extensions`` (if given), a path that is
    one of ``protect`` (the inputs; even with ``force``), a folder, an existing file without
    ``force``, and a folder that cannot be made or written. ``flag`` names the option in messages.
    """
    p = os.fspath(path)
    ext = os.path.splitext(p)[1].lower()
    if extensions is not None and ext not in extensions:
        raise OutputError(f"{flag} {p}: cannot write {ext or 'files without an extension'}; use one of "
                          f"{', '.join(sorted(extensions))}")
    for q in protect or ():
        if q is not None and same_file(p, q):
            raise OutputError(f"{flag} {p}: is also an input; an input is never overwritten, choose another path")
    if os.path.isdir(p):
        raise OutputError(f"{flag} {p}: is a folder; give a file name")
    if os.path.lexists(p) and not force:
        raise OutputError(f"{flag} {p}: exists; pass --force to replace it")
    if os.path.exists(p) and not os.path.isfile(p):
        raise OutputError(f"{flag} {p}: exists and is not a regular file (a device, pipe or socket); "
                          f"it is never replaced, choose another path")
    for part in Path(p).parts:
        if len(os.fsencode(part)) > NAME_MAX:
            raise OutputError(f"{flag} {shorten(p)}: the name {shorten(part, 60)} is {len(os.fsencode(part))} "
                              f"bytes long; file systems allow at most {NAME_MAX}")
    folder = Path(os.path.abspath(p)).parent
    base = _existing_ancestor(folder)
    if not base.is_dir():
        raise OutputError(f"{flag} {p}: {base} is a file, so the folder {folder} cannot be made")
    if not os.access(base, os.W_OK | os.X_OK):
        raise OutputError(f"{flag} {p}: folder {base} is not writable")
    return ext


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


def _temp_stem(name):
    """``name`` as it appears in its temporary files' names, cut so that those stay within
    :data:`NAME_MAX` bytes (room for the pid, the random part, the mark and a 16-byte extension)."""
    room = NAME_MAX - len(f"..{2 ** 22}-12345678{TEMP_MARK}") - 16
    while len(os.fsencode(name)) > room:
        name = name[:-1]
    return name


def clean_stale(path):
    """Remove temporary files for ``path`` left by killed runs (their process is gone)."""
    folder, name = os.path.split(os.path.abspath(os.fspath(path)))
    with contextlib.suppress(OSError):
        for entry in os.scandir(folder):
            m = _TEMP.fullmatch(entry.name)
            if m and m["name"] == _temp_stem(name) and int(m["pid"]) != os.getpid() and not _alive(int(m["pid"])):
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)


def _umask():
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def publish(tmp, path, force=False):
    """Move the finished ``tmp`` onto ``path``: ``os.replace`` with ``force``, else an exclusive
    hard link (refused if ``path`` exists by then) followed by removing ``tmp``."""
    if force:
        os.replace(tmp, path)
        return
    try:
        os.link(tmp, path)
    except FileExistsError:
        raise OutputError(f"{path}: appeared while this run was writing it (another run?); "
                          f"nothing was replaced; pass --force to replace it") from None
    except OSError as exc:  # file systems without hard links: create the name exclusively, then replace
        if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EMLINK, errno.EXDEV):
            raise
        try:
            os.close(os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
        except FileExistsError:
            raise OutputError(f"{path}: appeared while this run was writing it (another run?); "
                              f"nothing was replaced; pass --force to replace it") from None
        os.replace(tmp, path)
        return
    os.unlink(tmp)


def make_folders(path):
    """Make the missing folders above the file ``path`` (like ``mkdir -p``); returns those made,
    outermost first, for :func:`remove_folders`."""
    folder = Path(os.path.abspath(os.fspath(path))).parent
    missing, made = [], []
    while not folder.exists() and folder != folder.parent:
        missing.append(folder)
        folder = folder.parent
    for f in reversed(missing):
        try:
            f.mkdir()
        except FileExistsError:
            continue
        except OSError as exc:
            remove_folders(made)
            raise OutputError(f"{os.fspath(path)}: cannot make the folder {shorten(f)} "
                              f"({exc.strerror or exc})") from None
        made.append(f)
    return made


def remove_folders(made):
    """Remove the folders :func:`make_folders` made, innermost first, where they are still empty."""
    for folder in reversed(made):
        with contextlib.suppress(OSError):
            folder.rmdir()


class Batch:
    """Write several files all-or-nothing.

    ``reserve(path)`` returns a fresh temporary file beside ``path`` to write into; when the
    ``with`` block ends without error, every reserved file is published (:func:`publish`), else
    every temporary file and every folder this batch made is removed.

    >>> import os, tempfile
    >>> folder = tempfile.mkdtemp()
    >>> with Batch() as batch:
    ...     _ = open(batch.reserve(os.path.join(folder, "a.txt")), "w").write("a")
    >>> sorted(os.listdir(folder))
    ['a.txt']
    """

    def __init__(self):
        self._pending = []  # (tmp, final, force)
        self._made = []  # folders this batch created, outermost first

    def reserve(self, path, suffix=None, force=False):
        """A new empty temporary file for ``path`` (its name; ``suffix`` defaults to ``path``'s
        extension), published with ``force`` at the end of the batch."""
        p = os.fspath(path)
        for _, final, _ in self._pending:
            if same_file(final, p):
                raise OutputError(f"{p}: two outputs of this run would be written to the same file")
        self._made += make_folders(p)
        clean_stale(p)
        suffix = os.path.splitext(p)[1] if suffix is None else suffix
        try:
            fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(p)),
                                       prefix=f".{_temp_stem(os.path.basename(p))}.{os.getpid()}-",
                                       suffix=TEMP_MARK + suffix)
        except OSError as exc:
            raise OutputError(f"{p}: cannot write into its folder ({exc.strerror or exc})") from None
        os.close(fd)
        with contextlib.suppress(OSError):  # mkstemp makes 0600 files; give the usual umask mode
            os.chmod(tmp, 0o666 & ~_umask())
        self._pending.append((tmp, p, bool(force)))
        return tmp

    def commit(self):
        """Publish every reserved file; returns their paths. If one fails, the new files this
        commit already made are removed again (a replaced file cannot be restored)."""
        done = []
        for tmp, final, force in self._pending:
            try:
                publish(tmp, final, force)
            except OSError as exc:
                for made, was_forced in done:
                    if not was_forced:
                        with contextlib.suppress(OSError):
                            os.unlink(made)
                self.abort()
                if isinstance(exc, OutputError):
                    raise
                raise OutputError(f"{final}: cannot move the finished file into place "
                                  f"({exc.strerror or exc})") from None
            done.append((final, force))
        self._pending = []
        return [final for final, _ in done]

    def abort(self):
        """Remove every temporary file and every folder this batch made (if empty)."""
        for tmp, _, _ in self._pending:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        self._pending = []
        remove_folders(self._made)
        self._made = []

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.commit()
            return False
        pending = [(tmp, final) for tmp, final, _ in self._pending]
        names = ", ".join(final for _, final in pending)
        self.abort()
        if names and isinstance(exc, OSError) and not isinstance(exc, OutputError) and _disk_full(exc):
            raise OutputError(f"{names}: writing failed, the disk is full ({exc.strerror or exc}); "
                              "nothing was written") from None
        if isinstance(exc, OSError):  # a writer's error names the user's path, never a temporary one
            text = str(exc)
            for tmp, final in pending:
                text = text.replace(tmp, final)
            if text != str(exc):
                raise OutputError(text) from None
        return False


def _disk_full(exc):
    """Whether ``exc`` is a full disk or quota: ENOSPC/EDQUOT, or numpy's errno-less short write."""
    return exc.errno in (errno.ENOSPC, errno.EDQUOT) or (exc.errno is None and "requested and" in str(exc))


def atomic_write(path, write, force=True):
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, then publish it onto ``path``
    (``force=False``: refuse if ``path`` exists). Returns ``path``."""
    with Batch() as batch:
        write(batch.reserve(path, force=force))
    return path
