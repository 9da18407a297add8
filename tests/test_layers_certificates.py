"""The certificate verifiers import nothing of the float solver tier, directly or through each other.

A certificate is re-proven in arb alone: the modules that read and check certificates
(the engine's format and registry, the kinds of ``certify``, the entry point) may import the proof
tier (``rigorous``, python-flint), numpy, sympy and each other, never the float tier that wrote the
certificate. Imports are read with ``ast``, function-local ones included, and followed through the
repository's modules (package ``__init__`` files aside: a package import is not a use).
"""
import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("intervalcdpr", "certify", "solvers")

VERIFIERS = ("intervalcdpr.certificate", "certify.certificates", "certify.wfw_certificate",
             "certify.sensitivity_certificate", "certify.arb_robot", "certify.arb_cables", "certify.dgp_checker",
             "intervalcdpr.cover_tree")
FLOAT_TIER = {f"intervalcdpr.{m}" for m in ("interval", "expr", "contractors", "krawczyk", "backward", "linalg",
                                              "rounding", "_rounding", "solver", "paver", "parallel", "search")}
FLOAT_TIER |= {"certify.wfw", "certify.sensitivity"}
# the writers use the float tier (classifiers, float heuristics); the verifiers must not reach them
WRITERS = {"certify.wfw_certificate_writer", "certify.sensitivity_certificate_writer", "solvers.dgp_certificate"}


def _module_names() -> set[str]:
    names = set()
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            names.add(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def _path(module: str) -> pathlib.Path:
    base = ROOT.joinpath(*module.split("."))
    return base.with_suffix(".py") if base.with_suffix(".py").exists() else base / "__init__.py"


def imports_in(source: str, module: str, is_package: bool, known: set[str]) -> set[str]:
    """The repository modules that the source of ``module`` imports anywhere (relative imports
    resolved; ``from pkg import name`` counts as ``pkg.name`` when that is a module)."""
    package = module if is_package else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                target = ".".join(parts[:len(parts) - node.level + 1] + ([node.module] if node.module else []))
            else:
                target = node.module
            targets = [target] + [f"{target}.{a.name}" for a in node.names]
        else:
            continue
        found |= {t for t in targets if t in known}
    return found


def imports_of(module: str, known: set[str]) -> set[str]:
    path = _path(module)
    return imports_in(path.read_text(), module, path.name == "__init__.py", known)


def reachable(start: str, known: set[str]) -> dict[str, str]:
    """Every repository module reached from ``start`` through imports, with the module importing it."""
    seen, todo = {start: ""}, [start]
    while todo:
        mod = todo.pop()
        for dep in imports_of(mod, known):
            if dep not in seen and dep not in PACKAGES:
                seen[dep] = mod
                todo.append(dep)
    return seen


@pytest.mark.parametrize("verifier", VERIFIERS)
def test_verifier_is_independent_of_the_float_tier(verifier):
    known = _module_names()
    assert verifier in known
    reached = reachable(verifier, known)
    forbidden = FLOAT_TIER | WRITERS
    bad = {m: by for m, by in reached.items() if m in forbidden or m.startswith(("solvers", "intervalcdpr.cli"))}
    assert not bad, f"{verifier} reaches {', '.join(f'{m} (imported by {by})' for m, by in bad.items())}"


def test_the_check_sees_function_local_and_relative_imports():
    """A float-tier import inside a function of a verifier (here a relative one) is found."""
    known = _module_names()
    source = "import json\n\ndef verify(data):\n    from .paver import Paver\n    from . import interval\n"
    found = imports_in(source, "intervalcdpr.certificate", False, known)
    assert {"intervalcdpr.paver", "intervalcdpr.interval"} <= found and "json" not in found
    assert "certify.wfw" in imports_of("certify.wfw_certificate_writer", known)
