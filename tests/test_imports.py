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
