"""The disk cache of compiled Jacobians (intervalcdpr.cache): a cached tape is the computed one, bit for
bit; a corrupt, foreign or tampered entry is ignored and rewritten, never used; the cache can be turned off."""
from __future__ import annotations

import pickle
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp

from intervalcdpr.cache import CACHE_ENV, _node_arrays, cache_dir, jacobian_key, jacobian_nodes
from intervalcdpr.expr import System
from intervalcdpr.robot import load_robot
from solvers.formulation import build

x, y, z = sp.symbols("x y z")


def _system():
    return System([x ** 2 + y * z - 1, sp.sin(x) * y + sp.sqrt(2) * z, x * y * z - sp.Rational(1, 3)], [x, y, z],
                  inequalities=[x + y - 2])


def _same_tape(a: System, b: System) -> bool:
    ta, tb = _node_arrays(a.tape.nodes), _node_arrays(b.tape.nodes)
    return all(np.array_equal(ta[k].view(np.int64), tb[k].view(np.int64)) for k in ta) and \
        np.array_equal(a.jac_nodes, b.jac_nodes)


def _entry(folder, system):
    return folder / f"jacobian-{jacobian_key(system)}.npz"


def test_a_cached_jacobian_is_the_computed_one_bit_for_bit(tmp_path):
    env = {CACHE_ENV: str(tmp_path)}
    fresh = _system()
    fresh.jac_nodes                                     # computed without the cache
    first = _system()
    jacobian_nodes(first, env)                          # computed, written
    assert _entry(tmp_path, first).is_file()
    warm = _system()
    n0 = len(warm.tape)
    jacobian_nodes(warm, env)                           # read
    assert len(warm.tape) > n0
    assert _same_tape(warm, fresh) and _same_tape(first, fresh)
    lo = np.array([[-1.0, 0.5, -2.0], [0.1, 0.2, 0.3]])
    hi = lo + 0.25
    for a, b in zip(warm.jacobian(lo, hi), fresh.jacobian(lo, hi)):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("robot, taut, tension", [("berti2012-ex1", (0, 1, 2), (0, 2)),
                                                  ("carricato2012-4cable", (0, 1, 2, 3), None)])
def test_dgp_formulations_are_the_same_warm_and_cold(tmp_path, monkeypatch, robot, taut, tension):
    r = load_robot(robot)
    monkeypatch.setenv(CACHE_ENV, "off")
    cold = build(r, None, taut, tension)
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    build(r, None, taut, tension)                       # writes the entry
    assert len(list(tmp_path.glob("jacobian-*.npz"))) == 1
    warm = build(r, None, taut, tension)                # reads it
    assert _same_tape(warm.system, cold.system)


def _tamper(path, **changes):
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays.update(changes)
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


@pytest.mark.parametrize("kind", ["garbage", "truncated", "pickle", "empty", "changed node", "changed jacobian",
                                  "another key", "object array"])
def test_a_bad_entry_is_ignored_and_rewritten(tmp_path, kind):
    env = {CACHE_ENV: str(tmp_path)}
    s0 = _system()
    jacobian_nodes(s0, env)
    path = _entry(tmp_path, s0)
    good = path.read_bytes()
    with np.load(path, allow_pickle=False) as zf:
        op, jac, info = zf["op"], zf["jac"], str(zf["json"])
    if kind == "garbage":
        path.write_bytes(b"\x00not an npz" * 50)
    elif kind == "truncated":
        path.write_bytes(good[: len(good) // 2])
    elif kind == "pickle":
        path.write_bytes(pickle.dumps({"op": op}))
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "changed node":            # an operation changed, the digest not updated
        bad = op.copy()
        bad[-1] = 2 if bad[-1] != 2 else 4
        _tamper(path, op=bad)
    elif kind == "changed jacobian":
        _tamper(path, jac=np.zeros_like(jac))
    elif kind == "another key":
        _tamper(path, json=np.array(info.replace(jacobian_key(s0), "0" * 64)))
    else:
        with open(path, "wb") as fh:
            np.savez(fh, op=np.array([object()], dtype=object), json=np.array(info))
    fresh = _system()
    fresh.jac_nodes
    again = _system()
    jacobian_nodes(again, env)
    assert _same_tape(again, fresh)
    # rewritten: a valid entry again, used by the next run
    third = _system()
    n0 = len(third.tape)
    with np.load(path, allow_pickle=False) as zf:
        assert np.array_equal(zf["jac"], fresh.jac_nodes)
    jacobian_nodes(third, env)
    assert len(third.tape) > n0 and _same_tape(third, fresh)


def test_an_entry_of_another_tape_is_not_used(tmp_path):
    """An entry whose tape does not begin with this system's (here: renamed to another system's key)."""
    env = {CACHE_ENV: str(tmp_path)}
    a = _system()
    jacobian_nodes(a, env)
    other = System([x * y - 2, y - z, z ** 3 - x], [x, y, z])
    _entry(tmp_path, a).rename(_entry(tmp_path, other))
    with np.load(_entry(tmp_path, other), allow_pickle=False) as zf:
        info = str(zf["json"])
    _tamper(_entry(tmp_path, other), json=np.array(info.replace(jacobian_key(a), jacobian_key(other))))
    fresh = System([x * y - 2, y - z, z ** 3 - x], [x, y, z])
    fresh.jac_nodes
    jacobian_nodes(other, env)
    assert _same_tape(other, fresh)


def test_the_cache_folder_and_turning_it_off(tmp_path):
    assert cache_dir({CACHE_ENV: str(tmp_path)}) == tmp_path
    assert cache_dir({CACHE_ENV: "off"}) is None and cache_dir({CACHE_ENV: ""}) is None
    assert cache_dir({"XDG_CACHE_HOME": str(tmp_path)}) == tmp_path / "intervalcdpr"
    assert cache_dir({}).parts[-2:] == (".cache", "intervalcdpr")
    s = _system()
    jacobian_nodes(s, {CACHE_ENV: "off"})
    assert s._jac_nodes is not None and not list(tmp_path.iterdir())


def test_an_unwritable_cache_folder_is_not_an_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    s = _system()
    jacobian_nodes(s, {CACHE_ENV: str(blocker / "sub")})
    fresh = _system()
    fresh.jac_nodes
    assert _same_tape(s, fresh)


@pytest.mark.parametrize("flag", [False, True])
def test_the_command_line_writes_the_cache_unless_no_cache(tmp_path, flag):
    folder = tmp_path / "cache"
    env = {"PATH": "/usr/bin:/bin", CACHE_ENV: str(folder), "PYTHONPATH": ":".join(sys.path)}
    cmd = [sys.executable, "-m", "intervalcdpr.cli", "dgp", "berti2012-ex1", "--taut", "1,2", "--quiet",
           "--json", str(tmp_path / "out.json")] + (["--no-cache"] if flag else [])
    subprocess.run(cmd, env=env, check=True, capture_output=True, timeout=600)
    assert (tmp_path / "out.json").is_file()
    assert bool(folder.is_dir() and list(folder.glob("jacobian-*.npz"))) is not flag


def test_a_malformed_node_with_a_matching_digest_is_not_used(tmp_path):
    """The digest only catches accidents: an entry rewritten with a consistent digest is still checked
    node by node (an operand that points forward, a Jacobian index out of the tape)."""
    import json

    from intervalcdpr.cache import _digest

    env = {CACHE_ENV: str(tmp_path)}
    s0 = _system()
    jacobian_nodes(s0, env)
    path = _entry(tmp_path, s0)
    for field, value in (("a", 10 ** 6), ("jac", -1)):
        with np.load(path, allow_pickle=False) as zf:
            arrays = {k: zf[k] for k in zf.files}
        info = json.loads(str(arrays.pop("json")))
        arrays[field] = arrays[field].copy()
        arrays[field].reshape(-1)[-1] = value
        info["digest"] = _digest(arrays)
        with open(path, "wb") as fh:
            np.savez(fh, json=np.array(json.dumps(info)), **arrays)
        fresh = _system()
        fresh.jac_nodes
        got = _system()
        jacobian_nodes(got, env)
        assert _same_tape(got, fresh)
