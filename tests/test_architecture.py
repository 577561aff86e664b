"""The package's shape: imports point downward only, no cycles, no module imports the top package,
and modules stay small.  The layers are those of docs/architecture.md."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "tyrefit"

#: lower numbers are lower layers; a module may import only its own package or a lower layer
LAYERS = {
    "exceptions": 0, "_version": 0, "data": 0,
    "outputs": 1, "printfuncs": 1, "codegen": 1, "extras": 1,
    "io": 2,
    "vehicle": 3, "model": 3,
    "fitting": 4, "params": 4, "synth": 4,
    "diagnostics": 5, "compare": 5, "validate": 5, "derived_fit": 5, "export": 5, "live": 5,
    "batch": 6,
    "report": 6,
    "race": 7,
    "cli": 8, "__main__": 9, "tyrefit": 10,
}
MAX_LINES = 520


def _name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_name(p): p for p in ROOT.rglob("*.py")}


def _imports(name: str, path: Path) -> set[str]:
    """tyrefit modules ``name`` imports (anywhere in it, lazy imports too; not under TYPE_CHECKING)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()

    class Visitor(ast.NodeVisitor):
        def visit_If(self, node):
            test = node.test
            if getattr(test, "id", None) == "TYPE_CHECKING" or getattr(test, "attr", None) == "TYPE_CHECKING":
                for child in node.orelse:
                    self.visit(child)
                return
            self.generic_visit(node)

        def visit_Import(self, node):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "tyrefit")

        def visit_ImportFrom(self, node):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "tyrefit":
                return
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                found.add(sub if sub in MODULES else target)

    Visitor().visit(ast.parse(path.read_text()))
    return {m for m in found if m in MODULES and m != name}


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _layer(module: str) -> tuple[str, int]:
    top = module.split(".")[1] if "." in module else "tyrefit"
    return top, LAYERS[top]


def test_every_package_has_a_layer():
    assert {_layer(m)[0] for m in MODULES} <= set(LAYERS)


def test_imports_point_down_only():
    upward = []
    for m, targets in GRAPH.items():
        top, rank = _layer(m)
        for t in targets:
            ttop, trank = _layer(t)
            if ttop != top and trank >= rank:
                upward.append(f"{m} -> {t}")
    assert not upward, upward


def test_no_import_cycles():
    state: dict[str, int] = {}
    cycles = []

    def visit(m, stack):
        state[m] = 1
        stack.append(m)
        for t in sorted(GRAPH[m]):
            if state.get(t) == 1:
                cycles.append(" -> ".join(stack[stack.index(t):] + [t]))
            elif t not in state:
                visit(t, stack)
        stack.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m, [])
    assert not cycles, cycles


def test_no_module_imports_the_top_package():
    assert not [m for m, targets in GRAPH.items() if "tyrefit" in targets and m != "tyrefit.__main__"]


def test_modules_stay_small():
    long = {m: n for m, p in MODULES.items() if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, long
