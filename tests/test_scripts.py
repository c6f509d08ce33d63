"""The scripts/ tree (scripts/README.md): production training at the top, benchmarks and figures in
bench/, design studies in studies/. Every script runs (``--help``) from anywhere; a script imports
the package and its own folder only (no ``sys.path`` edits, no cycles); the few definitions two
folders repeat agree; the recipe driver rebuilds a shipped filter bit for bit, records the task
benchmark's evaluation for a task filter, and the mask trainer trains."""
import ast
import inspect
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from clitools import load_script
from e2e_apps.core.files import save_filter
from e2e_apps.names import find_filter, manifest, short_id

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / "scripts"
BENCH, STUDIES = SCRIPTS / "bench", SCRIPTS / "studies"
FOLDERS = (SCRIPTS, BENCH, STUDIES)
MODULES = {"recipes.py", "global_stage.py"}  # imported by their siblings, no command line


def _files():
    return sorted(p for folder in FOLDERS for p in folder.glob("*.py"))


def _imports(path):
    """Top-level names of the modules ``path`` imports (absolute imports only: scripts have no packages)."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}: relative import"
            yield node.module.split(".")[0]


# ----------------------------------------------------------------------------- layout and imports

def test_every_script_is_in_the_readme_and_has_a_unique_name():
    readme = (SCRIPTS / "README.md").read_text()
    names = [p.name for p in _files()]
    assert len(names) == len(set(names)), "a module name must mean one file"
    for name in names + ["recipes.toml"]:
        assert f"`{name}`" in readme, f"scripts/README.md does not list {name}"
    assert all(p.name.startswith("proto_") or p.name in MODULES for p in STUDIES.glob("*.py"))


def test_imports_stay_in_their_folder_without_path_edits():
    local = {p.stem: p.parent for p in _files()}
    for path in _files():
        assert "sys.path" not in path.read_text(), f"{path.relative_to(ROOT)} edits sys.path"
        for name in _imports(path):
            if name in local:
                assert local[name] == path.parent, (f"{path.relative_to(ROOT)} imports {name} from another "
                                                    f"folder ({local[name].relative_to(ROOT)}): run that script")


def test_no_import_cycle():
    local = {p.stem: p for p in _files()}
    graph = {p.stem: {n for n in _imports(p) if n in local} for p in _files()}
    done, stack = set(), []

    def visit(name):
        assert name not in stack, f"import cycle: {' -> '.join(stack + [name])}"
        if name in done:
            return
        stack.append(name)
        for dep in graph[name]:
            visit(dep)
        stack.pop()
        done.add(name)

    for name in graph:
        visit(name)


def test_every_script_runs_from_anywhere(tmp_path):
    """``--help`` of every command (a fresh process each, in an unrelated folder) and ``train.py list``."""
    runs = [[p, "--help"] for p in _files() if p.name not in MODULES] + [[SCRIPTS / "train.py", "list"]]

    def run(argv):
        return subprocess.run([sys.executable, *map(str, argv)], cwd=tmp_path, capture_output=True, text=True,
                              timeout=180)

    with ThreadPoolExecutor(max_workers=max(2, os.cpu_count() or 2)) as pool:
        results = list(pool.map(run, runs))
    for argv, res in zip(runs, results):
        name = f"{argv[0].relative_to(ROOT)} {argv[1]}"
        assert res.returncode == 0, f"{name} failed:\n{res.stderr[-2000:]}"
        assert res.stdout.strip(), name
    assert not list(tmp_path.iterdir()), "a script wrote into the working folder"
    listed = results[-1].stdout
    for name in load_script(SCRIPTS / "recipes.py").load_recipes():
        assert name in listed


def test_definitions_repeated_across_folders_agree():
    """What two folders both need is repeated, not imported across folders: the copies must agree."""
    recipes, zoo = load_script(SCRIPTS / "recipes.py"), load_script(BENCH / "bench_zoo.py")
    for name in ("low_power", "pcf_error"):
        assert inspect.getsource(getattr(recipes, name)) == inspect.getsource(getattr(zoo, name)), name
    halftone, masks = load_script(BENCH / "bench_halftone.py"), load_script(STUDIES / "proto_mask_construction.py")
    assert (masks.IMAGES, masks.HELD_OUT) == (halftone.IMAGES, halftone.HELD_OUT)
    assert inspect.getsource(masks.photo_psnr) == inspect.getsource(halftone.photo_psnr)
    palette, mixing = load_script(BENCH / "bench_palette.py"), load_script(STUDIES / "proto_palette_mixing.py")
    for name in ("IMAGES", "HELD_OUT", "DEV", "PALETTES", "PREFILTER"):
        assert getattr(mixing, name) == getattr(palette, name), name
    for name in ("colour_image", "render"):
        assert inspect.getsource(getattr(mixing, name)) == inspect.getsource(getattr(palette, name)), name


# ----------------------------------------------------------------------------- production training

def test_train_picks_the_newest_shipped_recipe():
    train = load_script(SCRIPTS / "train.py")
    recipes = train.load_recipes()
    assert {r["kind"] for r in recipes.values()} <= {"train", "stage", "task", "mask"}
    for entry in manifest()["filters"]:
        short = short_id(entry["id"])
        assert recipes[train.pick(recipes, short)]["id"] == find_filter(short)["id"], short
        assert train.pick(recipes, entry["id"]) == entry["id"]  # a full id is its own recipe
    with pytest.raises(SystemExit, match="no recipe 'nosuch-d2'"):
        train.pick(recipes, "nosuch-d2")


def test_a_stage_recipe_rebuilds_its_shipped_filter(tmp_path):
    """``blue-d2.v2`` (v1's weights plus the global stage): the same file, bit for bit, and the same
    manifest entry (held-out metrics included)."""
    recipes = load_script(SCRIPTS / "recipes.py")
    filt, entry = recipes.run("blue-d2.v2", recipes.load_recipes()["blue-d2.v2"], dry_run=True)
    assert save_filter(filt, tmp_path / "f.npz") == find_filter("blue-d2.v2")["sha256"]
    shipped = next(e for e in manifest()["filters"] if e["id"] == "blue-d2.v2")
    for key in ("program", "target", "N_train", "dimensions", "training", "evaluation"):
        assert entry[key] == shipped[key], key


def test_register_filter_writes_the_file_and_its_manifest_entry(tmp_path):
    recipes = load_script(SCRIPTS / "recipes.py")
    record = recipes.read_filter(find_filter("blue-d2.v1")["path"])
    path = recipes.register_filter(record, "mine-d2.v1", {"program": "bn(s)"}, folder=tmp_path)
    recipes.register_filter(record, "mine-d2.v1", {"program": "bn(s) again"}, folder=tmp_path)  # replaces
    (entry,) = manifest(tmp_path)["filters"]
    assert path == tmp_path / "mine-d2.v1.npz" and entry["sha256"] == save_filter(record, tmp_path / "same.npz")
    assert entry["program"] == "bn(s) again" and entry["dim"] == 2 and entry["file"] == "mine-d2.v1.npz"


def test_a_task_recipe_records_the_task_benchmarks_evaluation(monkeypatch, tmp_path):
    """The ``task`` recipes train (here: the shipped filter stands in) and record what
    ``bench/bench_task.py --task-filter`` writes (here: the shipped entry's own rows)."""
    recipes = load_script(SCRIPTS / "recipes.py")
    shipped = next(e for e in manifest()["filters"] if e["id"] == "task-envmap-d2.v1")
    ev = shipped["evaluation"]
    held = {"family": "envmap", "spec": ev["held_out_family"], "n": ev["n"], "integrands": ev["integrands"],
            "sets": ev["sets"], "rows": ev["rows"]}
    stage = shipped["training"]["stages"][0]
    report = {"seconds": stage["seconds"], "config": {k: v for k, v in stage.items() if k != "seconds"}}
    calls = []
    monkeypatch.setattr(recipes, "train_stages", lambda fid, stages, device, runs=None: (
        calls.append(fid), (recipes.read_filter(find_filter("task-envmap-d2.v1")["path"]), [report]))[1])
    monkeypatch.setattr(recipes, "task_evaluation", lambda family, path: (calls.append((family, Path(path).name)),
                                                                           held)[1])
    monkeypatch.chdir(tmp_path)  # the recipe moves to the repository root; this puts the folder back
    recipe = recipes.load_recipes()["task-envmap-d2.v1"]
    _, entry = recipes.run("task-envmap-d2.v1", recipe, dry_run=True)
    assert calls == ["task-envmap-d2", ("envmap", "task-envmap-d2-stage0.npz")]
    for key in ("program", "target", "licence", "N_train", "dimensions", "evaluation"):
        assert entry[key] == shipped[key], key
    assert {k: entry["training"][k] for k in ("seconds", "steps", "stages", "script", "recipe")} == \
        {k: shipped["training"][k] for k in ("seconds", "steps", "stages", "script", "recipe")}


def test_the_task_benchmark_evaluates_one_filter_file(tmp_path):
    out = tmp_path / "evaluation.json"
    path = find_filter("task-envmap-d2")["path"]
    res = subprocess.run([sys.executable, str(BENCH / "bench_task.py"), "--task-filter", "envmap", str(path),
                          "--json", str(out), "--integrands", "4", "--sets", "2"], cwd=tmp_path,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    data = json.loads(out.read_text())
    shipped = next(e for e in manifest()["filters"] if e["id"] == "task-envmap-d2.v1")["evaluation"]
    assert (data["family"], data["spec"], data["n"]) == ("envmap", shipped["held_out_family"], shipped["n"])
    assert set(data["rows"]) == set(shipped["rows"]) == {"white", "jittered", "sobol", "blue-d2", "task-trained"}
    assert "task-trained vs blue-d2" in res.stdout
    res = subprocess.run([sys.executable, str(BENCH / "bench_task.py"), "--json", str(out)], cwd=tmp_path,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "--json goes with --task-filter" in res.stderr


def test_the_mask_trainer_trains_a_few_steps(tmp_path):
    from e2e_apps.core.files import read_filter
    from e2e_apps.halftoning.learned import make_learned

    mask_training = load_script(SCRIPTS / "mask_training.py")
    cfg = mask_training.MaskConfig(tile=16, batch=2, steps=2, iterations=2)
    filt, report = mask_training.train(cfg, progress=False)
    assert report["seconds"] >= 0 and report["final_batch_psnr_db"] > 0
    save_filter(filt, tmp_path / "m.npz", settings=cfg.settings())
    record = read_filter(tmp_path / "m.npz")
    assert record.settings["passes"] == cfg.passes and record.settings["bands"] == list(cfg.bands)
    mask = make_learned(record, (32, 32), seed=1)
    assert sorted(mask.ravel().tolist()) == [(k + 0.5) / 1024 for k in range(1024)]  # exact uniform levels
    ev = mask_training.evaluate(record, sizes=(16,), seeds=(1000,))
    assert set(ev["16"]) >= {"learned", "void-and-cluster", "randomised-bayer", "learned_minus_vac_db"}
