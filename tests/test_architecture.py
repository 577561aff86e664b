"""The package's shape: imports point downward only, no cycles, no module imports the top package,
and modules stay small.  The layers are those of docs/architecture.md."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "tyrefit"

#: lower numbers are lower layers; a module may import only its own package or a lower layer
LAYERS = {
    "exceptions": 0, "_version": 0, "data": 0,
    "outputs": 1, "printfuncs": 1, "codegen": 1, "extras": 1, "yamlfile": 1,
    "io": 2,
    "vehicle": 3, "model": 3,
    "fitting": 4, "synth": 4,
    "diagnostics": 5, "compare": 5, "derived_fit": 5, "params": 5,
    "batch": 6, "export": 6, "live": 6,
    "report": 6,
    "race": 7,
    "cli": 8, "__main__": 9, "tyrefit": 10,
}
MAX_LINES = 520
#: the longest a function (or method) may be, in lines from its ``def`` to its last line
MAX_FUNCTION_LINES = 100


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


def _long_functions(path: Path) -> list[str]:
    """Functions and methods of a module longer than :data:`MAX_FUNCTION_LINES` (name: lines)."""
    tree = ast.parse(path.read_text())
    return [f"{node.name}: {node.end_lineno - node.lineno + 1}" for node in ast.walk(tree)
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES]


def test_functions_stay_short():
    long = {m: hits for m, p in MODULES.items() if (hits := _long_functions(p))}
    assert not long, long


def test_the_function_length_rule_sees_a_long_function(tmp_path):
    body = "".join(f"        x{i} = {i}\n" for i in range(MAX_FUNCTION_LINES))
    bad = tmp_path / "bad.py"
    bad.write_text(f"def short():\n    return 1\n\n\nclass A:\n    def long(self):\n{body}        return 0\n")
    assert _long_functions(bad) == [f"long: {MAX_FUNCTION_LINES + 2}"]


#: where the compiled model kernels may be called to integrate the model: the one simulator (its one-step
#: kernel in stepper), plus the modules that define them
INTEGRATORS = {"tyrefit.model.simulator", "tyrefit.model.stepper", "tyrefit.model.compile", "tyrefit.model.model"}
#: the calls that integrate: ``Kernels.simulate`` / ``Kernels.simulate_sens`` (the compiled kernels, reached
#: as ``<built model>.kernels``) and the built model's CasADi steps ``step`` / ``step_sens``
KERNEL_CALLS = ("simulate", "simulate_sens")
STEP_FUNCTIONS = ("step", "step_sens")
#: names a built thermal model goes by, for telling ``built.step`` from matplotlib's ``ax.step``
MODEL_NAMES = ("m", "model", "built", "base_model")


def _integrations(path: Path) -> list[str]:
    """Where a module integrates the thermal model past the Simulator (line: what)."""
    found = []
    tree = ast.parse(path.read_text())
    aliases = {t.id for node in ast.walk(tree) if isinstance(node, ast.Assign)
               and isinstance(node.value, ast.Attribute) and node.value.attr == "kernels"
               for t in node.targets if isinstance(t, ast.Name) and t.id != "_"}
    for node in ast.walk(tree):
        if not isinstance(node, ast.Attribute):
            continue
        receiver = node.value
        on_kernels = (isinstance(receiver, ast.Attribute) and receiver.attr == "kernels") or \
            (isinstance(receiver, ast.Name) and receiver.id in aliases)
        if node.attr in KERNEL_CALLS and on_kernels:
            found.append(f"{node.lineno}: kernels.{node.attr}")
        named = receiver.id if isinstance(receiver, ast.Name) else receiver.attr if isinstance(
            receiver, ast.Attribute) else ""
        if node.attr == "step_sens" or (node.attr in STEP_FUNCTIONS and named in MODEL_NAMES):
            found.append(f"{node.lineno}: {named}.{node.attr}")
    return found


def test_only_the_simulator_integrates_the_thermal_model():
    bypass = {m: hits for m, p in MODULES.items() if m not in INTEGRATORS and (hits := _integrations(p))}
    assert not bypass, bypass


def test_the_integration_rule_sees_a_bypass(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f(built, U, dt, p, c, x):\n    kern = built.kernels\n    return kern.simulate(U, dt, p, c, x)\n"
                   "def g(model, x, S, u, p, c, h):\n    return model.step_sens(x, S, u, u, p, c, h), "
                   "model.kernels.simulate_sens(u, h, p, c, x, S)\n")
    assert sorted(_integrations(bad)) == ["3: kernels.simulate", "5: kernels.simulate_sens", "5: model.step_sens"]
