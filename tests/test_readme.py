"""The README's commands and code run as written: every ``e2e-*`` command of its shell blocks, in
order, then its Python blocks, in a scratch folder holding a copy of ``assets/`` (the install and
test commands of the quick start are what ``.ci/run`` runs)."""
import re
import shlex
import shutil
from pathlib import Path

import pytest

from e2e_apps.cli import analyze, halftone, mask, place, sample, stipple, train

ROOT = Path(__file__).resolve().parents[1]
TEXT = (ROOT / "README.md").read_text()
MAINS = {"e2e-sample": sample.main, "e2e-train": train.main, "e2e-analyze": analyze.main,
         "e2e-halftone": halftone.main, "e2e-mask": mask.main, "e2e-stipple": stipple.main,
         "e2e-place": place.main}
CI = ("pip install", "python -m pytest")  # run by .ci/run


def blocks(lang):
    return re.findall(r"^```" + lang + r"\n(.*?)^```", TEXT, re.S | re.M)


def commands():
    """``[argv]`` of every command in the shell blocks, continuation lines joined, comments cut."""
    out = []
    for block in blocks("sh"):
        for line in block.replace("\\\n", " ").splitlines():
            for part in line.split("&&"):
                argv = shlex.split(part, comments=True)
                if argv and not part.strip().startswith(CI):
                    out.append(argv)
    return out


def test_the_readme_is_short_and_its_commands_are_known():
    assert len(TEXT.splitlines()) <= 300
    cmds = commands()
    assert len(cmds) >= 10 and all(argv[0] in MAINS for argv in cmds), [a for a in cmds if a[0] not in MAINS]


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    folder = tmp_path_factory.mktemp("readme")
    shutil.copytree(ROOT / "assets", folder / "assets")
    return folder


def test_every_readme_command_runs(scratch, monkeypatch, capsys):
    monkeypatch.chdir(scratch)
    for argv in commands():
        with pytest.raises(SystemExit) as exc:
            MAINS[argv[0]](argv[1:] + ["-q"])
            raise SystemExit(0)
        assert exc.value.code == 0, (argv, capsys.readouterr().err)


def test_every_readme_code_block_runs(scratch, monkeypatch):
    monkeypatch.chdir(scratch)
    namespace = {}
    for code in blocks("python"):
        exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102 (the README's own examples)
