"""Drawing point sets with a trained filter."""
import os

from ..errors import InputError, check_count
from .apply import apply_filter
from .files import load_filter
from .memory import BYTES_PER_POINT, check_memory
from .points import initial_points


def sample(n, filter="blue-d2", seed=0, device="cpu"):
    """Draw ``n`` points with a learned filter.

    Parameters
    ----------
    n : int
        Point count (any ``n >= 1``; the filter's reach is in mean spacings).
    filter : str, path or Filter
        Shipped id ``{pattern}-d{D}`` (``"blue-d2"``, ``"pink-d2"``, ``"blue-proj-d3"``, … — see
        :func:`e2e_apps.known_filters`), a ``.npz`` file or a :class:`Filter`. An id the zoo cannot
        serve (an unknown colour, a dimension with no filter) raises :class:`InputError` saying
        what exists.
    seed : int
        Seed of the initial point set; same seed, same output.
    device : str
        ``"cpu"`` or ``"cuda"``.

    Returns
    -------
    ndarray float64 ``(n, D)`` in ``[0, 1)^D`` (periodic).

    Examples
    --------
    >>> import e2e_apps
    >>> e2e_apps.sample(1024, seed=0).shape
    (1024, 2)
    """
    n = check_count("n", n)
    filt = load_filter(filter)
    if filt.fixed:
        name = repr(str(filter)) if isinstance(filter, (str, os.PathLike)) else "the given filter"
        raise InputError(f"filter {name} has gridded axes {list(filt.fixed)} (a dither-mask filter); sample() "
                         f"draws free point sets, e.g. filter='blue-d2' — for masks use e2e_apps.dither_mask")
    check_memory(n, BYTES_PER_POINT * max(1.0, filt.dim / 2), what=f"n={n}")
    x = initial_points(n, filt.dim, filt.init, seed=seed)
    return apply_filter(filt, x, device=device)
