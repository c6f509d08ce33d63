"""Drawing point sets with a trained filter."""

from ..errors import check_count
from .files import load_filter
from .points import initial_points


def sample(n, filter="blue-d2", seed=0, device="cpu"):
    """Draw ``n`` points with a learned filter.

    Parameters
    ----------
    n : int
        Point count (any ``n >= 1``; the filter's reach is in mean spacings).
    filter : str, path or Filter
        Shipped id (``"blue-d2"``, ``"step-d2"``, …), a ``.npz`` file or a :class:`Filter`.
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
    x = initial_points(n, filt.dim, filt.init, seed=seed)
    return filt.apply(x, device=device) if n > 1 else x
