"""intervalcdpr: certified analysis of cable-driven parallel robots by interval arithmetic.

The engine: outward-rounded interval arithmetic on batches of boxes
(:mod:`intervalcdpr.interval`), expression tapes (:mod:`intervalcdpr.expr`),
contractors (:mod:`intervalcdpr.contractors`), the Krawczyk test
(:mod:`intervalcdpr.krawczyk`) and its arb re-check (:mod:`intervalcdpr.rigorous`).
"""
__version__ = "0.1.0"

__all__ = ["Interval", "__version__"]


def __getattr__(name: str):
    # ``intervalcdpr.Interval`` is loaded on first use, so that importing a lower module (the
    # certificate checkers, which must not run the float tier) does not load the interval kernels
    if name == "Interval":
        from .interval_array import Interval

        return Interval
    raise AttributeError(f"module 'intervalcdpr' has no attribute {name!r}")
