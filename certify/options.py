"""Options of the workspace and sensitivity analyses, parsed and validated (one layer for both).

Each parser takes the text a user typed (a CLI option, or a batch manifest
value in the same syntax) and returns numpy data, or raises
:class:`~intervalcdpr.errors.InputError` whose message starts with the
option's command-line name (``--wrench: ...``); a batch record shows it as the
manifest key.
"""
from __future__ import annotations

import math
import re

import numpy as np

from intervalcdpr.errors import InputError

__all__ = ["WRENCH_NAMES", "parse_wrench_box", "read_wrench_vertices", "parse_domain", "parse_orientation",
           "parse_tension", "check_sensitivity_robot"]

#: Wrench component names by robot dof.
WRENCH_NAMES = {3: ("fx", "fy", "mz"), 6: ("fx", "fy", "fz", "mx", "my", "mz")}

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_ITEM = re.compile(rf"^\s*([a-z]+)\s*=\s*(?:\[\s*({_NUM})\s*,\s*({_NUM})\s*\]|({_NUM}))\s*$")


def _split_items(text: str) -> list[str]:
    """Split ``a=[1,2], b=3`` at the commas outside brackets."""
    items, depth, cur = [], 0, ""
    for ch in text:
        if ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
        if ch == "," and depth == 0:
            items.append(cur)
            cur = ""
        else:
            cur += ch
    if cur.strip():
        items.append(cur)
    return items


def _parse_items(text: str, option: str, names: tuple) -> dict:
    out = {}
    for item in _split_items(text):
        mt = _ITEM.match(item)
        if not mt:
            raise InputError(f"{option}: cannot read {item.strip()!r} (expected name=[lo,hi] or name=value)")
        name = mt.group(1)
        if name not in names:
            raise InputError(f"{option}: unknown component {name!r} (allowed: {', '.join(names)})")
        if name in out:
            raise InputError(f"{option}: component {name!r} given twice")
        lo, hi = (float(mt.group(2)), float(mt.group(3))) if mt.group(4) is None else (float(mt.group(4)),) * 2
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise InputError(f"{option}: {name} must be finite")
        if lo > hi:
            raise InputError(f"{option}: {name}=[{lo:g},{hi:g}] is empty (lower bound exceeds upper bound)")
        out[name] = (lo, hi)
    return out


def parse_wrench_box(text: str, dof: int) -> tuple[np.ndarray, np.ndarray]:
    """``"box: fx=[-10,10], fy=[-5,5], fz=-29.43"`` → ``(lo, hi)``; missing components are 0."""
    names = WRENCH_NAMES[dof]
    t = text.strip()
    if not t.lower().startswith("box:"):
        raise InputError(f"--wrench: expected 'box: {names[0]}=[lo,hi], ...', got {text!r}")
    items = _parse_items(t[4:], "--wrench", names)
    lo = np.array([items.get(k, (0.0, 0.0))[0] for k in names])
    hi = np.array([items.get(k, (0.0, 0.0))[1] for k in names])
    return lo, hi


def read_wrench_vertices(path: str, dof: int) -> np.ndarray:
    """Vertices from a file: JSON list of lists, or rows of numbers (comma or whitespace separated)."""
    import json

    n = len(WRENCH_NAMES[dof])
    try:
        with open(path) as fh:
            text = fh.read()
    except OSError as exc:
        raise InputError(f"--wrench-vertices: cannot read {path} ({exc.__class__.__name__})") from None
    try:
        if path.lower().endswith(".json"):
            V = np.array(json.loads(text), dtype=float)
        else:
            rows = [ln.split("#")[0].replace(",", " ").split() for ln in text.splitlines()]
            V = np.array([[float(v) for v in r] for r in rows if r], dtype=float)
    except (ValueError, TypeError):
        raise InputError(f"--wrench-vertices: {path}: expected rows of {n} numbers") from None
    if V.size == 0:
        raise InputError(f"--wrench-vertices: {path} holds no vertex (the wrench set is empty)")
    if V.ndim != 2 or V.shape[1] != n:
        got = V.shape[1] if V.ndim == 2 else "ragged"
        raise InputError(f"--wrench-vertices: the robot has dof {dof}, so each vertex needs {n} components "
                           f"({', '.join(WRENCH_NAMES[dof])}); got {got}")
    if not np.all(np.isfinite(V)):
        raise InputError(f"--wrench-vertices: {path}: vertices must be finite numbers")
    return V


def parse_tension(text: str) -> tuple[float, float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"--tension: expected tmin,tmax, got {text!r}") from None
    if len(vals) != 2 or not all(math.isfinite(v) for v in vals):
        raise InputError(f"--tension: expected two finite numbers tmin,tmax, got {text!r}")
    tmin, tmax = vals
    if tmin < 0:
        raise InputError(f"--tension: tmin must be >= 0, got {tmin:g}")
    if tmin > tmax:
        raise InputError(f"--tension: tmin {tmin:g} exceeds tmax {tmax:g}")
    return tmin, tmax


def parse_domain(text: str, dim: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """``"x=[a,b],y=[c,d]"`` (``dim`` 2) or ``"x=[a,b],y=[c,d],z=[e,f]"`` (``dim`` 3), in any order ->
    ``(lo, hi)`` with ``lo < hi`` on every axis (a box of zero width has nothing to pave)."""
    names = ("x", "y") if dim == 2 else ("x", "y", "z")
    items = _parse_items(text, "--domain", names)
    missing = [k for k in names if k not in items]
    if missing:
        raise InputError(f"--domain: missing {', '.join(missing)} (give {', '.join(k + '=[lo,hi]' for k in names)})")
    lo, hi = np.array([items[k][0] for k in names]), np.array([items[k][1] for k in names])
    if not np.all(lo < hi):
        k = names[int(np.argmax(~(lo < hi)))]
        raise InputError(f"--domain: {k} has zero width; need lower < upper on each axis, got {text!r}")
    return lo, hi


def parse_orientation(text: str | None, dof: int, allow_box: bool = True):
    """A platform orientation in degrees: ``"fixed:phi"`` or ``"phi"`` (planar), ``"fixed:rx,ry,rz"`` or
    ``"rx,ry,rz"`` (spatial, ``R = Rz(rz) Ry(ry) Rx(rx)``) -> a float (planar) or a tuple of three;
    ``None`` -> no rotation. With ``allow_box``, an orientation box ``"box:phi=[a,b]"`` (planar) /
    ``"box:rx=[a,b],ry=[c,d],rz=[e,f]"`` (spatial; missing angles 0) -> a ``(k, 2)`` array of degree
    intervals."""
    if text is None:
        return 0.0 if dof == 3 else (0.0, 0.0, 0.0)
    t = str(text).strip()
    if t.startswith("box:"):
        if not allow_box:
            raise InputError("--orientation: an orientation box is not supported here; give fixed angles")
        names = ("phi",) if dof == 3 else ("rx", "ry", "rz")
        items = _parse_items(t[4:], "--orientation", names)
        if dof == 3 and "phi" not in items:
            raise InputError("--orientation: a planar robot takes box:phi=[a,b] (degrees)")
        if not items:
            raise InputError("--orientation: box: give at least one of rx, ry, rz (degrees)")
        return np.array([items.get(k, (0.0, 0.0)) for k in names], dtype=float)
    angles = t.removeprefix("fixed:")
    want, form = ((1, "PHI or fixed:PHI (one angle, degrees)") if dof == 3
                  else (3, "RX,RY,RZ or fixed:RX,RY,RZ (three angles, degrees)"))
    try:
        vals = [float(v) for v in angles.split(",")]
    except ValueError:
        raise InputError(f"--orientation: expected {form}" + (" or box:..." if allow_box else "")
                         + f", got {text!r}") from None
    if len(vals) != want:
        raise InputError(f"--orientation: a robot with {dof} DOF takes {form}, got {len(vals)} value(s) in {text!r}")
    if not all(math.isfinite(v) for v in vals):
        raise InputError(f"--orientation: angles must be finite, got {text!r}")
    return vals[0] if dof == 3 else tuple(vals)


def check_sensitivity_robot(robot, controllable: bool = False, flag: str = "controllable") -> None:
    """Raise InputError unless ``robot`` can be mapped: planar with 3 or 4 legs, or spatial with at
    least 6 cables; ``controllable`` (named ``flag`` in the message) needs a planar robot with 4."""
    if robot.dof == 3:
        if robot.m not in (3, 4):
            raise InputError(f"robot: {robot.name} has {robot.m} legs; 3 or 4 are supported")
    elif robot.dof == 6:
        if robot.m < 6:
            raise InputError(f"robot: {robot.name} has {robot.m} cables; a spatial robot needs at least 6 "
                             f"(the sensitivity polytope is unbounded otherwise)")
    else:
        raise InputError(f"robot: {robot.name} has dof {robot.dof}; planar (3) or spatial (6) robots are supported")
    if controllable and robot.dof != 3:
        raise InputError(f"{flag}: only planar robots (3 DOF, 4 cables) are supported; {robot.name} is spatial")
    if controllable and robot.m != 4:
        raise InputError(f"{flag}: needs 4 cables (n + 1), {robot.name} has {robot.m}")
