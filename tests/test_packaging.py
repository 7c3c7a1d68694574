"""The wheel ships every subpackage: `pip install .` (the README's commands) is not editable."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def test_every_subpackage_is_listed_in_pyproject() -> None:
    """A package missing from [tool.setuptools].packages is absent from the installed wheel."""
    listed = set(
        tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    source = ROOT / "bipedctl"
    found = {
        ".".join(("bipedctl", *init.parent.relative_to(source).parts))
        for init in source.rglob("__init__.py")
    }
    assert found - listed == set(), f"add {sorted(found - listed)} to pyproject.toml's packages"


def _head() -> str:
    done = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                          text=True, check=False)  # fmt: skip
    if done.returncode != 0:
        pytest.skip("not a git checkout: no commit to compare with")
    return done.stdout.strip()


@pytest.mark.slow
def test_the_provenance_names_the_commit_that_ran(tmp_path, capsys) -> None:
    """metrics.json and scenario.toml name the commit: the version alone may not (editable)."""
    from bipedctl.cli.main import main
    from bipedctl.provenance import versions

    commit = versions()["bipedctl_commit"].removesuffix("-dirty").removeprefix("g")
    assert len(commit) >= 7 and _head().startswith(commit)
    out = tmp_path / "run"
    assert main(["run", "paper", "--out", str(out), "--no-figures", "--no-animation"]) == 0
    recorded = json.loads((out / "metrics.json").read_text())["versions"]["bipedctl_commit"]
    assert recorded == versions()["bipedctl_commit"]
    assert f"bipedctl_commit {recorded}" in (out / "scenario.toml").read_text().splitlines()[0]


def _built_version(source: Path, wheels: Path) -> tuple[str, str]:
    """(version, commit id) of the wheel pip builds from ``source``."""
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels),
                    str(source)], check=True, capture_output=True)  # fmt: skip
    (wheel,) = wheels.glob("bipedctl-*.whl")
    text = zipfile.ZipFile(wheel).read("bipedctl/_version.py").decode()
    namespace: dict[str, object] = {}
    exec(text, namespace)  # the file setuptools-scm wrote
    return str(namespace["__version__"]), str(namespace["__commit_id__"])


@pytest.mark.slow
def test_a_clone_builds_its_commits_version_and_a_tree_without_git_the_fallback(tmp_path):
    head = _head()
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    subprocess.run(["git", "-C", str(clone), "checkout", "-q", head], check=True)
    version, commit = _built_version(clone, tmp_path / "from-clone")
    assert head.startswith(commit.removeprefix("g")) and len(commit) > 7
    assert f"+g{commit.removeprefix('g')[:7]}" in version or "+" not in version  # or a tag's
    plain = tmp_path / "plain"  # a tarball's tree: the files, no .git
    files = subprocess.run(["git", "-C", str(clone), "ls-files"], capture_output=True,
                           text=True, check=True).stdout.split()  # fmt: skip
    for name in files:
        (plain / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(clone / name, plain / name)
    fallback = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools_scm"]
    assert _built_version(plain, tmp_path / "from-plain") == (fallback["fallback_version"], "None")
