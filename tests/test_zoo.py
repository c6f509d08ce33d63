"""The pattern zoo: colour-of-noise targets, the shipped zoo filters and the errors for what it lacks."""
import json

import numpy as np
import pytest
from scipy.optimize import minimize

import e2e_apps
from e2e_apps import analysis
from e2e_apps.training import losses
from e2e_apps.core.files import load_filter
from e2e_apps.names import manifest
from e2e_apps.core.points import initial_points
from e2e_apps.training.program import prefixes, projections
from e2e_apps.errors import InputError

SPECTRA = losses.spectra_dir()  # shipped in the package: these tests always run
POINTSETS = losses.targets_dir() / "pointsets"  # ../shared/targets only: not in a user's clone
needs_pointsets = pytest.mark.skipif(not POINTSETS.is_dir(),
                                     reason="reference point sets (../shared/targets) not present")
ZOO = {"pink-d2": 2, "green-d2": 2, "red-d2": 2, "violet-d2": 2, "blue-proj-d3": 3, "blue-proj-d4": 4,
       "blue-proj-d5": 5, "blue-prog-d2": 2, "pcf-bnot-d2": 2}


def low_power(x):
    """Mean radial power over f = 1 .. 0.5 sqrt(n) of ``(R, n, 2)`` sets (white noise: 1)."""
    return analysis.radial_spectrum(x, int(0.5 * np.sqrt(x.shape[1])))[1].mean()


def sets(filter_id, n=1024, count=4, seed=500):
    return np.stack([e2e_apps.sample(n, filter_id, seed=seed + i) for i in range(count)])


# ----------------------------------------------------------------------------- targets

@pytest.mark.parametrize("colour", losses.COLOURS)
def test_colour_targets_depend_on_normalised_frequency_only(colour):
    t = losses.resolve_target(colour)
    assert np.allclose(t.values(256, 2, 32), t.values(1024, 2, 64)[1::2])  # f at N=256 is 2f at N=1024
    assert np.allclose(t.values(1024, 2, 128)[-20:], 1.0, atol=1e-9)  # white at high frequency


def test_colour_shapes():
    nu = np.linspace(0.01, 2.0, 400)
    pink, red, green, violet = (losses.ANALYTIC[c](nu) for c in ("pink", "red", "green", "violet"))
    low = nu < 0.3
    assert np.all(pink[low] > 1.5) and np.all(np.diff(pink) <= 1e-12)  # excess low power, decreasing
    assert np.all(red[low] > pink[low]) and red[0] > 2.5 * pink[0] - 1.5
    assert abs(nu[np.argmax(green)] - losses.GREEN["mu"]) < 0.01 and green.max() > 3 and green[0] < 0.7
    assert np.all(violet <= 1) and np.allclose(violet[nu < 1], nu[nu < 1] ** 2)


@pytest.mark.parametrize("colour", ["pink", "green"])
def test_colour_constants_are_the_l1_fit_to_the_reference_table(colour):
    table = np.loadtxt(SPECTRA / f"{colour}-powspec-radialmean-d2-n1024.txt")[1:48]
    nu, P = table[:, 0] / 32.0, table[:, 1]
    curve, start = losses.ANALYTIC[colour], np.array(list((losses.PINK if colour == "pink" else losses.GREEN).values()))
    l1 = lambda q: np.abs(curve(nu, *q) - P).sum()
    best = minimize(l1, start, method="Nelder-Mead", options=dict(maxiter=4000, xatol=1e-6, fatol=1e-9)).fun
    assert l1(start) <= 1.02 * best  # the shipped constants are (within 2 %) the optimum
    assert l1(start) < 0.25 * np.abs(1.0 - P).sum()  # and far closer to the table than white noise


def test_reference_tables_resolve_by_name():
    t = losses.resolve_target("pink-ref", 2, 1024)
    table = np.loadtxt(SPECTRA / "pink-powspec-radialmean-d2-n1024.txt")
    assert np.allclose(t.values(1024, 2, 63), table[1:64, 1])


def test_reference_table_missing_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("E2E_TARGETS", str(tmp_path))
    with pytest.raises(InputError, match="green-powspec-radialmean-d2"):
        losses.resolve_target("green-ref")


@pytest.mark.parametrize("spec", ["orange", "orange-ref", "pink-d2"])
def test_unknown_colour_target_lists_the_colours(spec):
    with pytest.raises(InputError, match="pink, red, green, violet"):
        losses.resolve_target(spec)


# ----------------------------------------------------------------------------- what the zoo cannot serve

@pytest.mark.parametrize("name, expected", [
    ("orange-d2", r"no 'orange' pattern is shipped; in 2D there are .*pink.*violet"),
    ("blue-proj-d7", r"'blue-proj' is shipped for D = 3, 4, 5, not 7"),
    ("pink-d3", r"'pink' is shipped for D = 2, not 3"),
    ("purple-d12", r"no filter is shipped for D = 12 \(shipped dimensions: 2, 3, 4, 5\)"),
    ("pink", r"give the dimension, e.g. pink-d2"),
])
def test_requests_the_zoo_cannot_serve(name, expected):
    with pytest.raises(InputError, match=expected) as err:
        e2e_apps.sample(16, name)
    assert "known filters: " in str(err.value) and "green-d2" in str(err.value)


def test_mask_filters_are_not_point_samplers():
    with pytest.raises(InputError, match="dither-mask filter"):
        e2e_apps.sample(16, "bluemask-d3")


# ----------------------------------------------------------------------------- shipped filters

@pytest.mark.parametrize("filter_id, dim", ZOO.items())
def test_zoo_filters_are_shipped_with_their_record(filter_id, dim):
    entry = next(e for e in manifest()["filters"] if e["id"] == f"{filter_id}.v1")
    assert entry["dim"] == dim and entry["program"] and entry["training"]["seconds"] > 0
    assert entry["training"]["script"] == "scripts/train.py" and entry["training"]["recipe"] == f"{filter_id}.v1"
    assert entry["evaluation"]["seeds"].startswith("10000")
    json.dumps(entry, allow_nan=False)  # the record is plain JSON (no NaN metrics)
    x = e2e_apps.sample(300, filter_id, seed=3)
    assert x.shape == (300, dim) and np.all((x >= 0) & (x < 1))
    assert np.array_equal(x, e2e_apps.sample(300, filter_id, seed=3))


def test_pink_and_red_cluster_green_peaks_violet_is_quiet():
    white = analysis.radial_spectrum(np.random.default_rng(0).random((4, 1024, 2)), 47)[1]
    band = lambda P, lo, hi: P[max(1, int(np.ceil(lo * 32))) - 1:int(hi * 32)].mean()  # mean over lo <= f/32 <= hi
    spectra = {c: analysis.radial_spectrum(sets(f"{c}-d2"), 47)[1] for c in losses.COLOURS}
    pink, red, green, violet = (spectra[c] for c in ("pink", "red", "green", "violet"))
    assert band(pink, 0.1, 0.5) > 1.5 * band(white, 0.1, 0.5)
    assert band(red, 0.1, 0.3) > band(pink, 0.1, 0.3)
    assert band(green, 0.56, 0.69) > 1.8 and band(green, 0.56, 0.69) > 1.5 * band(green, 0.8, 1.4)
    assert band(violet, 0.03, 0.5) < 0.3 * band(white, 0.03, 0.5)


@pytest.mark.parametrize("dim", [3, 4, 5])
def test_projective_filters_are_blue_in_every_2d_projection(dim):
    x = sets(f"blue-proj-d{dim}", count=2)
    power = [low_power(p) for p in projections(x, 2)]
    assert len(power) == dim * (dim - 1) // 2 and max(power) < 0.6  # white noise: 1
    assert analysis.relative_radius(x)[0] > 2 * analysis.relative_radius(np.random.default_rng(1).random(x.shape))[0]


def test_progressive_prefixes_are_blue():
    x = sets("blue-prog-d2", count=4)
    assert all(low_power(p) < 0.4 for p in prefixes(x, (0.25, 0.5, 1.0)))
    shuffled = np.stack([a[np.random.default_rng(i).permutation(len(a))] for i, a in enumerate(x)])
    assert low_power(prefixes(shuffled, (0.25,))[0]) > 0.6  # a random quarter is not: the order matters


def test_pcf_filter_has_a_hard_core_and_a_first_ring():
    r, g = analysis.pcf(sets("pcf-bnot-d2", count=4))
    assert g[r < 0.4].max() < 0.1 and 0.9 < r[np.argmax(g)] < 1.3 and g.max() > 1.2


@needs_pointsets
def test_pcf_filter_matches_the_bnot_pcf():
    target = losses.resolve_pcf_target("bnot", 2)
    error = lambda x: np.sqrt(np.mean((analysis.pcf(x)[1] - target) ** 2))
    assert error(sets("pcf-bnot-d2", count=4)) < 0.1 < 0.5 < error(np.random.default_rng(2).random((4, 1024, 2)))


# ----------------------------------------------------------------------------- clustered / dipped initialisations

@pytest.mark.parametrize("method", ["thomas:2.1:0.4", "thomas:6:0.55", "strata:12:0.4"])
def test_parametrised_inits_are_exact_in_domain_and_deterministic(method):
    x = initial_points(1000, 2, method, seed=7, batch=3)
    assert x.shape == (3, 1000, 2) and x.dtype == np.float64 and np.all((x >= 0) & (x < 1))
    assert np.array_equal(x, initial_points(1000, 2, method, seed=7, batch=3))
    assert not np.array_equal(x, initial_points(1000, 2, method, seed=8, batch=3))
    assert initial_points(37, 3, method, seed=1).shape == (37, 3)


def test_thomas_init_has_the_low_frequency_excess_of_its_model():
    white = analysis.radial_spectrum(initial_points(1024, 2, "random", seed=3, batch=32), 8)[1]
    for mu, sigma in ((2.1, 0.4), (6.0, 0.55)):
        P = analysis.radial_spectrum(initial_points(1024, 2, f"thomas:{mu}:{sigma}", seed=3, batch=32), 8)[1]
        model = 1 + mu * np.exp(-(2 * np.pi * sigma * np.arange(1, 9) / 32) ** 2)
        assert P[:4].mean() > 1 + 0.7 * mu > 1.4 * white[:4].mean()  # clusters at the largest scales
        assert abs(P.mean() / model.mean() - 1) < 0.2  # 32 sets: the shell means scatter by ~10 %


def test_strata_init_has_a_low_frequency_dip_and_is_white_above():
    P = analysis.radial_spectrum(initial_points(1024, 2, "strata:12:0.4", seed=3, batch=32), 40)[1]
    assert P[:2].mean() < 0.8 and abs(P[19:].mean() - 1) < 0.1  # dip near 1 - alpha at f <= 2; white at f >= 20


def test_trained_colour_filters_use_their_initialisation():
    assert load_filter("pink-d2").init.startswith("thomas:") and load_filter("red-d2").init.startswith("thomas:")
    assert load_filter("green-d2").init.startswith("strata:")


@pytest.mark.parametrize("method, expected", [
    ("thomas", "thomas:MU:SIGMA"), ("thomas:2", "thomas:MU:SIGMA"), ("thomas:a:0.4", "strata:K:ALPHA"),
    ("thomas:0.5:0.4", "MU >= 1"), ("thomas:2:0", "SIGMA > 0"), ("thomas:2:nan", "thomas:MU:SIGMA"),
    ("strata:1:0.4", "K >= 2"), ("strata:12.5:0.4", "integer"), ("strata:12:1.5", "ALPHA <= 1"),
    ("cluster:2:0.4", "random, jitter"), (3, "must be a string"),
])
def test_bad_init_names_are_clear_errors(method, expected):
    with pytest.raises(InputError, match=expected):
        initial_points(64, 2, method)


def test_training_config_accepts_parametrised_inits():
    from e2e_apps.training.train import TrainConfig

    TrainConfig(init="thomas:2.1:0.4").check()
    with pytest.raises(InputError, match="thomas:MU:SIGMA"):
        TrainConfig(init="thomas:2.1").check()


# ----------------------------------------------------------------------------- recipes

def _recipes():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "recipes.py"
    spec = importlib.util.spec_from_file_location("recipes", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_every_filter_names_a_recipe_that_reproduces_its_record():
    """Each shipped filter's manifest entry names its recipe in scripts/recipes.toml, and the
    recipe holds exactly the training options the entry records (stage by stage), the global
    stage and start filter it records, or the mask trainer's configuration."""
    recipes_py = _recipes()
    recipes = recipes_py.load_recipes()
    entries = manifest()["filters"]
    assert len(entries) >= 18
    for e in entries:
        training = e["training"]
        assert training["script"] == "scripts/train.py", e["id"]
        recipe = recipes[training["recipe"]]
        assert recipe["id"] == e["id"] and recipe["shipped"]
        if recipe["kind"] == "mask":
            assert {key: training[key] for key in recipe["config"]} == recipe["config"], e["id"]
            continue
        if recipe["kind"] == "stage":
            assert training["weights_from"] == recipe["start"]
            assert training["stage"] == dict(recipe["stage"], global_at=load_filter(recipe["start"]).iterations
                                             - recipe["before_last"])
            continue
        stages = recipes_py.stages_of(recipe)
        assert len(stages) == len(training["stages"]), e["id"]
        for k, (want, got) in enumerate(zip(stages, training["stages"])):
            for key, value in want.items():
                if key == "start":  # recorded as given then; blue-d2 meant blue-d2.v1
                    assert value == got[key] or value == got[key] + ".v1", (e["id"], k)
                    continue
                assert got[key] == value, (e["id"], k, key)
            if k:
                assert got["start"] == f"runs/{e['id'].rsplit('.v', 1)[0]}-stage{k - 1}.npz"
