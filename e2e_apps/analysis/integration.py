"""Integration error of point patterns on families of random integrands with exact integrals
(conventions: :mod:`e2e_apps.analysis`)."""
import math

import numpy as np

from ..errors import InputError, check_count
from ._validate import _check_points

GAUSSIAN_WIDTHS = (0.05, 0.25)  # σ range (log-uniform) of the Gaussian integrands


class IntegrandFamily:
    """``count`` random integrands on ``[0, 1)^D`` with exactly known integrals.

    ``gaussian``: ``f(x) = Π_d g(x_d - c_d)`` with centre ``c`` uniform in ``[0, 1)^D`` and width
    ``σ`` log-uniform in :data:`GAUSSIAN_WIDTHS` (0.05–0.25). ``periodic=True``: ``g`` is the
    wrapped Gaussian ``Σ_m exp(-(t + m)² / 2σ²)`` (images ``|m| <= 2``, truncation error < 1e-21),
    a smooth function on the torus with integral ``(σ sqrt(2π))^D``. ``periodic=False``: the plain
    Gaussian on the unit cube, integral ``Π_d σ sqrt(π/2) (erf((1 - c_d)/(σ√2)) + erf(c_d/(σ√2)))``.

    ``widths=(lo, hi)`` overrides the σ range (e.g. ``(0.02, 0.05)`` for narrow Gaussians).

    ``disk``: periodic indicators of balls on the torus, ``f(x) = 1[|wrap(x - c)| <= ρ]`` with centre
    ``c`` uniform and radius ``ρ`` uniform in ``widths`` (default ``(0.1, 0.4)``, at most 1/2), so the
    integral is the ball volume ``π^(D/2) ρ^D / Γ(D/2 + 1)``: a discontinuous integrand without a
    border (``periodic`` is ignored).

    ``heaviside``: half-spaces ``f(x) = 1[n·(x - p) >= 0]`` through a point ``p`` uniform in the
    cube with a uniformly random unit normal ``n`` (not periodic: ``periodic`` is ignored). In 2D
    the integral is the area of the clipped polygon (Sutherland–Hodgman, shoelace formula); in
    other dimensions the closed-form volume of a cube cut by a hyperplane,
    ``(1/(D! Π a_i)) Σ_{v ∈ {0,1}^D} (-1)^|v| max(0, t - a·v)^D`` after flipping axes so that
    ``a > 0`` (normals with a component below 0.05 in magnitude are redrawn, for stability).

    Attributes
    ----------
    integrals : ndarray ``(count,)``
        ``∫ f`` over the unit cube (torus).
    second_moments : ndarray ``(count,)``
        ``∫ f²``, also in closed form, so ``white_noise_mse(n)`` is exact.
    """

    def __init__(self, kind, dim, count=256, seed=0, periodic=True, widths=None):
        if kind not in INTEGRANDS:
            raise InputError(f"integrand must be one of {', '.join(INTEGRANDS)}, "
                             f"got {kind!r} (e.g. integrand='gaussian')")
        self.kind, self.dim = kind, check_count("dim", dim, example=2)
        self.count = check_count("count", count, example=256)
        self.periodic = bool(periodic)
        self.widths = _check_widths(kind, widths)
        rng = np.random.default_rng(seed)
        if kind == "disk":
            self.centre = rng.random((self.count, dim))
            self.radius = rng.uniform(*self.widths, self.count)
            self.integrals = math.pi ** (dim / 2) * self.radius**dim / math.gamma(dim / 2 + 1)
            self.second_moments = self.integrals.copy()
        elif kind == "gaussian":
            self.centre = rng.random((self.count, dim))
            lo, hi = np.log(self.widths[0]), np.log(self.widths[1])
            self.sigma = np.exp(rng.uniform(lo, hi, self.count))
            s = self.sigma[:, None]
            if self.periodic:
                self.integrals = (self.sigma * math.sqrt(2 * math.pi)) ** dim
                # ∫ over the torus of the wrapped Gaussian squared, per axis: Σ_m σ√π exp(-m²/4σ²)
                m = np.arange(-6, 7)[None, :]
                self.second_moments = (s[:, 0] * math.sqrt(math.pi)
                                       * np.exp(-m.T**2 / (4 * s[:, 0] ** 2)).sum(0)) ** dim
            else:
                from scipy.special import erf

                c = self.centre
                per_axis = s * math.sqrt(math.pi / 2) * (erf((1 - c) / (s * math.sqrt(2)))
                                                         + erf(c / (s * math.sqrt(2))))
                self.integrals = per_axis.prod(1)
                self.second_moments = (s * math.sqrt(math.pi) / 2 * (erf((1 - c) / s) + erf(c / s))).prod(1)
        else:
            self.normal = _random_normals(rng, self.count, dim)
            self.point = rng.random((self.count, dim))
            self.offset = (self.normal * self.point).sum(1)  # f(x) = 1[n·x >= t]
            self.integrals = np.array([_halfspace_volume(a, t) for a, t in zip(self.normal, self.offset)])
            self.second_moments = self.integrals.copy()  # f² = f for an indicator

    def white_noise_mse(self, n):
        """Expected MSE of ``n`` independent uniform samples: ``mean(∫f² - (∫f)²) / n``."""
        return float(np.mean(self.second_moments - self.integrals**2) / n)

    def __call__(self, x, chunk=None):
        """Values ``(count, N)`` at points ``x`` ``(N, D)``."""
        x = np.asarray(x, dtype=np.float64)
        out = np.empty((self.count, len(x)))
        chunk = chunk or max(1, int(4_000_000 // max(1, len(x) * self.dim)))
        for s in range(0, self.count, chunk):
            out[s:s + chunk] = self._eval(x, slice(s, s + chunk))
        return out

    def _eval(self, x, sl):
        if self.kind == "heaviside":
            return (x @ self.normal[sl].T >= self.offset[sl]).T.astype(np.float64)
        t = x[None, :, :] - self.centre[sl, None, :]  # (c, N, D)
        if self.kind == "disk":
            t = t - np.round(t)
            return ((t * t).sum(-1) <= self.radius[sl, None] ** 2).astype(np.float64)
        inv = -0.5 / self.sigma[sl, None, None] ** 2
        if not self.periodic:
            return np.exp((t * t).sum(-1) * inv[..., 0])
        t = t - np.round(t)  # in [-1/2, 1/2]
        g = np.zeros_like(t)
        images = max(2, math.ceil(10 * self.widths[1] - 0.5))  # first image left out adds < exp(-50)
        for m in range(-images, images + 1):  # (2 for σ <= 0.25)
            g += np.exp((t + m) ** 2 * inv)
        return g.prod(-1)


INTEGRANDS = ("gaussian", "heaviside", "disk")


def _check_widths(kind, widths):
    """``(lo, hi)`` of the Gaussian σ or the disk radius; the default for ``widths=None``."""
    if kind == "heaviside":
        return None
    if widths is None:
        return GAUSSIAN_WIDTHS if kind == "gaussian" else (0.1, 0.4)
    try:
        lo, hi = (float(w) for w in widths)
    except (TypeError, ValueError):
        raise InputError(f"widths must be two numbers (low, high), got {widths!r} (e.g. widths=(0.02, 0.05))") from None
    if not (0 < lo <= hi <= 0.5):  # disks: no self-overlap on the torus; Gaussians: exact moments
        raise InputError(f"{kind} widths must satisfy 0 < low <= high <= 0.5, "
                         f"got {widths!r} (e.g. widths=(0.02, 0.05))")
    return lo, hi


def _random_normals(rng, count, dim):
    out = np.empty((count, dim))
    filled = 0
    while filled < count:
        v = rng.normal(size=(count, dim))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        if dim != 2:  # the closed form divides by Π a_i
            v = v[np.all(np.abs(v) >= 0.05, axis=1)]
        take = min(len(v), count - filled)
        out[filled:filled + take] = v[:take]
        filled += take
    return out


def _halfspace_volume(a, t):
    """Volume of ``{x in [0,1]^D : a·x >= t}``."""
    a = np.asarray(a, dtype=np.float64)
    dim = len(a)
    if dim == 2:
        return _halfplane_area(a, t)
    if dim == 1:
        return float(np.clip((1.0 - t / a[0]) if a[0] > 0 else (t / a[0]), 0.0, 1.0))
    # flip axes with a_i < 0 (x_i -> 1 - x_i): a·x >= t  <=>  |a|·y >= t - Σ_{a_i<0} a_i
    t = t - a[a < 0].sum()
    a = np.abs(a)
    # volume of a·y <= t, by inclusion–exclusion over the cube's vertices
    verts = np.array(np.meshgrid(*[[0, 1]] * dim, indexing="ij")).reshape(dim, -1).T
    signs = (-1.0) ** verts.sum(1)
    below = (signs * np.clip(t - verts @ a, 0.0, None) ** dim).sum() / (math.factorial(dim) * a.prod())
    return float(np.clip(1.0 - below, 0.0, 1.0))


def _halfplane_area(a, t):
    """Area of ``{x in [0,1]^2 : a·x >= t}`` by clipping the square (Sutherland–Hodgman)."""
    square = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    poly = []
    for i, p in enumerate(square):
        q = square[(i + 1) % 4]
        sp, sq = a[0] * p[0] + a[1] * p[1] - t, a[0] * q[0] + a[1] * q[1] - t
        if sp >= 0:
            poly.append(p)
        if (sp >= 0) != (sq >= 0):
            w = sp / (sp - sq)
            poly.append((p[0] + w * (q[0] - p[0]), p[1] + w * (q[1] - p[1])))
    if len(poly) < 3:
        return 0.0
    xs, ys = np.array(poly).T
    return float(0.5 * abs(np.dot(xs, np.roll(ys, -1)) - np.dot(ys, np.roll(xs, -1))))


def integration_error(points, integrand="gaussian", count=256, seed=0, periodic=True, widths=None):
    """Mean squared error of Monte Carlo integration over a family of random integrands.

    ``MSE = mean over integrands (and realisations) of (mean_i f(x_i) - ∫f)²``; see
    :class:`IntegrandFamily` for the integrands and their exact integrals. White noise gives
    ``mean Var(f) / N`` on average (:meth:`IntegrandFamily.white_noise_mse`).

    Parameters
    ----------
    points : array ``(N, D)`` or ``(R, N, D)`` in ``[0, 1)``
    integrand : {"gaussian", "heaviside", "disk"}
    count : int
        Number of random integrands.
    seed : int
        Seed of the integrand family (same seed, same integrands).
    periodic : bool
        Gaussians wrapped on the torus (True) or plain on the unit cube (False); ignored for
        Heaviside and disk integrands.
    widths : (float, float), optional
        Range of the Gaussian σ or the disk radius (:class:`IntegrandFamily`).

    Returns
    -------
    float
    """
    arr, _ = _check_points(points, min_n=1)
    family = IntegrandFamily(integrand, arr.shape[2], count, seed, periodic, widths)
    err = [((family(a).mean(1) - family.integrals) ** 2).mean() for a in arr]
    return float(np.mean(err))
