"""The house: the import graph of wmm and controllers, read from the source.

Every import counts: at module level, inside functions, and under ``if TYPE_CHECKING``. The
graph has no cycle, and a module never imports one of a higher layer.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("wmm", "controllers")

#: The layers, lowest first: a module may import its own layer and those below it.
LAYERS = (
    ("base", ("wmm.exceptions", "wmm._validation", "wmm._files", "wmm._signals", "wmm._version",
              "wmm.registry", "wmm.log", "wmm.specs", "wmm._native")),
    ("model", ("wmm.model",)),
    ("dynamics", ("wmm.dynamics",)),
    ("tasks", ("wmm.trajectories", "wmm.tasks", "wmm.paper", "wmm.testing")),
    ("control", ("wmm.control", "controllers")),
    ("output", ("wmm.io",)),
    ("simulation", ("wmm.sim",)),
    ("scenarios", ("wmm.scenarios",)),
    ("studies", ("wmm.studies",)),
    ("interface", ("wmm.cli", "wmm.__main__", "wmm")),
)


def _modules() -> dict[str, Path]:
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def _target(name: str) -> str | None:
    """The module of ours an imported name resolves to (its longest known prefix)."""
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in MODULES or candidate == "wmm._native":
            return candidate
        parts.pop()
    return None


def _imports(module: str, path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            # `from wmm import paper` imports the module wmm.paper when there is one
            names = [f"{base}.{alias.name}" if _target(f"{base}.{alias.name}") ==
                     f"{base}.{alias.name}" else base for alias in node.names]
        else:
            continue
        for name in names:
            target = _target(name)
            if target is not None and target != module:
                found.add(target)
    return found


GRAPH = {module: _imports(module, path) for module, path in MODULES.items()}


def _layer(module: str) -> int:
    best, index = -1, None
    for i, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best:
                best, index = len(prefix), i
    assert index is not None, f"{module} is in no layer: add it to LAYERS"
    return index


def test_every_module_has_a_layer():
    for module in MODULES:
        _layer(module)


def test_the_import_graph_has_no_cycle():
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(module: str) -> None:
        state[module] = 1
        stack.append(module)
        for target in sorted(GRAPH.get(module, ())):
            if state.get(target) == 1:
                cycle = [*stack[stack.index(target):], target]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if target not in state:
                visit(target)
        stack.pop()
        state[module] = 2

    for module in sorted(GRAPH):
        if module not in state:
            visit(module)


def test_no_module_imports_a_higher_layer():
    upward = [f"{module} ({LAYERS[_layer(module)][0]}) imports {target} "
              f"({LAYERS[_layer(target)][0]})"
              for module, targets in GRAPH.items() for target in sorted(targets)
              if _layer(target) > _layer(module)]
    assert not upward, "\n".join(upward)


def test_wmm_never_imports_the_controllers_package():
    reaching = [f"{module} imports {target}" for module, targets in GRAPH.items()
                if module.startswith("wmm") for target in targets
                if target.startswith("controllers")]
    assert not reaching, "\n".join(reaching)


def test_the_checker_sees_each_kind_of_import(tmp_path):
    """A function-level and a type-only import are edges too (the checker itself)."""
    source = tmp_path / "probe.py"
    source.write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                      "    from wmm.sim.loop import simulate\n"
                      "def f():\n    from wmm import paper\n    import wmm.io.result\n")
    assert _imports("wmm.model.probe", source) == {"wmm.sim.loop", "wmm.paper",
                                                   "wmm.io.result"}
