"""Expression text from files we are handed (robot numbers, certificate equations), checked before sympy.

sympy evaluates what it parses: ``9**9**9`` or ``x**(9**9**9)`` would run for hours and
``1e999`` becomes a number no float holds. :func:`check_expression_text` reads the text
with Python's own parser (no evaluation) and accepts only a small arithmetic language —
numbers, the given names, ``+ - * / **``, parentheses and calls of the given functions —
with bounds on its size, its depth, the length of number literals and the size of
exponents. Only text that passes is given to sympy.
"""
from __future__ import annotations

import ast
import re
from typing import Callable

__all__ = ["check_expression_text", "MAX_NODES", "MAX_DEPTH", "MAX_EXPONENT", "MAX_LITERAL_DIGITS"]

MAX_CHARS = 20_000          #: characters of one expression
MAX_NODES = 2_000           #: syntax-tree nodes of one expression
MAX_DEPTH = 40              #: nesting depth of the syntax tree
MAX_EXPONENT = 64           #: largest |n| in ``a ** n`` (n a literal number, or -n, or p/q of literals)
MAX_LITERAL_DIGITS = 40     #: digits of one number literal
MAX_DECIMAL_EXPONENT = 300  #: largest |e| in a literal such as ``1e-5``

_NUMBER = re.compile(r"^(\d*)\.?(\d*)(?:[eE]([+-]?\d+))?$")


def _literal_ok(node: ast.Constant) -> bool:
    v = node.value
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    return True


def _exponent_value(node: ast.AST) -> float | None:
    """The value of an exponent made of literals only (``3``, ``-2``, ``1/2``, ``(-3)/4``), else None."""
    if isinstance(node, ast.Constant) and _literal_ok(node):
        return float(node.value)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        v = _exponent_value(node.operand)
        return None if v is None else (-v if isinstance(node.op, ast.USub) else v)
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
        a, b = _exponent_value(node.left), _exponent_value(node.right)
        return None if a is None or b is None or b == 0 else a / b
    return None


def check_expression_text(text: str, names: set[str], functions: set[str], where: str,
                          error: Callable[[str], Exception]) -> None:
    """Raise ``error(message)`` unless ``text`` is a bounded arithmetic expression in ``names``
    (symbols and constants such as ``pi``) and calls of ``functions``; nothing is evaluated."""
    if not isinstance(text, str):
        raise error(f"{where}: expected an expression string, got {type(text).__name__}")
    if len(text) > MAX_CHARS:
        raise error(f"{where}: expression longer than {MAX_CHARS} characters")
    for lit in re.findall(r"(?<![A-Za-z_0-9])(\d+\.?\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?)", text):
        m = _NUMBER.match(lit)
        if m and (len(m.group(1)) + len(m.group(2)) > MAX_LITERAL_DIGITS
                  or (m.group(3) is not None and abs(int(m.group(3))) > MAX_DECIMAL_EXPONENT)):
            raise error(f"{where}: the number {lit[:20]}{'...' if len(lit) > 20 else ''} is too long or too large")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        raise error(f"{where}: not an arithmetic expression") from None
    count = 0

    def visit(node: ast.AST, depth: int) -> None:
        nonlocal count
        count += 1
        if count > MAX_NODES:
            raise error(f"{where}: expression larger than {MAX_NODES} terms")
        if depth > MAX_DEPTH:
            raise error(f"{where}: expression nested deeper than {MAX_DEPTH}")
        if isinstance(node, ast.Expression):
            visit(node.body, depth + 1)
        elif isinstance(node, ast.Constant):
            if not _literal_ok(node):
                raise error(f"{where}: {node.value!r} is not a number")
        elif isinstance(node, ast.Name):
            if node.id not in names and node.id not in functions:
                raise error(f"{where}: unknown name {node.id!r}")
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            visit(node.operand, depth + 1)
        elif isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow)):
            if isinstance(node.op, ast.Pow):
                e = _exponent_value(node.right)
                if e is None or abs(e) > MAX_EXPONENT:
                    raise error(f"{where}: exponents must be literal numbers of size at most {MAX_EXPONENT}")
            visit(node.left, depth + 1)
            visit(node.right, depth + 1)
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and not node.keywords:
            if node.func.id not in functions:
                raise error(f"{where}: unknown function {node.func.id!r}")
            for a in node.args:
                visit(a, depth + 1)
        else:
            raise error(f"{where}: {type(node).__name__} is not allowed in an expression")

    try:
        visit(tree, 0)
    except RecursionError:
        raise error(f"{where}: expression nested too deeply") from None
