"""Measuring point patterns: spectra, anisotropy, PCF, spacing, discrepancy, integration error, plots.

Numpy in, numpy out. Every function takes one pattern ``(N, D)`` or ``R`` realisations of it
``(R, N, D)`` (spectral quantities are then averaged over the realisations, as is usual for
periodograms), with coordinates in ``[0, 1)^D`` on the torus. The periodogram and the PCF
(:mod:`.measures`, numpy, float64) are the same definitions the training losses use
(:mod:`e2e_apps.training.losses`, which is checked against them by a test), so what is measured
here is what the training losses see.

Frequencies ``f`` are integer radial frequencies on the unit torus (shell ``|k|`` in
``[f - 1/2, f + 1/2)``); divide by ``N^(1/D)`` for the normalised frequency used in the literature.
``P = 1`` for white noise. Radii of the PCF are in mean spacings ``h = N^(-1/D)``.

Modules: :mod:`.measures` (the periodogram, radial mean, PCF and packing distance on ``(B, N, D)``
arrays), :mod:`.spectra` (radial and 2D spectra, anisotropy, projections), :mod:`.spatial` (PCF,
spacing, discrepancy), :mod:`.integration` (integrand families, integration error) and
:mod:`.plots` (figures, JSON); :func:`report` gathers their scalar metrics. Everything is
re-exported here.

Examples
--------
>>> import numpy as np
>>> from e2e_apps import analysis
>>> x = np.random.default_rng(0).random((10, 256, 2))      # 10 white-noise realisations
>>> f, P = analysis.radial_spectrum(x)
>>> bool(abs(P.mean() - 1) < 0.1)
True
"""
import numpy as np

from ..errors import InputError, check_count
from .integration import INTEGRANDS, IntegrandFamily, integration_error
from .measures import default_fmax
from .plots import plot_sheet, save_compact_figure, save_figure, write_json
from .spatial import (CENTRE_DENSITY, l2_star_discrepancy, nearest_neighbour_distances, packing_distance, pcf,
                      relative_radius)
from .spectra import (_auto_fmax, anisotropy_db, effective_nyquist, projection_spectra, projection_spectrum_2d,
                      radial_spectrum, spectrum_2d)
from ._validate import _check_points

__all__ = ["radial_spectrum", "spectrum_2d", "anisotropy_db", "effective_nyquist", "projection_spectra",
           "projection_spectrum_2d", "pcf", "packing_distance", "nearest_neighbour_distances", "relative_radius",
           "l2_star_discrepancy", "IntegrandFamily", "INTEGRANDS", "integration_error", "report", "plot_sheet",
           "save_figure", "save_compact_figure", "write_json", "L2_STAR_MAX_POINTS"]

#: ``report`` skips the O(N²) L2-star discrepancy above this point count.
L2_STAR_MAX_POINTS = 16384


def report(points, seed=0, integrands=None):
    """All scalar metrics of a pattern as a JSON-serialisable dict.

    Keys: ``n``, ``dim``, ``realisations``, ``fmax``; ``P1``, ``P2`` (radial spectrum at
    ``f = 1, 2``); ``low_frequency_power`` (mean ``P`` over ``f <= 0.5 N^(1/D)``); ``rho_min``,
    ``rho_avg``; ``anisotropy_db`` (mean over 0.5–2 ``N^(1/D)``); ``effective_nyquist``;
    ``l2_star_discrepancy`` (None above :data:`L2_STAR_MAX_POINTS` points); ``mse_gaussian``,
    ``mse_heaviside`` (:func:`integration_error` with ``seed``) and the same divided by the
    exact expected white-noise MSE (``*_vs_white``, :meth:`IntegrandFamily.white_noise_mse`;
    below 1 is better than random), over ``integrands`` random integrands (default 256, 64 above
    65 536 points; recorded as ``integrands``). Spectral metrics use ``fmax = 2 N^(1/D)``,
    lowered if needed so one periodogram fits :data:`.spectra.MEMORY_BUDGET` (recorded as ``fmax``).
    """
    arr, _ = _check_points(points)
    r, n, dim = arr.shape
    fmax = _auto_fmax(n, dim, default_fmax(n, dim))
    f, P = radial_spectrum(arr, fmax)
    low = max(1, int(0.5 * n ** (1.0 / dim)))
    out = {"n": int(n), "dim": int(dim), "realisations": int(r), "fmax": int(fmax),
           "P1": float(P[0]), "P2": float(P[1]) if fmax > 1 else None,
           "low_frequency_power": float(P[:min(low, fmax)].mean())}
    if dim in CENTRE_DENSITY:
        out["rho_min"], out["rho_avg"] = relative_radius(arr)
    else:
        out["rho_min"] = out["rho_avg"] = None
    try:
        out["anisotropy_db"] = anisotropy_db(arr, fmax)[2]
    except InputError:
        out["anisotropy_db"] = None
    out["effective_nyquist"] = effective_nyquist(arr, fmax=fmax)
    out["l2_star_discrepancy"] = l2_star_discrepancy(arr) if n <= L2_STAR_MAX_POINTS else None
    count = (check_count("integrands", integrands, example=256) if integrands is not None
             else (256 if n <= 65536 else 64))
    out["integrands"] = count
    for kind in ("gaussian", "heaviside"):
        family = IntegrandFamily(kind, dim, count, seed, True)
        mse = float(np.mean([((family(a).mean(1) - family.integrals) ** 2).mean() for a in arr]))
        white = family.white_noise_mse(n)
        out[f"mse_{kind}"] = mse
        out[f"mse_{kind}_vs_white"] = mse / white if white > 0 else None
    return out
