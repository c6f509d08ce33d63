"""Every name the package knows, in one light module (the standard library only): filter ids and
the shipped-filter lookup, dither masks, noise colours, error-diffusion kernels, palettes and task
families. Commands read it for ``--help`` and their argument checks without importing numpy,
numba or torch; the modules that do the work take their tables from here.

A name that stands for code (a mask's generator, a task family) maps to ``"module:attribute"``,
imported on use by :func:`resolve` — nothing is registered by importing a module.
"""
import importlib
import json
from pathlib import Path

# ----------------------------------------------------------------------------- filter ids

def short_id(filter_id):
    """``"blue-d2.v3"`` → ``"blue-d2"`` (a short id names the newest version)."""
    return str(filter_id).rsplit(".v", 1)[0]


def id_version(filter_id):
    """``"blue-d2.v3"`` → 3 (0 for an id without a version)."""
    head, sep, tail = str(filter_id).rpartition(".v")
    return int(tail) if sep and tail.isdigit() else 0


def filters_dir():
    """Where shipped filters live: ``filters/`` of a source checkout, else the installed copy."""
    here = Path(__file__).resolve().parent
    for folder in (here.parent / "filters", here / "filters"):
        if (folder / "manifest.json").is_file():
            return folder
    return here.parent / "filters"


def manifest(folder=None):
    """The shipped-filter manifest as a dict ``{"filters": [entry, ...]}`` (empty if none)."""
    path = Path(folder or filters_dir()) / "manifest.json"
    if not path.is_file():
        return {"filters": []}
    return json.loads(path.read_text())


def known_filters():
    """Full ids (``"blue-d2.v1"``) of the shipped filters."""
    return [e["id"] for e in manifest()["filters"]]


def shipped():
    """Short ids of the shipped filters, sorted."""
    return sorted({short_id(i) for i in known_filters()})


def find_filter(name):
    """The manifest entry a shipped id names — a short id its newest version, a full id that
    version — with ``path`` (the file) added; None if no shipped filter has that id. Its ``sha256``
    is what loading checks."""
    matches = [e for e in manifest()["filters"] if str(name) in (e["id"], short_id(e["id"]))]
    if not matches:
        return None
    entry = max(matches, key=lambda e: id_version(e["id"]))
    return {**entry, "path": filters_dir() / entry["file"]}


# ----------------------------------------------------------------------------- dither masks

#: name -> (generator ``f(shape (H, W), seed, **params) -> (H, W) mask``, the parameters it takes)
MASKS = {
    "learned": ("e2e_apps.halftoning.masks:generate_learned", ()),
    "void-and-cluster": ("e2e_apps.halftoning.masks:generate_vac", ("sigma", "blur")),
    "bayer": ("e2e_apps.halftoning.masks:generate_bayer", ("order",)),
    "white": ("e2e_apps.halftoning.masks:white_noise", ()),
}
MASK_ALIASES = {"vac": "void-and-cluster", "void_and_cluster": "void-and-cluster", "blue": "learned",
                "white-noise": "white", "random": "white"}
# The default mask source: void-and-cluster, until a learned mask scores at least as well (see
# docs/halftoning.md: the learned mask trained on the closed-form viewer's error is below it).
DEFAULT_MASK = "void-and-cluster"
DEFAULT_MASK_SIZE = 128  #: tile size used when none is given: 16384 levels, repeats every 128 px
MASK_EXPORTS = (".png", ".tif", ".tiff", ".exr", ".npy", ".xml")  #: what ``e2e-mask`` writes
#: spatiotemporal masks (``e2e-mask --frames``): temporal filter specs, value kinds, and the files a
#: stack is written to (a folder takes 16-bit PNG slices)
MASK_TEMPORAL = ("ema:ALPHA", "box:K", "gaussian:S", "none")
MASK_VALUES = ("scalar", "vec2", "circle", "sphere", "hemisphere-cosine")
MASK_STACK_EXPORTS = (".npy", ".png", ".exr")


def mask_name(name):
    """``(canonical name, Bayer order or None)`` of a mask name (aliases and ``bayerN`` resolved;
    lower case), or ``(None, None)`` if it names no generator (it may be a file)."""
    key = str(name).strip().lower()
    key = MASK_ALIASES.get(key, key)
    if key.startswith("bayer") and key[5:].isdigit():
        return "bayer", int(key[5:])
    return (key, None) if key in MASKS else (None, None)


# ----------------------------------------------------------------------------- points

#: noise colour -> shipped filter id (None: uniform random points)
NOISES = {"white": None, "blue": "blue-d2", "green": "green-d2", "pink": "pink-d2", "red": "red-d2",
          "violet": "violet-d2"}

# ----------------------------------------------------------------------------- halftoning

#: error-diffusion kernel -> (divisor, rows); each row lists weights for dx = -2..2 ("*" at row 0, dx 0)
DIFFUSION_KERNELS = {
    "floyd-steinberg": (16, [[0, 0, 0, 7, 0], [0, 3, 5, 1, 0]]),
    "jarvis-judice-ninke": (48, [[0, 0, 0, 7, 5], [3, 5, 7, 5, 3], [1, 3, 5, 3, 1]]),
    "stucki": (42, [[0, 0, 0, 8, 4], [2, 4, 8, 4, 2], [1, 2, 4, 2, 1]]),
    "atkinson": (8, [[0, 0, 0, 1, 1], [0, 1, 1, 1, 0], [0, 0, 1, 0, 0]]),
    "burkes": (32, [[0, 0, 0, 8, 4], [2, 4, 8, 4, 2]]),
    "sierra": (32, [[0, 0, 0, 5, 3], [2, 4, 5, 4, 2], [0, 2, 3, 2, 0]]),
    "sierra-two-row": (16, [[0, 0, 0, 4, 3], [1, 2, 3, 2, 1]]),
    "sierra-lite": (4, [[0, 0, 0, 2, 0], [0, 1, 1, 0, 0]]),
}


def _levels(*values):
    v = [f"{x:02x}" for x in values]
    return [a + b + c for a in v for b in v for c in v]


#: built-in palette -> (description, colours as RRGGBB)
PALETTES = {
    "bw": ("black and white", ["000000", "ffffff"]),
    "gameboy": ("Game Boy (DMG) greens", ["0f380f", "306230", "8bac0f", "9bbc0f"]),
    "cga4": ("CGA mode 4, palette 1 high intensity", ["000000", "55ffff", "ff55ff", "ffffff"]),
    "cga": ("CGA 16-colour RGBI", ["000000", "0000aa", "00aa00", "00aaaa", "aa0000", "aa00aa", "aa5500", "aaaaaa",
                                   "555555", "5555ff", "55ff55", "55ffff", "ff5555", "ff55ff", "ffff55", "ffffff"]),
    "ega": ("EGA 64 colours (2 bits per channel)", _levels(0x00, 0x55, 0xAA, 0xFF)),
    "pico8": ("PICO-8 fantasy console", ["000000", "1d2b53", "7e2553", "008751", "ab5236", "5f574f", "c2c3c7",
                                         "fff1e8", "ff004d", "ffa300", "ffec27", "00e436", "29adff", "83769c",
                                         "ff77a8", "ffccaa"]),
    "websafe": ("web-safe 216 (6 levels per channel)", _levels(0x00, 0x33, 0x66, 0x99, 0xCC, 0xFF)),
    "epaper-bwr": ("e-paper black/white/red (nominal)", ["000000", "ffffff", "ff0000"]),
    "epaper-7": ("7-colour ACeP e-paper (nominal)", ["000000", "ffffff", "00ff00", "0000ff", "ff0000", "ffff00",
                                                     "ff8000"]),
}

# ----------------------------------------------------------------------------- training

#: the torch implementations the compiled core hands work to: an accelerator (``device="cuda"``),
#: or filters without a compiled path (``rbf`` above 3-D, gridded filters of other kernel families)
TORCH_PATHS = {
    "apply": "e2e_apps.training.filter:apply_torch",
    "apply_grid": "e2e_apps.training.grid:apply_grid_torch",
}

#: task family -> its factory ``f(ARG)`` for the spec ``"KIND:ARG"`` of ``task(s, family=...)``
TASK_FAMILIES = {
    "envmap": "e2e_apps.training.tasks.envmap:EnvmapFamily.from_spec",
    "font": "e2e_apps.training.tasks.font:GlyphFamily.from_spec",
}


def resolve(target):
    """The object a ``"module:attribute"`` string names (dotted attributes allowed), imported now."""
    module, _, attr = target.partition(":")
    obj = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj
