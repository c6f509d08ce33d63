"""Differentiable losses on point sets ``x`` ``(B, N, D)`` and the targets they compare against.

Spectra are exact on the torus: ``P(k) = |Σ_j exp(-2πi k·x_j)|² / N`` at integer ``k`` (DC
excluded, ``P = 1`` for white noise), batch-averaged. Radial shell ``f`` holds the ``k`` with
``|k|`` in ``[f - 1/2, f + 1/2)``. In 2D every integer ``k`` with ``|k| <= fmax`` is used (a
separable matmul); from 3D on, each shell is sampled along 48 fixed directions, as the 2019 code does.
The frequencies, shells, ``default_fmax`` and the packing distance are the analysis' own
(:mod:`e2e_apps.analysis.measures`, which evaluates the same periodogram and PCF in numpy).
"""
import math
import os
from pathlib import Path

import numpy as np
import torch

from ..analysis.measures import (CENTRE_DENSITY, default_fmax, frequencies, packing_distance,  # noqa: F401
                                 pcf_estimator, shell_matrix)
from ..errors import InputError


def power(x, fmax):
    """Periodogram of each pattern at the vectors of :func:`frequencies`.

    ``x`` ``(B, N, D)`` → ``(B, M)``, float, differentiable."""
    bsz, n, dim = x.shape
    K, _ = frequencies(dim, fmax)
    two_pi = 2.0 * math.pi
    if dim == 2:  # separable: E_x^T E_y gives every (kx, ky) at once
        kx = torch.arange(-fmax, fmax + 1, dtype=x.dtype, device=x.device)
        ky = torch.arange(0, fmax + 1, dtype=x.dtype, device=x.device)
        ex = torch.polar(torch.ones_like(x[..., :1] * kx), -two_pi * x[..., :1] * kx)  # (B, N, 2f+1)
        ey = torch.polar(torch.ones_like(x[..., 1:] * ky), -two_pi * x[..., 1:] * ky)  # (B, N, f+1)
        F = ex.transpose(1, 2) @ ey  # (B, 2f+1, f+1)
        flat = torch.as_tensor((K[:, 0] + fmax) * (fmax + 1) + K[:, 1], device=x.device)
        P = (F.real**2 + F.imag**2).reshape(bsz, -1)[:, flat]
    else:
        phase = two_pi * (x @ torch.as_tensor(K.T, dtype=x.dtype, device=x.device))  # (B, N, M)
        P = torch.cos(phase).sum(1) ** 2 + torch.sin(phase).sum(1) ** 2
    return P / n


def radial_mean(P, dim, fmax):
    """Radial average ``(B, M)`` → ``(B, fmax)``: column ``f - 1`` is shell ``f`` (empty shells: 0)."""
    W, _ = shell_matrix(dim, fmax)
    return P @ torch.as_tensor(W, dtype=P.dtype, device=P.device)


def radial_spectrum(x, fmax=None):
    """Batch-averaged radial mean spectrum of ``x`` ``(B, N, D)``: ``(fmax,)`` for ``f = 1..fmax``."""
    fmax = fmax or default_fmax(x.shape[1], x.shape[2])
    return radial_mean(power(x, fmax), x.shape[2], fmax).mean(0)


def anisotropy(x, fmax=None, band=(0.5, 2.0)):
    """Mean over shells of ``var(P) / mean(P)²`` of the batch-averaged periodogram, for shells in
    ``band`` (in units of ``N^(1/D)``). Isotropic patterns give ``1 / B`` (white-noise statistics)."""
    bsz, n, dim = x.shape
    fmax = fmax or default_fmax(n, dim)
    P = power(x, fmax).mean(0, keepdim=True)
    W, counts = shell_matrix(dim, fmax)
    Wt = torch.as_tensor(W, dtype=P.dtype, device=P.device)
    mean = (P @ Wt)[0]
    var = ((P**2) @ Wt)[0] - mean**2
    f = np.arange(1, fmax + 1) / n ** (1.0 / dim)
    use = torch.as_tensor((f >= band[0]) & (f <= band[1]) & (counts > 1), device=P.device)
    return (var / mean.clamp(min=1e-12) ** 2)[use].mean()


def spectrum_loss(x, target, fmax=None, norm="l1"):
    """Mean over shells ``f = 1..fmax`` of ``|P̄(f) - T(f)|`` (``l1``) or ``(P̄(f) - T(f))²`` (``l2``).

    A mean, not a sum, so terms over different dimensions and ``fmax`` are comparable; the
    benchmark's "L1 over f = 1..63" is ``63 *`` this with ``fmax=63``."""
    bsz, n, dim = x.shape
    fmax = fmax or default_fmax(n, dim)
    diff = radial_spectrum(x, fmax) - torch.as_tensor(target.values(n, dim, fmax), dtype=x.dtype, device=x.device)
    return diff.abs().mean() if norm == "l1" else (diff**2).mean()


def discrepancy(x, sigmas=(0.02, 0.2), count=6):
    """Smooth (Gaussian) discrepancy relative to white noise.

    The mean squared error of integrating a randomly placed periodic Gaussian of width ``σ`` is
    ``(1/N) Σ_k exp(-4π²σ²|k|²) P(k)``; we average it over ``count`` log-spaced widths in ``sigmas``
    and divide by the white-noise value (``P = 1``), so white noise scores 1."""
    bsz, n, dim = x.shape
    widths = np.geomspace(sigmas[0], sigmas[1], count)
    fmax = int(math.ceil(3.0 / (2.0 * math.pi * widths[0])))
    K, _ = frequencies(dim, fmax)
    k2 = (K.astype(np.float64) ** 2).sum(1)
    weight = np.exp(-4.0 * math.pi**2 * widths[:, None] ** 2 * k2[None]).sum(0) / count
    if dim > 2:  # sampled shells: weight each shell by its full lattice count
        raise InputError("discrepancy is defined for 1D and 2D patterns (use proj(s, 2) for higher dimensions)")
    P = power(x, fmax).mean(0)
    w = torch.as_tensor(weight, dtype=x.dtype, device=x.device)
    return (P * w).sum() / w.sum()


def pair_correlation(x, rmax=2.5, bins=128, sigma=None):
    """Pair-correlation function by a Gaussian kernel density estimate of pair distances.

    Radii are in units of the mean spacing ``h = N^(-1/D)``. Each pair is weighted by the inverse
    sphere area at its own distance, binned linearly onto the bin centres (O(pairs), differentiable)
    and smoothed with a Gaussian of width ``sigma`` (default two bins) reflected at ``r = 0``, so
    white noise gives ``g = 1`` at every radius. Returns ``(r, g)``: ``r`` numpy ``(bins,)`` in
    ``(0, rmax)``, ``g`` tensor ``(bins,)``, batch-averaged."""
    from ..core.neighbours import pairs_within

    bsz, n, dim = x.shape
    h, step, r, centres, smooth, area, reach = pcf_estimator(n, dim, rmax, bins, sigma)
    smooth = torch.as_tensor(smooth, dtype=x.dtype, device=x.device)
    g = 0.0
    for b in range(bsz):
        I, J = pairs_within(x[b].detach().cpu().numpy(), reach * h)
        I, J = torch.as_tensor(I, device=x.device), torch.as_tensor(J, device=x.device)
        d = x[b, J] - x[b, I]
        dist = torch.sqrt(((d - torch.round(d)) ** 2).sum(-1) + 1e-20) / h
        weight = 1.0 / (area * dist ** (dim - 1) * step)
        pos = dist / step + 0.5  # position on the centres, counted from the guard bin below 0
        lo = pos.floor()
        t, lo = pos - lo, lo.long()
        hist = torch.zeros(len(centres) + 1, dtype=x.dtype, device=x.device)
        hist = hist.index_add(0, lo, weight * (1 - t)).index_add(0, lo + 1, weight * t)[: len(centres)]
        g = g + hist @ smooth / (0.5 * n * (n - 1) * h**dim)  # each unordered pair once
    return r, g / bsz


def separation(x, radius=0.8):
    """Poisson-disk hinge: ``(1/N) Σ_i Σ_j (1 - d_ij / R)²`` over pairs closer than ``R = radius · d_max``
    (``d_max`` = spacing of the densest packing, :func:`packing_distance`). Zero for patterns whose
    relative radius ``ρ_min`` is at least ``radius``; it sees the rare close pairs that spectra and
    PCF averages miss."""
    from ..core.neighbours import pairs_within

    bsz, n, dim = x.shape
    R = radius * packing_distance(n, dim)
    total = x.new_zeros(())
    for b in range(bsz):
        I, J = pairs_within(x[b].detach().cpu().numpy(), R)
        if len(I):
            d = x[b, torch.as_tensor(J, device=x.device)] - x[b, torch.as_tensor(I, device=x.device)]
            dist = torch.sqrt(((d - torch.round(d)) ** 2).sum(-1) + 1e-20)
            total = total + 2.0 * ((1.0 - dist / R) ** 2).sum() / n  # each pair counts for both points
    return total / bsz


def pcf_loss(x, target_g, rmax=2.5, bins=128):
    """Mean squared difference between the PCF of ``x`` and ``target_g`` ``(bins,)`` on the same radii."""
    _, g = pair_correlation(x, rmax, bins)
    return ((g - torch.as_tensor(target_g, dtype=g.dtype, device=g.device)) ** 2).mean()


# ----------------------------------------------------------------------------- targets

def targets_dir():
    """Folder of reference point sets (``pointsets/``): ``$E2E_TARGETS`` or ``../shared/targets``
    beside the checkout; benchmarks and PCF targets read them from there."""
    env = os.environ.get("E2E_TARGETS")
    return Path(env) if env else Path(__file__).resolve().parents[3] / "shared" / "targets"


def spectra_dir():
    """Folder of the radial-mean target tables: ``$E2E_TARGETS/spectra`` when set, else the copy
    shipped in the package (``e2e_apps/training/targets``, BSD-3, see its README)."""
    env = os.environ.get("E2E_TARGETS")
    return Path(env) / "spectra" if env else Path(__file__).resolve().parent / "targets"


class Target:
    """A radial spectrum target that adapts to any ``N`` and dimension.

    ``curve(nu)`` gives ``P`` at the normalised frequency ``nu = f / N^(1/D)``."""

    def __init__(self, name, curve, dim=None):
        self.name, self.curve, self.dim = name, curve, dim

    def values(self, n, dim, fmax):
        """``P`` at ``f = 1..fmax`` for ``n`` points in ``dim`` dimensions, numpy ``(fmax,)``."""
        if self.dim is not None and dim != self.dim:
            raise InputError(f"target {self.name!r} is for {self.dim}D patterns, got a {dim}D set")
        return np.asarray(self.curve(np.arange(1, fmax + 1) / n ** (1.0 / dim)), dtype=np.float64)

    def __repr__(self):
        return f"Target({self.name!r})"


def table_target(path, n=None, dim=None, name=None):
    """Target from a text table ``f P(f)`` measured at ``n`` points in ``dim`` dimensions (read from
    the file name ``…-d{D}-n{N}.txt`` when not given); ``P = 1`` beyond the table."""
    import re

    path = Path(path)
    try:
        table = np.loadtxt(path, ndmin=2)
    except OSError as exc:
        raise InputError(f"target table {str(path)!r} cannot be read ({exc.strerror or type(exc).__name__}); "
                         f"expected a text file of two columns 'f P(f)'") from None
    except ValueError:  # its message quotes the file's content: never echo it
        raise InputError(f"target table {str(path)!r} is not a table of numbers; "
                         "expected two columns 'f P(f)'") from None
    if table.shape[1] != 2 or not np.all(np.isfinite(table)):
        raise InputError(f"target table {str(path)!r} must have two finite columns 'f P(f)', got shape {table.shape}")
    match = re.search(r"-d(\d+)-n(\d+)", path.name)
    if (n is None or dim is None) and not match:
        raise InputError(f"target table {path.name!r}: give n and dim, or name it like 'x-d2-n1024.txt'")
    n = n or int(match.group(2))
    dim = dim or int(match.group(1))
    table = table[table[:, 0] > 0]
    nu, P = table[:, 0] / n ** (1.0 / dim), table[:, 1]
    return Target(name or path.stem, lambda q: np.interp(q, nu, P, right=1.0), dim)


def pointset_target(sets, name="pointsets"):
    """Target measured from reference point sets: a list of ``(N, D)`` arrays of equal shape."""
    x = torch.as_tensor(np.stack([np.asarray(s, dtype=np.float64) for s in sets]))
    n, dim = x.shape[1:]
    fmax = 4 * default_fmax(n, dim)
    P = radial_spectrum(x, fmax).numpy()
    nu = np.arange(1, fmax + 1) / n ** (1.0 / dim)
    return Target(name, lambda q: np.interp(q, nu, P, right=1.0), dim)


def _step(nu, cut=0.55):
    return np.where(nu < cut, 0.0, 1.0)


def _stair(nu, low=0.735, high=1.39, level=2.0):
    return np.where(nu < low, 0.0, np.where(nu < high, level, 1.0))


# Colours of noise, as functions of nu = f / N^(1/D) (so each works at any N). Point spectra
# tend to 1 (white) at high frequency, so each colour shapes the band below nu ~ 1:
#   pink    1 + a (1 - nu/c)_+^q                                excess low-frequency power (clustered)
#   red     1 + 3a (1 - nu/c)_+^(2q)                            three times pink's excess, decaying twice
#                                                               as steeply (1/f^2 vs 1/f): stronger clusters
#   green   1 - d exp(-nu²/2s²) + A exp(-(nu - mu)²/2w²)        a mid-frequency peak, less power below it
#   violet  min(1, (nu/c_v)²)                                   power rising as f² (+6 dB/octave) up to white
# pink and green are the L1-best fits over f = 1..47 to the 2019 release's tables
# (<targets>/spectra/{pink,green}-powspec-radialmean-d2-n1024.txt, N = 1024), from which the
# fitted curves differ by L1 = 3.3 (pink) and 3.0 (green): the tables' own measurement noise.
PINK = dict(a=2.28, c=0.735, q=1.03)
GREEN = dict(d=0.3958, s=0.1097, A=2.628, mu=0.6273, w=0.05581)
VIOLET = dict(c=1.0)


def _pink(nu, a=PINK["a"], c=PINK["c"], q=PINK["q"]):
    return 1.0 + a * np.clip(1.0 - nu / c, 0.0, None) ** q


def _red(nu):
    return _pink(nu, 3 * PINK["a"], PINK["c"], 2 * PINK["q"])


def _green(nu, d=GREEN["d"], s=GREEN["s"], A=GREEN["A"], mu=GREEN["mu"], w=GREEN["w"]):
    return 1.0 - d * np.exp(-0.5 * (nu / s) ** 2) + A * np.exp(-0.5 * ((nu - mu) / w) ** 2)


def _violet(nu, c=VIOLET["c"]):
    return np.minimum(1.0, (nu / c) ** 2)


ANALYTIC = {
    "white": lambda nu: np.ones_like(nu),
    "step": _step,    # Heck et al. 2013: zero below 0.55 N^(1/D), one above
    "stair": _stair,  # Kailkhura et al. 2016: zero, then 2 up to 1.39 N^(1/D), then one
    "pink": _pink,
    "red": _red,
    "green": _green,
    "violet": _violet,
}
COLOURS = ("pink", "red", "green", "violet")
REFERENCE_TABLES = ("bnot", "jitter", "step", "staircase", "pink", "green")  # <name>-powspec-radialmean-*


def resolve_target(spec, dim=2, n=1024):
    """A :class:`Target` from a name, a table file path, or a Target.

    Names: analytic curves of ``nu = f / N^(1/D)`` that work at any ``N`` — ``white``, ``step``,
    ``stair`` and the colours of noise ``pink``, ``red``, ``green``, ``violet`` (formulas and
    fitted constants above :data:`ANALYTIC`); reference tables from :func:`targets_dir` —
    ``bnot`` and ``jitter``, or ``<name>-ref`` for any of :data:`REFERENCE_TABLES` (e.g.
    ``pink-ref``, the measured table the analytic ``pink`` is fitted to) — using the file whose
    ``N`` is closest to ``n``."""
    if isinstance(spec, Target):
        return spec
    if not isinstance(spec, (str, os.PathLike)):
        raise InputError(f"target must be a name or a table path, got {spec!r} (e.g. target='bnot')")
    spec = str(spec)
    if spec in ANALYTIC:
        return Target(spec, ANALYTIC[spec])
    table = spec[:-4] if spec.endswith("-ref") else spec
    if spec in ("bnot", "jitter") or (spec.endswith("-ref") and table in REFERENCE_TABLES):
        folder = spectra_dir()
        files = (sorted(folder.glob(f"{table}-powspec-radialmean-d{dim}-n*.txt"))
                 or sorted(folder.glob(f"{table}-powspec-d{dim}-n*.txt")))
        if not files:
            raise InputError(f"target {spec!r} needs reference tables {table}-powspec-radialmean-d{dim}-n*.txt "
                             f"in {folder} (set E2E_TARGETS), or pass a table file; analytic targets: "
                             f"{', '.join(ANALYTIC)}")
        best = min(files, key=lambda p: abs(math.log(int(p.stem.rsplit("-n", 1)[1]) / n)))
        return table_target(best, name=spec)
    if Path(spec).is_file():
        return table_target(spec)
    raise InputError(f"unknown target {spec!r}; use an analytic target ({', '.join(ANALYTIC)}), a reference table "
                     f"(bnot, jitter, {', '.join(t + '-ref' for t in REFERENCE_TABLES)}) or a table file 'f P(f)'")


def load_pointsets(folder):
    """Reference point sets from a folder of text files (one point a line): ``(S, N, D)`` float64."""
    files = sorted(Path(folder).glob("*.txt"))
    if not files:
        raise InputError(f"no point-set files (*.txt) in {str(folder)!r}")
    sets = [np.loadtxt(f, ndmin=2) for f in files]
    if len({s.shape for s in sets}) != 1:
        raise InputError(f"point sets in {str(folder)!r} differ in shape; expected equal (N, D) sets")
    return np.stack(sets)


def resolve_pcf_target(spec, dim=2, rmax=2.5, bins=128):
    """PCF target ``g`` ``(bins,)`` on the radii of :func:`pair_correlation`, from a name whose
    reference point sets live in :func:`targets_dir` (``bnot`` → ``pointsets/bnot-d{D}-n*``, the
    largest ``N``), a folder of point-set files, or a two-column table ``r g`` (``r`` in mean
    spacings)."""
    spec = str(spec)
    path = Path(spec)
    if path.is_file():
        table = np.loadtxt(path, ndmin=2)
        r = (np.arange(bins) + 0.5) * rmax / bins
        return np.interp(r, table[:, 0], table[:, 1], right=1.0)
    if not path.is_dir():
        folders = sorted((targets_dir() / "pointsets").glob(f"{spec}-d{dim}-n*"),
                         key=lambda p: int(p.name.rsplit("-n", 1)[1]))
        if not folders:
            raise InputError(f"PCF target {spec!r}: no folder of point sets and no {spec}-d{dim}-n* sets in "
                             f"{targets_dir() / 'pointsets'}; pass a folder of .txt point sets or an 'r g' table")
        path = folders[-1]
    _, g = pair_correlation(torch.as_tensor(load_pointsets(path)), rmax, bins)
    return g.numpy()
