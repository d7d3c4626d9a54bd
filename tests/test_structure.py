"""The package's shape (docs/architecture.md): layers point one way, no import cycles, nothing
imports the checkout's ``benchmarks/`` folder, and every module imports on its own."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("teacher_student_env", "baselines")
#: The application layer: it may import ``baselines``; everything else in teacher_student_env
#: is the core, which never does.
APPLICATION = ("teacher_student_env.experiments", "teacher_student_env.commands",
               "teacher_student_env.cli", "teacher_student_env.run")
#: Optional extras: a module whose import fails only for one of these is skipped, not failed.
OPTIONAL = {"torch", "torchrl", "tensordict", "Box2D", "pymunk", "pygame", "ray", "matplotlib",
            "tensorboard", "tqdm", "PIL", "imageio", "stable_baselines3", "numba"}
#: Import cycles tolerated for now (none: keep it that way).
KNOWN_CYCLES: list[list[str]] = []


def _modules() -> dict[str, tuple[Path, bool]]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            is_pkg = parts[-1] == "__init__"
            out[".".join(parts[:-1] if is_pkg else parts)] = (path, is_pkg)
    return out


MODULES = _modules()


def _imported_names(module: str) -> list[tuple[str, int]]:
    """Absolute names of everything ``module`` imports (at any level), with line numbers."""
    path, is_pkg = MODULES[module]
    pkg = module if is_pkg else module.rpartition(".")[0]
    names = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg
                for _ in range(node.level - 1):
                    base = base.rpartition(".")[0]
                base = f"{base}.{node.module}" if node.module else base
            else:
                base = node.module or ""
            names += [(f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base, node.lineno)
                      for a in node.names]
        elif (isinstance(node, ast.Constant) and isinstance(node.value, str)
              and (node.value == "benchmarks" or node.value.startswith("benchmarks."))):
            names.append((node.value, node.lineno))  # importlib.import_module("benchmarks...")
    return names


def _graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for m in MODULES:
        for name, _ in _imported_names(m):
            while name and name not in MODULES:
                name = name.rpartition(".")[0]
            if name and name != m:
                graph[m].add(name)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return sorted(out)


def test_cycle_finder_finds_cycles():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles():
    """Imports at any level (inside functions too) form no cycle between modules."""
    cycles = [c for c in _cycles(_graph()) if c not in KNOWN_CYCLES]
    assert cycles == []


def test_nothing_imports_benchmarks():
    """``benchmarks/`` is the checkout's scripts folder, not installed (and torchrl installs a
    top-level ``benchmarks`` of its own): the library must never import it."""
    bad = [f"{MODULES[m][0].relative_to(ROOT)}:{line}: {name}"
           for m in MODULES for name, line in _imported_names(m)
           if name == "benchmarks" or name.startswith("benchmarks.")]
    assert bad == []


def test_core_never_imports_baselines():
    core = [m for m in MODULES if m.startswith("teacher_student_env")
            and not any(m == a or m.startswith(a + ".") for a in APPLICATION)]
    assert "teacher_student_env.toy" in core and "teacher_student_env.experiments.bench" not in core
    bad = [f"{m}: {name}" for m in core for name, _ in _imported_names(m)
           if name == "baselines" or name.startswith("baselines.")]
    assert bad == []


@pytest.mark.parametrize("module", sorted(MODULES))
def test_every_module_imports(module):
    try:
        importlib.import_module(module)
    except ImportError as exc:
        if (exc.name or "").split(".")[0] in OPTIONAL:
            pytest.skip(f"optional dependency missing: {exc.name}")
        raise
