"""The import graph of the package: no circles, and imports run down the floors only (the CLIs
above the applications, the applications above training, training above analysis, core and io;
no application imports another; the light name table at the bottom)."""
import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "e2e_apps"
APPLICATIONS = {"halftoning", "stippling", "placement"}
FLOORS = {"cli": 3, "top": 3, "precompile": 3, **{a: 2 for a in APPLICATIONS}, "training": 1.75, "analysis": 1.5,
          "core": 1, "io": 0, "errors": -1, "jit": -1, "names": -2}


def modules():
    out = {}
    for f in PACKAGE.rglob("*.py"):
        name = ".".join(("e2e_apps",) + f.relative_to(PACKAGE).with_suffix("").parts)
        out[name.removesuffix(".__init__")] = f
    return out


def import_graph():
    """``{module: set of e2e_apps modules it imports}`` (function-level imports included)."""
    mods, edges = modules(), {}
    for m, f in mods.items():
        here = m.split(".") if f.name == "__init__.py" else m.split(".")[:-1]
        out = set()
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = here[:len(here) - node.level + 1] if node.level else []
                target = ".".join(base + ([node.module] if node.module else []))
                subs = {f"{target}.{a.name}" for a in node.names} & set(mods)
                out |= subs | ({target} if len(subs) < len(node.names) and target in mods else set())
            elif isinstance(node, ast.Import):
                out |= {a.name for a in node.names} & set(mods)
        edges[m] = out - {m}
    return edges


def floor(module):
    parts = module.split(".")
    return "top" if len(parts) == 1 else parts[1]


def test_no_import_circles():
    edges, state = import_graph(), {}

    def visit(m, path):
        state[m] = "open"
        for n in sorted(edges[m]):
            assert state.get(n) != "open", " -> ".join(path + [n])
            if n not in state:
                visit(n, path + [n])
        state[m] = "done"

    for m in sorted(edges):
        if m not in state:
            visit(m, [m])


def test_imports_run_down_the_floors():
    bad = [(m, n) for m, outs in import_graph().items() for n in outs
           if floor(m) != floor(n) and (FLOORS[floor(n)] >= FLOORS[floor(m)])
           and not (floor(m) == "top")]
    assert not bad, bad


USE_PATH = {  # applying filters and masks: numpy and compiled kernels only
    "sample": "e2e_apps.sample(64)",
    "apply_filter": "e2e_apps.apply_filter(e2e_apps.load_filter('blue-proj-d3'), np.random.rand(64, 3))",
    "adaptive_sample": "e2e_apps.adaptive_sample(np.ones((16, 16)), 64)",
    "stipple": "e2e_apps.stipple(np.random.default_rng(0).random((24, 24)), 60, refine=2)",
    "place": "e2e_apps.place(40, noise='pink')",
    "halftone": "e2e_apps.halftone(np.random.default_rng(0).random((16, 16)))",
    "dither_mask": "e2e_apps.dither_mask(16)",
    "learned_mask": "e2e_apps.dither_mask(16, method='learned')",
    "analysis": "e2e_apps.analysis.report(np.random.default_rng(0).random((256, 2)))",
}
COMMANDS = {  # the commands of the README's start-up table, small
    "sample": ["sample", "-n", "200", "-o", "{tmp}/s.npy"],
    "halftone": ["halftone", "{assets}/astronaut.png", "-o", "{tmp}/h.png"],
    "palette": ["halftone", "{assets}/astronaut_colour.png", "--palette", "pico8", "-o", "{tmp}/p.png"],
    "stipple": ["stipple", "{assets}/astronaut.png", "-n", "300", "-o", "{tmp}/st.svg"],
    "place": ["place", "--noise", "pink", "-n", "50", "-o", "{tmp}/scene.glb"],
    "mask": ["mask", "16", "-o", "{tmp}/m.npy", "--blur", "box:3"],
    "analyze": ["analyze", "{tmp}/s.npy", "-o", "{tmp}/sheet.png"],
}


def _torch_after(code, heavy=("torch", "finufft")):
    """The ``heavy`` modules loaded after running ``code`` (finufft: only the NUFFT stage, from about
    400 stage modes, N >= 8,000 or so with blue-d2.v3, loads it)."""
    import subprocess
    import sys

    code = [*code, f"print(sorted(set({list(heavy)!r}) & set(sys.modules)))"]
    res = subprocess.run([sys.executable, "-c", "\n".join(code)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]
    return res.stdout.strip().splitlines()[-1]


def test_the_use_path_imports_no_torch():
    for name, call in USE_PATH.items():
        assert _torch_after(["import sys", "import numpy as np", "import e2e_apps", call]) == "[]", name


def test_only_the_nufft_stage_imports_finufft():
    pytest.importorskip("finufft")
    big = ["import sys", "import e2e_apps", "e2e_apps.sample(20000, 'blue-d2.v3')"]
    assert _torch_after(big) == "['finufft']"
    assert _torch_after(["import sys", "import e2e_apps", "e2e_apps.sample(20000, 'blue-d2.v2')"]) == "[]"


def test_the_commands_import_no_torch(tmp_path):
    assets = PACKAGE.parent / "assets"
    for name, argv in COMMANDS.items():
        args = [a.format(tmp=tmp_path, assets=assets) for a in argv]
        code = ["import sys", f"from e2e_apps.cli.{args[0]} import main", f"main({args[1:]!r} + ['-q'])"]
        assert _torch_after(code) == "[]", name


def test_the_core_imports_no_torch_and_stays_small():
    lines = 0
    for f in sorted((PACKAGE / "core").glob("*.py")):
        text = f.read_text()
        lines += len(text.splitlines())
        for node in ast.walk(ast.parse(text)):  # at any level, in any function
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = {a.name for a in node.names} | {node.module or ""} if isinstance(node, ast.ImportFrom) \
                    else {a.name for a in node.names}
                assert not any(n == "torch" or n.startswith("torch.") for n in names), f.name
    assert lines <= 2500, lines  # readable in one sitting


def test_names_is_light():
    """The name table imports the standard library only (commands read it for --help)."""
    tree = ast.parse((PACKAGE / "names.py").read_text())
    top = {a.name.split(".")[0] for n in tree.body if isinstance(n, ast.Import) for a in n.names} | {
        (n.module or "").split(".")[0] for n in tree.body if isinstance(n, ast.ImportFrom)}
    assert top <= {"importlib", "json", "pathlib"}, top


def test_the_first_kernel_load_skips_numbas_blas_probe():
    """``e2e_apps.jit.skip_blas_probe``: applying a filter, error diffusion, a stipple or a
    placement of built-in objects imports no scipy.linalg (nor scipy.ndimage, scipy.spatial or
    trimesh: 0.3-0.6 s), and numba still knows BLAS is there (its np.correlate compiles and is right)."""
    import subprocess
    import sys

    code = ["import sys", "import numpy as np", "import e2e_apps",
            "e2e_apps.sample(64)", "e2e_apps.halftone(np.full((8, 8), 0.5), method='floyd-steinberg')",
            "e2e_apps.stipple(np.random.default_rng(0).random((24, 24)), 60, refine=2)",  # no scipy either
            "e2e_apps.place(40, noise='pink').to_gltf()",  # built-in meshes: no trimesh either
            "print(bool({'scipy.linalg', 'scipy.ndimage', 'scipy.spatial', 'trimesh'} & set(sys.modules)))",
            "import numba, numba.np.arraymath as am", "print(am._HAVE_BLAS)",
            "print(numba.njit(lambda a, b: np.correlate(a, b))(np.arange(5.0), np.ones(3)).tolist())"]
    res = subprocess.run([sys.executable, "-c", "\n".join(code)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.split() == ["False", "True", "[3.0,", "6.0,", "9.0]"], res.stdout


def test_ordered_halftoning_with_a_shipped_mask_imports_no_numba(tmp_path):
    """Reading a mask file and thresholding is numpy: ``e2e-halftone`` on the default mask loads no
    kernel, so it imports no numba (0.2 s of the quick start's 0.45 s)."""
    import subprocess
    import sys

    out = tmp_path / "h.png"
    code = ["import sys", "from e2e_apps.cli.halftone import main",
            f"main([{str(PACKAGE.parent / 'assets' / 'astronaut.png')!r}, '-o', {str(out)!r}, '-q'])",
            "print('numba' in sys.modules)"]
    res = subprocess.run([sys.executable, "-c", "\n".join(code)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.split()[-1] == "False" and out.exists()
