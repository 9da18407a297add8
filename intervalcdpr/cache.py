"""A disk cache of compiled Jacobians: the tape nodes of ``∂f_i/∂x_j`` of a :class:`~intervalcdpr.expr.System`.

Differentiating the equations with sympy is the costliest part of compiling a
DGP taut set, and it is the same in every run of the same robot and taut set.
:func:`jacobian_nodes` keeps it on disk: Berti's all-taut R1 system compiled
in 2.1-2.7 s cold and 0.8-1.1 s warm (a loaded machine); the whole
``intervalcdpr dgp berti2012-ex1`` took 9.5 / 9.0 s of CPU cold and 8.3 / 7.8 s
warm (``benchmarks/bench_startup.py``, docs/performance.md).

What an entry is and why it can be trusted:

* its name is the SHA-256 of the system (the ``srepr`` of every constraint,
  the variable names), of the source of :mod:`intervalcdpr.expr` (the tape's
  opcodes and builder: any change of the code makes a new key) and of the
  entry format;
* it is data only: one ``.npz`` of integer and float arrays plus a JSON text,
  read with ``allow_pickle=False``;
* it is used only if (1) it names the same key, (2) the SHA-256 of its arrays
  is the one it records, (3) the tape it was made from starts with exactly the
  nodes of the tape being completed (same operations, operands and constant
  enclosures, bit for bit), and (4) every node it adds is well formed (a known
  operation whose operands come before it). Otherwise it is ignored and
  rewritten; a cache that cannot be written is simply not used.

So a cached Jacobian is the one this code would compute for this system: the
cache changes the time, never the tape. Where: ``$INTERVALCDPR_CACHE_DIR``,
else ``$XDG_CACHE_HOME/intervalcdpr``, else ``~/.cache/intervalcdpr``;
``INTERVALCDPR_CACHE_DIR=off`` (or the command line's ``--no-cache``) turns it off.
"""
from __future__ import annotations

import hashlib
import json
import os
import zipfile
from pathlib import Path
from typing import Mapping

import numpy as np

from . import expr as _expr
from .atomic import atomic_path
from .expr import Node, System

__all__ = ["CACHE_ENV", "FORMAT", "cache_dir", "jacobian_key", "jacobian_nodes"]

#: the environment variable naming the cache folder (``off``: no cache)
CACHE_ENV = "INTERVALCDPR_CACHE_DIR"
#: the entry format (part of every key)
FORMAT = "intervalcdpr-jacobian-1"
_FIELDS = ("op", "a", "b", "n")          #: integer columns of a tape node
_MAX_JSON = 1 << 16


def cache_dir(environ: Mapping[str, str] | None = None) -> Path | None:
    """The cache folder (see the module docstring), or None when the cache is off."""
    environ = os.environ if environ is None else environ
    given = environ.get(CACHE_ENV)
    if given is not None:
        return None if given.strip().lower() in ("", "off", "0", "no", "false") else Path(given)
    base = environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "intervalcdpr"


def _code_digest() -> str:
    with open(_expr.__file__, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


def jacobian_key(system: System) -> str:
    """The SHA-256 naming the Jacobian entry of ``system`` (constraints, variables, code, format)."""
    import sympy

    h = hashlib.sha256()
    for part in (FORMAT, _code_digest(), [str(s) for s in system.symbols], system.neq,
                 [sympy.srepr(c.expr) for c in system.constraints]):
        h.update(repr(part).encode())
        h.update(b"\0")
    return h.hexdigest()


def _node_arrays(nodes) -> dict[str, np.ndarray]:
    return {"op": np.array([n.op for n in nodes], np.int64), "a": np.array([n.a for n in nodes], np.int64),
            "b": np.array([n.b for n in nodes], np.int64), "n": np.array([n.n for n in nodes], np.int64),
            "lo": np.array([n.lo for n in nodes], np.float64), "hi": np.array([n.hi for n in nodes], np.float64)}


def _digest(arrays: Mapping[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(k.encode() + str(a.dtype).encode() + repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _read(path: Path, key: str, system: System) -> tuple[list[Node], np.ndarray] | None:
    """The nodes to append and the Jacobian node indices of a valid entry, else None."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        text = str(arrays.pop("json"))
        if len(text) > _MAX_JSON:
            return None
        info = json.loads(text)
    except (OSError, ValueError, KeyError, TypeError, RecursionError, zipfile.BadZipFile, EOFError):
        return None
    if not isinstance(info, dict) or info.get("format") != FORMAT or info.get("key") != key:
        return None
    if set(arrays) != set(_FIELDS) | {"lo", "hi", "jac"} or info.get("digest") != _digest(arrays):
        return None
    cols = [arrays[k] for k in (*_FIELDS, "lo", "hi")]
    total = len(cols[0])
    if any(c.ndim != 1 or len(c) != total for c in cols) or any(c.dtype != np.int64 for c in cols[:4]) \
            or any(c.dtype != np.float64 for c in cols[4:]):
        return None
    tape = system.tape
    start = len(tape)
    if total < start:
        return None
    # (3) the entry's tape begins with this tape, bit for bit
    mine = _node_arrays(tape.nodes)
    for k, c in zip((*_FIELDS, "lo", "hi"), cols):
        if not np.array_equal(c[:start].view(np.int64), mine[k].view(np.int64)):
            return None
    # (4) the added nodes are well formed
    op, a, b, n = cols[:4]
    idx = np.arange(total)
    new = slice(start, total)
    const = op[new] == _expr.CONST
    known = (op[new] > _expr.VAR) & (op[new] <= _expr.MAX)
    binary = np.isin(op[new], list(_expr._BINARY))
    operand = np.where(const, a[new] == -1, (a[new] >= 0) & (a[new] < idx[new]))
    second = np.where(binary, (b[new] >= 0) & (b[new] < idx[new]), b[new] == -1)
    consts_ok = np.where(const, cols[4][new] <= cols[5][new], True)
    if not (known.all() and operand.all() and second.all() and consts_ok.all()):
        return None
    jac = arrays["jac"]
    if jac.dtype != np.int64 or jac.shape != (system.neq, system.nvars) or ((jac < 0) | (jac >= total)).any():
        return None
    nodes = [Node(int(op[i]), int(a[i]), int(b[i]), int(n[i]), float(cols[4][i]), float(cols[5][i]))
             for i in range(start, total)]
    # a hash-consed tape has no node twice: the added nodes are new and distinct
    if len(set(nodes)) != len(nodes) or not set(nodes).isdisjoint(tape.nodes):
        return None
    return nodes, jac


def _write(path: Path, key: str, system: System, jac: np.ndarray) -> None:
    arrays = _node_arrays(system.tape.nodes)
    arrays["jac"] = np.asarray(jac, np.int64)
    info = {"format": FORMAT, "key": key, "digest": _digest(arrays), "variables": system.nvars,
            "equations": system.neq}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(str(path), ".tmp") as tmp, open(tmp, "wb") as fh:
            np.savez(fh, json=np.array(json.dumps(info)), **arrays)
    except OSError:          # a read-only or full disk: the run goes on without the cache
        pass


def jacobian_nodes(system: System, environ: Mapping[str, str] | None = None) -> np.ndarray:
    """``system.jac_nodes`` (the tape nodes of ``∂f_i/∂x_j``, shape (neq, nvars)), taken from the cache
    when a valid entry exists (its nodes appended to the tape), else computed and written there.

    The tape and the Jacobian are the same as those ``system.jac_nodes`` computes (see the module
    docstring for what is checked). ``environ``: where to read the cache settings (default ``os.environ``).
    """
    if system._jac_nodes is not None:
        return system._jac_nodes
    folder = cache_dir(environ)
    if folder is None:
        return system.jac_nodes
    key = jacobian_key(system)
    path = folder / f"jacobian-{key}.npz"
    got = _read(path, key, system) if path.is_file() else None
    if got is not None:
        nodes, jac = got
        for nd in nodes:                 # new and distinct (checked): each lands at its cached index
            system.tape.add(nd)
        system._jac_nodes = jac.copy()
        return system._jac_nodes
    jac = system.jac_nodes
    _write(path, key, system, jac)
    return jac
