"""The three packages import in one direction: no module imports itself back, at import time
or for types.

Every module-level import counts, those under ``if TYPE_CHECKING:`` too (a type dependency is
a dependency); imports inside functions (deliberately deferred, e.g. the CLI's) do not, nor
does a submodule's implicit import of its own parent package.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SOURCES = [ROOT / "packages" / p / "src" for p in ("mo-metrics", "mo-mujoco-envs", "pgmm-algo")]


def _modules() -> dict[str, Path]:
    found = {}
    for src in SOURCES:
        for path in src.rglob("*.py"):
            parts = list(path.relative_to(src).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
    return found


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    targets: set[str] = set()

    def visit(nodes: list[ast.stmt]) -> None:
        for node in nodes:
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
                continue  # deferred imports run when called, not when imported
            if isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*anchor, base] if base else anchor)
                targets.add(base)
                targets.update(f"{base}.{alias.name}" for alias in node.names)
            for field in ("body", "orelse", "handlers", "finalbody"):
                visit(getattr(node, field, []))

    visit(ast.parse(path.read_text(encoding="utf-8")).body)
    ancestors = {".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 1)}
    return {t for t in targets if t in known and t != name and t not in ancestors}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    state: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(module: str) -> None:
        state[module] = 1
        stack.append(module)
        for target in sorted(graph[module]):
            if state.get(target) == 1:
                found.append([*stack[stack.index(target) :], target])
            elif target not in state:
                visit(target)
        stack.pop()
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module)
    return found


def test_no_import_cycle_in_the_three_packages():
    modules = _modules()
    graph = {name: _imports(name, path, set(modules)) for name, path in modules.items()}
    assert "pgmm.normalization" in graph["pgmm.nets"]  # the graph is real
    cycles = _cycles(graph)
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == [["a", "b", "c", "a"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


@pytest.mark.parametrize(
    ("lower", "upper"), [("pgmm.normalization", "pgmm.nets"), ("pgmm.nets", "pgmm.ppo")]
)
def test_layers_point_downwards(lower, upper):
    modules = _modules()
    graph = {name: _imports(name, path, set(modules)) for name, path in modules.items()}
    assert upper not in graph[lower]


def test_the_normalisers_are_numpy_only():
    import os
    import subprocess
    import sys

    code = "import sys, pgmm.normalization; assert 'torch' not in sys.modules, 'torch'"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    subprocess.run([sys.executable, "-c", code], check=True, env=env)


def test_the_public_api_resolves_lazily_and_without_torch():
    import os
    import subprocess
    import sys

    import pgmm

    names = set(pgmm.__all__) - {"__version__"}
    for name in sorted(names):
        assert getattr(pgmm, name) is not None
    assert pgmm.Settings is sys.modules["pgmm.settings"].Settings
    assert pgmm.train is sys.modules["pgmm.trainer"].train
    assert names <= set(dir(pgmm))
    with pytest.raises(AttributeError, match="has no attribute 'nothing'"):
        _ = pgmm.nothing
    # what type checkers see (the TYPE_CHECKING imports) is what __all__ lists
    tree = ast.parse(Path(pgmm.__file__).read_text(encoding="utf-8"))
    checked = next(n for n in tree.body if isinstance(n, ast.If))
    imported = {a.name for node in checked.body for a in node.names}  # type: ignore[attr-defined]
    assert imported == names
    code = (
        "import sys, pgmm; pgmm.Settings, pgmm.RunConfig, pgmm.algorithm_names();"
        "assert 'torch' not in sys.modules, 'torch'"
    )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    subprocess.run([sys.executable, "-c", code], check=True, env=env)
