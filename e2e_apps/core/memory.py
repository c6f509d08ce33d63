"""Memory guards: refuse a job whose arrays cannot fit, before allocating them."""
import os

from ..errors import InputError

#: Peak bytes per point of filtering a 2-D set (measured: 10^6 points of ``blue-d2`` peak near
#: 1 GB above the interpreter's start-up); D-dimensional sets scale it by ``D / 2``.
BYTES_PER_POINT = 1000


def physical_memory():
    """Bytes of RAM on this machine (None if unknown)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return None


def check_memory(count, bytes_per_item=None, what="n"):
    """Raise :class:`InputError` if ``count`` items of ``bytes_per_item`` (default
    :data:`BYTES_PER_POINT`) need more than this machine's RAM."""
    need = float(count) * (BYTES_PER_POINT if bytes_per_item is None else bytes_per_item)
    have = physical_memory()
    if have is not None and need > have:
        raise InputError(f"{what}: needs about {_gb(need)} of memory, more than this machine's {_gb(have)}; "
                         f"use a smaller count")


def _gb(nbytes):
    return f"{nbytes / 2 ** 30:.3g} GB" if nbytes < 2 ** 50 else f"{nbytes:.2g} bytes"
