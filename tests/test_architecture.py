"""The shape of the package: floors, no import circles, small modules, one contract.

Reads the source with ``ast`` (nothing is imported), so a violation names the file and line.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "usdwear"
MAX_MODULE_LINES = 700
#: a function longer than this is two functions (its parts deserve names)
MAX_FUNCTION_LINES = 100

#: floor of each top-level part of the package: a module imports only from its own floor or
#: below, never up (the picture in docs/architecture.md)
FLOORS = {
    "version": 0,
    "errors": 0,
    "progress": 0,
    #: the --json document of every command (header, error document)
    "json_output": 0,
    "threads": 0,
    "code_version": 0,
    #: signals held while usdwear loads its libraries (import usdwear, the command line)
    "startup": 0,
    "look": 1,
    #: file IO: images and their colour, assets through Ar, atomic writes, .tx dates
    "files": 1,
    "kernels": 1,
    #: the array contracts: mesh geometry, baked maps, UDIM tile maths
    "arrays": 1,
    "raytrace": 1,
    "schema": 2,
    "materials": 2,
    "bake": 3,
    "usd": 3,
    #: the wear layers (wear/layers/: one module per imperfection) and the stack that runs them
    "wear": 3,
    #: the artist's bound material read into the wear UV space (usd, files, arrays)
    "source": 4,
    "cache": 5,
    "output": 5,
    "pipeline": 6,
    "validate": 7,
    "preview": 7,
    #: usage maps from foot traffic: reads the stage as process does, writes maps and a layer
    "traffic": 7,
    "cli": 8,
    "__main__": 9,
}
#: parts on one floor that may use each other in one direction only: (user, used)
SAME_FLOOR = {
    ("threads", "errors"),
    ("code_version", "version"),
    ("progress", "errors"),
    ("json_output", "errors"),
    ("json_output", "version"),
}


def _modules() -> dict[str, Path]:
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found[name] = path
    return found


MODULES = _modules()


def _resolve(module: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    package = module if MODULES[module].name == "__init__.py" else module.rpartition(".")[0]
    for _ in range(node.level - 1):
        package = package.rpartition(".")[0]
    return f"{package}.{node.module}" if node.module else package


def _imports(module: str) -> list[tuple[str, int, bool]]:
    """(imported usdwear module, line, inside a function) of one module."""
    tree = ast.parse(MODULES[module].read_text())
    found = []

    def visit(node, in_function: bool):
        for child in ast.iter_child_nodes(node):
            local = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
            if isinstance(child, ast.Import):
                for alias in child.names:
                    if alias.name.startswith("usdwear"):
                        found.append((alias.name, child.lineno, in_function))
            elif isinstance(child, ast.ImportFrom):
                target = _resolve(module, child)
                if target.startswith("usdwear"):
                    for alias in child.names:
                        sub = f"{target}.{alias.name}"
                        found.append((sub if sub in MODULES else target, child.lineno, in_function))
            visit(child, local)

    visit(tree, False)
    return found


def _part(module: str) -> str:
    """The most specific key of FLOORS a module belongs to ('' for the top package)."""
    parts = module.split(".")[1:]
    for end in range(len(parts), 0, -1):
        if ".".join(parts[:end]) in FLOORS:
            return ".".join(parts[:end])
    return parts[0] if parts else ""


def test_every_part_has_a_floor():
    parts = {m.split(".")[1] for m in MODULES if "." in m}
    assert parts <= set(FLOORS), f"give these a floor in FLOORS: {sorted(parts - set(FLOORS))}"


def test_no_import_runs_up_a_floor():
    wrong = []
    for module in MODULES:
        user = _part(module)
        if not user:
            continue  # usdwear/__init__: the public facade, above everything
        for target, line, _ in _imports(module):
            used = _part(target)
            if not used:
                wrong.append(f"{MODULES[module].name}:{line} imports the top package {target}")
            elif used != user and FLOORS[used] > FLOORS[user]:
                wrong.append(
                    f"{module}:{line} ({user}, floor {FLOORS[user]}) imports {target} "
                    f"({used}, floor {FLOORS[used]})"
                )
            elif used != user and FLOORS[used] == FLOORS[user] and (user, used) not in SAME_FLOOR:
                wrong.append(f"{module}:{line} imports {target} on its own floor")
    assert not wrong, "\n".join(wrong)


def test_no_import_circles():
    graph = {m: {t for t, _, _ in _imports(m) if t in MODULES and t != m} for m in MODULES}
    # a package's __init__ re-exporting its modules is not a circle of the code
    graph = {
        m: {t for t in ts if not (m.startswith(t + ".") and MODULES[t].name == "__init__.py")}
        for m, ts in graph.items()
    }
    state: dict[str, int] = {}
    circles = []

    def walk(node, stack):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                circles.append(" -> ".join(stack[stack.index(nxt) :] + [nxt]))
            elif nxt not in state:
                walk(nxt, stack)
        stack.pop()
        state[node] = 2

    for module in sorted(graph):
        if module not in state:
            walk(module, [])
    assert not circles, "\n".join(circles)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_is_over_the_limit(module):
    lines = len(MODULES[module].read_text().splitlines())
    assert lines <= MAX_MODULE_LINES, f"{MODULES[module]}: {lines} lines"


def test_no_function_is_over_the_limit():
    long = []
    for path in MODULES.values():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append(f"{path}:{node.lineno} {node.name}: {lines} lines")
    assert not long, "\n".join(long)


#: command modules that load a subcommand's machinery only when it runs, so that
#: ``usdwear --help`` or ``usdwear plugin-path`` do not import scipy, embree and the pipeline
LAZY_COMMAND_MODULES = {
    "usdwear.cli",
    "usdwear.cli.apply",
    "usdwear.cli.process",
    "usdwear.preview.command",
    "usdwear.traffic.command",
    "usdwear.validate.command",
    # the package's public names (validate_file, RULES, ...) load on first use
    "usdwear.validate",
    # usdwear-checker: its own console script, loads the validators when it runs
    "usdwear.validate.checker",
}


def test_usdwear_is_imported_at_module_level():
    local = [
        f"{module}:{line} imports {target}"
        for module in MODULES
        if module not in LAZY_COMMAND_MODULES
        for target, line, in_function in _imports(module)
        if in_function
    ]
    assert not local, "\n".join(local)


#: the pure array code: arguments in, arrays out
KERNEL_PARTS = ("kernels", "raytrace", "bake", "wear", "materials", "look")


@pytest.mark.parametrize("part", KERNEL_PARTS)
def test_kernels_read_no_environment(part):
    path = PACKAGE / part
    for file in sorted(path.rglob("*.py")) if path.is_dir() else [path]:
        text = file.read_text()
        for call in ("os.environ", "os.getenv", "environ.get", "getenv("):
            assert call not in text, f"{file} reads the environment ({call})"
