"""The package's import graph: no cycles, and every arrow points down the pipeline.

Every module of ``auv_symbolic`` is parsed with :mod:`ast` (nothing is
imported) and each ``import`` / ``from ... import`` naming a module of the
package becomes an edge, wherever it stands: at the top, inside a function
(a run-time import is still a dependency) or under ``TYPE_CHECKING``. A
name imported from a package (``from ..simulate import Simulator``) is an
edge to the package's ``__init__``.

The layers, lowest first; a module may import from its own layer and the
layers below it, never from a layer above::

    leaves       errors, _arrays, _names, _casadi_lock, _model_cache, _complex_step, _blas (one BLAS
                 thread per call), _disk_cache (the cache folder), compiled (C code, cached), io
    vehicle      vehicle.py, vehicle_schema.py: the validated parameter file; inertia.py (M_RB, M_A
                 in numbers) and vehicle_checks.py (the physics checks at load), numpy only
    dynamics     dynamics/: the symbolic model
    trim         operating_point.py (the OperatingPoint type), trim_equations.py (the symbolic equations), trim.py (the solver)
    linear       linear/: LinearDelayModel, its files,
                 delay-free transformation, characteristic roots
    linearise    jacobians.py (the Jacobian kernel, JIT, batches) and linearise.py
                 (operating points -> LinearDelayModel, so above linear)
    design       disturbance.py (exosystems, waves), gains.py (the law), law_files.py (a law on disk)
    analysis     analysis/: frequency responses, margins, delay interval
    simulate     simulate/: plants, Radau collocation, Trajectory
    compare      compare.py: linear against nonlinear runs
    plotting     plotting/: figures
    examples     examples/: the paper's data and its reproduction
    app          app/: design case, demo, sweep, report, figures, CLI argument types
    face         auv_symbolic/__init__.py: lazy re-exports for users
    commands     cli/, bench/, __main__.py (``python -m auv_symbolic``)

so the application tier imports the library's modules, never the face.
Two rules within the top layer: ``bench`` never imports ``cli``, and
``cli.bench`` is the one module of ``cli`` that imports ``bench`` (to run a
benchmark). Every import of ``auv_symbolic.X`` must name a module that
exists, and every module must belong to a layer (a new one is placed here).

``python tests/test_import_graph.py`` prints the edges, by layer.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

PACKAGE = "auv_symbolic"
ROOT = Path(__file__).resolve().parents[1] / PACKAGE

#: (layer, module prefixes), lowest first; a prefix matches itself and its submodules
LAYERS = (
    ("leaves", ("errors", "_arrays", "_names", "_casadi_lock", "_model_cache", "_complex_step", "_callable_module",
                "_blas", "_disk_cache", "compiled",
                "io")),
    ("vehicle", ("vehicle", "vehicle_schema", "vehicle_checks", "inertia")),
    ("dynamics", ("dynamics",)),
    ("trim", ("operating_point", "trim_equations", "trim")),
    ("linear", ("linear",)),
    ("linearise", ("jacobians", "linearise")),
    ("design", ("disturbance", "gains", "costs", "law_files")),
    ("analysis", ("analysis",)),
    ("simulate", ("simulate",)),
    ("compare", ("compare",)),
    ("plotting", ("plotting",)),
    ("examples", ("examples",)),
    ("app", ("app",)),
    ("face", ("",)),  # the package's __init__ only (matched exactly, see layer_of)
    ("commands", ("cli", "bench", "__main__")),
)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def package_modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def _targets(node: ast.AST, module: str, is_package: bool, modules: dict[str, Path]) -> list[str]:
    """The package modules one import statement names (unknown ones as they are written)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name == PACKAGE or a.name.startswith(PACKAGE + ".")]
    if not isinstance(node, ast.ImportFrom):
        return []
    if node.level:
        base = module.split(".") if is_package else module.split(".")[:-1]
        base = base[: len(base) - node.level + 1]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    if not (target == PACKAGE or target.startswith(PACKAGE + ".")):
        return []
    # "from .pkg import mod" names the submodule; "from .mod import name" the module
    subs = [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in modules]
    return subs if len(subs) == len(node.names) else [target, *subs]


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    """ids of the nodes inside ``if TYPE_CHECKING:`` blocks (imports for annotations only)."""
    inside: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.body:
                inside.update(id(n) for n in ast.walk(child))
    return inside


def import_edges(runtime: bool = False) -> dict[str, set[str]]:
    """``module -> {modules it imports}`` over the whole package (self-imports dropped).

    ``runtime=True`` leaves out the imports under ``if TYPE_CHECKING:``, which never run:
    the cycle check is about the imports Python executes, the layer order about all of them.
    """
    modules = package_modules()
    edges: dict[str, set[str]] = {m: set() for m in modules}
    for module, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        skip = _type_checking_nodes(tree) if runtime else set()
        for node in ast.walk(tree):
            if id(node) in skip:
                continue
            for target in _targets(node, module, path.name == "__init__.py", modules):
                if target != module:
                    edges[module].add(target)
    return edges


def layer_of(module: str) -> int | None:
    """Index in :data:`LAYERS` of a module (``auv_symbolic.X.Y``), None if unplaced."""
    if module == PACKAGE:
        return next(i for i, (name, _) in enumerate(LAYERS) if name == "face")
    rest = module[len(PACKAGE) + 1:]
    for i, (_, prefixes) in enumerate(LAYERS):
        if any(p and (rest == p or rest.startswith(p + ".")) for p in prefixes):
            return i
    return None


def find_cycle(edges: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the graph as a list of modules (first == last), or None."""
    state: dict[str, int] = {}  # 1: on the stack, 2: done
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in sorted(edges.get(m, ())):
            if state.get(n) == 1:
                return stack[stack.index(n):] + [n]
            if n not in state and (found := visit(n)):
                return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(edges):
        if m not in state and (found := visit(m)):
            return found
    return None


def test_every_import_names_an_existing_module():
    modules = package_modules()
    stale = sorted(f"{m} -> {t}" for m, targets in import_edges().items() for t in targets if t not in modules)
    assert not stale, f"imports of modules that do not exist: {stale}"


def test_every_module_has_a_layer():
    unplaced = sorted(m for m in package_modules() if layer_of(m) is None)
    assert not unplaced, f"modules in no layer (add them to LAYERS and the docstring): {unplaced}"


def test_import_graph_has_no_cycle():
    cycle = find_cycle(import_edges(runtime=True))
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_every_import_points_down_the_pipeline():
    upward = []
    for module, targets in import_edges().items():
        for target in targets:
            if layer_of(target) is not None and layer_of(module) is not None and layer_of(target) > layer_of(module):
                upward.append(f"{module} ({LAYERS[layer_of(module)][0]}) -> {target} ({LAYERS[layer_of(target)][0]})")
    assert not upward, "imports against the pipeline order:\n" + "\n".join(sorted(upward))


def _in(module: str, package: str) -> bool:
    return module == f"{PACKAGE}.{package}" or module.startswith(f"{PACKAGE}.{package}.")


def test_bench_never_imports_cli_and_cli_imports_bench_only_to_run_one():
    edges = import_edges()
    bench_to_cli = sorted(f"{m} -> {t}" for m, ts in edges.items() if _in(m, "bench") for t in ts if _in(t, "cli"))
    assert not bench_to_cli, f"bench imports cli: {bench_to_cli}"
    cli_to_bench = sorted(m for m, ts in edges.items() if _in(m, "cli") and any(_in(t, "bench") for t in ts))
    assert cli_to_bench == [f"{PACKAGE}.cli.bench"], cli_to_bench


def test_sweep_does_not_depend_on_the_demo():
    edges = import_edges()
    seen, todo = set(), [f"{PACKAGE}.app.sweep"]
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo.extend(edges.get(m, ()))
    assert f"{PACKAGE}.app.demo" not in seen


def test_the_checker_sees_what_it_must():
    # the rules above pass vacuously if the parser misses edges: pin a few known ones
    edges = import_edges()
    assert f"{PACKAGE}.errors" in edges[f"{PACKAGE}._arrays"]
    assert f"{PACKAGE}.dynamics.model" in edges[f"{PACKAGE}.app.case"]     # from ..dynamics.model import
    assert f"{PACKAGE}.simulate" in edges[f"{PACKAGE}.app.case"]           # a name from a package
    assert f"{PACKAGE}.bench.linearise" in edges[f"{PACKAGE}.cli.bench"]   # from ..bench import linearise
    assert f"{PACKAGE}.app.report" in edges[f"{PACKAGE}.cli.demo"]         # inside a function
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert layer_of(PACKAGE) == len(LAYERS) - 2 and layer_of(f"{PACKAGE}.linearise") != layer_of(f"{PACKAGE}.linear")


#: the small shared leaves whose private helpers any module may use
SHARED_LEAVES = ("_arrays", "_names", "_casadi_lock", "_model_cache", "_complex_step", "_callable_module", "errors")
#: the size above which a module holds more than one concept (issue: "no module over about 600 lines")
MAX_MODULE_LINES = 640


def private_imports() -> list[str]:
    """``module -> target.name`` for every private name imported from another module of
    the package, except from :data:`SHARED_LEAVES` (and a package's own ``__init__``)."""
    modules = package_modules()
    found = []
    for module, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if not isinstance(node, ast.ImportFrom):
                continue
            targets = _targets(node, module, path.name == "__init__.py", modules)
            target = targets[0] if targets else None
            if target is None or target.rsplit(".", 1)[-1] in SHARED_LEAVES:
                continue
            for alias in node.names:
                if alias.name.startswith("_") and not alias.name.startswith("__"):
                    found.append(f"{module} imports {alias.name} from {target}")
    return sorted(found)


def test_no_module_imports_another_modules_private_names():
    assert not private_imports(), "private names imported across modules:\n" + "\n".join(private_imports())


def test_no_exec_or_eval_and_no_oversized_module():
    offenders, long = [], []
    for module, path in package_modules().items():
        text = path.read_text(encoding="utf-8")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("exec", "eval"):
                offenders.append(f"{module}:{node.lineno} {node.func.id}()")
        if len(text.splitlines()) > MAX_MODULE_LINES:
            long.append(f"{module}: {len(text.splitlines())} lines")
    assert not offenders, offenders
    assert not long, f"modules over {MAX_MODULE_LINES} lines (split them by concept): {long}"


def main() -> None:
    edges = import_edges()
    by_layer: dict[int, list[str]] = defaultdict(list)
    for module in edges:
        by_layer[layer_of(module) if layer_of(module) is not None else -1].append(module)
    total = 0
    for i in sorted(by_layer):
        print(f"## {LAYERS[i][0] if i >= 0 else 'UNPLACED'}")
        for module in sorted(by_layer[i]):
            targets = sorted(edges[module])
            total += len(targets)
            short = [t[len(PACKAGE) + 1:] or PACKAGE for t in targets]
            print(f"{module[len(PACKAGE) + 1:] or PACKAGE} -> {', '.join(short) if short else '(nothing)'}")
    cycle = find_cycle(edges)
    print(f"\n{len(edges)} modules, {total} edges; cycle: {' -> '.join(cycle) if cycle else 'none'}")


if __name__ == "__main__":
    main()
