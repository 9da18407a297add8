"""The layers of the code, read from the sources: ``control`` -> ``certify`` -> ``solvers`` -> ``intervalcdpr`` (engine).

Every import of every module is parsed (function-local ones too). The engine imports
neither ``solvers`` nor ``certify``; ``solvers`` imports only the engine; ``certify``
the engine and ``solvers``; ``control`` those three; only the CLI (``intervalcdpr.cli``) imports every layer and
nothing imports the CLI. There is no import cycle between modules, no private name
(``_x``) is imported from another module, and the certificate verifiers import nothing
of the float solver tier (directly or through other project modules). On failure the
import graph is printed.
"""
from __future__ import annotations

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
PACKAGES = ("intervalcdpr", "solvers", "certify", "control")

#: what each layer may import
ALLOWED = {"engine": {"engine"}, "solvers": {"engine", "solvers"}, "certify": {"engine", "solvers", "certify"},
           "control": {"engine", "solvers", "certify", "control"},
           "cli": {"engine", "solvers", "certify", "control", "cli"}}

#: modules that check certificates, and what they must not reach
VERIFIERS = ("intervalcdpr.rigorous", "intervalcdpr.certificate", "certify.certificates", "certify.wfw_certificate",
             "certify.sensitivity_certificate", "certify.arb_robot")
FLOAT_TIER = ("intervalcdpr.interval", "intervalcdpr.expr", "intervalcdpr.contractors", "intervalcdpr.krawczyk",
              "intervalcdpr.backward", "intervalcdpr.linalg", "intervalcdpr.rounding", "intervalcdpr.solver",
              "intervalcdpr.paver", "intervalcdpr.parallel", "intervalcdpr.polytope", "certify.wfw",
              "certify.sensitivity", "solvers")


def layer(module: str) -> str:
    if module == "intervalcdpr.cli" or module.startswith("intervalcdpr.cli."):
        return "cli"
    top = module.split(".")[0]
    return {"intervalcdpr": "engine"}.get(top, top)


def module_name(path: pathlib.Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(source: str, module: str, is_package: bool, known: set[str]) -> list[tuple[str, str | None, int]]:
    """``(imported module, imported name or None, line)`` for every project import in ``source``."""
    out = []
    pkg = module if is_package else module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] in PACKAGES:
                    out.append((a.name, None, node.lineno))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] not in PACKAGES:
                continue
            for a in node.names:
                sub = f"{target}.{a.name}"
                if sub in known:        # ``from pkg import module``
                    out.append((sub, None, node.lineno))
                else:
                    out.append((target, a.name, node.lineno))
    return out


def project_modules() -> dict[str, tuple[pathlib.Path, bool]]:
    mods = {}
    for pkg in PACKAGES:
        for p in sorted((ROOT / pkg).rglob("*.py")):
            mods[module_name(p)] = (p, p.name == "__init__.py")
    return mods


def import_graph(sources: dict[str, tuple[str, bool]] | None = None):
    """``{module: [(target, name, line), ...]}`` over the project (or over ``sources``, for self-tests)."""
    if sources is None:
        sources = {m: (p.read_text(), is_pkg) for m, (p, is_pkg) in project_modules().items()}
    known = set(sources)
    return {m: imports_of(src, m, is_pkg, known) for m, (src, is_pkg) in sources.items()}


def problems(graph) -> list[str]:
    """Every broken rule, one line each."""
    out = []
    for mod, deps in sorted(graph.items()):
        for target, name, line in deps:
            if layer(target) not in ALLOWED[layer(mod)]:
                out.append(f"upward import: {mod}:{line} imports {target} ({layer(mod)} -> {layer(target)})")
            if name is not None and name.startswith("_") and not name.startswith("__") and target != mod:
                out.append(f"private name: {mod}:{line} imports {name} from {target}")
    edges = {m: sorted({t for t, _, _ in deps if t in graph and t != m}) for m, deps in graph.items()}
    # cycles: Tarjan's strongly connected components
    index, low, stack, on, comps, counter = {}, {}, [], set(), [], [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges[v]:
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
                comps.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            strong(v)
    out += [f"import cycle: {' <-> '.join(c)}" for c in comps]
    for v in VERIFIERS:
        if v not in graph:
            continue
        seen, todo = set(), [v]
        while todo:        # everything the verifier reaches inside the project
            m = todo.pop()
            for t in edges.get(m, ()):
                if t not in seen:
                    seen.add(t)
                    todo.append(t)
        bad = sorted(t for t in seen | {t for t, _, _ in graph[v]}
                     if any(t == f or t.startswith(f + ".") for f in FLOAT_TIER))
        if bad:
            out.append(f"verifier {v} reaches the float tier: {', '.join(bad)}")
    return out


def render(graph) -> str:
    return "\n".join(f"{m} -> {', '.join(sorted({t for t, _, _ in deps})) or '-'}" for m, deps in sorted(graph.items()))


def test_layers_hold():
    graph = import_graph()
    found = problems(graph)
    assert not found, "\n".join(found) + "\n\nimport graph:\n" + render(graph)


def test_verifier_modules_exist():
    mods = project_modules()
    assert "intervalcdpr.certificate" in mods and "intervalcdpr.rigorous" in mods
    assert any(v in mods for v in VERIFIERS if v.startswith("certify."))


@pytest.mark.parametrize("module, source, is_pkg, expect", [
    ("intervalcdpr.solver", "def f():\n    from solvers.dgp import solve_dgp\n", False, "upward import"),
    ("intervalcdpr.paver", "from certify import wfw\n", False, "upward import"),
    ("solvers.dgp", "from certify.wfw import WFWClassifier\n", False, "upward import"),
    ("certify.wfw", "from intervalcdpr.cli import main\n", False, "upward import"),
    ("certify.wfw", "from control.servo import simulate_servo\n", False, "upward import"),
    ("certify.wfw", "from intervalcdpr.linalg import _gamma\n", False, "private name"),
    ("intervalcdpr.certificate", "from .interval import add\n", False, "float tier"),
    ("intervalcdpr.interval", "from . import linalg\n", False, "import cycle"),
])
def test_checker_catches(module, source, is_pkg, expect):
    """The checker itself: a forbidden import added to a real module is reported."""
    sources = {m: (p.read_text(), pkg) for m, (p, pkg) in project_modules().items()}
    if expect == "import cycle":     # make linalg import interval back, whatever it does today
        sources["intervalcdpr.linalg"] = (sources["intervalcdpr.linalg"][0] + "\nfrom . import interval\n", False)
    src, pkg = sources.get(module, ("", is_pkg))
    sources[module] = (src + "\n" + source, pkg)
    found = problems(import_graph(sources))
    assert any(expect in f for f in found), found


def test_verifier_loads_no_float_tier_at_run_time():
    """Importing the certificate checker (every kind) loads none of the float tier's modules."""
    import subprocess
    import sys

    code = ("import sys, certify.certificates; "
            f"bad = [m for m in sys.modules if any(m == f or m.startswith(f + '.') for f in {FLOAT_TIER!r})]; "
            "print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
