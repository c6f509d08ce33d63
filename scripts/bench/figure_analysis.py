#!/usr/bin/env python
"""The multi-dimensional analysis figure of "Deep Point Correlation Design": every sampler, one row.

Rows: white noise, Latin hypercube, jittered, BNOT (2D only, the sets in
``<targets>/pointsets/bnot-d2-n1024``), scrambled Halton, Owen-scrambled Sobol and ours: the shipped
``blue-d2`` in 2D and ``blue-proj-d3``, ``-d4``, ``-d5`` in 3D–5D (projective blue noise). A filter
that is not in ``filters/manifest.json`` leaves its cells empty, saying so.

Columns, all at N = 1024 (``-n``) and averaged over ``--realisations`` sets:

1. the 2D pattern;
2. its 2D periodogram (linear grey scale 0–2, white noise = 1, DC at the centre);
3. its radial mean (black) with the anisotropy in dB (red, right axis);
4. the mean spectrum of its two 1D projections (frequency in units of N; means over bins of N/32);
5.–7. the mean periodogram of all 2D projections of a 3D, 4D and 5D set; the number in the
   corner is the mean power at f <= 0.5 sqrt(N) of the worst projection (white = 1);
8. the radial means of the 3D (solid) and 4D (dashed) projections of the 5D set (frequency in
   units of N^(1/3) and N^(1/4)).

Prints a table of the numbers behind it and writes ``<out>/analysis_figure.png``.

Usage::

    python scripts/bench/figure_analysis.py --out docs
"""
import math
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

import e2e_apps
from e2e_apps import analysis
from e2e_apps.cli.common import entry, parser
from e2e_apps.training import losses
from e2e_apps.core.points import initial_points
from e2e_apps.errors import InputError
from e2e_apps.names import shipped as shipped_ids


DIMS = (2, 3, 4, 5)
SAMPLERS = [("white", "random"), ("Latin hypercube", "lhs"), ("jittered", "jitter"), ("BNOT", None),
            ("Halton", "halton"), ("Sobol (Owen)", "owen"), ("ours", None)]
OURS = {2: "blue-d2", 3: "blue-proj-d3", 4: "blue-proj-d4", 5: "blue-proj-d5"}


def shipped():
    return set(shipped_ids())


def point_sets(name, init, n, r, seed, have):
    """``{dim: (r, n, dim) array or a string saying why there is none}`` for one row."""
    out = {}
    for d in DIMS:
        if init is not None:
            out[d] = initial_points(n, d, init, seed=seed + d, batch=r)
        elif name == "BNOT":
            folder = losses.targets_dir() / "pointsets" / f"bnot-d2-n{n}"
            if d != 2:
                out[d] = "BNOT: 2D only"
            elif folder.is_dir():
                out[d] = losses.load_pointsets(folder)[:r]
            else:
                out[d] = f"no BNOT sets at N={n}"
        else:
            fid = OURS[d]
            out[d] = (np.stack([e2e_apps.sample(n, fid, seed=seed + 100 * d + i) for i in range(r)])
                      if fid in have else f"{fid}\nnot shipped")
    return out


def low_power(P, n, k=2):
    """Mean of radial spectra ``P (..., fmax)`` over f <= 0.5 N^(1/k)."""
    return P[..., : max(1, int(0.5 * n ** (1.0 / k)))].mean(-1)


def blank(ax, text):
    ax.text(0.5, 0.5, text, ha="center", va="center", fontsize=8, color="0.35", transform=ax.transAxes)
    ax.set_xticks([])
    ax.set_yticks([])


def spectrum_image(ax, img, half):
    ax.imshow(img, origin="lower", cmap="gray", vmin=0.0, vmax=2.0, interpolation="nearest",
              extent=[-half - 0.5, half + 0.5, -half - 0.5, half + 0.5])
    ax.set_xticks([])
    ax.set_yticks([])


def run(argv):
    ap = parser("figure_analysis", __doc__.split("\n\n")[0])
    ap.add_argument("-n", type=int, default=1024, help="points per set")
    ap.add_argument("--realisations", type=int, default=8, help="sets per sampler and dimension (BNOT: at most 10)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="docs", help="output folder (analysis_figure.png)")
    ap.add_argument("--dpi", type=int, default=72)
    ap.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    n, r = args.n, args.realisations
    if n < 16 or r < 1:
        raise InputError(f"need -n >= 16 and --realisations >= 1, got -n {n} --realisations {r}")
    from matplotlib.figure import Figure

    have = shipped()
    half = int(round(1.5 * math.sqrt(n)))  # half-width of the spectrum images
    fig = Figure(figsize=(16, 2.05 * len(SAMPLERS) + 0.6), dpi=args.dpi)
    grid = fig.subplots(len(SAMPLERS), 8)
    titles = ["2D pattern", "2D spectrum", "radial mean, anisotropy", "1D projections",
              "2D proj. of 3D", "2D proj. of 4D", "2D proj. of 5D", "3D / 4D proj. of 5D"]
    for ax, t in zip(grid[0], titles):
        ax.set_title(t, fontsize=10)
    table = []
    for row, (name, init) in enumerate(tqdm(SAMPLERS, desc="samplers", disable=args.quiet)):
        sets = point_sets(name, init, n, r, args.seed + 1000 * row, have)
        axes = grid[row]
        if name == "ours":  # name the filters each column uses
            used = [OURS[2]] + (["blue-proj-d" + ",".join(str(d) for d in DIMS[1:] if OURS[d] in have)]
                                if any(OURS[d] in have for d in DIMS[1:]) else [])
            axes[0].set_ylabel("ours\n" + "\n".join(used), fontsize=9)
        else:
            axes[0].set_ylabel(name, fontsize=10)
        rec = {"sampler": name}
        x2 = sets[2]
        if isinstance(x2, str):
            for ax in axes[:4]:
                blank(ax, x2)
        else:
            axes[0].scatter(x2[0, :, 0], x2[0, :, 1], s=0.8, c="k", linewidths=0)
            axes[0].set(xlim=(0, 1), ylim=(0, 1), aspect="equal", xticks=[], yticks=[])
            spectrum_image(axes[1], analysis.spectrum_2d(x2, half), half)
            f, P = analysis.radial_spectrum(x2)
            _, a_db, mean_db = analysis.anisotropy_db(x2)
            nu = f / math.sqrt(n)
            axes[2].plot(nu, P, color="k", lw=1)
            axes[2].set(xlim=(0, nu[-1]), ylim=(0, max(2.2, 1.05 * float(P.max()))))
            axes[2].axhline(1, color="0.6", lw=0.5, ls="--")
            tw = axes[2].twinx()
            tw.plot(nu, a_db, color="C3", lw=0.6)
            tw.set_ylim(-30, 10)
            tw.tick_params(labelsize=6, colors="C3")
            f1, P1, _ = analysis.projection_spectra(x2, 1, fmax=2 * n)
            width = max(1, n // 32)  # plot means over bins of N/32 frequencies: 64 points up to 2N
            binned = P1.mean(0)[: len(f1) // width * width].reshape(-1, width).mean(1)
            axes[3].step((np.arange(len(binned)) + 1) * width / n, binned, where="post", color="k", lw=0.8)
            axes[3].axhline(1, color="0.6", lw=0.5, ls="--")
            axes[3].set(xlim=(0, 2), ylim=(0, 2.2))
            rec.update(P1=float(P[0]), low2d=float(low_power(P, n)), aniso_db=mean_db,
                       low1d=float(P1.mean(0)[: int(0.5 * n)].mean()), rho2d=analysis.relative_radius(x2)[0])
            for ax in axes[2:4]:
                ax.tick_params(labelsize=6)
        for col, d in zip((4, 5, 6), (3, 4, 5)):
            xd = sets[d]
            if isinstance(xd, str):
                blank(axes[col], xd)
                continue
            spectrum_image(axes[col], analysis.projection_spectrum_2d(xd, half), half)
            _, Pp, _ = analysis.projection_spectra(xd, 2)
            worst = float(low_power(Pp, n).max())
            axes[col].text(0.03, 0.97, f"{worst:.2f}", transform=axes[col].transAxes, va="top", fontsize=8,
                           color="w", bbox=dict(facecolor="k", alpha=0.5, pad=1, lw=0))
            rec[f"low2d_proj_d{d}"] = worst
            rec[f"rho_min_d{d}"] = analysis.relative_radius(xd)[0]
        x5 = sets[5]
        if isinstance(x5, str):
            blank(axes[7], x5)
        else:
            for k, ls in ((3, "-"), (4, "--")):
                fk, Pk, _ = analysis.projection_spectra(x5, k)
                axes[7].plot(fk / n ** (1 / k), Pk.mean(0), color="k", ls=ls, lw=0.9, label=f"{k}D")
                rec[f"low{k}d_proj_d5"] = float(low_power(Pk.mean(0), n, k))
            axes[7].axhline(1, color="0.6", lw=0.5, ls=":")
            axes[7].set(xlim=(0, 2), ylim=(0, 2.2))
            axes[7].tick_params(labelsize=6)
            if row == 0:
                axes[7].legend(fontsize=7, loc="lower right")
        table.append(rec)
    for ax, label in zip(grid[-1], ["", "", r"$f/\sqrt{N}$", "$f/N$", "", "", "", r"$f/N^{1/k}$, k = 3, 4"]):
        if label:
            ax.set_xlabel(label, fontsize=8)
    missing = [OURS[d] for d in DIMS if OURS[d] not in have]
    note = f"\nmissing (not in filters/manifest.json at this run): {', '.join(missing)}" if missing else ""
    fig.suptitle(f"Multi-dimensional analysis, N = {n}, {r} realisations; spectra grey 0–2 (white noise = 1); "
                 f"numbers: mean power at f ≤ 0.5√N of the worst 2D projection{note}", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.975 if missing else 0.985))
    path = analysis.save_compact_figure(fig, Path(args.out) / "analysis_figure.png")

    cols = [("P1", "P(1) 2D"), ("low2d", "low 2D"), ("aniso_db", "aniso dB"), ("low1d", "low 1D"),
            ("rho2d", "ρ_min 2D")] + [(f"low2d_proj_d{d}", f"low proj {d}D") for d in (3, 4, 5)] + \
           [(f"rho_min_d{d}", f"ρ_min {d}D") for d in (3, 4, 5)] + \
           [("low3d_proj_d5", "low 3D⊂5D"), ("low4d_proj_d5", "low 4D⊂5D")]
    print(f"# N = {n}, {r} realisations. low = mean power at f <= 0.5 N^(1/k) (white = 1): 2D set, its 1D "
          "projections, the worst 2D projection of the 3D/4D/5D sets, the mean 3D and 4D projection of the 5D set; "
          "ρ_min = d_min / d_max in the full dimension")
    print("| sampler | " + " | ".join(c[1] for c in cols) + " |")
    print("|---|" + "---:|" * len(cols))
    for rec in table:
        print(f"| {rec['sampler']} | " + " | ".join(format(rec[k], ".3g") if k in rec else "—" for k, _ in cols) + " |")
    if missing:
        print(f"missing filters (their cells say so): {', '.join(missing)}")
    print(f"wrote {path} ({path.stat().st_size // 1024} KB)", file=sys.stderr)


run.__module__ = "scripts.figure_analysis"  # errors read "e2e-figure_analysis: error: ..."
main = entry(run)

if __name__ == "__main__":
    main()
