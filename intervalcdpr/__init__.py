"""intervalcdpr: certified analysis of cable-driven parallel robots by interval arithmetic.

The engine: outward-rounded interval arithmetic on batches of boxes
(:mod:`intervalcdpr.interval`), expression tapes (:mod:`intervalcdpr.expr`),
contractors (:mod:`intervalcdpr.contractors`), the Krawczyk test
(:mod:`intervalcdpr.krawczyk`) and its arb re-check (:mod:`intervalcdpr.rigorous`).
"""
__version__ = "0.1.0"

from .interval_array import Interval  # noqa: F401
