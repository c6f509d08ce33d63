#!/usr/bin/env python
"""The filter gallery: one plot sheet per shipped filter and ``docs/filters.md``, both from the manifest.

For every entry of ``filters/manifest.json`` (whatever is shipped when it runs):

- ``<out>/gallery/<id>.png``: the pattern (N = ``-n``; above 2D the projection on axes 0 and 1),
  its 2D periodogram averaged over ``--realisations`` sets (above 2D: over all 2D projections),
  the radial mean with the filter's training target where it can be resolved (above 2D: the
  full-dimensional radial mean and the mean of the 2D projections; progressive filters: the
  prefixes N/4, N/2 and N), and the pair correlation (with the target PCF of ``pcf`` programs).
  A gridded filter (a dither mask) shows the mask, the spectrum of its 50 % slice, the radial
  means of its 10, 25 and 50 % slices and the PCF of the 10 % slice.
- ``<out>/filters.md``: every filter with its program, target and provenance, kernel, training
  steps and time, and its evaluation metrics, linking its sheet.

Usage::

    python scripts/bench/gallery.py --out docs                  # every shipped filter
    python scripts/bench/gallery.py --out docs --only pink-d2   # redraw one sheet (filters.md lists all)
"""
import math
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from e2e_apps.core.apply import apply_filter
import e2e_apps
from e2e_apps import analysis
from e2e_apps.cli.common import entry, parser
from e2e_apps.training import losses
from e2e_apps.io.outputs import atomic_write
from e2e_apps.core.points import initial_points
from e2e_apps.errors import E2EError, InputError
from e2e_apps.names import manifest, short_id


#: Short meanings of the evaluation keys written by the training recipes (others are listed as they are).
METRICS = {
    "P1": "radial power at f = 1 (white noise: 1)",
    "P2": "radial power at f = 2",
    "low_frequency_power": "mean power over f ≤ 0.5 N^(1/D)",
    "rho_min": "ρ_min = d_min / d_max (hexagonal lattice: 1)",
    "rho_avg": "ρ_avg = mean nearest-neighbour distance / d_max",
    "anisotropy_db": "mean anisotropy over 0.5–2 N^(1/D), dB (isotropic: −10 log10 R)",
    "effective_nyquist": "effective Nyquist frequency, units of N^(1/D)",
    "l2_star_discrepancy": "L2-star discrepancy (unit cube)",
    "mse_gaussian_vs_white": "MC error on random Gaussians / white noise's",
    "mse_heaviside_vs_white": "MC error on random half-planes / white noise's",
    "l1_ratio_to_white": "L1 to the target spectrum / white noise's L1",
    "l1_to_target_f1_": "Σ_f |P(f) − target(f)| over f = 1..K (suffix f1_K)",
    "white_l1_to_target_f1_": "the same for white noise",
    "mse_gaussian": "MC integration MSE, random Gaussians",
    "mse_heaviside": "MC integration MSE, random half-planes",
    "leakage_mean": "mask: mean low-frequency leakage over threshold levels",
    "leakage_worst": "mask: worst level's low-frequency leakage",
}


def meaning(key):
    """The glossary text of an evaluation key (exact, else the longest matching prefix)."""
    key = key.rsplit(".", 1)[-1]
    if key in METRICS:
        return METRICS[key]
    prefixes = [p for p in METRICS if p.endswith("_") and key.startswith(p)]
    return METRICS[max(prefixes, key=len)] if prefixes else ""


def base_id(fid):
    return short_id(fid)


def parse_training(entry):
    """``(programs, seconds, steps, script)`` of a manifest entry (single- or multi-stage)."""
    programs = entry.get("program")
    programs = list(dict.fromkeys(programs)) if isinstance(programs, list) else [programs]
    tr = entry.get("training", {})
    script = " ".join(filter(None, (tr.get("script"), tr.get("recipe")))) or None
    return programs, tr.get("seconds"), tr.get("steps"), script


def duration(seconds):
    if seconds is None:
        return "not recorded"
    s = float(seconds)
    return f"{s:.0f} s" if s < 120 else (f"{s / 60:.1f} min" if s < 7200 else f"{s / 3600:.1f} h")


# ----------------------------------------------------------------------------- sheets

def sheet_points(entry, n, r, seed):
    """``(r, n, D)`` held-out sets of a point filter (seeds ``seed + i``, never used in training)."""
    filt = e2e_apps.load_filter(entry["id"])
    x = initial_points(n, filt.dim, filt.init, seed=seed, batch=r)
    return apply_filter(filt, x)


def spectrum_panel(fig, ax, img, half, title):
    from matplotlib.colors import LogNorm

    img = img.copy()
    img[half, half] = np.nan
    im = ax.imshow(np.clip(img, 1e-3, None), origin="lower", cmap="magma", norm=LogNorm(vmin=1e-2, vmax=10),
                   extent=[-half - 0.5, half + 0.5, -half - 0.5, half + 0.5], interpolation="nearest")
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.03)
    ax.set_title(title, fontsize=10)
    ax.set_xticks([])
    ax.set_yticks([])


def target_curve(entry, n, dim, fmax):
    """The training target's radial values at f = 1..fmax, or None when it cannot be resolved here."""
    try:
        return losses.resolve_target(entry.get("target"), dim, n).values(n, dim, fmax)
    except (E2EError, OSError, ValueError, TypeError):
        return None


def pcf_target(entry, dim):
    programs = parse_training(entry)[0]
    if not any("pcf(" in p or "histogram(" in p for p in programs if p):
        return None
    try:
        return losses.resolve_pcf_target(entry.get("target") or "bnot", dim)
    except (E2EError, OSError, ValueError, TypeError):
        return None


def point_sheet(entry, path, n, r, seed):
    from matplotlib.figure import Figure

    x = sheet_points(entry, n, r, seed)
    dim = x.shape[2]
    programs = parse_training(entry)[0]
    progressive = any("prog(" in p for p in programs if p)
    fig = Figure(figsize=(17, 4.3), dpi=80)
    axes = fig.subplots(1, 4)
    fig.suptitle(f"{entry['id']}: " + " → ".join(f"`{p}`" for p in programs) + f"   (N = {n}, {r} held-out sets)",
                 fontsize=11)

    ax = axes[0]
    if dim == 1:
        ax.eventplot(x[0, :, 0], lineoffsets=0.5, linelengths=1.0, linewidths=0.3, colors="k")
    elif progressive:
        for frac, c in ((1.0, "0.75"), (0.5, "C0"), (0.25, "k")):
            sel = x[0, : int(n * frac)]
            ax.scatter(sel[:, 0], sel[:, 1], s=3 if frac < 1 else 2, c=c, linewidths=0, label=f"first {int(n * frac)}")
        ax.legend(fontsize=7, loc="upper right", framealpha=0.8)
    else:
        ax.scatter(x[0, :, 0], x[0, :, 1], s=2, c="k", linewidths=0)
    ax.set(xlim=(0, 1), ylim=(0, 1), aspect="equal", xticks=[], yticks=[])
    ax.set_title("pattern" + (" (axes 0, 1)" if dim > 2 else ""), fontsize=10)

    half = int(round(1.5 * math.sqrt(n)))
    if dim == 1:
        axes[1].set_axis_off()
        axes[1].text(0.5, 0.5, "1D pattern: no 2D spectrum", ha="center", va="center", transform=axes[1].transAxes)
    elif dim == 2:
        spectrum_panel(fig, axes[1], analysis.spectrum_2d(x, half), half, "2D periodogram (log)")
    else:
        spectrum_panel(fig, axes[1], analysis.projection_spectrum_2d(x, half), half,
                       f"mean periodogram of the {math.comb(dim, 2)} 2D projections")

    ax = axes[2]
    if progressive:
        for frac, c in ((0.25, "k"), (0.5, "C0"), (1.0, "C3")):
            m = int(n * frac)
            f, P = analysis.radial_spectrum(x[:, :m], losses.default_fmax(n, dim))
            low = P[: max(1, int(0.5 * math.sqrt(m)))].mean()
            ax.plot(f / math.sqrt(m), P, color=c, lw=1, label=f"prefix {m} (mean P, f ≤ 0.5√n: {low:.3f})")
        ax.set_xlabel(r"$f / \sqrt{n}$ (n = prefix size)")
    else:
        f, P = analysis.radial_spectrum(x)
        nu = f / n ** (1 / dim)
        ax.plot(nu, P, color="C0", lw=1.2, label=f"radial mean ({dim}D)")
        if dim > 2:
            f2, P2, _ = analysis.projection_spectra(x, 2)
            worst = P2[:, : int(0.5 * math.sqrt(n))].mean(1).max()
            ax.plot(f2 / math.sqrt(n), P2.mean(0), color="C2", lw=1.0,
                    label=f"2D projections (mean; worst f ≤ 0.5√N: {worst:.3f})")
        t = target_curve(entry, n, dim, len(f))
        if t is not None:
            ax.plot(nu, t, color="k", lw=0.9, ls="--", label=f"target {entry.get('target')}")
        ax.set_xlabel(r"$f / N^{1/D}$")
    ax.axhline(1, color="0.6", lw=0.5, ls=":")
    ax.set_ylim(0, max(2.0, 1.05 * ax.get_ylim()[1]))
    ax.set_xlim(0, 2)
    ax.legend(fontsize=7)
    ax.set_title("radial spectrum", fontsize=10)

    ax = axes[3]
    rr, g = analysis.pcf(x)
    ax.plot(rr, g, color="C2", lw=1.2, label="ours")
    gt = pcf_target(entry, dim)
    if gt is not None and len(gt) == len(g):
        ax.plot(rr, gt, color="k", lw=0.9, ls="--", label=f"target {entry.get('target') or 'bnot'}")
        ax.legend(fontsize=7)
    ax.axhline(1, color="0.6", lw=0.5, ls=":")
    ax.set_xlabel("r / h  (h = N^(-1/D))")
    rho = analysis.relative_radius(x)[0] if dim in losses.CENTRE_DENSITY else None
    ax.set_title("pair correlation" + (f" (ρ_min {rho:.2f})" if rho is not None else ""), fontsize=10)
    fig.tight_layout()
    analysis.save_compact_figure(fig, path)


def mask_sheet(entry, path, size, r, seed):
    from matplotlib.figure import Figure

    from e2e_apps.core.files import load_filter
    from e2e_apps.halftoning.learned import make_learned

    filt = load_filter(entry["id"])  # this entry's filter and settings, not the latest
    masks = np.stack([make_learned(filt, (size, size), seed + i) for i in range(r)])  # settings: the file's
    pix = (np.stack(np.meshgrid(np.arange(size), np.arange(size), indexing="xy"), -1) + 0.5) / size  # x = col, y = row

    def slice_points(level):
        return [pix[m < level] for m in masks]

    fig = Figure(figsize=(17, 4.3), dpi=80)
    axes = fig.subplots(1, 4)
    fig.suptitle(f"{entry['id']}: `{parse_training(entry)[0][0]}`   ({size}² mask, {r} seeds)", fontsize=11)
    crop = min(size, 64)  # whole pixels on screen: a larger crop would alias
    axes[0].imshow(masks[0][:crop, :crop], cmap="gray", vmin=0, vmax=1, interpolation="nearest")
    axes[0].set(xticks=[], yticks=[], title=f"mask ({crop}² crop)")
    half = size // 2
    p50 = slice_points(0.5)
    m50 = min(len(p) for p in p50)
    spectrum_panel(fig, axes[1], analysis.spectrum_2d(np.stack([p[:m50] for p in p50]), half), half,
                   "periodogram of the 50 % slice (log)")
    for level, c in ((0.1, "k"), (0.25, "C0"), (0.5, "C3")):
        pts = slice_points(level)
        m = min(len(p) for p in pts)
        f, P = analysis.radial_spectrum(np.stack([p[:m] for p in pts]), half)
        axes[2].plot(f / math.sqrt(m), P, color=c, lw=1, label=f"{int(level * 100)} % slice")
    axes[2].axhline(1, color="0.6", lw=0.5, ls=":")
    axes[2].set(xlim=(0, 2), ylim=(0, 2.5), xlabel=r"$f / \sqrt{m}$ (m = slice size)", title="radial spectra of slices")
    axes[2].legend(fontsize=7)
    p10 = slice_points(0.1)
    m10 = min(len(p) for p in p10)
    rr, g = analysis.pcf(np.stack([p[:m10] for p in p10]))
    axes[3].plot(rr, g, color="C2", lw=1.2)
    axes[3].axhline(1, color="0.6", lw=0.5, ls=":")
    axes[3].set(xlabel="r / h of the slice", title="pair correlation of the 10 % slice (spikes: pixel lattice)")
    fig.tight_layout()
    analysis.save_compact_figure(fig, path)


# ----------------------------------------------------------------------------- filters.md

def flat_metrics(ev, prefix=""):
    """``[(key, value)]`` of the scalar entries of a (nested) evaluation dict; lists are summarised."""
    rows = []
    for k, v in ev.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            rows += flat_metrics(v, key + ".")
        elif isinstance(v, list):
            rows.append((key, f"{len(v)} values (see the manifest)"))
        else:
            rows.append((key, v))
    return rows


def cell(v):
    if isinstance(v, float):
        return f"{v:.4g}"
    return "—" if v is None else str(v).replace("|", "\\|")


def count_of(steps):
    """A step count for the tables: ``?`` when not recorded (0 is a count: nothing trained)."""
    return "?" if steps is None else steps


def filters_markdown(entries, sheets, errors):
    lines = ["# Shipped filters", "",
             "Written by `python scripts/bench/gallery.py --out docs` from `filters/manifest.json`; rerun it "
             "after training a filter. Each sheet shows the pattern (held-out seeds, N = 1024), its periodogram, "
             "its radial spectrum against the training target, and its pair correlation. Metrics are measured "
             "by the training script on held-out realisations (`evaluation` in the manifest).", "",
             "| id | D | program | target | training | sheet |", "|---|---:|---|---|---|---|"]
    for e in entries:
        programs, seconds, steps, _ = parse_training(e)
        sheet = f"[sheet](gallery/{e['id']}.png)" if e["id"] in sheets else "—"
        lines.append(f"| `{base_id(e['id'])}` | {e.get('dim', '?')} | " + "<br>".join(f"`{cell(p)}`" for p in programs)
                     + f" | {cell(e.get('target'))} | {duration(seconds)}, {count_of(steps)} steps | {sheet} |")
    for e in entries:
        programs, seconds, steps, script = parse_training(e)
        dims = e.get("dimensions", {})
        lines += ["", f"## `{base_id(e['id'])}` ({e['id']})", ""]
        if e["id"] in sheets:
            lines += [f"![{e['id']}](gallery/{e['id']}.png)", ""]
        elif e["id"] in errors:
            lines += [f"*No sheet: {errors[e['id']]}*", ""]
        lines += ["- **program**: " + " then ".join(f"`{p}`" for p in programs),
                  f"- **target**: {cell(e.get('target'))}"
                  + (f" — {e['target_provenance']}" if e.get("target_provenance") else ""),
                  f"- **dimensions**: {e.get('dim', '?')}D, free axes {dims.get('free', '?')}, "
                  f"fixed axes {dims.get('fixed', [])}",
                  f"- **filter**: {e.get('iterations', '?')} iterations, {e.get('rbfs', '?')} RBFs, "
                  f"`{e.get('kernel', '?')}` kernel{' with a unit channel' if e.get('unit') else ''}, "
                  f"reach {cell(sorted(set(e['reach'])) if isinstance(e.get('reach'), list) else e.get('reach'))} "
                  "mean spacings, "
                  f"initialisation `{e.get('init', '?')}`",
                  f"- **training**: N = {cell(e.get('N_train'))}, {count_of(steps)} steps, {duration(seconds)}"
                  + (f" on {e['training'].get('machine') or e['training'].get('device')}"
                     if e.get("training", {}).get("machine") else "")
                  + (f", `python {script}`" if script else ""),
                  f"- **licence**: {cell(e.get('licence'))}", ""]
        use = {k: v for k, v in (e.get("grid") or {}).items() if k not in ("spacing", "use")}
        if use:  # a mask filter: how its masks are made
            lines.insert(-1, "- **use** (`grid`): " + ", ".join(f"{k} `{cell(v)}`" for k, v in use.items()))
        rows = flat_metrics(e.get("evaluation", {}))
        if rows:
            lines += ["| metric | value | meaning |", "|---|---:|---|"]
            lines += [f"| `{k}` | {cell(v)} | {meaning(k)} |" for k, v in rows]
    return "\n".join(lines) + "\n"


def run(argv):
    ap = parser("gallery", __doc__.split("\n\n")[0])
    ap.add_argument("--out", default="docs", help="output folder (gallery/<id>.png and filters.md)")
    ap.add_argument("-n", type=int, default=1024,
                    help="points per set (masks: 256² pixels, 2×2 blocks of a tiled start)")
    ap.add_argument("--realisations", type=int, default=8, help="held-out sets averaged in each spectrum")
    ap.add_argument("--seed", type=int, default=20_000, help="first held-out seed")
    ap.add_argument("--only", nargs="*", default=None,
                    help="redraw only these filter ids (filters.md always lists all)")
    ap.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    if args.n < 64 or args.realisations < 1:
        raise InputError(f"need -n >= 64 and --realisations >= 1, got -n {args.n} --realisations {args.realisations}")
    entries = manifest()["filters"]
    if not entries:
        raise InputError("filters/manifest.json lists no filters; train one with scripts/train.py first")
    known = {base_id(e["id"]) for e in entries} | {e["id"] for e in entries}
    if args.only:
        unknown = [i for i in args.only if i not in known]
        if unknown:
            raise InputError(f"--only: unknown filter(s) {', '.join(unknown)}; "
                             f"shipped: {', '.join(sorted(base_id(e['id']) for e in entries))}")
    out = Path(args.out)
    sheets, errors = set(), {}
    todo = [e for e in entries if not args.only or e["id"] in args.only or base_id(e["id"]) in args.only]
    for e in tqdm(todo, desc="sheets", disable=args.quiet):
        path = out / "gallery" / f"{e['id']}.png"
        try:
            if e.get("dimensions", {}).get("fixed") or e.get("fixed"):
                mask_sheet(e, path, 256, min(args.realisations, 4), args.seed)
            else:
                point_sheet(e, path, args.n, args.realisations, args.seed)
        except (E2EError, OSError, NotImplementedError) as exc:
            errors[e["id"]] = str(exc).splitlines()[0]
            print(f"gallery: {e['id']}: no sheet ({errors[e['id']]})", file=sys.stderr)
            continue
        print(f"wrote {path} ({path.stat().st_size // 1024} KB)", file=sys.stderr)
    sheets = {e["id"] for e in entries if (out / "gallery" / f"{e['id']}.png").is_file() and e["id"] not in errors}
    text = filters_markdown(entries, sheets, errors)
    atomic_write(out / "filters.md", lambda tmp: Path(tmp).write_text(text))
    print(f"wrote {out / 'filters.md'} ({len(entries)} filters, {len(sheets)} sheets)", file=sys.stderr)
    if errors:
        raise E2EError(f"{len(errors)} sheet(s) not rendered ({', '.join(errors)}); filters.md says why")


run.__module__ = "scripts.gallery"  # errors read "e2e-gallery: error: ..."
main = entry(run)

if __name__ == "__main__":
    main()
