"""The import structure: ``uidil.config`` is a leaf (issue 28)."""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "uidil"


def uidil_imports(path: Path, module_level_only: bool) -> set[str]:
    """The ``uidil.*`` modules a file imports (at module level only, or anywhere in it), skipping
    ``if TYPE_CHECKING:`` blocks, which never run."""
    tree = ast.parse(path.read_text())
    found: set[str] = set()

    def visit(nodes):
        for node in nodes:
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                continue
            if isinstance(node, ast.Import):
                found.update(a.name for a in node.names if a.name.startswith("uidil"))
            elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("uidil"):
                found.add(node.module)
            if not module_level_only or isinstance(node, (ast.If, ast.Try, ast.With)):
                visit([c for c in ast.iter_child_nodes(node) if isinstance(c, ast.stmt)])

    visit(tree.body)
    return found


def test_config_imports_nothing_of_uidil_but_its_errors_and_version():
    """config.py is at the bottom: what a method reads and its defaults live on the method's row and in
    uidil.algorithms.reads, not in the configuration (a test walks every import of the file, those inside
    functions too)."""
    assert uidil_imports(SRC / "config.py", module_level_only=False) <= {"uidil.errors", "uidil.version"}
    assert uidil_imports(SRC / "version.py", module_level_only=False) == set()  # a leaf itself


def test_the_walker_sees_imports_inside_functions():
    got = uidil_imports(SRC / "algorithms" / "methods.py", module_level_only=False)
    assert "uidil.algorithms.reads" in got and "uidil.objectives" in got
    assert "uidil.algorithms.reads" not in uidil_imports(SRC / "algorithms" / "methods.py", module_level_only=True)


def module_graph() -> dict[str, set[str]]:
    """Each module of src/uidil -> the uidil modules its module-level code imports (``from pkg import sub``
    counts as importing ``pkg.sub`` where ``sub`` is a module)."""
    mods: dict[str, Path] = {}
    for p in SRC.rglob("*.py"):
        parts = p.relative_to(SRC.parent).with_suffix("").parts
        mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p

    def resolve(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        deps: set[str] = set()
        tree = ast.parse(path.read_text())

        def visit(nodes, deps=deps):
            for node in nodes:
                if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                    continue
                if isinstance(node, ast.Import):
                    deps.update(filter(None, (resolve(a.name) for a in node.names if a.name.startswith("uidil"))))
                elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("uidil"):
                    for a in node.names:
                        deps.add(
                            f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in mods else resolve(node.module)
                        )
                if isinstance(node, (ast.If, ast.Try, ast.With)):
                    visit([c for c in ast.iter_child_nodes(node) if isinstance(c, ast.stmt)])

        visit(tree.body)
        graph[name] = {d for d in deps if d and d != name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            strong(v)
    return out


def test_no_import_circle_among_the_modules():
    graph = module_graph()
    assert "uidil.algorithms.methods" in graph and len(graph) > 50
    assert cycles(graph) == []
    # the walker finds a circle where there is one
    assert cycles({**graph, "uidil.errors": {"uidil.config"}}) == [["uidil.config", "uidil.errors"]]
