"""Filter files: round trip, hash check, pickles, wrong shapes, unknown ids; training resumes."""
import json

import numpy as np
import pytest
import torch

from e2e_apps import names
from e2e_apps.core import files
from e2e_apps.training.filter import Filter
from e2e_apps.training.train import train
from e2e_apps.errors import FilterFileError, InputError


def make(tmp_path, name="f.npz"):
    f = Filter(2, iterations=2, rbfs=6, kernel="radial")
    with torch.no_grad():
        f.weights.normal_(0, 0.2)
    return f, tmp_path / name


def test_round_trip(tmp_path):
    f, path = make(tmp_path)
    digest = files.save_filter(f, path)
    g = files.read_filter(path, digest)
    assert g.config() == f.config() and np.array_equal(g.weights, f.numpy_weights())


def test_round_trip_with_a_unit_channel_and_files_without_one(tmp_path):
    f = Filter(3, iterations=2, rbfs=6, fixed=(0, 1), unit=True)
    with torch.no_grad():
        f.weights.normal_(0, 0.2)
    assert f.weights.shape == (2, 12)
    g = files.read_filter(tmp_path / "u.npz", files.save_filter(f, tmp_path / "u.npz"))
    assert g.unit and g.config() == f.config() and np.array_equal(g.weights, f.numpy_weights())
    old = {k: v for k, v in Filter(2, iterations=2, rbfs=6).config().items() if k != "unit"}  # a file from before
    np.savez(tmp_path / "old.npz", weights=np.zeros((2, 6)),
             config=np.array(json.dumps({"format": files.FORMAT, **old})))
    assert not files.read_filter(tmp_path / "old.npz").unit
    with pytest.raises(InputError, match="unit channel"):
        Filter(2, kernel="radial", unit=True)


def test_hash_mismatch_is_refused(tmp_path):
    f, path = make(tmp_path)
    digest = files.save_filter(f, path)
    data = bytearray(path.read_bytes())
    data[-30] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(FilterFileError, match="sha256"):
        files.read_filter(path, digest)


def test_pickled_content_is_refused(tmp_path):
    path = tmp_path / "evil.npz"
    np.savez(path, weights=np.array([{"a": 1}], dtype=object), config=np.array("{}"))
    with pytest.raises(FilterFileError, match="plain-array"):
        files.read_filter(path)


@pytest.mark.parametrize("weights, config", [
    (np.zeros((3, 6)), {"dim": 2, "iterations": 2, "rbfs": 6}),  # wrong shape
    (np.full((2, 6), np.nan), {"dim": 2, "iterations": 2, "rbfs": 6}),  # not finite
    (np.zeros((2, 6)), {"dim": 2, "iterations": 2}),  # missing key
    (np.zeros((2, 6)), {"dim": 2, "iterations": 2, "rbfs": 6, "kernel": "spline"}),  # unknown kernel
])
def test_malformed_files_are_refused(tmp_path, weights, config):
    path = tmp_path / "bad.npz"
    np.savez(path, weights=weights, config=np.array(json.dumps({"format": 1, **config})))
    with pytest.raises(FilterFileError):
        files.read_filter(path)


def test_not_a_zip_is_refused(tmp_path):
    path = tmp_path / "junk.npz"
    path.write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(FilterFileError):
        files.read_filter(path)


def test_unknown_id_lists_known_ones():
    with pytest.raises(InputError) as info:
        files.load_filter("purple-d7")
    assert "blue-d2" in str(info.value)


def test_shipped_filters_pass_their_hash():
    entries = names.manifest()["filters"]
    assert {"blue-d2.v1", "step-d2.v1"} <= {e["id"] for e in entries}
    for e in entries:
        assert files.sha256(names.filters_dir() / e["file"]) == e["sha256"]
        for key in ("program", "training", "evaluation", "target_provenance", "N_train"):
            assert key in e


def watch_steps(monkeypatch, stop=None):
    """Record the steps training runs; raise KeyboardInterrupt (as Ctrl-C would) at step ``stop``."""
    from e2e_apps.training import train as train_module

    batch, steps = train_module._batch, []

    def watched(cfg, step, dtype, device):
        if step == stop:
            raise KeyboardInterrupt
        steps.append(step)
        return batch(cfg, step, dtype, device)

    monkeypatch.setattr(train_module, "_batch", watched)
    return steps


def test_training_resumes_from_checkpoint(tmp_path, monkeypatch):
    """A run interrupted at step 27 resumes from its step-25 checkpoint and ends bit-identical to a
    run that was never interrupted."""
    opts = dict(n=128, steps=30, iterations=2, rbfs=6, kernel="radial", batch=2, progress=False)
    full, _ = train("bn(s, target='step')", **opts)
    ckpt = tmp_path / "run.ckpt"
    with monkeypatch.context() as m:
        watch_steps(m, stop=27)
        with pytest.raises(KeyboardInterrupt):
            train("bn(s, target='step')", checkpoint=ckpt, **opts)
    state = torch.load(ckpt, weights_only=True)
    assert state["step"] == 25
    assert set(state["filter"]) == {"weights"}  # buffers are rebuilt from the config, not stored
    with monkeypatch.context() as m:
        steps = watch_steps(m)
        resumed, _ = train("bn(s, target='step')", checkpoint=ckpt, **opts)
    assert steps == [25, 26, 27, 28, 29]  # it continued, it did not start over
    assert torch.equal(resumed.weights, full.weights)
    with pytest.raises(InputError, match="another configuration"):
        train("bn(s, target='step')", checkpoint=ckpt, **{**opts, "steps": 40})


def test_training_is_deterministic_and_lowers_the_loss():
    opts = dict(n=256, steps=25, iterations=4, kernel="radial", init="stratified", batch=4, lr=1e-2, progress=False)
    a, rep_a = train("bn(s, target='step')", **opts)
    b, rep_b = train("bn(s, target='step')", **opts)
    assert torch.equal(a.weights, b.weights)
    from e2e_apps.training.train import evaluate
    assert (evaluate(a, "bn(s)", n=256, target="step")
            < evaluate(Filter(2, 4, kernel="radial", init="stratified"), "bn(s)", n=256, target="step"))


def test_exact_copy_is_the_filter_as_loaded_from_its_file(tmp_path):
    f = Filter(3, iterations=2, rbfs=6, fixed=(0, 1), unit=True)
    with torch.no_grad():
        f.weights.normal_(0, 0.2)
    rounded = f.to(dtype=torch.float32).to(dtype=torch.float64)  # rounds the basis buffers too
    loaded = Filter.from_record(files.read_filter(tmp_path / "f.npz", files.save_filter(rounded, tmp_path / "f.npz")))
    copy = rounded.exact_copy()
    assert not torch.equal(rounded.table_basis, loaded.table_basis)
    assert torch.equal(copy.table_basis, loaded.table_basis) and torch.equal(copy.weights, loaded.weights)
