"""e2e_apps/kernel_signatures.json and the precompile groups (nothing is compiled here)."""
import functools
import importlib

from numba.core.dispatcher import Dispatcher

from e2e_apps import precompile


def test_every_entry_names_a_kernel_and_its_signatures_evaluate():
    entries = precompile.kernels()
    assert entries and len({(k["module"], k["qualname"]) for k in entries}) == len(entries)
    for k in entries:
        kernel = functools.reduce(getattr, k["qualname"].split("."), importlib.import_module(k["module"]))
        assert isinstance(kernel, Dispatcher), k
        assert k["signatures"] == sorted(set(k["signatures"])), k
        for text in k["signatures"]:
            assert isinstance(precompile.signature(text), tuple), (k, text)


def test_the_groups_split_whole_modules():
    entries = precompile.kernels()
    a, b = ({(k["module"], k["qualname"]) for k in precompile.kernels(g)} for g in precompile.GROUPS)
    assert a and b and not a & b and a | b == {(k["module"], k["qualname"]) for k in entries}
    modules_a, modules_b = {m for m, _ in a}, {m for m, _ in b}
    assert not modules_a & modules_b  # numba does not lock its index files: one process per module
    assert {"e2e_apps.core.fastpath", "e2e_apps.core.cells"} <= modules_a  # fastpath's kernels call cells'
    assert set(precompile.GROUP_A) <= {k["module"] for k in entries}


def test_the_install_saved_the_default_tables():
    """The install's precompile step (``_build/backend.py``) saved the palettes' mixer tables and the
    built-in meshes where the commands read them (their names hash the versions read at run time,
    so a build environment with other versions, or without trimesh, would leave them unused)."""
    from pathlib import Path

    import pytest

    if not list((Path(precompile.__file__).parent / "core" / "__pycache__").glob("*.nbi")):
        pytest.skip("installed with E2E_NO_PRECOMPILE=1")
    from e2e_apps.halftoning.dither import _mixer
    from e2e_apps.halftoning.palettes import load_palette
    from e2e_apps.placement import assets

    for linear in (True, False):
        assert _mixer(load_palette("pico8"), linear)[0].tables_file.exists(), linear
    assert all(assets._mesh_file(name).exists() for name in assets.BUILTINS)
