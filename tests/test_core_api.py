"""The public API and the core CLIs with the shipped filters: properties, determinism, bad input."""
import subprocess
import sys

import numpy as np
import pytest

from e2e_apps.core.apply import apply_filter
import e2e_apps
from e2e_apps import analysis
from e2e_apps.cli import sample as sample_cli, train as train_cli
from e2e_apps.core.points import initial_points


@pytest.mark.parametrize("name", ["blue-d2", "step-d2"])
def test_shipped_filter_is_blue_at_n256(name):
    """Weaker, fast version of the quality bar: low-frequency power far below white noise."""
    pts = np.stack([e2e_apps.sample(256, filter=name, seed=s) for s in range(8)])
    white = initial_points(256, 2, "random", seed=0, batch=8)
    _, P = analysis.radial_spectrum(pts, 16)
    _, Pw = analysis.radial_spectrum(white, 16)
    assert P[:6].mean() < 0.1 * Pw[:6].mean()
    assert np.all((pts >= 0) & (pts < 1))


def test_blue_d2_keeps_points_apart():
    rho_min, rho_avg = analysis.relative_radius(np.stack([e2e_apps.sample(1024, seed=s) for s in range(3)]))
    assert rho_min > 0.5 and rho_avg > 0.8  # white noise: ~0.02 / 0.47


def test_sample_is_deterministic_and_seeded():
    a, b, c = e2e_apps.sample(500, seed=1), e2e_apps.sample(500, seed=1), e2e_apps.sample(500, seed=2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_sample_any_n():
    for n in (1, 2, 3, 17):
        assert e2e_apps.sample(n).shape == (n, 2)


@pytest.mark.parametrize("n", [0, -3, 2.5, "ten"])
def test_sample_rejects_bad_n(n):
    with pytest.raises(e2e_apps.InputError):
        e2e_apps.sample(n)


def test_sample_cli_writes_each_format(tmp_path):
    for ext in ("npy", "txt", "csv"):
        out = tmp_path / f"p.{ext}"
        sample_cli.main(["-n", "64", "--seed", "3", "-o", str(out), "-q"])
        assert out.exists()
    assert np.allclose(np.load(tmp_path / "p.npy"), e2e_apps.sample(64, seed=3))


@pytest.mark.parametrize("argv, needle", [
    (["-n", "0"], "-n: expected an integer >= 1"),
    (["--filter", "purple-d9"], "known filters"),
    (["--device", "tpu"], "--device"),
])
def test_sample_cli_bad_input_is_one_line_exit_2(tmp_path, argv, needle):
    out = tmp_path / "p.npy"
    proc = subprocess.run([sys.executable, "-m", "e2e_apps.cli.sample", *argv, "-o", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and needle in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_train_cli_trains_and_resumes(tmp_path, monkeypatch):
    """Ctrl-C at step 27 exits 130 and keeps the step-25 checkpoint; rerunning the same command
    resumes from it and writes the filter an uninterrupted run writes."""
    from e2e_apps.training import train as train_module

    def argv(out):
        return ["bn(s)", "--target", "step", "-n", "128", "--steps", "30", "--iterations", "2", "--kernel", "radial",
                "--batch", "2", "-o", str(out), "-q"]

    train_cli.main(argv(tmp_path / "whole.npz"))
    batch, steps = train_module._batch, []

    def watched(cfg, step, dtype, device):
        if step == 27 and not steps[:1] == [25]:
            raise KeyboardInterrupt
        steps.append(step)
        return batch(cfg, step, dtype, device)

    monkeypatch.setattr(train_module, "_batch", watched)
    out = tmp_path / "mine.npz"
    with pytest.raises(SystemExit) as info:
        train_cli.main(argv(out))
    assert info.value.code == 130 and not out.exists() and (tmp_path / "mine.npz.ckpt").exists()
    steps.clear()
    train_cli.main(argv(out))
    assert steps == [25, 26, 27, 28, 29]
    assert out.exists() and not (tmp_path / "mine.npz.ckpt").exists()
    a, b = e2e_apps.load_filter(str(out)), e2e_apps.load_filter(str(tmp_path / "whole.npz"))
    assert np.array_equal(a.weights, b.weights)
    assert e2e_apps.sample(50, filter=str(out)).shape == (50, 2)


@pytest.mark.parametrize("program", ["bn(s", "os.system('x')", "bn(s) + evil(s)"])
def test_train_cli_bad_program(tmp_path, program):
    out = tmp_path / "x.npz"
    proc = subprocess.run([sys.executable, "-m", "e2e_apps.cli.train", program, "-o", str(out), "--steps", "1"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "program" in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()


from hypothesis import given, settings, strategies as st  # noqa: E402


@settings(max_examples=25, deadline=None)
@given(n=st.integers(1, 300), seed=st.integers(0, 2**31), clustered=st.booleans())
def test_applying_a_shipped_filter_to_any_points(n, seed, clustered):
    """Any finite input — including duplicates and tight clusters — stays finite, in the domain,
    in shape, and is filtered deterministically."""
    rng = np.random.default_rng(seed)
    pts = rng.random((n, 2)) * (0.05 if clustered else 1.0)
    if n > 3:
        pts[1] = pts[0]  # an exact duplicate
    f = e2e_apps.load_filter("blue-d2")
    a, b = apply_filter(f, pts), apply_filter(f, pts)
    assert a.shape == pts.shape and np.all(np.isfinite(a)) and np.all((a >= 0) & (a < 1))
    assert np.array_equal(a, b)
