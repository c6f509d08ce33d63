"""``e2e-place``: outputs, overwrite policy, determinism and every bad input (exit 2, nothing written)."""
import hashlib

import numpy as np
import pytest
import trimesh

import clitools
from clitools import assert_clean_failure, validate_glb

from e2e_apps.cli.place import main
from e2e_apps.io.images import read_image, write_image
from glb import read_glb


def run(argv, capsys):
    return clitools.run(main, argv, capsys)


def test_all_outputs_in_one_run(tmp_path, capsys):
    out = {k: tmp_path / f"scene.{k}" for k in ("glb", "csv", "json", "ply")}
    rc, stdout, _ = run(["--noise", "blue", "-n", 300, "--region", 3, 2, "--objects", "flower", "tree:0.5",
                         "-o", out["glb"], "--csv", out["csv"], "--json", out["json"], "--ply", out["ply"],
                         "--preview", tmp_path / "preview.png", "--preview-size", 300, "--seed", 2], capsys)
    assert rc == 0 and "placed 300 instances" in stdout
    assert out["csv"].read_text().splitlines()[0] == "x,y,z,rotation,scale,object"
    assert len(out["csv"].read_text().splitlines()) == 301
    validate_glb(out["glb"])
    doc, _ = read_glb(out["glb"].read_bytes())
    assert len(doc["meshes"]) == 2 and len(doc["nodes"]) == 301  # root + one per instance
    img, _ = read_image(tmp_path / "preview.png")
    assert img.shape[:2] == (200, 300)
    assert len(trimesh.load(out["glb"]).graph.nodes_geometry) == 300


def test_same_seed_same_files(tmp_path, capsys):
    for name in ("a.csv", "b.csv"):
        assert run(["--noise", "white", "-n", 100, "--csv", tmp_path / name, "-q"], capsys)[0] == 0
    assert hashlib.sha256((tmp_path / "a.csv").read_bytes()).digest() == \
        hashlib.sha256((tmp_path / "b.csv").read_bytes()).digest()


def test_existing_output_needs_force(tmp_path, capsys):
    target = tmp_path / "t.csv"
    target.write_text("keep")
    rc, _, err = run(["--noise", "white", "-n", 10, "--csv", target], capsys)
    assert rc == 2 and "--force" in err and target.read_text() == "keep"
    assert run(["--noise", "white", "-n", 10, "--csv", target, "--force", "-q"], capsys)[0] == 0
    assert target.read_text().startswith("x,y")


def test_gpu_instancing_flag(tmp_path, capsys):
    assert run(["--noise", "blue", "-n", 50, "-o", tmp_path / "s.glb", "--gpu-instancing", "-q"], capsys)[0] == 0
    validate_glb(tmp_path / "s.glb")
    doc, _ = read_glb((tmp_path / "s.glb").read_bytes())
    assert "EXT_mesh_gpu_instancing" in doc["extensionsUsed"]


def test_mesh_placement(tmp_path, capsys):
    from e2e_apps.placement.assets import terrain_mesh

    terrain = tmp_path / "terrain.obj"
    terrain_mesh(cells=8).export(terrain)
    assert run(["--noise", "blue", "-n", 80, "--mesh", terrain, "--objects", "tree", "rock:0.5", "--csv",
                tmp_path / "t.csv", "-q"], capsys)[0] == 0
    z = np.loadtxt(tmp_path / "t.csv", delimiter=",", skiprows=1, usecols=2)
    assert len(z) == 80 and z.max() > 0


@pytest.fixture
def bad_inputs(tmp_path):
    files = tmp_path / "in"
    files.mkdir()
    write_image(files / "black.png", np.zeros((16, 16), np.float32))
    write_image(files / "rgb.png", np.full((16, 16, 3), 0.5, np.float32))
    (files / "junk.obj").write_bytes(b"\x00\x01 not a mesh")
    trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 0, -1], [1, 0, -1], [0.5, 1, 0.5]],
                    [[0, 1, 2], [1, 0, 3], [0, 1, 4]], process=False).export(files / "fan.obj")
    return files


@pytest.mark.parametrize("argv", [
    ["--noise", "purple"],
    ["--noise", "blue", "-n", 1000, "--min-distance", 0.5],
    ["--region-mask", "{in}/black.png"],
    ["--mesh", "{in}/junk.obj"],
    ["--mesh", "{in}/fan.obj"],
    ["--objects", "{in}/rgb.png"],
    ["--region", -2, 1],
    ["-n", 0],
    ["--objects", "flower:zero"],
    ["--mesh", "{in}/missing.glb"],
    ["--device", "tpu"],
    ["--min-distance", 0.01],  # pink noise: a minimum distance applies to blue only
])
def test_bad_input_exits_2_and_writes_nothing(argv, bad_inputs, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    argv = [str(a).replace("{in}", str(bad_inputs)) for a in argv]
    rc, _, err = run(argv + ["-o", out / "s.glb", "--csv", out / "s.csv", "--preview", out / "p.png"], capsys)
    assert_clean_failure(rc, err, out, [])


def test_usage_errors(tmp_path, capsys):
    rc, _, err = run(["--noise", "white", "-n", 10], capsys)
    assert_clean_failure(rc, err, tmp_path, [])
    assert "no output" in err
    rc, _, err = run(["--noise", "white", "-n", 10, "-o", tmp_path / "s.gltf"], capsys)
    assert_clean_failure(rc, err, tmp_path, [])
    rc, _, err = run(["--noise", "white", "-n", 10, "--csv", tmp_path / "s.csv", "--json", tmp_path / "s.csv"],
                     capsys)
    assert_clean_failure(rc, err, tmp_path, [])


def test_density_map_and_periodic_square(tmp_path, capsys):
    ramp = np.tile(np.linspace(0, 1, 32, dtype=np.float32), (8, 1))
    write_image(tmp_path / "ramp.png", ramp, bits=16)
    assert run(["--noise", "blue", "-n", 400, "--density", tmp_path / "ramp.png", "--csv", tmp_path / "d.csv",
                "-q"], capsys)[0] == 0
    x = np.loadtxt(tmp_path / "d.csv", delimiter=",", skiprows=1, usecols=0)
    assert (x > 16).sum() > 2 * (x < 16).sum()  # density rises with x: 3/4 of the mass on the right half
    assert run(["--noise", "blue", "-n", 100, "--periodic", "--region", 2, 2, "--json", tmp_path / "p.json",
                "-q"], capsys)[0] == 0
