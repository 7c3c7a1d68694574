"""The layout is the architecture: layers import only the layers above them, no circles.

The rules are those of docs/architecture.md. Every import of a bipedctl module
counts, at module level or inside a function; imports under ``if TYPE_CHECKING:``
are annotations, not dependencies, and do not.
"""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "bipedctl"

#: Layers from the top: a module may import modules of its own layer or of layers
#: above it (earlier in this list), never below. Mirrors docs/architecture.md.
LAYERS: tuple[tuple[str, ...], ...] = (
    (
        "bipedctl.errors",
        "bipedctl.config",
        "bipedctl.provenance",
        "bipedctl._version",
        "bipedctl.interrupts",
        "bipedctl.compiled",
    ),
    ("bipedctl.robot",),
    ("bipedctl.model",),
    ("bipedctl.actuation",),
    ("bipedctl.plant",),
    ("bipedctl.gait",),
    ("bipedctl.hzd",),
    ("bipedctl.controllers",),
    ("bipedctl.scenarios",),
    ("bipedctl.hybrid",),
    ("bipedctl.visualization",),
    ("bipedctl.outputs",),
    ("bipedctl.sweeps",),
    ("bipedctl.envs",),
    ("bipedctl.cli", "bipedctl.__main__", "bipedctl"),
)


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


@cache
def modules() -> dict[str, Path]:
    """Every module of the package by dotted name."""
    return {_module_name(path): path for path in PACKAGE.rglob("*.py")}


def _resolve(name: str) -> str:
    """The module a dotted import name refers to (``pkg.mod.Class`` → ``pkg.mod``)."""
    while name not in modules():
        name = name.rpartition(".")[0]
    return name


def _type_checking_blocks(tree: ast.AST) -> set[int]:
    """Ids of the import nodes under ``if TYPE_CHECKING:``."""
    skipped = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skipped |= {id(sub) for statement in node.body for sub in ast.walk(statement)}
    return skipped


@cache
def imports() -> dict[str, set[str]]:
    """Module → the bipedctl modules it imports (runtime imports, at any depth)."""
    graph = {}
    for name, path in modules().items():
        tree = ast.parse(path.read_text())
        skipped = _type_checking_blocks(tree)
        targets = set()
        for node in ast.walk(tree):
            if id(node) in skipped:
                continue
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                if node.module.split(".")[0] == "bipedctl":
                    targets |= {_resolve(f"{node.module}.{alias.name}") for alias in node.names}
            elif isinstance(node, ast.Import):
                targets |= {_resolve(a.name) for a in node.names if a.name.startswith("bipedctl")}
        graph[name] = targets - {name}
    return graph


def layer_of(module: str) -> int:
    """Index in :data:`LAYERS` of the longest prefix naming ``module``'s layer."""
    best, index = "", -1
    for position, members in enumerate(LAYERS):
        for member in members:
            if (module == member or module.startswith(member + ".")) and len(member) > len(best):
                best, index = member, position
    return index


def test_every_module_has_a_layer():
    assert [m for m in modules() if layer_of(m) < 0] == []


@pytest.mark.slow
def test_no_module_imports_a_layer_below_its_own():
    upward = sorted(
        f"{module} imports {target}"
        for module, targets in imports().items()
        for target in targets
        if layer_of(target) > layer_of(module)
    )
    assert upward == []


def test_no_import_circle_between_modules():
    graph = {
        m: {t for t in targets if not m.startswith(t + ".")} for m, targets in imports().items()
    }
    # a package's __init__ importing its own submodules is not a circle with them
    state: dict[str, int] = {}
    circles = []

    def visit(module: str, path: list[str]) -> None:
        state[module] = 1
        for target in sorted(graph.get(module, ())):
            if state.get(target) == 1:
                circles.append(path[path.index(target) :] + [target])
            elif target not in state:
                visit(target, [*path, target])
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    assert circles == []


def test_the_checker_sees_function_level_imports_and_skips_type_only_ones(tmp_path):
    source = (
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from bipedctl.cli import main\n"
        "def f():\n    from bipedctl.hybrid import simulator\n"
    )
    tree = ast.parse(source)
    skipped = _type_checking_blocks(tree)
    seen = [
        node.module
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom) and id(node) not in skipped
    ]
    assert seen == ["typing", "bipedctl.hybrid"]


@pytest.mark.parametrize("module", ["bipedctl.model.robot", "bipedctl.hybrid.simulator"])
def test_the_graph_has_the_edges_it_should(module):
    """Two known edges: the checker reads the real imports, not an empty graph."""
    expected = {
        "bipedctl.model.robot": "bipedctl.robot.spec",
        "bipedctl.hybrid.simulator": "bipedctl.scenarios.scenario",
    }[module]
    assert expected in imports()[module]


@pytest.mark.slow
def test_modules_with_lazy_imports_say_why_once():
    """Function-level imports are for import time only, and the module's docstring says so."""
    silent = []
    for name, path in modules().items():
        tree = ast.parse(path.read_text())
        lazy = any(
            isinstance(sub, ast.Import | ast.ImportFrom)
            for node in ast.walk(tree)
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
            for sub in ast.walk(node)
        )
        docstring = ast.get_docstring(tree) or ""
        if lazy and "on first use" not in " ".join(docstring.split()):
            silent.append(name)
    assert silent == []
