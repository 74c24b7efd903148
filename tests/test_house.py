"""The house stands: imports point down the floors, no import cycle between modules, no private name imported
from another module, no code in strings, and no I/O in the pure game.

Every module of sim/, logs/, policies/, bridge/ and swarm/ is parsed with `ast` (nothing is imported). What counts
as an import:
- module-level imports and lazy ones inside functions, both for the floors and for cycles: a lazy import still
  ties the two modules together, it only hides the tie until the function runs (`if TYPE_CHECKING:` blocks are
  left out: they never run);
- imports inside string constants that parse as Python (code run by `python -c`): they count for the floors and
  for private names, and are reported themselves, since a child process should start with `python -m` on a public
  module.

FLOORS is the one table of floors (docs/DESIGN.md; README.md's Layout shows the same). The MAVLink contract
(`sim.mavlink`) imports nothing of the project: only pymavlink and the standard library. KNOWN_DEBT lists what the
tree still breaks, each with its reason: it may only shrink. The test fails on a violation not in the list, and on
a listed entry that no longer occurs, so the list stays honest.
"""

from __future__ import annotations

import ast
import dataclasses
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# (package, floor, what lives there). A module belongs to the longest package that prefixes its name. Imports point
# down a floor, or stay inside their package; SIDEWAYS names the imports allowed between packages of one floor.
# The pure game (`sim` at floor 1) thus never imports the MAVLink contract (`sim.mavlink`, floor 1.5): that would
# point up a floor; the contract itself imports nothing of the project (CONTRACT below).
FLOORS = (
    ("sim", 1, "the pursuit game and the task: pure, batched, deterministic per seed"),
    ("logs", 1, "MCAP writer/reader and the Rerun sink"),
    ("sim.mavlink", 1.5, "the MAVLink contract: dialect, codec, modes, masks, SIM_* table, signing"),
    ("sim.sitl", 2, "each simulated UAV served as a MAVLink vehicle"),
    ("policies", 2, "scripted baselines, networks, TD3 / GA-TD3 / GM-TD3, checkpoints"),
    ("bridge", 2, "MAVLink telemetry -> world snapshot -> sim's observe() -> actor -> setpoints"),
    ("swarm", 3, "the CLI, run orchestration and the tools: benchmarks, fuzzers, fault runs"),
)
SIDEWAYS = {("logs", "sim"): "a log frame is made of the world's arrays"}
PURE = "sim"                                   # the package that may not do I/O
CONTRACT = "sim.mavlink"                       # imports only pymavlink and the standard library
CONTRACT_MAY_IMPORT = {"pymavlink"}             # besides the standard library
IO_MODULES = {"socket", "select", "selectors", "asyncio", "threading", "multiprocessing", "subprocess", "time"}

# What the tree breaks today (nothing), each with its reason. Keys are the messages `violations()` gives; each must
# still occur.
KNOWN_DEBT: dict[str, str] = {}


@dataclasses.dataclass(frozen=True)
class Import:
    source: str            # importing module, e.g. "policies.hunting"
    target: str            # imported module, e.g. "policies.scripted"
    name: str | None       # the name taken from it (`from target import name`), None for `import target`
    kind: str              # "module" (module level), "lazy" (inside a function) or "string" (code in a string)
    line: int


def modules(root: Path, packages: tuple[str, ...]) -> dict[str, Path]:
    """Dotted module name -> file, for every .py file under the top-level `packages` of `root`."""
    found = {}
    for top in packages:
        for path in sorted((root / top).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _code_in(text: str) -> ast.Module | None:
    """A string constant that parses as Python with an import in it, else None."""
    if "import" not in text:
        return None
    try:
        tree = ast.parse(text)
    except (SyntaxError, ValueError):
        return None
    return tree if any(isinstance(n, (ast.Import, ast.ImportFrom)) for n in ast.walk(tree)) else None


def _absolute(node: ast.ImportFrom, source: str, is_package: bool) -> str:
    if not node.level:
        return node.module or ""
    base = source.split(".") if is_package else source.split(".")[:-1]
    base = base[:len(base) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(source: str, tree: ast.Module, known: set[str], is_package: bool = False,
               kind: str = "module") -> list[Import]:
    """The project imports of one module (targets in `known`), with module-level / lazy / string kinds."""
    found: list[Import] = []

    def visit(node: ast.AST, lazy: bool) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child, lazy)
            return
        here = kind if kind == "string" else ("lazy" if lazy else "module")
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] in _tops(known):
                    found.append(Import(source, alias.name, None, here, node.lineno))
        elif isinstance(node, ast.ImportFrom):
            module = _absolute(node, source, is_package)
            if module.split(".")[0] in _tops(known):
                for alias in node.names:
                    sub = f"{module}.{alias.name}"
                    found.append(Import(source, sub, None, here, node.lineno) if sub in known
                                 else Import(source, module, alias.name, here, node.lineno))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and kind != "string":
            code = _code_in(node.value)
            if code is not None:
                found.extend(imports_of(source, code, known, is_package, kind="string"))
            return
        inner = lazy or isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
        for child in ast.iter_child_nodes(node):
            visit(child, inner)

    visit(tree, False)
    return found


def _tops(known: set[str]) -> set[str]:
    return {m.split(".")[0] for m in known}


def private_attributes(source: str, tree: ast.Module, known: set[str]) -> list[str]:
    """`module._name` read through a name bound to another project module (`import a.b as m; m._x`)."""
    bound = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.asname and alias.name in known:
                    bound[alias.asname] = alias.name
        elif isinstance(node, ast.ImportFrom) and node.module:
            for alias in node.names:
                if f"{node.module}.{alias.name}" in known:
                    bound[alias.asname or alias.name] = f"{node.module}.{alias.name}"
    return sorted({f"{bound[n.value.id]}.{n.attr}" for n in ast.walk(tree)
                   if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id in bound
                   and bound[n.value.id] != source and _private(n.attr)})


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def package_of(module: str, floors=FLOORS) -> tuple[str, int] | None:
    best = None
    for package, floor, _ in floors:
        if (module == package or module.startswith(package + ".")) and (best is None or len(package) > len(best[0])):
            best = (package, floor)
    return best


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            strong(v)
    return sorted(out)


def violations(root: Path = ROOT, floors=FLOORS, sideways=SIDEWAYS, pure: str = PURE,
               contract: str = CONTRACT) -> set[str]:
    """Every break of the house under `root`, one message each."""
    tops = tuple(dict.fromkeys(p.split(".")[0] for p, _, _ in floors))
    files = modules(root, tops)
    known = set(files)
    found: set[str] = set()
    edges: dict[str, set[str]] = {}
    for source, path in files.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        is_package = path.name == "__init__.py"
        src_pkg = package_of(source, floors)
        for imp in imports_of(source, tree, known, is_package):
            note = " (string)" if imp.kind == "string" else ""
            if imp.kind != "string" and imp.target != source:
                edges.setdefault(source, set()).add(imp.target)
            if imp.kind == "string":
                found.add(f"string: {source} runs code importing {imp.target}")
            dst_pkg = package_of(imp.target, floors)
            if src_pkg and dst_pkg and src_pkg[0] != dst_pkg[0]:
                if dst_pkg[1] > src_pkg[1]:
                    found.add(f"up: {source} (floor {src_pkg[1]:g}) imports {imp.target} "
                              f"(floor {dst_pkg[1]:g}){note}")
                elif dst_pkg[1] == src_pkg[1] and (src_pkg[0], dst_pkg[0]) not in sideways:
                    found.add(f"sideways: {source} imports {imp.target}{note}")
            if imp.name is not None and _private(imp.name) and imp.target != source:
                found.add(f"private: {source} imports {imp.target}.{imp.name}{note}")
            if src_pkg and src_pkg[0] == contract and dst_pkg and dst_pkg[0] != contract:
                found.add(f"contract: {source} imports {imp.target}{note}")
        for name in private_attributes(source, tree, known):
            found.add(f"private: {source} reads {name}")
        if src_pkg and src_pkg[0] == contract:
            for node in ast.walk(tree):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                    [node.module] if isinstance(node, ast.ImportFrom) and node.module and not node.level else []
                for name in names:
                    top = name.split(".")[0]
                    if top not in CONTRACT_MAY_IMPORT and top not in sys.stdlib_module_names and top not in tops:
                        found.add(f"contract: {source} imports {top}")
        if src_pkg and src_pkg[0] == pure:
            for node in ast.walk(tree):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                    [node.module] if isinstance(node, ast.ImportFrom) and node.module and not node.level else []
                for name in names:
                    if name.split(".")[0] in IO_MODULES:
                        found.add(f"io: {source} imports {name.split('.')[0]}")
    for component in cycles(edges):
        found.add("cycle: " + " <-> ".join(component))
    return found


def test_the_house_has_no_new_violations():
    new = sorted(violations() - KNOWN_DEBT.keys())
    assert not new, "imports that break the floors (tests/test_house.py, FLOORS):\n" + "\n".join(new)


def test_known_debt_still_occurs():
    paid = sorted(KNOWN_DEBT.keys() - violations())
    assert not paid, "fixed: remove from KNOWN_DEBT in tests/test_house.py:\n" + "\n".join(paid)


def test_every_module_has_a_floor():
    tops = tuple(dict.fromkeys(p.split(".")[0] for p, _, _ in FLOORS))
    assert all(package_of(m) for m in modules(ROOT, tops))


def test_the_pure_game_never_imports_the_mavlink_contract():
    assert package_of("sim.mavlink.wire") == ("sim.mavlink", 1.5) and package_of("sim.step") == ("sim", 1)
    assert package_of(CONTRACT)[1] > package_of(PURE)[1] and \
        all(package_of(CONTRACT)[1] < f for p, f, _ in FLOORS if p in ("sim.sitl", "bridge"))


def test_readme_layout_matches_the_floor_table():
    readme = (ROOT / "README.md").read_text()
    layout = readme.split("## Layout", 1)[1].split("```", 2)[1]
    rows = {}
    floor = None
    for line in layout.strip().splitlines():
        head, _, rest = line.partition("floor ")
        if rest:
            floor = float(rest.split()[0])
            line = rest.split(maxsplit=1)[1]
        package = line.split()[0].rstrip("/").replace("/", ".")
        rows[package] = floor
    assert rows == {p: f for p, f, _ in FLOORS}


def _plant(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


FLOORS_OF_PLANT = (("low", 1, "bottom"), ("high", 2, "top"))


@pytest.mark.parametrize("files, expected", [
    ({"low/a.py": "from high.b import f\n", "high/b.py": "def f():\n    pass\n"},
     "up: low.a (floor 1) imports high.b (floor 2)"),
    ({"low/a.py": "def g():\n    import high.b\n", "high/b.py": ""},
     "up: low.a (floor 1) imports high.b (floor 2)"),
    ({"low/a.py": "CODE = 'from high.b import f; f()'\n", "high/b.py": ""},
     "up: low.a (floor 1) imports high.b (floor 2) (string)"),
    ({"low/a.py": "", "high/b.py": "from low.a import _hidden\n"}, "private: high.b imports low.a._hidden"),
    ({"low/a.py": "import low.c as c\nX = c._T\n", "low/c.py": "_T = 1\n"}, "private: low.a reads low.c._T"),
    ({"low/a.py": "from low import c\n", "low/c.py": "def f():\n    from low.a import x\n"},
     "cycle: low.a <-> low.c"),
    ({"low/a.py": "from high.b import f\n", "high/b.py": "from low.a import g\n"},
     "cycle: high.b <-> low.a"),
])
def test_the_checker_fails_on_a_planted_violation(tmp_path, files, expected):
    root = _plant(tmp_path, {"low/__init__.py": "", "high/__init__.py": "", **files})
    assert expected in violations(root, FLOORS_OF_PLANT, {}, pure="")


# the real floors, planted: the pure game importing the contract, the contract importing the game or the SITL
@pytest.mark.parametrize("files, expected", [
    ({"sim/step.py": "from sim.mavlink.wire import mavlink\n"},
     "up: sim.step (floor 1) imports sim.mavlink.wire (floor 1.5)"),
    ({"sim/step.py": "def f():\n    import sim.mavlink\n"}, "up: sim.step (floor 1) imports sim.mavlink (floor 1.5)"),
    ({"sim/mavlink/wire.py": "from sim.sitl.link import Link\n"},
     "up: sim.mavlink.wire (floor 1.5) imports sim.sitl.link (floor 2)"),
    ({"sim/mavlink/wire.py": "from sim import frames\n"}, "contract: sim.mavlink.wire imports sim.frames"),
    ({"sim/mavlink/wire.py": "import numpy as np\n"}, "contract: sim.mavlink.wire imports numpy"),
])
def test_the_checker_keeps_the_contract_apart(tmp_path, files, expected):
    base = {"sim/__init__.py": "", "sim/frames.py": "", "sim/step.py": "", "sim/mavlink/__init__.py": "",
            "sim/mavlink/wire.py": "", "sim/sitl/__init__.py": "", "sim/sitl/link.py": "",
            "bridge/__init__.py": "", "logs/__init__.py": "", "policies/__init__.py": "", "swarm/__init__.py": ""}
    assert expected in violations(_plant(tmp_path, {**base, **files}))


def test_the_checker_passes_a_tree_that_points_down(tmp_path):
    root = _plant(tmp_path, {"low/__init__.py": "", "high/__init__.py": "",
                             "low/a.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import high.b\n",
                             "high/b.py": "from low.a import TYPE_CHECKING\nimport low.a as a\nY = a.__name__\n"})
    assert violations(root, FLOORS_OF_PLANT, {}, pure="") == set()
