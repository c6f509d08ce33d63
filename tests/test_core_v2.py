"""Core v2: the global stage inside the filter, the one apply path, versioned shipped filters."""
import numpy as np
import pytest
import torch

import e2e_apps
from e2e_apps import analysis
from e2e_apps.core.apply import apply_filter
from e2e_apps.core.files import load_filter, read_filter, save_filter
from e2e_apps.training.filter import Filter
from e2e_apps.core.points import initial_points


def band_power(x, lo=1.5, hi=6.5):
    """Mean radial power over lo < |f| < hi of ``(R, N, 2)`` sets (white noise = 1)."""
    f, P = analysis.radial_spectrum(x, int(hi) + 1)
    return float(P[(f > lo) & (f < hi)].mean())


def with_stage(base, **stage):
    out = Filter(**{**base.config(), **stage})
    out.load_state_dict(Filter.from_record(base.to_record()).state_dict())
    return out


def test_short_id_is_the_newest_version_and_old_versions_stay_loadable():
    v2, v1 = load_filter("blue-d2.v2"), load_filter("blue-d2.v1")
    assert v2.global_steps == 2 and v1.global_steps == 0
    assert load_filter("blue-d2").config() == load_filter("blue-d2.v3").config()  # the newest version
    assert np.array_equal(v2.weights, v1.weights)
    a, b = e2e_apps.sample(256, "blue-d2.v1", seed=4), e2e_apps.sample(256, "blue-d2.v2", seed=4)
    assert a.shape == b.shape and not np.allclose(a, b)


def test_v2_drives_the_lowest_frequencies_far_below_v1():
    """Held-out seeds; measured at N = 1024: v1 ≈ 5e-3, v2 ≈ 1e-9 (the bar is 1e-3)."""
    v1 = np.stack([e2e_apps.sample(1024, "blue-d2.v1", seed=700 + s) for s in range(4)])
    v2 = np.stack([e2e_apps.sample(1024, "blue-d2.v2", seed=700 + s) for s in range(4)])
    assert band_power(v2) < 1e-5 and band_power(v1) > 1e-3
    rho_min, rho_avg = analysis.relative_radius(v2)
    assert rho_min > 0.7 and rho_avg > 0.85  # the stage keeps the spacing


@pytest.mark.parametrize("stage", [dict(global_steps=2), dict(global_steps=3, global_at=1, global_step_size=0.5)])
def test_apply_path_equals_forward_with_a_stage(stage):
    base = Filter(2, iterations=3, kernel="radial", init="stratified")
    with torch.no_grad():
        base.weights.copy_(0.3 * torch.randn(base.weights.shape, generator=torch.Generator().manual_seed(3),
                                             dtype=torch.float64))
    filt = with_stage(base, **stage)
    x = initial_points(600, 2, "stratified", seed=9)
    with torch.no_grad():
        ref = filt(torch.as_tensor(x[None]))[0].numpy()
    out = apply_filter(filt, x)
    assert np.abs((out - ref + 0.5) % 1 - 0.5).max() < 1e-9


def test_projective_stage_lowers_every_projection():
    from e2e_apps.training.program import projections

    v1, v2 = load_filter("blue-proj-d3.v1"), load_filter("blue-proj-d3")
    x = initial_points(1024, 3, v1.init, seed=900, batch=4)
    low = lambda y: [float(analysis.radial_spectrum(p, 16)[1].mean()) for p in projections(y, 2)]  # noqa: E731
    before, after = low(apply_filter(v1, x)), low(apply_filter(v2, x))  # means over 4 sets
    # measured: v1 [0.20, 0.40, 0.20], v2 [0.07, 0.19, 0.07]; single sets reach 0.36 (the bar is 0.3)
    assert max(after) < 0.3 and all(a < 0.8 * b for a, b in zip(after, before))


def test_apply_leaves_the_filter_as_it_is():
    filt = Filter.from_record(load_filter("blue-d2"))  # the torch module: apply leaves its dtype and device
    weights = filt.weights.detach().clone()
    apply_filter(filt, initial_points(300, 2, "random", seed=1))
    assert filt.weights.dtype == torch.float64 and filt.weights.device.type == "cpu"
    assert torch.equal(filt.weights, weights)


def test_stage_config_round_trips_through_a_file(tmp_path):
    filt = with_stage(load_filter("blue-d2.v1"), global_steps=3, global_K=5, global_at=10, global_step_size=0.7)
    save_filter(filt, tmp_path / "f.npz")
    assert read_filter(tmp_path / "f.npz").config() == filt.config()
    assert "global_steps" not in load_filter("blue-d2.v1").config()  # files without a stage are unchanged


def test_gridded_filters_have_no_stage():
    with pytest.raises(e2e_apps.InputError, match="free patterns"):
        Filter(3, fixed=(0, 1), global_steps=1)


def test_the_torch_path_used_on_accelerators_equals_the_compiled_path():
    """``device="cuda"`` runs the torch forward on a copy (float32 there); here in float64 on the CPU."""
    from e2e_apps.training.filter import apply_torch

    filt = load_filter("blue-d2")
    x = initial_points(500, 2, filt.init, seed=12)
    out = apply_torch(filt, x)
    assert np.abs((out - apply_filter(filt, x) + 0.5) % 1 - 0.5).max() < 1e-9
