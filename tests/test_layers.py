"""The package's layers point one way, and its modules import each other without cycles.

Read from the sources (``ast``), not from ``sys.modules``: every ``import``
counts, lazy ones inside functions included, so a core module cannot reach a
robot or a demo even on a code path the tests do not run.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

import hqp

SRC = Path(hqp.__file__).resolve().parent

# Lowest first: a module may import its own layer and the layers before it.
LAYERS = (
    ("core", ("hqp", "hqp.errors", "hqp._checks", "hqp._threads", "hqp._lazy", "hqp.level",
              "hqp.solve", "hqp.qp", "hqp.solution", "hqp.linalg", "hqp.backends",
              "hqp._cascade")),
    ("formulas", ("hqp.formulas",)),
    ("robots", ("hqp.robots",)),
    ("tasks", ("hqp.tasks",)),
    ("control", ("hqp.control",)),
    ("planning", ("hqp.planning",)),
    ("stacks", ("hqp.stacks",)),
    ("scenarios", ("hqp.scenarios",)),
    ("apps", ("hqp.demos", "hqp.cli", "hqp.__main__")),
)  # fmt: skip


def layer_of(module: str) -> int:
    """Rank of ``module``'s layer (the longest matching prefix decides)."""
    best, rank = "", -1
    for i, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > len(best):
                best, rank = prefix, i
    if rank < 0:
        raise AssertionError(f"{module} belongs to no layer: add it to LAYERS")
    return rank


def modules() -> dict[str, Path]:
    out = {}
    for path in SRC.rglob("*.py"):
        parts = path.relative_to(SRC.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def imports(module: str, path: Path) -> list[tuple[str, bool]]:
    """``(imported hqp module, at import time?)``; lazy and TYPE_CHECKING imports are not."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: list[tuple[str, bool]] = []

    def visit(node: ast.AST, eager: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                visit(child, False)
            elif isinstance(child, ast.If) and _is_type_checking(child):
                visit(child, False)
            elif isinstance(child, ast.Import):
                found.extend((a.name, eager) for a in child.names if a.name.split(".")[0] == "hqp")
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package.split(".")
                    base = base[: len(base) - child.level + 1]
                    target = ".".join([*base, child.module] if child.module else base)
                else:
                    target = child.module or ""
                if target.split(".")[0] != "hqp":
                    continue
                found.append((target, eager))
                for a in child.names:  # `from hqp import robots` imports a module
                    found.append((f"{target}.{a.name}", eager))
            else:
                visit(child, eager)

    visit(ast.parse(path.read_text()), True)
    return found


def _graph() -> tuple[dict[str, Path], dict[str, set[str]], dict[str, set[str]]]:
    mods = modules()
    every: dict[str, set[str]] = defaultdict(set)
    eager: dict[str, set[str]] = defaultdict(set)
    for name, path in mods.items():
        for target, at_import in imports(name, path):
            if target not in mods:
                continue  # `from hqp.robots import Robot`: the module itself is recorded too
            if target != name:
                every[name].add(target)
                if at_import:
                    eager[name].add(target)
    return mods, every, eager


def test_every_module_of_the_package_has_a_layer():
    for name in modules():
        layer_of(name)


@pytest.mark.parametrize("layer", [name for name, _ in LAYERS])
def test_no_module_imports_a_layer_above_its_own(layer):
    mods, every, _ = _graph()
    rank = [n for n, _ in LAYERS].index(layer)
    bad = [
        f"{name} imports {target} ({LAYERS[layer_of(target)][0]})"
        for name in mods
        if layer_of(name) == rank
        for target in sorted(every[name])
        if layer_of(target) > rank
    ]
    assert not bad, "\n".join(bad)


def test_the_core_imports_nothing_of_hqp_but_the_core():
    _, every, _ = _graph()
    assert "hqp.robots" not in every["hqp"] and "hqp.demos" not in every["hqp"]
    assert {layer_of(t) for t in every["hqp.solve"]} == {0}


def test_there_are_no_import_cycles_at_import_time():
    mods, _, eager = _graph()
    state: dict[str, int] = {}  # 1: on the stack, 2: done
    cycles = []

    def dfs(node: str, stack: list[str]) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(eager[node]):
            # A package imports its own submodules as it initialises: not a cycle.
            if node.startswith(nxt + "."):
                continue
            if state.get(nxt) == 1:
                cycles.append([*stack[stack.index(nxt) :], nxt])
            elif nxt not in state:
                dfs(nxt, stack)
        stack.pop()
        state[node] = 2

    for name in sorted(mods):
        if name not in state:
            dfs(name, [])
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)


def test_the_layer_map_catches_a_core_module_that_imports_a_robot(tmp_path):
    fake = tmp_path / "hqp"
    fake.mkdir()
    (fake / "level.py").write_text("from hqp.robots import Robot\nimport hqp.demos.app\n")
    found = {t for t, _ in imports("hqp.level", fake / "level.py")}
    assert {"hqp.robots", "hqp.demos.app"} <= found
    assert max(layer_of(t) for t in found) > layer_of("hqp.level")
