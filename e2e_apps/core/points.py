"""Points on the torus and the initial point sets a filter starts from."""
import warnings

import numpy as np

from ..errors import InputError, check_count

PLAIN_INITS = ("random", "jitter", "stratified", "lhs", "sobol", "halton", "owen")
# Parametrised initialisations: "family:a:b" (see :func:`parse_init`).
INIT_FORMS = ("thomas:MU:SIGMA", "strata:K:ALPHA")


def parse_init(method):
    """Split an initialisation name into ``(family, params)`` and validate it.

    Accepted forms: the plain names :data:`PLAIN_INITS` (``params == ()``), and

    - ``"thomas:MU:SIGMA"`` — a Thomas cluster process with exactly ``n`` points: mean cluster size
      ``MU >= 1`` points, Gaussian cluster spread ``SIGMA > 0`` in mean spacings (e.g. ``"thomas:2.2:0.4"``);
    - ``"strata:K:ALPHA"`` — a fraction ``ALPHA`` in ``[0, 1]`` of the points stratified over cells
      holding about ``K >= 2`` points each, the rest uniform (e.g. ``"strata:12:0.4"``).

    Raises :class:`~e2e_apps.errors.InputError` naming the accepted forms otherwise.
    """
    forms = ", ".join(PLAIN_INITS + INIT_FORMS)
    if not isinstance(method, str):
        raise InputError(f"init must be a string, one of {forms}; got {method!r} (e.g. init='jitter')")
    if method in PLAIN_INITS:
        return method, ()
    family, *args = method.split(":")
    bad = InputError(f"init must be one of {forms}, got {method!r} (e.g. init='jitter' or init='thomas:2.2:0.4')")
    if family not in ("thomas", "strata") or len(args) != 2:
        raise bad
    try:
        a, b = (float(v) for v in args)
    except ValueError:
        raise bad from None
    if not (np.isfinite(a) and np.isfinite(b)):
        raise bad
    if family == "thomas" and not (a >= 1.0 and b > 0.0):
        raise InputError(f"init {method!r}: thomas:MU:SIGMA needs a mean cluster size MU >= 1 and a spread "
                         f"SIGMA > 0 (mean spacings), e.g. 'thomas:2.2:0.4'")
    if family == "strata" and not (a >= 2.0 and a == int(a) and 0.0 <= b <= 1.0):
        raise InputError(f"init {method!r}: strata:K:ALPHA needs an integer K >= 2 (points per cell) and a fraction "
                         f"0 <= ALPHA <= 1, e.g. 'strata:12:0.4'")
    return family, (a, b)


INITS = PLAIN_INITS + INIT_FORMS  # every accepted initialisation name or form


def _qmc():
    """``scipy.stats.qmc``, imported on first use (scipy.stats takes about a second to import)."""
    from scipy.stats import qmc

    return qmc


def wrap(x):
    """Map coordinates into ``[0, 1)`` (torus). Works on tensors and arrays."""
    if not isinstance(x, (np.ndarray, float, int, np.floating)):  # a torch tensor (training)
        return x - x.floor()
    y = x - np.floor(x)
    return np.where(y >= 1.0, 0.0, y)


def torus_offset(xi, xj):
    """Shortest toroidal offset ``xj - xi``, each component in ``[-1/2, 1/2]``."""
    d = xj - xi
    return d - (np.round(d) if isinstance(d, np.ndarray) else d.round())


def _stratified(n, d, rng):
    """Jittered sampling for any ``n``: split axis 0 into ``m ≈ n^(1/d)`` slabs with near-equal
    counts and stratify the remaining axes inside each slab. ``n = m^d`` gives classic jitter."""
    if d == 1:
        return ((np.arange(n) + rng.random(n)) / n)[:, None]
    m = max(1, int(round(n ** (1.0 / d))))
    counts = np.full(m, n // m)
    counts[rng.permutation(m)[: n % m]] += 1
    parts = []
    for slab, c in enumerate(counts):
        if c == 0:
            continue
        inner = _stratified(int(c), d - 1, rng)
        first = (slab + rng.random(int(c))) / m
        parts.append(np.column_stack([first, inner]))
    return np.concatenate(parts)


def _bisected(n, d, rng, leaf=1):
    """Stratification by random recursive bisection: split each region across its longest side
    into two parts holding ``k`` and ``n - k`` points (``k/n`` uniform in 0.3–0.7), with areas in
    the same proportion, until every cell holds one point; then one uniform point per cell.
    Every region of the hierarchy holds exactly its share of points (low-frequency power as low as
    jittered sampling), but the cells form no lattice, so no axis or grid frequency is preferred."""
    lo, hi, count = np.zeros((1, d)), np.ones((1, d)), np.array([n])
    done_lo, done_hi, done_count = [], [], []
    while len(count):
        leaf_cells = count <= leaf
        done_lo.append(lo[leaf_cells])
        done_hi.append(hi[leaf_cells])
        done_count.append(count[leaf_cells])
        lo, hi, count = lo[~leaf_cells], hi[~leaf_cells], count[~leaf_cells]
        if not len(count):
            break
        side = hi - lo
        axis = np.argmax(side + 1e-9 * rng.random(side.shape), axis=1)
        k = np.clip(np.rint(count * rng.uniform(0.3, 0.7, len(count))), 1, count - 1).astype(np.int64)
        rows = np.arange(len(count))
        cut = lo[rows, axis] + side[rows, axis] * k / count
        lo2, hi1 = lo.copy(), hi.copy()
        hi1[rows, axis] = cut
        lo2[rows, axis] = cut
        lo, hi, count = np.concatenate([lo, lo2]), np.concatenate([hi1, hi]), np.concatenate([k, count - k])
    counts = np.concatenate(done_count)
    lo, hi = np.repeat(np.concatenate(done_lo), counts, 0), np.repeat(np.concatenate(done_hi), counts, 0)
    return lo + (hi - lo) * rng.random(lo.shape)


def thomas(n, dim, mu, sigma, rng):
    """A Thomas (Neyman–Scott) cluster process on the torus with exactly ``n`` points.

    ``round(n / mu)`` parents are uniform; each point picks a parent uniformly at random (cluster
    sizes are multinomial, mean ``mu``) and lies at a Gaussian offset of standard deviation
    ``sigma * h`` per axis from it (``h = n^(-1/dim)``, the mean spacing), wrapped onto the torus.
    Its expected periodogram is ``P(k) ≈ 1 + mu exp(-(2π sigma h |k|)²)``: excess power at
    frequencies below about ``1 / (2π sigma h)``, i.e. clusters, at every scale above their size —
    also at the lowest frequencies, which a filter of local moves cannot change.

    Returns ``(n, dim)`` float64 in ``[0, 1)``, rows in random order.
    """
    h = n ** (-1.0 / dim)
    parents = rng.random((max(1, int(round(n / mu))), dim))
    x = parents[rng.integers(0, len(parents), n)] + rng.normal(0.0, sigma * h, (n, dim))
    return wrap(x)


def coarse_strata(n, dim, k, alpha, rng):
    """A fraction ``alpha`` of the ``n`` points stratified at a coarse scale, the rest uniform.

    ``round(alpha n)`` points are spread by random recursive bisection (:func:`_bisected`) into
    cells holding at most ``k`` points each (about ``k / 2 .. k``), uniformly inside each cell;
    the others are uniform on the torus. The stratified part has (nearly) no power at
    frequencies below about ``(alpha n / k)^(1/dim)``, so the expected periodogram there is about
    ``1 - alpha``; above it tends to white. This is a low-frequency dip (as in green noise) that a
    filter of local moves keeps.

    Returns ``(n, dim)`` float64 in ``[0, 1)``, rows in random order.
    """
    m = int(round(alpha * n))
    parts = [rng.random((n - m, dim))]
    if m:
        parts.append(_bisected(m, dim, rng, leaf=k))
    return wrap(np.concatenate(parts)[rng.permutation(n)])


def initial_points(n, dim, method="random", seed=0, batch=None):
    """Draw starting point sets.

    Parameters
    ----------
    n, dim : int
        Point count and dimension.
    method : {"random", "jitter", "stratified", "lhs", "sobol", "halton", "owen"} or a parametrised name
        ``"thomas:MU:SIGMA"`` (clustered, :func:`thomas`) or ``"strata:K:ALPHA"`` (partly stratified
        at a coarse scale, :func:`coarse_strata`); see :func:`parse_init`.
        ``jitter`` works for any ``n`` (stratified slabs, see :func:`_stratified`); ``stratified``
        is jitter without a lattice (random recursive bisection, :func:`_bisected`); ``sobol`` is
        scipy's scrambled Sobol (linear matrix scrambling plus a digital shift), ``halton``
        scipy's scrambled Halton (random digit permutations); ``owen`` is Sobol with nested
        uniform (Owen) scrambling, :func:`owen_sobol`, kept in sequence order.
    batch : int or None
        If given, return ``(batch, n, dim)``, each realisation from its own stream.

    Returns
    -------
    ndarray, float64, ``(n, dim)`` or ``(batch, n, dim)`` in ``[0, 1)``; rows in random order
    (``sobol``, ``halton`` and ``owen``: sequence order, so prefixes keep their stratification).

    Examples
    --------
    >>> initial_points(256, 2, "jitter", seed=1).shape
    (256, 2)
    """
    n = check_count("n", n)
    dim = check_count("dim", dim, example=2)
    parse_init(method)
    if batch is not None:
        batch = check_count("batch", batch, example=4)
        seeds = np.random.SeedSequence(seed).spawn(batch)
        return np.stack([_one(n, dim, method, np.random.default_rng(s)) for s in seeds])
    return _one(n, dim, method, np.random.default_rng(seed))


def _one(n, dim, method, rng):
    family, params = parse_init(method)
    if family == "thomas":
        x = thomas(n, dim, *params, rng)
    elif family == "strata":
        x = coarse_strata(n, dim, int(params[0]), params[1], rng)
    elif method == "random":
        x = rng.random((n, dim))
    elif method == "jitter":  # rows shuffled and axes permuted: no preferred order or slab axis
        x = _stratified(n, dim, rng)[rng.permutation(n)][:, rng.permutation(dim)]
    elif method == "stratified":
        x = _bisected(n, dim, rng)[rng.permutation(n)]
    elif method == "lhs":
        x = _qmc().LatinHypercube(d=dim, rng=rng).random(n)
    elif method == "sobol":
        with warnings.catch_warnings():  # balance needs n = 2^k; any n is still a valid sample
            warnings.simplefilter("ignore", UserWarning)
            x = _qmc().Sobol(d=dim, scramble=True, rng=rng).random(n)
    elif method == "owen":
        x = owen_sobol(n, dim, rng)
    else:
        x = _qmc().Halton(d=dim, scramble=True, rng=rng).random(n)
    return wrap(x)


_BITS = 32  # Sobol digits that are scrambled; the 20 below them are uniform random


def _mix64(z):
    """A bijective 64-bit integer mixer (xor-shift / multiply rounds); ``z`` uint64 array."""
    z = z ^ (z >> np.uint64(31))
    z = z * np.uint64(0x7FB5D329728EA185)
    z = z ^ (z >> np.uint64(27))
    z = z * np.uint64(0x81DADEF4BC2DD44D)
    return z ^ (z >> np.uint64(33))


def owen_sobol(n, dim, rng):
    """The first ``n`` Sobol points with nested uniform (Owen) scrambling.

    Digit ``b`` (base 2, most significant first) of coordinate ``d`` is flipped by a random bit
    that depends on the digits above it: ``flip = hash(key_d, b, x >> (32 - b)) & 1``, with one
    random 64-bit key per axis drawn from ``rng``. This is Owen's scramble (a random permutation
    of every elementary interval's two halves, independently for every prefix), realised with a
    hash as in Burley (2020) instead of a stored tree. Digits below the 32nd are uniform random.
    Scrambling keeps every net property of the Sobol sequence: each prefix of ``2^m`` points is
    stratified in all ``2^m`` intervals of each axis, and axes 0 and 1 form a ``(0, m, 2)``-net.

    Returns ``(n, dim)`` float64 in ``[0, 1)``, rows in sequence order.
    """
    with warnings.catch_warnings():  # balance needs n = 2^k; any prefix is still a valid sample
        warnings.simplefilter("ignore", UserWarning)
        u = _qmc().Sobol(d=dim, scramble=False, bits=_BITS).random(n)
    digits = (u * 2.0**_BITS).astype(np.uint64)  # exact: 32-bit integers in float64
    keys = rng.integers(0, 2**63, size=dim, dtype=np.int64).astype(np.uint64)
    out = np.zeros_like(digits)
    with np.errstate(over="ignore"):  # uint64 arithmetic wraps on purpose
        for b in range(_BITS):
            shift = np.uint64(_BITS - b)
            prefix = digits >> shift if b else np.zeros_like(digits)
            h = _mix64(_mix64(keys[None, :] ^ np.uint64((b + 1) * 0x9E3779B97F4A7C15 % 2**64)) ^ prefix)
            bit = np.uint64(_BITS - 1 - b)
            out |= (((digits >> bit) ^ h) & np.uint64(1)) << bit
    low = rng.integers(0, 2**20, size=digits.shape, dtype=np.int64).astype(np.uint64)
    return ((out << np.uint64(20)) | low).astype(np.float64) / 2.0**52


def hammersley(m, dim):
    """Hammersley set of ``m`` points in ``[0, 1)^dim``: ``i/m`` then radical inverses in bases
    2, 3, 5, … Returns ``(m, dim)`` float64."""
    primes = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29]
    out = np.empty((m, dim))
    out[:, 0] = (np.arange(m) + 0.5) / m
    for d in range(1, dim):
        base, i = primes[d - 1], np.arange(m)
        inv, f = np.zeros(m), 1.0 / base
        while np.any(i > 0):
            inv += f * (i % base)
            i //= base
            f /= base
        out[:, d] = inv
    return out
