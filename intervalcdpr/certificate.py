"""Certificate files: the format, the ``roots`` kind, the proof-tree paving layer and the registry of kinds.

A certificate is a JSON table ``{"format": FORMAT, "version": VERSION, "kind": KIND, ...}`` whose
claims can be re-proven in ball arithmetic (:mod:`intervalcdpr.rigorous`, python-flint's arb) with
no other state and nothing of the float solver tier. This module holds

* the envelope and its codec: numbers are ``float.hex`` strings (the exact binary values the claims
  are about), expressions are sympy text with exact rationals; every reader raises
  :class:`CertificateError` naming the field that is wrong;
* the ``roots`` kind (:func:`root_problem`, :func:`root_certificate`): each box holds exactly one
  zero of its system (Krawczyk test in arb);
* the paving layer shared by the kinds about boxes of a workspace (:class:`PavingModel`,
  :func:`verify_paving_boxes`, :func:`write_paving_boxes`): a claim about a box is proven by a leaf
  proof or by a split of the box into two whose claims are proven;
* the registry: :func:`verify` dispatches on ``data["kind"]`` to the verifier given to
  :func:`register_kind`. The kinds of :mod:`certify` register themselves when imported
  (:mod:`certify.certificates` imports every kind).

Contract: :func:`verify` returns ``ok`` true only if every claim of the certificate is proven, and
raises :class:`CertificateError` for a malformed one. Format: docs/certificates.md.
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from fractions import Fraction
from typing import Callable

import numpy as np
import sympy
from flint import arb

from .atomic import atomic_write_text
from .errors import InputError
from .exprtext import check_expression_text
from .rigorous import F_STRICT, ArbProgram, ArbSystem, working_precision

FORMAT = "intervalcdpr-certificate"
VERSION = 1
ROOTS_KIND = "roots"
_ALLOWED = {"sqrt", "sin", "cos", "tan", "exp", "log", "atan", "asin", "acos", "pi"}


class CertificateError(InputError):
    """A certificate file is malformed (names the field)."""


def exact_text(value) -> str:
    """The text of ``value`` (a number, a sympy expression or its text) with every float written as
    its exact binary rational, so that reading it back gives exactly the same number."""
    expr = sympy.sympify(value)
    return str(expr.replace(lambda e: e.is_Float, lambda e: sympy.Rational(e)))


def root_problem(equations, symbols, boxes, meta: dict | None = None, exist=None) -> dict:
    """One problem of a certificate: ``boxes`` (pairs ``(lo, hi)``), each claimed to hold exactly one zero.

    ``exist`` (optional, one pair per box, each inside its box): tight boxes each claimed to hold
    that zero, so that the certificate also locates the zero, not only isolates it.
    """
    roots = []
    for k, (lo, hi) in enumerate(boxes):
        r = {"unique": {"lo": [float(v).hex() for v in lo], "hi": [float(v).hex() for v in hi]}}
        if exist is not None:
            elo, ehi = exist[k]
            r["exist"] = {"lo": [float(v).hex() for v in elo], "hi": [float(v).hex() for v in ehi]}
        roots.append(r)
    return {
        "variables": [str(s) for s in symbols],
        "equations": [exact_text(e) for e in equations],
        "roots": roots,
        "meta": meta or {},
    }


def root_certificate(problems: list[dict], meta: dict | None = None) -> dict:
    """A certificate made of :func:`root_problem` entries."""
    return {"format": FORMAT, "version": VERSION, "kind": ROOTS_KIND, "problems": problems, "meta": meta or {}}


def _parse_equation(text: str, names: dict, where: str) -> sympy.Expr:
    if not isinstance(text, str) or not re.fullmatch(r"[A-Za-z0-9_+\-*/(). ]+", text):
        raise CertificateError(f"{where}: not an expression in the allowed syntax")
    words = set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", text))
    unknown = words - set(names) - _ALLOWED
    if unknown:
        raise CertificateError(f"{where}: unknown name {sorted(unknown)[0]!r}")
    # bounded before sympy sees it: "x**(9**9**9)" would be evaluated for hours
    check_expression_text(text, set(names) | {"pi"}, _ALLOWED - {"pi"}, where, CertificateError)
    local = dict(names)
    local.update({n: getattr(sympy, n) for n in _ALLOWED})
    try:
        expr = sympy.parse_expr(text, local_dict=local, global_dict={"Integer": sympy.Integer,
                                                                      "Rational": sympy.Rational,
                                                                      "Float": sympy.Float,
                                                                      "Symbol": sympy.Symbol})
    except Exception as exc:  # sympy raises many kinds
        raise CertificateError(f"{where}: cannot parse ({exc.__class__.__name__})") from exc
    if not isinstance(expr, sympy.Expr) or expr.has(sympy.zoo, sympy.nan, sympy.oo, -sympy.oo):
        raise CertificateError(f"{where}: not a finite expression (a division by zero?)")
    return expr


def parse_expression(text: str, names: dict, where: str) -> sympy.Expr:
    """The expression ``text`` of a certificate field (the allowed syntax: numbers, the ``names``
    given as sympy symbols, + - * / **, sqrt, trigonometric and exponential functions, pi),
    bounded before sympy evaluates it; CertificateError naming ``where`` if it is not one."""
    return _parse_equation(text, names, where)


def _hexes(values, where: str) -> list[float]:
    if not isinstance(values, list) or any(isinstance(v, bool) or not isinstance(v, (str, int, float))
                                           for v in values):
        raise CertificateError(f"{where}: expected a list of hexadecimal floats")
    try:
        out = [float.fromhex(v) if isinstance(v, str) else float(v) for v in values]
    except (TypeError, ValueError, OverflowError) as exc:
        raise CertificateError(f"{where}: expected hexadecimal floats") from exc
    if not all(math.isfinite(v) for v in out):
        raise CertificateError(f"{where}: values must be finite")
    return out


@dataclass
class Verification:
    """The outcome of re-proving a certificate: ``ok`` if every claim holds; ``lines``, the report."""

    ok: bool
    lines: list[str]


@dataclass
class _ProblemCheck:
    ok: bool
    lines: list[str]
    total: int
    proven: int


def verify_roots(data: dict) -> Verification:
    """Re-prove every root claim of a ``roots`` certificate in arb (Krawczyk test); ``ok`` only if all hold."""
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


def _root_box(root, key: str, n: int, where: str) -> tuple[list[float], list[float]]:
    """The box ``root[key]`` (``lo``, ``hi``: ``n`` hexadecimal floats each)."""
    try:
        lo = _hexes(root[key]["lo"], f"{where}.{key}.lo")
        hi = _hexes(root[key]["hi"], f"{where}.{key}.hi")
    except (KeyError, TypeError) as exc:
        raise CertificateError(f"{where}: expected {key}.lo and {key}.hi") from exc
    if len(lo) != n or len(hi) != n:
        raise CertificateError(f"{where}.{key}: box has the wrong number of coordinates")
    if not all(a <= b for a, b in zip(lo, hi)):
        raise CertificateError(f"{where}.{key}: box is empty (lo > hi)")
    return lo, hi


def _verify_problem(data: dict, where: str):
    if not isinstance(data, dict):
        raise CertificateError(f"{where}: expected a table")
    var_names = data.get("variables")
    if (not isinstance(var_names, list) or not var_names
            or not all(isinstance(v, str) and v.isidentifier() and len(v) <= 100 for v in var_names)
            or len(set(var_names)) != len(var_names)):
        raise CertificateError(f"{where}.variables: expected a non-empty list of distinct names")
    syms = {n: sympy.Symbol(n) for n in var_names}
    eq_texts = data.get("equations")
    if not isinstance(eq_texts, list) or len(eq_texts) != len(var_names):
        raise CertificateError(f"{where}.equations: expected one equation per variable")
    eqs = [_parse_equation(t, syms, f"{where}.equations[{i}]") for i, t in enumerate(eq_texts)]
    system = ArbSystem(eqs, [syms[n] for n in var_names])
    roots = data.get("roots")
    if not isinstance(roots, list):
        raise CertificateError(f"{where}.roots: expected a list")
    lines, ok = [], True
    boxes, kboxes = [], []
    for k, r in enumerate(roots):
        lo, hi = _root_box(r, "unique", len(var_names), f"{where}.roots[{k}]")
        proof = system.krawczyk_check(np.array(lo), np.array(hi))
        proven = bool(proof.proven)
        status = "proven: exactly one zero in the box" if proven else f"NOT proven ({proof.reason})"
        if proven and "exist" in r:
            # the zero is also located: a Krawczyk proof on the tight box inside the isolating one
            elo, ehi = _root_box(r, "exist", len(var_names), f"{where}.roots[{k}]")
            width = max(b - a for a, b in zip(elo, ehi))
            if not all(a <= c <= d <= b for a, c, d, b in zip(lo, elo, ehi, hi)):
                proven, status = False, "NOT proven (the exist box is not inside the unique box)"
            else:
                eproof = system.krawczyk_check(np.array(elo), np.array(ehi))
                if eproof.proven:
                    status += f", located in a box of width {width:.1e}"
                else:
                    proven, status = False, f"NOT proven: no zero proven in the exist box ({eproof.reason})"
        ok &= proven
        boxes.append((np.array(lo), np.array(hi)))
        kboxes.append((np.asarray(proof.k_lo), np.asarray(proof.k_hi)))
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


# ----------------------------------------------------------------------------
# the registry of kinds
# ----------------------------------------------------------------------------

#: the verifier of each kind, in the order of registration
_VERIFIERS: dict[str, Callable[[dict], Verification]] = {}


def register_kind(kind: str, verifier: Callable[[dict], Verification]) -> None:
    """Let :func:`verify` re-prove certificates of ``kind`` with ``verifier`` (called with the whole
    certificate once its envelope is checked; it raises :class:`CertificateError` for a malformed
    one). Registering another verifier for a known kind raises ValueError."""
    known = _VERIFIERS.get(kind)
    if known is not None and known is not verifier:
        raise ValueError(f"certificate kind {kind!r} is already registered")
    _VERIFIERS[kind] = verifier


def known_kinds() -> tuple[str, ...]:
    """The kinds :func:`verify` reads, in the order they were registered."""
    return tuple(_VERIFIERS)


def verify(data: dict) -> Verification:
    """Re-prove every claim of a certificate in arb with the verifier of its kind; ``ok`` only if all hold."""
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CertificateError("format: not an intervalcdpr certificate")
    if data.get("version") != VERSION:
        raise CertificateError(f"version: {data.get('version')!r} is not supported (this verifier reads {VERSION})")
    kind = data.get("kind")
    verifier = _VERIFIERS.get(kind) if isinstance(kind, str) else None
    if verifier is None:
        raise CertificateError(f"kind: {kind!r} is not supported (kinds known: {', '.join(_VERIFIERS)})")
    try:
        return verifier(data)
    except CertificateError:
        raise
    except (TypeError, KeyError, IndexError, AttributeError, ValueError, ArithmeticError, RecursionError) as exc:
        # a field the kind's readers did not foresee: the file is malformed, whatever its claims
        first = str(exc).splitlines()[0][:200] if str(exc) else ""
        raise CertificateError(f"malformed certificate ({type(exc).__name__}: {first})") from None


def read_certificate(path: str) -> dict:
    """The JSON table of the certificate file ``path`` (CertificateError if unreadable or not JSON)."""
    try:
        with open(path) as fh:
            data = json.load(fh)
    except (OSError, UnicodeDecodeError) as exc:
        raise CertificateError(f"certificate {path}: cannot read it ({exc.__class__.__name__})") from exc
    except json.JSONDecodeError as exc:
        raise CertificateError(f"certificate {path}: malformed JSON ({exc.msg})") from exc
    except RecursionError:
        raise CertificateError(f"certificate {path}: malformed JSON (nested too deeply)") from None
    if not isinstance(data, dict):
        raise CertificateError(f"certificate {path}: expected a JSON object at the top")
    return data


def verify_file(path: str) -> Verification:
    """:func:`verify` of the certificate file ``path``."""
    return verify(read_certificate(path))


def write_certificate(path: str, cert: dict) -> None:
    """Write a certificate as JSON, atomically (temporary file, then rename)."""
    atomic_write_text(path, json.dumps(cert, separators=(",", ":")))


register_kind(ROOTS_KIND, verify_roots)


# ----------------------------------------------------------------------------
# readers of certificate fields (CertificateError names the field)
# ----------------------------------------------------------------------------

def read_field(data, key: str, where: str):
    """``data[key]`` (``where`` names ``data`` in the errors: not a table, key missing)."""
    if not isinstance(data, dict):
        raise CertificateError(f"{where}: expected a table")
    if key not in data:
        raise CertificateError(f"{where}.{key}: missing")
    return data[key]


def read_hex_vector(values, n: int, where: str) -> list[float]:
    """Exactly ``n`` finite floats written with ``float.hex`` (strings only: decimals are not exact)."""
    if not isinstance(values, list) or len(values) != n:
        raise CertificateError(f"{where}: expected a list of {n} hexadecimal floats")
    out = []
    for v in values:
        if not isinstance(v, str):
            raise CertificateError(f"{where}: expected hexadecimal floats (strings from float.hex)")
        try:
            f = float.fromhex(v)
        except (ValueError, OverflowError) as exc:
            raise CertificateError(f"{where}: expected hexadecimal floats, got {v!r}") from exc
        if not math.isfinite(f):
            raise CertificateError(f"{where}: values must be finite")
        out.append(f)
    return out


def read_index(value, n: int, where: str) -> int:
    """``value`` if it is an integer in ``[0, n - 1]`` (an index of a cable, a coordinate, ...)."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < n:
        raise CertificateError(f"{where}: expected an integer in [0, {n - 1}]")
    return value


def arb_constants(items: list[tuple[str, str]]) -> list:
    """arb balls enclosing the exact constant expressions ``(text, where)`` (the expression syntax
    without variables, e.g. robot anchors), at the working precision; ``where`` names each field."""
    exprs = []
    for text, where in items:
        e = _parse_equation(text, {}, where)
        if e.free_symbols or not e.is_number:
            raise CertificateError(f"{where}: expected a constant expression")
        exprs.append(e)
    if not exprs:
        return []
    try:
        vals = ArbProgram(exprs, [sympy.Symbol("_unused")], F_STRICT)([arb(0)])
    except (ArithmeticError, ValueError) as exc:
        raise CertificateError(f"{items[0][1]}: cannot evaluate the robot data ({exc.__class__.__name__})") from exc
    for v, (text, where) in zip(vals, items):
        if not v.is_finite():
            raise CertificateError(f"{where}: {text!r} is not a finite real number")
    return vals


def check_kind_version(data: dict, kind: str, version) -> int:
    """The file's ``kind_version`` if it is ``version`` (an int, or a tuple of the versions read)."""
    versions = version if isinstance(version, tuple) else (version,)
    kv = data.get("kind_version")
    if isinstance(kv, bool) or kv not in versions:
        raise CertificateError(f"kind_version: {kv!r} is not supported (this verifier reads {kind} version "
                               f"{', '.join(map(str, versions))})")
    return kv


# ----------------------------------------------------------------------------
# the paving layer: proof trees of claims about boxes
# ----------------------------------------------------------------------------

_MAX_TREE_DEPTH = 60
_MAX_FAILURE_LINES = 20


class PavingModel:
    """What the paving kinds share: a claim (``inner`` or ``outer``) about a closed box is proven by
    a leaf proof, or by a split ``{"split": k, "at": hex, "parts": [P1, P2]}`` of the box at
    ``lo_k < at < hi_k`` into two boxes whose claims are proven (trees up to 60 deep).

    Subclasses set ``d`` (box dimension) and ``PREC`` (arb bits), read their certificate in
    ``read(data)`` (at ``PREC`` bits) and define ``inner_leaf(X, proof, where, lo, hi)`` /
    ``outer_leaf(...)``: '' if the leaf proves the claim for every point of the list ``X`` of arb
    balls containing the box ``[lo, hi]``, else the reason; CertificateError if malformed."""

    d: int
    PREC: int

    def __init__(self, data: dict):
        with working_precision(self.PREC):
            self.read(data)

    def check(self, claim: str, lo: list, hi: list, proof, where: str, depth: int = 0) -> str:
        """Check one claim on the box ``[lo, hi]`` (floats) recursively; '' if proven, else why not."""
        if depth > _MAX_TREE_DEPTH:
            raise CertificateError(f"{where}: proof tree deeper than {_MAX_TREE_DEPTH}")
        if not isinstance(proof, dict):
            raise CertificateError(f"{where}: expected a table")
        if "split" in proof:
            k = read_index(proof["split"], self.d, f"{where}.split")
            at = read_hex_vector([read_field(proof, "at", where)], 1, f"{where}.at")[0]
            parts = read_field(proof, "parts", where)
            if not isinstance(parts, list) or len(parts) != 2:
                raise CertificateError(f"{where}.parts: expected two proofs")
            if not lo[k] < at < hi[k]:
                return f"split point {at!r} not inside the box along coordinate {k}"
            left_hi = list(hi)
            left_hi[k] = at
            right_lo = list(lo)
            right_lo[k] = at
            return (self.check(claim, lo, left_hi, parts[0], f"{where}.parts[0]", depth + 1)
                    or self.check(claim, right_lo, hi, parts[1], f"{where}.parts[1]", depth + 1))
        with working_precision(self.PREC):
            X = [arb(a).union(arb(b)) for a, b in zip(lo, hi)]
            leaf = self.inner_leaf if claim == "inner" else self.outer_leaf
            return leaf(X, proof, where, lo, hi)


def verify_paving_boxes(model: PavingModel, data: dict, what: dict, header: str,
                        domain: tuple[list, list] | None = None) -> Verification:
    """Check every claim box of a paving certificate (``data["boxes"]``) with ``model``: ``ok`` if
    every claim is proven and the claim boxes have disjoint interiors. The report starts with
    ``header``; ``what[claim]`` says what a proven claim means.

    With the paving's ``domain`` (the kind's verifier reads it from its certificate: floats
    ``(lo, hi)``), the certificate must also hold ``data["cover"]`` (:func:`write_paving_boxes`):
    the boundary boxes (not decided) and the boxes left out; then the claim boxes, the boundary and
    the left-out boxes must lie in the domain with disjoint interiors and their volumes (exact
    rationals) must add up to the domain's, which proves that together they cover it (closed boxes
    of full total measure leave no open hole), so that a paving cannot omit a region silently.
    Without a domain the report says that the cover was not checked."""
    boxes = read_field(data, "boxes", "")
    if not isinstance(boxes, list):
        raise CertificateError("boxes: expected a list")
    d = model.d
    fails = []
    total = {"inner": 0, "outer": 0}
    proven = {"inner": 0, "outer": 0}
    vol = {"inner": 0, "outer": 0}
    los, his = [], []
    for i, box in enumerate(boxes):
        where = f"boxes[{i}]"
        claim = read_field(box, "claim", where)
        if claim not in ("inner", "outer"):
            raise CertificateError(f"{where}.claim: expected 'inner' or 'outer'")
        lo = read_hex_vector(read_field(box, "lo", where), d, f"{where}.lo")
        hi = read_hex_vector(read_field(box, "hi", where), d, f"{where}.hi")
        if any(a > b for a, b in zip(lo, hi)):
            raise CertificateError(f"{where}: empty box (lo > hi)")
        total[claim] += 1
        why = model.check(claim, lo, hi, read_field(box, "proof", where), f"{where}.proof")
        if why:
            fails.append(f"{claim} box {i}: NOT proven ({why})")
        else:
            proven[claim] += 1
            vol[claim] += _box_volume(lo, hi)
        los.append(lo)
        his.append(hi)
    ok = not fails
    measure, unit = ("area", "m^2") if d == 2 else ("volume", "m^3")
    lines = [header]
    for k in ("inner", "outer"):
        lines.append(f"  {k}: {proven[k]} of {total[k]} boxes proven ({what[k]}); "
                     f"proven {measure} {float(vol[k]):.6g} {unit}")
    lines.extend("  " + f for f in fails[:_MAX_FAILURE_LINES])
    if len(fails) > _MAX_FAILURE_LINES:
        lines.append(f"  ... and {len(fails) - _MAX_FAILURE_LINES} more boxes not proven")
    pair = _overlapping_pair(np.array(los, float).reshape(-1, d), np.array(his, float).reshape(-1, d))
    if pair is not None:
        ok = False
        lines.append(f"  boxes {min(pair)} and {max(pair)} overlap: the {measure}s are not proven "
                     f"(claim boxes must have disjoint interiors)")
    if domain is not None:
        why = _check_cover(data, d, np.array(los, float).reshape(-1, d), np.array(his, float).reshape(-1, d),
                           domain, measure, unit, lines, vol)
        if why:
            ok = False
            lines.append("  " + why)
    else:
        lines.append("  cover not checked (the certificate records no domain)")
    n_total, n_proven = sum(total.values()), sum(proven.values())
    lines.append(f"{n_proven} of {n_total} claims proven; {'all hold' if ok else 'NOT all hold'}")
    return Verification(ok, lines)


def _check_cover(data: dict, d: int, los: np.ndarray, his: np.ndarray, domain, measure: str, unit: str,
                 lines: list, claimed: dict) -> str:
    """'' if the claim boxes ``(los, his)`` with ``data["cover"]``'s boundary and left-out boxes
    tile ``domain`` (see :func:`verify_paving_boxes`), else why not; appends the volumes to ``lines``."""
    cover = read_field(data, "cover", "")
    parts = {}
    for key in ("boundary", "left_out"):
        boxes = read_field(cover, key, "cover")
        if not isinstance(boxes, list):
            raise CertificateError(f"cover.{key}: expected a list of boxes")
        lo = [read_hex_vector(read_field(b, "lo", f"cover.{key}[{i}]"), d, f"cover.{key}[{i}].lo")
              for i, b in enumerate(boxes)]
        hi = [read_hex_vector(read_field(b, "hi", f"cover.{key}[{i}]"), d, f"cover.{key}[{i}].hi")
              for i, b in enumerate(boxes)]
        parts[key] = (np.array(lo, float).reshape(-1, d), np.array(hi, float).reshape(-1, d))
    dlo, dhi = np.asarray(domain[0], float), np.asarray(domain[1], float)
    alo = np.concatenate([los, parts["boundary"][0], parts["left_out"][0]])
    ahi = np.concatenate([his, parts["boundary"][1], parts["left_out"][1]])
    if np.any(alo > ahi) or np.any(alo < dlo) or np.any(ahi > dhi):
        return f"the domain is NOT proven covered (a box outside the domain, or empty)"
    if _overlapping_pair(alo, ahi) is not None:
        return f"the domain is NOT proven covered (boxes overlap)"
    vol = {k: sum((_box_volume(a, b) for a, b in zip(*parts[k])), Fraction(0)) for k in parts}
    total = sum((_box_volume(a, b) for a, b in zip(alo, ahi)), Fraction(0))
    lines.append(f"  boundary: {len(parts['boundary'][0])} boxes not decided, {measure} {float(vol['boundary']):.6g} {unit}; "
                 f"left out: {len(parts['left_out'][0])} boxes, {measure} {float(vol['left_out']):.6g} {unit}")
    if total != _box_volume(dlo, dhi):
        return (f"the domain is NOT proven covered (the boxes' {measure} {float(total):.6g} is not the domain's "
                f"{float(_box_volume(dlo, dhi)):.6g})")
    unclaimed = total - claimed["inner"] - claimed["outer"]
    lines.append(f"  domain covered: inner {float(claimed['inner']):.6g}, outer {float(claimed['outer']):.6g}, "
                 f"boundary/unclaimed {float(unclaimed):.6g} {unit} (the domain is covered: inner, outer, "
                 f"boundary and left-out boxes tile it)")
    return ""


def read_paving_domain(data: dict, d: int) -> tuple[list[float], list[float]] | None:
    """The domain ``data["domain"]`` of a paving certificate (exact rational texts, :func:`exact_text`,
    each a binary64 number since the paving's boxes are floats) as floats ``(lo, hi)``, or None if the
    certificate records none (older versions: the cover is then not checked)."""
    if "domain" not in data:
        return None
    table = read_field(data, "domain", "")
    ends = []
    for key in ("lo", "hi"):
        values = read_field(table, key, "domain")
        if not isinstance(values, list) or len(values) != d:
            raise CertificateError(f"domain.{key}: expected {d} numbers")
        row = []
        for i, text in enumerate(values):
            try:
                q = Fraction(str(text))
            except (ValueError, ZeroDivisionError):
                raise CertificateError(f"domain.{key}[{i}]: expected an exact rational, got {text!r}") from None
            if Fraction(float(q)) != q:
                raise CertificateError(f"domain.{key}[{i}]: {text} is not a binary64 number")
            row.append(float(q))
        ends.append(row)
    if any(not a < b for a, b in zip(*ends)):
        raise CertificateError("domain: expected lo < hi in every coordinate")
    return ends[0], ends[1]


def write_paving_boxes(cert: dict, model: PavingModel, paving, makers: dict, max_depth: int,
                       cover: bool = False, domain=None) -> dict:
    """Append the proven INNER/OUTER boxes of ``paving`` to ``cert["boxes"]`` (leaves from
    ``makers[claim]``, re-checked in arb, split up to ``max_depth`` times); boxes left unproven are
    counted in ``cert["meta"]["left_out"]``. With ``cover``, ``cert["cover"]`` lists the boundary
    boxes and the boxes left out (unproven claims, unexplored boxes), for the domain check of
    :func:`verify_paving_boxes`. With ``domain`` (``(lo, hi)``, floats: the paving's domain), it is
    written exactly as ``cert["domain"]`` (:func:`read_paving_domain`) and implies ``cover``.
    Returns ``{claim: [written, of]}``."""
    if domain is not None:
        cert["domain"] = {k: [exact_text(float(v)) for v in np.asarray(end, float).ravel()]
                          for k, end in zip(("lo", "hi"), domain)}
        cover = True
    report = {}
    left: list = []
    for claim, lo, hi in (("inner", paving.inner_lo, paving.inner_hi), ("outer", paving.outer_lo, paving.outer_hi)):
        lo, hi = np.asarray(lo, float).reshape(-1, model.d), np.asarray(hi, float).reshape(-1, model.d)
        proofs = proofs_with_splits(model, claim, lo, hi, makers[claim], max_depth) if len(lo) else []
        kept = 0
        for i, pr in enumerate(proofs):
            if pr is None:
                left.append((lo[i], hi[i]))
                continue
            kept += 1
            cert["boxes"].append({"claim": claim, "lo": [float(v).hex() for v in lo[i]],
                                  "hi": [float(v).hex() for v in hi[i]], "proof": pr})
        report[claim] = [kept, len(lo)]
    cert["meta"]["left_out"] = {k: v[1] - v[0] for k, v in report.items()}
    if cover:
        def boxes(lo, hi):
            lo, hi = np.asarray(lo, float).reshape(-1, model.d), np.asarray(hi, float).reshape(-1, model.d)
            return [{"lo": [float(v).hex() for v in a], "hi": [float(v).hex() for v in b]} for a, b in zip(lo, hi)]
        cert["cover"] = {"boundary": boxes(paving.boundary_lo, paving.boundary_hi),
                         "left_out": [b for lo, hi in left for b in boxes(lo[None], hi[None])]
                         + boxes(paving.unexplored_lo, paving.unexplored_hi)}
    return report


def _box_volume(lo, hi) -> Fraction:
    """The exact volume of the box ``[lo, hi]`` (floats)."""
    v = Fraction(1)
    for a, b in zip(lo, hi):
        v *= Fraction(b) - Fraction(a)
    return v


def _overlapping_pair(lo: np.ndarray, hi: np.ndarray) -> tuple[int, int] | None:
    """A pair of boxes whose interiors intersect, or None (sweep along the first coordinate)."""
    if len(lo) < 2:
        return None
    order = np.argsort(lo[:, 0], kind="stable")
    slo, shi = lo[order], hi[order]
    ends = np.searchsorted(slo[:, 0], shi[:, 0], side="left")
    for i in range(len(slo)):
        e = ends[i]
        if e <= i + 1:
            continue
        hit = np.all((slo[i + 1:e] < shi[i]) & (slo[i] < shi[i + 1:e]), axis=1)
        if hit.any():
            return int(order[i]), int(order[i + 1 + int(np.argmax(hit))])
    return None


def proofs_with_splits(model: PavingModel, claim: str, lo: np.ndarray, hi: np.ndarray,
                       makers: list[Callable[[np.ndarray, np.ndarray], list]], depth: int) -> list:
    """Leaf proofs for the boxes ``(N, d)``, re-checked in arb: each box takes the first of the
    ``makers``' leaves that holds; boxes where none holds are bisected (widest coordinate) up to
    ``depth`` times. ``None`` for boxes that could not be proven."""
    result: list = [None] * len(lo)
    bad = list(range(len(lo)))
    for make in makers:
        if not bad:
            return result
        proofs = make(lo[bad], hi[bad])
        still = []
        for i, pr in zip(bad, proofs):
            if model.check(claim, lo[i].tolist(), hi[i].tolist(), pr, "writer"):
                still.append(i)
            else:
                result[i] = pr
        bad = still
    if not bad:
        return result
    if depth == 0:
        for i in bad:
            result[i] = None
        return result
    blo, bhi = lo[bad], hi[bad]
    k = np.argmax(bhi - blo, axis=1)
    at = blo[np.arange(len(bad)), k] + 0.5 * (bhi - blo)[np.arange(len(bad)), k]
    can = (blo[np.arange(len(bad)), k] < at) & (at < bhi[np.arange(len(bad)), k])
    llo, lhi, rlo, rhi = blo.copy(), bhi.copy(), blo.copy(), bhi.copy()
    lhi[np.arange(len(bad)), k] = at
    rlo[np.arange(len(bad)), k] = at
    sub = proofs_with_splits(model, claim, np.concatenate([llo, rlo]), np.concatenate([lhi, rhi]), makers,
                             depth - 1)
    nb = len(bad)
    for t, i in enumerate(bad):
        left, right = sub[t], sub[nb + t]
        if not can[t] or left is None or right is None:
            result[i] = None
        else:
            result[i] = {"split": int(k[t]), "at": float(at[t]).hex(), "parts": [left, right]}
    return result


def written_line(path: str, report: dict, seconds: float) -> str:
    """The line the CLI prints after writing a paving certificate (``report`` from the writer)."""
    left = ", ".join(f"{v[1] - v[0]} {k}" for k, v in report.items() if v[0] < v[1])
    return (f"wrote {path}: {report['inner'][0]} inner and {report['outer'][0]} outer boxes, each "
            f"re-checked in arb ({seconds:.2f} s)" + (f"; left out (not re-proven): {left}" if left else "")
            + f"; check with: intervalcdpr verify {path}")
