"""The wheel ships every subpackage, its data and the compiled core; versions come from git."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _installed_files() -> set[str]:
    """The files the installed (not editable) distribution holds, as its RECORD lists them."""
    import importlib.metadata

    distribution = importlib.metadata.distribution("bipedctl")
    url = distribution.read_text("direct_url.json") or "{}"
    if json.loads(url).get("dir_info", {}).get("editable"):
        pytest.skip("an editable install: the wheel's files are the source tree's")
    return {str(path) for path in distribution.files or ()}


def test_the_wheel_ships_every_subpackage_its_data_and_the_compiled_core() -> None:
    """What `pip install .` installed: every subpackage, the data files, the C++ module."""
    files = _installed_files()
    source = ROOT / "bipedctl"
    for init in source.rglob("__init__.py"):
        assert f"bipedctl/{init.relative_to(source).as_posix()}" in files
    data = [*source.glob("scenarios/*.toml"), *source.glob("sweeps/*.toml"),
            *source.glob("hzd/gaits/*.toml"), source / "py.typed",
            source / "outputs" / "metrics.schema.json"]  # fmt: skip
    for path in data:
        assert f"bipedctl/{path.relative_to(source).as_posix()}" in files
    for path in [*(ROOT / "urdf").glob("*.urdf"), *(ROOT / "urdf").rglob("*.toml")]:
        assert f"bipedctl/urdf/{path.relative_to(ROOT / 'urdf').as_posix()}" in files
    assert any(name.startswith("bipedctl/compiled/_core.") for name in files)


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


def _built_version(source: Path, report: Path) -> tuple[str, str]:
    """(version, commit id) of ``source`` from pip's metadata step and setuptools-scm's file.

    The metadata step does not compile (the hook that builds the wheel is not called);
    setuptools-scm writes ``_version.py`` into the source tree. The build backends are
    the test environment's (the ``test`` extra installs the build-system's requirements):
    an isolated build environment would download and unpack them, pin included, each time.
    """
    subprocess.run([sys.executable, "-m", "pip", "install", "--dry-run", "--no-deps",
                    "--ignore-installed", "--no-build-isolation", "-q", "--report", str(report),
                    str(source)],
                   check=True, capture_output=True)  # fmt: skip
    version = json.loads(report.read_text())["install"][0]["metadata"]["version"]
    namespace: dict[str, object] = {}
    exec((source / "bipedctl" / "_version.py").read_text(), namespace)  # setuptools-scm's
    assert namespace["__version__"] == version
    return str(version), str(namespace["__commit_id__"])


@pytest.mark.slow
def test_a_clone_builds_its_commits_version_and_a_tree_without_git_the_fallback(tmp_path):
    head = _head()
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    subprocess.run(["git", "-C", str(clone), "checkout", "-q", head], check=True)
    version, commit = _built_version(clone, tmp_path / "from-clone.json")
    assert head.startswith(commit.removeprefix("g")) and len(commit) > 7
    assert f"+g{commit.removeprefix('g')[:7]}" in version or "+" not in version  # or a tag's
    plain = tmp_path / "plain"  # a tarball's tree: the files, no .git
    files = subprocess.run(["git", "-C", str(clone), "ls-files"], capture_output=True,
                           text=True, check=True).stdout.split()  # fmt: skip
    for name in files:
        (plain / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(clone / name, plain / name)
    fallback = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools_scm"]
    expected = (fallback["fallback_version"], "None")
    assert _built_version(plain, tmp_path / "from-plain.json") == expected
