"""The output rule (e2e_apps.io.outputs) and the runs that rely on it: exclusive publishing, stale
temporary files, folders made and removed, training's checkpoint and log, Ctrl-C."""
import errno
import json
import os

import numpy as np
import pytest

from e2e_apps.errors import FilterFileError, OutputError
from e2e_apps.io.outputs import Batch, atomic_write, check_output, same_file


def write_text(text):
    return lambda tmp: open(tmp, "w").write(text)


def test_exclusive_publish_refuses_a_file_that_appeared_meanwhile(tmp_path):
    target = tmp_path / "out.txt"
    with pytest.raises(OutputError, match="appeared while this run was writing"):
        with Batch() as batch:
            open(batch.reserve(tmp_path / "first.txt"), "w").write("first")
            open(batch.reserve(target), "w").write("mine")
            target.write_text("the other run's")  # a concurrent run got there first
    assert target.read_text() == "the other run's"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]  # first.txt rolled back, no temporaries
    atomic_write(target, write_text("forced"), force=True)
    assert target.read_text() == "forced"


def test_stale_temporaries_of_dead_runs_are_removed(tmp_path):
    dead = tmp_path / ".out.png.999999999-abcd.e2e-tmp.png"  # no such process
    alive = tmp_path / f".out.png.{os.getppid()}-abcd.e2e-tmp.png"  # a running process's
    other = tmp_path / ".other.png.999999999-abcd.e2e-tmp.png"
    for p in (dead, alive, other):
        p.write_bytes(b"partial")
    atomic_write(tmp_path / "out.png", write_text("done"))
    names = sorted(p.name for p in tmp_path.iterdir())
    assert dead.name not in names and alive.name in names and other.name in names and "out.png" in names


def test_folders_made_for_a_failed_batch_are_removed(tmp_path):
    with pytest.raises(RuntimeError):
        with Batch() as batch:
            batch.reserve(tmp_path / "a" / "b" / "out.txt")
            raise RuntimeError("failed")
    assert list(tmp_path.iterdir()) == []
    atomic_write(tmp_path / "a" / "b" / "out.txt", write_text("x"))
    assert (tmp_path / "a" / "b" / "out.txt").read_text() == "x"


def test_inputs_are_never_outputs(tmp_path):
    src = tmp_path / "in.txt"
    src.write_text("input")
    os.link(src, tmp_path / "hard.txt")
    os.symlink(src, tmp_path / "soft.txt")
    for alias in (src, tmp_path / "hard.txt", tmp_path / "soft.txt", tmp_path / "." / "in.txt"):
        assert same_file(alias, src)
        with pytest.raises(OutputError, match="is also an input"):
            check_output(alias, protect=[src], force=True)
    assert not same_file(tmp_path / "new.txt", src)
    with pytest.raises(OutputError, match="--force"):
        check_output(src)


# ----------------------------------------------------------------------------- training

def _train(tmp_path, **kw):
    from e2e_apps.training.train import train

    options = dict(n=64, steps=30, iterations=2, batch=2, seed=1)
    options.update(kw)
    return train("bn(s)", checkpoint=tmp_path / "f.ckpt", log=tmp_path / "f.log.jsonl", progress=False, **options)


def test_interrupted_training_resumes_with_a_log_without_duplicates(tmp_path, monkeypatch):
    from e2e_apps.training import train as train_module

    (tmp_path / "ref").mkdir()
    full, _ = _train(tmp_path / "ref")  # the same run, uninterrupted
    save = train_module.save_checkpoint
    calls = []

    def interrupt_after_first_checkpoint(*args):
        save(*args)
        calls.append(args[4])
        if args[4] == 25:
            raise KeyboardInterrupt

    monkeypatch.setattr(train_module, "save_checkpoint", interrupt_after_first_checkpoint)
    with pytest.raises(KeyboardInterrupt):
        _train(tmp_path)
    steps = [json.loads(line)["step"] for line in (tmp_path / "f.log.jsonl").read_text().splitlines()]
    assert steps == list(range(25))
    monkeypatch.setattr(train_module, "save_checkpoint", save)
    resumed, _ = _train(tmp_path)
    steps = [json.loads(line)["step"] for line in (tmp_path / "f.log.jsonl").read_text().splitlines()]
    assert steps == list(range(30))  # cut back to the checkpoint, continued, no step twice
    assert np.allclose(resumed.weights.detach().numpy(), full.weights.detach().numpy(), rtol=1e-6, atol=1e-9)


def test_unreadable_checkpoint_is_refused_then_discarded_on_request(tmp_path):
    (tmp_path / "f.ckpt").write_bytes(b"PK\x03\x04 cut short")
    with pytest.raises(FilterFileError, match="truncated or corrupt"):
        _train(tmp_path, steps=1)
    assert not (tmp_path / "f.log.jsonl").exists()  # a failed run leaves no empty log
    _train(tmp_path, steps=1, restart=True)
    assert len((tmp_path / "f.log.jsonl").read_text().splitlines()) == 1


def test_train_cli_refuses_a_finished_output_and_replaces_it_with_force(tmp_path, capsys):
    from e2e_apps.cli.train import main

    argv = ["bn(s)", "-n", "32", "--steps", "1", "--iterations", "1", "--batch", "1", "-q",
            "-o", str(tmp_path / "f.npz")]
    assert main(argv) == 0
    first = (tmp_path / "f.npz").read_bytes()
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2 and "--force" in capsys.readouterr().err
    assert (tmp_path / "f.npz").read_bytes() == first
    assert main(argv + ["--force", "--seed", "3"]) == 0
    assert (tmp_path / "f.npz").read_bytes() != first
    assert len((tmp_path / "f.npz.log.jsonl").read_text().splitlines()) == 1  # a fresh log, not appended
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.npz", "f.npz.log.jsonl"]


def test_ctrl_c_is_one_line_and_exit_130(monkeypatch, capsys, tmp_path):
    from e2e_apps.cli import sample

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr("e2e_apps.core.sampling.sample", interrupted)
    with pytest.raises(SystemExit) as exc:
        sample.main(["-n", "10", "-o", str(tmp_path / "p.npy")])
    err = capsys.readouterr().err
    assert exc.value.code == 130 and len(err.strip().splitlines()) == 1 and "interrupted" in err
    assert list(tmp_path.iterdir()) == []


def test_outputs_module_is_light():
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-c", "import sys, e2e_apps.io.outputs; print('numpy' in sys.modules)"],
                         capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "False"


@pytest.mark.parametrize("error", [OSError(errno.ENOSPC, "No space left on device"),
                                   OSError("200000 requested and 2032 written")])  # numpy's short write
def test_a_full_disk_inside_a_batch_names_the_output_and_leaves_nothing(tmp_path, error):
    target = tmp_path / "new" / "out.npy"
    with pytest.raises(OutputError) as exc:
        with Batch() as batch:
            open(batch.reserve(target), "wb").write(b"partial")
            raise error
    assert str(exc.value).startswith(f"{target}: writing failed, the disk is full")
    assert list(tmp_path.iterdir()) == []  # no temporary file, and the folder it made is gone
