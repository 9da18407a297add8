"""The DGP search strategy as data: one frozen :class:`DgpSettings`, passed in.

Every knob of the DGP searches (:func:`solvers.dgp.solve_dgp`, the contractor
builders of :mod:`solvers.equilibrium` and :mod:`solvers.formulation_r3`) is
a field here, with the measured value as its default. A variant is built with
:func:`dataclasses.replace`::

    >>> import dataclasses
    >>> s = dataclasses.replace(DgpSettings(), hc4_passes=3)
    >>> s.hc4_passes, DgpSettings().hc4_passes
    (3, 2)
    >>> DgpSettings(batch=0)
    Traceback (most recent call last):
    ...
    intervalcdpr.errors.InputError: DgpSettings.batch: expected an integer >= 1, got 0

What each setting does, how it was measured and where the numbers are:
``docs/tuning.md``. The settings are part of the fingerprint of a
checkpointed search (:class:`SolveJobWithSettings`), so a checkpoint written
with other settings is refused, not reused.
"""
from __future__ import annotations

import numbers
from dataclasses import dataclass

from intervalcdpr.contractors import HC4_KERNELS
from intervalcdpr.errors import InputError
from intervalcdpr.parallel import SolveJob, fingerprint_of
from intervalcdpr.solver import Smear

from .formulation import TENSION_MODES

__all__ = ["CID_CONTRACTORS", "DgpSettings", "SolveJobWithSettings"]

#: what :attr:`DgpSettings.cid_contractor` may name: CID of the first contractors, or of the whole one
CID_CONTRACTORS = ("first", "whole")


@dataclass(frozen=True)
class DgpSettings:
    """How the DGP searches are run (the default: the measured best, ``docs/tuning.md``).

    None of these settings changes what is proven: every combination gives a
    complete, certified answer; they change the boxes processed and the time.
    Validated on construction (:class:`~intervalcdpr.errors.InputError` naming the field).
    """

    #: boxes per solver batch (:class:`~intervalcdpr.solver.Solver` ``batch``). docs/tuning.md#batch
    batch: int = 16384
    #: the smear impact aggregate of the bisection (``"max"``, ``"sum"`` or ``"sumrel"``,
    #: :class:`~intervalcdpr.solver.Smear`) for each tension mode of
    #: :data:`solvers.formulation.TENSION_MODES`, as (mode, aggregate) pairs. docs/tuning.md#smear
    smear: tuple[tuple[str, str], ...] = (("bounded", "sum"), ("homogeneous", "sumrel"),
                                          ("homogeneous-signed", "sumrel"))
    #: the solver's Krawczyk existence test runs on boxes narrower than this fraction of the search
    #: box (> 0; :class:`~intervalcdpr.solver.Solver` ``certify_width``). docs/tuning.md#certify_width
    certify_width: float = 0.005
    #: boxes of depth below log2(multisect) are cut into up to 16 pieces at once, by depth, not by
    #: batch (0: plain bisection; :class:`~intervalcdpr.solver.Solver` ``multisect``). docs/tuning.md#multisect
    multisect: int = 2048
    #: chunks the search box of a taut set is cut into before the search (>= 1;
    #: :func:`intervalcdpr.parallel.run` ``initial_chunks``). docs/tuning.md#initial_chunks
    initial_chunks: int = 2
    #: the last step of the R1 contractor runs on boxes whose platform points are narrower than this
    #: fraction of the search box (1: every box; the tension unknowns are not gated).
    #: docs/tuning.md#newton_width
    newton_width: float = 1.0
    #: the last step of the R1 contractor: the quadratic Krawczyk operator where every equation has
    #: degree <= 2 (True), else interval Newton. docs/tuning.md#quadratic
    quadratic: bool = True
    #: at most this many sweeps of HC4 per box (>= 1), R1 and R3. docs/tuning.md#hc4_passes
    hc4_passes: int = 2
    #: the last step of the R1 contractor runs at most this many times per box (>= 1), again only on
    #: the boxes it shrank by more than a tenth of some width. docs/tuning.md#newton_passes
    newton_passes: int = 3
    #: what runs the search's kernels: HC4, the equilibrium contractor (A(x), b(x), the rows' test,
    #: the verified linear solve), the quadratic Krawczyk step's elementwise work and the solver's
    #: own evaluations (smear impacts, the Krawczyk existence test): ``"compiled"`` (the numba
    #: kernels of :mod:`intervalcdpr.compiled` and :mod:`intervalcdpr.compiled_jacobian`) or
    #: ``"numpy"``; the same floats bit for bit, so the same boxes (docs/performance.md)
    hc4_kernel: str = "compiled"
    #: unknowns per box sliced by constructive interval disjunction (3 slices each) after the first
    #: contraction (0: no CID; :class:`~intervalcdpr.contractors.CID`). docs/tuning.md#cid_variables
    cid_variables: int = 0
    #: what CID slices with: ``"first"`` (HC4 and the equilibrium contractor, before the last step) or
    #: ``"whole"`` (the whole contractor, the last step included, after it). docs/tuning.md#cid_contractor
    cid_contractor: str = "first"
    #: CID slices the next of its ``cid_variables`` unknowns on a box only where the previous one shrank
    #: some width by more than this fraction (0: every unknown on every box; >= 0,
    #: :class:`~intervalcdpr.contractors.CtcCID` ``gain``). docs/tuning.md#cid_gain
    cid_gain: float = 0.0
    #: boxes narrower than this fraction of the search box get the polytope hull of the corner
    #: linearization (0: never; :class:`~intervalcdpr.polytope.PolytopeHull`). docs/tuning.md#polytope_width
    polytope_width: float = 0.0
    #: the unknowns (indices) whose bounds the polytope hull computes, 2 linear programs each.
    #: docs/tuning.md#polytope_variables
    polytope_variables: tuple[int, ...] = (0,)
    #: the tension modes whose R1 contractor includes the equilibrium contractor
    #: (:class:`solvers.equilibrium.CtcEquilibrium`). docs/tuning.md#equilibrium_modes
    equilibrium_modes: tuple[str, ...] = ("bounded",)
    #: R3 boxes narrower than this fraction of the search box (per variable) get interval Newton.
    #: docs/tuning.md#r3_newton_width
    r3_newton_width: float = 0.2

    def __post_init__(self) -> None:
        for name, least in (("batch", 1), ("initial_chunks", 1), ("hc4_passes", 1), ("multisect", 0),
                            ("cid_variables", 0), ("newton_passes", 1)):
            self._set(name, _check_int(name, getattr(self, name), least))
        for name, strict in (("certify_width", True), ("newton_width", False), ("polytope_width", False),
                             ("r3_newton_width", False), ("cid_gain", False)):
            self._set(name, _check_width(name, getattr(self, name), strict))
        if self.hc4_kernel not in HC4_KERNELS:
            raise InputError(f"DgpSettings.hc4_kernel: expected one of {list(HC4_KERNELS)}, got {self.hc4_kernel!r}")
        if self.cid_contractor not in CID_CONTRACTORS:
            raise InputError(f"DgpSettings.cid_contractor: expected one of {list(CID_CONTRACTORS)}, "
                             f"got {self.cid_contractor!r}")
        if not isinstance(self.quadratic, bool):
            raise InputError(f"DgpSettings.quadratic: expected True or False, got {self.quadratic!r}")
        self._set("smear", _check_smear(self.smear))
        self._set("equilibrium_modes", _check_modes(self.equilibrium_modes))
        self._set("polytope_variables", _check_indices(self.polytope_variables))

    def _set(self, name: str, value) -> None:
        # the normal form of a validated field (int, float, tuples): hashable, with a repr that is
        # the same in every process and for equal values (the checkpoint fingerprint is built from it)
        object.__setattr__(self, name, value)

    def smear_for(self, mode: str) -> str:
        """The smear aggregate of the bisection for the tension mode ``mode``."""
        return dict(self.smear)[mode]

    def equilibrium_for(self, mode: str) -> bool:
        """Whether the R1 contractor of the tension mode ``mode`` includes CtcEquilibrium."""
        return mode in self.equilibrium_modes


class SolveJobWithSettings(SolveJob):
    """A :class:`~intervalcdpr.parallel.SolveJob` whose checkpoint fingerprint also covers ``settings``.

    The solver and its parts already enter the fingerprint; the settings they were built from go
    in as well, so that a checkpoint written with any other :class:`DgpSettings` is refused.
    """

    def __init__(self, solver, settings: DgpSettings):
        super().__init__(solver)
        self.settings = settings

    def fingerprint(self) -> str:
        return fingerprint_of(super().fingerprint(), self.settings)


def _check_int(name: str, value, least: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < least:
        raise InputError(f"DgpSettings.{name}: expected an integer >= {least}, got {value!r}")
    return int(value)


def _check_width(name: str, value, strict: bool) -> float:
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and (value > 0 if strict else value >= 0)
    if not ok:      # NaN fails both comparisons
        raise InputError(f"DgpSettings.{name}: expected a number {'>' if strict else '>='} 0, got {value!r}")
    return float(value)


def _check_smear(pairs) -> tuple[tuple[str, str], ...]:
    try:
        out = tuple((str(mode), str(agg)) for mode, agg in pairs)
    except (TypeError, ValueError):
        raise InputError(f"DgpSettings.smear: expected (mode, aggregate) pairs, got {pairs!r}") from None
    modes = [mode for mode, _ in out]
    if sorted(modes) != sorted(TENSION_MODES):
        raise InputError(f"DgpSettings.smear: expected one aggregate for each of {list(TENSION_MODES)}, "
                         f"got {modes}")
    for mode, agg in out:
        try:
            Smear(agg)
        except ValueError as exc:
            raise InputError(f"DgpSettings.smear[{mode!r}]: {exc}") from None
    return out


def _check_modes(modes) -> tuple[str, ...]:
    out = (modes,) if isinstance(modes, str) else tuple(modes)
    bad = [m for m in out if m not in TENSION_MODES]
    if bad:
        raise InputError(f"DgpSettings.equilibrium_modes: {bad[0]!r} is not a tension mode "
                         f"(expected some of {list(TENSION_MODES)})")
    return tuple(m for m in TENSION_MODES if m in out)


def _check_indices(indices) -> tuple[int, ...]:
    out = tuple(indices) if not isinstance(indices, (str, bytes)) else ()
    if not out or any(isinstance(i, bool) or not isinstance(i, numbers.Integral) or i < 0 for i in out):
        raise InputError(f"DgpSettings.polytope_variables: expected non-empty variable indices >= 0, "
                         f"got {indices!r}")
    return tuple(int(i) for i in out)
