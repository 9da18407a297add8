"""Portable certificates of solutions, and their independent verification in arb.

A certificate file (JSON, ``"format": "intervalcdpr-certificate"``, version 1)
holds everything needed to re-prove its claims without the solver::

    {
      "format": "intervalcdpr-certificate", "version": 1, "kind": "roots",
      "problems": [                                          # e.g. one per taut-cable set
        {"variables": ["x1", "y1", ...],
         "equations": ["(-x1 + x2)**2 + ... - 2", ...],    # sympy syntax, exact rationals
         "roots": [{"unique": {"lo": ["0x1.68p+1", ...], "hi": [...]}}, ...],
         "meta": {...}},                                    # free-form context (robot, taut set, ...)
        ...],
      "meta": {...}
    }

Box endpoints are written with ``float.hex`` so that they are the exact
binary numbers the claims are about. Each root claims: *the system has
exactly one zero in the closed box* ``[lo, hi]``. :func:`verify` re-checks
every claim with the Krawczyk test in ball arithmetic
(:class:`intervalcdpr.rigorous.ArbSystem`), using nothing of the float tier.
Equations may use + - * / **, sqrt, sin, cos, tan, exp, log, atan, asin,
acos and pi; any other name is refused.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass

import sympy

FORMAT = "intervalcdpr-certificate"
VERSION = 1
_ALLOWED = {"sqrt", "sin", "cos", "tan", "exp", "log", "atan", "asin", "acos", "pi"}


class CertificateError(ValueError):
    """A certificate file is malformed (names the field)."""


def _exact(expr: sympy.Expr) -> sympy.Expr:
    # a sympy Float is its exact binary value; write it as that rational
    return expr.replace(lambda e: e.is_Float, lambda e: sympy.Rational(e))


def root_problem(equations, symbols, boxes, meta: dict | None = None) -> dict:
    """One problem of a certificate: ``boxes`` (pairs ``(lo, hi)``), each claimed to hold exactly one zero."""
    return {
        "variables": [str(s) for s in symbols],
        "equations": [str(_exact(sympy.sympify(e))) for e in equations],
        "roots": [{"unique": {"lo": [float(v).hex() for v in lo], "hi": [float(v).hex() for v in hi]}}
                  for lo, hi in boxes],
        "meta": meta or {},
    }


def root_certificate(problems: list[dict], meta: dict | None = None) -> dict:
    """A certificate made of :func:`root_problem` entries."""
    return {"format": FORMAT, "version": VERSION, "kind": "roots", "problems": problems, "meta": meta or {}}


def _parse_equation(text: str, names: dict, where: str) -> sympy.Expr:
    if not isinstance(text, str) or not re.fullmatch(r"[A-Za-z0-9_+\-*/(). ]+", text):
        raise CertificateError(f"{where}: not an expression in the allowed syntax")
    words = set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", text))
    unknown = words - set(names) - _ALLOWED
    if unknown:
        raise CertificateError(f"{where}: unknown name {sorted(unknown)[0]!r}")
    local = dict(names)
    local.update({n: getattr(sympy, n) for n in _ALLOWED})
    try:
        return sympy.parse_expr(text, local_dict=local, global_dict={"Integer": sympy.Integer,
                                                                      "Rational": sympy.Rational,
                                                                      "Float": sympy.Float,
                                                                      "Symbol": sympy.Symbol})
    except Exception as exc:  # sympy raises many kinds
        raise CertificateError(f"{where}: cannot parse ({exc.__class__.__name__})") from exc


def _hexes(values, where: str) -> list[float]:
    try:
        return [float.fromhex(v) if isinstance(v, str) else float(v) for v in values]
    except (TypeError, ValueError) as exc:
        raise CertificateError(f"{where}: expected hexadecimal floats") from exc


@dataclass
class Verification:
    ok: bool
    lines: list[str]


@dataclass
class _ProblemCheck:
    ok: bool
    lines: list[str]
    total: int
    proven: int


def verify(data: dict) -> Verification:
    """Re-prove every claim of a certificate in arb; ``ok`` only if all hold."""
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CertificateError("format: not an intervalcdpr certificate")
    if data.get("version") != VERSION:
        raise CertificateError(f"version: {data.get('version')!r} is not supported (this verifier reads {VERSION})")
    if data.get("kind") != "roots":
        raise CertificateError(f"kind: {data.get('kind')!r} is not supported (roots)")
    problems = data.get("problems")
    if not isinstance(problems, list):
        raise CertificateError("problems: expected a list")
    lines, ok, total, proven = [], True, 0, 0
    for p, prob in enumerate(problems):
        v = _verify_problem(prob, f"problems[{p}]")
        label = prob.get("meta", {}).get("label", f"problem {p + 1}") if isinstance(prob.get("meta"), dict) else f"problem {p + 1}"
        lines.extend(f"{label}: {line}" for line in v.lines)
        ok &= v.ok
        total += v.total
        proven += v.proven
    lines.append(f"{proven} of {total} claims proven; {'all hold' if ok else 'NOT all hold'}")
    return Verification(ok, lines)


def _verify_problem(data: dict, where: str):
    from .rigorous import ArbSystem

    if not isinstance(data, dict):
        raise CertificateError(f"{where}: expected a table")
    var_names = data.get("variables")
    if not isinstance(var_names, list) or not all(isinstance(v, str) and v.isidentifier() for v in var_names):
        raise CertificateError(f"{where}.variables: expected a list of names")
    syms = {n: sympy.Symbol(n) for n in var_names}
    eq_texts = data.get("equations")
    if not isinstance(eq_texts, list) or len(eq_texts) != len(var_names):
        raise CertificateError(f"{where}.equations: expected one equation per variable")
    eqs = [_parse_equation(t, syms, f"{where}.equations[{i}]") for i, t in enumerate(eq_texts)]
    arb = ArbSystem(eqs, [syms[n] for n in var_names])
    roots = data.get("roots")
    if not isinstance(roots, list):
        raise CertificateError(f"{where}.roots: expected a list")
    import numpy as np

    lines, ok = [], True
    boxes, kboxes = [], []
    for k, r in enumerate(roots):
        try:
            lo = _hexes(r["unique"]["lo"], f"{where}.roots[{k}].unique.lo")
            hi = _hexes(r["unique"]["hi"], f"{where}.roots[{k}].unique.hi")
        except (KeyError, TypeError) as exc:
            raise CertificateError(f"{where}.roots[{k}]: expected unique.lo and unique.hi") from exc
        if len(lo) != len(var_names) or len(hi) != len(var_names):
            raise CertificateError(f"{where}.roots[{k}]: box has the wrong number of coordinates")
        proof = arb.krawczyk_check(np.array(lo), np.array(hi))
        ok &= bool(proof.proven)
        boxes.append((np.array(lo), np.array(hi)))
        kboxes.append((np.asarray(proof.k_lo), np.asarray(proof.k_hi)))
        status = "proven: exactly one zero in the box" if proof.proven else f"NOT proven ({proof.reason})"
        lines.append(f"root {k + 1}: {status}")
    # distinct claims: where two boxes overlap, the zero of one (inside its
    # Krawczyk image K) must be proven outside the other box
    for i in range(len(boxes)):
        for j in range(i):
            (ai, bi), (aj, bj) = boxes[i], boxes[j]
            if np.all((ai <= bj) & (aj <= bi)):
                (ki_lo, ki_hi), (kj_lo, kj_hi) = kboxes[i], kboxes[j]
                apart = np.any((ki_hi < aj) | (ki_lo > bj)) or np.any((kj_hi < ai) | (kj_lo > bi))
                if not apart:
                    ok = False
                    lines.append(f"roots {j + 1} and {i + 1}: not proven distinct (overlapping boxes)")
    proven = sum(1 for line in lines if ": proven" in line)
    return _ProblemCheck(ok, lines, len(roots), proven)


def verify_file(path: str) -> Verification:
    try:
        with open(path) as fh:
            data = json.load(fh)
    except (OSError, UnicodeDecodeError) as exc:
        raise CertificateError(f"certificate {path}: cannot read it ({exc.__class__.__name__})") from exc
    except json.JSONDecodeError as exc:
        raise CertificateError(f"certificate {path}: malformed JSON ({exc.msg})") from exc
    return verify(data)
