"""The package's layers, read from its source: no import cycles between its modules, and
``lookout.wire`` below ``lookout.client`` below ``lookout.commands``.

The import graph is built with ``ast`` from every ``import`` statement of every module,
wherever it stands (module level, inside functions, under ``if TYPE_CHECKING``): a lazy import
is still a dependency. ``from package import name`` depends on ``package.name`` when that is a
module of the package, else on ``package`` itself. A module's implicit import of its parent
packages is not an edge. The codec extension ``lookout._wire`` (compiled from Rust) is a node
whose one edge is what it imports: ``lookout.wire.errors``, for the exceptions it raises.
"""

from __future__ import annotations

import ast
from pathlib import Path

import lookout

PACKAGE_DIR = Path(lookout.__file__).resolve().parent


def module_name(path: Path) -> str:
    parts = ["lookout", *path.relative_to(PACKAGE_DIR).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(path): path for path in sorted(PACKAGE_DIR.rglob("*.py"))}


def imports_of(name: str, path: Path, known: set[str]) -> set[str]:
    """The package's modules that module ``name`` imports."""
    is_package = path.name == "__init__.py"
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = name.split(".") if is_package else name.split(".")[:-1]
                anchor = anchor[: len(anchor) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base for alias in node.names]
        else:
            continue
        for target in targets:
            while target and target not in known:  # `import lookout.wire.errors.X`-style tails
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


#: The compiled modules of the package and the package modules each imports.
EXTENSIONS = {"lookout._wire": {"lookout.wire.errors"}}


def import_graph() -> dict[str, set[str]]:
    found = modules()
    known = set(found) | set(EXTENSIONS)
    return {**{name: imports_of(name, path, known) for name, path in found.items()}, **EXTENSIONS}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle through each strongly connected component of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for succ in sorted(graph[node]):
            if succ not in index:
                visit(succ)
                low[node] = min(low[node], low[succ])
            elif succ in on_stack:
                low[node] = min(low[node], index[succ])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return components


def test_the_graph_sees_the_package() -> None:
    graph = import_graph()
    assert {"lookout", "lookout.wire", "lookout._wire", "lookout.client.vec_env", "lookout.commands.cli"} <= graph.keys()
    # A module-level import, a function-level one and a `from package import module` one.
    assert "lookout._wire" in graph["lookout.wire"]
    assert "lookout.client.vec_env" in graph["lookout"]
    assert "lookout.commands.bench.netns" in graph["lookout.commands.bench.command"]


def test_there_are_no_import_cycles() -> None:
    assert cycles(import_graph()) == []


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def layer_violations(lower: str, upper: tuple[str, ...]) -> list[tuple[str, str]]:
    return [
        (name, target)
        for name, targets in import_graph().items()
        if name == lower or name.startswith(lower + ".")
        for target in sorted(targets)
        if any(target == u or target.startswith(u + ".") for u in upper)
    ]


def test_the_wire_imports_neither_the_client_nor_the_commands() -> None:
    assert layer_violations("lookout.wire", ("lookout.client", "lookout.commands")) == []


def test_the_client_does_not_import_the_commands() -> None:
    assert layer_violations("lookout.client", ("lookout.commands",)) == []


def test_every_module_says_what_it_is_for() -> None:
    undocumented = [name for name, path in modules().items() if not ast.get_docstring(ast.parse(path.read_text()))]
    assert undocumented == []


#: The one command composed of others: a grid is training runs and their evaluations.
COMPOSED = {"lookout.commands.experiment": {"lookout.commands.train", "lookout.commands.evaluate"}}


def command_scopes() -> dict[str, str]:
    """Each command's module, or its package when it is made of several modules."""
    from lookout.commands import cli, workers

    scopes = {}
    for command in cli.COMMANDS + workers.COMMANDS:
        module = command.run.__module__
        package = module.rpartition(".")[0]
        scopes[command.name] = package if package != "lookout.commands" else module
    return scopes


def test_a_command_imports_shared_modules_not_another_command() -> None:
    scopes = set(command_scopes().values())
    inside = lambda name, scope: name == scope or name.startswith(scope + ".")
    crossing = [
        (name, target)
        for name, targets in import_graph().items()
        for own in scopes
        if inside(name, own)
        for target in sorted(targets)
        for other in scopes - {own}
        if inside(target, other) and other not in COMPOSED.get(own, set())
    ]
    assert crossing == []
    assert {"lookout.commands.train", "lookout.commands.status", "lookout.commands.report"} <= scopes
