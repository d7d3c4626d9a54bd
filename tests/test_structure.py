"""The package's shape (docs/architecture.md): layers point one way, no import cycles, nothing
imports the checkout's ``benchmarks/`` folder, and every module imports on its own.

``python tests/test_structure.py`` rewrites the module map of docs/architecture.md from
:data:`LAYERS` and the modules' docstrings (a test checks that it is current).
"""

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
_T = "teacher_student_env."
#: The layers, bottom first: a module may import modules of its own layer and of the layers
#: below, never above (at any level, inside functions too). A module belongs to the layer of
#: its longest matching prefix; every module belongs to one.
LAYERS: list[tuple[str, tuple[str, ...]]] = [
    ("base: checks, units, spaces, distributions, serialization, the ALP search",
     tuple(_T + m for m in ("checks", "threads", "units", "serialization", "spaces", "distributions",
                            "alp", "vector_alp"))),
    ("model: teachers, students and the loop, without a view; the toy students",
     tuple(_T + m for m in ("teacher", "student", "loop", "knowledge", "evaluation", "calibrated",
                            "testing", "toy.rules", "toy.student", "toy.vector", "toy.profiles",
                            "toy_profiles"))),
    ("views: the gymnasium / PettingZoo envs, the walkers, the torchrl students, integrations",
     ("teacher_student_env",) + tuple(_T + m for m in ("envs", "students", "integrations", "video",
                                                        "registration", "toy", "toy.teacher_env"))),
    ("baselines: the teachers and their registry", ("baselines",)),
    ("application: run specs and training, experiments, the CLI",
     tuple(_T + m for m in ("run", "experiments", "commands", "cli"))),
]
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


def _layer_of(module: str) -> int:
    best: tuple[int, int] | None = None
    for i, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and (best is None or len(p) > best[1]):
                best = (i, len(p))
    if best is None:
        raise KeyError(module)
    return best[0]


def test_every_module_has_a_layer():
    missing = []
    for m in MODULES:
        try:
            _layer_of(m)
        except KeyError:
            missing.append(m)
    assert missing == [], f"add these modules to LAYERS: {missing}"


def _upward_imports(graph: dict[str, set[str]]) -> list[str]:
    def name(i: int) -> str:
        return LAYERS[i][0].split(":")[0]

    return [f"{m} ({name(_layer_of(m))}) imports {d} ({name(_layer_of(d))})"
            for m in sorted(graph) for d in sorted(graph[m]) if _layer_of(d) > _layer_of(m)]


def test_no_module_imports_a_layer_above_its_own():
    """Issue 31: every upward import is refused, not only core -> baselines."""
    assert _upward_imports(_graph()) == []


def test_the_layer_check_finds_an_upward_import():
    graph = _graph()
    graph["teacher_student_env.toy.student"] = {"teacher_student_env.toy.teacher_env"}
    graph["teacher_student_env.checks"] = {"baselines.registry", "teacher_student_env.units"}
    assert _upward_imports(graph) == [
        "teacher_student_env.checks (base) imports baselines.registry (baselines)",
        "teacher_student_env.toy.student (model) imports teacher_student_env.toy.teacher_env (views)",
    ]


MAP_BEGIN = "<!-- modules:begin (generated by tests/test_structure.py; do not edit) -->"
MAP_END = "<!-- modules:end -->"
ARCHITECTURE = ROOT / "docs" / "architecture.md"


def _summary(module: str) -> str:
    path, _ = MODULES[module]
    doc = ast.get_docstring(ast.parse(path.read_text())) or ""
    first = " ".join(doc.strip().split("\n\n")[0].split())
    return first if len(first) <= 110 else first[:107].rsplit(" ", 1)[0] + " ..."


def module_map() -> str:
    """The module map of docs/architecture.md: each layer, top first, and its modules with
    the first paragraph of their docstrings."""
    lines = []
    for i in reversed(range(len(LAYERS))):
        title = LAYERS[i][0]
        lines += [f"**{title}**", ""]
        for m in sorted(m for m in MODULES if _layer_of(m) == i):
            lines.append(f"- `{m}`: {_summary(m)}")
        lines.append("")
    return "\n".join(lines).rstrip()


def _with_map(text: str) -> str:
    start, end = text.find(MAP_BEGIN), text.find(MAP_END)
    assert start >= 0 and end > start, "docs/architecture.md lacks the module map's markers"
    return text[: start + len(MAP_BEGIN)] + "\n" + module_map() + "\n" + text[end:]


def test_the_architecture_page_names_every_module_as_it_is():
    text = ARCHITECTURE.read_text()
    assert _with_map(text) == text, "docs/architecture.md's module map is stale: run python tests/test_structure.py"
    assert all(f"`{m}`" in text for m in MODULES)


if __name__ == "__main__":
    ARCHITECTURE.write_text(_with_map(ARCHITECTURE.read_text()))
    print(f"wrote the module map of {ARCHITECTURE}")
