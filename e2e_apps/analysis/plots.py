"""Figures and files of measurements: the four-panel sheet of a pattern, compact PNG figures and
JSON, all written atomically."""
import json
import math
from pathlib import Path

import numpy as np

from ..errors import InputError, check_count
from ..io.outputs import atomic_write
from ._validate import _check_points
from .measures import default_fmax
from .spatial import CENTRE_DENSITY, pcf, relative_radius
from .spectra import _auto_fmax, _fits, anisotropy_db, radial_spectrum, spectrum_2d


def plot_sheet(points, path, title=None, seed=0):
    """Write a PNG with four panels: the pattern (a crop of about 1024 points for large N), the
    batch-averaged 2D spectrum (log scale, DC at the centre), the radial mean with the
    anisotropy (dB) on a twin axis, and the PCF. Uses matplotlib's Agg canvas (no GUI, no
    global pyplot state); written atomically (temporary file, then ``os.replace``).

    Parameters
    ----------
    points : array ``(N, D)`` or ``(R, N, D)`` in ``[0, 1)``; above 2D the first two axes are
        shown as a projection in the pattern and 2D-spectrum panels.
    path : str or Path
        Output ``.png``.
    title : str, optional

    Returns
    -------
    Path
    """
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    arr, _ = _check_points(points)
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise InputError(f"plot path must end in .png, got {str(path)!r} (e.g. report.png)")
    r, n, dim = arr.shape
    scale = n ** (1.0 / dim)
    fmax = _auto_fmax(n, dim, default_fmax(n, dim))
    f, P = radial_spectrum(arr, fmax)

    fig = Figure(figsize=(11, 9.5), dpi=110)
    axes = fig.subplots(2, 2)
    fig.suptitle(title or f"N = {n}, D = {dim}, {r} realisation{'s' if r > 1 else ''}")

    ax = axes[0, 0]
    pts = arr[0]
    side = 1.0 if n <= 4096 else min(1.0, (1024 / n) ** (1.0 / min(dim, 2)))
    if dim == 1:
        sel = pts[pts[:, 0] < side]
        ax.eventplot(sel[:, 0], lineoffsets=0.5, linelengths=1.0, linewidths=0.5, colors="k")
        ax.set_ylim(0, 1)
    else:
        inside = np.all(pts[:, :2] < side, axis=1)
        sel = pts[inside]
        ms = max(0.3, min(6.0, 6000.0 / max(1, len(sel))))
        ax.scatter(sel[:, 0], sel[:, 1], s=ms, c="k", linewidths=0)
        ax.set_ylim(0, side)
        ax.set_aspect("equal")
    ax.set_xlim(0, side)
    label = "pattern" + (f" (crop [0, {side:.3g}]², {len(sel)} points)" if side < 1 else "")
    ax.set_title(label + (" — axes 0, 1" if dim > 2 else ""))

    ax = axes[0, 1]
    if dim >= 2:
        proj = arr[..., :2]
        half = default_fmax(n, 2)
        while half > 4 and not _fits(n, 2, int(math.ceil(half * math.sqrt(2.0))) + 1):
            half = int(half * 0.9)
        img = spectrum_2d(proj, half)
        img[half, half] = np.nan
        vals = img[np.isfinite(img) & (img > 0)]
        vmin = max(1e-3, np.percentile(vals, 1)) if len(vals) else 1e-3
        im = ax.imshow(np.where(img > 0, img, vmin), origin="lower", cmap="magma",
                       norm=LogNorm(vmin=vmin, vmax=max(vmin * 10, np.nanmax(img))),
                       extent=[-half - 0.5, half + 0.5, -half - 0.5, half + 0.5], interpolation="nearest")
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label="P(k)")
        ax.set_xlabel("$k_x$")
        ax.set_ylabel("$k_y$")
        ax.set_title("2D periodogram" + (" of axes 0, 1" if dim > 2 else "") + f" (mean of {r})")
    else:
        ax.text(0.5, 0.5, "1D pattern: no 2D spectrum", ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()

    ax = axes[1, 0]
    nu = f / scale
    ax.plot(nu, P, color="C0", lw=1.2, label="radial mean P(f)")
    ax.axhline(1.0, color="0.6", lw=0.8, ls="--")
    ax.set_xlabel(r"frequency $f / N^{1/D}$")
    ax.set_ylabel("P", color="C0")
    ax.set_xlim(0, nu[-1])
    ax.set_ylim(0, max(2.0, 1.05 * float(np.max(P))))
    ax.set_title("radial spectrum and anisotropy")
    if fmax >= 2:
        try:
            _, a_db, mean_db = anisotropy_db(arr, fmax)
        except InputError:  # no shell in the band (tiny N)
            a_db, mean_db = np.full(fmax, np.nan), None
        twin = ax.twinx()
        twin.plot(nu, a_db, color="C3", lw=0.8, alpha=0.8)
        twin.set_ylabel("anisotropy (dB)", color="C3")
        iso = -10.0 * math.log10(r)
        twin.axhline(iso, color="C3", lw=0.6, ls=":")
        finite = a_db[np.isfinite(a_db)]  # -inf where a shell is exactly isotropic (e.g. identical points)
        twin.set_ylim(min(iso - 10, max(finite.min() - 1, iso - 60) if finite.size else iso - 10), max(iso + 10, 5))
        if mean_db is not None:
            ax.text(0.98, 0.04, f"mean anisotropy {mean_db:.1f} dB (isotropic {iso:.1f})", ha="right",
                    transform=ax.transAxes, fontsize=8, color="C3")

    ax = axes[1, 1]
    rr, g = pcf(arr, seed=seed)
    ax.plot(rr, g, color="C2", lw=1.2)
    ax.axhline(1.0, color="0.6", lw=0.8, ls="--")
    ax.set_xlabel("distance r / h  (h = N^(-1/D))")
    ax.set_ylabel("g(r)")
    ax.set_xlim(0, rr[-1] + rr[0])
    ax.set_ylim(0, max(1.6, 1.05 * float(np.max(g))))
    rho = relative_radius(arr) if dim in CENTRE_DENSITY else None
    ax.set_title("pair correlation" + (f"  (ρ_min {rho[0]:.2f}, ρ_avg {rho[1]:.2f})" if rho else ""))

    fig.tight_layout()
    save_figure(fig, path)
    return path


def save_figure(fig, path):
    """Save a matplotlib figure as PNG atomically; creates the folder. Returns the path."""
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png"))


def save_compact_figure(fig, path, colours=256):
    """Save a matplotlib figure as an indexed-colour PNG (adaptive palette of ``colours``), about
    3-4 times smaller than :func:`save_figure` for plots of noise; atomically. Returns the path."""
    import io

    from PIL import Image

    colours = check_count("colours", colours, minimum=2, example=256)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    buf.seek(0)
    image = Image.open(buf).convert("RGB").quantize(colors=min(colours, 256), method=Image.Quantize.MEDIANCUT)
    return atomic_write(path, lambda tmp: image.save(tmp, format="png", optimize=True))


def write_json(data, path):
    """Write ``data`` as indented JSON, atomically."""
    text = json.dumps(data, indent=2, sort_keys=False) + "\n"
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text))
