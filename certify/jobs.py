"""Workspace and sensitivity runs as data: options validated once, shared by the CLI and batch manifests.

:class:`WfwJob` and :class:`SensitivityJob` are built from a robot and a
mapping of options named as in a batch manifest (``wrench``, ``tension``,
``orientation``, ``domain``, ``eps``, …; the CLI passes its arguments under the
same names). Validation happens in :meth:`from_options`, before any
computation; problems raise :class:`~intervalcdpr.errors.InputError` naming the
option (see :mod:`certify.options`). :meth:`run` does the paving;
:meth:`sidecar` is the JSON description written beside it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from intervalcdpr.cables import CABLE_MODELS, GRAVITY
from intervalcdpr.errors import InputError
from intervalcdpr.robot import Robot, RobotFileError

from . import options as opt

__all__ = ["WfwJob", "SensitivityJob", "WFW_OPTIONS", "SENSITIVITY_OPTIONS", "G"]

G = GRAVITY       #: gravity (m/s^2) for the ``payload`` option
WFW_OPTIONS = ("wrench", "wrench_vertices", "tension", "payload", "base", "platform", "orientation",
               "orientation_mode", "orientation_pieces", "test", "domain", "eps", "cable_model")
SENSITIVITY_OPTIONS = ("sigma_d", "orientation", "index", "norm", "domain", "eps", "unit_legs", "controllable")


def _positive_number(v, option: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
        raise InputError(f"{option}: must be a positive number, got {v}")
    return float(v)


def _check_keys(options: Mapping, allowed: tuple, what: str) -> None:
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise InputError(f"{unknown[0]}: not an option of a {what} job (options: {', '.join(allowed)})")


@dataclass(frozen=True, eq=False)
class WfwJob:
    """A wrench-feasible-workspace paving, validated: positions in ``domain`` where cables with
    tensions in ``[tmin, tmax]`` balance every external wrench whose vertices are ``vertices``
    (``W(x) tau + w_ext = 0``), at the fixed ``rotation`` or over an orientation box (``mode``
    ``"total"`` or ``"maximal"``, smallest orientation piece ``1 / pieces`` of the range), with
    ``cable_model`` ``"straight"``, ``"parabolic"`` or ``"catenary"`` (sagging cables, inextensible
    catenaries: the tension limits hold at the winch end, the cables' weight is included; see
    :mod:`certify.wfw`)."""

    robot: Robot
    tmin: float
    tmax: float
    vertices: np.ndarray
    wrench: dict                 #: how the wrench set was given (box bounds or vertices), for the sidecar
    rotation: Any
    mode: str | None
    test: str
    domain: tuple[np.ndarray, np.ndarray]
    eps: float
    pieces: int = 64
    cable_model: str = "straight"

    @classmethod
    def from_options(cls, robot: Robot, options: Mapping[str, Any]) -> "WfwJob":
        """Validate ``options`` (keys of :data:`WFW_OPTIONS`; absent or ``None`` = default)."""
        from .wfw import default_domain, wrench_box_vertices

        _check_keys(options, WFW_OPTIONS, "wfw")
        o = {k: v for k, v in options.items() if v is not None}
        if robot.dof not in opt.WRENCH_NAMES:
            raise RobotFileError(f"{robot.name}: dof {robot.dof} is not supported")
        robot = robot.with_anchors(o.get("base"), o.get("platform"))
        if ("wrench" in o) == ("wrench_vertices" in o):
            raise InputError("--wrench / --wrench-vertices: give exactly one of them")
        if "wrench" in o:
            if not isinstance(o["wrench"], str):
                raise InputError(f'--wrench: expected a string like "box: fx=[-5,5], fy=[-5,5]", got {o["wrench"]!r}')
            wlo, whi = opt.parse_wrench_box(o["wrench"], robot.dof)
        if "payload" in o:
            p = o["payload"]
            if isinstance(p, bool) or not isinstance(p, (int, float)) or not (math.isfinite(p) and p >= 0):
                raise InputError(f"--payload: expected a mass >= 0 (kg), got {p!r}")
        if "wrench" in o:
            if o.get("payload"):
                k = 2 if robot.dof == 6 else 1          # fz (spatial) or fy (planar)
                wlo[k] -= G * float(o["payload"])
                whi[k] -= G * float(o["payload"])
            V, wdesc = wrench_box_vertices(wlo, whi), {"box_lo": wlo, "box_hi": whi}
        else:
            V = opt.read_wrench_vertices(o["wrench_vertices"], robot.dof)
            wdesc = {"vertices": V}
        if "tension" not in o:
            raise InputError("--tension: required (tmin,tmax in N)")
        t = o["tension"]
        tmin, tmax = opt.parse_tension(t if isinstance(t, str) else ",".join(repr(float(v)) for v in t))
        orient = o.get("orientation")
        if orient is not None and not isinstance(orient, str):
            if robot.dof != 3:
                raise InputError('--orientation: a spatial robot takes "fixed:rx,ry,rz" or "box:..."')
            orient = f"fixed:{orient!r}"
        rot = opt.parse_orientation(orient, robot.dof)
        domain = opt.parse_domain(o["domain"], robot.dim) if "domain" in o else default_domain(robot)
        eps = _positive_number(o["eps"], "--eps") if "eps" in o else float(np.max(domain[1] - domain[0])) / 64
        if robot.m < len(opt.WRENCH_NAMES[robot.dof]):
            raise RobotFileError(f"{robot.name}: the WFW needs at least {len(opt.WRENCH_NAMES[robot.dof])} cables")
        mode = o.get("orientation_mode")
        if mode is not None and mode not in ("total", "maximal"):
            raise InputError(f"--orientation-mode: expected total or maximal, got {mode!r}")
        test = o.get("test", "hyperplane")
        if test not in ("hyperplane", "margin", "witness"):
            raise InputError(f"--test: expected hyperplane, margin or witness, got {test!r}")
        pieces = o.get("orientation_pieces", 64)
        if isinstance(pieces, bool) or not isinstance(pieces, int) or pieces < 1:
            raise InputError(f"--orientation-pieces: must be a whole number of at least 1, got {pieces!r}")
        if isinstance(rot, np.ndarray):
            mode = mode or "total"
        elif mode is not None:
            raise InputError("--orientation-mode: needs an orientation box (--orientation box:...)")
        model = o.get("cable_model", "straight")
        if model not in CABLE_MODELS:
            raise InputError(f"--cable-model: expected {', '.join(CABLE_MODELS)}, got {model!r}")
        if model != "straight":
            if robot.dof != 6:
                raise InputError("--cable-model: sagging cables need a spatial robot (dof = 6, z up)")
            if test != "hyperplane":
                raise InputError(f"--cable-model: the {model} model is certified with --test hyperplane")
            for i, c in enumerate(robot.cables, 1):
                if c.mass_per_length is None:
                    raise RobotFileError(f"cable {i}: mass_per_length: the {model} model needs the cables' "
                                         f"linear density")
                if model == "catenary" and not float(c.mass_per_length) > 0:
                    raise RobotFileError(f"cable {i}: mass_per_length: the catenary model needs a positive linear "
                                         f"density (use --cable-model straight for massless cables)")
                if model == "catenary" and c.stiffness is not None:
                    raise RobotFileError(f"cable {i}: stiffness: the certified catenary WFW is for inextensible "
                                         f"cables (remove the stiffness, or use --cable-model parabolic)")
        return cls(robot, tmin, tmax, V, wdesc, rot, mode, test, domain, eps, pieces, model)

    def classifier(self):
        """The classifier of the paving (:class:`certify.wfw.WFWClassifier`, or the orientation-box one)."""
        from .wfw import OrientationWFWClassifier, WFWClassifier

        if self.mode is not None:
            return OrientationWFWClassifier(self.robot, self.tmin, self.tmax, self.vertices, self.rotation,
                                            mode=self.mode, test=self.test, min_piece=1.0 / self.pieces,
                                            cable_model=self.cable_model)
        return WFWClassifier(self.robot, self.tmin, self.tmax, self.vertices, self.rotation, test=self.test,
                             cable_model=self.cable_model)

    def run(self, classifier=None, *, backend: str = "serial", n_jobs: int = 2, scheduler: str | None = None,
            client=None, time_limit: float | None = None, max_boxes: int | None = None, checkpoint: str | None = None,
            progress: Callable | None = None):
        """Pave (:func:`certify.wfw.wfw_paving`) with ``classifier`` (default :meth:`classifier`)."""
        from .wfw import wfw_paving

        clf = self.classifier() if classifier is None else classifier
        return wfw_paving(self.robot, domain=self.domain, eps=self.eps, backend=backend, n_jobs=n_jobs,
                          scheduler=scheduler, client=client, time_limit=time_limit, classifier=clf, progress=progress,
                          max_boxes=max_boxes, checkpoint=checkpoint)

    def sidecar(self, paving, backend: str | None = None) -> dict:
        """The JSON description of a paving of this job (parameters, volumes, completeness)."""
        params = {"tension": [self.tmin, self.tmax], "wrench": self.wrench, "wrench_vertices": self.vertices,
                  "orientation": self.rotation, "orientation_mode": self.mode or "constant", "test": self.test,
                  "domain": {"lo": self.domain[0], "hi": self.domain[1]}, "eps": self.eps}
        if self.cable_model != "straight":
            params["cable_model"] = self.cable_model
            params["mass_per_length"] = [float(c.mass_per_length) for c in self.robot.cables]
            params["gravity"] = GRAVITY
        if backend is not None:
            params["backend"] = backend
        params["convention"] = "W(x) tau + w_ext = 0 for every w_ext in the required set"
        return {"robot": self.robot.name, "parameters": params, "volumes": paving.volumes(),
                "complete": paving.complete}


@dataclass(frozen=True, eq=False)
class SensitivityJob:
    """A certified kinematic-sensitivity map (or FKS with ``controllable``), validated: positions in
    ``domain`` (``None``: around the anchors) at the orientation ``phi`` (degrees), proven
    ``sigma <= sigma_d`` (inner) or ``sigma > sigma_d`` (outer); see :func:`certify.sensitivity.sensitivity_map`."""

    robot: Robot
    phi: Any
    index: str
    norm: str
    sigma_d: float
    domain: tuple[np.ndarray, np.ndarray] | None
    eps: float = 0.05
    unit_legs: bool = False
    controllable: bool = False

    @classmethod
    def from_options(cls, robot: Robot, options: Mapping[str, Any]) -> "SensitivityJob":
        """Validate ``options`` (keys of :data:`SENSITIVITY_OPTIONS`; absent or ``None`` = default)."""
        from .sensitivity import INDICES, NORMS

        _check_keys(options, SENSITIVITY_OPTIONS, "sensitivity")
        o = {k: v for k, v in options.items() if v is not None}
        if "sigma_d" not in o:
            raise InputError("--sigma-d: required (the desired sensitivity bound)")
        sigma_d = _positive_number(o["sigma_d"], "--sigma-d")
        eps = _positive_number(o.get("eps", 0.05), "--eps")
        for flag in ("unit_legs", "controllable"):
            if not isinstance(o.get(flag, False), bool):
                raise InputError(f"--{flag.replace('_', '-')}: expected true or false, got {o[flag]!r}")
        controllable = o.get("controllable", False)
        opt.check_sensitivity_robot(robot, controllable, "--controllable")
        index, norm = o.get("index", "point"), str(o.get("norm", "inf"))
        if index not in INDICES:
            raise InputError(f"--index: expected one of {', '.join(INDICES)}, got {index!r}")
        if norm not in NORMS:
            raise InputError(f"--norm: expected one of {', '.join(NORMS)}, got {norm!r}")
        if "orientation" not in o:
            raise InputError("--orientation: required (degrees)")
        orient = o["orientation"]
        text = ",".join(str(v) for v in orient) if isinstance(orient, (list, tuple)) else str(orient)
        phi = opt.parse_orientation(text, robot.dof, allow_box=False)
        domain = opt.parse_domain(o["domain"], robot.dim) if "domain" in o else None
        if domain is not None and np.any((domain[1] - domain[0]) / eps > 1e5):
            raise InputError(f"--eps: {eps} is too small for the domain (more than 1e5 cells per side)")
        return cls(robot, phi, index, norm, sigma_d, domain, eps, o.get("unit_legs", False), controllable)

    def run(self, *, backend: str = "serial", n_jobs: int = 2, scheduler: str | None = None, client=None,
            time_limit: float | None = None, max_boxes: int | None = None, checkpoint: str | None = None,
            progress: Callable | None = None):
        """The map (:class:`certify.sensitivity.SensitivityMap`)."""
        from .sensitivity import sensitivity_map

        return sensitivity_map(self.robot, self.phi, self.index, self.norm, self.sigma_d, self.domain, self.eps,
                               self.unit_legs, self.controllable, backend, n_jobs, scheduler, time_limit,
                               progress=progress, checkpoint=checkpoint, max_boxes=max_boxes, client=client)
