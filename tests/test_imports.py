"""The import structure: ``uidil.config`` is a leaf (issue 28); no import circle, counting the imports inside
functions too; the method registry is layered, and no module outside it compares a method's name (issue 39)."""

import ast
import re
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
    # (issue 39 removed the deferred import of this test's first file, methods.py -> reads: it closed a circle)
    got = uidil_imports(SRC / "envs" / "registry.py", module_level_only=False)
    assert "uidil.envs" in got and "uidil.errors" in got  # make_env's ``from uidil.envs import toy``
    assert "uidil.envs" not in uidil_imports(SRC / "envs" / "registry.py", module_level_only=True)


def module_graph(module_level_only: bool = True) -> dict[str, set[str]]:
    """Each module of src/uidil -> the uidil modules its module-level code imports (``from pkg import sub``
    counts as importing ``pkg.sub`` where ``sub`` is a module); with ``module_level_only=False``, the imports
    anywhere in it too (inside functions and methods), ``if TYPE_CHECKING:`` blocks still skipped."""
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
                if not module_level_only or isinstance(node, (ast.If, ast.Try, ast.With)):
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


def test_no_import_circle_counting_the_imports_inside_functions():
    """An import inside a function is no way out of a circle (STYLE.md): the graph of every import, deferred ones
    included, has none either (issue 39 counted two: the algorithms' registry and data -> envs -> data)."""
    graph = module_graph(module_level_only=False)
    assert cycles(graph) == []
    # the deferred imports are in it: the registry builds the toy tasks' module only when one is made
    assert "uidil.envs.toy" in graph["uidil.envs.registry"]
    assert "uidil.envs.toy" not in module_graph()["uidil.envs.registry"]
    # and a circle closed by one deferred import is found
    assert cycles({**graph, "uidil.envs.toy": graph["uidil.envs.toy"] | {"uidil.envs.registry"}}) == [
        ["uidil.envs.registry", "uidil.envs.toy"]
    ]


def reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    """The modules ``start`` imports, directly or through others."""
    seen: set[str] = set()
    todo = [start]
    while todo:
        for dep in graph.get(todo.pop(), ()):
            if dep not in seen:
                seen.add(dep)
                todo.append(dep)
    return seen


#: the registry: the row type and the row table (the only modules that may compare a method's name)
REGISTRY = {"uidil.algorithms.method_types", "uidil.algorithms.methods"}


def test_the_row_type_is_importable_without_the_algorithms():
    """``Method`` and its types sit below every module that implements or trains a method."""
    below = reachable(module_graph(module_level_only=False), "uidil.algorithms.method_types")
    assert not any(m.startswith("uidil.algorithms") for m in below), sorted(below)


def test_the_row_table_sits_above_the_functions_its_rows_hold():
    """Every function a row holds (an offline ``fit``, a reward ``prepare``, a loss, the adversarial pieces) is
    the function itself, defined in the table's module or in one that never reaches the table."""
    from uidil.algorithms.methods import METHODS

    graph = module_graph(module_level_only=False)
    for m in METHODS.values():
        pieces = [m.loss, m.reward, m.prepare, m.fit, m.extra_inputs, m.extra_from_demos, m.lift, m.clones]
        if m.weights is not None:
            pieces += [m.weights.initial, m.weights.from_demos, m.weights.update, m.weights.frozen]
        for fn in filter(None, pieces):
            assert callable(fn), (m.name, fn)
            where = fn.__module__
            assert where in REGISTRY or "uidil.algorithms.methods" not in reachable(graph, where), (m.name, where)
    assert METHODS["bc"].fit.__module__ == "uidil.algorithms.offline"
    assert METHODS["t-rex"].prepare.__module__ == "uidil.algorithms.reward_learning"


def test_task_adapters_read_demonstration_files_below_the_registry():
    """The task adapters (the toy tasks' demonstrations, Nut Assembly's ``start=demos`` start states) reach no
    module that reaches the task registry: what they read comes from the data layer's task-free modules."""
    graph = module_graph(module_level_only=False)
    for adapter in ("uidil.envs.toy", "uidil.envs.robosuite_nut"):
        below = reachable(graph, adapter)
        assert "uidil.envs.registry" not in below and "uidil.data" not in below, (adapter, sorted(below))
    assert "uidil.data.formats" in graph["uidil.envs.robosuite_nut"]


def _names() -> set[str]:
    from uidil.algorithms.method_types import FAMILIES
    from uidil.algorithms.methods import METHODS

    return set(METHODS) | set(FAMILIES)


def _literals(node: ast.expr) -> set[str]:
    """The string constants a comparison operand is (one, or a tuple, list or set of them)."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return {node.value}
    if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
        return {e.value for e in node.elts if isinstance(e, ast.Constant) and isinstance(e.value, str)}
    return set()


def name_comparisons(source: str) -> list[str]:
    """The comparisons (==, !=, in, not in) in ``source`` of a method's or family's name, written as a string
    literal, with an expression that mentions a method or a family (``cfg.method == "bc"``,
    ``m.family in ("rl", "offline")``), as source text."""
    names = _names()
    found = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Compare):
            continue
        operands = [node.left, *node.comparators]
        for op, a, b in zip(node.ops, operands, operands[1:]):
            if not isinstance(op, (ast.Eq, ast.NotEq, ast.In, ast.NotIn)):
                continue
            for lit, other in ((a, b), (b, a)):
                if _literals(lit) & names and re.search(r"method|family", ast.unparse(other)):
                    found.append(ast.unparse(node))
    return found


def test_no_method_name_is_compared_outside_the_registry():
    """What a module needs to know of a method is a field or property of its row (``method.offline``,
    ``method.takes_demos``, ``method.clone_count(cfg)``, ...), never a comparison of its name or family: a new
    method is then one row and its functions. The AST walk finds ``method == "bc"`` in any spelling; the grep of
    issue 39 stays empty too."""
    found = {}
    for path in sorted(SRC.rglob("*.py")):
        module = ".".join(path.relative_to(SRC.parent).with_suffix("").parts)
        if module in REGISTRY:
            continue
        text = path.read_text()
        hits = name_comparisons(text)
        hits += [ln.strip() for ln in text.splitlines() if re.search(r"cfg\.method ==|method ==|method in \(", ln)]
        if hits:
            found[module] = hits
    assert found == {}
    # the walk finds them where they are
    assert name_comparisons('if cfg.method in ("bc-filter", "bc"): pass') == ["cfg.method in ('bc-filter', 'bc')"]
    assert name_comparisons("ok = 'rl' != run.config.method") == ["'rl' != run.config.method"]
    assert name_comparisons('ok = m.family == "offline"') == ["m.family == 'offline'"]
    assert name_comparisons('ok = cfg.init_policy == "bc" and cfg.learner in ("trpo", "ppo")') == []
