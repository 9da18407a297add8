"""Cable robots: the robot-file format (TOML or JSON, version 1), validation, built-ins.

Format (``shared/cases/robot-format.md``)::

    format = 1
    name = "berti2012-ex1"
    title = "..."; source = "..."
    dof = 6                      # 6 spatial (3-vectors), 3 planar (2-vectors: x, y, phi)
    [load]
    force = [0.0, 0.0, 1.0]      # constant force on the platform, base frame (N)
    point = ["sqrt(2)/2", "sqrt(2)/2", 0.0]   # where it acts, platform frame
    [[cable]]                    # one table per cable, in order
    base = [0, 0, 0]             # exit point A_i, base frame
    platform = [0, 0, 0]         # anchor B_i, platform frame
    length = 7.5                 # optional default length (DGP)
    tension = [0.0, 2.0]         # optional tension bounds (N)
    mass_per_length = 0.0        # optional linear density (kg/m)
    stiffness = 2.0e5            # optional axial stiffness E*A0 (N); absent: inextensible

Numbers may be exact expressions in strings (``"sqrt(2)/2"``); a TOML
float is read as the shortest decimal that gives back the double the parser
produced (the decimal as written when it has at most 15 significant digits),
so each datum is known exactly (as a sympy number) and enclosed outward where
it is used in interval code. Unknown keys are errors; every error names the key (and the
cable) that is wrong.
"""
from __future__ import annotations

import dataclasses
import json
import math
import re
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from .errors import InputError
from .exprtext import check_expression_text

import numpy as np
import sympy

from .rounding import enclose_real

__all__ = ["Robot", "Cable", "RobotFileError", "load_robot", "builtin_names", "parse_number"]


class RobotFileError(InputError):
    """A robot description is malformed; the message names the field."""


_EXPR_OK = re.compile(r"^[0-9eE+\-*/(). ]*$|^[0-9eE+\-*/(). a-z]*$")
_NAMES_OK = {"sqrt", "pi", "sin", "cos", "tan"}
#: largest magnitude of a robot number written as an expression (SI units: m, N, kg)
MAX_MAGNITUDE = 1e12


def parse_number(value: Any, where: str) -> sympy.Expr:
    """An exact real number from a TOML/JSON value (int, decimal float or expression string)."""
    if isinstance(value, bool):
        raise RobotFileError(f"{where}: expected a number, got a boolean")
    if isinstance(value, sympy.Basic):
        if not value.is_number or value.is_real is False or value.has(sympy.zoo, sympy.nan, sympy.oo, -sympy.oo):
            raise RobotFileError(f"{where}: {value} is not a finite real number")
        return value
    if isinstance(value, int):
        return sympy.Integer(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise RobotFileError(f"{where}: {value} is not a finite number")
        # The shortest decimal giving this double back (repr): the decimal as written for up to 15
        # significant digits. Not the double itself: the built-in robots' decimal data (cogiro,
        # ipanema, planar4-crossed) would become other numbers, enclosed by points instead of the
        # two floats around them. docs/robot-format.md states this rule.
        return sympy.Rational(repr(value))
    if isinstance(value, str):
        text = value.strip()
        words = set(re.findall(r"[a-z]+", text)) - {"e"}
        if not text or not _EXPR_OK.match(text) or not words <= _NAMES_OK:
            raise RobotFileError(f"{where}: cannot read {value[:60]!r} as a number "
                                 f"(use digits, + - * / ( ) and {', '.join(sorted(_NAMES_OK))})")
        # bounded before sympy sees it: "9**9**9" would be evaluated for hours
        check_expression_text(text, {"pi"}, _NAMES_OK - {"pi"}, where, RobotFileError)
        try:
            expr = sympy.sympify(text, rational=True)
        except (sympy.SympifyError, SyntaxError, TypeError, ZeroDivisionError) as exc:
            raise RobotFileError(f"{where}: cannot read {value!r} as a number") from exc
        if not expr.is_number or expr.is_real is False or expr.has(sympy.zoo, sympy.nan, sympy.oo, -sympy.oo):
            raise RobotFileError(f"{where}: {value!r} is not a finite real number")
        if not abs(float(expr.evalf(30))) <= MAX_MAGNITUDE:
            raise RobotFileError(f"{where}: {value!r} is larger than {MAX_MAGNITUDE:g} in magnitude")
        return expr
    raise RobotFileError(f"{where}: expected a number, got {type(value).__name__}")


def _vector(value: Any, n: int, where: str) -> tuple[sympy.Expr, ...]:
    if not isinstance(value, (list, tuple)):
        raise RobotFileError(f"{where}: expected a list of {n} numbers")
    if len(value) != n:
        raise RobotFileError(f"{where}: expected {n} numbers, got {len(value)}")
    return tuple(parse_number(v, f"{where}[{k}]") for k, v in enumerate(value))


def _check_keys(table: dict, allowed: set[str], where: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise RobotFileError(f"{where}: unknown key {unknown[0]!r} (allowed: {', '.join(sorted(allowed))})")


@dataclass(frozen=True)
class Cable:
    """One cable: exit point ``base`` (base frame), anchor ``platform`` (platform frame), exact values."""

    base: tuple
    platform: tuple
    length: sympy.Expr | None = None
    tension: tuple | None = None
    mass_per_length: sympy.Expr | None = None
    stiffness: sympy.Expr | None = None      #: axial stiffness E·A0 (N); None: inextensible


@dataclass(frozen=True)
class Robot:
    """A cable robot with exact data. ``dim`` is 3 (spatial) or 2 (planar)."""

    name: str
    dof: int
    cables: tuple[Cable, ...]
    force: tuple
    point: tuple
    title: str = ""
    source: str = ""
    path: str | None = None

    @property
    def dim(self) -> int:
        return 3 if self.dof == 6 else 2

    @property
    def m(self) -> int:
        return len(self.cables)

    # exact data as sympy matrices -------------------------------------------
    def base_exact(self, i: int) -> sympy.Matrix:
        return sympy.Matrix(self.cables[i].base)

    def platform_exact(self, i: int) -> sympy.Matrix:
        return sympy.Matrix(self.cables[i].platform)

    # float views (nearest) and enclosures ------------------------------------
    def base_points(self) -> np.ndarray:
        """Nearest floats of the base anchors, (m, dim). For plotting and heuristics only."""
        return np.array([[float(v) for v in c.base] for c in self.cables])

    def platform_points(self) -> np.ndarray:
        return np.array([[float(v) for v in c.platform] for c in self.cables])

    def base_enclosure(self) -> tuple[np.ndarray, np.ndarray]:
        """Outward float enclosure of the base anchors: ``(lo, hi)`` of shape (m, dim)."""
        return _enclose([c.base for c in self.cables])

    def platform_enclosure(self) -> tuple[np.ndarray, np.ndarray]:
        return _enclose([c.platform for c in self.cables])

    def lengths(self) -> list[sympy.Expr | None]:
        return [c.length for c in self.cables]

    def with_lengths(self, lengths) -> "Robot":
        """A copy with the cable lengths replaced (exact values, validated)."""
        if len(lengths) != self.m:
            raise RobotFileError(f"lengths: expected {self.m} values (one per cable), got {len(lengths)}")
        new = []
        for i, (c, L) in enumerate(zip(self.cables, lengths)):
            v = parse_number(L, f"lengths[{i + 1}]")
            if not v > 0:
                raise RobotFileError(f"lengths[{i + 1}]: cable length must be positive, got {L}")
            new.append(dataclasses.replace(c, length=v))
        return Robot(self.name, self.dof, tuple(new), self.force, self.point, self.title, self.source, self.path)

    def with_anchors(self, base: dict | None = None, platform: dict | None = None) -> "Robot":
        """A copy with some anchors replaced: ``base`` / ``platform`` map cable numbers (from 1, as
        strings or ints) to coordinate lists (numbers or exact expressions). Validated: the cable
        exists, the dimension fits, no two cables end up with the same pair of anchors."""
        cables = list(self.cables)
        for key, table in (("base", base or {}), ("platform", platform or {})):
            for k, vec in sorted(table.items(), key=lambda kv: int(kv[0])):
                i = int(k) - 1
                if not 0 <= i < self.m:
                    raise RobotFileError(f"{key}.{k}: {self.name} has {self.m} cables")
                if len(vec) != self.dim:
                    raise RobotFileError(f"{key}.{k}: expected {self.dim} coordinates, got {len(vec)}")
                val = tuple(parse_number(v, f"{key}.{k}") for v in vec)
                cables[i] = dataclasses.replace(cables[i], **{key: val})
        if cables == list(self.cables):
            return self
        for i in range(len(cables)):
            for j in range(i):
                if cables[i].base == cables[j].base and cables[i].platform == cables[j].platform:
                    raise RobotFileError(f"base/platform: the anchors of cable {i + 1} coincide with those of "
                                         f"cable {j + 1}")
        return dataclasses.replace(self, cables=tuple(cables))

    def describe(self) -> str:
        lines = [f"{self.name}: {self.title}", f"  dof {self.dof}, {self.m} cables", f"  source: {self.source}",
                 f"  load force {[float(v) for v in self.force]} at {[float(v) for v in self.point]} (platform frame)"]
        for i, c in enumerate(self.cables, 1):
            extra = ""
            if c.length is not None:
                extra += f"  length {float(c.length):g}"
            if c.tension is not None:
                extra += f"  tension [{float(c.tension[0]):g}, {float(c.tension[1]):g}]"
            lines.append(f"  cable {i}: base {[float(v) for v in c.base]}  platform {[float(v) for v in c.platform]}{extra}")
        return "\n".join(lines)


def _enclose(rows) -> tuple[np.ndarray, np.ndarray]:
    lo = np.empty((len(rows), len(rows[0])))
    hi = np.empty_like(lo)
    for i, r in enumerate(rows):
        for j, v in enumerate(r):
            lo[i, j], hi[i, j] = enclose_real(v)
    return lo, hi


_TOP_KEYS = {"format", "name", "title", "source", "dof", "load", "cable"}
_LOAD_KEYS = {"force", "point"}
_CABLE_KEYS = {"base", "platform", "length", "tension", "mass_per_length", "stiffness"}


def robot_from_dict(data: dict, path: str | None = None) -> Robot:
    """Validate a parsed robot description; raise :class:`RobotFileError` naming the field."""
    if not isinstance(data, dict):
        raise RobotFileError("robot file: expected a table at the top level")
    _check_keys(data, _TOP_KEYS, "robot file")
    fmt = data.get("format", 1)
    if fmt != 1:
        raise RobotFileError(f"format: version {fmt!r} is not supported (this reader knows version 1)")
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        raise RobotFileError("name: missing or not a string")
    dof = data.get("dof")
    if dof not in (3, 6) or isinstance(dof, bool):
        raise RobotFileError(f"dof: must be 6 (spatial) or 3 (planar), got {dof!r}")
    dim = 3 if dof == 6 else 2
    load = data.get("load", {})
    if not isinstance(load, dict):
        raise RobotFileError("load: expected a table")
    _check_keys(load, _LOAD_KEYS, "load")
    force = _vector(load.get("force", [0] * dim), dim, "load.force")
    point = _vector(load.get("point", [0] * dim), dim, "load.point")
    cables_raw = data.get("cable")
    if not isinstance(cables_raw, list) or not cables_raw:
        raise RobotFileError("cable: at least one [[cable]] table is required")
    cables = []
    for i, c in enumerate(cables_raw, 1):
        where = f"cable {i}"
        if not isinstance(c, dict):
            raise RobotFileError(f"{where}: expected a table")
        _check_keys(c, _CABLE_KEYS, where)
        for key in ("base", "platform"):
            if key not in c:
                raise RobotFileError(f"{where}: missing key {key!r}")
        base = _vector(c["base"], dim, f"{where}: base")
        plat = _vector(c["platform"], dim, f"{where}: platform")
        length = None
        if "length" in c:
            length = parse_number(c["length"], f"{where}: length")
            if not length > 0:
                raise RobotFileError(f"{where}: length must be positive, got {c['length']!r}")
        tension = None
        if "tension" in c:
            tension = _vector(c["tension"], 2, f"{where}: tension")
            if tension[0] < 0:
                raise RobotFileError(f"{where}: tension: the lower bound must be >= 0, got {c['tension'][0]!r}")
            if tension[0] > tension[1]:
                raise RobotFileError(f"{where}: tension: lower bound {c['tension'][0]!r} exceeds upper bound {c['tension'][1]!r}")
        mpl = None
        if "mass_per_length" in c:
            mpl = parse_number(c["mass_per_length"], f"{where}: mass_per_length")
            if mpl < 0:
                raise RobotFileError(f"{where}: mass_per_length must be >= 0")
        stiffness = None
        if "stiffness" in c:
            stiffness = parse_number(c["stiffness"], f"{where}: stiffness")
            if not stiffness > 0:
                raise RobotFileError(f"{where}: stiffness must be a positive number (E*A0 in N), "
                                     f"got {c['stiffness']!r}")
        cables.append(Cable(base, plat, length, tension, mpl, stiffness))
    for i in range(len(cables)):
        for j in range(i):
            if cables[i].base == cables[j].base and cables[i].platform == cables[j].platform:
                raise RobotFileError(f"cable {i + 1}: base and platform anchors coincide with those of cable {j + 1}")
    return Robot(name.strip(), dof, tuple(cables), force, point, str(data.get("title", "")),
                 str(data.get("source", "")), path)


def builtin_names() -> list[str]:
    """Names of the robots shipped with the package."""
    root = resources.files("intervalcdpr") / "robots"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def load_robot(spec: str | Path) -> Robot:
    """A robot by built-in name or from a ``.toml`` / ``.json`` file."""
    spec_s = str(spec)
    path = Path(spec_s)
    if not path.suffix and spec_s in builtin_names():
        text = (resources.files("intervalcdpr") / "robots" / f"{spec_s}.toml").read_text()
        return _parse(text, "toml", spec_s)
    if not path.exists():
        names = ", ".join(builtin_names())
        raise RobotFileError(f"robot {spec_s!r}: no such built-in robot or file (built-ins: {names})")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise RobotFileError(f"robot file {spec_s}: cannot read it ({exc.__class__.__name__})") from exc
    kind = "json" if path.suffix.lower() == ".json" else "toml"
    return _parse(text, kind, spec_s)


def _parse(text: str, kind: str, where: str) -> Robot:
    try:
        data = json.loads(text) if kind == "json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        first = str(exc).splitlines()[0]
        raise RobotFileError(f"robot file {where}: malformed {kind.upper()} ({first})") from exc
    return robot_from_dict(data, where)
