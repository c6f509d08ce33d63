"""Coloured-noise placement: regions, boundaries, masks, densities, minimum distance, meshes, exports."""
import io
import json
import math

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from clitools import validate_glb
from e2e_apps import analysis
from e2e_apps.errors import InputError
from e2e_apps.io.images import read_image, write_image
from e2e_apps.placement import ObjectType, assets, available_noises, gltf, place
from glb import accessor_array, read_glb
from e2e_apps.placement.points import packing_distance, rectangle_points
from e2e_apps.placement.terrain import Heightfield


def border_ratio(xy, region, strip=0.05):
    """Density in the border strip (``strip`` of each side) over the interior's."""
    w, h = region
    edge = (xy[:, 0] < strip * w) | (xy[:, 0] > (1 - strip) * w) | (xy[:, 1] < strip * h) | (xy[:, 1] > (1 - strip) * h)
    interior_area = (1 - 2 * strip) ** 2 * w * h
    return (edge.sum() / (w * h - interior_area)) / ((~edge).sum() / interior_area)


def test_same_seed_same_output_and_seeds_differ():
    a = place(300, "blue", region=(2, 1), objects=["flower", "rock:0.5"], seed=3)
    b = place(300, "blue", region=(2, 1), objects=["flower", "rock:0.5"], seed=3)
    c = place(300, "blue", region=(2, 1), objects=["flower", "rock:0.5"], seed=4)
    for name in ("positions", "rotations", "scales", "object_ids"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert not np.allclose(a.positions, c.positions)


@pytest.mark.parametrize("region", [(1, 1), (3, 1), (1, 7.5)])
def test_exactly_n_points_strictly_inside_the_rectangle(region):
    xy = rectangle_points(777, "white", region, seed=1)
    assert xy.shape == (777, 2)
    assert np.all(xy > 0) and np.all(xy < np.asarray(region))
    assert len(np.unique(xy, axis=0)) == 777  # no point counted twice from two tile copies


@pytest.mark.parametrize("noise", ["white", "blue"])
def test_no_density_drop_or_pile_up_at_the_border(noise):
    region = (2.0, 1.0)
    xy = np.concatenate([place(2000, noise, region=region, seed=s).positions[:, :2] for s in range(4)])
    assert abs(border_ratio(xy, region) - 1) < 0.1


def test_blue_spacing_near_the_edges_matches_the_interior():
    # nearest-neighbour distances near the edge match the interior's: no crowding, no gaps
    p = place(3000, "blue", region=(1, 1), seed=0).positions[:, :2]
    d = cKDTree(p).query(p, k=2)[0][:, 1]
    edge = np.any((p < 0.05) | (p > 0.95), axis=1)
    assert abs(np.median(d[edge]) / np.median(d[~edge]) - 1) < 0.05
    assert d.min() > 0.6 * packing_distance(3000, 1.0)


def test_periodic_unit_square_spectra():
    n = 1024
    blue = np.stack([place(n, "blue", periodic=True, seed=s).positions[:, :2] for s in range(4)])
    white = np.stack([place(n, "white", periodic=True, seed=s).positions[:, :2] for s in range(4)])
    f, pb = analysis.radial_spectrum(blue)
    _, pw = analysis.radial_spectrum(white)
    low = f <= 0.5 * math.sqrt(n)
    assert pb[low].mean() < 0.15
    assert abs(pw.mean() - 1) < 0.15


@pytest.mark.parametrize("colour", ["pink", "green", "red", "violet"])
def test_colour_filters_keep_their_character(colour):
    assert colour in available_noises()  # its filter ships in filters/
    n = 1024
    pts = np.stack([place(n, colour, periodic=True, seed=s).positions[:, :2] for s in range(4)])
    f, p = analysis.radial_spectrum(pts)
    low, mid = p[f <= 6].mean(), p[(f > 0.45 * math.sqrt(n)) & (f < 0.75 * math.sqrt(n))]
    if colour in ("pink", "red"):
        assert low > 1.8  # excess power at low frequencies
    elif colour == "green":
        assert mid.max() > 1.8 and low < 1.0
    else:  # violet: power at the highest frequencies, little at low ones
        assert low < 0.7


def test_mask_keeps_points_inside_and_exact_count(tmp_path):
    yy, xx = np.mgrid[0:60, 0:90]
    mask = (((xx - 45) ** 2 + (yy - 30) ** 2) < 25 ** 2).astype(np.float32)
    path = tmp_path / "mask.png"
    write_image(path, mask)
    p = place(400, "blue", region_mask=path, seed=0)
    assert len(p) == 400 and p.bounds == (0.0, 0.0, 90.0, 60.0)
    col, row = p.positions[:, 0] - 0.5, 60 - p.positions[:, 1] - 0.5  # pixel centres; row 0 is at y = H
    r = np.hypot(col - 45, row - 30)
    assert r.max() < 25 + 0.75 and r.max() > 23  # inside the disc (to a pixel), and reaching its edge
    with pytest.raises(InputError, match="empty"):
        place(10, "blue", region_mask=np.zeros((8, 8)))


@pytest.mark.parametrize("noise", ["blue", "white"])  # adaptive filter, thinning
def test_density_follows_the_map(noise):
    ramp = np.tile(np.linspace(0, 1, 64), (16, 1))  # density proportional to x
    p = place(4000, noise, density=ramp, region=(1, 1), seed=0)
    counts = np.histogram(p.positions[:, 0], bins=8, range=(0, 1))[0]
    expected = 4000 * (2 * np.arange(8) + 1) / 64
    assert np.all(np.abs(counts - expected) < 4 * np.sqrt(expected) + 10)


def test_min_distance_is_met_and_impossible_requests_are_refused():
    n, region = 800, (2.0, 1.0)
    d = 0.85 * packing_distance(n, 2.0)
    p = place(n, "blue", region=region, min_distance=d, seed=0).positions[:, :2]
    assert cKDTree(p).query(p, k=2)[0][:, 1].min() >= d * (1 - 1e-9)
    assert np.all(p > 0) and np.all(p < region)
    with pytest.raises(InputError, match="impossible"):
        place(n, "blue", region=region, min_distance=1.05 * packing_distance(n, 2.0))
    with pytest.raises(InputError, match="blue"):
        place(n, "white", region=region, min_distance=0.01)


def test_objects_mix_by_weight_and_transforms_stay_in_their_ranges():
    p = place(3000, "white", objects={"flower": 3, "tree": 1}, scale=(0.5, 2.0), rotation=(10, 20), footprint=0.1,
              seed=0)
    frac = (p.object_ids == 0).mean()
    assert abs(frac - 0.75) < 4 * math.sqrt(0.75 * 0.25 / 3000)
    assert p.scales.min() >= 0.05 and p.scales.max() <= 0.2
    assert np.degrees(p.rotations).min() >= 10 and np.degrees(p.rotations).max() <= 20
    assert set(p.names) == {"flower", "tree"}


def test_bad_arguments_raise_clear_errors(tmp_path):
    rgb = tmp_path / "rgb.png"
    write_image(rgb, np.full((8, 8, 3), 0.5, np.float32))
    cases = [dict(noise="purple"), dict(region=(-1, 1)), dict(region=(1, 0)), dict(objects=[str(rgb)]),
             dict(objects=["unicorn"]), dict(objects={"flower": 0}), dict(scale=(0, 1)), dict(rotation=(5, 1)),
             dict(periodic=True, region=(2, 1)), dict(seed=-1)]
    for kwargs in cases:
        with pytest.raises(InputError):
            place(10, **{"noise": "white", **kwargs})
    with pytest.raises(InputError, match="alpha"):
        place(10, "white", objects=[str(rgb)])


def plane_mesh(a=0.3, b=-0.2, c=1.0, cells=6):
    """A tilted plane h = a x + b y + c over [0, 4] x [0, 2] in plane coordinates (y-up mesh)."""
    u, v = np.meshgrid(np.linspace(0, 4, cells + 1), np.linspace(0, 2, cells + 1))
    verts = np.stack([u, a * u + b * v + c, -v], -1).reshape(-1, 3)
    idx = np.arange((cells + 1) ** 2).reshape(cells + 1, cells + 1)
    q = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    faces = np.concatenate([np.stack([q[0], q[1], q[3]], -1).reshape(-1, 3),
                            np.stack([q[0], q[3], q[2]], -1).reshape(-1, 3)])
    return trimesh.Trimesh(verts, faces, process=False)


def test_heightfield_lift_puts_objects_on_the_surface():
    p = place(500, "blue", mesh=plane_mesh(), objects=["tree"], seed=0)
    x, y, z = p.positions.T
    assert p.bounds == pytest.approx((0, 0, 4, 2))
    assert np.all((x >= 0) & (x <= 4) & (y >= 0) & (y <= 2))
    assert np.allclose(z, 0.3 * x - 0.2 * y + 1.0, atol=1e-9)


def test_terrain_footprint_acts_as_a_mask():
    # keep only the triangles over x < 2: the right half of the bounding rectangle is empty
    m = plane_mesh()
    keep = m.triangles_center[:, 0] < 2
    half = trimesh.Trimesh(m.vertices, m.faces[keep], process=False)
    half = trimesh.util.concatenate([half, trimesh.Trimesh([[4, 1, -2], [4, 1, -1.9], [3.9, 1, -2]], [[0, 2, 1]])])
    p = place(300, "white", mesh=half, seed=0)
    inside = p.positions[:, 0] <= 2 + 1e-9
    corner = (p.positions[:, 0] >= 3.9) & (p.positions[:, 1] >= 1.9)
    assert np.all(inside | corner)


def test_bad_meshes_are_refused(tmp_path):
    tri3 = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 0, -1], [1, 0, -1], [0.5, 1, 0.5]],
                           [[0, 1, 2], [1, 0, 3], [0, 1, 4]], process=False)  # edge 0-1 in three faces
    with pytest.raises(InputError, match="non-manifold"):
        Heightfield(tri3)
    with pytest.raises(InputError, match="heightfield"):
        Heightfield(trimesh.creation.icosphere())
    junk = tmp_path / "junk.obj"
    junk.write_bytes(b"\x00\xff not a mesh \x00")
    with pytest.raises(InputError):
        place(10, "white", mesh=junk)
    with pytest.raises(InputError, match="no such file"):
        place(10, "white", mesh=tmp_path / "missing.glb")


def test_glb_nodes_instance_one_mesh_per_type():
    p = place(120, "blue", region=(3, 2), objects=["tree", "rock"], seed=0)
    data = p.to_gltf()
    validate_glb(data)
    doc, _ = read_glb(data)
    assert [m["name"] for m in doc["meshes"]] == ["tree", "rock"]
    scene = trimesh.load(io.BytesIO(data), file_type="glb")
    nodes = scene.graph.nodes_geometry
    assert len(nodes) == 120 and len(scene.geometry) == 2
    for i in (0, 57, 119):
        matrix, geom = scene.graph[f"{p.names[i]}.{i}"]
        assert geom == p.names[i]
        x, y, z = p.positions[i]
        assert np.allclose(matrix[:3, 3], [x, z, -y], atol=1e-5)
        rot = trimesh.transformations.rotation_matrix(p.rotations[i], [0, 1, 0])[:3, :3] * p.scales[i]
        assert np.allclose(matrix[:3, :3], rot, atol=1e-5)


def test_glb_gpu_instancing_accessors_hold_every_instance():
    p = place(200, "white", region=(2, 2), objects=["flower", "tree"], seed=1)
    data = p.to_gltf(gpu_instancing=True)
    validate_glb(data)
    doc, binary = read_glb(data)
    assert doc["extensionsRequired"] == ["EXT_mesh_gpu_instancing"]
    nodes = [n for n in doc["nodes"] if "extensions" in n]
    assert len(nodes) == 2
    t_all, _, _ = gltf.instance_transforms(p.positions, p.rotations, p.scales)
    for node in nodes:
        k = [o.name for o in p.objects].index(node["name"])
        attrs = node["extensions"]["EXT_mesh_gpu_instancing"]["attributes"]
        t = accessor_array(doc, binary, attrs["TRANSLATION"])
        s = accessor_array(doc, binary, attrs["SCALE"])
        assert np.array_equal(t, t_all[p.object_ids == k])
        assert np.allclose(s[:, 0], p.scales[p.object_ids == k], rtol=1e-6)
    mesh = doc["meshes"][0]["primitives"][0]
    pos = accessor_array(doc, binary, mesh["attributes"]["POSITION"])
    assert pos[:, 1].min() >= -1e-6 and np.ptp(pos[:, 0]) == pytest.approx(1.0, abs=1e-6)  # asset frame


def test_csv_json_ply_hold_the_same_transforms(tmp_path):
    p = place(50, "blue", region=(2, 1), objects=["flower", "rock"], seed=0)
    p.to_csv(tmp_path / "t.csv")
    text = (tmp_path / "t.csv").read_text().splitlines()
    assert text[0] == "x,y,z,rotation,scale,object" and len(text) == 51
    table = np.array([[float(v) for v in line.split(",")[:5]] for line in text[1:]])
    assert np.allclose(table[:, :3], p.positions) and np.allclose(table[:, 3], np.degrees(p.rotations))
    records = json.loads(p.to_json())["instances"]
    assert [r["object"] for r in records] == p.names.tolist()
    assert np.allclose([r["scale"] for r in records], p.scales)
    data = p.to_ply()
    head, body = data.split(b"end_header\n")
    assert b"element vertex 50" in head and b"comment object 1 rock" in head
    rec = np.frombuffer(body, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rotation", "<f4"),
                                     ("scale", "<f4"), ("object", "u1")])
    assert np.allclose(rec["x"], p.positions[:, 0], atol=1e-6) and np.array_equal(rec["object"], p.object_ids)
    with pytest.raises(InputError):
        p.to_csv(tmp_path / "t.txt")


def test_render_composites_sprites_with_alpha_over_the_background():
    red = np.zeros((32, 32, 4), np.float32)
    red[..., 0], red[8:24, 8:24, 3] = 1.0, 1.0  # an opaque red square in a transparent border
    obj = ObjectType("square", sprite=red)
    p = place(1, "white", region=(1, 1), objects=[obj], footprint=0.5, scale=(1, 1), rotation=(0, 0), seed=0)
    p.positions[0, :2] = 0.5
    img = p.render(size=64, background=(0.0, 0.0, 1.0))
    assert img.shape == (64, 64, 3)
    assert np.allclose(img[32, 32], [1, 0, 0], atol=1e-3)  # sprite centre: opaque red
    assert np.allclose(img[32, 20], [0, 0, 1], atol=1e-3)  # transparent border: background
    assert np.allclose(img[2, 2], [0, 0, 1])


def test_generated_assets(tmp_path):
    paths = assets.write_assets(tmp_path)
    names = sorted(p.name for p in paths)
    assert names == ["flower.glb", "flower.png", "rock.glb", "rock.png", "terrain.obj", "tree.glb", "tree.png"]
    sprite, info = read_image(tmp_path / "flower.png")
    assert info.alpha is not None and 0.2 < sprite[..., 3].mean() < 0.8 and sprite[0, 0, 3] == 0
    for name in ("flower", "tree", "rock"):
        validate_glb(tmp_path / f"{name}.glb")
        mesh = trimesh.load(tmp_path / f"{name}.glb", force="mesh")
        lo, hi = mesh.bounds
        assert max(hi[0] - lo[0], hi[2] - lo[2]) == pytest.approx(1.0, abs=1e-6)
    p = place(200, "blue", mesh=tmp_path / "terrain.obj", seed=0)
    assert p.bounds == pytest.approx((0, 0, 20, 20)) and 0 <= p.positions[:, 2].min()


def test_mesh_and_sprite_files_as_objects(tmp_path):
    box = trimesh.creation.box(extents=[4, 2, 3])
    box.visual.face_colors = [200, 10, 10, 255]
    box.export(tmp_path / "crate.ply")
    sprite = np.zeros((16, 16, 4), np.float32)
    sprite[4:12, 4:12] = 1
    write_image(tmp_path / "dot.png", sprite)
    p = place(60, "white", objects=[f"{tmp_path / 'crate.ply'}:2", str(tmp_path / "dot.png")], seed=0)
    crate, dot = p.objects
    assert (crate.name, crate.weight, dot.mesh) == ("crate", 2.0, None)
    lo, hi = crate.mesh.bounds  # normalised: footprint diameter 1, base on the ground
    assert np.allclose([hi[0] - lo[0], hi[2] - lo[2], lo[1]], [1.0, 0.75, 0.0])
    data = p.to_gltf()
    validate_glb(data)
    doc, binary = read_glb(data)
    assert [m["name"] for m in doc["meshes"]] == ["crate", "dot"]
    assert len(doc["nodes"]) == 61 and all("mesh" in n for n in doc["nodes"][1:])  # no empty nodes
    scene = trimesh.load(io.BytesIO(data), file_type="glb")  # a mixed scene: every instance loads
    assert len(scene.graph.nodes_geometry) == 60 and set(scene.geometry) == {"crate", "dot"}


def test_a_sprite_is_a_flat_textured_quad_in_gltf():
    """Sprite-only types are textured, alpha-blended quads lying just above the ground, the
    longer side spanning the footprint, the sprite embedded as an sRGB PNG and rows in the
    preview's orientation (row 0 at the far edge, -z in glTF)."""
    arrow = np.zeros((20, 40, 4), np.float32)  # 40 wide, 20 tall; an opaque top half
    arrow[:10, :, :3], arrow[:10, :, 3] = 0.5, 1.0
    p = place(30, "blue", region=(2, 1), objects=[ObjectType("arrow", sprite=arrow)], seed=0)
    data = p.to_gltf()
    report = validate_glb(data)
    doc, binary = read_glb(data)
    assert report is None or not any(m["code"] == "NODE_EMPTY" for m in report["messages"])
    (prim,) = doc["meshes"][0]["primitives"]
    material = doc["materials"][prim["material"]]
    assert material["alphaMode"] == "BLEND" and material["doubleSided"]
    image = doc["images"][doc["textures"][material["pbrMetallicRoughness"]["baseColorTexture"]["index"]]["source"]]
    view = doc["bufferViews"][image["bufferView"]]
    from PIL import Image

    png = np.asarray(Image.open(io.BytesIO(binary[view["byteOffset"]:view["byteOffset"] + view["byteLength"]])))
    assert png.shape == (20, 40, 4) and (png[:10, :, 3] == 255).all() and (png[10:, :, 3] == 0).all()
    assert abs(int(png[0, 0, 0]) - 188) <= 1  # linear 0.5 stored as sRGB 188
    pos = accessor_array(doc, binary, prim["attributes"]["POSITION"])
    uv = accessor_array(doc, binary, prim["attributes"]["TEXCOORD_0"])
    assert np.allclose(np.ptp(pos, 0), [1.0, 0.0, 0.5]) and np.allclose(pos[:, 1], gltf.SPRITE_LIFT)
    assert np.allclose(uv[:, 1], (pos[:, 2] + 0.25) / 0.5)  # v = 0 (image row 0) at -z, the far edge
    scene = trimesh.load(io.BytesIO(data), file_type="glb")
    assert len(scene.graph.nodes_geometry) == 30


def test_blue_noise_with_a_density_map_stays_blue_where_the_density_is_low():
    ramp = np.tile(np.linspace(0.1, 1, 64), (32, 1))  # density 0.1 .. 1 along x, region 2 x 1
    n = 2000
    p = place(n, "blue", density=ramp, region=(2, 1), seed=0).positions[:, :2]
    rho = 0.1 + 0.9 * p[:, 0] / 2  # the density at each point, relative to its maximum
    local = np.sqrt(2 * 0.55 / (n * rho))  # local mean spacing (mean density 0.55)
    nn = cKDTree(p).query(p, k=2)[0][:, 1] / local
    sparse = p[:, 0] < 0.6  # where the density is below a third of its maximum
    assert np.percentile(nn[sparse], 1) > 0.5  # no clumps: thinning would give pairs far closer
    counts = np.histogram(p[:, 0], bins=4, range=(0, 2))[0]
    expected = n * np.array([0.2125, 0.4375, 0.6625, 0.8875]) / 2.2  # mean density per quarter
    assert np.all(np.abs(counts - expected) < 0.08 * expected)


def test_preview_rotation_is_counter_clockwise_seen_from_above():
    arrow = np.zeros((20, 40, 4), np.float32)  # a non-square sprite: a bar with a red tip at +x
    arrow[8:12, :, 1:3], arrow[8:12, :, 3] = 1.0, 1.0
    arrow[8:12, 32:, :3] = [1.0, 0.0, 0.0]
    p = place(1, "white", objects=[ObjectType("arrow", sprite=arrow)], footprint=0.8, scale=(1, 1), rotation=(90, 90))
    p.positions[0, :2] = 0.5
    img = p.render(size=80, background=(0.0, 0.0, 0.0))
    red = (img[..., 0] > 0.5) & (img[..., 1] < 0.2)
    rows, cols = np.nonzero(red)
    assert rows.max() < 40 and abs(cols.mean() - 40) < 3  # the tip points up the page (+y)


def test_builtin_meshes_read_back_as_made(tmp_path, monkeypatch):
    monkeypatch.setattr(assets, "TABLES_DIR", tmp_path)
    assert assets.save_builtin_meshes() == len(assets.BUILTINS)
    for name in assets.BUILTINS:
        read, made = assets.builtin_mesh(name), assets.builtin_mesh(name, read=False)
        for k in ("vertices", "faces", "vertex_normals", "vertex_colors"):
            assert np.array_equal(getattr(read, k), getattr(made, k)), (name, k)
        tm = read.to_trimesh()
        assert np.array_equal(tm.vertices, read.vertices) and np.array_equal(tm.faces, read.faces)
        assert np.allclose(tm.vertex_normals, read.vertex_normals)
        lo, hi = tm.bounds  # the asset frame: footprint diameter 1, centred, base at y = 0 (rock sunk)
        assert np.isclose(max(hi[0] - lo[0], hi[2] - lo[2]), 1.0) and lo[1] <= 1e-9
    (tmp_path / assets._mesh_file("tree").name).write_bytes(b"not a zip")  # unreadable: made again
    assert np.array_equal(assets.builtin_mesh("tree").faces, assets.builtin_mesh("tree", read=False).faces)
