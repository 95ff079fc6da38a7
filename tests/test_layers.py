"""The layering of ARCHITECTURE.md holds: every import of the project's own code points down.

Each rule names a group of modules and the project packages they may import.  Imports
inside functions count too (the CLI imports lazily), and a relative import is refused so
that every dependency is written out where it can be checked.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PROJECT = ("groundwork", "partitioning", "locfacmac", "depgraph", "studies")

# (modules, what they may import of the project), the first matching prefix wins
RULES = (
    ("groundwork", ("groundwork",)),
    ("partitioning", ("groundwork", "partitioning")),
    ("locfacmac.envs", ("groundwork", "locfacmac.envs")),
    (
        "locfacmac.learners",
        (
            "groundwork",
            "partitioning",
            "locfacmac.envs",
            "locfacmac.learners",
            "locfacmac.algorithms",
            "locfacmac.action_noise",
            "locfacmac.buffer",
            "locfacmac.networks",
            "locfacmac.mixer",
            "locfacmac.td",
        ),
    ),
    ("locfacmac", ("groundwork", "partitioning", "locfacmac")),
    ("depgraph", ("groundwork", "partitioning", "locfacmac", "depgraph")),
    ("studies", PROJECT),
    ("benchmarks", ("groundwork", "partitioning", "locfacmac", "depgraph", "benchmarks")),
)


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def project_imports(path: Path) -> list[tuple[int, str]]:
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                found.append((node.lineno, "." * node.level + (node.module or "")))
            elif node.module:
                found.append((node.lineno, node.module))
        elif isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
    return [(line, name) for line, name in found if name.startswith(".") or name.split(".")[0] in PROJECT]


def allowed(module: str) -> tuple[str, ...]:
    for prefix, targets in RULES:
        if module == prefix or module.startswith(prefix + "."):
            return targets
    raise AssertionError(f"{module} is in no layer")


def within(name: str, targets: tuple[str, ...]) -> bool:
    return any(name == t or name.startswith(t + ".") for t in targets)


SOURCES = sorted(p for top in (*PROJECT, "benchmarks") for p in (ROOT / top).rglob("*.py"))


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_point_down_the_layers(path):
    module = module_name(path)
    targets = allowed(module)
    wrong = [f"line {line}: {name}" for line, name in project_imports(path) if not within(name, targets)]
    assert not wrong, f"{module} may import only {', '.join(targets)}; it imports " + "; ".join(wrong)


def test_the_rules_catch_an_upward_import(tmp_path):
    fake = tmp_path / "bad.py"
    fake.write_text("def f():\n    from studies.cli import main\n    from . import x\n")
    assert [name for _, name in project_imports(fake)] == ["studies.cli", "."]
    assert not within("studies.cli", allowed("locfacmac.envs.hallway"))
    assert not within("locfacmac.training", allowed("locfacmac.learners.value"))
    assert within("groundwork.files", allowed("partitioning.figures"))


def imported_modules(path: Path, modules: set[str]) -> set[str]:
    """The project modules ``path`` imports, lazily or not; ``from package import module``
    counts as the module, not the package."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names = [f"{node.module}.{alias.name}" for alias in node.names]
            found |= {n for n in names if n in modules} or ({node.module} & modules)
        elif isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names} & modules
    return found


def test_no_two_modules_import_each_other_even_lazily():
    import networkx as nx

    modules = {module_name(p): p for p in SOURCES}
    graph = nx.DiGraph(
        (module, target)
        for module, path in modules.items()
        for target in imported_modules(path, set(modules))
    )
    assert graph.has_edge("locfacmac.envs.vmas_env", "locfacmac.envs.adapting")  # the graph is read
    circles = [" -> ".join([*c, c[0]]) for c in nx.simple_cycles(graph)]
    assert not circles, "import circles: " + "; ".join(circles)
