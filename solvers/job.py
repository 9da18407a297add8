"""A DGP run and an inverse-kinematics run as data: options validated once, shared by the
command line and batch manifests.

:class:`DgpJob` is built from a robot and a mapping of options named as in a
batch manifest (``lengths``, ``taut``, ``tension_max``, ``sign_free``,
``eps``, ``formulation``); the CLI passes its arguments under the same names.
Every problem is an :class:`~intervalcdpr.errors.InputError` whose message
starts with the option's command-line name (``--tension-max: ...``; a batch
record reads it as the manifest key), raised before any computation.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Callable, Mapping

from intervalcdpr.errors import InputError
from intervalcdpr.robot import Robot, RobotFileError

from .dgp import DGPResult, solve_dgp
from .families import NEUTRAL
from .ik import IK_MODELS, TENSION_DISTRIBUTIONS, IkResult, inverse_kinematics, parse_pose
from .settings import DgpSettings

__all__ = ["DgpJob", "DGP_OPTIONS", "parse_taut", "IkJob", "IK_OPTIONS"]

#: the option names a DGP job takes (manifest keys; the CLI spells them ``--tension-max`` …)
DGP_OPTIONS = ("lengths", "taut", "tension_max", "sign_free", "eps", "formulation")
_TAUT_RE = re.compile(r"^\s*\d+(\s*,\s*\d+)*(\s*;\s*\d+(\s*,\s*\d+)*)*\s*$")


def _is_finite_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def parse_taut(spec, m: int) -> str | tuple[tuple[int, ...], ...]:
    """``"all"``, ``"1,3"``, ``"1,2;2,3"`` or a list of lists of cable numbers (from 1) -> ``"all"`` or
    a tuple of sorted 0-based taut sets; raises :class:`InputError` naming ``taut``."""
    if isinstance(spec, str):
        if spec.strip() == "all":
            return "all"
        if not _TAUT_RE.match(spec):
            raise InputError(f"--taut: expected 'all' or cable numbers like 1,3 (sets separated by ';'), got {spec!r}")
        sets = [[int(v) for v in part.split(",")] for part in spec.split(";")]
    elif isinstance(spec, (list, tuple)) and spec and all(
            isinstance(s, (list, tuple)) and s and all(isinstance(i, int) and not isinstance(i, bool) for i in s)
            for s in spec):
        sets = [list(s) for s in spec]
    else:
        raise InputError(f"--taut: expected 'all', cable numbers like \"1,2;2,3\" or a list of lists, got {spec!r}")
    out = []
    for s in sets:
        if min(s) < 1 or max(s) > m:
            raise InputError(f"--taut: cable numbers must be between 1 and {m}, got {s}")
        out.append(tuple(sorted({i - 1 for i in s})))
    return tuple(out)


@dataclass(frozen=True)
class DgpJob:
    """Every equilibrium of ``robot`` (lengths set) for the taut sets ``taut``: the inputs of
    :func:`solvers.dgp.solve_dgp`, validated. ``tension`` is ``None`` (the robot file's common range,
    else unbounded) or an exact ``(0, T)`` range."""

    robot: Robot
    taut: Any = "all"
    tension: tuple | None = None
    sign_free: bool = False
    eps: float = 1e-8
    formulation: str = "r1"
    settings: DgpSettings | None = None      #: the search strategy (None: the measured defaults)

    @classmethod
    def from_options(cls, robot: Robot, options: Mapping[str, Any], settings: DgpSettings | None = None) -> "DgpJob":
        """Validate ``options`` (keys of :data:`DGP_OPTIONS`, absent or ``None`` = default) for ``robot``."""
        unknown = set(options) - set(DGP_OPTIONS)
        if unknown:
            raise InputError(f"{sorted(unknown)[0]}: not an option of a DGP job (options: {', '.join(DGP_OPTIONS)})")
        if robot.dof != 6:
            raise RobotFileError(f"dof: the DGP needs a spatial robot (dof = 6), {robot.name} has dof = {robot.dof}")
        lengths = options.get("lengths")
        if lengths is not None:
            if len(lengths) != robot.m:
                raise InputError(f"--lengths: {robot.name} has {robot.m} cables, got {len(lengths)} lengths")
            for i, v in enumerate(lengths, 1):
                try:
                    positive = float(v) > 0
                except (TypeError, ValueError):      # an exact expression: robot.with_lengths decides
                    continue
                if not positive:
                    raise InputError(f"--lengths: length of cable {i} must be positive, got {v}")
            robot = robot.with_lengths(lengths)         # exact values, validated
        elif any(c.length is None for c in robot.cables):
            k = next(i for i, c in enumerate(robot.cables) if c.length is None)
            raise RobotFileError(f"cable {k + 1}: length: no cable length given (use --lengths)")
        taut = parse_taut(options.get("taut") or "all", robot.m)
        tension = None
        tmax = options.get("tension_max")
        if tmax is not None:
            if not (_is_finite_number(tmax) and tmax > 0):
                raise InputError(f"--tension-max: must be a positive number, got {tmax}")
            tension = (0, repr(float(tmax)))
        eps = options.get("eps")
        if eps is not None and not (_is_finite_number(eps) and eps > 0):
            raise InputError(f"--eps: must be positive, got {eps}")
        sign_free = options.get("sign_free") or False
        if not isinstance(sign_free, bool):
            raise InputError(f"--sign-free: expected true or false, got {sign_free!r}")
        formulation = options.get("formulation") or "r1"
        if formulation not in ("r1", "r3"):
            raise InputError(f"--formulation: expected r1 or r3, got {formulation!r}")
        return cls(robot, taut, tension, sign_free, 1e-8 if eps is None else float(eps), formulation, settings)

    def run(self, *, backend: str = "serial", n_jobs: int = 2, scheduler: str | None = None, client=None,
            time_limit: float | None = None, max_boxes: int | None = None, checkpoint: str | None = None,
            progress: Callable | None = None, record_tree: bool = False) -> DGPResult:
        """Solve (budgets apply to each taut set; see :func:`solvers.dgp.solve_dgp`; ``record_tree``:
        with the ``dgp`` certificate)."""
        taut = self.taut if self.taut == "all" else [list(s) for s in self.taut]
        return solve_dgp(self.robot, None, taut, self.tension, self.sign_free, eps=self.eps, backend=backend,
                         n_jobs=n_jobs, scheduler=scheduler, client=client, time_limit=time_limit, progress=progress,
                         checkpoint=checkpoint, formulation=self.formulation, max_boxes=max_boxes,
                         settings=self.settings, record_tree=record_tree)

    @staticmethod
    def summary(res: DGPResult) -> dict:
        """Counts for a batch record: equilibria, stable ones (a "neutral" family is a non-strict local
        minimum of the potential: stable), undecided boxes, boxes."""
        return {"equilibria": len(res.equilibria),
                "stable": sum(1 for e in res.equilibria if e.stable is True or e.stable == NEUTRAL),
                "undecided": len(res.undecided_boxes), "boxes": res.stats.get("boxes", 0)}

    @staticmethod
    def incomplete_reason(res: DGPResult) -> str | None:
        """Why the run is not complete (one clause per taut set), ``None`` when it is."""
        reasons = [f"taut {','.join(str(i + 1) for i in s.taut)}: {s.status}" + (
            f" ({s.undecided} undecided boxes)" if s.undecided and s.status != "undecided" else "")
            for s in res.subsets if not s.complete]
        if res.undecided_boxes and not any("undecided" in r for r in reasons):
            reasons.append(f"{len(res.undecided_boxes)} undecided boxes")
        return "; ".join(reasons) or None


#: the option names of an inverse-kinematics job (the CLI spells them ``--tension-distribution`` ...)
IK_OPTIONS = ("pose", "model", "tension_distribution", "h_min")


@dataclass(frozen=True)
class IkJob:
    """The inverse kinematics of ``robot`` at ``pose`` (6 exact numbers: m and degrees) with the cable
    ``model`` and, for more than 6 cables, the tension ``distribution`` (see :mod:`solvers.ik`)."""

    robot: Robot
    pose: tuple
    model: str = "straight"
    distribution: str = "mean"
    h_min: float | None = None

    @classmethod
    def from_options(cls, robot: Robot, options: Mapping[str, Any]) -> "IkJob":
        """Validate ``options`` (keys of :data:`IK_OPTIONS`; absent or ``None`` = default)."""
        unknown = set(options) - set(IK_OPTIONS)
        if unknown:
            raise InputError(f"{sorted(unknown)[0]}: not an option of an IK job (options: {', '.join(IK_OPTIONS)})")
        if robot.dof != 6:
            raise RobotFileError(f"dof: the inverse kinematics needs a spatial robot (dof = 6), "
                                 f"{robot.name} has dof = {robot.dof}")
        pose = options.get("pose")
        if pose is None:
            raise InputError("--pose: required (x,y,z,rx,ry,rz in m and degrees)")
        if isinstance(pose, str):
            pose = [v.strip() for v in pose.split(",")]
        if not isinstance(pose, (list, tuple)):
            raise InputError(f"--pose: expected x,y,z,rx,ry,rz, got {pose!r}")
        exact = parse_pose(pose)
        model = options.get("model") or "straight"
        if model not in IK_MODELS:
            raise InputError(f"--model: expected one of {', '.join(IK_MODELS)}, got {model!r}")
        dist = options.get("tension_distribution") or "mean"
        if dist not in TENSION_DISTRIBUTIONS:
            raise InputError(f"--tension-distribution: expected one of {', '.join(TENSION_DISTRIBUTIONS)}, "
                             f"got {dist!r}")
        h_min = options.get("h_min")
        if h_min is not None and not (_is_finite_number(h_min) and h_min > 0):
            raise InputError(f"--h-min: must be a positive number (N), got {h_min}")
        if model != "straight":
            for i, c in enumerate(robot.cables, 1):
                if not (c.mass_per_length is not None and c.mass_per_length > 0):
                    raise RobotFileError(f"cable {i}: mass_per_length: the {model} model needs a positive "
                                         f"linear density")
        if robot.m < 6:
            raise RobotFileError(f"{robot.name}: the inverse kinematics needs at least 6 cables, it has {robot.m}")
        return cls(robot, exact, model, dist, None if h_min is None else float(h_min))

    def run(self, *, time_limit: float | None = None, max_boxes: int | None = None) -> IkResult:
        """Solve (:func:`solvers.ik.inverse_kinematics`; budgets apply to the all-solutions search)."""
        return inverse_kinematics(self.robot, self.pose, self.model, self.distribution, h_min=self.h_min,
                                  time_limit=time_limit, max_boxes=max_boxes)
