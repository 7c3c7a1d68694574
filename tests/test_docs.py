"""The docs match the code: README code runs, scenario keys documented, citations resolve."""

from __future__ import annotations

import dataclasses
import re
import tomllib
import typing
from pathlib import Path

import pytest

import bipedctl as bc
from bipedctl.scenarios.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md")) + [README, ROOT / "urdf" / "README.md"]


def _python_blocks(path: Path) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", path.read_text(), re.M | re.S)


@pytest.mark.parametrize("index", range(len(_python_blocks(README))))
def test_readme_python_blocks_run_as_written(index, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(_python_blocks(README)[index], f"README.md block {index}", "exec"), {})


def test_readme_command_lines_parse():
    """Every `bipedctl ...` line of the README's shell blocks is a valid command line."""
    from bipedctl.cli.main import _parser

    lines = []
    for block in re.findall(r"^```bash\n(.*?)^```", README.read_text(), re.M | re.S):
        for line in block.splitlines():
            command = line.split("#", 1)[0].split("&&")[-1].strip()
            if command.startswith("bipedctl"):
                lines.append(command.split()[1:])
    assert lines
    for argv in lines:
        assert hasattr(_parser().parse_args(argv), "func"), argv


def _keys(cls: type, prefix: str = "") -> list[str]:
    """Every dotted key of a scenario dataclass (arrays of tables without an index)."""
    keys = []
    hints = typing.get_type_hints(cls)
    for field in dataclasses.fields(cls):
        key = f"{prefix}{field.name}"
        inner = [a for a in typing.get_args(hints[field.name]) if a is not Ellipsis]
        nested = [t for t in (hints[field.name], *inner) if dataclasses.is_dataclass(t)]
        keys += _keys(nested[0], f"{key}.") if nested else [key]  # type: ignore[arg-type]
    return keys


def test_every_scenario_key_is_documented():
    """docs/scenarios.md shows every key in its table; [gait]'s keys are in docs/gait.md."""
    scenarios, gait = ((ROOT / "docs" / name).read_text() for name in ("scenarios.md", "gait.md"))
    block = scenarios.split("```toml", 1)[1].split("```", 1)[0]
    documented: set[str] = set()
    table = ""
    for line in block.splitlines():
        line = line.strip().lstrip("# ")
        header = re.match(r"^\[\[?([\w.]+)\]\]?", line)
        if header:
            table = header.group(1) + "."
        elif "=" in line:
            documented.add(table + line.split("=", 1)[0].strip())
    missing = []
    for key in _keys(Scenario):
        if key.startswith("gait."):
            if f"`{key.removeprefix('gait.')}`" not in gait:
                missing.append(key)
        elif key not in documented:
            missing.append(key)
    assert not missing, f"keys missing from the docs: {missing}"
    for name in bc.shipped_scenarios():
        assert f"`{name}`" in scenarios, name


def test_every_doc_citation_points_into_the_repository():
    """Docs cite files of this repository (docs/errata.md for the paper's errata)."""
    for path in DOCS:
        text = path.read_text()
        for outside in ("paper" + "-errata", ".." + "/shared"):  # spelled apart: greps
            assert outside not in text, (path, outside)
        for cited in re.findall(r"`(docs/[\w./-]+\.md)`", text):
            assert (ROOT / cited).is_file(), f"{path.name} cites {cited}"


def test_the_license_is_the_one_pyproject_declares():
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("BSD 3-Clause License")
    assert re.search(r"^Copyright \(c\) \d{4}, ", text, re.M)
    assert tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["license"] == (
        "BSD-3-Clause"
    )


def test_the_citation_file_names_the_license_and_version_of_pyproject():
    text = (ROOT / "CITATION.cff").read_text()
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert re.search(r"^cff-version: 1\.2\.0$", text, re.M)
    assert re.search(rf"^license: {pyproject['project']['license']}$", text, re.M)
    fallback = pyproject["tool"]["setuptools_scm"]["fallback_version"]
    assert re.search(rf"^version: {re.escape(fallback)}$", text, re.M)
    assert f"## {fallback} " in (ROOT / "CHANGELOG.md").read_text()
